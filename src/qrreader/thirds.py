"""Stage 4's search in dense scenes: for each predicted third-finder place, the nearest finder pattern (grouping.py
asks it of every ordered pair of plausible legs). nearest_thirds is the NumPy reference (and the contract the
OpenCL kernel, kernels/grouping.cl, keeps); nearest_thirds_compiled the CPU backend's."""
from __future__ import annotations

import numpy as np

from .jit import njit

_BAND = 64.0   # px: nearest_thirds searches patterns in horizontal bands this tall, sorted by x within each


def nearest_thirds(points: np.ndarray, pred: np.ndarray, a: np.ndarray, b: np.ndarray,
                   reach: np.ndarray):
    """For each prediction pred[i] (float32 (P, 2)): the nearest of points (float32 (n, 2)) other than a[i]
    and b[i], the smallest index on ties, with its squared distance as float32 arithmetic gives it
    ((px - x)^2 + (py - y)^2, as kernels/grouping.cl computes it). Exact where that point lies within
    reach[i] (float64) in x and y; where none does, the distance is larger than reach[i]^2 (index: any).
    NumPy: only the points in that square are measured, found by x in each _BAND-tall band it touches."""
    n = len(points)
    best = np.full(len(pred), np.inf, np.float32)
    idx = np.full(len(pred), n, np.int64)
    if n == 0 or len(pred) == 0:
        return best, idx
    # one sorted key per point: its band, then x (exact in float64: bands are integers, x a float32)
    xs64 = points[:, 0].astype(np.float64)
    band = np.floor(points[:, 1].astype(np.float64) / _BAND)
    r_max = float(reach.max())
    x0 = float(xs64.min()) - r_max - 8
    span = float(xs64.max()) - x0 + r_max + 8
    key = band * span + (xs64 - x0)
    order = np.argsort(key, kind="stable")
    keys = key[order]
    px, py = pred[:, 0].astype(np.float64), pred[:, 1].astype(np.float64)
    b_lo = np.floor((py - reach) / _BAND)
    nb = (np.floor((py + reach) / _BAND) - b_lo).astype(np.int64) + 1        # bands the square touches
    qb = np.repeat(np.arange(len(pred)), nb)                                   # (prediction, band) rows
    bb = np.repeat(b_lo, nb) + (np.arange(nb.sum()) - np.repeat(np.cumsum(nb) - nb, nb))
    first = np.searchsorted(keys, bb * span + (px[qb] - reach[qb] - x0), side="left")
    last = np.searchsorted(keys, bb * span + (px[qb] + reach[qb] - x0), side="right")
    cnt = last - first
    rows = np.nonzero(cnt > 0)[0]
    if not len(rows):
        return best, idx
    cnt = cnt[rows]
    q = np.repeat(qb[rows], cnt)                                               # prediction of each candidate
    starts = np.cumsum(cnt) - cnt
    j = order[np.repeat(first[rows], cnt) + (np.arange(cnt.sum()) - np.repeat(starts, cnt))]
    # candidates grouped by prediction (rows come in prediction order): one segment each
    seg = np.concatenate([[0], np.nonzero(np.diff(q))[0] + 1])
    qi = q[seg]
    dx = pred[q, 0] - points[j, 0]
    dy = pred[q, 1] - points[j, 1]
    d2 = dx * dx + dy * dy
    d2[(j == a[q]) | (j == b[q])] = np.inf
    m = np.minimum.reduceat(d2, seg)
    seg_len = np.diff(np.concatenate([seg, [len(q)]]))
    best[qi] = m
    idx[qi] = np.minimum.reduceat(np.where(d2 == np.repeat(m, seg_len), j, n), seg)   # smallest index on ties
    return best, idx


def nearest_thirds_compiled(points: np.ndarray, pred: np.ndarray, a: np.ndarray, b: np.ndarray,
                            reach: np.ndarray):
    """nearest_thirds' contract, compiled (the CPU backend's): the points sorted by band, then x, once; each
    prediction measures only the points within reach[i] of it in x and y. The same hits as nearest_thirds
    (test_grouping.py): a hit lies within its square, where both measure every point."""
    n, count = len(points), len(pred)
    best = np.full(count, np.inf, np.float32)
    idx = np.full(count, n, np.int64)
    if n == 0 or count == 0:
        return best, idx
    points = np.ascontiguousarray(points, np.float32)
    band = np.floor(points[:, 1].astype(np.float64) / _BAND).astype(np.int64)
    order = np.lexsort((points[:, 0], band)).astype(np.int64)
    b0 = int(band.min())
    starts = np.searchsorted(band[order], np.arange(b0, int(band.max()) + 2)).astype(np.int64)
    _nearest_rows(points, order, points[order, 0].astype(np.float64), b0, starts,
                  np.ascontiguousarray(pred, np.float32), np.ascontiguousarray(a, np.int64),
                  np.ascontiguousarray(b, np.int64), np.ascontiguousarray(reach, np.float64), best, idx)
    return best, idx


@njit
def _nearest_rows(points, order, xs, b0, starts, pred, a, b, reach, best, idx):
    """nearest_thirds_compiled's loop: for each prediction, the bands its square touches, in each the points
    whose x is within reach (a binary search), those within reach in y measured in float32."""
    nb = len(starts) - 1
    for q in range(len(pred)):
        px, py, r = np.float64(pred[q, 0]), np.float64(pred[q, 1]), reach[q]
        lo = max(np.int64(np.floor((py - r) / _BAND)) - b0, 0)
        hi = min(np.int64(np.floor((py + r) / _BAND)) - b0, nb - 1)
        bd, bi = np.float32(np.inf), len(points)
        for bb in range(lo, hi + 1):
            s, e = starts[bb], starts[bb + 1]
            t = s + np.searchsorted(xs[s:e], px - r)
            while t < e and xs[t] <= px + r:
                j = order[t]
                t += 1
                if j == a[q] or j == b[q] or abs(np.float64(points[j, 1]) - py) > r:
                    continue
                dx = pred[q, 0] - points[j, 0]
                dy = pred[q, 1] - points[j, 1]
                d2 = dx * dx + dy * dy
                if d2 < bd or (d2 == bd and j < bi):
                    bd, bi = d2, j
        best[q] = bd
        idx[q] = bi
