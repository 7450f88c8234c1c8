"""A decoded symbol's payload bytes and text, by the rules the reader's text has always followed (ZBar's).

Bytes (`payload`): every segment's characters in order (numeric and alphanumeric as ASCII, byte segments as they
are, Kanji as Shift-JIS, Hanzi as GB 2312), with FNC1's conventions applied as ZBar applies them: in a GS1 or AIM
symbol '%' in alphanumeric segments is the group separator 0x1D ('%%' a '%'), and an AIM symbol starts with its
application indicator. ECI designators select how bytes read as text; they do not change the bytes.

Text (`symbol_text`): as ZBar's text mode converts (zbar/qrcode/qrdectxt.c) — runs of byte and Kanji segments in
the ECI's character set when one is designated, else the first of Shift-JIS, ISO 8859-1, Big5 and UTF-8 (in that
order, the one that converted last moved to the front, UTF-8 first for ASCII and for a UTF-8 byte order mark,
Shift-JIS first when the symbol has Kanji, Big5 first for what is valid Big5, ISO 8859-1 last where it holds C1
controls) that converts the run; then zbar.payload_text's choice between that and UTF-8 or Shift-JIS. The
character sets are glibc's iconv where it exists, ZBar's own converter, so that texts stay what they were (glibc's
Shift-JIS reads 0x5C as a yen sign); elsewhere Python's codecs.
"""
from __future__ import annotations

import ctypes
import ctypes.util
from typing import Optional

from ..zbar import payload_text
from . import segments as S

# ECI designators ZBar converts by (the others leave the bytes to the guesses): 3-13 and 15-18 ISO 8859-1..16 at
# designator - 2, 0 and 2 CP437, 1 ISO 8859-1 (GLI1), 20 Shift-JIS, 26 UTF-8
_UTF8, _SJIS, _LATIN1, _BIG5 = "UTF-8", "SJIS", "ISO8859-1", "BIG5"


def eci_charset(eci: int) -> Optional[str]:
    """The character set an ECI designator selects, as ZBar names it; None for one ZBar does not convert."""
    if eci <= 18 and eci != 14:
        return "CP437" if eci in (0, 2) else f"ISO8859-{max(eci, 3) - 2}"
    return {20: _SJIS, 26: _UTF8}.get(eci)


_PY_CODECS = {_UTF8: "utf-8", _SJIS: "shift_jis", _BIG5: "big5", "CP437": "cp437"}


class _Iconv:
    """glibc's iconv through ctypes: conversions to UTF-8 that fail on any invalid input, as ZBar's do."""

    def __init__(self):
        self.lib = None
        name = ctypes.util.find_library("c")
        try:
            lib = ctypes.CDLL(name)
            lib.iconv_open.restype = ctypes.c_void_p
            lib.iconv_open.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
            lib.iconv.restype = ctypes.c_size_t
            lib.iconv.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_char_p), ctypes.POINTER(ctypes.c_size_t),
                                  ctypes.POINTER(ctypes.c_char_p), ctypes.POINTER(ctypes.c_size_t)]
            lib.iconv_close.argtypes = [ctypes.c_void_p]
            probe = lib.iconv_open(b"UTF-8", b"SJIS")
            if probe in (None, ctypes.c_void_p(-1).value):
                return
            lib.iconv_close(probe)
        except (OSError, AttributeError):
            return
        self.lib = lib

    def convert(self, data: bytes, charset: str) -> Optional[str]:
        lib = self.lib
        cd = lib.iconv_open(b"UTF-8", charset.encode())
        if cd in (None, ctypes.c_void_p(-1).value):
            return None
        try:
            out = ctypes.create_string_buffer(4 * len(data) + 4)
            inp = ctypes.c_char_p(data)
            inleft = ctypes.c_size_t(len(data))
            outp = ctypes.c_char_p(ctypes.addressof(out))
            outleft = ctypes.c_size_t(len(out))
            if lib.iconv(cd, ctypes.byref(inp), ctypes.byref(inleft), ctypes.byref(outp),
                         ctypes.byref(outleft)) == ctypes.c_size_t(-1).value:
                return None
            return out.raw[:len(out) - outleft.value].decode("utf-8", errors="replace")
        finally:
            lib.iconv_close(cd)


_iconv = _Iconv()


def convert(data: bytes, charset: str) -> Optional[str]:
    """data in charset (ZBar's name) as text, or None when it is not valid there."""
    if _iconv.lib is not None:
        return _iconv.convert(data, charset)
    codec = _PY_CODECS.get(charset) or charset.replace("ISO8859-", "iso8859_")
    try:
        return data.decode(codec)
    except (UnicodeDecodeError, LookupError):
        return None


