"""Clustering of row and column hits into finder patterns (stage 3, thesis 4.1.3-4.1.4).

Row hits of one finder pattern lie on consecutive rows with nearly the same centre and width; they are
linked row to row (a gap of one row is bridged) and the linked groups are the row clusters. Column hits
give column clusters the same way. A finder pattern is a row cluster and a column cluster of the same
polarity that cross each other: the row cluster's centre x lies in the column cluster's column span and
the column cluster's centre y in the row cluster's row span, with similar sizes. Its centre is
(x of the row cluster, y of the column cluster): both are means of run midpoints, the precise coordinates.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scan import Hits

MAX_CLUSTERS = 3000   # per direction; the strongest kept (textures can make many)


@dataclass
class Clusters:
    along: np.ndarray   # mean centre along the lines (px)
    across: np.ndarray  # mean line index (px)
    lo: np.ndarray      # first line
    hi: np.ndarray      # last line
    width: np.ndarray   # mean total width (px)
    count: np.ndarray   # number of hits
    pol: np.ndarray


@dataclass
class FinderPatterns:
    x: np.ndarray
    y: np.ndarray
    module_x: np.ndarray   # module size seen along rows (px)
    module_y: np.ndarray   # module size seen along columns (px)
    pol: np.ndarray        # 0 normal, 1 inverted
    strength: np.ndarray   # hits in the two clusters

    def __len__(self):
        return len(self.x)

    @property
    def module(self) -> np.ndarray:
        return 0.5 * (self.module_x + self.module_y)

    def module_along(self, i, d) -> np.ndarray:
        """Module size of pattern(s) i along image direction(s) d. Row and column runs give the module
        along x and y (foreshortened differently under perspective); along a slanted direction, the
        ellipse through both, and undone the stretch that a rotated pattern's runs show
        (1 / max(|cos|, |sin|) of the angle)."""
        d = np.asarray(d, np.float64)
        n = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-12)
        c, s = np.abs(d[..., 0]) / n, np.abs(d[..., 1]) / n
        mx, my = self.module_x[i], self.module_y[i]
        return np.maximum(c, s) / np.sqrt((c / mx) ** 2 + (s / my) ** 2)

    @staticmethod
    def concat(parts: list) -> "FinderPatterns":
        """Patterns of several parts of a frame, strongest first as find_patterns orders them."""
        if len(parts) == 1:
            return parts[0]
        fp = FinderPatterns(*(np.concatenate([getattr(p, f) for p in parts])
                              for f in ("x", "y", "module_x", "module_y", "pol", "strength")))
        return fp.take(np.lexsort((fp.x, fp.y, -fp.strength)))

    def take(self, idx) -> "FinderPatterns":
        return FinderPatterns(self.x[idx], self.y[idx], self.module_x[idx], self.module_y[idx],
                              self.pol[idx], self.strength[idx])


def chord_module(dark: np.ndarray, x: float, y: float, d, pol: int, m: float):
    """Module size along image direction d of the finder pattern centred at (x, y), measured on the binary
    image: from the centre along -d and +d, the centre run, the light ring and the dark ring; the chord
    between the dark ring's outer ends is 7 modules along d, whatever the pattern's rotation and
    foreshortening (a line keeps its ratios under an affine map). module_along's model from the row and
    column runs cannot follow a foreshortening that is diagonal to the image axes: a 40-degree tilt gave
    legs of 33 and 18 modules for 22 (test_grouping.py::test_a_diagonally_foreshortened_code_makes_its_triplet).
    None when the runs are not a finder's (m: the pattern's module, for the reach)."""
    d = np.asarray(d, np.float64)
    dn = d / max(float(np.hypot(d[0], d[1])), 1e-12)
    h, w = dark.shape
    t = np.arange(0.5, 7.0 * m + 1.0, 0.5)       # the ring's outer edge is 3.5 modules out
    ends = []
    for sgn in (1.0, -1.0):
        ix = np.rint(x + sgn * t * dn[0]).astype(np.int64)
        iy = np.rint(y + sgn * t * dn[1]).astype(np.int64)
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        k = len(t) if inside.all() else int(np.argmin(inside))
        v = (dark[iy[:k], ix[:k]] ^ pol) != 0          # the finder's own colour
        flips = np.nonzero(v[1:] != v[:-1])[0] + 1        # first index of each new run
        if k == 0 or not v[0] or len(flips) < 3:
            return None
        ends.append(t[flips[:3]] - 0.25)                  # centre run, light ring, dark ring: their outer ends
    (a1, b1, c1), (a2, b2, c2) = ends
    unit = (c1 + c2) / 7.0
    rings = np.array([b1 - a1, c1 - b1, b2 - a2, c2 - b2])
    if not (1.8 * unit <= a1 + a2 <= 4.2 * unit and rings.min() >= 0.4 * unit and rings.max() <= 1.8 * unit):
        return None
    return float(unit)


def _connected_labels(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected components of an undirected graph given by edge lists, by min-label propagation with
    pointer jumping (vectorized; converges in a few rounds for the short chains clusters make)."""
    labels = np.arange(n)
    if len(a) == 0:
        return labels
    while True:
        m = np.minimum(labels[a], labels[b])
        new = labels.copy()
        np.minimum.at(new, a, m)
        np.minimum.at(new, b, m)
        new = new[new]
        new = new[new]
        if np.array_equal(new, labels):
            return labels
        labels = new


