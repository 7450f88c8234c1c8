# Private parameters of qrreader_node (loaded by launch/qrreader.launch; any of them can be
# overridden there). Generated from src/qrreader/ros/params.py (python -m qrreader.ros.params
# --write); the node's built-in defaults are the same values (test/ros/test_config.py).

# Image input
image_transport: "raw"      # image_transport as every image_transport node takes it
                            # (_image_transport:=compressed): raw subscribes image (sensor_msgs/Image),
                            # compressed subscribes <image>/compressed (sensor_msgs/CompressedImage,
                            # jpeg/png)
compressed: false           # true is the same as image_transport: compressed (older name)
max_rate: 0.0               # [Hz] read at most this many frames per second; the others are skipped in the
                            # callback and counted (frames skipped (max_rate)); 0 = every frame

# Detector (qrreader.Reader)
workers: 1                  # frames read at once, each by a Reader of its own on a thread of its own: 2
                            # keeps up with a camera whose frames take longer than its period now and then,
                            # at up to twice the CPU; results may then be published out of stamp order;
                            # start-up only
effort: "balanced"          # how much work a frame gets (qrreader.options.EFFORTS): fast (the first pass
                            # and a window fitted to finder-like left-overs, a small ZBar budget), balanced
                            # (no lost-finder search, half the ZBar calls and pixels), thorough (every pass)
decoder: "grid"             # grid: each located code's sampled module grid read by the grid decoder (Reed-
                            # Solomon decides), ZBar only on crops whose grids do not read; zbar: every
                            # rendering to ZBar (the thesis's route)
deadline_ms: 250.0          # [ms] per frame: no new pass, triplet or ZBar call starts after this long, and
                            # the frame is published with what it read (counted as cut short); 0 = none
track: true                 # read the previous frame's codes first at their corners (one ZBar call each
                            # while a code stays within its quiet zone; its corners then come from this
                            # frame's finder patterns); the whole frame is still scanned for new codes
                            # (qrreader.tracking)
backend: "auto"             # auto (OpenCL on a GPU, else the compiled CPU backend), cpu, opencl, numpy
device: ""                  # OpenCL device: gpu, cpu, P:D indices or part of the device name (auto then
                            # uses it); empty: $QRREADER_OPENCL_DEVICE, else the first GPU
window: 0                   # [pixels, odd] adaptive-threshold window side (an even value is raised by one);
                            # 0 = chosen from the image size
C: 10                       # [grey levels (0-255)] adaptive-threshold offset: a pixel is dark when it is
                            # more than C below its window mean

# Logging and diagnostics
stats_period: 10.0          # [s] period of the received/processed/dropped/skipped log line; 0 = never
frame_timeout: 5.0          # [s] diagnostics WARN when no frame arrived for this long while the image is
                            # subscribed and somebody listens to an output; 0 = never
master_check_period: 2.0    # [s] how often the node asks the master whether it was restarted (then it
                            # registers its topics, services and parameters again); 0 = never

# Lazy processing
lazy: true                  # read frames only while somebody subscribes to an output: qr_codes, barcode,
                            # ~debug_image, ~markers, or /tf when poses are on (camera_info used and a code
                            # size set); the first subscriber resumes it
lazy_unsubscribe: false     # with ~lazy: also unsubscribe from the image while nobody listens (saves the
                            # transfer; barcode_reader_node: true)

# Pose from camera_info
use_camera_info: true       # subscribe camera_info for poses; without one there is simply no pose (no
                            # warning)
rectified: false            # false: raw images (image_raw), camera model K and D; true: rectified images
                            # (image_rect, image_rect_color), P's left 3x3 and no distortion
code_size: 0.0              # [m] side of the codes (outer corners of the symbol, without the quiet zone)
                            # that no ~code_sizes pattern matches; 0 = unknown: no pose
code_sizes: {}              # [regex: m] payload pattern (Python regex, full match) -> side; the first
                            # matching entry wins, e.g. {"dock_.*": 0.20, "shelf-[0-9]+": 0.08}
refine_corners: true        # before the pose, refit the corners to straight lines along the code's four
                            # outer edges (the reader's fourth corner is often a pixel or more off)

# TF frames
publish_tf: true            # broadcast a TF frame per code with a pose
tf_frame_scope: "node"      # what the child frame name starts with, so that two nodes seeing the same code
                            # publish two frames: node: the node's name (left/qrreader/qr_dock_7), frame:
                            # the image's frame_id (left_optical/qr_dock_7), none: nothing (qr_dock_7, one
                            # name for every camera)
tf_frame_prefix: "qr_"      # child frame name prefix (after the scope)
tf_frame_name: "payload"    # payload: prefix + payload with every character but letters, digits and _
                            # turned into _ (64 at most; a name taken in the same frame gets _<index>);
                            # index: prefix + the code's index in the frame

# zbar_ros compatibility (std_msgs/String on `barcode`)
publish_barcode: false      # publish barcode (barcode_reader_node: true)
throttle_repeated_barcodes: 0.0  # [s] zbar_ros's parameter: a payload published at t is not published again
                            # before t + this (seeing it meanwhile does not extend it); 0 = every reading

# rviz
publish_markers: false      # publish ~markers
marker_lifetime: 0.0        # [s] marker lifetime; 0 = until the next array replaces them
