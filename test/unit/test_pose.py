"""qrreader.pose (moved from the node, issue 13): camera model, code sizes, TF names, solvePnP on exact
corners, the corner refinement, camera_info YAML files and the CLI's --camera-info poses."""
from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import segno

from qrreader import pose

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


def _info(K, D, P):
    """The fields of a sensor_msgs/CameraInfo that CameraModel reads (no ROS in the core's tests)."""
    return pose._Info(width=640, height=480, K=list(K.ravel()), D=list(D), P=list(P.ravel()),
                      distortion_model="plumb_bob", frame_id="")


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


# ---- the refinement on rendered codes (issue 16 item 5) ------------------------------------------------
W, H = 800, 600
K = np.array([[700.0, 0.0, 399.7], [0.0, 702.0, 300.2], [0.0, 0.0, 1.0]])


def facing(rx, ry, rz=0.0):
    """Rodrigues vector of a code facing the camera, then turned by rx, ry, rz degrees (camera axes)."""
    R0, _ = cv2.Rodrigues(np.array([np.pi, 0.0, 0.0]))
    R1, _ = cv2.Rodrigues(np.radians([rx, ry, rz]))
    rv, _ = cv2.Rodrigues(R1 @ R0)
    return rv.ravel()


def render_at_pose(text, side, rvec, tvec, scale=8, D=None, K=K, size=(W, H), supersample=1):
    """A grey frame of `size` showing a segno code of `side` metres at pose (rvec, tvec) through K and the
    lens distortion D (none by default), and its outer corners in the undistorted image, pixel-centre
    coordinates: test/ros/test_extras.py render()'s construction. supersample s: each pixel the mean of
    s x s point samples, as a sensor integrates the light over its pixel (one point sample a pixel leaves
    steps of up to 0.25 px along edges nearly square to the pixel grid: test_face_on_codes_tilted_1_to_3_degrees)."""
    width, height = size
    m = np.array([list(r) for r in segno.make(text, error="m", micro=False).matrix], np.uint8)
    n, q = m.shape[0], 4
    code = np.kron(np.pad(1 - m, q, constant_values=1), np.ones((scale, scale), np.uint8)) * 255
    ideal, _ = cv2.projectPoints(pose.object_points(side), rvec, tvec, K, np.zeros(5))
    a, b = q * scale - 0.5, (q + n) * scale - 0.5
    M = cv2.getPerspectiveTransform(np.float32([[a, a], [b, a], [b, b], [a, b]]),
                                    ((ideal.reshape(4, 2) + 0.5) * supersample - 0.5).astype(np.float32))
    frame = cv2.warpPerspective(code, M, (width * supersample, height * supersample), flags=cv2.INTER_LINEAR,
                                borderValue=190)
    if supersample > 1:
        frame = cv2.resize(frame, (width, height), interpolation=cv2.INTER_AREA)
    if D is not None:
        xs, ys = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
        und = cv2.undistortPoints(np.stack([xs.ravel(), ys.ravel()], 1).reshape(-1, 1, 2), K, D, P=K)
        und = und.reshape(height, width, 2)
        frame = cv2.remap(frame, und[..., 0], und[..., 1], cv2.INTER_LINEAR, borderValue=190)
    return frame, ideal.reshape(4, 2), n


# about 100 px codes (0.1 m at 0.7 m), tilted up to 45 degrees, turned; the case the issue measured first
TILTED = {
    "45 about x": ("tilt x 45", facing(45, 0, 0), [0.02, -0.01, 0.7]),
    "45 about y": ("tilt y 45", facing(0, 45, 0), [-0.03, 0.02, 0.7]),
    "30 x, 30 y, turned 20": ("tilt xy", facing(30, 30, 20), [0.0, 0.0, 0.68]),
    "40 x, -25 y, turned 150": ("turned 150", facing(40, -25, 150), [0.04, 0.03, 0.72]),
    "-35 x, 35 y, turned -70": ("turned -70", facing(-35, 35, -70), [-0.02, -0.04, 0.7]),
}


