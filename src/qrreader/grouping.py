"""Grouping of finder patterns into codes (stage 4): triplets forming the right-angled corner of a code.

For three patterns of one polarity and similar module size (within 2.5x: perspective), the corner (top-left) is the one opposite
the longest side; the two legs must be of similar length, meet at roughly a right angle (perspective
allowed), and be 10..200 modules long (versions 1..40 have 14..170 modules between finder centres).
Which leg is top-right follows from the sign of the cross product in image coordinates (y down); a
mirrored code swaps the two, which the decoder tries as a second reading.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .finders import FinderPatterns

MAX_PATTERNS = 400    # per polarity, strongest first
EXHAUSTIVE = 40       # up to this many patterns every triple is scored; above, triples are predicted
MAX_TRIPLETS = 100


@dataclass
class Triplet:
    tl: int   # indices into the FinderPatterns
    tr: int
    bl: int
    score: float


def find_triplets(fp: FinderPatterns, max_triplets: int = MAX_TRIPLETS) -> list[Triplet]:
    out: list[Triplet] = []
    for pol in (0, 1):
        idx = np.nonzero(fp.pol == pol)[0][:MAX_PATTERNS]
        if len(idx) < 3:
            continue
        tri = _all_triples(len(idx)) if len(idx) <= EXHAUSTIVE else _predicted_triples(fp, idx)
        if len(tri):
            out.extend(_score(fp, idx[tri]))
    out.sort(key=lambda t: t.score)
    return out[:max_triplets]


def _all_triples(n: int) -> np.ndarray:
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    m = (i < j) & (j < k)
    return np.stack([i[m], j[m], k[m]], axis=1)


def _predicted_triples(fp: FinderPatterns, idx: np.ndarray) -> np.ndarray:
    """Dense scenes (dozens of codes): instead of all n^3 triples, for every ordered pair (corner a,
    leg b) of plausible length, look for a third pattern near a + (b - a) turned by +-90 degrees."""
    p = np.stack([fp.x[idx], fp.y[idx]], axis=1)
    m = fp.module[idx]
    n = len(idx)
    a, b = np.nonzero(~np.eye(n, dtype=bool))
    d = np.hypot(*(p[b] - p[a]).T)
    mm = 0.5 * (m[a] + m[b])
    ok = (d >= 10 * mm) & (d <= 200 * mm) & (np.maximum(m[a], m[b]) <= 2.5 * np.minimum(m[a], m[b]))
    a, b, d = a[ok], b[ok], d[ok]
    found = []
    for s in (1.0, -1.0):
        v = p[b] - p[a]
        pred = p[a] + s * np.stack([-v[:, 1], v[:, 0]], axis=1)
        for lo in range(0, len(a), 4096):                      # bounded memory: 4096 x n distances
            sl = slice(lo, lo + 4096)
            dist = np.linalg.norm(pred[sl, None, :] - p[None, :, :], axis=2)
            dist[np.arange(dist.shape[0]), a[sl]] = np.inf
            dist[np.arange(dist.shape[0]), b[sl]] = np.inf
            c = np.argmin(dist, axis=1)
            hit = dist[np.arange(dist.shape[0]), c] <= 0.45 * d[sl]
            found.append(np.stack([a[sl][hit], b[sl][hit], c[hit]], axis=1))
    tri = np.concatenate(found) if found else np.zeros((0, 3), int)
    return np.unique(np.sort(tri, axis=1), axis=0)


def _score(fp: FinderPatterns, tri: np.ndarray) -> list[Triplet]:
    p = np.stack([fp.x, fp.y], axis=1)[tri]                     # (T, 3, 2)
    mod = fp.module[tri]                                         # (T, 3)
    # side opposite vertex v: between the other two
    opp = np.stack([np.linalg.norm(p[:, 1] - p[:, 2], axis=1),
                    np.linalg.norm(p[:, 0] - p[:, 2], axis=1),
                    np.linalg.norm(p[:, 0] - p[:, 1], axis=1)], axis=1)
    corner = np.argmax(opp, axis=1)
    t = np.arange(len(tri))
    a = p[t, corner]
    b = p[t, (corner + 1) % 3]
    c = p[t, (corner + 2) % 3]
    u, v = b - a, c - a
    lu, lv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
    cosang = np.einsum("ij,ij->i", u, v) / np.maximum(lu * lv, 1e-9)
    mmin, mmax = mod.min(axis=1), mod.max(axis=1)
    mmean = mod.mean(axis=1)
    legs = 0.5 * (lu + lv) / np.maximum(mmean, 1e-9)           # modules between finder centres
    ratio = np.maximum(lu, lv) / np.maximum(np.minimum(lu, lv), 1e-9)
    ok = ((mmax <= 2.5 * mmin) & (ratio <= 1.8) & (np.abs(cosang) <= 0.6)
          & (legs >= 10) & (legs <= 200))
    score = np.abs(cosang) + (ratio - 1.0) + 0.5 * (mmax / np.maximum(mmin, 1e-9) - 1.0)
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    res = []
    for ti in np.nonzero(ok)[0]:
        tl = int(tri[ti, corner[ti]])
        o1 = int(tri[ti, (corner[ti] + 1) % 3])
        o2 = int(tri[ti, (corner[ti] + 2) % 3])
        tr, bl = (o1, o2) if cross[ti] > 0 else (o2, o1)
        res.append(Triplet(tl, tr, bl, float(score[ti])))
    return res