def cluster_hits(h: Hits) -> Clusters:
    n = len(h)
    if n == 0:
        z = np.zeros(0)
        return Clusters(z, z, z, z, z, z, np.zeros(0, np.uint8))
    line = h.line.astype(np.int64)
    pos2 = h.pos2.astype(np.int64)
    width = h.width.astype(np.int64)
    pol = h.pol.astype(np.int64)
    span = int(pos2.max()) + 4 * int(width.max()) + 8
    nlines = int(line.max()) + 4
    key = (pol * nlines + line) * span + pos2          # sorted order of hits: pol, line, position
    order = np.argsort(key, kind="stable")
    skey = key[order]
    a_list, b_list = [], []
    tol2 = np.maximum(2, (2 * width) // 7)              # one module, in half pixels
    stol2 = tol2[order]
    for dl in (1, 2):
        # searched in sorted order (nearly sorted needles: several times faster), results by hit
        lo = np.empty(n, np.int64)
        hi = np.empty(n, np.int64)
        lo[order] = np.searchsorted(skey, skey + (dl * span) - stol2, side="left")
        hi[order] = np.searchsorted(skey, skey + (dl * span) + stol2, side="right")
        has = hi > lo
        i = np.nonzero(has)[0]
        j = order[lo[has]]                              # nearest-left candidate in the next line(s)
        # similar total width (perspective changes it slowly from line to line)
        wi, wj = width[i], width[j]
        ok = (4 * wj >= 3 * wi) & (4 * wi >= 3 * wj)
        a_list.append(i[ok])
        b_list.append(j[ok])
    a = np.concatenate(a_list)
    b = np.concatenate(b_list)
    lab = _connected_labels(n, a, b)
    present = np.zeros(n, bool)                         # labels -> 0..k-1 in order (np.unique's inverse)
    present[lab] = True
    lab = (np.cumsum(present) - 1)[lab]
    k = lab.max() + 1
    cnt = np.bincount(lab, minlength=k).astype(np.float64)
    along = np.bincount(lab, pos2 * 0.5, minlength=k) / cnt
    across = np.bincount(lab, line, minlength=k) / cnt
    wmean = np.bincount(lab, width, minlength=k) / cnt
    lo = np.full(k, np.iinfo(np.int64).max)
    hi = np.full(k, -1)
    np.minimum.at(lo, lab, line)
    np.maximum.at(hi, lab, line)
    cpol = np.zeros(k, np.int64)
    cpol[lab] = pol
    return Clusters(along, across, lo.astype(np.float64), hi.astype(np.float64), wmean, cnt,
                    cpol.astype(np.uint8))


def _keep_plausible(c: Clusters) -> Clusters:
    """A cluster through a finder centre spans about 3 modules (3/7 of the width) of lines; keep those
    that span at least a tenth of that (blur, noise and rotation lose lines), and at least 2 lines."""
    need = np.maximum(2, 0.1 * 3.0 * c.width / 7.0)
    ok = (c.count >= need) & ((c.hi - c.lo + 1) <= 1.5 * c.width)
    idx = np.nonzero(ok)[0]
    if len(idx) > MAX_CLUSTERS:
        idx = idx[np.argsort(-c.count[idx], kind="stable")[:MAX_CLUSTERS]]
        idx.sort()
    return Clusters(*(getattr(c, f)[idx] for f in ("along", "across", "lo", "hi", "width", "count", "pol")))


def find_patterns(rows: Hits, cols: Hits) -> FinderPatterns:
    """Finder patterns from the hits of both scan directions."""
    rc = _keep_plausible(cluster_hits(rows))
    cc = _keep_plausible(cluster_hits(cols))
    if len(rc.along) == 0 or len(cc.along) == 0:
        z = np.zeros(0)
        return FinderPatterns(z, z, z, z, np.zeros(0, np.uint8), z)
    # candidate pairs: a column cluster whose x is within the largest possible 2 * tol (below) of the
    # row cluster's (a window in the clusters sorted by x instead of every row x column pair: a textured
    # photo makes 2,000 x 2,500 of them)
    by_x = np.argsort(cc.across, kind="stable")
    sx = cc.across[by_x]
    reach = 2 * (0.5 + 0.5 * (rc.width + cc.width.max()) / 14.0)
    lo = np.searchsorted(sx, rc.along - reach, side="left")
    hi = np.searchsorted(sx, rc.along + reach, side="right")
    cnt = hi - lo
    ri = np.repeat(np.arange(len(rc.along)), cnt)
    ci = by_x[np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt) + np.repeat(lo, cnt)]
    # row cluster: x = along, y = across; column cluster: x = across, y = along
    rx, ry = rc.along[ri], rc.across[ri]
    cx, cy = cc.across[ci], cc.along[ci]
    rw, cw = rc.width[ri], cc.width[ci]
    tol = 0.5 + 0.5 * (rw + cw) / 14.0                      # one module (mean of both), + half a pixel
    cross = ((rx >= cc.lo[ci] - tol) & (rx <= cc.hi[ci] + tol)
             & (cy >= rc.lo[ri] - tol) & (cy <= rc.hi[ri] + tol))
    close = (np.abs(rx - cx) <= 2 * tol) & (np.abs(ry - cy) <= 2 * tol)
    similar = (rw <= 3.0 * cw) & (cw <= 3.0 * rw)           # strong perspective foreshortens one way
    same = rc.pol[ri] == cc.pol[ci]
    ok = np.nonzero(cross & close & similar & same)[0]
    ri, ci = ri[ok], ci[ok]
    o = np.lexsort((ci, ri))                                # row-major, as over the full matrix
    ri, ci = ri[o], ci[o]
    if len(ri) == 0:
        z = np.zeros(0)
        return FinderPatterns(z, z, z, z, np.zeros(0, np.uint8), z)
    # one-to-one: best pairs first (closest centres), each cluster used once
    d = np.hypot(rc.along[ri] - cc.across[ci], rc.across[ri] - cc.along[ci])
    o = np.argsort(d, kind="stable")
    ri, ci = ri[o], ci[o]
    _, first_r = np.unique(ri, return_index=True)
    keep = np.zeros(len(ri), bool)
    keep[first_r] = True
    ri2, ci2 = ri[keep], ci[keep]
    o2 = np.argsort(d[o][keep], kind="stable")
    ri2, ci2 = ri2[o2], ci2[o2]
    _, first_c = np.unique(ci2, return_index=True)
    ri2, ci2 = ri2[np.sort(first_c)], ci2[np.sort(first_c)]
    fp = FinderPatterns(
        x=rc.along[ri2], y=cc.along[ci2],
        module_x=rc.width[ri2] / 7.0, module_y=cc.width[ci2] / 7.0,
        pol=rc.pol[ri2], strength=rc.count[ri2] + cc.count[ci2])
    o3 = np.lexsort((fp.x, fp.y, -fp.strength))   # deterministic order: strongest first
    return fp.take(o3)
