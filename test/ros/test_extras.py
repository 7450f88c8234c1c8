"""Issue 7, end to end with a real roscore and real node processes: pose from camera_info and TF frames,
debug image, rviz markers, the zbar_ros `barcode` topic and its throttling, lazy processing,
diagnostics and dynamic_reconfigure."""
from __future__ import annotations

import subprocess
import threading
import time

import cv2
import numpy as np
import pytest
import rospy
import segno
from cv_bridge import CvBridge
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header, String

from conftest import THOROUGH, _stop
from qrreader.msg import QRCodeArray
from qrreader.pose import quaternion_to_rotation

BRIDGE = CvBridge()
W, H = 800, 600
K = np.array([[700.0, 0.0, 399.7], [0.0, 702.0, 300.2], [0.0, 0.0, 1.0]])
D_RAW = np.array([-0.22, 0.07, 0.0008, -0.0004, 0.0])        # a wide-angle lens, plumb_bob
FRAME = "cam_optical"


# ---- helpers ----------------------------------------------------------------------------------------
class Node:
    """A node process (qrreader_node or barcode_reader_node) in namespace `ns` with its topics remapped
    there: <ns>/image, <ns>/camera_info (the default: beside the image), <ns>/qr_codes, <ns>/barcode."""

    def __init__(self, ns, log_path, params, node_type="qrreader_node"):
        self.ns, self.log_path = ns, log_path
        self.name = f"{ns}/reader"
        args = ["__ns:=" + ns, "__name:=reader", "image:=image", "qr_codes:=qr_codes"] + \
            [f"_{k}:={v}" for k, v in dict(THOROUGH, **params).items()]
        self._log = open(log_path, "w")
        self.proc = subprocess.Popen(["rosrun", "qrreader", node_type, *args], stdout=self._log,
                                     stderr=subprocess.STDOUT, start_new_session=True)
        self.image_pub = rospy.Publisher(f"{ns}/image", Image, queue_size=10)
        self.info_pub = rospy.Publisher(f"{ns}/camera_info", CameraInfo, queue_size=10, latch=True)
        self._subs = []
        # ready: its dynamic_reconfigure service exists (made last)
        self.wait(lambda: self._registered(f"{self.name}/set_parameters"), 90, "did not start")

    @staticmethod
    def _registered(service):
        import rosgraph
        try:
            rosgraph.Master("/qrreader_test").lookupService(service)
            return True
        except Exception:
            return False

    def wait(self, cond, timeout, what):
        deadline = time.monotonic() + timeout
        while not cond():
            if self.proc.poll() is not None:
                raise RuntimeError(f"node {self.ns} exited:\n{self.log()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"node {self.ns}: {what} within {timeout} s\n{self.log()[-3000:]}")
            time.sleep(0.05)

    def collect(self, topic, msg_type):
        c = Collector(topic, msg_type)
        self._subs.append(c)
        return c

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self):
        for c in self._subs:
            c.close()
        self.image_pub.unregister()
        self.info_pub.unregister()
        _stop(self.proc)
        self._log.close()


class Collector:
    """Every message on a topic, and waiting for one that satisfies a condition."""

    def __init__(self, topic, msg_type):
        self.msgs, self._cond = [], threading.Condition()
        self.sub = rospy.Subscriber(topic, msg_type, self._on, queue_size=100)

    def _on(self, msg):
        with self._cond:
            self.msgs.append(msg)
            self._cond.notify_all()

    def wait_for(self, pred=lambda m: True, timeout=20.0):
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for m in self.msgs:
                    if pred(m):
                        return m
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)

    def connected(self):
        return self.sub.get_num_connections() > 0

    def close(self):
        self.sub.unregister()


def header():
    return Header(stamp=rospy.Time.now(), frame_id=FRAME)


def camera_info(D=D_RAW):
    info = CameraInfo(width=W, height=H, distortion_model="plumb_bob")
    info.header.frame_id = FRAME
    info.K = K.ravel().tolist()
    info.D = list(D)
    info.R = np.eye(3).ravel().tolist()
    info.P = np.c_[K, np.zeros(3)].ravel().tolist()
    return info


def facing(rx, ry, rz=0.0):
    """Rodrigues vector of a code that faces the camera (its z towards it), then turned by rx, ry, rz
    (degrees, about the camera's axes)."""
    R0, _ = cv2.Rodrigues(np.array([np.pi, 0.0, 0.0]))
    R1, _ = cv2.Rodrigues(np.radians([rx, ry, rz]))
    rv, _ = cv2.Rodrigues(R1 @ R0)
    return rv.ravel()


