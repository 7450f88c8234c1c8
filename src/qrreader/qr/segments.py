"""The data bit stream of a corrected symbol cut into its segments (ISO 18004 7.4): numeric, alphanumeric,
byte, Kanji, Hanzi (GB 2312, as zxing-cpp reads it), ECI designators, structured append and FNC1 headers.

`parse` (compiled) writes every segment's characters or bytes into one buffer and returns a table of the
segments; `segments.py`'s callers turn that into bytes and text (text.py). A stream that breaks the standard
(an unknown mode, a count that runs past the data, a numeric group of 1000 or more, an alphanumeric pair of
2025 or more, an ECI lead byte 111x) is refused as a whole, as ZBar refuses it.
"""
from __future__ import annotations

import numpy as np

from ..jit import njit

NUMERIC, ALNUM, STRUCTURED, BYTE, FNC1_FIRST, ECI, KANJI, FNC1_SECOND, HANZI = 1, 2, 3, 4, 5, 7, 8, 9, 13
OK, BAD_MODE, BAD_LENGTH, BAD_VALUE = 0, 1, 2, 3
PROBLEMS = {BAD_MODE: "an unknown segment mode", BAD_LENGTH: "a segment longer than the data",
            BAD_VALUE: "a character value out of range"}

ALNUM_CHARS = np.frombuffer(b"0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ $%*+-./:", np.uint8)

# character count bits for versions 1-9, 10-26, 27-40: numeric, alphanumeric, byte, Kanji (and Hanzi)
_COUNT_BITS = np.array([[10, 9, 8, 8], [12, 11, 16, 10], [14, 13, 16, 12]], np.int32)


@njit
def _read(data, pos, n):
    """n bits (n <= 24) of the stream from bit pos, most significant first."""
    v = 0
    for k in range(pos, pos + n):
        v = (v << 1) | ((data[k >> 3] >> (7 - (k & 7))) & 1)
    return v


