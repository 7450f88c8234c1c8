# ROS packages that package.xml depends on, as ros/rosdistro's noetic/distribution.yaml releases them
# (https://github.com/ros/rosdistro, commit 8468e88ccd523427f9131e39d2af0938f1c298b2): package: [repository, release version].
# rosdep resolves these from the distribution (ros-noetic-<name> on Ubuntu 20.04); Debian 12 packages
# them itself (tools/debian-packages.txt). Checked offline by test/ros/test_rosdep.py.
catkin: [catkin, 0.8.12-1]
cv_bridge: [vision_opencv, 1.16.2-1]
diagnostic_msgs: [common_msgs, 1.13.2-1]
diagnostic_updater: [diagnostics, 1.12.1-1]
dynamic_reconfigure: [dynamic_reconfigure, 1.7.6-1]
geometry_msgs: [common_msgs, 1.13.2-1]
message_generation: [message_generation, 0.4.1-1]
message_runtime: [message_runtime, 0.4.13-1]
rosbag: [ros_comm, 1.17.4-1]
rosgraph: [ros_comm, 1.17.4-1]
roslaunch: [ros_comm, 1.17.4-1]
rospy: [ros_comm, 1.17.4-1]
rostest: [ros_comm, 1.17.4-1]
rosunit: [ros, 1.15.10-1]
sensor_msgs: [common_msgs, 1.13.2-1]
std_msgs: [std_msgs, 0.5.14-1]
tf2_ros: [geometry2, 0.7.10-1]
visualization_msgs: [common_msgs, 1.13.2-1]