@pytest.mark.parametrize("case", list(TILTED))
def test_refined_corners_and_orientation_of_tilted_100px_codes(numpy_reader, case):
    """Every corner within 0.5 px of the truth, the fourth one too (it has no finder pattern: measured
    on the right and bottom borders), and the orientation within 0.5 degrees."""
    text, rvec, tvec = TILTED[case]
    frame, truth, n = render_at_pose(text, 0.1, rvec, np.array(tvec))
    side_px = max(np.linalg.norm(truth - np.roll(truth, 1, axis=0), axis=1))
    assert 80 < side_px < 125
    codes = numpy_reader.decode(frame)
    assert [c.text for c in codes] == [text]
    code = codes[0]
    cam = pose.CameraModel(K=K, D=np.zeros(5), width=W, height=H)
    refined = pose.refine_corners(frame, np.asarray(code.corners) - 0.5, n, code.inverted, cam)
    assert refined is not None
    err = np.linalg.norm(refined - truth, axis=1)
    found = pose.code_pose(code, 0.1, cam, frame)
    R_true, _ = cv2.Rodrigues(rvec)
    R = pose.quaternion_to_rotation(found.quaternion)
    rot = np.degrees(np.arccos(np.clip((np.trace(R_true.T @ R) - 1) / 2, -1, 1)))
    print(f"\n{case}: corner errors {err.round(2).tolist()} px (reader's fourth: "
          f"{np.linalg.norm(np.asarray(code.corners[2]) - 0.5 - truth[2]):.2f}), rotation {rot:.2f} deg")
    assert err.max() < 0.5, err.round(2)
    assert rot < 0.5


def _sweep(reader, seed, count, D=None, tilt_from=0.0, off_centre=(0.05, 0.04)):
    """(tilt, worst corner error px, orientation error deg) of `count` seeded ~100 px poses."""
    rng = np.random.default_rng(seed)
    cam = pose.CameraModel(K=K, D=np.zeros(5) if D is None else D, width=W, height=H)
    out = []
    for i in range(count):
        tilt, az = rng.uniform(tilt_from, 45), rng.uniform(0, 2 * np.pi)
        rvec = facing(tilt * np.cos(az), tilt * np.sin(az), rng.uniform(-180, 180))
        tvec = np.array([rng.uniform(-off_centre[0], off_centre[0]), rng.uniform(-off_centre[1], off_centre[1]),
                         rng.uniform(0.6, 0.75)])
        frame, truth, n = render_at_pose(f"sweep {i}", 0.1, rvec, tvec, D=D)
        codes = reader.decode(frame)
        assert [c.text for c in codes] == [f"sweep {i}"]
        code = codes[0]
        refined = pose.refine_corners(frame, np.asarray(code.corners) - 0.5, n, code.inverted, cam)
        R_true, _ = cv2.Rodrigues(rvec)
        R = pose.quaternion_to_rotation(pose.code_pose(code, 0.1, cam, frame).quaternion)
        rot = np.degrees(np.arccos(np.clip((np.trace(R_true.T @ R) - 1) / 2, -1, 1)))
        out.append((tilt, np.linalg.norm(refined - truth, axis=1).max(), rot))
    return out


def test_refinement_over_random_tilts_up_to_45_degrees(numpy_reader):
    """24 seeded poses, ~100 px codes tilted 0-45 degrees in any direction and turned: every refined
    corner within 0.5 px; the orientation within 0.5 degrees from 10 degrees of tilt on. Nearer to
    frontal a 100 px code's tilt is ill-conditioned (solvePnP IPPE's two-fold ambiguity: 0.1 px of corner
    error turns it by about a degree): there within 1.5 degrees (5 degrees before the four-edge fit)."""
    got = _sweep(numpy_reader, 5, 24)
    for tilt, corner, rot in got:
        assert corner < 0.5, (tilt, corner)
        assert rot < (0.5 if tilt >= 10 else 1.5), (tilt, rot)
    print(f"\nworst corner {max(g[1] for g in got):.2f} px, worst orientation {max(g[2] for g in got):.2f} deg")