@njit
def parse(data, version):
    """Segments of the data codewords (uint8) of a symbol of this version: (status, table int32 (k, 4), buffer
    uint8, used). A table row is (mode, start, length, value): the segment's characters (numeric and
    alphanumeric as ASCII, byte as they are, Kanji as Shift-JIS and Hanzi as GB 2312 byte pairs) at
    buffer[start:start + length]; value: the ECI number, the FNC1 application indicator, or structured
    append's index << 12 | (total - 1) << 8 | parity."""
    nbits = len(data) * 8
    rng = 0 if version <= 9 else 1 if version <= 26 else 2
    table = np.zeros((nbits // 4 + 1, 4), np.int32)
    buf = np.zeros(nbits // 3 + 8, np.uint8)
    k = 0
    used = 0
    pos = 0
    while nbits - pos >= 4:
        mode = _read(data, pos, 4)
        pos += 4
        if mode == 0:
            break
        start = used
        value = 0
        if mode == NUMERIC:
            if nbits - pos < _COUNT_BITS[rng, 0]:
                return BAD_LENGTH, table[:k], buf, used
            count = _read(data, pos, _COUNT_BITS[rng, 0])
            pos += _COUNT_BITS[rng, 0]
            need = 10 * (count // 3) + (7 if count % 3 == 2 else 4 if count % 3 == 1 else 0)
            if nbits - pos < need:
                return BAD_LENGTH, table[:k], buf, used
            left = count
            while left > 0:
                digits = 3 if left >= 3 else left
                width = 10 if digits == 3 else 7 if digits == 2 else 4
                v = _read(data, pos, width)
                pos += width
                if v >= 10 ** digits:
                    return BAD_VALUE, table[:k], buf, used
                for d in range(digits - 1, -1, -1):
                    buf[used + d] = 48 + v % 10
                    v //= 10
                used += digits
                left -= digits
        elif mode == ALNUM:
            if nbits - pos < _COUNT_BITS[rng, 1]:
                return BAD_LENGTH, table[:k], buf, used
            count = _read(data, pos, _COUNT_BITS[rng, 1])
            pos += _COUNT_BITS[rng, 1]
            if nbits - pos < 11 * (count // 2) + 6 * (count % 2):
                return BAD_LENGTH, table[:k], buf, used
            for _ in range(count // 2):
                v = _read(data, pos, 11)
                pos += 11
                if v >= 45 * 45:
                    return BAD_VALUE, table[:k], buf, used
                buf[used] = ALNUM_CHARS[v // 45]
                buf[used + 1] = ALNUM_CHARS[v % 45]
                used += 2
            if count % 2:
                v = _read(data, pos, 6)
                pos += 6
                if v >= 45:
                    return BAD_VALUE, table[:k], buf, used
                buf[used] = ALNUM_CHARS[v]
                used += 1
        elif mode == BYTE:
            if nbits - pos < _COUNT_BITS[rng, 2]:
                return BAD_LENGTH, table[:k], buf, used
            count = _read(data, pos, _COUNT_BITS[rng, 2])
            pos += _COUNT_BITS[rng, 2]
            if nbits - pos < 8 * count:
                return BAD_LENGTH, table[:k], buf, used
            for _ in range(count):
                buf[used] = _read(data, pos, 8)
                pos += 8
                used += 1
        elif mode == KANJI or mode == HANZI:
            if mode == HANZI:
                if nbits - pos < 4:
                    return BAD_LENGTH, table[:k], buf, used
                subset = _read(data, pos, 4)
                pos += 4
                if subset != 1:                 # GB 2312 is the only subset
                    return BAD_VALUE, table[:k], buf, used
            if nbits - pos < _COUNT_BITS[rng, 3]:
                return BAD_LENGTH, table[:k], buf, used
            count = _read(data, pos, _COUNT_BITS[rng, 3])
            pos += _COUNT_BITS[rng, 3]
            if nbits - pos < 13 * count:
                return BAD_LENGTH, table[:k], buf, used
            for _ in range(count):
                v = _read(data, pos, 13)
                pos += 13
                if mode == KANJI:
                    c = ((v // 0xC0) << 8 | v % 0xC0) + 0x8140
                    if c >= 0xA000:
                        c += 0x4000
                else:
                    c = ((v // 0x60) << 8 | v % 0x60) + (0xA1A1 if v < 0x0A * 0x60 else 0xA6A1)
                buf[used] = c >> 8
                buf[used + 1] = c & 0xFF
                used += 2
        elif mode == ECI:
            if nbits - pos < 8:
                return BAD_LENGTH, table[:k], buf, used
            lead = _read(data, pos, 8)
            pos += 8
            if lead & 0x80 == 0:
                value = lead
            elif lead & 0x40 == 0:
                if nbits - pos < 8:
                    return BAD_LENGTH, table[:k], buf, used
                value = (lead & 0x3F) << 8 | _read(data, pos, 8)
                pos += 8
            elif lead & 0x20 == 0:
                if nbits - pos < 16:
                    return BAD_LENGTH, table[:k], buf, used
                value = (lead & 0x1F) << 16 | _read(data, pos, 16)
                pos += 16
                if value >= 1000000:
                    return BAD_VALUE, table[:k], buf, used
            else:
                return BAD_VALUE, table[:k], buf, used
        elif mode == STRUCTURED:
            if nbits - pos < 16:
                return BAD_LENGTH, table[:k], buf, used
            value = _read(data, pos, 16)
            pos += 16
        elif mode == FNC1_FIRST:
            value = 0
        elif mode == FNC1_SECOND:
            if nbits - pos < 8:
                return BAD_LENGTH, table[:k], buf, used
            value = _read(data, pos, 8)
            pos += 8
            # a two-digit number, or a letter A-Z / a-z plus 100 (ZBar's qr_code_data_parse refuses the rest)
            if not (value < 100 or 165 <= value < 191 or 197 <= value < 223):
                return BAD_VALUE, table[:k], buf, used
        else:
            return BAD_MODE, table[:k], buf, used
        table[k, 0] = mode
        table[k, 1] = start
        table[k, 2] = used - start
        table[k, 3] = value
        k += 1
    return OK, table[:k], buf, used
