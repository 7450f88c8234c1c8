"""Code pose from its four corners and the camera model (numpy + OpenCV only, no rospy).

Conventions
- The reader's corners are pixel-edge coordinates (pixel i spans [i, i+1)); OpenCV and
  sensor_msgs/CameraInfo put pixel centres at integers, so corners are shifted by -0.5 first.
- The code frame: origin at the code's centre, x towards its right edge (top-left -> top-right),
  y towards its top edge, z out of the printed face (towards a camera that sees it unmirrored).
  These are cv2.SOLVEPNP_IPPE_SQUARE's object points, in the reader's corner order TL, TR, BR, BL.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import cv2
import numpy as np

from .pose_edges import distort, refine_corners, undistort

# Corner uncertainty (px, one sigma) for the covariance, when the fit itself leaves less.
MIN_PIXEL_SIGMA = 0.5


@dataclass
class CameraModel:
    """The intrinsics solvePnP needs, from one sensor_msgs/CameraInfo."""

    K: np.ndarray                # 3x3
    D: np.ndarray                # distortion coefficients (zeros for rectified images)
    width: int
    height: int
    frame_id: str = ""

    @classmethod
    def from_camera_info(cls, info, rectified: bool = False) -> "CameraModel":
        """Raw images (image_raw): K and D. Rectified images (image_rect*): P's left 3x3, no distortion.

        Raises ValueError for an uncalibrated camera_info (K or P all zero)."""
        if rectified:
            P = np.asarray(info.P, float).reshape(3, 4)
            K, D = P[:, :3].copy(), np.zeros(5)
        else:
            K = np.asarray(info.K, float).reshape(3, 3)
            D = np.asarray(info.D, float) if len(info.D) else np.zeros(5)
            model = (info.distortion_model or "plumb_bob").lower()
            if model not in ("plumb_bob", "rational_polynomial", "") and np.any(D):
                raise ValueError(f"distortion model {info.distortion_model!r} is not supported "
                                 "(plumb_bob / rational_polynomial, or a rectified image)")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] == 0:
            raise ValueError("camera_info is not calibrated (focal lengths are zero)")
        return cls(K=K, D=D, width=int(info.width), height=int(info.height), frame_id=info.header.frame_id)

    @classmethod
    def from_yaml(cls, path, rectified: bool = False) -> "CameraModel":
        """A ROS camera_info YAML (camera_calibration's format: image_width, image_height, camera_matrix,
        distortion_model, distortion_coefficients, projection_matrix, each matrix {rows, cols, data}).
        Raises ValueError for a file that is not one, or an uncalibrated camera."""
        try:
            import yaml
        except ImportError as exc:  # Debian's python3-yaml, or PyYAML from PyPI
            raise ValueError("reading a camera_info YAML needs PyYAML (pip install pyyaml)") from exc
        try:
            with open(path) as f:
                doc = yaml.safe_load(f)
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"{path}: cannot read it as YAML: {exc}") from exc

        def matrix(key, size, required=True):
            """The data of a {rows, cols, data} entry; size None: any length (distortion)."""
            m = doc.get(key) if isinstance(doc, dict) else None
            data = m.get("data") if isinstance(m, dict) else None
            if data is None and not required:
                return []
            try:
                values = [float(v) for v in data]
            except (TypeError, ValueError):
                values = None
            if values is None or (size is not None and len(values) != size):
                raise ValueError(f"{path}: not a camera_info YAML ({key}: data must hold "
                                 f"{size or 'the'} numbers)")
            return values

        K = matrix("camera_matrix", 9)
        info = _Info(width=int(doc.get("image_width", 0) or 0), height=int(doc.get("image_height", 0) or 0),
                     K=K, D=matrix("distortion_coefficients", None, required=False),
                     P=matrix("projection_matrix", 12, required=rectified) or [*K[:3], 0, *K[3:6], 0, *K[6:], 0],
                     distortion_model=str(doc.get("distortion_model", "plumb_bob")),
                     frame_id=str(doc.get("camera_name", "")))
        return cls.from_camera_info(info, rectified=rectified)

    def fits(self, width: int, height: int) -> bool:
        """The calibration was made for this image size (0 in the camera_info: unknown, accepted)."""
        return (self.width in (0, width)) and (self.height in (0, height))


class _Info:
    """The fields of a sensor_msgs/CameraInfo that from_camera_info reads (for a YAML file)."""

    def __init__(self, width, height, K, D, P, distortion_model, frame_id):
        self.width, self.height, self.K, self.D, self.P = width, height, K, D, P
        self.distortion_model = distortion_model
        self.header = type("Header", (), {"frame_id": frame_id})()


@dataclass
class Pose:
    rvec: np.ndarray             # (3,) Rodrigues vector, code frame -> camera frame
    tvec: np.ndarray             # (3,) metres, the code's centre in the camera frame
    quaternion: np.ndarray       # (4,) x, y, z, w
    covariance: np.ndarray       # 6x6: x, y, z, rotations about the camera's x, y, z (ROS order)
    reprojection_px: float       # RMS corner reprojection error
    corners: np.ndarray | None = None   # (4, 2) the refined corners, in the input's convention; None: not refined


def object_points(side: float) -> np.ndarray:
    h = side / 2.0
    return np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], np.float64)


def solve(corners_edge, side: float, camera: CameraModel, grey: np.ndarray | None = None, modules: int = 0,
          inverted: bool = False, max_reprojection_px: float = 3.0) -> Pose | None:
    """Pose of a square code of `side` metres from its corners (TL, TR, BR, BL; pixel-edge coordinates).

    With the grey image and the module count the corners are refined first (refine_corners): the
    reader's fourth corner, which has no finder pattern, is often a pixel or more off, and a 1 px error
    on a 150 px code tilts the pose by about a degree. The refined corners come back in Pose.corners,
    pixel-edge coordinates of the (distorted) input image like corners_edge.
    None when the fit fails, lies behind the camera, or does not reproject within max_reprojection_px."""
    if not side > 0:
        return None
    corners = np.asarray(corners_edge, np.float64).reshape(4, 2) - 0.5      # pixel centres at integers
    img = undistort(corners, camera)
    refined = None
    if grey is not None and modules >= 21:
        refined = refine_corners(grey, corners, modules, inverted, camera)
        if refined is not None:
            img = refined
    obj = object_points(side)
    pinhole = CameraModel(K=camera.K, D=np.zeros(5), width=camera.width, height=camera.height)
    found = _solve_square(obj, img, pinhole.K)
    if found is None:
        return None
    R, tvec, err = found
    if not err <= max_reprojection_px:
        return None
    rvec, _ = cv2.Rodrigues(R)
    cov = _covariance(obj, R, tvec, pinhole, max(err, MIN_PIXEL_SIGMA))
    return Pose(rvec=rvec.ravel(), tvec=tvec, quaternion=rotation_to_quaternion(R), covariance=cov,
                reprojection_px=err, corners=None if refined is None else distort(refined, camera) + 0.5)


# Rx(180): a turn of the square onto itself that flips its face (_solve_square's G).
_FLIP = np.diag([1.0, -1.0, -1.0])


def _solve_square(obj: np.ndarray, img: np.ndarray, K: np.ndarray):
    """(R, t, RMS reprojection px) of the square obj (object_points) seen at img (TL, TR, BR, BL, pinhole
    pixel centres), or None: the better reprojecting of cv2.SOLVEPNP_IPPE_SQUARE's two poses, each refined
    by Levenberg-Marquardt, among those in front of the camera.

    IPPE gets the corners in the order of the square's turn onto itself G (Rz(k 90 deg), after Rx(180)
    unless the code is mirrored) that brings the code's rotation near the identity, because OpenCV's
    rotation-to-Rodrigues step (its pick of the two and its answer) breaks down at a half-turn, which a
    code facing the camera is (docs/tuning.md, "Poses")."""
    d = img[1] - img[0] + img[2] - img[3]                      # the code's x axis in the image
    e = img[3] - img[0] + img[2] - img[1]                      # its -y axis
    k = int(np.round(-np.arctan2(d[1], d[0]) / (np.pi / 2))) % 4
    c, s = np.cos(k * np.pi / 2), np.sin(k * np.pi / 2)
    G = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if d[0] * e[1] - d[1] * e[0] > 0:                          # clockwise: its printed face towards the camera
        G = _FLIP @ G
        order = [(3 - j + k) % 4 for j in range(4)]            # corner order[j] = G @ obj[j]
    else:
        order = [(j - k) % 4 for j in range(4)]
    pts = np.ascontiguousarray(img[order].reshape(4, 1, 2))
    try:
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, pts, K, np.zeros(5), flags=cv2.SOLVEPNP_IPPE_SQUARE)
    except cv2.error:
        return None
    best = None
    for rvec, tvec in zip(rvecs, tvecs):
        if not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
            continue
        try:                  # IPPE's closed form turns 0.01 px of corner noise near face-on into ~1 degree
            rvec, tvec = cv2.solvePnPRefineLM(obj, pts, K, np.zeros(5), rvec.copy(), tvec.copy())
        except cv2.error:
            continue
        R_G, _ = cv2.Rodrigues(rvec)
        R, t = R_G @ G.T, tvec.ravel()
        if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))) or t[2] <= 0:
            continue
        proj, _ = cv2.projectPoints(obj, rvec, tvec, K, np.zeros(5))
        err = float(np.sqrt(np.mean(np.sum((proj.reshape(4, 2) - img[order]) ** 2, axis=1))))
        if best is None or err < best[2]:
            best = (R, t, err)
    return best


def code_pose(code, side: float, camera: CameraModel, image: np.ndarray | None = None) -> Pose | None:
    """The pose of a qrreader.QRCode of `side` metres, its corners refined on `image` (the frame it was read
    in) when given; the node (ros/posing.py) and the CLI (--camera-info) use this."""
    modules = 17 + 4 * code.version if code.version else 0
    return solve(code.corners, side, camera, grey=image, modules=modules, inverted=code.inverted,
                 max_reprojection_px=max(3.0, 0.5 * code.module_size))


def pose_dict(p: Pose) -> dict:
    """JSON-friendly: position (m) and orientation (x, y, z, w) of the code frame in the camera frame."""
    return {"position": [round(float(v), 6) for v in p.tvec],
            "orientation_xyzw": [round(float(v), 6) for v in p.quaternion],
            "reprojection_px": round(float(p.reprojection_px), 3),
            "sigma_position_m": [round(float(np.sqrt(max(p.covariance[i, i], 0.0))), 6) for i in range(3)]}


def _covariance(obj, R, t, camera, sigma_px, eps=1e-6) -> np.ndarray:
    """sigma^2 (J^T J)^-1 with J the corners' image Jacobian for a small translation (camera frame) and a
    small rotation about the camera's axes (R' = exp(w) R): the pose covariance ROS expects."""
    def project(dt, w):
        Rw, _ = cv2.Rodrigues(np.asarray(w, float))
        rv, _ = cv2.Rodrigues(Rw @ R)
        p, _ = cv2.projectPoints(obj, rv, t + dt, camera.K, camera.D)
        return p.ravel()

    base = project(np.zeros(3), np.zeros(3))
    J = np.empty((base.size, 6))
    for i in range(6):
        d = np.zeros(6)
        d[i] = eps
        J[:, i] = (project(d[:3], d[3:]) - base) / eps
    try:
        cov = sigma_px ** 2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return np.full((6, 6), 0.0)
    return 0.5 * (cov + cov.T)


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix -> unit quaternion (x, y, z, w), w >= 0."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def quaternion_to_rotation(q) -> np.ndarray:
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class CodeSizes:
    """Physical side length (metres) of a code from its payload: the first pattern of `patterns`
    (regex -> metres, in the order given; re.fullmatch) that matches, else `default` (0: unknown)."""

    def __init__(self, default: float = 0.0, patterns: dict | None = None):
        self.default = float(default)
        self.patterns = []
        for pattern, size in (patterns or {}).items():
            try:
                self.patterns.append((re.compile(str(pattern)), float(size)))
            except (re.error, TypeError, ValueError) as exc:
                raise ValueError(f"code_sizes: bad entry {pattern!r}: {size!r} ({exc})") from exc

    def __call__(self, text: str) -> float:
        for rx, size in self.patterns:
            if rx.fullmatch(text):
                return size
        return self.default

    @property
    def any(self) -> bool:
        """Some code can get a pose."""
        return self.default > 0 or any(size > 0 for _, size in self.patterns)


_FRAME_BAD = re.compile(r"[^A-Za-z0-9_]")


def frame_names(texts, prefix: str = "qr_", naming: str = "payload", max_len: int = 64) -> list[str]:
    """TF child frame names for the codes of one image: prefix + sanitized payload (letters, digits and
    '_' kept, others -> '_', at most max_len characters) or prefix + index; a name taken already in the
    same image (same payload twice) gets '_<index>' appended."""
    names, seen = [], set()
    for i, text in enumerate(texts):
        if naming == "index":
            name = f"{prefix}{i}"
        else:
            name = prefix + _FRAME_BAD.sub("_", text)[:max_len]
            if name == prefix:
                name = f"{prefix}{i}"
            if name in seen:
                name = f"{name}_{i}"
        seen.add(name)
        names.append(name.lstrip("/"))
    return names
