"""A grid that bends (stage 6, curved codes): module centres through the code's homography plus a smooth
offset field, a thin-plate spline through the offsets measured at its finder and alignment patterns.

One homography cannot hold a code wrapped round a bottle: its corners sit on bent edges and the middle
bulges, so the samples of a flat grid fall between modules (bench/hardcases.py, cylinder 40 degrees + motion:
with the labelled corners a flat grid read 3 of 26 codes, this one 14; zxing-cpp 13). The patterns are found
one after the other by template matching where the grid fitted so far puts them, nearest the top-left
finder first, so that each search starts from what the nearer ones measured.
"""
from __future__ import annotations

import cv2
import numpy as np

from .geometry import from_modules
from .qr.layout import alignment_positions, function_patterns
from .rectify import best_dark
from .templates import ALIGNMENT_CELLS, FINDER_CELLS, draw_pattern, match_near

SEARCH = 2.0       # modules around the predicted centre where an alignment pattern is looked for
FINDER_SEARCH = 1.5
MIN_MATCH = 0.4    # normalised correlation of a template match that counts
SMOOTHING = 1.0    # thin-plate spline regularisation (module units)
MIN_FIT = 0.25     # patterns' mean correlation below which the grid is not worth a ZBar call


def _kernel(d: np.ndarray) -> np.ndarray:
    return np.where(d > 0, d * d * np.log(np.maximum(d, 1e-12)), 0.0)


def fit_spline(p: np.ndarray, r: np.ndarray, smoothing: float = SMOOTHING):
    """A thin-plate spline through offsets r (k, 2) at points p (k, 2): (points, coefficients)."""
    k = len(p)
    a = np.zeros((k + 3, k + 3))
    a[:k, :k] = _kernel(np.linalg.norm(p[:, None] - p[None], axis=2)) + smoothing * np.eye(k)
    a[:k, k] = a[k, :k] = 1.0
    a[:k, k + 1:] = p
    a[k + 1:, :k] = p.T
    b = np.zeros((k + 3, 2))
    b[:k] = r
    return p, np.linalg.lstsq(a, b, rcond=None)[0]


def spline_at(model, q: np.ndarray) -> np.ndarray:
    """The spline's offsets (m, 2) at points q (m, 2); zero without a model."""
    if model is None:
        return np.zeros((len(q), 2))
    p, s = model
    k = len(p)
    # squared distances per axis, d^2 log d as d^2 log(d^2) / 2 (0 at d = 0), in place: a version 40 grid's
    # 31,329 centres against 26 patterns in ~8 ms instead of ~40 (np.linalg.norm of the (m, k, 2) differences)
    d2 = q[:, 0:1] - p[:, 0]
    d2 *= d2
    dy = q[:, 1:2] - p[:, 1]
    dy *= dy
    d2 += dy
    kern = np.maximum(d2, 1e-300, out=dy)
    np.log(kern, out=kern)
    kern *= d2
    kern *= 0.5
    return kern @ s[:k] + s[k] + q @ s[k + 1:]


def bent_centres(grey: np.ndarray, corners: np.ndarray, size: int, pol: int, min_fit: float = 0.0, stop=None):
    """(module centres (size, size, 2) image px, fit) of a code with these outer corners (TL, TR, BR, BL;
    they only start the search). fit: the patterns' mean correlation, 0 for each not found, which is
    how well this size fits the code (a wrong size puts the alignment patterns where there are none);
    the centres are None when fit < min_fit (not computed) or when stop(), asked before each pattern, said True."""
    n = size
    h = from_modules(corners, n)

    def flat(q):
        pts = np.asarray(q, np.float32).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(pts, h).reshape(-1, 2).astype(np.float64)

    pts, img = [], []
    m = float(np.hypot(*(corners[1] - corners[0])) + np.hypot(*(corners[3] - corners[0]))) / (2 * n)
    u = corners[1] - corners[0]
    angle = float(np.arctan2(u[1], u[0]))
    finder, alignment = (draw_pattern(cells, m, angle, pol) for cells in (FINDER_CELLS, ALIGNMENT_CELLS))
    targets = [(finder, np.array(t), FINDER_SEARCH) for t in ((3.5, 3.5), (n - 3.5, 3.5), (3.5, n - 3.5))]
    pos = alignment_positions(n)
    corner_cells = ((6, 6), (6, pos[-1]), (pos[-1], 6)) if pos else ()
    align = [np.array([c + 0.5, r + 0.5]) for r in pos for c in pos if (r, c) not in corner_cells]
    align.sort(key=lambda t: float(np.hypot(*(t - 3.5))))
    targets += [(alignment, t, SEARCH) for t in align]
    model, found, corr = None, 0, 0.0
    for tmpl, t, search in targets:
        if stop is not None and stop():
            return None, 0.0
        pred = flat(t)[0] + spline_at(model, t[None])[0]
        r = int(np.ceil(search * m + tmpl.shape[0] / 2))
        match = match_near(grey, tmpl, pred, r, 2 * r + 1)       # centred on pred's pixel
        if match is None or match[2] < MIN_MATCH:
            continue
        # the template's centre, pixel centres at integer coordinates
        c = np.array([match[0] + (tmpl.shape[1] - 1) / 2.0, match[1] + (tmpl.shape[0] - 1) / 2.0])
        best = match[2]
        pts.append(t)
        img.append(c)
        found += 1
        corr += best
        if found >= 3:
            p = np.array(pts)
            model = fit_spline(p, np.array(img) - flat(p))
    if found >= 4:
        # the patterns measured, not the corners (the fourth is estimated, and a bent code's are on bent
        # edges), make the final grid: their least-squares homography and the spline of what it leaves
        p, a = np.array(pts), np.array(img)
        h2, _ = cv2.findHomography(p.astype(np.float32), a.astype(np.float32), 0)
        if h2 is not None and np.all(np.isfinite(h2)):
            h = h2
            model = fit_spline(p, a - flat(p))
    fit = corr / len(targets)
    if fit < min_fit:
        return None, fit
    c = np.arange(n) + 0.5
    mx, my = np.meshgrid(c, c)
    q = np.stack([mx, my], axis=-1).reshape(-1, 2)
    return (flat(q) + spline_at(model, q)).reshape(n, n, 2).astype(np.float32), fit


def bent_dark(grey: np.ndarray, corners: np.ndarray, size: int, pol: int, stop=None, deblur: bool = True):
    """size x size bool array, True where a module is dark (light for pol 1), sampled on the bent grid
    (plain or deblurred: rectify.best_dark); None when the patterns fit it too poorly (MIN_FIT: a wrong
    size, or texture), or when stopped."""
    centres, fit = bent_centres(grey, corners, size, pol, MIN_FIT, stop)
    if centres is None:
        return None
    mask, fdark = function_patterns(size)
    return best_dark(grey, centres, bool(pol), mask, fdark, deblur)[0]
