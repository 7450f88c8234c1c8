#!/usr/bin/env python3
"""rostest node: every code expected in the replayed bag arrives on qr_codes with its frame's stamp.

The bag plays in a loop and the node drops frames it cannot keep up with, so the test collects until
every expected frame has been seen with all its codes (or ~grace s after every frame was answered
once, or ~timeout), then asserts exact agreement: each frame's texts equal the expected ones (no extra
code, an empty array where the frame has none) and frame_id is the bag's.
"""
import json
import sys
import threading
import time
import unittest

import rospy
import rostest

from qrreader.msg import QRCodeArray


def stamp_key(secs, nsecs):
    return f"{secs}.{nsecs:09d}"


class ReplayTest(unittest.TestCase):
    def test_every_expected_code_arrives_with_its_stamp(self):
        with open(rospy.get_param("~expected")) as f:
            expected = json.load(f)
        timeout = float(rospy.get_param("~timeout", 60.0))
        grace = float(rospy.get_param("~grace", 5.0))
        want = {stamp_key(fr["stamp"]["secs"], fr["stamp"]["nsecs"]): set(fr["texts"])
                for fr in expected["frames"]}
        seen, frame_ids = {}, set()
        lock = threading.Lock()

        def on_codes(msg):
            with lock:
                key = stamp_key(msg.header.stamp.secs, msg.header.stamp.nsecs)
                seen.setdefault(key, set()).update(c.text for c in msg.codes)
                frame_ids.add(msg.header.frame_id)

        sub = rospy.Subscriber("qr_codes", QRCodeArray, on_codes, queue_size=100)

        def all_read():
            with lock:
                return all(k in seen and seen[k] >= texts for k, texts in want.items())

        def all_stamps_seen():
            with lock:
                return set(want) <= set(seen)

        # Until every code was read, or up to `grace` s more once every frame was answered at least
        # once (a wrong expectation fails then, not at the timeout).
        deadline = time.monotonic() + timeout
        while not all_read() and time.monotonic() < deadline and not rospy.is_shutdown():
            if all_stamps_seen():
                deadline = min(deadline, time.monotonic() + grace)
            time.sleep(0.1)
        sub.unregister()
        with lock:
            self.assertEqual(set(seen) - set(want), set(), "arrays with stamps that are not in the bag")
            for key in sorted(want):
                self.assertIn(key, seen, f"no QRCodeArray with stamp {key} within {timeout:.0f} s")
                self.assertEqual(seen[key], want[key], f"texts of the frame stamped {key}")
            self.assertEqual(frame_ids, {expected["frame_id"]})


if __name__ == "__main__":
    rospy.init_node("check_replay")
    rostest.rosrun("qrreader", "replay", ReplayTest, sys.argv)
