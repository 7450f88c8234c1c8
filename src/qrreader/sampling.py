"""Module sampling (stage 6, compiled): the grey at a grid's module centres, each module decided dark or light
against its neighbourhood, plain and deblurred, and the registration's candidates scored on the function patterns.

Bit for bit what the OpenCV calls it replaces give (test_sampling.py): cv2.getPerspectiveTransform's LU solve,
cv2.perspectiveTransform, cv2.remap's fixed-point bilinear weights (INTER_LINEAR, BORDER_REPLICATE), cv2.blur's
window mean (compared in integers, exact) and blur_deconvolve's neighbour share; so the reader reads what it read
when those were OpenCV calls, without a Python call per candidate.
"""
from __future__ import annotations

import numpy as np

from .jit import njit

_TAB = 32          # cv2.remap's sub-pixel steps (INTER_TAB_SIZE)


def _bilinear_table() -> np.ndarray:
    w = np.zeros((_TAB, _TAB, 4), np.int32)            # int32: 16 KiB, half of L1 (255 x 32768 x 4 < 2^31)
    for fy in range(_TAB):
        for fx in range(_TAB):
            ax, ay = np.float32(fx) * np.float32(1.0 / _TAB), np.float32(fy) * np.float32(1.0 / _TAB)
            vx, vy = (np.float32(1) - ax, ax), (np.float32(1) - ay, ay)
            w[fy, fx] = [int(np.rint(np.float32(vy[a] * vx[b]) * np.float32(1 << 15))) for a in (0, 1) for b in (0, 1)]
    assert (w.sum(axis=2) == 1 << 15).all()    # no cell needs OpenCV's rounding fix-up
    return w.reshape(-1)


_BILINEAR = _bilinear_table()      # weights in 1/32768: 4 (fy * 32 + fx) + (0 top-left, 1 top-right, 2, 3)
_FLT_EPSILON = 1.1920928955078125e-07


@njit(inline="always")
def _bilinear(grey, x, y):
    """grey at (x, y) as cv2.remap(INTER_LINEAR, BORDER_REPLICATE) gives it for a float32 map."""
    h, w = grey.shape
    fx = np.float32(x) * np.float32(_TAB)
    fy = np.float32(y) * np.float32(_TAB)
    if not (-1e9 < fx < 1e9 and -1e9 < fy < 1e9):      # not finite, or far outside: OpenCV saturates
        fx = np.float32(0.0) if not (fx == fx) else max(min(fx, np.float32(1e9)), np.float32(-1e9))
        fy = np.float32(0.0) if not (fy == fy) else max(min(fy, np.float32(1e9)), np.float32(-1e9))
    X = np.int64(np.rint(fx))
    Y = np.int64(np.rint(fy))
    ix, iy = X >> 5, Y >> 5
    if 0 <= ix < w - 1 and 0 <= iy < h - 1:
        x0, x1, y0, y1 = ix, ix + 1, iy, iy + 1
    else:
        x0 = min(max(ix, 0), w - 1)
        x1 = min(max(ix + 1, 0), w - 1)
        y0 = min(max(iy, 0), h - 1)
        y1 = min(max(iy + 1, 0), h - 1)
    # unsigned indices: Numba tests a signed one for wrap-around at every load (samples 19 -> 15 us a 7 x 422 line)
    k = np.uint64(4 * ((Y & 31) * 32 + (X & 31)))
    u0, u1, v0, v1 = np.uint64(x0), np.uint64(x1), np.uint64(y0), np.uint64(y1)
    t = (np.int32(grey[v0, u0]) * _BILINEAR[k] + np.int32(grey[v0, u1]) * _BILINEAR[k + np.uint64(1)]
         + np.int32(grey[v1, u0]) * _BILINEAR[k + np.uint64(2)] + np.int32(grey[v1, u1]) * _BILINEAR[k + np.uint64(3)])
    return (t + (1 << 14)) >> 15          # a weighted mean of 8-bit values: 0..255