def render(text, side, rvec, tvec, D=D_RAW, scale=8):
    """A grey WxH frame showing a segno code of `side` metres at pose (rvec, tvec) through the camera
    K, D: the code's 4 outer corners projected with cv2.projectPoints, the code warped onto them with
    getPerspectiveTransform / warpPerspective, then the lens distortion applied with a remap."""
    qr = segno.make(text, error="m", micro=False)
    m = np.array([list(r) for r in qr.matrix], np.uint8)
    n, q = m.shape[0], 4
    code = np.kron(np.pad(1 - m, q, constant_values=1), np.ones((scale, scale), np.uint8)) * 255
    h = side / 2
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]])
    ideal, _ = cv2.projectPoints(obj, rvec, tvec, K, np.zeros(5))
    a, b = q * scale - 0.5, (q + n) * scale - 0.5          # the code's outer corners, pixel centres
    src = np.float32([[a, a], [b, a], [b, b], [a, b]])
    M = cv2.getPerspectiveTransform(src, ideal.reshape(4, 2).astype(np.float32))
    undistorted = cv2.warpPerspective(code, M, (W, H), flags=cv2.INTER_LINEAR, borderValue=190)
    if not np.any(D):
        return undistorted
    xs, ys = np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32))
    pix = np.stack([xs.ravel(), ys.ravel()], 1).reshape(-1, 1, 2)
    und = cv2.undistortPoints(pix, K, D, P=K).reshape(H, W, 2)
    return cv2.remap(undistorted, und[..., 0], und[..., 1], cv2.INTER_LINEAR, borderValue=190)


def image_msg(grey):
    msg = BRIDGE.cv2_to_imgmsg(grey, "mono8")
    msg.header = header()
    return msg


def rotation_error_deg(R_true, R):
    return float(np.degrees(np.arccos(np.clip((np.trace(R_true.T @ R) - 1) / 2, -1, 1))))


def status_of(array, node_name):
    for s in array.status:
        if s.name.startswith(node_name.lstrip("/") + ":"):
            return s
    return None


def values(status):
    return {kv.key: kv.value for kv in status.values}


# ---- the pose node: camera_info, TF, barcode (throttled), debug image, markers ------------------------
@pytest.fixture(scope="module")
def pose_node(ros_node, tmp_path_factory):
    node = Node("/pose", tmp_path_factory.mktemp("pose") / "node.log", {
        "code_size": 0.16, "code_sizes": '{"big_.*": 0.24}', "publish_barcode": "true",
        "throttle_repeated_barcodes": 3.0, "publish_markers": "true", "stats_period": 0, "backend": "numpy"})
    node.arrays = node.collect(f"{node.ns}/qr_codes", QRCodeArray)
    node.wait(lambda: node.image_pub.get_num_connections() and node.info_pub.get_num_connections()
              and node.arrays.connected(), 30, "did not connect")
    yield node
    node.stop()


def send(node, grey, timeout=30.0):
    msg = image_msg(grey)
    node.image_pub.publish(msg)
    out = node.arrays.wait_for(lambda a: a.header.stamp == msg.header.stamp, timeout)
    assert out is not None, f"no QRCodeArray for the frame\n{node.log()[-2000:]}"
    return msg, out


POSES = {
    "tilted 30 deg, 0.55 m": ("pose tilted", 0.16, facing(20, -25, 10), np.array([0.04, -0.03, 0.55])),
    "turned 150 deg, off-centre": ("pose turned", 0.16, facing(-15, 25, 150), np.array([-0.08, 0.05, 0.6])),
    "big_ pattern: 0.24 m code": ("big_dock_3", 0.24, facing(30, 10, -40), np.array([0.02, 0.04, 0.8])),
}


