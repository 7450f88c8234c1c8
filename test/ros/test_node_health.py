"""Issue 16, the node half, end to end (real roscore, real node processes or a node object in this process):
distinct TF frames of two nodes, ~image_transport, diagnostics for a silent camera and a wrong image type,
~max_rate, and the count of frames the reader cut short."""
from __future__ import annotations

import subprocess
import threading
import time
import types

import numpy as np
import pytest
import rospy
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Header

import qrreader
from qrreader.msg import QRCodeArray
from qrreader.ros.node import DEFAULTS, QRReaderNode
from qrreader.ros.posing import frame_scope

from test_extras import Collector, Node, camera_info, facing, image_msg, latest_status, render, values
from test_node import code_frame, compressed_msg, next_header, wired


def test_two_nodes_in_two_namespaces_publish_distinct_tf_frames(ros_node, tmp_path):
    """The same code seen by two cameras: each node publishes its own child frame under its own camera's
    frame (before: both published qr_<payload>, whose parent then flipped between the cameras)."""
    from tf2_msgs.msg import TFMessage

    nodes = [Node(ns, tmp_path / f"{ns[1:]}.log", {"code_size": 0.16, "stats_period": 0, "backend": "numpy"})
             for ns in ("/left", "/right")]
    tf_raw = Collector("/tf", TFMessage)
    try:
        for node in nodes:
            node.arrays = node.collect(f"{node.ns}/qr_codes", QRCodeArray)
            node.wait(lambda: node.image_pub.get_num_connections() and node.info_pub.get_num_connections()
                      and node.arrays.connected(), 30, "did not connect")
        children = {}
        for node, tilt in zip(nodes, (15, -15)):
            frame_id = node.ns[1:] + "_optical"
            info = camera_info(np.zeros(5))
            info.header.frame_id = frame_id
            node.info_pub.publish(info)
            time.sleep(0.3)
            msg = image_msg(render("dock 7", 0.16, facing(tilt, 10), np.array([0.0, 0.0, 0.6]), D=np.zeros(5)))
            msg.header.frame_id = frame_id
            node.image_pub.publish(msg)
            out = node.arrays.wait_for(lambda a: a.header.stamp == msg.header.stamp, 30)
            assert out is not None and out.codes and out.codes[0].pose_valid, node.log()[-2000:]
            children[frame_id] = out.codes[0].child_frame_id
        assert children == {"left_optical": "left/reader/qr_dock_7", "right_optical": "right/reader/qr_dock_7"}
        for parent, child in children.items():
            got = tf_raw.wait_for(lambda m: any(t.child_frame_id == child for t in m.transforms))
            assert got is not None, f"no /tf for {child}"
        parents = {t.child_frame_id: set() for m in tf_raw.msgs for t in m.transforms}
        for m in tf_raw.msgs:
            for t in m.transforms:
                parents[t.child_frame_id].add(t.header.frame_id)
        assert parents["left/reader/qr_dock_7"] == {"left_optical"}
        assert parents["right/reader/qr_dock_7"] == {"right_optical"}
    finally:
        tf_raw.close()
        for node in nodes:
            node.stop()


def test_tf_frame_scopes():
    node = types.SimpleNamespace(params={"tf_frame_scope": "frame"}, tf_scope="")
    assert frame_scope(node, Header(frame_id="/cam_left_optical")) == "cam_left_optical/"
    assert frame_scope(node, Header(frame_id="")) == ""
    node = types.SimpleNamespace(params={"tf_frame_scope": "node"}, tf_scope="left/qrreader/")
    assert frame_scope(node, Header(frame_id="cam")) == "left/qrreader/"


@pytest.fixture(scope="module")
def transport_node(ros_node, tmp_path_factory):
    from conftest import NodeProcess
    node = NodeProcess("/itc", tmp_path_factory.mktemp("itc") / "node.log", compressed=True,
                       params={"image_transport": "compressed", "backend": "numpy"})
    yield node
    node.stop()


def test_image_transport_compressed_reads_image_compressed(transport_node):
    """`_image_transport:=compressed` (not ~compressed): the node reads <image>/compressed."""
    grey, _, _ = code_frame("via image_transport")
    msg = compressed_msg(grey, "png")
    out = transport_node.send(msg)
    assert out is not None and [c.text for c in out.codes] == ["via image_transport"]
    assert "reading /itc/image/compressed (sensor_msgs/CompressedImage)" in transport_node.log()


def test_unknown_image_transport_stops_the_node_with_a_message(ros_node):
    proc = subprocess.run(["rosrun", "qrreader", "qrreader_node", "__name:=qrreader_theora",
                           "_image_transport:=theora", "_backend:=numpy"], capture_output=True, text=True,
                          timeout=60)
    said = proc.stderr + proc.stdout
    assert proc.returncode != 0 and "~image_transport must be 'raw' or 'compressed', got 'theora'" in said