def test_refinement_through_a_wide_angle_lens(numpy_reader):
    """The same through test_extras.py's wide-angle lens (plumb_bob), codes up to 15 cm off the axis,
    tilted 10-45 degrees: the edges are fitted in the undistorted image; corners within 0.75 px and the
    orientation within 1 degree (measured: 0.23 px, 0.41 degrees; the refinement before the four-edge fit,
    05b88c7, had a corner 1.0 px off and an orientation 1.75 degrees off here)."""
    got = _sweep(numpy_reader, 11, 12, D=np.array([-0.22, 0.07, 0.0008, -0.0004, 0.0]), tilt_from=10,
                 off_centre=(0.15, 0.1))
    for tilt, corner, rot in got:
        assert corner < 0.75 and rot < 1.0, (tilt, corner, rot)
    print(f"\nworst corner {max(g[1] for g in got):.2f} px, worst orientation {max(g[2] for g in got):.2f} deg")


@pytest.mark.parametrize("D", [None, np.array([-0.22, 0.07, 0.0008, -0.0004, 0.0])], ids=["pinhole", "wide angle"])
def test_pose_corners_are_the_refined_corners(numpy_reader, D):
    """Pose.corners: the corners the pose was fitted to, in the reader's convention (pixel edges of the raw
    image), nearer the true corners than the reader's on every tilted render; None without the image."""
    cam = pose.CameraModel(K=K, D=np.zeros(5) if D is None else D, width=W, height=H)
    for text, rvec, tvec in TILTED.values():
        frame, truth, n = render_at_pose(text, 0.1, rvec, np.array(tvec), D=D)
        truth = pose.distort(truth, cam)                     # the raw image's corners
        code = numpy_reader.decode(frame)[0]
        found = pose.code_pose(code, 0.1, cam, frame)
        assert found.corners.shape == (4, 2)
        refined = np.linalg.norm(found.corners - 0.5 - truth, axis=1).max()
        reader = np.linalg.norm(np.asarray(code.corners) - 0.5 - truth, axis=1).max()
        print(f"\n{text}: worst corner {refined:.2f} px (the reader's {reader:.2f})")
        assert refined < 0.5 and refined < reader, (refined, reader)
        assert pose.code_pose(code, 0.1, cam).corners is None


# ---- codes facing the camera (a dock marker square to it: no pose, or one 14 degrees off) ---------------
FACE_K = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
# lateral offsets (m) by distance: the (0.1, 0), (-0.12, 0.08) and (0, 0.15); at 0.3 m the 400 px
# code fills the frame and at 0.6 m (0, 0.15) leaves it, so smaller ones there
FACE_OFFSETS = {0.3: [(0.0, 0.0), (0.03, 0.0), (-0.03, 0.01), (0.0, 0.015)],
                0.6: [(0.0, 0.0), (0.1, 0.0), (-0.12, 0.08), (0.0, 0.1)],
                1.2: [(0.0, 0.0), (0.1, 0.0), (-0.12, 0.08), (0.0, 0.15)]}


def _rotation_error(rvec, quaternion) -> float:
    R_true, _ = cv2.Rodrigues(np.asarray(rvec, float))
    R = pose.quaternion_to_rotation(quaternion)
    return float(np.degrees(np.arccos(np.clip((np.trace(R_true.T @ R) - 1) / 2, -1, 1))))


