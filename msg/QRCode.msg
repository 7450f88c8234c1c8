# One QR code read from an image by qrreader.
# Image coordinates: pixels of the image named in the array's header, x to the right, y down; z is 0.

string text                     # payload as text (ZBar's charset handling; invalid bytes replaced)
uint8[] data                    # exact payload bytes
geometry_msgs/Point[4] corners  # outer corners of the symbol in the code's own order: top-left, top-right,
                                # bottom-right, bottom-left (top-left = the finder pattern diagonal to the
                                # corner without one), whatever the code's rotation in the image; with a
                                # pose (pose_valid, ~refine_corners) the corners it was fitted to, refined
                                # on the code's edges (the reader's fourth corner has no finder to measure)
geometry_msgs/Point center      # intersection of the diagonals
bool inverted                   # light modules on a dark background
bool mirrored                   # the code was read from its mirror image
float32 module_size             # mean module size, pixels
uint8 version                   # QR version 1..40; 0 when unknown

# 3D pose of the code from camera_info and the code's physical size (~code_size / ~code_sizes). Without
# them pose_valid is false, side_length 0, child_frame_id empty and pose the identity with zero covariance.
bool pose_valid                 # true when pose holds an estimate
float64 side_length             # physical side length of the code used for the pose, metres (0: unknown)
string child_frame_id           # TF frame broadcast for this code when pose_valid (empty otherwise)
geometry_msgs/PoseWithCovariance pose  # in the header's frame (camera optical frame), metres: origin at the
                                       # code's centre, x towards the right edge (top-left -> top-right),
                                       # y towards the top edge, z out of the code towards the camera
                                       # (away from it for a mirrored code); covariance row-major over
                                       # x, y, z and rotations about the header frame's x, y, z axes
