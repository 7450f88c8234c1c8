cmake_minimum_required(VERSION 3.0.2)
project(qrreader)
# catkin_lint: the node is called qrreader_node on purpose (its name in roslaunch/rosrun), and demo.sh,
# test.sh and tools/ are repository scripts, not part of the installed package.
#catkin_lint: ignore literal_project_name uninstalled_script

find_package(catkin REQUIRED COMPONENTS dynamic_reconfigure geometry_msgs message_generation std_msgs)

# The Python package src/qrreader (library + qrreader.ros), from the same setup.py pip uses.
catkin_python_setup()

add_message_files(FILES QRCode.msg QRCodeArray.msg)
generate_messages(DEPENDENCIES geometry_msgs std_msgs)

# Runtime reconfiguration of the node (qrreader.cfg.QRReaderConfig); after catkin_python_setup().
generate_dynamic_reconfigure_options(cfg/QRReader.cfg)
# QRReader.cfg takes its parameters from params.py (runpy): a change there regenerates the config as well
add_custom_command(OUTPUT ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_INCLUDE_DESTINATION}/QRReaderConfig.h APPEND
                   DEPENDS ${PROJECT_SOURCE_DIR}/src/qrreader/ros/params.py)

catkin_package(CATKIN_DEPENDS dynamic_reconfigure geometry_msgs message_runtime std_msgs)

# Devel-space relays and installed copies carry the configured interpreter (the .venv's), not
# whatever python3 comes first on PATH.
catkin_install_python(PROGRAMS scripts/barcode_reader_node scripts/qrreader_node scripts/qrreader_print scripts/qrreader
  scripts/qrreader_make_bag
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

install(DIRECTORY config launch DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
# The library looks for its OpenCL sources in <prefix>/share/qrreader/kernels when installed.
install(DIRECTORY kernels/ DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/kernels
  FILES_MATCHING PATTERN "*.cl")
# demo.launch replays the shipped bag, also from an install space.
install(FILES test/bags/demo.bag test/bags/demo.expected.json
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/test/bags)

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  # The test node gets a relay with the configured interpreter like the node itself.
  catkin_install_python(PROGRAMS test/rostest/check_replay.py
    DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  add_rostest(test/rostest/replay.test)
endif()