@pytest.mark.parametrize("case", list(POSES))
def test_pose_from_camera_info_and_tf_frame(pose_node, case):
    import tf2_ros
    from tf2_msgs.msg import TFMessage

    text, side, rvec, tvec = POSES[case]
    pose_node.info_pub.publish(camera_info())
    tf_raw = pose_node.collect("/tf", TFMessage)
    buf = tf2_ros.Buffer()
    listener = tf2_ros.TransformListener(buf)
    pose_node.wait(lambda: tf_raw.connected(), 20, "no /tf connection")
    time.sleep(0.3)  # the latched camera_info
    msg, out = send(pose_node, render(text, side, rvec, tvec))
    assert [c.text for c in out.codes] == [text]
    code = out.codes[0]
    assert code.pose_valid, pose_node.log()[-2000:]
    assert code.side_length == pytest.approx(side)
    p, q = code.pose.pose.position, code.pose.pose.orientation
    t = np.array([p.x, p.y, p.z])
    R = quaternion_to_rotation([q.x, q.y, q.z, q.w])
    R_true, _ = cv2.Rodrigues(rvec)
    dist_err = np.linalg.norm(t - tvec) / np.linalg.norm(tvec)
    rot_err = rotation_error_deg(R_true, R)
    print(f"\n{case}: translation error {100 * dist_err:.3f} %, rotation error {rot_err:.3f} deg")
    assert dist_err < 0.01, f"translation {t.round(4)} vs {tvec}: {100 * dist_err:.2f} % of the distance"
    assert rot_err < 1.0, f"rotation off by {rot_err:.2f} deg"
    # the corners published with a pose are those it was fitted to, refined (pixel edges: +0.5 from centres)
    truth, _ = cv2.projectPoints(np.array([[-side / 2, side / 2, 0], [side / 2, side / 2, 0], [side / 2, -side / 2, 0],
                                           [-side / 2, -side / 2, 0]]), rvec, tvec, K, D_RAW)
    got = np.array([[c.x, c.y] for c in code.corners])
    assert np.abs(got - (truth.reshape(4, 2) + 0.5)).max() < 0.5, got - truth.reshape(4, 2) - 0.5
    cov = np.array(code.pose.covariance).reshape(6, 6)
    assert np.all(np.diag(cov) > 0) and np.allclose(cov, cov.T)
    assert np.sqrt(cov[2, 2]) < 0.02              # depth uncertainty: centimetres at most here
    assert code.child_frame_id == "pose/reader/qr_" + text.replace(" ", "_")   # node-name scope; [A-Za-z0-9_]

    # TF: the raw /tf message (parent, child, stamp) and a tf2 listener's lookup at the image stamp
    tf_msg = tf_raw.wait_for(lambda m: any(tr.child_frame_id == code.child_frame_id
                                           and tr.header.stamp == msg.header.stamp for tr in m.transforms))
    assert tf_msg is not None, "no /tf message for the code"
    tr = next(tr for tr in tf_msg.transforms if tr.child_frame_id == code.child_frame_id)
    assert tr.header.frame_id == FRAME
    looked = buf.lookup_transform(FRAME, code.child_frame_id, msg.header.stamp, rospy.Duration(10))
    assert abs((looked.header.stamp - msg.header.stamp).to_sec()) < 1e-6   # tf2_py keeps stamps as doubles
    lt = looked.transform.translation
    assert np.allclose([lt.x, lt.y, lt.z], t, atol=1e-9)
    listener.unregister()
    tf_raw.close()


def test_barcode_topic_throttles_repeated_payloads(pose_node):
    """throttle_repeated_barcodes 3 s: a payload again within 3 s of its publication is not published,
    another payload is; 3 s after its publication the first is published again."""
    barcodes = pose_node.collect(f"{pose_node.ns}/barcode", String)
    pose_node.wait(barcodes.connected, 20, "barcode not connected")
    a = render("throttle A", 0.16, facing(10, 10), np.array([0.0, 0.0, 0.6]), D=np.zeros(5))
    b = render("throttle B", 0.16, facing(-10, 5), np.array([0.0, 0.0, 0.6]), D=np.zeros(5))
    t0 = time.monotonic()
    send(pose_node, a)                   # published at the node between t0 and t1
    t1 = time.monotonic()
    for frame in (a, b, a):
        send(pose_node, frame)
    assert time.monotonic() - t0 < 3.0, "the machine is too slow for this test's timing"
    time.sleep(max(0.0, t1 + 3.2 - time.monotonic()))
    send(pose_node, a)
    time.sleep(0.5)
    assert [m.data for m in barcodes.msgs] == ["throttle A", "throttle B", "throttle A"]


