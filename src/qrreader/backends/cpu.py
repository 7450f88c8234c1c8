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

from ..thirds import nearest_thirds_compiled
from ..jit import compiled, njit
from ..scan import Hits
from ..threshold import clamp_c


@njit(inline="always")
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
    """Sums of g (one row, uint8) over the window [x - r, x + r] clamped to the row. In three stretches, the
    middle one (both ends of the window inside) without a test, on unsigned indices: Numba tests a signed index
    for wrap-around at every load (0.85 -> 0.41 ns a pixel on the dev half at 1080p)."""
    w = g.shape[0]
    s = np.int32(0)
    for x in range(min(r, w - 1) + 1):
        s += np.int32(g[np.uint64(x)])
    both = max(w - r - 1, 0)            # x < both: x + r + 1 inside; x >= r: x - r inside
    x = 0
    while x < min(r, both):
        out[np.uint64(x)] = s
        s += np.int32(g[np.uint64(x + r + 1)])
        x += 1
    if r < both:
        u, ru, one = np.uint64(r), np.uint64(r), np.uint64(1)
        while u < np.uint64(both):
            out[u] = s
            s += np.int32(g[u + ru + one]) - np.int32(g[u - ru])
            u += one
        x = both
    while x < w:
        out[np.uint64(x)] = s
        if x < both:
            s += np.int32(g[np.uint64(x + r + 1)])
        if x >= r:
            s -= np.int32(g[np.uint64(x - r)])
        x += 1


@njit(inline="always")
def _column_run(x, y, colour, cs, limit, tol1, tolc, cols, ncols):
    """Column x's run of `colour` ended at row y: its state cs[x] (the last five runs, the newest at 4; how many;
    the current run's start; hits found) moved on, a hit appended when five runs fit."""
    s = cs[x]
    l0, l1, l2, l3 = s[1], s[2], s[3], s[4]
    l4 = y - s[6]
    s[0], s[1], s[2], s[3], s[4] = l0, l1, l2, l3, l4
    s[5] += 1
    if s[5] >= 5 and s[7] < limit:
        t = _finder(l0, l1, l2, l3, l4, tol1, tolc)
        if t:
            cols = _grow(cols, ncols)
            cols[ncols, 0] = x
            cols[ncols, 1] = 2 * (s[6] - l3) - l2
            cols[ncols, 2] = t
            cols[ncols, 3] = 1 - colour
            ncols += 1
            s[7] += 1
    s[6] = y
    return cols, ncols


_DEBRUIJN = np.array([0, 1, 48, 2, 57, 49, 28, 3, 61, 58, 50, 42, 38, 29, 17, 4, 62, 55, 59, 36, 53, 51, 43, 22, 45,
                      39, 33, 30, 24, 18, 12, 5, 63, 47, 56, 27, 60, 41, 37, 16, 54, 35, 52, 21, 44, 32, 23, 11, 46,
                      26, 40, 15, 34, 20, 31, 10, 25, 14, 19, 9, 13, 8, 7, 6], np.int64)

if compiled():
    from numba.cpython.unsafe.numbers import trailing_zeros

    @njit(inline="always")
    def _lowest_bit(t):
        """The index of the lowest set bit of t (uint64, not 0): LLVM's cttz, one instruction; with the de Bruijn
        multiply below the pass took 3.45 instead of 3.15 ns a pixel on cluttered 1080p frames."""
        return np.int64(trailing_zeros(t))
else:
    @njit(inline="always")
    def _lowest_bit(t):
        """The index of the lowest set bit of t (uint64, not 0): a de Bruijn multiply (interpreted: Numba's
        trailing_zeros is an intrinsic, for compiled code only)."""
        return _DEBRUIJN[((t & (~t + np.uint64(1))) * np.uint64(0x03F79D71B4CB0A89)) >> np.uint64(58)]


@njit
def _pack(d, words):
    """words (uint64) = the row d (uint8 0/1) packed 64 pixels a word, pixel x at bit x % 64 of word x // 64;
    bits past the row's end 0. Eight pixels at a time: their bytes as one little-endian uint64, whose product
    with 0x0102040810204080 gathers lane k at bit 56 + k."""
    w = d.shape[0]
    n8 = w // 8
    d8 = d[:8 * n8].view(np.uint64)
    magic = np.uint64(0x0102040810204080)
    for k in range(words.shape[0]):
        v = np.uint64(0)
        for j in range(8):
            i = 8 * k + j
            if i < n8:
                v |= ((d8[i] * magic) >> np.uint64(56)) << np.uint64(8 * j)
        words[k] = v
    for x in range(8 * n8, w):
        words[x >> 6] |= np.uint64(d[x]) << np.uint64(x & 63)


