"""The qrreader node end to end: real roscore, real node process, real sensor_msgs frames with segno codes."""
from __future__ import annotations

import contextlib
import itertools
import subprocess
import time

import cv2
import numpy as np
import pytest
import rospy
import segno
from cv_bridge import CvBridge
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Header

import qrreader
from qrreader.msg import QRCodeArray
from qrreader.ros.node import DEFAULTS, QRReaderNode

from conftest import symbol_frame

BRIDGE = CvBridge()
_stamps = itertools.count(100)


def next_header(frame_id="cam_optical"):
    """A header with a stamp no other test frame uses (secs 100, 101, ...; nsecs varied too)."""
    n = next(_stamps)
    return Header(stamp=rospy.Time(n, 1000 * n), frame_id=frame_id)


def code_frame(text, scale=6, size=(640, 480), at=(150, 90), turns=0):
    """A white HxW grey frame with a segno code; its corners in the code's order TL, TR, BR, BL.

    turns: the frame is turned that many times by 90 degrees clockwise, so the code's top-left finder is
    no longer top-left in the image. Corners are pixel-edge coordinates of the symbol (no quiet zone).
    """
    qr = segno.make(text, error="m", micro=False)
    frame, corners = symbol_frame(qr, scale, size, at)
    for _ in range(turns):  # clockwise: (x, y) -> (H - y, x) in edge coordinates
        frame = np.rot90(frame, k=-1)
        corners = np.stack([frame.shape[1] - corners[:, 1], corners[:, 0]], axis=1)
    return np.ascontiguousarray(frame), corners, qr


def image_msg(array, encoding):
    msg = BRIDGE.cv2_to_imgmsg(array, encoding)
    msg.header = next_header()
    return msg


def compressed_msg(array, fmt):
    ok, buf = cv2.imencode("." + fmt, array)
    assert ok
    msg = CompressedImage(format=fmt, data=buf.tobytes())
    msg.header = next_header()
    return msg


def assert_one_code(array_msg, sent, text, corners, scale):
    assert array_msg is not None, "no QRCodeArray with the frame's stamp arrived"
    assert array_msg.header.stamp == sent.header.stamp
    assert array_msg.header.frame_id == sent.header.frame_id
    assert [c.text for c in array_msg.codes] == [text]
    code = array_msg.codes[0]
    assert bytes(code.data) == text.encode()
    got = np.array([[p.x, p.y] for p in code.corners])
    tol = max(2.0, 0.5 * scale)
    assert np.abs(got - corners).max() < tol, f"corners {got.round(1).tolist()} vs truth {corners.tolist()}"
    assert np.allclose([code.center.x, code.center.y], corners.mean(axis=0), atol=tol)
    assert abs(code.module_size - scale) < 0.25 * scale
    assert not code.inverted and not code.mirrored
    assert not code.pose_valid and code.pose.pose.orientation.w == 1.0


@pytest.mark.parametrize("encoding", ["mono8", "bgr8", "rgb8", "bgra8", "rgba8"])
def test_raw_8bit_encodings(raw_node, encoding):
    text = f"qrreader {encoding} frame"
    grey, corners, _ = code_frame(text)
    channels = {"mono8": None, "bgr8": cv2.COLOR_GRAY2BGR, "rgb8": cv2.COLOR_GRAY2RGB,
                "bgra8": cv2.COLOR_GRAY2BGRA, "rgba8": cv2.COLOR_GRAY2RGBA}[encoding]
    frame = grey if channels is None else cv2.cvtColor(grey, channels)
    msg = image_msg(frame, encoding)
    assert_one_code(raw_node.send(msg), msg, text, corners, scale=6)