def test_debug_image_only_while_subscribed(pose_node):
    frame = render("debug me", 0.16, facing(15, -10), np.array([0.0, 0.0, 0.5]), D=np.zeros(5))
    diags = Collector("/diagnostics", DiagnosticArray)

    def debug_count():
        st = diags.wait_for(lambda a: status_of(a, pose_node.name) is not None and a.header.stamp > since)
        return int(values(status_of(st, pose_node.name))["debug images drawn"])

    send(pose_node, frame)
    since = rospy.Time.now()
    assert debug_count() == 0, "a debug image was drawn without a subscriber"
    debug = pose_node.collect(f"{pose_node.name}/debug_image", Image)
    pose_node.wait(debug.connected, 20, "debug_image not connected")
    msg, out = send(pose_node, frame)
    img_msg = debug.wait_for(lambda m: m.header.stamp == msg.header.stamp)
    assert img_msg is not None and img_msg.encoding == "bgr8" and (img_msg.width, img_msg.height) == (W, H)
    assert img_msg.header.frame_id == FRAME
    img = BRIDGE.imgmsg_to_cv2(img_msg, "bgr8")
    green = (img[..., 1] > 200) & (img[..., 0] < 80) & (img[..., 2] < 80)
    assert green.sum() > 200, "no quad drawn"
    since = rospy.Time.now()
    assert debug_count() >= 1
    debug.close()
    diags.close()


def test_markers_for_codes_with_a_pose(pose_node):
    from visualization_msgs.msg import Marker, MarkerArray

    markers = pose_node.collect(f"{pose_node.name}/markers", MarkerArray)
    pose_node.wait(markers.connected, 20, "markers not connected")
    pose_node.info_pub.publish(camera_info(np.zeros(5)))
    time.sleep(0.3)
    msg, out = send(pose_node, render("marker", 0.16, facing(10, 20), np.array([0.0, 0.0, 0.6]), D=np.zeros(5)))
    ma = markers.wait_for(lambda m: m.markers and m.markers[0].header.stamp == msg.header.stamp)
    assert ma is not None
    kinds = [(m.action, m.type) for m in ma.markers]
    assert kinds[0][0] == Marker.DELETEALL
    assert (Marker.ADD, Marker.CUBE) in kinds and (Marker.ADD, Marker.TEXT_VIEW_FACING) in kinds
    cube = next(m for m in ma.markers if m.type == Marker.CUBE)
    assert cube.header.frame_id == FRAME and cube.pose == out.codes[0].pose.pose
    assert cube.scale.x == pytest.approx(0.16)
    assert next(m for m in ma.markers if m.type == Marker.TEXT_VIEW_FACING).text == "marker"


# ---- lazy processing, diagnostics and their warnings, dynamic_reconfigure -----------------------------
@pytest.fixture(scope="module")
def lazy_node(ros_node, tmp_path_factory):
    """A node whose OpenCL device does not exist: backend auto falls back to NumPy. code_size is set but
    no camera_info ever comes."""
    node = Node("/lazy", tmp_path_factory.mktemp("lazy") / "node.log",
                {"device": "no-such-opencl-device", "code_size": 0.1, "stats_period": 0})
    node.wait(lambda: node.image_pub.get_num_connections(), 30, "did not subscribe the image")
    yield node
    node.stop()


def latest_status(diags, node, pred=lambda s: True, timeout=20.0):
    since = rospy.Time.now()
    arr = diags.wait_for(lambda a: a.header.stamp > since and status_of(a, node.name) is not None
                         and pred(status_of(a, node.name)), timeout)
    assert arr is not None, f"no matching diagnostics from {node.name}\n{node.log()[-2000:]}"
    return status_of(arr, node.name)


def test_lazy_no_processing_without_subscribers_then_resume(lazy_node):
    diags = lazy_node.collect("/diagnostics", DiagnosticArray)
    frame = render("lazy", 0.1, facing(0, 10), np.array([0.0, 0.0, 0.5]), D=np.zeros(5))
    for _ in range(3):
        lazy_node.image_pub.publish(image_msg(frame))
        time.sleep(0.1)
    st = latest_status(diags, lazy_node, lambda s: int(values(s)["frames ignored (no subscribers)"]) >= 3)
    v = values(st)
    assert v["frames processed"] == "0" and v["subscribers"].startswith("none")
    arrays = lazy_node.collect(f"{lazy_node.ns}/qr_codes", QRCodeArray)
    lazy_node.wait(arrays.connected, 20, "qr_codes not connected")
    msg = image_msg(frame)
    lazy_node.image_pub.publish(msg)
    out = arrays.wait_for(lambda a: a.header.stamp == msg.header.stamp, 30)
    assert out is not None and [c.text for c in out.codes] == ["lazy"]
    assert not out.codes[0].pose_valid                       # no camera_info: no pose ...
    said = [line for line in lazy_node.log().splitlines() if "camera_info" in line and ("WARN" in line or "ERROR" in line)]
    assert said == [], said                                  # ... and no complaint about it


