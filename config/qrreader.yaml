# Private parameters of qrreader_node (loaded by launch/qrreader.launch; any of them can be overridden
# there). The node's built-in defaults are the same values (test/ros/test_config.py checks they agree).

# Image input
compressed: false     # false: subscribe <image> (sensor_msgs/Image);
                      # true: subscribe <image>/compressed (sensor_msgs/CompressedImage, jpeg/png)

# Detector (qrreader.Reader)
backend: auto         # "auto" (OpenCL when a device works, else NumPy) | "opencl" | "numpy"
device: ""            # OpenCL device selector: "gpu", "cpu", "P:D" indices or part of the device name;
                      # "" = $QRREADER_OPENCL_DEVICE, else the first GPU, else the first device
window: 0             # adaptive-threshold window side, pixels, odd; 0 = chosen from the image size
C: 10                 # adaptive-threshold offset, grey levels (0-255): a pixel is dark when it is
                      # more than C below its window mean

# Logging (diagnostics: /diagnostics, every ~diagnostic_period s, default 1)
stats_period: 10.0    # seconds between "frames received / processed / dropped / skipped" log lines;
                      # 0 = never

# Lazy processing: frames are only read while somebody subscribes to an output (qr_codes, barcode,
# ~debug_image, ~markers, or /tf when poses are on)
lazy: true            # false: read every frame even without subscribers
lazy_unsubscribe: false  # true: also unsubscribe from the image meanwhile (no transfer at all; the
                      # first frame after a new subscriber then takes a subscription round trip)

# Pose from camera_info (sensor_msgs/CameraInfo beside the image: /camera/image_raw -> /camera/camera_info,
# or remap camera_info:=...). No camera_info or no code size: no pose, no error.
use_camera_info: true
rectified: false      # false: raw image, camera model K + D; true: rectified image (image_rect...), P, no distortion
code_size: 0.0        # side of a code, metres (outer corners, without the quiet zone); 0 = unknown: no pose
code_sizes: {}        # payload regex (full match) -> side, metres; the first matching entry wins, e.g.
                      #   code_sizes: {"dock_.*": 0.20, "shelf-[0-9]+": 0.08}
refine_corners: true  # refit the corners to the finder patterns' straight outer edges before the pose
publish_tf: true      # one TF frame per code with a pose, parent = the image's frame_id, image stamp
tf_frame_prefix: "qr_"  # child frame = prefix + payload (letters, digits, _; others -> _) ...
tf_frame_name: payload  # ... "payload" | "index" (prefix + the code's index in the frame)

# zbar_ros compatibility: std_msgs/String on `barcode`, one message per code
publish_barcode: false  # barcode_reader_node: true
throttle_repeated_barcodes: 0.0  # s: a payload is published again only this long after it was; 0 = always

# rviz
publish_markers: false  # visualization_msgs/MarkerArray on ~markers (code square + text per posed code)
marker_lifetime: 0.0  # s; 0 = until the next array replaces them
