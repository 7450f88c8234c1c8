"""Prints qrreader/QRCodeArray messages, one line per code: stamp, frame, text, corners.

~max_idle (s): exit once messages have stopped for this long after the first one (0: run until killed);
~timeout (s): exit after this long in any case (0: no limit). The demo marks this node required, so its
exit ends the whole launch.
"""
from __future__ import annotations

import json
import threading

import rospy

from qrreader.msg import QRCodeArray


def format_array(msg) -> list:
    stamp = f"{msg.header.stamp.secs}.{msg.header.stamp.nsecs:09d}"
    if not msg.codes:
        return [f"{stamp} {msg.header.frame_id}: no code"]
    return [f"{stamp} {msg.header.frame_id}: {json.dumps(c.text, ensure_ascii=False)} corners "
            + " ".join(f"({p.x:.1f},{p.y:.1f})" for p in c.corners) for c in msg.codes]


def main(argv=None):
    rospy.init_node("qrreader_print", argv=argv)
    max_idle = float(rospy.get_param("~max_idle", 0.0))
    timeout = float(rospy.get_param("~timeout", 0.0))
    last = [None]
    lock = threading.Lock()
    seen = {"frames": 0, "codes": 0}

    def on_codes(msg):
        with lock:
            for line in format_array(msg):
                print(line, flush=True)
            seen["frames"] += 1
            seen["codes"] += len(msg.codes)
            last[0] = rospy.get_time()

    sub = rospy.Subscriber("qr_codes", QRCodeArray, on_codes, queue_size=100)
    rospy.loginfo("printing %s", sub.resolved_name)
    start = rospy.get_time()
    rate = rospy.Rate(10)
    while not rospy.is_shutdown():
        now = rospy.get_time()
        if max_idle > 0 and last[0] is not None and now - last[0] > max_idle:
            break
        if timeout > 0 and now - start > timeout:
            break
        rate.sleep()
    print(f"qrreader_print: {seen['codes']} codes in {seen['frames']} frames; exiting", flush=True)
