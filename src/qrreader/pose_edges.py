"""The corner refinement before a pose (qrreader.pose.solve): straight lines fitted to a code's four outer
edges, and the corners where they meet; numpy + OpenCV only. `camera` is a qrreader.pose.CameraModel."""
from __future__ import annotations

import cv2
import numpy as np

from .geometry import from_modules

__all__ = ["refine_corners", "undistort", "distort"]


def undistort(points: np.ndarray, camera: "CameraModel") -> np.ndarray:
    """Pixel-centre image points -> the ideal pinhole image of the same camera (K, no distortion)."""
    points = np.asarray(points, np.float64).reshape(-1, 1, 2)
    if not np.any(camera.D):
        return points.reshape(-1, 2).copy()
    return cv2.undistortPoints(points, camera.K, camera.D, P=camera.K).reshape(-1, 2)


# Where the code's outer boundary is sampled, in modules along each side: (side, positions along it).
# Sides: top (y = 0), right (x = n), bottom (y = n), left (x = 0). Finder patterns give dense runs; every
# other border module is probed at its centre and counts where it is dark (a light one shows no edge and
# _crossings drops it), so the right and bottom sides, which meet at the fourth corner, are measured along
# their whole length rather than extrapolated from one finder (test_pose.py test_refined_corners...).
_RUN = np.arange(0.75, 6.3, 0.5)
_IN_MODULE = np.array([0.25, 0.5, 0.75])


def _edge_samples(n: int):
    between = (np.arange(7, n - 7)[:, None] + _IN_MODULE).ravel()    # between the top / left side's finders
    beyond = (np.arange(7, n)[:, None] + _IN_MODULE).ravel()         # the right / bottom side past its finder
    near = np.concatenate([_RUN, n - _RUN, between])
    far = np.concatenate([_RUN, beyond])
    return {
        "top": (np.stack([near, np.zeros_like(near)], 1), np.array([0.0, -1.0])),
        "left": (np.stack([np.zeros_like(near), near], 1), np.array([-1.0, 0.0])),
        "right": (np.stack([np.full_like(far, n), far], 1), np.array([1.0, 0.0])),
        "bottom": (np.stack([far, np.full_like(far, n)], 1), np.array([0.0, 1.0])),
    }


def refine_corners(grey: np.ndarray, corners: np.ndarray, n: int, inverted: bool, camera: CameraModel,
                   iterations: int = 6) -> np.ndarray | None:
    """The four outer corners from straight lines fitted to the code's outer edges where finder patterns
    make them (top and left sides along both of their finders, right side along the top-right finder,
    bottom side along the bottom-left one), each corner where its two sides meet: exact under
    perspective, and the fourth corner no longer depends on the data modules.

    corners: (4, 2) pixel-centre coordinates, TL, TR, BR, BL. Up to `iterations` rounds, each sampling
    along the last one's corners, until a round moves none by 0.02 px (a fourth corner 0.8 module off took
    four: docs/tuning.md, "Poses"). Returns the corners in the undistorted (pinhole K) image, or None when
    the edges cannot be found (then use the reader's corners)."""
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
    t = np.linspace(-0.8, 0.8, 33)                       # across the edge, modules (outward positive)
    result = None
    for _ in range(iterations):
        H = from_modules(current, n)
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
        if result is not None and np.abs(out - result).max() < 0.02:
            return out                                   # converged: another round moves nothing
        result = out
        current = distort(out, camera)
    return result


# Half-width (modules) of the window whose rising gradient places an edge (_crossings): it holds a 4 px
# module's blurred edge and stays off the next module's (docs/tuning.md, "Poses").
_CENTROID_HALF = 0.5


def _crossings(profiles: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per profile (rows), the sub-sample position in t of its dark-to-light edge: the centroid of the
    rising gradient within _CENTROID_HALF of where the profile rises through the middle of its dark
    (t < 0) and light (t > 0) levels, the crossing nearest to t = 0; NaN where there is no clear
    dark-to-light step (less than 20 grey levels) or no rising crossing. The middle-level crossing alone
    leans towards the guess where the level windows lie in the edge's blur (docs/tuning.md, "Poses")."""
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
    found = np.isfinite(best) & (light - dark >= 20)
    between = 0.5 * (t[:-1] + t[1:])
    centre = np.clip(np.where(found, best, 0.0), t[0] + _CENTROID_HALF, t[-1] - _CENTROID_HALF)
    gradient = np.maximum(b - a, 0.0) * (np.abs(between - centre[:, None]) <= _CENTROID_HALF)
    total = gradient.sum(axis=1)
    found &= total > 0
    return np.where(found, (gradient @ between) / np.where(found, total, 1.0), np.nan)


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


def distort(points: np.ndarray, camera: "CameraModel") -> np.ndarray:
    """Undistorted pinhole pixels -> raw image pixels (inverse of undistort)."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    if not np.any(camera.D):
        return pts.copy()
    rays = np.c_[(pts - camera.K[:2, 2]) / np.diag(camera.K)[:2], np.ones(len(pts))]
    img, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), camera.K, camera.D)
    return img.reshape(-1, 2)
