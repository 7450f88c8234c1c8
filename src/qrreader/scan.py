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
    """Scan every row of a HxW 0/1 uint8 array."""
    h, w = dark.shape
    boundary = np.empty((h, w + 1), dtype=bool)
    boundary[:, 0] = True
    boundary[:, w] = True
    np.not_equal(dark[:, 1:], dark[:, :-1], out=boundary[:, 1:w])
    by, bx = np.nonzero(boundary)
    same = by[:-1] == by[1:]                      # consecutive boundaries of one line delimit a run
    start = bx[:-1][same].astype(np.int32)
    length = (bx[1:] - bx[:-1])[same].astype(np.int32)
    line = by[:-1][same].astype(np.int32)
    if len(line) < 5:
        return Hits.empty()
    j = np.nonzero(line[:-4] == line[4:])[0]      # windows of five runs inside one line
    r = [length[j + k] for k in range(5)]
    total = r[0] + r[1] + r[2] + r[3] + r[4]
    ok = total >= 7
    for k in (0, 1, 3, 4):
        ok &= np.abs(70 * r[k] - 10 * total) <= tol1 * total
    ok &= np.abs(70 * r[2] - 30 * total) <= tolc * total
    j = j[ok]
    hline = line[j]
    pos2 = 2 * start[j + 2] + length[j + 2]
    pol = (1 - dark[hline, start[j]]).astype(np.uint8)
    width = total[ok]
    if len(j) and max_hits > 0:
        # rank of each hit within its line; keep the first max_hits as the kernel's slots do
        first = np.searchsorted(hline, hline, side="left")
        keep = (np.arange(len(hline)) - first) < max_hits
        hline, pos2, width, pol = hline[keep], pos2[keep], width[keep], pol[keep]
    return Hits(hline, pos2.astype(np.int32), width.astype(np.int32), pol)


def scan(dark: np.ndarray, tol1: int = DEFAULT_TOL_MODULE, tolc: int = DEFAULT_TOL_CENTRE,
         max_hits: int = DEFAULT_MAX_HITS) -> tuple[Hits, Hits]:
    """Row hits and column hits of a binary image."""
    rows = scan_lines(dark, tol1, tolc, max_hits)
    cols = scan_lines(np.ascontiguousarray(dark.T), tol1, tolc, max_hits)
    return rows, cols
