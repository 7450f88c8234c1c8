"""CPU backend (compiled): stages 1-2 fused in one pass over the frame, row by row, on one core.

Each row's window sums are made once (a ring of the window's rows), the columns' sums slide down by one row, the
row is thresholded ((grey + C) * area < sum: threshold.py's test), its runs scanned for 1:1:3:1:1 as it is made,
and each column's runs carried on in per-column state; so the frame is read once and the dark image written
once. Bit for bit the NumPy reference's and the OpenCL kernels' answers (test_scan.py); no kernel launches, no
threads of its own (the node's CPU stays the robot's).
"""
from __future__ import annotations

import time

import numpy as np

from ..grouping import nearest_thirds
from ..jit import njit
from ..scan import Hits
from ..threshold import clamp_c


@njit
def _finder(l0, l1, l2, l3, l4, tol1, tolc):
    """The total width of five runs in the ratio 1:1:3:1:1 (scan.py's integer test), or 0."""
    t = l0 + l1 + l2 + l3 + l4
    if t < 7 or abs(70 * l2 - 30 * t) > tolc * t:
        return 0
    if (abs(70 * l0 - 10 * t) > tol1 * t or abs(70 * l1 - 10 * t) > tol1 * t or abs(70 * l3 - 10 * t) > tol1 * t
            or abs(70 * l4 - 10 * t) > tol1 * t):
        return 0
    return t


@njit
def _grow(buf, n):
    """buf (k, 4) with room for at least n + 1 rows."""
    if n < buf.shape[0]:
        return buf
    out = np.empty((2 * buf.shape[0] + 16, 4), np.int32)
    out[:n] = buf[:n]
    return out


@njit
def _row_sums(g, r, out):
    """Sums of g (one row, uint8) over the window [x - r, x + r] clamped to the row."""
    w = g.shape[0]
    s = 0
    for x in range(0, min(r, w - 1) + 1):
        s += g[x]
    for x in range(w):
        out[x] = s
        if x + r + 1 < w:
            s += g[x + r + 1]
        if x - r >= 0:
            s -= g[x - r]


@njit
def threshold_scan(grey, window, c, tol1, tolc, max_hits):
    """(dark uint8 0/1, row hits (n, 4), column hits (m, 4)) of a uint8 frame: threshold.threshold and
    scan.scan in one pass. A hit is (line, centre of the middle run in half pixels, total width, polarity),
    sorted by line and position, at most max_hits a line (<= 0: all), the first along it."""
    h, w = grey.shape
    r = window // 2
    limit = max_hits if max_hits > 0 else 1 << 30
    dark = np.empty((h, w), np.uint8)
    ax = window_area_c(w, r)
    ay = window_area_c(h, r)
    ring = np.empty((2 * r + 2, w), np.int32)        # the row sums of the window's rows (and the next one)
    col = np.zeros(w, np.int32)                      # the window's sum at each column of the current row
    for y in range(min(r, h - 1) + 1):
        _row_sums(grey[y], r, ring[y % (2 * r + 2)])
        col += ring[y % (2 * r + 2)]
    rows = np.empty((max(h, 16), 4), np.int32)
    nrows = 0
    # each column's scan state: the last five runs (c4 the newest), how many, the current colour and run start
    c0 = np.zeros(w, np.int32)
    c1 = np.zeros(w, np.int32)
    c2 = np.zeros(w, np.int32)
    c3 = np.zeros(w, np.int32)
    c4 = np.zeros(w, np.int32)
    cn = np.zeros(w, np.int32)
    cstart = np.zeros(w, np.int32)
    cfound = np.zeros(w, np.int32)
    cols = np.empty((max(w, 16), 4), np.int32)       # (x, pos2, width, pol), in the order found (by row)
    ncols = 0
    for y in range(h):
        g = grey[y]
        d = dark[y]
        a = ay[y]
        for x in range(w):
            d[x] = 1 if (np.int32(g[x]) + c) * (a * ax[x]) < col[x] else 0
        # the row's runs
        l0 = l1 = l2 = l3 = l4 = 0
        n = 0
        found = 0
        start = 0
        cur = d[0]
        for x in range(1, w + 1):
            if x < w and d[x] == cur:
                continue
            l0, l1, l2, l3, l4 = l1, l2, l3, l4, x - start
            n += 1
            if n >= 5 and found < limit:
                t = _finder(l0, l1, l2, l3, l4, tol1, tolc)
                if t:
                    rows = _grow(rows, nrows)
                    rows[nrows, 0] = y
                    rows[nrows, 1] = 2 * (start - l3) - l2
                    rows[nrows, 2] = t
                    rows[nrows, 3] = 1 - cur
                    nrows += 1
                    found += 1
            start = x
            if x < w:
                cur = d[x]
        # the columns' runs that end at this row
        p = dark[y - 1] if y > 0 else d
        for x in range(w):
            if d[x] == p[x]:
                continue
            cc0, cc1, cc2, cc3 = c1[x], c2[x], c3[x], c4[x]
            cc4 = y - cstart[x]
            c0[x], c1[x], c2[x], c3[x], c4[x] = cc0, cc1, cc2, cc3, cc4
            cn[x] += 1
            if cn[x] >= 5 and cfound[x] < limit:
                t = _finder(cc0, cc1, cc2, cc3, cc4, tol1, tolc)
                if t:
                    cols = _grow(cols, ncols)
                    cols[ncols, 0] = x
                    cols[ncols, 1] = 2 * (cstart[x] - cc3) - cc2
                    cols[ncols, 2] = t
                    cols[ncols, 3] = 1 - p[x]
                    ncols += 1
                    cfound[x] += 1
            cstart[x] = y
        # slide the window down a row
        if y + r + 1 < h:
            k = (y + r + 1) % (2 * r + 2)
            _row_sums(grey[y + r + 1], r, ring[k])
            col += ring[k]
        if y - r >= 0:
            col -= ring[(y - r) % (2 * r + 2)]
    # every column's last run ends at the frame's bottom
    last = dark[h - 1]
    for x in range(w):
        cc0, cc1, cc2, cc3 = c1[x], c2[x], c3[x], c4[x]
        cc4 = h - cstart[x]
        cn[x] += 1
        if cn[x] >= 5 and cfound[x] < limit:
            t = _finder(cc0, cc1, cc2, cc3, cc4, tol1, tolc)
            if t:
                cols = _grow(cols, ncols)
                cols[ncols, 0] = x
                cols[ncols, 1] = 2 * (cstart[x] - cc3) - cc2
                cols[ncols, 2] = t
                cols[ncols, 3] = 1 - last[x]
                ncols += 1
                cfound[x] += 1
    return dark, rows[:nrows], _by_line(cols[:ncols], w)