def test_diagnostics_content_fallback_warning_and_reconfigure(lazy_node):
    """An OpenCL device named that does not open is a WARN (the node reads on the CPU backend) with
    backend/device/rates/latency; dynamic_reconfigure to backend numpy (requested: the device is not used) makes
    it OK; window and C change at run time (window made odd); an
    impossible backend is refused and the old values are kept."""
    from dynamic_reconfigure.client import Client

    diags = lazy_node.collect("/diagnostics", DiagnosticArray)
    arrays = lazy_node.collect(f"{lazy_node.ns}/qr_codes", QRCodeArray)
    lazy_node.wait(arrays.connected, 20, "qr_codes not connected")
    for _ in range(3):
        lazy_node.image_pub.publish(image_msg(render("diag", 0.1, facing(5, 5), np.array([0, 0, 0.5]), D=np.zeros(5))))
        time.sleep(0.2)
    st = latest_status(diags, lazy_node, lambda s: int(values(s)["frames processed"]) >= 1)
    v = values(st)
    assert st.level == 1 and "unavailable: reading on the cpu backend" in st.message, st.message
    assert v["backend"] == "cpu" and v["backend requested"] == "auto" and v["OpenCL device"] == "none"
    for key in ("input rate (Hz)", "processed rate (Hz)", "dropped rate (Hz)", "frames dropped (a newer one arrived)",
                "latency mean (ms)", "latency max (ms)", "decode time mean (ms)"):
        assert key in v
    assert float(v["latency mean (ms)"]) > 0
    assert v["camera_info"] == "none received yet"

    client = Client(lazy_node.name, timeout=30)
    cfg = client.update_configuration({"backend": "numpy", "window": 40, "C": 7})
    assert (cfg["backend"], cfg["window"], cfg["C"]) == ("numpy", 41, 7)
    assert rospy.get_param(f"{lazy_node.name}/window") == 41
    st = latest_status(diags, lazy_node, lambda s: values(s)["backend requested"] == "numpy")
    assert st.level == 0, st.message
    cfg = client.update_configuration({"backend": "opencl"})    # the device does not exist
    assert cfg["backend"] == "numpy" and cfg["window"] == 41
    assert "cannot reconfigure" in lazy_node.log()
    msg = image_msg(render("after reconfigure", 0.1, facing(5, 5), np.array([0, 0, 0.5]), D=np.zeros(5)))
    lazy_node.image_pub.publish(msg)
    out = arrays.wait_for(lambda a: a.header.stamp == msg.header.stamp, 30)
    assert out is not None and [c.text for c in out.codes] == ["after reconfigure"]
    client.close()


# ---- zbar_ros drop-in ----------------------------------------------------------------------------------
def test_barcode_reader_node_is_a_zbar_ros_drop_in(ros_node, tmp_path):
    """type barcode_reader_node: `image` in, `barcode` out, image unsubscribed while nobody listens
    (as zbar_ros does); throttle_repeated_barcodes 0 publishes every reading."""
    node = Node("/zbar", tmp_path / "node.log", {"stats_period": 0}, node_type="barcode_reader_node")
    try:
        time.sleep(1.0)
        assert node.image_pub.get_num_connections() == 0, "subscribed to the image without a barcode listener"
        barcodes = node.collect(f"{node.ns}/barcode", String)
        node.wait(lambda: node.image_pub.get_num_connections() > 0, 20, "did not subscribe the image")
        frame = render("zbar drop-in", 0.1, facing(5, 5), np.array([0, 0, 0.5]), D=np.zeros(5))
        for n in (1, 2):
            node.image_pub.publish(image_msg(frame))
            assert barcodes.wait_for(lambda m: len(barcodes.msgs) >= n, 30) is not None
        assert [m.data for m in barcodes.msgs] == ["zbar drop-in"] * 2
        barcodes.close()
        node.wait(lambda: node.image_pub.get_num_connections() == 0, 20, "did not unsubscribe the image")
    finally:
        node.stop()
