"""The qrreader node: camera frames in, qrreader/QRCodeArray out, never lagging behind the camera.

The subscriber callback only parks the newest frame in a one-slot mailbox; a worker thread takes it from
there, so a frame that arrives while another one waits replaces it (counted as dropped) and the node
always works on the latest frame.
"""
from __future__ import annotations

import threading
import time

import numpy as np
import rospy
from cv_bridge import CvBridge
from sensor_msgs.msg import CompressedImage, Image

import qrreader
from qrreader.msg import QRCodeArray

from . import convert

# Defaults of the private parameters; config/qrreader.yaml documents the same values (test_config.py).
DEFAULTS = {
    "compressed": False,
    "backend": "auto",
    "device": "",
    "window": 0,
    "C": 10,
    "stats_period": 10.0,
}

BUFF_SIZE = 2 ** 24  # rospy's socket buffer: must hold a whole frame (1080p bgr8 is 6.2 MB)


def load_params() -> dict:
    return {name: rospy.get_param("~" + name, default) for name, default in DEFAULTS.items()}


def make_reader(params: dict) -> qrreader.Reader:
    return qrreader.Reader(backend=params["backend"], window=int(params["window"]) or None,
                           C=params["C"], device=params["device"] or None)


class QRReaderNode:
    def __init__(self, params: dict, reader: qrreader.Reader | None = None):
        self.reader = reader or make_reader(params)
        self.bridge = CvBridge()
        self.pub = rospy.Publisher("qr_codes", QRCodeArray, queue_size=10)
        self._mailbox = None
        self._cond = threading.Condition()
        self.counts = dict(received=0, processed=0, dropped=0, skipped=0)
        self._decode_s = 0.0
        if params["compressed"]:
            # Debian has no compressed image_transport plugin: subscribe <image>/compressed directly,
            # after remapping `image` (as image_transport names it).
            topic, msg_type = rospy.resolve_name("image") + "/compressed", CompressedImage
            self._to_array = convert.compressed_to_array
        else:
            topic, msg_type = "image", Image
            self._to_array = convert.image_to_array
        # Builds the OpenCL program now, not on the first camera frame (which would then wait for it).
        self.reader.decode(np.zeros((64, 64), np.uint8))
        threading.Thread(target=self._work, name="qrreader-worker", daemon=True).start()
        self.sub = rospy.Subscriber(topic, msg_type, self._on_frame, queue_size=1, buff_size=BUFF_SIZE,
                                    tcp_nodelay=True)
        rospy.loginfo("qrreader: reading %s (%s), publishing %s; backend %s%s", self.sub.resolved_name,
                      msg_type._type, self.pub.resolved_name, self.reader.backend_name,
                      f" on {self.reader.device_name}" if self.reader.device_name else "")
        self._stats_period = params["stats_period"]
        if self._stats_period > 0:
            self._last_counts = dict(self.counts)
            rospy.Timer(rospy.Duration(self._stats_period), self._log_stats)

    def _on_frame(self, msg):
        with self._cond:
            self.counts["received"] += 1
            if self._mailbox is not None:
                self.counts["dropped"] += 1
            self._mailbox = msg
            self._cond.notify()

    def _work(self):
        while not rospy.is_shutdown():
            with self._cond:
                if self._mailbox is None:
                    self._cond.wait(0.5)  # wake now and then to notice shutdown
                msg, self._mailbox = self._mailbox, None
            if msg is not None:
                self.process(msg)

    def process(self, msg):
        """Read one frame and publish its codes; a frame that cannot be read is logged and skipped."""
        try:
            image = self._to_array(msg, self.bridge)
            t0 = time.perf_counter()
            codes = self.reader.decode(image)
            self._decode_s += time.perf_counter() - t0
        except (convert.BadFrame, qrreader.QRReaderError) as exc:
            self.counts["skipped"] += 1
            rospy.logwarn_throttle(5.0, "qrreader: skipped a frame (%d so far): %s", self.counts["skipped"], exc)
            return
        except Exception:  # a bug or a device failure: keep serving the next frames
            self.counts["skipped"] += 1
            rospy.logerr_throttle(5.0, "qrreader: failed on a frame (%d skipped so far)", self.counts["skipped"],
                                  exc_info=True)
            return
        self.counts["processed"] += 1
        self.pub.publish(convert.codes_to_msg(codes, msg.header))

    def _log_stats(self, _event):
        now = dict(self.counts)
        delta = {k: now[k] - self._last_counts[k] for k in now}
        if delta["received"] or delta["skipped"]:
            ms = 1000.0 * self._decode_s / max(delta["processed"], 1)
            rospy.loginfo("qrreader: last %.0f s: %d frames received, %d processed (%.1f ms each), "
                          "%d dropped (newer frame arrived), %d skipped (unreadable)",
                          self._stats_period, delta["received"], delta["processed"], ms, delta["dropped"],
                          delta["skipped"])
        self._last_counts = now
        self._decode_s = 0.0


def main(argv=None):
    rospy.init_node("qrreader", argv=argv)
    try:
        QRReaderNode(load_params())
    except (qrreader.QRReaderError, ValueError) as exc:  # bad parameters, no usable backend
        rospy.logfatal("qrreader: %s", exc)
        raise SystemExit(1)
    rospy.spin()