def test_silent_camera_warns_and_a_wrong_image_type_is_an_error(ros_node, tmp_path):
    node = Node("/health", tmp_path / "node.log", {"frame_timeout": 1.0, "stats_period": 0, "backend": "numpy"})
    diags = node.collect("/diagnostics", DiagnosticArray)
    try:
        arrays = node.collect(f"{node.ns}/qr_codes", QRCodeArray)     # somebody listens
        node.wait(arrays.connected, 20, "qr_codes not connected")
        st = latest_status(diags, node, lambda s: s.level == 1)
        assert "no frame on /health/image for" in st.message, st.message
        frame = render("alive", 0.1, facing(5, 5), np.array([0, 0, 0.5]), D=np.zeros(5))
        stop = threading.Event()

        def camera():                                                 # a live camera at 5 Hz
            while not stop.is_set():
                node.image_pub.publish(image_msg(frame))
                stop.wait(0.2)

        live = threading.Thread(target=camera)
        live.start()
        try:
            st = latest_status(diags, node, lambda s: s.level == 0)
        finally:
            stop.set()
            live.join()
        assert st.message.startswith("reading"), st.message
        node.image_pub.unregister()                                   # now a camera of the wrong type
        wrong = rospy.Publisher(f"{node.ns}/image", CompressedImage, queue_size=1)
        st = latest_status(diags, node, lambda s: s.level == 2)
        assert st.message.startswith("/health/image is sensor_msgs/CompressedImage, the node reads "
                                     "sensor_msgs/Image"), st.message
        assert values(st)["input topic type"] == "sensor_msgs/CompressedImage"
        wrong.unregister()
    finally:
        node.stop()


class StubStatsReader:
    """A real reader whose FrameStats says the deadline cut the frame short (the reader gets a deadline
    with issue 14; until then cut_short is always False)."""

    def __init__(self):
        self.reader = qrreader.Reader(backend="numpy")
        self.backend_name, self.device_name = self.reader.backend_name, self.reader.device_name
        self.last_stats = None

    def decode(self, image):
        codes = self.reader.decode(image)
        self.last_stats = types.SimpleNamespace(cut_short=image.shape[0] > 100)
        return codes


def _stop_in_process(node):
    node.sub.unregister()
    node.pub.unregister()


def test_frames_cut_short_are_counted_and_reported(ros_node):
    from diagnostic_updater import DiagnosticStatusWrapper

    node = QRReaderNode(dict(DEFAULTS, stats_period=0, lazy=False), reader=StubStatsReader())
    try:
        grey, _, _ = code_frame("cut short")
        for _ in range(2):
            msg = Image(height=grey.shape[0], width=grey.shape[1], encoding="mono8", step=grey.shape[1],
                        data=grey.tobytes(), header=next_header())
            node.process(msg)
        assert node.counts["cut_short"] == 2 and node.counts["processed"] == 2
        st = node._diagnose(DiagnosticStatusWrapper())
        assert {kv.key: kv.value for kv in st.values}["frames cut short (deadline)"] == "2"
    finally:
        _stop_in_process(node)


def test_max_rate_skips_and_counts_the_frames_beyond_it(ros_node):
    """30 frames at 30 Hz into a node with max_rate 10: about 10 read, the rest counted as over max_rate."""
    node = QRReaderNode(dict(DEFAULTS, stats_period=0, max_rate=10.0), reader=qrreader.Reader(backend="numpy"))
    try:
        with wired(node) as (pub, arrays):
            grey, _, _ = code_frame("limited", scale=3, size=(320, 240), at=(40, 40))
            t0 = time.monotonic()
            for i in range(30):
                msg = Image(height=240, width=320, encoding="mono8", step=320, data=grey.tobytes(), header=next_header())
                pub.publish(msg)
                time.sleep(max(0.0, t0 + (i + 1) / 30.0 - time.monotonic()))
            deadline = time.monotonic() + 10
            while node.counts["received"] < 30 and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(0.5)
            c = dict(node.counts)
            assert c["received"] == 30, c
            assert 7 <= c["processed"] <= 12 and 18 <= c["limited"] <= 23, c
            assert c["processed"] + c["dropped"] + c["limited"] == 30, c
            assert len(arrays) == c["processed"]
    finally:
        _stop_in_process(node)


def test_the_upkeep_reads_of_the_node_only_its_declared_interface_and_the_node_sets_all_of_it(ros_node):
    """ros/upkeep.py's Upkeep declares what it uses of the node (issue 29: ~15 attributes read implicitly)."""
    import ast
    import inspect

    from qrreader.ros import upkeep

    tree = ast.parse(inspect.getsource(upkeep))
    used = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)
            and n.value.id == "self"}
    own = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store)
           and isinstance(n.value, ast.Name) and n.value.id == "self"
           and n.attr not in upkeep.Upkeep.__annotations__}
    own |= {name for name, v in vars(upkeep.Upkeep).items() if callable(v)}
    assert used - own - set(upkeep.Upkeep.__annotations__) == set()
    node = QRReaderNode(dict(DEFAULTS, stats_period=0, lazy=False), reader=StubStatsReader())
    try:
        assert [name for name in upkeep.Upkeep.__annotations__ if not hasattr(node, name)] == []
        assert node.wanted() in (True, False)
    finally:
        _stop_in_process(node)


def test_the_stats_line_reads_and_resets_the_counters_under_their_lock(ros_node):
    """ros/upkeep.py _log_stats: the workers add to counts and _decode_s under _count_lock, so the stats line
    takes it too (issue 29: it read and reset them without it, losing a worker's decode time)."""
    node = QRReaderNode(dict(DEFAULTS, stats_period=3600.0, lazy=False), reader=StubStatsReader())
    try:
        node._decode_s = 0.5
        with node._count_lock:
            line = threading.Thread(target=node._log_stats, args=(None,))
            line.start()
            line.join(0.3)
            assert line.is_alive() and node._decode_s == 0.5      # waiting for the lock, nothing reset
        line.join(5.0)
        assert not line.is_alive() and node._decode_s == 0.0
    finally:
        _stop_in_process(node)