def _is_latin1(b: bytes) -> bool:
    return not any(0x80 <= c < 0xA0 for c in b)


def _is_big5(b: bytes) -> bool:
    i = 0
    while i < len(b):
        c = b[i]
        if c == 0xFF:
            return False
        if c >= 0x80:
            i += 1
            if i >= len(b) or b[i] < 0x40 or 0x7E < b[i] < 0xA1 or b[i] > 0xFE:
                return False
        i += 1
    return True


class _Guess:
    """ZBar's list of character sets to try on bytes with no ECI, reordered as runs convert."""

    def __init__(self):
        self.order = [_SJIS, _LATIN1, _BIG5, _UTF8]

    def _front(self, cs):
        self.order.remove(cs)
        self.order.insert(0, cs)

    def text(self, run: bytes, has_kanji: bool) -> Optional[str]:
        if has_kanji:
            self._front(_SJIS)
        elif run[:3] == b"\xef\xbb\xbf":
            t = convert(run[3:], _UTF8)
            if t is not None:
                self._front(_UTF8)
                return t
        elif run.isascii():
            self._front(_UTF8)
        elif _is_big5(run):
            self._front(_BIG5)
        for k in range(len(self.order)):
            cs = self.order[k]
            if k < 3 and cs == _LATIN1 and not _is_latin1(run):
                self.order.remove(_LATIN1)
                self.order.append(_LATIN1)
                cs = self.order[k]
            t = convert(run, cs)
            if t is not None:
                self._front(cs)
                return t
        return None


def _fnc1(table):
    """("GS1" | "AIM" | None, the AIM application indicator): FNC1 holds for the whole symbol, the first marker wins."""
    for mode, _, _, value in table:
        if mode == S.FNC1_FIRST:
            return "GS1", None
        if mode == S.FNC1_SECOND:
            return "AIM", int(value)
    return None, None


def _alnum(chars: bytes, fnc1) -> bytes:
    return chars.replace(b"%%", b"\0").replace(b"%", b"\x1d").replace(b"\0", b"%") if fnc1 else chars


def _indicator(ai: int) -> bytes:
    return b"%02d" % ai if ai < 100 else bytes([ai - 100])


def payload(table, buf) -> bytes:
    """The symbol's payload bytes (the module docstring's rules)."""
    fnc1, ai = _fnc1(table)
    out = [_indicator(ai)] if fnc1 == "AIM" else []
    for mode, start, length, _ in table:
        chars = bytes(buf[start:start + length])
        out.append(_alnum(chars, fnc1) if mode == S.ALNUM else chars)
    return b"".join(out)


def symbol_text(table, buf, data: bytes) -> str:
    """The symbol's text (the module docstring's rules); never raises: what converts nowhere is replaced."""
    if not any(row[0] in (S.ECI, S.HANZI) for row in table):
        try:                        # zbar.payload_text takes valid UTF-8 as it is, whatever ZBar made of it
            text = data.decode("utf-8")
            return text[1:] if text[:1] == "\ufeff" else text
        except UnicodeDecodeError:
            pass
    fnc1, ai = _fnc1(table)
    has_kanji = any(row[0] == S.KANJI for row in table)
    parts = [_indicator(ai).decode()] if fnc1 == "AIM" else []
    guess, charset, run = _Guess(), None, b""
    eci_seen = False

    def flush():
        nonlocal run
        if run:
            t = convert(run, charset) if charset is not None else guess.text(run, has_kanji)
            parts.append(t if t is not None else run.decode("utf-8", errors="replace"))
            run = b""

    for mode, start, length, value in table:
        chars = bytes(buf[start:start + length])
        if mode in (S.BYTE, S.KANJI):
            run += chars
            continue
        if mode == S.HANZI:
            flush()
            parts.append(chars.decode("gb2312", errors="replace"))
        elif mode == S.ECI:
            cs = eci_charset(int(value))
            if cs is not None:
                flush()
                charset, eci_seen = cs, True
        elif mode in (S.NUMERIC, S.ALNUM):
            flush()
            parts.append((_alnum(chars, fnc1) if mode == S.ALNUM else chars).decode("latin-1"))
    flush()
    text = "".join(parts)
    # the reader's choice between that and the bytes read as UTF-8 or Shift-JIS (zbar.payload_text); a character
    # set designated (ECI) or implied (Hanzi) is what the symbol says it is
    if not (eci_seen or any(row[0] == S.HANZI for row in table)):
        text = payload_text(data, text)
    # a byte order mark says how to read the text and is not part of it (ZBar's text mode)
    return text[1:] if text[:1] == "\ufeff" else text
