"""Grey pictures of the function patterns, drawn turned and at a module size, for template matching."""
from __future__ import annotations

import cv2
import numpy as np


def _cells(*rings: int) -> np.ndarray:
    """Square cells (0 dark / 255 light) of nested rings: the outermost light, then alternating."""
    n = 2 * len(rings) + 1
    cells = np.full((n, n), 255, np.uint8)
    for k, v in enumerate(rings):
        cells[k + 1:n - k - 1, k + 1:n - k - 1] = v
    return cells


# a finder pattern's 7x7 modules and a light module around them; an alignment pattern's 5x5 and the same
FINDER_CELLS = _cells(0, 255, 0, 0)
ALIGNMENT_CELLS = _cells(0, 255, 0)


def draw_pattern(cells: np.ndarray, m: float, angle: float, pol: int) -> np.ndarray:
    """The cells in grey at module m px, turned by angle (radians), inverted for pol 1: drawn at 4x and
    shrunk, so that the edges are smooth as a camera sees them."""
    n = cells.shape[0]
    k = max(int(round(m * 4)), 1)
    big = cv2.resize(cells, (n * k, n * k), interpolation=cv2.INTER_NEAREST)
    rot = cv2.getRotationMatrix2D((n * k / 2, n * k / 2), -np.degrees(angle), 1.0)
    big = cv2.warpAffine(big, rot, big.shape[::-1], borderValue=255)
    side = max(int(round(n * m)), n)
    t = cv2.resize(big, (side, side), interpolation=cv2.INTER_AREA)
    return 255 - t if pol else t


def match_near(grey: np.ndarray, tmpl: np.ndarray, at, r: int, side: int | None = None):
    """(x, y of the best match's top-left pixel, its normalised correlation) of a template in the square
    window from at - r px, `side` px wide (default 2r); None when the window leaves the image or is smaller
    than the template. Shared by the searches for a pattern near where geometry puts it
    (probes.finder_near, corners.alignment_quad, bent_grid)."""
    side = 2 * r if side is None else side
    x0, y0 = int(at[0]) - r, int(at[1]) - r
    th, tw = tmpl.shape
    if x0 < 0 or y0 < 0 or x0 + side > grey.shape[1] or y0 + side > grey.shape[0] or side < max(th, tw):
        return None
    res = cv2.matchTemplate(grey[y0:y0 + side, x0:x0 + side], tmpl, cv2.TM_CCOEFF_NORMED)
    _, best, _, loc = cv2.minMaxLoc(res)
    return x0 + loc[0], y0 + loc[1], best
