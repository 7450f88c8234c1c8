"""Stage 4's test of a triplet's legs for a light band across them: between two codes of a dense sheet the quiet
zones make one, inside a code the data and the timing pattern break it (grouping.Triplets runs it on its candidates
a chunk at a time)."""
from __future__ import annotations

import numpy as np

from .finders import FinderPatterns
from .jit import njit

GAP_MODULES = 6.0   # a light band this long across a leg is a quiet zone, not code


def legs_cross_gap(dark: np.ndarray, fp: FinderPatterns, tl: np.ndarray, tr: np.ndarray, bl: np.ndarray,
                    samples: int = 64) -> np.ndarray:
    """For each triplet, whether one of its legs (TL-TR, TL-BL) crosses a light band of GAP_MODULES or
    more: three lines along the leg, at module rows 3.5, 5 and 6.5 (timing pattern side), sampled
    between the two finder patterns; a band where all three are light. Inside a code the data and the
    timing pattern break such runs; between two codes of a dense sheet the quiet zones do not. This
    keeps the grid of a sheet of codes from forming right-angled triplets across neighbours. The second
    leg is sampled only where the first has no band. One compiled call (~25 NumPy calls on a handful of
    triplets were 3/4 of its time)."""
    f = np.ascontiguousarray
    return _legs_gap(f(dark, np.uint8), f(fp.x, np.float64), f(fp.y, np.float64), f(fp.module_x, np.float64),
                     f(fp.module_y, np.float64), f(fp.pol, np.uint8), f(tl, np.int64), f(tr, np.int64),
                     f(bl, np.int64), int(samples))


@njit(inline="always")
def _leg_samples(ax, ay, bx, by, m, samples):
    """How many samples a leg a -> b gets: `samples`, or one a module when it spans more modules (sparser, the
    timing line's light modules lined up into false bands: high_version/image010 at 1080p, a 170-module leg)."""
    mods = np.hypot(bx - ax, by - ay) / max(m, 1e-6)
    return np.int64(samples * np.ceil(mods / samples)) if mods > samples else np.int64(samples)


@njit(inline="always")
def _leg_row(dark, ax, ay, bx, by, cx, cy, m, pol, k_n):
    """Whether the leg a -> b crosses a light band (dark == pol on all three lines, module rows 3.5, 5 and 6.5
    towards c) of GAP_MODULES or more, sampled k_n times between the two finders' outer rings: the arithmetic of
    the NumPy version it replaced, step for step (test_grouping.py compares both)."""
    h, w = dark.shape
    lx, ly = bx - ax, by - ay
    length = np.hypot(lx, ly)
    mods = length / max(m, 1e-6)                          # modules between the centres
    tx, ty = lx / max(length, 1e-6), ly / max(length, 1e-6)
    nx, ny = -ty, tx
    side = np.sign((cx - ax) * nx + (cy - ay) * ny)       # towards the code's interior
    s0 = min(max(4.5 / max(mods, 1e-6), 0.0), 0.5)
    last, longest = -1, 0
    for k in range(k_n):
        s = s0 + (1 - 2 * s0) * ((k + 0.5) / k_n)
        px, py = ax + s * lx, ay + s * ly
        empty = True
        for off in (0.0, 1.5, 3.0):
            om = off * m
            xi = min(max(np.int64(px + side * nx * om), 0), w - 1)
            yi = min(max(np.int64(py + side * ny * om), 0), h - 1)
            if dark[yi, xi] != pol:
                empty = False
                break
        if not empty:
            last = k
        longest = max(longest, k - last)
    return longest * (1 - 2 * s0) * mods / k_n >= GAP_MODULES


@njit
def _leg_gap_rows(dark, a, b, c, m, pol, samples, spaced):
    """_leg_row for each row's leg a[i] -> b[i]: `samples` samples, or (spaced) as _leg_samples says."""
    n = a.shape[0]
    out = np.zeros(n, np.bool_)
    for i in range(n):
        k_n = _leg_samples(a[i, 0], a[i, 1], b[i, 0], b[i, 1], m[i], samples) if spaced else np.int64(samples)
        out[i] = _leg_row(dark, a[i, 0], a[i, 1], b[i, 0], b[i, 1], c[i, 0], c[i, 1], m[i], pol[i], k_n)
    return out


@njit
def _legs_gap(dark, x, y, mx, my, pol, tl, tr, bl, samples):
    """legs_cross_gap compiled: each triplet's module the mean of its three patterns' (FinderPatterns.module),
    its TL -> TR leg tested, then, where that has no band, its TL -> BL leg."""
    n = tl.shape[0]
    out = np.zeros(n, np.bool_)
    for i in range(n):
        a, b, c = tl[i], tr[i], bl[i]
        m = (0.5 * (mx[a] + my[a]) + 0.5 * (mx[b] + my[b]) + 0.5 * (mx[c] + my[c])) / 3
        p = pol[a]
        for q in range(2):
            e, o = (b, c) if q == 0 else (c, b)           # the leg's far end, the third pattern
            k_n = _leg_samples(x[a], y[a], x[e], y[e], m, samples)
            if _leg_row(dark, x[a], y[a], x[e], y[e], x[o], y[o], m, p, k_n):
                out[i] = True
                break
    return out
