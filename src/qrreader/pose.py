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

    def fits(self, width: int, height: int) -> bool:
        """The calibration was made for this image size (0 in the camera_info: unknown, accepted)."""
        return (self.width in (0, width)) and (self.height in (0, height))


@dataclass
class Pose:
    rvec: np.ndarray             # (3,) Rodrigues vector, code frame -> camera frame
    tvec: np.ndarray             # (3,) metres, the code's centre in the camera frame
    quaternion: np.ndarray       # (4,) x, y, z, w
    covariance: np.ndarray       # 6x6: x, y, z, rotations about the camera's x, y, z (ROS order)
    reprojection_px: float       # RMS corner reprojection error


def object_points(side: float) -> np.ndarray:
    h = side / 2.0
    return np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], np.float64)


def solve(corners_edge, side: float, camera: CameraModel, grey: np.ndarray | None = None, modules: int = 0,
          inverted: bool = False, max_reprojection_px: float = 3.0) -> Pose | None:
    """Pose of a square code of `side` metres from its corners (TL, TR, BR, BL; pixel-edge coordinates).

    With the grey image and the module count the corners are refined first (refine_corners): the
    reader's fourth corner, which has no finder pattern, is often a pixel or more off, and a 1 px error
    on a 150 px code tilts the pose by about a degree.
    None when the fit fails, lies behind the camera, or does not reproject within max_reprojection_px."""
    if not side > 0:
        return None
    corners = np.asarray(corners_edge, np.float64).reshape(4, 2) - 0.5      # pixel centres at integers
    img = undistort(corners, camera)
    if grey is not None and modules >= 21:
        refined = refine_corners(grey, corners, modules, inverted, camera)
        if refined is not None:
            img = refined
    img = img.reshape(4, 1, 2)
    obj = object_points(side)
    pinhole = CameraModel(K=camera.K, D=np.zeros(5), width=camera.width, height=camera.height)
    try:
        ok, rvec, tvec = cv2.solvePnP(obj, img, pinhole.K, pinhole.D, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    except cv2.error:
        return None
    if not ok or not np.all(np.isfinite(rvec)) or not np.all(np.isfinite(tvec)) or tvec[2, 0] <= 0:
        return None
    proj, _ = cv2.projectPoints(obj, rvec, tvec, pinhole.K, pinhole.D)
    err = float(np.sqrt(np.mean(np.sum((proj - img) ** 2, axis=2))))
    if not err <= max_reprojection_px:
        return None
    rvec, tvec = rvec.ravel(), tvec.ravel()
    R, _ = cv2.Rodrigues(rvec)
    cov = _covariance(obj, R, tvec, pinhole, max(err, MIN_PIXEL_SIGMA))
    return Pose(rvec=rvec, tvec=tvec, quaternion=rotation_to_quaternion(R), covariance=cov, reprojection_px=err)


def undistort(points: np.ndarray, camera: CameraModel) -> np.ndarray:
    """Pixel-centre image points -> the ideal pinhole image of the same camera (K, no distortion)."""
    points = np.asarray(points, np.float64).reshape(-1, 1, 2)
    if not np.any(camera.D):
        return points.reshape(-1, 2).copy()
    return cv2.undistortPoints(points, camera.K, camera.D, P=camera.K).reshape(-1, 2)


# Where the code's outer boundary is a straight finder-pattern edge, in modules along each side:
# (side, positions along it). Sides: top (y = 0), right (x = n), bottom (y = n), left (x = 0).
_RUN = np.arange(0.75, 6.3, 0.5)


def _edge_samples(n: int):
    top = np.concatenate([_RUN, n - _RUN])
    return {
        "top": (np.stack([top, np.zeros_like(top)], 1), np.array([0.0, -1.0])),
        "left": (np.stack([np.zeros_like(top), top], 1), np.array([-1.0, 0.0])),
        "right": (np.stack([np.full_like(_RUN, n), _RUN], 1), np.array([1.0, 0.0])),
        "bottom": (np.stack([_RUN, np.full_like(_RUN, n)], 1), np.array([0.0, 1.0])),
    }


def refine_corners(grey: np.ndarray, corners: np.ndarray, n: int, inverted: bool, camera: CameraModel,
                   iterations: int = 2) -> np.ndarray | None:
    """The four outer corners from straight lines fitted to the code's outer edges where finder patterns
    make them (top and left sides along both of their finders, right side along the top-right finder,
    bottom side along the bottom-left one), each corner where its two sides meet: exact under
    perspective, and the fourth corner no longer depends on the data modules.

    corners: (4, 2) pixel-centre coordinates, TL, TR, BR, BL. Returns the corners in the undistorted
    (pinhole K) image, or None when the edges cannot be found (then use the reader's corners)."""
    if grey.ndim == 3:
        grey = cv2.cvtColor(grey, cv2.COLOR_BGR2GRAY if grey.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    current = np.asarray(corners, np.float64).reshape(4, 2)
    # the code and a margin, as float (sub-grey-level interpolation)
    margin = 2.0 * np.linalg.norm(current[1] - current[0]) / n + 2
    x0, y0 = np.maximum(np.floor(current.min(axis=0) - margin), 0).astype(int)
    x1, y1 = np.ceil(current.max(axis=0) + margin).astype(int) + 1
    crop = grey[y0:y1, x0:x1].astype(np.float32)
    if crop.size == 0:
        return None
    square = np.array([[0, 0], [n, 0], [n, n], [0, n]], np.float64)
    t = np.linspace(-0.8, 0.8, 33)                       # across the edge, modules (outward positive)
    result = None
    for _ in range(iterations):
        H = cv2.getPerspectiveTransform(square.astype(np.float32), current.astype(np.float32))
        lines = {}
        for name, (pts, normal) in _edge_samples(n).items():
            probe = pts[:, None, :] + t[None, :, None] * normal           # (P, T, 2) module coords
            img = cv2.perspectiveTransform(probe.reshape(-1, 1, 2), H).reshape(len(pts), len(t), 2)
            prof = cv2.remap(crop, (img[..., 0] - x0).astype(np.float32), (img[..., 1] - y0).astype(np.float32),
                             cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            if inverted:
                prof = -prof
            x = _crossings(prof, t)
            ok = np.isfinite(x)
            # back into the image along the sampled (straight) probe
            f = ((x[ok] - t[0]) / (t[-1] - t[0]))[:, None]
            edge_pts = img[ok, 0] + (img[ok, -1] - img[ok, 0]) * f
            if len(edge_pts) < 6:
                return result
            line = _fit_line(undistort(edge_pts, camera))
            if line is None:
                return result
            lines[name] = line
        out = np.array([_intersect(lines["top"], lines["left"]), _intersect(lines["top"], lines["right"]),
                        _intersect(lines["bottom"], lines["right"]), _intersect(lines["bottom"], lines["left"])])
        if not np.all(np.isfinite(out)):
            return result
        start = undistort(corners, camera)
        module = np.linalg.norm(start[1] - start[0]) / n
        if np.linalg.norm(out - start, axis=1).max() > 1.5 * module:
            return result                                # not these edges: keep the reader's corners
        result = out
        current = _distort(out, camera) if np.any(camera.D) else out
    return result


def _crossings(profiles: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per profile (rows), the sub-sample position in t where it rises through the middle of its dark
    (t < 0) and light (t > 0) levels, the crossing nearest to t = 0; NaN where there is no clear
    dark-to-light step (less than 20 grey levels) or no rising crossing."""
    mid = profiles.shape[1] // 2
    dark = np.median(profiles[:, mid // 2:mid], axis=1)
    light = np.median(profiles[:, mid + 1:mid + 1 + mid // 2], axis=1)
    level = 0.5 * (dark + light)[:, None]
    a, b = profiles[:, :-1], profiles[:, 1:]
    rising = (a < level) & (b >= level)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = t[:-1] + (level - a) / (b - a) * (t[1:] - t[:-1])
    x = np.where(rising, x, np.inf)
    best = x[np.arange(len(x)), np.argmin(np.abs(x), axis=1)]
    best[~np.isfinite(best) | (light - dark < 20)] = np.nan
    return best


def _fit_line(points: np.ndarray):
    """Total-least-squares line (point, unit direction), one pass of outlier rejection."""
    for _ in range(2):
        if len(points) < 4:
            return None
        c = points.mean(axis=0)
        _, _, vt = np.linalg.svd(points - c)
        d, nrm = vt[0], vt[1]
        r = np.abs((points - c) @ nrm)
        keep = r <= max(3.0 * np.median(r) * 1.4826, 0.3)
        if keep.all():
            break
        points = points[keep]
    return c, d


def _intersect(a, b) -> np.ndarray:
    (p, d), (q, e) = a, b
    A = np.array([d, -e]).T
    if abs(np.linalg.det(A)) < 1e-6:
        return np.array([np.nan, np.nan])
    s = np.linalg.solve(A, q - p)[0]
    return p + s * d


def _distort(points: np.ndarray, camera: CameraModel) -> np.ndarray:
    """Undistorted pinhole pixels -> raw image pixels (inverse of undistort)."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    rays = np.c_[(pts - camera.K[:2, 2]) / np.diag(camera.K)[:2], np.ones(len(pts))]
    img, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), camera.K, camera.D)
    return img.reshape(-1, 2)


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
