<?xml version="1.0"?>
<package format="3">
  <name>qrreader</name>
  <version>0.2.0</version>
  <description>
    Finds and reads QR codes in camera frames (OpenCL line scan, ZBar decoding) and publishes them as
    qrreader/QRCodeArray: text, exact payload bytes and the four corners of every code.
  </description>
  <maintainer email="qrreader@example.org">qrreader maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <!-- python3-setuptools: catkin_python_setup() runs setup.py -->
  <buildtool_depend>python3-setuptools</buildtool_depend>

  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <!-- cfg/QRReader.cfg: generated at build time, the server at run time -->
  <depend>dynamic_reconfigure</depend>

  <!-- the node -->
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>cv_bridge</exec_depend>
  <!-- poses, TF frames, diagnostics, rviz markers, the zbar_ros barcode topic -->
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>diagnostic_updater</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <!-- the core library. Keys from ros/rosdistro (rosdep/rosdistro-python.yaml), except python3-pyopencl
       and pocl-opencl-icd: rosdep/qrreader.yaml (README, "rosdep"). Debian's python3-pyzbar brings libzbar0. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-pyzbar</exec_depend>
  <exec_depend>python3-pyopencl</exec_depend>
  <exec_depend>pocl-opencl-icd</exec_depend>
  <!-- the command line (qrreader: progress bar, images OpenCV refuses) and qrreader-make-bag (rosbags: pip) -->
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- launch files; demo.launch replays a bag -->
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>rosbag</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>rosgraph</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>python3-segno</test_depend>
</package>