@njit
def homography(src, dst):
    """cv2.getPerspectiveTransform(src, dst) of float32 (4, 2) corner arrays: the same 8 x 8 system (its products
    in float32), solved by LU with partial pivoting as OpenCV solves it; zeros when it is singular."""
    a = np.zeros((8, 8))
    b = np.zeros(8)
    for i in range(4):
        sx, sy, dx, dy = src[i, 0], src[i, 1], dst[i, 0], dst[i, 1]
        a[i, 0] = sx
        a[i + 4, 3] = sx
        a[i, 1] = sy
        a[i + 4, 4] = sy
        a[i, 2] = 1.0
        a[i + 4, 5] = 1.0
        a[i, 6] = np.float64(-sx * dx)
        a[i, 7] = np.float64(-sy * dx)
        a[i + 4, 6] = np.float64(-sx * dy)
        a[i + 4, 7] = np.float64(-sy * dy)
        b[i] = dx
        b[i + 4] = dy
    for i in range(8):
        k = i
        for j in range(i + 1, 8):
            if abs(a[j, i]) > abs(a[k, i]):
                k = j
        if abs(a[k, i]) < 2.220446049250313e-15:
            return np.zeros((3, 3))
        if k != i:
            for j in range(i, 8):
                t = a[i, j]
                a[i, j] = a[k, j]
                a[k, j] = t
            t = b[i]
            b[i] = b[k]
            b[k] = t
        d = -1.0 / a[i, i]
        for j in range(i + 1, 8):
            alpha = a[j, i] * d
            for kk in range(i + 1, 8):
                a[j, kk] += alpha * a[i, kk]
            b[j] += alpha * b[i]
    for i in range(7, -1, -1):
        s = b[i]
        for kk in range(i + 1, 8):
            s -= a[i, kk] * b[kk]
        b[i] = s / a[i, i]
    h = np.empty((3, 3))
    for i in range(8):
        h[i // 3, i % 3] = b[i]
    h[2, 2] = 1.0
    return h


@njit(inline="always")
def _project(h, x, y):
    """cv2.perspectiveTransform of one float32 point by h (float64): float32 (x, y)."""
    w = np.float64(x) * h[2, 0] + np.float64(y) * h[2, 1] + h[2, 2]
    if abs(w) > _FLT_EPSILON:
        w = 1.0 / w
        return (np.float32((np.float64(x) * h[0, 0] + np.float64(y) * h[0, 1] + h[0, 2]) * w),
                np.float32((np.float64(x) * h[1, 0] + np.float64(y) * h[1, 1] + h[1, 2]) * w))
    return np.float32(0.0), np.float32(0.0)


@njit
def grid_samples(grey, h, size):
    """The grey at the module centres of a size x size grid mapped by homography h (module -> image px), as
    cv2.perspectiveTransform and cv2.remap give them: int32 (size, size)."""
    out = np.empty((size, size), np.int32)
    for r in range(size):
        y = np.float32(r) + np.float32(0.5)
        for c in range(size):
            px, py = _project(h, np.float32(c) + np.float32(0.5), y)
            out[r, c] = _bilinear(grey, px, py)
    return out


@njit
def samples_at(grey, pts):
    """The grey at points pts (n, n, 2) float32, as cv2.remap gives it: int32 (n, n)."""
    n, m = pts.shape[0], pts.shape[1]
    out = np.empty((n, m), np.int32)
    for r in range(n):
        for c in range(m):
            out[r, c] = _bilinear(grey, pts[r, c, 0], pts[r, c, 1])
    return out


@njit
def _box_sums(v, k):
    """Sums of v (int64 n x n) over k x k windows, the border replicated (cv2.blur's window, unnormalised): each
    row's sliding sum, then the columns' sliding sums of those, the replicated indices clamped as they slide."""
    n = v.shape[0]
    r = k // 2
    rows = np.empty((n, n), np.int64)
    for i in range(n):
        s = 0
        for p in range(-r, r + 1):
            s += v[i, min(max(p, 0), n - 1)]
        for j in range(n):
            rows[i, j] = s
            s += v[i, min(j + r + 1, n - 1)] - v[i, max(j - r, 0)]
    out = np.empty((n, n), np.int64)
    acc = np.zeros(n, np.int64)
    for p in range(-r, r + 1):
        q = min(max(p, 0), n - 1)
        for j in range(n):
            acc[j] += rows[q, j]
    for i in range(n):
        a, b = min(i + r + 1, n - 1), max(i - r, 0)
        for j in range(n):
            out[i, j] = acc[j]
            acc[j] += rows[a, j] - rows[b, j]
    return out


@njit
def decide(v, inverted, out):
    """out = v darker (lighter, inverted) than the mean of the max(5, n / 4) | 1 square around it, the border
    replicated: rectify.darker exactly, in integers (v * k^2 against the window's sum)."""
    n = v.shape[0]
    k = max(5, n // 4) | 1
    sums = _box_sums(v, k)
    kk = k * k
    for i in range(n):
        for j in range(n):
            out[i, j] = v[i, j] * kk > sums[i, j] if inverted else v[i, j] * kk < sums[i, j]


@njit
def _agreement(dark, mask, fdark):
    """Modules of mask where dark is fdark."""
    s = 0
    for i in range(dark.shape[0]):
        for j in range(dark.shape[1]):
            if mask[i, j] and dark[i, j] == fdark[i, j]:
                s += 1
    return s


@njit
def decide_best(vals, inverted, mask, fdark, deblur):
    """(dark, score) of rectify.best_dark from samples vals (int32 n x n): the plain decision, and where deblur
    the deblurred one (8 v - the 4 neighbours, in quarters: blur_deconvolve exactly), whichever agrees with
    fdark in more modules of mask (the plain one on a tie)."""
    n = vals.shape[0]
    v = vals.astype(np.int64)
    plain = np.empty((n, n), np.bool_)
    decide(v, inverted, plain)
    s0 = _agreement(plain, mask, fdark)
    if not deblur:
        return plain, s0
    d = np.empty_like(v)
    for i in range(n):
        for j in range(n):
            d[i, j] = (8 * v[i, j] - v[max(i - 1, 0), j] - v[min(i + 1, n - 1), j] - v[i, max(j - 1, 0)]
                       - v[i, min(j + 1, n - 1)])
    sharp = np.empty((n, n), np.bool_)
    decide(d, inverted, sharp)
    s1 = _agreement(sharp, mask, fdark)
    return (sharp, s1) if s1 > s0 else (plain, s0)


@njit
def _unit(size):
    src = np.zeros((4, 2), np.float32)
    s = np.float32(size)
    src[1, 0] = s
    src[2, 0] = s
    src[2, 1] = s
    src[3, 1] = s
    return src


@njit
def sample_at(grey, corners, size, inverted, mask, fdark, deblur):
    """decide_best of the grid sampled through corners (float64 (4, 2): TL, TR, BR, BL)."""
    h = homography(_unit(size), corners.astype(np.float32))
    return decide_best(grid_samples(grey, h, size), inverted, mask, fdark, deblur)


@njit
def _consider(grey, cc, size, inverted, mask, fdark, deblur, corners, dark, score, most):
    """One registration candidate: kept in (corners, dark, score[0]) when it scores more. False once no candidate
    can score more (every module of the mask right)."""
    if score[0] >= most:
        return False
    d, sv = sample_at(grey, cc, size, inverted, mask, fdark, deblur)
    if sv > score[0]:
        corners[:] = cc
        dark[:] = d
        score[0] = sv
    return True


@njit
def fourth_round(grey, size, inverted, mask, fdark, deblur, corners, dark, score, most, steps):
    """The fourth corner moved by a * (one module along the bottom edge) + b * (one along the right edge) for a, b
    in steps, not both 0, from where the kept candidate has it; the best kept."""
    c0 = corners.copy()
    ex = (c0[2] - c0[3]) / size
    ey = (c0[2] - c0[1]) / size
    for a in steps:
        for b in steps:
            if a != 0 or b != 0:
                cc = c0.copy()
                cc[2] = c0[2] + a * ex + b * ey
                if not _consider(grey, cc, size, inverted, mask, fdark, deblur, corners, dark, score, most):
                    return


@njit
def shift_scale_round(grey, size, inverted, mask, fdark, deblur, corners, dark, score, most):
    """The kept candidate's grid scaled by 0.985 / 1 / 1.015 about its centre and shifted by -1/4 / 0 / 1/4 module
    in x and y (in module coordinates, through its homography); the best kept."""
    src = _unit(size)
    h0 = homography(src, corners.astype(np.float32))
    half = np.float32(size / 2.0)
    for sc in (1.0, 0.985, 1.015):
        for dx in (-0.25, 0.0, 0.25):
            for dy in (-0.25, 0.0, 0.25):
                if sc == 1.0 and dx == 0.0 and dy == 0.0:
                    continue
                cc = np.empty((4, 2))
                for k in range(4):
                    x = (src[k, 0] - half) * np.float32(sc) + half + np.float32(dx)
                    y = (src[k, 1] - half) * np.float32(sc) + half + np.float32(dy)
                    px, py = _project(h0, x, y)
                    cc[k, 0] = px
                    cc[k, 1] = py
                if not _consider(grey, cc, size, inverted, mask, fdark, deblur, corners, dark, score, most):
                    return


@njit
def sharpness(grey, corners, size):
    """How sharp the samples of the grid through corners are: the sum of |sample - the mean of its 5 x 5
    neighbourhood| (x 25, in integers). Samples on module centres sit at the modules' own levels, those that
    drift onto module edges between them: the measure peaks where the grid sits on the code."""
    h = homography(_unit(size), corners.astype(np.float32))
    v = grid_samples(grey, h, size).astype(np.int64)
    sums = _box_sums(v, 5)
    s = 0
    for i in range(size):
        for j in range(size):
            s += abs(25 * v[i, j] - sums[i, j])
    return s


@njit
def sharpest_fourth(grey, corners, size, span, step):
    """corners with the fourth (BR) moved by a * (one module along the bottom edge) + b * (one along the right
    edge), a and b in -span..span by step, to where the samples are sharpest; then by a quarter of step around
    that once more."""
    best = corners.copy()
    for scale in (step, 0.25 * step):
        c0 = best.copy()
        ex = (c0[2] - c0[3]) / size
        ey = (c0[2] - c0[1]) / size
        top = -1
        k = int(round(span / scale)) if scale == step else 2
        for i in range(-k, k + 1):
            for j in range(-k, k + 1):
                cc = c0.copy()
                cc[2] = c0[2] + (i * scale) * ex + (j * scale) * ey
                s = sharpness(grey, cc, size)
                if s > top:
                    top = s
                    best = cc
    return best
