"""Fixtures for the node tests: a real roscore on a free port, this process as a rospy node, and the
qrreader node started as a real process (the devel-space relay, through rosrun).

Needs the catkin environment: `source tools/env.sh` (the .venv and the set-up's workspace; test.sh does).
"""
from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

try:
    import rosgraph
    import rospy
    from qrreader.msg import QRCodeArray
except ImportError as exc:  # not under the tools/env.sh environment
    raise pytest.UsageError(f"test/ros needs `source tools/env.sh` ({exc})")

# the bench scripts' process helpers; test_bad_input_master.py and test_extras.py import _free_port, _stop from here
from bench.rosproc import free_port as _free_port, start_roscore as _start_roscore, stop as _stop  # noqa: F401

ROOT = Path(__file__).resolve().parents[2]


# The node tests check what arrives for each frame, on machines of any load: no deadline unless a test asks
# (the node's default, balanced with a 100 ms deadline, returned an 8K frame empty; test_node_health.py tests the
# cut-short count).
THOROUGH = {"effort": "thorough", "deadline_ms": 0.0}


def symbol_frame(qr, scale: int, size, at):
    """A white grey frame (size = (w, h)) with the segno symbol qr drawn at `at`, scale px per module, no
    quiet zone of its own; and the symbol's corners TL, TR, BR, BL in pixel-edge coordinates."""
    m = np.array([list(r) for r in qr.matrix], np.uint8)
    code = np.kron(1 - m, np.ones((scale, scale), np.uint8)) * 255
    w, h = size
    frame = np.full((h, w), 255, np.uint8)
    x0, y0 = at
    n = code.shape[0]
    frame[y0:y0 + n, x0:x0 + n] = code
    return frame, np.array([[x0, y0], [x0 + n, y0], [x0 + n, y0 + n], [x0, y0 + n]], float)


@pytest.fixture(scope="session")
def roscore(tmp_path_factory):
    proc, uri = _start_roscore(tmp_path_factory.mktemp("ros_home"))
    yield uri
    _stop(proc)


@pytest.fixture(scope="session")
def ros_node(roscore):
    rospy.init_node("test_qrreader", anonymous=True, disable_signals=True)
    yield
    rospy.signal_shutdown("tests done")


class NodeProcess:
    """A qrreader node in its own process, fed on `<ns>/image` and read on `<ns>/qr_codes`."""

    def __init__(self, ns: str, log_path: Path, compressed: bool, params: dict):
        from sensor_msgs.msg import CompressedImage, Image

        self.ns, self.log_path = ns, log_path
        args = [f"__name:=qrreader{ns.replace('/', '_')}", f"image:={ns}/image", f"qr_codes:={ns}/qr_codes"] + \
            ([] if "image_transport" in params else [f"_compressed:={str(compressed).lower()}"]) + \
            [f"_{k}:={v}" for k, v in dict(THOROUGH, **params).items()]
        self._log = open(log_path, "w")
        self.proc = subprocess.Popen(["rosrun", "qrreader", "qrreader_node", *args], stdout=self._log,
                                     stderr=subprocess.STDOUT, start_new_session=True)
        self.arrays: dict = {}  # (secs, nsecs) -> [QRCodeArray, ...]
        self._cond = threading.Condition()
        topic = f"{ns}/image/compressed" if compressed else f"{ns}/image"
        self.pub = rospy.Publisher(topic, CompressedImage if compressed else Image, queue_size=100)
        self.sub = rospy.Subscriber(f"{ns}/qr_codes", QRCodeArray, self._on_array, queue_size=1000)
        deadline = time.monotonic() + 60
        while self.pub.get_num_connections() == 0 or self.sub.get_num_connections() == 0:
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"qrreader node {ns} did not connect:\n{self.log()}")
            time.sleep(0.05)
        self._warm_up(compressed, deadline)

    def _warm_up(self, compressed: bool, deadline: float):
        """Blank frames until one is answered: the connection counts on this side can be ahead of the
        node's, whose lazy processing skips frames while it sees no subscriber (a clean clone's first
        run lost the first compressed test frame so)."""
        import cv2
        from sensor_msgs.msg import CompressedImage, Image
        blank = np.full((64, 64), 255, np.uint8)
        k = 0
        while True:
            k += 1
            if compressed:
                msg = CompressedImage(format="png", data=cv2.imencode(".png", blank)[1].tobytes())
            else:
                msg = Image(height=64, width=64, encoding="mono8", step=64, data=blank.tobytes())
            msg.header.stamp = rospy.Time(900_000 + k)        # apart from the tests' stamps
            if self.send(msg, timeout=0.5) is not None:
                return
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"qrreader node {self.ns} answered no frame:\n{self.log()}")

    def _on_array(self, msg):
        with self._cond:
            self.arrays.setdefault((msg.header.stamp.secs, msg.header.stamp.nsecs), []).append(msg)
            self._cond.notify_all()

    def wait_for(self, stamp, timeout: float = 20.0):
        """The first QRCodeArray with this header stamp, or None after timeout seconds."""
        key = (stamp.secs, stamp.nsecs)
        deadline = time.monotonic() + timeout
        with self._cond:
            while key not in self.arrays:
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            return self.arrays[key][0]

    def send(self, msg, timeout: float = 20.0):
        self.pub.publish(msg)
        return self.wait_for(msg.header.stamp, timeout)

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self):
        self.sub.unregister()
        self.pub.unregister()
        _stop(self.proc)
        self._log.close()


@pytest.fixture(scope="module")
def raw_node(ros_node, tmp_path_factory):
    node = NodeProcess("/raw", tmp_path_factory.mktemp("raw") / "node.log", compressed=False,
                       params={"stats_period": 1.0})
    yield node
    node.stop()


@pytest.fixture(scope="module")
def compressed_node(ros_node, tmp_path_factory):
    node = NodeProcess("/cmp", tmp_path_factory.mktemp("cmp") / "node.log", compressed=True, params={})
    yield node
    node.stop()


def pytest_configure(config):
    # Debian's cv_bridge and rospy use APIs NumPy / threading deprecated; not ours to fix.
    config.addinivalue_line("filterwarnings", "ignore:tostring:DeprecationWarning")
    config.addinivalue_line("filterwarnings", "ignore:notifyAll:DeprecationWarning")