def _face_on(reader, z, turns, supersample):
    """Failures (case, distance error %, orientation error deg; None: no pose) of 0.2 m codes at distance z
    and each offset, turned by each of `turns` (facing's degrees), and the worst distance and orientation
    errors; f = 600 px, 640x480."""
    cam = pose.CameraModel(K=FACE_K, D=np.zeros(5), width=640, height=480)
    bad, worst = [], [0.0, 0.0]
    for (x, y), turn in itertools.product(FACE_OFFSETS[z], turns):
        rvec, tvec = facing(*turn), np.array([x, y, z])
        text = f"dock {z} {x} {y} {turn}"
        frame, _, _ = render_at_pose(text, 0.2, rvec, tvec, K=FACE_K, size=(640, 480), supersample=supersample)
        codes = reader.decode(frame)
        assert [c.text for c in codes] == [text]
        found = pose.code_pose(codes[0], 0.2, cam, frame)
        if found is None:
            bad.append((text, None, None))
            continue
        dist = 100 * abs(np.linalg.norm(found.tvec) / np.linalg.norm(tvec) - 1)
        rot = _rotation_error(rvec, found.quaternion)
        worst = [max(worst[0], dist), max(worst[1], rot)]
        if not (dist < 0.25 and rot < 0.5):
            bad.append((text, round(dist, 3), round(rot, 2)))
    return bad, worst


@pytest.mark.parametrize("z", sorted(FACE_OFFSETS))
def test_face_on_codes(numpy_reader, z):
    """Codes square to the camera (the issue's render: one point sample a pixel), turned in their plane:
    a pose every time, its distance within 0.25 % and its orientation within 0.5 degrees."""
    turns = [(0, 0, 0), (0, 0, 90), (0, 0, 180)] + ([(0, 0, 30)] if z > 0.3 else [])   # 0.3 m: 30 leaves the frame
    bad, worst = _face_on(numpy_reader, z, turns, supersample=1)
    print(f"\nz {z}: worst distance {worst[0]:.3f} %, orientation {worst[1]:.2f} deg")
    assert not bad, bad


@pytest.mark.parametrize("z, supersample", [(0.3, 1), (0.6, 1), (0.3, 4), (0.6, 4), (1.2, 4)])
def test_face_on_codes_tilted_1_to_3_degrees(numpy_reader, z, supersample):
    """The same tilted 1-3 degrees. At 1.2 m a 0.5 degree tilt moves the 100 px code's corners by 0.04 px,
    less than the steps (up to 0.25 px) that one point sample a pixel leaves along edges nearly square to
    the pixel grid (up to 3.6 degrees there): at 1.2 m only as a sensor sees it, each pixel the mean of
    4x4 samples."""
    turns = [(1, 0, 0), (0, -2, 0), (2, 2, 0), (-3, 1, 0), (1, 1, 90), (2, 0, 180)]
    bad, worst = _face_on(numpy_reader, z, turns + ([(0, 3, -20)] if z > 0.3 else []), supersample)
    print(f"\nz {z}, {supersample}x{supersample} samples a pixel: worst distance {worst[0]:.3f} %, "
          f"orientation {worst[1]:.2f} deg")
    assert not bad, bad


def test_mirrored_codes_face_away(numpy_reader):
    """A code seen in a mirror (the frame flipped left to right) gets the mirror image's pose, its z axis
    away from the camera (docs/ros.md), face-on too: in front of a mirror the pose is no half-turn."""
    K0 = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])   # the flip keeps the centre
    cam = pose.CameraModel(K=K0, D=np.zeros(5), width=640, height=480)
    M = np.diag([-1.0, 1.0, 1.0])
    for turn in [(0, 0, 0), (0, 0, 90), (2, 1, 0), (20, 10, 30)]:
        rvec, tvec = facing(*turn), np.array([0.05, 0.02, 0.7])
        frame, _, _ = render_at_pose(f"mirror {turn}", 0.2, rvec, tvec, K=K0, size=(640, 480))
        frame = np.ascontiguousarray(frame[:, ::-1])
        codes = numpy_reader.decode(frame)
        assert [c.text for c in codes] == [f"mirror {turn}"] and codes[0].mirrored
        found = pose.code_pose(codes[0], 0.2, cam, frame)
        R_true, _ = cv2.Rodrigues(rvec)
        R_mirror = np.c_[M @ R_true[:, :2], -M @ R_true[:, 2]]
        R = pose.quaternion_to_rotation(found.quaternion)
        rot = np.degrees(np.arccos(np.clip((np.trace(R_mirror.T @ R) - 1) / 2, -1, 1)))
        assert np.linalg.norm(found.tvec - M @ tvec) < 0.0025 * np.linalg.norm(tvec), (turn, found.tvec)
        assert rot < 0.5 and R[:, 2] @ found.tvec > 0, (turn, rot)


