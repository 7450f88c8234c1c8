"""ROS 1 adapters of qrreader: the only modules that import rospy, cv_bridge or rosbags.

node.py     the qrreader node (image callback, newest-frame worker, convert / detect / publish)
params.py   the node's parameter table (defaults, YAML, README table, dynamic_reconfigure)
mailbox.py  the one-slot drop-oldest mailbox and the ~max_rate limit (no rospy)
posing.py   poses and TF frames of a frame's codes (qrreader.pose does the maths)
upkeep.py   the stats log line, /diagnostics (rules in diagnostics.py) and dynamic_reconfigure
master.py   registering again after a roscore restart
convert.py  sensor_msgs images -> numpy, qrreader.QRCode -> qrreader/QRCode messages
printer.py  prints qr_codes one line per code (the demo's screen output)
bag.py      qrreader-make-bag: a ROS 1 bag from images or a video, no ROS needed (PyPI rosbags)
"""
