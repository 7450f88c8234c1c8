"""Error-correction blocks (ISO 18004 Table 9): how many blocks a version and level have, their error-correction
codewords, and how their codewords are interleaved in the symbol.

Per level, versions 1-40: the error-correction codewords of each block and the number of blocks. A version's
codewords are its data modules / 8; its blocks share the data codewords, the later ones one more where they do
not divide evenly (test_grid_decoder.py checks the table against segno's).
"""
from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from .layout import data_order

_EC_PER_BLOCK = {
    "L": (7, 10, 15, 20, 26, 18, 20, 24, 30, 18, 20, 24, 26, 30, 22, 24, 28, 30, 28, 28, 28, 28, 30, 30, 26, 28, 30,
          30, 30, 30, 30, 30, 30, 30, 30, 30, 30, 30, 30, 30),
    "M": (10, 16, 26, 18, 24, 16, 18, 22, 22, 26, 30, 22, 22, 24, 24, 28, 28, 26, 26, 26, 26, 28, 28, 28, 28, 28, 28,
          28, 28, 28, 28, 28, 28, 28, 28, 28, 28, 28, 28, 28),
    "Q": (13, 22, 18, 26, 18, 24, 18, 22, 20, 24, 28, 26, 24, 20, 30, 24, 28, 28, 26, 30, 28, 30, 30, 30, 30, 28, 30,
          30, 30, 30, 30, 30, 30, 30, 30, 30, 30, 30, 30, 30),
    "H": (17, 28, 22, 16, 22, 28, 26, 26, 24, 28, 24, 28, 22, 24, 24, 30, 28, 28, 26, 28, 30, 24, 30, 30, 30, 30, 30,
          30, 30, 30, 30, 30, 30, 30, 30, 30, 30, 30, 30, 30),
}
_BLOCKS = {
    "L": (1, 1, 1, 1, 1, 2, 2, 2, 2, 4, 4, 4, 4, 4, 6, 6, 6, 6, 7, 8, 8, 9, 9, 10, 12, 12, 12, 13, 14, 15, 16, 17, 18,
          19, 19, 20, 21, 22, 24, 25),
    "M": (1, 1, 1, 2, 2, 4, 4, 4, 5, 5, 5, 8, 9, 9, 10, 10, 11, 13, 14, 16, 17, 17, 18, 20, 21, 23, 25, 26, 28, 29, 31,
          33, 35, 37, 38, 40, 43, 45, 47, 49),
    "Q": (1, 1, 2, 2, 4, 4, 6, 6, 8, 8, 8, 10, 12, 16, 12, 17, 16, 18, 21, 20, 23, 23, 25, 27, 29, 34, 34, 35, 38, 40,
          43, 45, 48, 51, 53, 56, 59, 62, 65, 68),
    "H": (1, 1, 2, 4, 4, 4, 5, 6, 8, 8, 11, 11, 16, 16, 18, 16, 19, 21, 25, 25, 25, 34, 30, 32, 35, 37, 40, 42, 45, 48,
          51, 54, 57, 60, 63, 66, 70, 74, 77, 81),
}
# misdecode protection codewords (Table 9, footnote b): these small symbols correct (ec - p) / 2 errors, not ec / 2
_PROTECTION = {(1, "L"): 3, (1, "M"): 2, (1, "Q"): 1, (1, "H"): 1, (2, "L"): 2, (3, "L"): 1}


class Blocks(NamedTuple):
    """The blocks of one version and level, laid end to end (each its data codewords, then its ec ones)."""
    version: int
    level: str
    ec: int                  # error-correction codewords per block
    protection: int          # misdecode protection codewords per block (p)
    offsets: np.ndarray      # int32 (n,): where each block starts
    lengths: np.ndarray      # int32 (n,): its codewords
    data_index: np.ndarray   # int32: positions of the data codewords, block by block
    order: np.ndarray        # int32 (total,): order[k] = position of the symbol's k-th codeword


@lru_cache(maxsize=None)
def blocks(version: int, level: str) -> Blocks:
    """The block structure of a version (1..40) and level ("L", "M", "Q", "H")."""
    size = 17 + 4 * version
    total = len(data_order(size)) // 8
    n, ec = _BLOCKS[level][version - 1], _EC_PER_BLOCK[level][version - 1]
    short = total // n                   # codewords of the short blocks
    longs = total % n                    # the last `longs` blocks have one data codeword more
    lengths = np.array([short + (b >= n - longs) for b in range(n)], np.int32)
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int32)
    order = []
    for i in range(short - ec + 1):      # data codewords: the i-th of every block that has one, block by block
        for b in range(n):
            if i < lengths[b] - ec:
                order.append(offsets[b] + i)
    for i in range(ec):                  # then the ec codewords likewise
        for b in range(n):
            order.append(offsets[b] + lengths[b] - ec + i)
    data_index = np.concatenate([np.arange(o, o + ln - ec) for o, ln in zip(offsets, lengths)]).astype(np.int32)
    out = Blocks(version, level, ec, _PROTECTION.get((version, level), 0), offsets, lengths, data_index,
                 np.array(order, np.int32))
    for a in out[4:]:
        a.flags.writeable = False
    return out