# ---- camera_info YAML and the command line ---------------------------------------------------------------
CAMERA_YAML = """image_width: 800
image_height: 600
camera_name: test_cam
camera_matrix:
  rows: 3
  cols: 3
  data: [700.0, 0.0, 399.7, 0.0, 702.0, 300.2, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [690.0, 0.0, 401.0, 0.0, 0.0, 690.0, 299.0, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def test_camera_info_yaml(tmp_path):
    f = tmp_path / "cam.yaml"
    f.write_text(CAMERA_YAML)
    raw = pose.CameraModel.from_yaml(f)
    assert np.allclose(raw.K, K) and (raw.width, raw.height) == (W, H) and raw.frame_id == "test_cam"
    rect = pose.CameraModel.from_yaml(f, rectified=True)
    assert rect.K[0, 0] == 690.0 and not np.any(rect.D)
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera_matrix: {rows: 3, cols: 3, data: [1, 2]}\n")
    with pytest.raises(ValueError, match="camera_matrix: data must hold 9 numbers"):
        pose.CameraModel.from_yaml(bad)
    with pytest.raises(ValueError, match="cannot read it as YAML"):
        pose.CameraModel.from_yaml(tmp_path / "missing.yaml")


def _cli(*args):
    exe = Path(sys.executable).parent / "qrreader"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "qrreader.cli"]
    return subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True, timeout=300)


def test_cli_prints_each_codes_pose(tmp_path):
    (tmp_path / "cam.yaml").write_text(CAMERA_YAML)
    rvec, tvec = facing(25, -20, 30), np.array([0.02, -0.01, 0.7])
    frame, _, _ = render_at_pose("cli pose", 0.1, rvec, tvec)
    cv2.imwrite(str(tmp_path / "code.png"), frame)
    out = _cli("--json", "--backend", "numpy", "--camera-info", tmp_path / "cam.yaml", "--code-size", 0.1,
               tmp_path / "code.png")
    assert out.returncode == 0, out.stderr
    code = json.loads(out.stdout)["codes"][0]
    assert code["text"] == "cli pose"
    p = code["pose"]
    assert np.linalg.norm(np.array(p["position"]) - tvec) / np.linalg.norm(tvec) < 0.01
    R = pose.quaternion_to_rotation(p["orientation_xyzw"])
    R_true, _ = cv2.Rodrigues(rvec)
    assert np.degrees(np.arccos(np.clip((np.trace(R_true.T @ R) - 1) / 2, -1, 1))) < 1.0
    text = _cli("--backend", "numpy", "--camera-info", tmp_path / "cam.yaml", "--code-size", 0.1,
                tmp_path / "code.png")
    assert "'cli pose'" in text.stdout and " pose: xyz 0.02" in text.stdout
    plain = _cli("--json", "--backend", "numpy", tmp_path / "code.png")
    assert "pose" not in json.loads(plain.stdout)["codes"][0]         # no camera_info: no pose field


def test_cli_pose_arguments_are_checked(tmp_path):
    only_size = _cli("--code-size", 0.1, tmp_path / "x.png")
    assert only_size.returncode == 2 and "need both --camera-info FILE.yaml and --code-size" in only_size.stderr
    (tmp_path / "bad.yaml").write_text("not: a camera\n")
    bad = _cli("--camera-info", tmp_path / "bad.yaml", "--code-size", 0.1, tmp_path / "x.png")
    assert bad.returncode == 2 and "not a camera_info YAML" in bad.stderr
