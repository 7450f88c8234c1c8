"""Issue 7's rules without a master: repeat throttling, diagnostics levels, code sizes, TF frame names,
the camera model for raw and rectified images, and the pose maths on exact corners."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo

from qrreader import pose
from qrreader.ros import diagnostics
from qrreader.ros.barcode import RepeatThrottle
from qrreader.ros.node import odd_window


def test_throttle_follows_zbar_ros():
    t = RepeatThrottle(2.0)
    assert t.allow("a", 10.0)
    assert not t.allow("a", 11.0)          # within 2 s of its publication
    assert t.allow("b", 11.0)              # another payload is independent
    assert not t.allow("a", 12.0)          # seeing it again did not extend the 2 s ...
    assert t.allow("a", 12.01)             # ... so it is published 2 s after the first time
    assert not t.allow("a", 13.0)
    always = RepeatThrottle(0.0)
    assert all(always.allow("a", 1.0) for _ in range(3))


def _snap(t, **kw):
    return diagnostics.Snapshot(t=t, **kw)


def _eval(now, start, **kw):
    args = dict(backend="opencl", requested="auto", device="pthread-cpu", input_topic="/cam/image",
                wanted=True, camera_info="none received yet")
    args.update(kw)
    return diagnostics.evaluate(now, start, 0.05, **args)


def test_diagnostics_levels():
    start = _snap(0.0)
    ok = _eval(_snap(5.0, received=50, processed=45, dropped=5, latency_sum=1.0, latency_n=45), start)
    assert ok.level == diagnostics.OK and "9.0 of 10.0" in ok.message
    assert ok.values["input rate (Hz)"] == "10.00" and ok.values["processed rate (Hz)"] == "9.00"
    assert ok.values["latency mean (ms)"] == "22.2" and ok.values["OpenCL device"] == "pthread-cpu"
    most = _eval(_snap(5.0, received=50, processed=10, dropped=40), start)
    assert most.level == diagnostics.WARN and "dropping most frames" in most.message
    few = _eval(_snap(5.0, received=3, processed=1, dropped=2), start)      # too few frames to judge
    assert few.level == diagnostics.OK
    fallback = _eval(_snap(5.0, received=10, processed=10), start, backend="numpy", requested="auto")
    assert fallback.level == diagnostics.WARN and "NumPy" in fallback.message
    chosen = _eval(_snap(5.0, received=10, processed=10), start, backend="numpy", requested="numpy")
    assert chosen.level == diagnostics.OK
    idle = _eval(_snap(5.0, received=10, idle=10), start, wanted=False)
    assert idle.level == diagnostics.OK and idle.message.startswith("idle")
    unreadable = _eval(_snap(5.0, received=10, skipped=10), start)
    assert unreadable.level == diagnostics.WARN


def test_stats_window_slides():
    s = diagnostics.Stats(window_s=5.0)
    for t in range(0, 12):
        now, start, _ = s.snapshot(float(t), dict(received=10 * t))
    assert now.t == 11.0 and 5.0 <= now.t - start.t <= 6.0
    assert now.received - start.received == 10 * (now.t - start.t)


def test_code_sizes_first_full_match_else_default():
    sizes = pose.CodeSizes(0.1, {"dock_.*": 0.2, "shelf-[0-9]+": 0.05, ".*": 0.3})
    assert sizes("dock_7") == 0.2 and sizes("shelf-12") == 0.05
    assert sizes("shelf-12b") == 0.3                       # fullmatch: the catch-all, not shelf
    assert pose.CodeSizes(0.0, {}).any is False and pose.CodeSizes(0.0, {"x": 0.1}).any
    with pytest.raises(ValueError):
        pose.CodeSizes(0.1, {"(": 0.2})


def test_frame_names():
    assert pose.frame_names(["dock 7", "dock 7", "", "a/b"]) == ["qr_dock_7", "qr_dock_7_1", "qr_2", "qr_a_b"]
    assert pose.frame_names(["x", "y"], prefix="code", naming="index") == ["code0", "code1"]
    assert len(pose.frame_names(["z" * 500])[0]) == 3 + 64


def test_window_made_odd():
    assert [odd_window(w) for w in (0, 1, 2, 3, 40, 41, 255)] == [0, 3, 3, 3, 41, 41, 255]


def _info(K, D, P):
    info = CameraInfo(width=640, height=480, distortion_model="plumb_bob", K=list(K.ravel()), D=list(D),
                      P=list(P.ravel()))
    return info


def test_camera_model_raw_vs_rectified():
    K = np.array([[500.0, 0, 320], [0, 501.0, 240], [0, 0, 1]])
    P = np.array([[480.0, 0, 318, 0], [0, 480.0, 242, 0], [0, 0, 1, 0]])
    D = [-0.2, 0.05, 0, 0, 0]
    raw = pose.CameraModel.from_camera_info(_info(K, D, P))
    assert np.allclose(raw.K, K) and np.allclose(raw.D, D)
    rect = pose.CameraModel.from_camera_info(_info(K, D, P), rectified=True)
    assert np.allclose(rect.K, P[:, :3]) and not np.any(rect.D)
    with pytest.raises(ValueError):
        pose.CameraModel.from_camera_info(_info(np.zeros((3, 3)), D, P))   # uncalibrated
    assert raw.fits(640, 480) and not raw.fits(1280, 960)


@pytest.mark.parametrize("D", [np.zeros(5), np.array([-0.25, 0.08, 0.001, -0.0005, 0.0])])
def test_solve_on_exact_corners(D):
    """Exact projected corners (pixel-edge coordinates, as the reader gives them): the pose comes back to
    1e-6, the quaternion is the rotation, and the covariance grows with distance."""
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    cam = pose.CameraModel(K=K, D=D, width=640, height=480)
    R0, _ = cv2.Rodrigues(np.array([np.pi, 0, 0]))
    R1, _ = cv2.Rodrigues(np.radians([20.0, -30.0, 15.0]))
    rvec, _ = cv2.Rodrigues(R1 @ R0)
    sds = []
    for z in (0.5, 1.5):
        tvec = np.array([0.05, -0.02, z])
        img, _ = cv2.projectPoints(pose.object_points(0.2), rvec, tvec, K, D)
        p = pose.solve(img.reshape(4, 2) + 0.5, 0.2, cam)
        assert p is not None and np.allclose(p.tvec, tvec, atol=1e-6)
        assert np.allclose(pose.quaternion_to_rotation(p.quaternion), R1 @ R0, atol=1e-6)
        sds.append(np.sqrt(p.covariance[2, 2]))
    assert 0 < sds[0] < sds[1]


def test_quaternion_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(200):
        R, _ = cv2.Rodrigues(rng.normal(size=3) * 2)
        q = pose.rotation_to_quaternion(R)
        assert q[3] >= 0 and np.isclose(np.linalg.norm(q), 1)
        assert np.allclose(pose.quaternion_to_rotation(q), R, atol=1e-9)


@pytest.mark.parametrize("inverted", [False, True])
def test_refine_corners_recovers_the_outer_corners(inverted):
    """A code warped into a frame (corners known), given corners 2 px off: the edge fit finds the true
    corners to a fraction of a pixel, for dark-on-light and light-on-dark codes."""
    import segno

    m = np.array([list(r) for r in segno.make("refine", error="m", micro=False).matrix], np.uint8)
    n, q, s = m.shape[0], 4, 8
    code = np.kron(np.pad(1 - m, q, constant_values=1), np.ones((s, s), np.uint8)) * 255
    if inverted:
        code = 255 - code
    truth = np.array([[210.3, 130.8], [418.6, 150.2], [401.1, 352.7], [195.4, 331.9]])
    a, b = q * s - 0.5, (q + n) * s - 0.5
    M = cv2.getPerspectiveTransform(np.float32([[a, a], [b, a], [b, b], [a, b]]), truth.astype(np.float32))
    frame = cv2.warpPerspective(code, M, (640, 480), flags=cv2.INTER_LINEAR, borderValue=0 if inverted else 255)
    cam = pose.CameraModel(K=np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]]), D=np.zeros(5),
                           width=640, height=480)
    off = truth + np.array([[1.5, -1.0], [-2.0, 1.0], [2.0, 2.0], [-1.0, -2.0]])
    refined = pose.refine_corners(frame, off, n, inverted, cam)
    assert refined is not None
    assert np.abs(refined - truth).max() < 0.3, (refined - truth).round(2)
