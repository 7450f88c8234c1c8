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

# Diagnostics
stats_period: 10.0    # seconds between "frames received / processed / dropped / skipped" log lines;
                      # 0 = never
