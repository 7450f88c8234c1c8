"""Where things are in a QR code symbol (ISO/IEC 18004): function patterns, format and version information,
the data modules in reading order, the data masks. Sizes are modules per side, 21 (version 1) .. 177 (40).

Grids are indexed [row, column], True (1) where a module is dark.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np


def version_of(size: int) -> int:
    """The version of a symbol of `size` modules per side, 0 when no QR code has that size."""
    return (size - 17) // 4 if 21 <= size <= 177 and (size - 17) % 4 == 0 else 0


def alignment_positions(size: int) -> list:
    """Row/column indices of the alignment pattern centres of a code of `size` modules (ISO 18004
    Annex E: the first at 6, the rest evenly spaced from the far side in even steps)."""
    v = version_of(size)
    if v < 2:
        return []
    n = v // 7 + 2
    step = 26 if v == 32 else (v * 4 + n * 2 + 1) // (n * 2 - 2) * 2
    return [6] + sorted(size - 7 - i * step for i in range(n - 1))


def _alignment_centres(size: int):
    pos = alignment_positions(size)
    return [(cy, cx) for cy in pos for cx in pos if (cy, cx) not in ((6, 6), (6, pos[-1]), (pos[-1], 6))]


@lru_cache(maxsize=64)
def _function_patterns(size: int):
    mask = np.zeros((size, size), bool)
    dark = np.zeros((size, size), bool)
    r = np.arange(7)
    ring = np.maximum(np.abs(r[:, None] - 3), np.abs(r[None, :] - 3))
    finder = (ring != 2)                            # 7x7: dark outer ring and 3x3 centre
    for y, x in ((0, 0), (0, size - 7), (size - 7, 0)):
        y0, x0 = max(y - 1, 0), max(x - 1, 0)
        mask[y0:y + 8, x0:x + 8] = True             # with the light separator
        dark[y:y + 7, x:x + 7] = finder
    t = np.arange(8, size - 8)
    mask[6, t] = mask[t, 6] = True
    dark[6, t] = dark[t, 6] = (t % 2 == 0)
    a = np.arange(5)
    al = np.maximum(np.abs(a[:, None] - 2), np.abs(a[None, :] - 2)) != 1
    for cy, cx in _alignment_centres(size):
        mask[cy - 2:cy + 3, cx - 2:cx + 3] = True
        dark[cy - 2:cy + 3, cx - 2:cx + 3] = al
    mask.flags.writeable = dark.flags.writeable = False
    return mask, dark


def function_patterns(size: int):
    """(mask, dark) size x size bool arrays: where a code's function patterns are (finders with their
    separators, timing patterns, alignment patterns) and which of those modules are dark. Read-only (cached)."""
    return _function_patterns(size)


@lru_cache(maxsize=64)
def reserved(size: int) -> np.ndarray:
    """Every module that holds no data bit: the function patterns, the format information around the finders
    (and the dark module beside the bottom-left one), and from version 7 the version information blocks."""
    m = function_patterns(size)[0].copy()
    m[:9, :9] = True
    m[:9, size - 8:] = True
    m[size - 8:, :9] = True
    if version_of(size) >= 7:
        m[:6, size - 11:size - 8] = True
        m[size - 11:size - 8, :6] = True
    m.flags.writeable = False
    return m


@lru_cache(maxsize=64)
def data_order(size: int) -> np.ndarray:
    """Flat indices (row * size + column) of the data modules in the order their bits are read: two-module
    columns from the right, upwards and downwards in turn, the vertical timing column skipped (ISO 18004 7.7.3)."""
    right = np.arange(size - 1, 0, -2)
    right[right <= 6] -= 1                        # left of the timing column the pairs move one column over
    rows = np.arange(size)
    up = (np.arange(len(right)) % 2 == 0)[:, None]
    i = np.where(up, rows[::-1][None, :], rows[None, :])          # (pairs, size): the rows of each pair in order
    cols = np.stack([right, right - 1], axis=1)                    # (pairs, 2)
    ii = np.repeat(i[:, :, None], 2, axis=2)                       # (pairs, size, 2)
    jj = np.repeat(cols[:, None, :], size, axis=1)
    flat = (ii * size + jj).ravel()
    a = flat[~reserved(size).ravel()[flat]].astype(np.int32)
    a.flags.writeable = False
    return a


def mask_pattern(mask: int, size: int) -> np.ndarray:
    """size x size bool: where data mask `mask` (0..7) inverts a module (i row, j column; ISO 18004 Table 10)."""
    i, j = np.indices((size, size))
    return {
        0: (i + j) % 2 == 0,
        1: i % 2 == 0,
        2: j % 3 == 0,
        3: (i + j) % 3 == 0,
        4: (i // 2 + j // 3) % 2 == 0,
        5: (i * j) % 2 + (i * j) % 3 == 0,
        6: ((i * j) % 2 + (i * j) % 3) % 2 == 0,
        7: ((i + j) % 2 + (i * j) % 3) % 2 == 0,
    }[mask]


@lru_cache(maxsize=64)
def data_masks(size: int) -> np.ndarray:
    """(8, n) uint8: each data mask at the data modules in reading order (data_order)."""
    order = data_order(size)
    out = np.stack([mask_pattern(k, size).ravel()[order] for k in range(8)]).astype(np.uint8)
    out.flags.writeable = False
    return out


def format_positions(size: int):
    """The two copies of the 15 format bits, most significant first: (rows, columns) of each."""
    r1 = [8] * 6 + [8, 8, 7] + [5, 4, 3, 2, 1, 0]
    c1 = [0, 1, 2, 3, 4, 5] + [7, 8, 8] + [8] * 6
    r2 = [size - 1 - k for k in range(7)] + [8] * 8
    c2 = [8] * 7 + [size - 8 + k for k in range(8)]
    return (np.array(r1), np.array(c1)), (np.array(r2), np.array(c2))


def version_positions(size: int):
    """The two copies of the 18 version bits (version 7 and up), most significant first: (rows, columns) of
    the block beside the top-right finder, then of the one beside the bottom-left finder."""
    rows1, cols1, rows2, cols2 = [], [], [], []
    for a in range(5, -1, -1):
        for b in range(size - 9, size - 12, -1):
            rows1.append(a)
            cols1.append(b)
            rows2.append(b)
            cols2.append(a)
    return (np.array(rows1), np.array(cols1)), (np.array(rows2), np.array(cols2))
