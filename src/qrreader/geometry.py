"""Plane geometry of quads and lines, shared by the stages: areas, point-in-quad tests, line intersections."""
from __future__ import annotations

import cv2
import numpy as np


def module_square(n: float) -> np.ndarray:
    """The corners (TL, TR, BR, BL) of an n-module code in module coordinates, float32 (4, 2)."""
    return np.array([[0, 0], [n, 0], [n, n], [0, n]], np.float32)


def from_modules(corners: np.ndarray, n: float) -> np.ndarray:
    """The homography from module coordinates (0..n) to the image of a code with these corners (TL, TR, BR, BL);
    cv2.error when they are degenerate. sampling.homography is its compiled twin (bit for bit)."""
    return cv2.getPerspectiveTransform(module_square(n), np.asarray(corners, np.float32))


def signed_area(c: np.ndarray) -> float:
    """Shoelace area of a polygon (k, 2): positive for clockwise corners in image coordinates (y down)."""
    x, y = c[:, 0], c[:, 1]
    # the next corner's coordinates (np.roll(., -1), 5x cheaper this way)
    return 0.5 * float(np.dot(x, np.concatenate((y[1:], y[:1]))) - np.dot(y, np.concatenate((x[1:], x[:1]))))


def area(c: np.ndarray) -> float:
    """Absolute area of a polygon (k, 2)."""
    return abs(signed_area(c))


def inside_many(quad: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Which points (n, 2) lie inside a convex quad (either winding), borders included."""
    e = np.concatenate((quad[1:], quad[:1])) - quad           # edges
    rel = pts[:, None, :] - quad[None, :, :]
    cross = e[None, :, 0] * rel[:, :, 1] - e[None, :, 1] * rel[:, :, 0]
    return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)


def inside(quad: np.ndarray, p: np.ndarray) -> bool:
    """Whether point p lies inside (or on) the polygon quad."""
    return cv2.pointPolygonTest(quad.astype(np.float32).reshape(-1, 1, 2), (float(p[0]), float(p[1])), False) >= 0


def intersect(p, d, q, e):
    """Intersection of the lines p + s d and q + t e, or None when (nearly) parallel."""
    den = d[0] * e[1] - d[1] * e[0]
    if abs(den) < 1e-6 * (np.hypot(*d) * np.hypot(*e) + 1e-12):
        return None
    s = ((q[0] - p[0]) * e[1] - (q[1] - p[1]) * e[0]) / den
    return p + s * d


def diagonal_intersection(c: np.ndarray) -> np.ndarray:
    """Centre of a quad: intersection of TL-BR and TR-BL (mean of corners when degenerate)."""
    p, r = c[0], c[2] - c[0]
    q, s = c[1], c[3] - c[1]
    den = r[0] * s[1] - r[1] * s[0]
    if abs(den) < 1e-9:
        return c.mean(axis=0)
    t = ((q[0] - p[0]) * s[1] - (q[1] - p[1]) * s[0]) / den
    return p + t * r
