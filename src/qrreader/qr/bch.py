"""Format information (BCH(15,5): error-correction level and data mask) and version information (Golay(18,6),
versions 7-40), each read as the valid word nearest the bits sampled, within 3 bit errors (ISO 18004 7.9, 7.10).
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from ..jit import njit

LEVELS = "MLHQ"            # the format's two level bits: 00 M, 01 L, 10 H, 11 Q
MAX_BIT_ERRORS = 3         # both codes correct 3 (their minimum distances are 7 and 8)
_FORMAT_MASK = 0x5412


def _remainder(value: int, poly: int) -> int:
    deg = poly.bit_length() - 1
    while value.bit_length() > deg:
        value ^= poly << (value.bit_length() - poly.bit_length())
    return value


def _format_word(data5: int) -> int:
    return ((data5 << 10) | _remainder(data5 << 10, 0x537)) ^ _FORMAT_MASK


def _version_word(version: int) -> int:
    return (version << 12) | _remainder(version << 12, 0x1F25)


FORMAT_WORDS = np.array([_format_word(d) for d in range(32)], np.int64)      # index: level bits << 3 | mask
VERSION_WORDS = np.array([_version_word(v) for v in range(7, 41)], np.int64)  # index: version - 7


@njit
def nearest(words, a, b):
    """(index of the valid word nearest to a or to b, its bit distance), the smallest index on ties."""
    best, dist = 0, 64
    for k in range(len(words)):
        for s in (a, b):
            x = words[k] ^ s
            d = 0
            while x:
                x &= x - 1
                d += 1
            if d < dist:
                best, dist = k, d
    return best, dist


def read_format(a: int, b: int) -> Optional[Tuple[str, int, int]]:
    """(level "L"/"M"/"Q"/"H", mask 0..7, bit errors) from the two sampled copies of the format word, or None
    when neither lies within MAX_BIT_ERRORS of a valid word."""
    k, d = nearest(FORMAT_WORDS, a, b)
    if d > MAX_BIT_ERRORS:
        return None
    return LEVELS[k >> 3], k & 7, d


def read_version(a: int, b: int) -> Optional[Tuple[int, int]]:
    """(version 7..40, bit errors) from the two sampled copies of the version word, or None when neither lies
    within MAX_BIT_ERRORS of a valid word."""
    k, d = nearest(VERSION_WORDS, a, b)
    if d > MAX_BIT_ERRORS:
        return None
    return k + 7, d
