# Debian 12's own names for the ROS packages that package.xml depends on (Debian packages ROS 1 itself:
# ROS_DISTRO=Debian, no rosdistro distribution resolves them). A rosdep source for Debian only (the tag):
#   echo "yaml file://$PWD/rosdep/debian-ros.yaml debian" | sudo tee -a /etc/ros/rosdep/sources.list.d/10-qrreader.list
# The same packages as tools/debian-packages.txt (test/ros/test_rosdep.py checks both).
catkin: {debian: [catkin]}
cv_bridge: {debian: [python3-cv-bridge]}
diagnostic_msgs: {debian: [python3-diagnostic-msgs, libdiagnostic-msgs-dev]}
diagnostic_updater: {debian: [python3-diagnostic-updater]}
dynamic_reconfigure: {debian: [python3-dynamic-reconfigure, libdynamic-reconfigure-config-init-mutex-dev]}
geometry_msgs: {debian: [python3-geometry-msgs, libgeometry-msgs-dev]}
message_generation: {debian: [ros-message-generation]}
message_runtime: {debian: [ros-message-runtime]}
rosbag: {debian: [python3-rosbag]}
rosgraph: {debian: [python3-rosgraph]}
roslaunch: {debian: [python3-roslaunch]}
rospy: {debian: [python3-rospy]}
rostest: {debian: [python3-rostest, librostest-dev]}
rosunit: {debian: [python3-rosunit]}
sensor_msgs: {debian: [python3-sensor-msgs, libsensor-msgs-dev]}
std_msgs: {debian: [python3-std-msgs, libstd-msgs-dev]}
tf2_ros: {debian: [python3-tf2-ros]}
visualization_msgs: {debian: [python3-visualization-msgs, libvisualization-msgs-dev]}
