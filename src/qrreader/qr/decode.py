"""A sampled module grid to the code's payload (cf. zxing-cpp's QRBitMatrixParser / QRDecoder, quirc's decode.c):
format information, version information, the data mask, the codewords in placement order, the blocks
de-interleaved, Reed-Solomon, the segments. Reed-Solomon decides: a grid is read only when every block is within
its correction capacity, so texture and codes damaged past their level are refused, never misread.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Optional, Tuple

import numpy as np

from . import bch, segments
from .blocks import blocks
from ..jit import njit
from .layout import data_masks, data_order, format_positions, function_patterns, version_of, version_positions
from .rs import correct_blocks
from .text import payload, symbol_text

# why a grid was not read (the reader counts them in last_stats.rejected)
NOT_A_SIZE = "grid: not a QR code size"
NO_FORMAT = "grid: no format information"
WRONG_VERSION = "grid: version information for another size"
UNCORRECTABLE = "grid: Reed-Solomon uncorrectable"
BAD_SEGMENT = "grid: bad segment"


@dataclass(frozen=True)
class StructuredAppend:
    """A structured-append header: this symbol is part `index` (0-based) of `total`, parity over the whole message."""
    index: int
    total: int
    parity: int


@dataclass(frozen=True)
class Decoded:
    """What a grid holds."""
    data: bytes                   # the payload bytes (text.py's rules)
    text: str
    version: int
    level: str                    # error correction "L", "M", "Q", "H"
    mask: int                     # data mask 0..7
    errors: int                   # codewords Reed-Solomon corrected
    mirrored: bool                # read from the grid transposed
    structured_append: Optional[StructuredAppend] = None
    fnc1: Optional[str] = None    # "GS1" or "AIM" when the symbol says so
    eci: Optional[int] = None     # the first ECI designator, if any
    stream: Optional[np.ndarray] = field(default=None, compare=False, repr=False)    # the corrected codewords, in order

    @cached_property
    def modules(self) -> np.ndarray:
        """The symbol as encoded (size x size bool, in the orientation of the grid that was read): what the grid
        should have been, for fitting its corners to everything read (guesses.read_modules)."""
        size = 17 + 4 * self.version
        s = _SIZES.get(size) or _SIZES.setdefault(size, _Size(size))
        m = symbol(size, self.level, self.mask, self.stream, s)
        return m.T if self.mirrored else m


@njit
def _word(flat, idx):
    """The bits of flat (uint8 0/1) at idx, most significant first, as one number."""
    v = 0
    for k in idx:
        v = (v << 1) | (flat[k] & 1)
    return v


@njit
def _codewords(flat, order, mask, place, erased, cw, er):
    """The symbol's codewords, unmasked and de-interleaved: bit 8k + b of the reading order is bit 7 - b of the
    k-th codeword, which goes to cw[place[k]]; er[place[k]] is 1 where one of its modules is erased."""
    for k in range(len(place)):
        v = 0
        e = 0
        for b in range(8):
            i = 8 * k + b
            v = (v << 1) | ((flat[order[i]] ^ mask[i]) & 1)
            e |= erased[order[i]]
        cw[place[k]] = v
        er[place[k]] = e


class _Size:
    """What reading a grid of one size needs, computed once: bit positions of the format and version words, the
    data modules in order, the masks over them."""

    def __init__(self, size: int):
        (r1, c1), (r2, c2) = format_positions(size)
        self.fmt = (r1 * size + c1).astype(np.int32), (r2 * size + c2).astype(np.int32)
        self.ver = None
        if version_of(size) >= 7:
            (r1, c1), (r2, c2) = version_positions(size)
            self.ver = (r1 * size + c1).astype(np.int32), (r2 * size + c2).astype(np.int32)
        self.order, self.masks = data_order(size), data_masks(size)
        self.no_erasures = np.zeros(size * size, np.uint8)


_SIZES: dict = {}


def read_grid(dark: np.ndarray, erased: Optional[np.ndarray] = None, mirrored: bool = False
              ) -> Tuple[Optional[Decoded], str]:
    """(Decoded, "") or (None, why not) for a size x size grid, True (or 1) where a module is dark. erased: the
    same shape, True where a module's sample was too close to call (its codeword becomes an erasure).
    mirrored: read the grid transposed (a code seen from behind, or printed mirrored)."""
    size = dark.shape[0]
    v = version_of(size)
    if v == 0 or dark.shape != (size, size):
        return None, NOT_A_SIZE
    s = _SIZES.get(size)
    if s is None:
        s = _SIZES[size] = _Size(size)
    flat = _flat(dark, mirrored)
    f = bch.read_format(_word(flat, s.fmt[0]), _word(flat, s.fmt[1]))
    if f is None:
        return None, NO_FORMAT
    level, mask, _ = f
    if s.ver is not None:
        got = bch.read_version(_word(flat, s.ver[0]), _word(flat, s.ver[1]))
        if got is not None and got[0] != v:
            return None, WRONG_VERSION
    b = blocks(v, level)
    cw = np.empty(len(b.order), np.uint8)
    er = np.empty(len(b.order), np.uint8)
    _codewords(flat, s.order, s.masks[mask], b.order, s.no_erasures if erased is None else _flat(erased, mirrored),
               cw, er)
    n = correct_blocks(cw, b.offsets, b.lengths, b.ec, b.ec - b.protection, er)
    if n < 0:
        return None, UNCORRECTABLE
    status, table, buf, _ = segments.parse(cw[b.data_index], v)
    if status != segments.OK:
        return None, BAD_SEGMENT
    table = table.tolist()
    raw = payload(table, buf)
    sa = next((StructuredAppend(val >> 12, ((val >> 8) & 0xF) + 1, val & 0xFF)
               for mode, _, _, val in table if mode == segments.STRUCTURED), None)
    fnc1 = next(("GS1" if mode == segments.FNC1_FIRST else "AIM" for mode, _, _, _ in table
                 if mode in (segments.FNC1_FIRST, segments.FNC1_SECOND)), None)
    eci = next((val for mode, _, _, val in table if mode == segments.ECI), None)
    return Decoded(raw, symbol_text(table, buf, raw), v, level, mask, n, mirrored, sa, fnc1, eci, cw[b.order]), ""


def symbol(size: int, level: str, mask: int, stream: np.ndarray, s: "_Size") -> np.ndarray:
    """The whole symbol (size x size bool) that holds these codewords in symbol order: what the grid should have
    been, for fitting its corners to everything read."""
    m, d = function_patterns(size)
    g = np.zeros(size * size, np.uint8)
    bits = np.unpackbits(stream)
    g[s.order[:len(bits)]] = bits
    g[s.order] ^= s.masks[mask]
    g = g.reshape(size, size).astype(bool)
    g[m] = d[m]
    word = int(bch.FORMAT_WORDS[bch.LEVELS.index(level) << 3 | mask])
    for rows, cols in format_positions(size):
        g[rows, cols] = [(word >> (14 - k)) & 1 for k in range(15)]
    g[size - 8, 8] = True                  # the dark module beside the bottom-left finder
    v = version_of(size)
    if v >= 7:
        word = int(bch.VERSION_WORDS[v - 7])
        for rows, cols in version_positions(size):
            g[rows, cols] = [(word >> (17 - k)) & 1 for k in range(18)]
    return g


def _flat(grid: np.ndarray, transposed: bool) -> np.ndarray:
    """A grid's modules as C-ordered uint8 0/1 (a bool grid is viewed, not copied)."""
    g = np.ascontiguousarray(grid.T if transposed else grid)
    return (g.view(np.uint8) if g.dtype == np.bool_ else (g != 0).view(np.uint8)).ravel()


def decode_grid(dark: np.ndarray, erased: Optional[np.ndarray] = None) -> Decoded:
    """The code in a size x size module grid (True where dark), read as it is or, where that fails, transposed
    (mirrored); GridDecodeError saying why when neither reads."""
    from ..errors import GridDecodeError
    dark = np.asarray(dark)
    if dark.ndim != 2 or dark.shape[0] != dark.shape[1]:
        raise GridDecodeError(f"a module grid is square, got shape {dark.shape}")
    got, why = read_grid(dark, erased)
    if got is None and why != NOT_A_SIZE:
        got, why2 = read_grid(dark, erased, mirrored=True)
        why = why if got is None and why2 == NO_FORMAT else why2
    if got is None:
        raise GridDecodeError(f"{why} ({dark.shape[0]} x {dark.shape[0]} modules)")
    return got