def test_mono16_12bit_camera(raw_node):
    """A 12-bit camera in mono16: values 0..4095 must still give a readable 8-bit frame."""
    text = "sixteen bits"
    grey, corners, _ = code_frame(text)
    msg = image_msg((grey.astype(np.uint16) * 4095 // 255).astype(np.uint16), "mono16")
    assert_one_code(raw_node.send(msg), msg, text, corners, scale=6)


def test_corners_follow_the_code_not_the_image(raw_node):
    """Turned 90 deg clockwise, the code's top-left corner lies at the image's top-right."""
    text = "turned code"
    grey, corners, _ = code_frame(text, turns=1)
    assert corners[0][0] > corners[3][0]  # the truth itself: TL is right of BL
    msg = image_msg(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), "bgr8")
    assert_one_code(raw_node.send(msg), msg, text, corners, scale=6)


def test_two_codes_in_one_frame(raw_node):
    a, _, _ = code_frame("left code", scale=5, at=(40, 60))
    b, _, _ = code_frame("right code", scale=5, at=(380, 200))
    msg = image_msg(np.minimum(a, b), "mono8")
    out = raw_node.send(msg)
    assert out is not None and sorted(c.text for c in out.codes) == ["left code", "right code"]


def test_frame_without_code_gives_empty_array(raw_node):
    rng = np.random.default_rng(7)
    frame = cv2.GaussianBlur(rng.integers(0, 256, (480, 640), dtype=np.uint8), (9, 9), 3)
    msg = image_msg(frame, "mono8")
    out = raw_node.send(msg)
    assert out is not None, "no array for a frame without a code"
    assert out.codes == [] and out.header.frame_id == msg.header.frame_id


def bad_frames():
    grey, _, _ = code_frame("never read")
    short = image_msg(grey, "mono8")
    short.data = short.data[:-100]                      # wrong data length
    unknown = image_msg(grey, "mono8")
    unknown.encoding = "not_an_encoding"                # unknown encoding
    lying = image_msg(grey, "mono8")
    lying.encoding = "bgr8"                             # says bgr8, carries a third of the bytes
    return {"short data": short, "unknown encoding": unknown, "wrong encoding": lying}


@pytest.mark.parametrize("kind", list(bad_frames()))
def test_bad_frame_is_skipped_and_the_next_one_is_read(raw_node, kind):
    bad = bad_frames()[kind]
    raw_node.pub.publish(bad)
    text = f"after {kind}"
    grey, corners, _ = code_frame(text)
    good = image_msg(grey, "mono8")
    assert_one_code(raw_node.send(good), good, text, corners, scale=6)
    assert raw_node.wait_for(bad.header.stamp, timeout=0.5) is None, "an array for a bad frame"
    assert raw_node.proc.poll() is None, "the node died"


def test_bad_frames_are_logged(raw_node):
    bad = bad_frames()["short data"]
    raw_node.pub.publish(bad)
    grey, _, _ = code_frame("flush")
    assert raw_node.send(image_msg(grey, "mono8")) is not None
    assert "skipped a frame" in raw_node.log()


class SlowReader:
    """A real qrreader.Reader that takes at least `delay` seconds per frame, like a big frame on a slow CPU."""

    def __init__(self, delay):
        self.delay, self.reader = delay, qrreader.Reader()
        self.backend_name, self.device_name = self.reader.backend_name, self.reader.device_name

    def decode(self, image):
        time.sleep(self.delay)
        return self.reader.decode(image)


@contextlib.contextmanager
def wired(node):
    """A publisher into an in-process node and its answers by header stamp, both connected; unregistered after."""
    pub = rospy.Publisher(node.sub.resolved_name, Image, queue_size=100)
    arrays = {}
    sub = rospy.Subscriber(node.pub.resolved_name, QRCodeArray,
                           lambda m: arrays.setdefault(m.header.stamp, m), queue_size=100)
    try:
        deadline = time.monotonic() + 20
        while not (pub.get_num_connections() and sub.get_num_connections()) and time.monotonic() < deadline:
            time.sleep(0.05)
        yield pub, arrays
    finally:
        sub.unregister()
        pub.unregister()


def test_frames_arriving_while_busy_are_dropped_but_the_newest_is_read(ros_node):
    """In this process (to count): 10 frames in 0.2 s while each takes 0.5 s to read."""
    node = QRReaderNode(dict(DEFAULTS, stats_period=0), reader=SlowReader(0.5))
    try:
        with wired(node) as (pub, arrays):
            grey, _, _ = code_frame("burst")
            frames = [image_msg(grey, "mono8") for _ in range(10)]
            for f in frames:
                pub.publish(f)
                time.sleep(0.02)
            deadline = time.monotonic() + 20
            while frames[-1].header.stamp not in arrays and time.monotonic() < deadline:
                time.sleep(0.05)
            assert frames[-1].header.stamp in arrays, "the newest frame was not read"
            assert [c.text for c in arrays[frames[-1].header.stamp].codes] == ["burst"]
            counts = dict(node.counts)
            assert counts["received"] == 10
            assert counts["dropped"] >= 5 and counts["processed"] + counts["dropped"] == 10, counts
            assert len(arrays) == counts["processed"]
    finally:
        node.sub.unregister()
        node.pub.unregister()


def test_two_workers_read_two_frames_at_once(ros_node, monkeypatch):
    """~workers 2: a second frame that arrives while the first is read does not wait for it (each takes 0.6 s
    here; one worker answers the second after ~1.2 s, two after ~0.6 s) and both are read right."""
    from qrreader.ros import node as node_module
    monkeypatch.setattr(node_module, "make_reader", lambda params: SlowReader(0.6))
    node = QRReaderNode(dict(DEFAULTS, stats_period=0, workers=2), reader=SlowReader(0.6))
    try:
        with wired(node) as (pub, arrays):
            texts = ["worker one", "worker two"]
            frames = [image_msg(code_frame(t)[0], "mono8") for t in texts]
            t0 = time.monotonic()
            answered = {}
            for f in frames:
                pub.publish(f)
                time.sleep(0.1)                     # the first is taken before the second arrives
            while len(answered) < 2 and time.monotonic() < t0 + 20:
                for f in frames:
                    if f.header.stamp in arrays and f.header.stamp not in answered:
                        answered[f.header.stamp] = time.monotonic() - t0
                time.sleep(0.01)
            assert [[c.text for c in arrays[f.header.stamp].codes] for f in frames] == [[t] for t in texts]
            assert max(answered.values()) < 1.05, answered    # one worker: >= 1.2 s
            assert node.counts["dropped"] == 0 and node.counts["processed"] == 2
    finally:
        node.sub.unregister()
        node.pub.unregister()


@pytest.mark.parametrize("fmt", ["jpg", "png"])
def test_compressed(compressed_node, fmt):
    text = f"compressed {fmt}"
    grey, corners, _ = code_frame(text)
    msg = compressed_msg(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), fmt)
    assert_one_code(compressed_node.send(msg), msg, text, corners, scale=6)


