"""Finder-pattern line scan (stage 2), NumPy reference of kernels/finder_scan.cl.

Every row and every column of the binary image is cut into runs; wherever five consecutive runs have the
ratio 1:1:3:1:1 there is a hit: (line, centre of the middle run in half pixels, total width, polarity).
Both polarities come from the same pass: a window that starts with a dark run is a normal finder pattern,
one that starts with a light run an inverted (light-on-dark) one. The ratio test is done in integers:
each outer run r must satisfy |70 r - 10 T| <= tol1 * T and the centre run |70 r - 30 T| <= tolc * T, with
T the total width and the tolerances in tenths of a module (5 -> +-0.5 module, 8 -> +-0.8 module).
At most `max_hits` hits are kept per line, the first ones along the line, as in the kernel.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

DEFAULT_TOL_MODULE = 5   # outer runs within 0.5..1.5 modules (ISO 18004)
DEFAULT_TOL_CENTRE = 8   # centre run within 2.2..3.8 modules (the thesis)
DEFAULT_MAX_HITS = 64    # per line


@dataclass
class Hits:
    """Hits of one scan direction, sorted by (line, pos2)."""
    line: np.ndarray   # int32: row index for row hits, column index for column hits
    pos2: np.ndarray   # int32: centre of the middle run along the line, in half pixels
    width: np.ndarray  # int32: total width of the five runs in pixels
    pol: np.ndarray    # uint8: 0 normal (dark centre), 1 inverted (light centre)

    def __len__(self):
        return len(self.line)

    @staticmethod
    def empty() -> "Hits":
        z = np.zeros(0, np.int32)
        return Hits(z, z.copy(), z.copy(), np.zeros(0, np.uint8))

    def sorted(self) -> "Hits":
        o = np.lexsort((self.pos2, self.line))
        return Hits(self.line[o], self.pos2[o], self.width[o], self.pol[o])


def scan_lines(dark: np.ndarray, tol1: int = DEFAULT_TOL_MODULE, tolc: int = DEFAULT_TOL_CENTRE,
               max_hits: int = DEFAULT_MAX_HITS) -> Hits:
    """Scan every row of a HxW 0/1 uint8 array.

    Run boundaries of all rows at once: positions x = 0..w of row y are flat index y * (w + 1) + x of a
    boundary map with x = 0 and x = w always set, so that one flatnonzero gives every run of every row in
    order; five consecutive runs are one window when their six boundaries lie in one row."""
    dark = np.ascontiguousarray(dark, dtype=np.uint8)
    h, w = dark.shape
    if h == 0 or w == 0:
        return Hits.empty()
    s = w + 1
    boundary = np.empty((h, s), dtype=bool)
    boundary[:, 0] = True
    boundary[:, w] = True
    np.not_equal(dark[:, 1:], dark[:, :-1], out=boundary[:, 1:w])
    flat = np.flatnonzero(boundary)                # sorted by row, then x
    if len(flat) < 6:
        return Hits.empty()
    length = np.diff(flat).astype(np.int32)        # run k: boundary k to k + 1 (meaningless across rows)
    m = len(flat) - 5                              # windows of runs k..k+4, boundaries k..k+5
    r0, r1, r2, r3, r4 = (length[k:k + m] for k in range(5))
    total = r0 + r1
    total += r2
    total += r3
    total += r4
    # the centre test first (it rejects most windows), then the rest only on the survivors
    ok = np.abs(70 * r2 - 30 * total) <= tolc * total
    j = np.flatnonzero(ok)
    t = total[j]
    ok = t >= 7
    for r in (r0, r1, r3, r4):
        ok &= np.abs(70 * r[j] - 10 * t) <= tol1 * t
    j = j[ok]
    t = t[ok]
    row = flat[j] // s
    j = j[row == flat[j + 5] // s]                 # all six boundaries in one row
    if len(j) == 0:
        return Hits.empty()
    t = total[j]
    start = flat[j]
    hline = (start // s).astype(np.int32)
    x0 = start - hline.astype(np.int64) * s        # start of the first run
    pos2 = (2 * (flat[j + 2] - hline.astype(np.int64) * s) + length[j + 2]).astype(np.int32)
    pol = (1 - dark.reshape(-1)[hline.astype(np.int64) * w + x0]).astype(np.uint8)
    width = t.astype(np.int32)
    if max_hits > 0:
        # rank of each hit within its line; keep the first max_hits as the kernel does
        first = np.searchsorted(hline, hline, side="left")
        keep = (np.arange(len(hline)) - first) < max_hits
        if not keep.all():
            hline, pos2, width, pol = hline[keep], pos2[keep], width[keep], pol[keep]
    return Hits(hline, pos2, width, pol)


def scan(dark: np.ndarray, tol1: int = DEFAULT_TOL_MODULE, tolc: int = DEFAULT_TOL_CENTRE,
         max_hits: int = DEFAULT_MAX_HITS) -> tuple[Hits, Hits]:
    """Row hits and column hits of a binary image."""
    rows = scan_lines(dark, tol1, tolc, max_hits)
    cols = scan_lines(_transpose(dark), tol1, tolc, max_hits)
    return rows, cols


def _transpose(a: np.ndarray) -> np.ndarray:
    """C-contiguous transpose (cv2's blocked transpose is ~10x faster than NumPy's copy of a.T)."""
    a = np.ascontiguousarray(a, dtype=np.uint8)
    if a.shape[0] > 1 and a.shape[1] > 1:
        return cv2.transpose(a)
    return np.ascontiguousarray(a.T)
