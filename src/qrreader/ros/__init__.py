"""ROS 1 adapters of qrreader: the only modules that import rospy, cv_bridge or rosbags.

node.py     the qrreader node (newest-frame worker, parameters, publishing)
convert.py  sensor_msgs images -> numpy, qrreader.QRCode -> qrreader/QRCode messages
printer.py  prints qr_codes one line per code (the demo's screen output)
bag.py      qrreader-make-bag: a ROS 1 bag from images or a video, no ROS needed (PyPI rosbags)
"""