@njit
def window_area_c(n, r):
    """threshold.window_area, compiled: the clamped window's length at each position of a line of n."""
    out = np.empty(n, np.int32)
    for i in range(n):
        out[i] = min(i + r, n - 1) - max(i - r, 0) + 1
    return out


@njit
def _by_line(hits, nlines):
    """hits (k, 4) found row by row, sorted by line (column) keeping their order along it (a counting sort)."""
    count = np.zeros(nlines + 1, np.int64)
    for k in range(hits.shape[0]):
        count[hits[k, 0] + 1] += 1
    for i in range(nlines):
        count[i + 1] += count[i]
    out = np.empty_like(hits)
    for k in range(hits.shape[0]):
        i = hits[k, 0]
        out[count[i]] = hits[k]
        count[i] += 1
    return out


def _hits(a: np.ndarray) -> Hits:
    return Hits(np.ascontiguousarray(a[:, 0]), np.ascontiguousarray(a[:, 1]), np.ascontiguousarray(a[:, 2]),
                a[:, 3].astype(np.uint8))


class CPUBackend:
    """Stages 1-2 compiled (threshold_scan above), on the calling thread; stage 4's nearest-pattern search is
    grouping.nearest_thirds (NumPy). The same answers as NumpyBackend and OpenCLBackend."""

    name = "cpu"
    device_name = None

    nearest_thirds = staticmethod(nearest_thirds)

    def __init__(self):
        self.last_timing: dict = {}

    def threshold_scan(self, grey, window, c, tol1, tolc, max_hits):
        t0 = time.perf_counter()
        grey = np.ascontiguousarray(grey, dtype=np.uint8)
        if grey.size == 0:
            dark, rows, cols = np.zeros(grey.shape, np.uint8), np.zeros((0, 4), np.int32), np.zeros((0, 4), np.int32)
        else:
            dark, rows, cols = threshold_scan(grey, int(window), clamp_c(c), int(tol1), int(tolc), int(max_hits))
        out = dark, _hits(rows), _hits(cols)
        self.last_timing = {"total_ms": 1e3 * (time.perf_counter() - t0), "hits": len(rows) + len(cols)}
        return out


__all__ = ["CPUBackend", "threshold_scan"]
