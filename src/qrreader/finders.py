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

from .jit import njit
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
        if d.ndim == 1 and np.ndim(i) == 0:        # one pattern, one direction: compiled, not ten NumPy calls
            return np.float64(_module_along(float(self.module_x[i]), float(self.module_y[i]), d[0], d[1]))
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


@njit(error_model="numpy")            # 0 / 0 is NaN, as in NumPy (a zero direction)
def _module_along(mx, my, dx, dy):
    """FinderPatterns.module_along of one pattern (modules mx, my) along (dx, dy), in NumPy's operations (Numba's
    np.hypot is NumPy's, bit for bit; math.hypot is not: test_finders.py)."""
    n = max(np.hypot(dx, dy), 1e-12)
    c, s = abs(dx) / n, abs(dy) / n
    a, b = c / mx, s / my
    return max(c, s) / np.sqrt(a * a + b * b)


def chord_module(dark: np.ndarray, x: float, y: float, d, pol: int, m: float):
    """Module size along image direction d of the finder pattern centred at (x, y), measured on the binary
    image: from the centre along -d and +d, the centre run, the light ring and the dark ring; the chord
    between the dark ring's outer ends is 7 modules along d, whatever the pattern's rotation and
    foreshortening (a line keeps its ratios under an affine map). module_along's model from the row and
    column runs cannot follow a foreshortening that is diagonal to the image axes: a 40-degree tilt gave
    legs of 33 and 18 modules for 22 (test_grouping.py::test_a_diagonally_foreshortened_code_makes_its_triplet).
    None when the runs are not a finder's (m: the pattern's module, for the reach)."""
    unit = _chord_module(dark, float(x), float(y), float(d[0]), float(d[1]), int(pol), float(m))
    return None if unit < 0 else unit


@njit
def _chord_module(dark, x, y, dx, dy, pol, m):
    """chord_module compiled (test_grouping.py: the NumPy original): the unit, or -1.0 for None."""
    nd = max(np.hypot(dx, dy), 1e-12)
    ux, uy = dx / nd, dy / nd
    h, w = dark.shape
    steps = int(np.ceil((7.0 * m + 1.0 - 0.5) / 0.5))     # np.arange(0.5, 7 m + 1, 0.5): 0.5 + 0.5 i, exact
    ends = np.zeros((2, 3))
    for side in range(2):
        sgn = 1.0 if side == 0 else -1.0
        found = 0
        prev = False
        for i in range(steps):
            t = 0.5 + 0.5 * i
            ix = np.int64(np.rint(x + sgn * t * ux))
            iy = np.int64(np.rint(y + sgn * t * uy))
            if not (0 <= ix < w and 0 <= iy < h):
                break                                     # the line stops at the image's edge
            v = (dark[iy, ix] ^ pol) != 0                 # the finder's own colour
            if i == 0:
                if not v:
                    return -1.0
            elif v != prev:
                ends[side, found] = t - 0.25              # centre run, light ring, dark ring: their outer ends
                found += 1
                if found == 3:
                    break
            prev = v
        if found < 3:
            return -1.0
    a1, b1, c1 = ends[0, 0], ends[0, 1], ends[0, 2]
    a2, b2, c2 = ends[1, 0], ends[1, 1], ends[1, 2]
    unit = (c1 + c2) / 7.0
    lo = min(min(b1 - a1, c1 - b1), min(b2 - a2, c2 - b2))
    hi = max(max(b1 - a1, c1 - b1), max(b2 - a2, c2 - b2))
    if not (1.8 * unit <= a1 + a2 <= 4.2 * unit and lo >= 0.4 * unit and hi <= 1.8 * unit):
        return -1.0
    return unit


def cluster_hits(h: Hits) -> Clusters:
    """The hits of one scan direction grouped into clusters: a hit joins the nearest hit to its left within a module
    on each of the next two lines, of the same polarity and a similar total width (perspective changes it slowly
    from line to line); each cluster's mean centre, mean line, first and last line, mean width, count."""
    n = len(h)
    if n == 0:
        z = np.zeros(0)
        return Clusters(z, z, z, z, z, z, np.zeros(0, np.uint8))
    f = np.ascontiguousarray
    out = _cluster_rows(f(h.line, np.int64), f(h.pos2, np.int64), f(h.width, np.int64), f(h.pol, np.int64))
    return Clusters(*out[:6], out[6].astype(np.uint8))