@njit
def threshold_scan(grey, window, c, tol1, tolc, max_hits):
    """(dark uint8 0/1, row hits (n, 4), column hits (m, 4)) of a uint8 frame: threshold.threshold and
    scan.scan in one pass. A hit is (line, centre of the middle run in half pixels, total width, polarity),
    sorted by line and position, at most max_hits a line (<= 0: all), the first along it. Each row is packed 64
    pixels a word: its run boundaries are one shift and xor a word, where it differs from the row above the
    columns' runs end; only those are visited (cf. kernels/finder_scan.cl's scan_bits)."""
    h, w = grey.shape
    r = window // 2
    limit = max_hits if max_hits > 0 else 1 << 30
    dark = np.empty((h, w), np.uint8)
    ax = window_area_c(w, r)
    ay = window_area_c(h, r)
    R = 2 * r + 2
    ring = np.empty((R, w), np.int32)                # the row sums of the window's rows (and the next one)
    col = np.zeros(w, np.int32)                      # the window's sum at each column of the current row
    for y in range(min(r, h - 1) + 1):
        _row_sums(grey[y], r, ring[y % R])
        ry = ring[y % R]
        for x in range(w):
            col[x] += ry[x]
    c32 = np.int32(c)
    nw = (w + 63) // 64
    words = np.zeros(nw, np.uint64)
    above = np.zeros(nw, np.uint64)
    rows = np.empty((max(h, 16), 4), np.int32)
    nrows = 0
    cs = np.zeros((w, 8), np.int32)                  # each column's scan state (_column_run): one cache line
    cols = np.empty((max(w, 16), 4), np.int32)       # (x, pos2, width, pol), in the order found (by row)
    ncols = 0
    one = np.uint64(1)
    for y in range(h):
        g = grey[y]
        d = dark[y]
        a = ay[y]
        for x in range(w):
            d[x] = np.uint8((np.int32(g[x]) + c32) * (a * ax[x]) < col[x])
        _pack(d, words)
        if y == 0:
            above[:] = words
        # the row's runs: its boundaries word by word, then the one at the row's end
        l0 = l1 = l2 = l3 = l4 = 0
        n = 0
        found = 0
        start = 0
        cur = np.int64(d[0])
        carry = words[0] & one                       # "pixel -1" = pixel 0: no boundary at 0
        for k in range(nw + 1):
            if k < nw:
                v = words[k]
                t = v ^ ((v << one) | carry)
                carry = v >> np.uint64(63)
                if k == nw - 1 and w % 64:
                    t &= (one << np.uint64(w % 64)) - one
            else:
                t = one                              # the row's end
            while t:
                x = 64 * k + _lowest_bit(t) if k < nw else w
                t &= t - one
                l0, l1, l2, l3, l4 = l1, l2, l3, l4, x - start
                n += 1
                if n >= 5 and found < limit:
                    tw = _finder(l0, l1, l2, l3, l4, tol1, tolc)
                    if tw:
                        rows = _grow(rows, nrows)
                        rows[nrows, 0] = y
                        rows[nrows, 1] = 2 * (start - l3) - l2
                        rows[nrows, 2] = tw
                        rows[nrows, 3] = 1 - cur
                        nrows += 1
                        found += 1
                cur ^= 1
                start = x
        # the columns' runs that end at this row: where it differs from the row above
        for k in range(nw):
            t = words[k] ^ above[k]
            while t:
                x = 64 * k + _lowest_bit(t)
                t &= t - one
                colour = np.int64((above[k] >> np.uint64(x - 64 * k)) & one)
                cols, ncols = _column_run(x, y, colour, cs, limit, tol1, tolc, cols, ncols)
            above[k] = words[k]
        # slide the window down a row
        add = y + r + 1 < h
        sub = y - r >= 0
        if add:
            _row_sums(grey[y + r + 1], r, ring[(y + r + 1) % R])
        ra = ring[(y + r + 1) % R]
        rs = ring[(y - r) % R]
        if add and sub:
            for x in range(w):
                col[x] += ra[x] - rs[x]
        elif add:
            for x in range(w):
                col[x] += ra[x]
        elif sub:
            for x in range(w):
                col[x] -= rs[x]
    # every column's last run ends at the frame's bottom
    last = dark[h - 1]
    for x in range(w):
        cols, ncols = _column_run(x, h, np.int64(last[x]), cs, limit, tol1, tolc, cols, ncols)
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
    thirds.nearest_thirds_compiled. The same answers as NumpyBackend and OpenCLBackend."""

    name = "cpu"
    device_name = None

    nearest_thirds = staticmethod(nearest_thirds_compiled)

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