def test_compressed_garbage_is_skipped(compressed_node):
    bad = CompressedImage(format="jpeg", data=b"\xff\xd8 not a jpeg")
    bad.header = next_header()
    compressed_node.pub.publish(bad)
    grey, corners, _ = code_frame("after garbage")
    good = compressed_msg(grey, "png")
    assert_one_code(compressed_node.send(good), good, "after garbage", corners, scale=6)
    assert compressed_node.wait_for(bad.header.stamp, timeout=0.5) is None
    assert compressed_node.proc.poll() is None


def test_unusable_backend_stops_the_node_with_a_message(ros_node, tmp_path):
    """A device that does not exist: the node must exit non-zero and say why, not hang without output."""
    proc = subprocess.run(["rosrun", "qrreader", "qrreader_node", "__name:=qrreader_bad", "_backend:=opencl",
                           "_device:=no-such-opencl-device"], capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert "qrreader:" in proc.stderr + proc.stdout and "no-such-opencl-device" in proc.stderr + proc.stdout


def test_the_command_line_tools_run_from_the_workspace(tmp_path):
    """rosrun qrreader qrreader and qrreader_make_bag: the CLI and the bag tool where the user's workspace puts
    them (catkin_install_python's relays carry the set-up's interpreter)."""
    grey, _, _ = code_frame("from rosrun")
    png = tmp_path / "code.png"
    cv2.imwrite(str(png), grey)
    proc = subprocess.run(["rosrun", "qrreader", "qrreader", "--effort", "fast", str(png)], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "'from rosrun'" in proc.stdout
    bag = tmp_path / "one.bag"
    proc = subprocess.run(["rosrun", "qrreader", "qrreader_make_bag", str(png), "-o", str(bag)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0 and bag.stat().st_size > 0, proc.stderr[-2000:]