@njit
def _by_polarity(line, pos2, pol, key):
    """np.argsort(key, kind="mergesort"): for hits already in (line, pos2) order (as Hits are) the polarity-0
    hits in their order, then the polarity-1 ones; a full sort otherwise (13 of a call's 60 us at 300 hits)."""
    n = len(line)
    for i in range(n - 1):
        if line[i] > line[i + 1] or (line[i] == line[i + 1] and pos2[i] > pos2[i + 1]):
            return np.argsort(key, kind="mergesort")
    order = np.empty(n, np.int64)
    k = 0
    for p in (0, 1):
        for i in range(n):
            if pol[i] == p:
                order[k] = i
                k += 1
    if k < n:                                   # a polarity other than 0 and 1
        return np.argsort(key, kind="mergesort")
    return order


@njit
def _lower_bound(a, v, lo):
    """np.searchsorted(a, v, side="left") for sorted a whose items before lo are all below v (Numba's
    searchsorted took ~60 ns a call, most of cluster_hits' time)."""
    hi = len(a)
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit
def _cluster_rows(line, pos2, width, pol):
    """cluster_hits compiled: the hits sorted by (polarity, line, position), for each the first hit at or right of
    its position - one module on the next two lines (binary searches), joined by union-find under the smallest
    index (the labels the NumPy min-propagation gave), the sums in hit order (test_finders.py compares both)."""
    n = len(line)
    span = pos2.max() + 4 * width.max() + 8
    nlines = line.max() + 4
    key = (pol * nlines + line) * span + pos2
    order = _by_polarity(line, pos2, pol, key)
    skey = key[order]
    root = np.arange(n)

    def find(i):
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    for dl in (1, 2):
        for t in range(n):
            i = order[t]
            tol2 = max(2, (2 * width[i]) // 7)          # one module, in half pixels
            lo = _lower_bound(skey, skey[t] + dl * span - tol2, t + 1)
            if lo >= n or skey[lo] > skey[t] + dl * span + tol2:
                continue
            j = order[lo]                               # nearest-left candidate in the next line(s)
            if 4 * width[j] >= 3 * width[i] and 4 * width[i] >= 3 * width[j]:
                ri, rj = find(i), find(j)
                if ri != rj:
                    root[max(ri, rj)] = min(ri, rj)
    lab = np.empty(n, np.int64)
    index = np.full(n, -1, np.int64)                    # root -> 0..k-1 in the order of the roots
    k = 0
    for i in range(n):
        r = find(i)
        if r == i:
            index[i] = k
            k += 1
    for i in range(n):
        lab[i] = index[find(i)]
    cnt = np.zeros(k)
    along = np.zeros(k)
    across = np.zeros(k)
    wsum = np.zeros(k)
    lo_line = np.full(k, 9223372036854775807)           # the int64 maximum
    hi_line = np.full(k, -1)
    cpol = np.zeros(k, np.int64)
    for i in range(n):
        c = lab[i]
        cnt[c] += 1.0
        along[c] += pos2[i] * 0.5
        across[c] += line[i]
        wsum[c] += width[i]
        lo_line[c] = min(lo_line[c], line[i])
        hi_line[c] = max(hi_line[c], line[i])
        cpol[c] = pol[i]
    return (along / cnt, across / cnt, lo_line.astype(np.float64), hi_line.astype(np.float64), wsum / cnt, cnt,
            cpol)


def _keep_plausible(c: Clusters) -> Clusters:
    """A cluster through a finder centre spans about 3 modules (3/7 of the width) of lines; keep those
    that span at least a tenth of that (blur, noise and rotation lose lines), and at least 2 lines."""
    return Clusters(*_plausible(c.along, c.across, c.lo, c.hi, c.width, c.count, c.pol))


@njit
def _plausible(along, across, lo, hi, width, count, pol):
    """_keep_plausible's clusters (at most MAX_CLUSTERS, the most hits; in their order), in one call instead of
    fifteen NumPy ones (test_finders.py: NumPy's selection)."""
    n = len(along)
    idx = np.empty(n, np.int64)
    k = 0
    for i in range(n):
        if count[i] >= max(2.0, 0.1 * 3.0 * width[i] / 7.0) and (hi[i] - lo[i] + 1) <= 1.5 * width[i]:
            idx[k] = i
            k += 1
    idx = idx[:k]
    if k > MAX_CLUSTERS:
        idx = np.sort(idx[np.argsort(-count[idx], kind="mergesort")[:MAX_CLUSTERS]])
    return along[idx], across[idx], lo[idx], hi[idx], width[idx], count[idx], pol[idx]


def find_patterns(rows: Hits, cols: Hits) -> FinderPatterns:
    """Finder patterns from the hits of both scan directions."""
    rc = _keep_plausible(cluster_hits(rows))
    cc = _keep_plausible(cluster_hits(cols))
    if len(rc.along) == 0 or len(cc.along) == 0:
        z = np.zeros(0)
        return FinderPatterns(z, z, z, z, np.zeros(0, np.uint8), z)
    ri2, ci2 = _pair_clusters(rc.along, rc.across, rc.lo, rc.hi, rc.width, rc.pol,
                              cc.along, cc.across, cc.lo, cc.hi, cc.width, cc.pol)
    if len(ri2) == 0:
        z = np.zeros(0)
        return FinderPatterns(z, z, z, z, np.zeros(0, np.uint8), z)
    fp = FinderPatterns(
        x=rc.along[ri2], y=cc.along[ci2],
        module_x=rc.width[ri2] / 7.0, module_y=cc.width[ci2] / 7.0,
        pol=rc.pol[ri2], strength=rc.count[ri2] + cc.count[ci2])
    o3 = np.lexsort((fp.x, fp.y, -fp.strength))   # deterministic order: strongest first
    return fp.take(o3)


@njit
def _pair_clusters(r_along, r_across, r_lo, r_hi, r_width, r_pol, c_along, c_across, c_lo, c_hi, c_width, c_pol):
    """(row clusters, column clusters) paired into finder patterns, in the patterns' order: the pairs that cross
    (each one's centre within the other's span, a module of slack and half a pixel), close (centres within two),
    of similar widths and one polarity; best (closest centres) first, a row cluster's best pair only, then a
    column cluster's first pair only. The column clusters looked at for a row cluster are those within the
    largest possible two tolerances of its x (a textured photo makes 2,000 x 2,500 pairs), row by row in x
    order, then ordered by column cluster as over the full matrix (test_finders.py: the NumPy version's)."""
    nr = len(r_along)
    by_x = np.argsort(c_across, kind="mergesort")
    sx = c_across[by_x]
    cwmax = c_width.max()
    lo = np.empty(nr, np.int64)
    hi = np.empty(nr, np.int64)
    for i in range(nr):
        reach = 2 * (0.5 + 0.5 * (r_width[i] + cwmax) / 14.0)
        lo[i] = np.searchsorted(sx, r_along[i] - reach, side="left")
        hi[i] = np.searchsorted(sx, r_along[i] + reach, side="right")
    total = 0
    for i in range(nr):
        total += max(hi[i] - lo[i], 0)
    ri = np.empty(total, np.int64)
    ci = np.empty(total, np.int64)
    k = 0
    for i in range(nr):
        first = k
        rx, ry, rw = r_along[i], r_across[i], r_width[i]
        for t in range(lo[i], hi[i]):
            j = by_x[t]
            cx, cy, cw = c_across[j], c_along[j], c_width[j]
            tol = 0.5 + 0.5 * (rw + cw) / 14.0                # one module (mean of both), + half a pixel
            if not (rx >= c_lo[j] - tol and rx <= c_hi[j] + tol and cy >= r_lo[i] - tol and cy <= r_hi[i] + tol):
                continue
            if not (abs(rx - cx) <= 2 * tol and abs(ry - cy) <= 2 * tol):
                continue
            if not (rw <= 3.0 * cw and cw <= 3.0 * rw and r_pol[i] == c_pol[j]):   # perspective: one way
                continue
            ri[k] = i
            ci[k] = j
            k += 1
        ci[first:k] = np.sort(ci[first:k])                    # row-major: by column cluster within a row
    ri, ci = ri[:k], ci[:k]
    d = np.empty(k)
    for t in range(k):
        d[t] = np.hypot(r_along[ri[t]] - c_across[ci[t]], r_across[ri[t]] - c_along[ci[t]])
    o = np.argsort(d, kind="mergesort")
    row_used = np.zeros(nr, np.bool_)
    col_used = np.zeros(len(c_along), np.bool_)
    out_r = np.empty(k, np.int64)
    out_c = np.empty(k, np.int64)
    n = 0
    for t in o:
        if row_used[ri[t]]:
            continue
        row_used[ri[t]] = True                                # a row cluster's best pair, taken or not
        if col_used[ci[t]]:
            continue
        col_used[ci[t]] = True
        out_r[n] = ri[t]
        out_c[n] = ci[t]
        n += 1
    return out_r[:n], out_c[:n]
