"""ZBar decoding of a rectified crop (stage 7), through pyzbar's ctypes bindings.

Two scanners: one in ZBar's text mode (it applies ECI and guesses Shift-JIS / Latin-1, so `text` matches
what other readers show) and one in binary mode for the exact payload bytes; the binary pass only runs
on a crop that the text pass has read.
"""
from __future__ import annotations

import ctypes
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import TimeoutError as FuturesTimeout
from dataclasses import dataclass

import numpy as np

from .errors import BackendError

try:
    from pyzbar import wrapper as zw
except Exception as exc:  # pyzbar missing, or libzbar0 missing (pyzbar raises ImportError at import)
    zw = None
    _IMPORT_ERROR = exc
else:
    _IMPORT_ERROR = None


def missing_hint(exc: BaseException) -> str:
    """What to install, for the error that made `import pyzbar` fail: the Python binding (pyzbar) or the
    C library under it (libzbar0). Issue 16: the node under /usr/bin/python3 said "apt install libzbar0"
    with libzbar0 installed and pyzbar missing (test_zbar_hint.py)."""
    if isinstance(exc, ModuleNotFoundError) and (exc.name or "").split(".")[0] == "pyzbar":
        return ("the Python package pyzbar is missing: apt install python3-pyzbar (Debian/Ubuntu, for "
                "/usr/bin/python3), or pip install pyzbar (in a venv)")
    return ("the ZBar library is missing: apt install libzbar0 (Debian/Ubuntu; brew install zbar on macOS); "
            "pyzbar needs it")

ZBAR_QRCODE = 64
ZBAR_CFG_ENABLE = 0
ZBAR_CFG_BINARY = 4      # zbar >= 0.23: return the raw payload bytes (Debian 12: 0.23.92)
ZBAR_CFG_X_DENSITY = 0x100
ZBAR_CFG_Y_DENSITY = 0x101
ZBAR_DENSITY = 1
_FOURCC_Y800 = 0x30303859
_ABANDONED = 2            # timed-out scans that may still run while a new one starts


def _japanese_run(text: str, n: int = 2) -> bool:
    """True when text has n consecutive kana / kanji / half-width katakana characters."""
    run = 0
    for ch in text:
        o = ord(ch)
        jp = 0x3040 <= o <= 0x30FF or 0x4E00 <= o <= 0x9FFF or 0xFF61 <= o <= 0xFF9F
        run = run + 1 if jp else 0
        if run >= n:
            return True
    return False


def payload_text(data: bytes, zbar_text: str) -> str:
    """Text of a payload without an exception, whatever its bytes.

    ZBar's own guess reads valid UTF-8 as Shift-JIS and half-width katakana as kanji (seen on the
    zxing sets), so: valid UTF-8 is UTF-8; bytes that are valid Shift-JIS (cp932) and read as Japanese
    are Shift-JIS; anything else keeps ZBar's conversion, which also applies ECI designators."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        pass
    try:
        sj = data.decode("cp932")
    except UnicodeDecodeError:
        sj = None
    if sj is not None and _japanese_run(sj):
        return sj
    return zbar_text


@dataclass
class Symbol:
    data: bytes
    points: np.ndarray   # (k, 2) ZBar's location polygon in crop pixels


class ZBar:
    """ZBar on one crop at a time. Each scan gets a scanner of its own (18 us to make): ZBar's QR decoder
    draws on a random number generator that lives in the scanner, so a scanner kept across crops made
    the result depend on what was scanned before (the BoofCV dev half: brightness/image021's second code
    read after the 49 images before it, not on its own)."""

    def __init__(self):
        if zw is None:
            raise BackendError(f"ZBar is not available: {missing_hint(_IMPORT_ERROR)} ({_IMPORT_ERROR})")
        self._worker = None      # threads for calls with a timeout (made on the first)

    @staticmethod
    def _scanner(binary: bool):
        s = zw.zbar_image_scanner_create()
        zw.zbar_image_scanner_set_config(s, 0, ZBAR_CFG_ENABLE, 0)            # all symbologies off
        zw.zbar_image_scanner_set_config(s, ZBAR_QRCODE, ZBAR_CFG_ENABLE, 1)  # QR only
        # every scan line (2 halves ZBar's time but lost ~12 BoofCV codes and 3 zxing images)
        zw.zbar_image_scanner_set_config(s, 0, ZBAR_CFG_X_DENSITY, ZBAR_DENSITY)
        zw.zbar_image_scanner_set_config(s, 0, ZBAR_CFG_Y_DENSITY, ZBAR_DENSITY)
        if binary:
            zw.zbar_image_scanner_set_config(s, ZBAR_QRCODE, ZBAR_CFG_BINARY, 1)
        return s

    def _scan(self, binary: bool, crop: np.ndarray) -> list[Symbol]:
        crop = np.ascontiguousarray(crop, dtype=np.uint8)
        h, w = crop.shape
        scanner = self._scanner(binary)
        img = zw.zbar_image_create()
        try:
            zw.zbar_image_set_format(img, _FOURCC_Y800)
            zw.zbar_image_set_size(img, w, h)
            buf = crop.tobytes()
            zw.zbar_image_set_data(img, ctypes.cast(buf, ctypes.c_void_p), len(buf), None)
            n = zw.zbar_scan_image(scanner, img)
            out = []
            if n > 0:
                sym = zw.zbar_image_first_symbol(img)
                while sym:
                    data = ctypes.string_at(zw.zbar_symbol_get_data(sym), zw.zbar_symbol_get_data_length(sym))
                    k = zw.zbar_symbol_get_loc_size(sym)
                    pts = np.array([[zw.zbar_symbol_get_loc_x(sym, i), zw.zbar_symbol_get_loc_y(sym, i)]
                                    for i in range(k)], np.float64).reshape(-1, 2)
                    out.append(Symbol(data, pts))
                    sym = zw.zbar_symbol_next(sym)
            return out
        finally:
            zw.zbar_image_destroy(img)
            zw.zbar_image_scanner_destroy(scanner)

    def read(self, crop: np.ndarray, timeout: float | None = None):
        """(text, data bytes, ZBar points) of the symbol nearest the crop centre, or None. With a timeout
        (seconds) the scan runs on this reader's worker thread and TimeoutError is raised when it takes
        longer: ZBar cannot be stopped (on texture one crop can take 0.7 s, falsepositives-2/01 inverted),
        so the call goes on in the background and its result is dropped. Up to _ABANDONED such calls
        run on while new ones start; past that a new call waits for a free worker (CPU stays bounded)."""
        if timeout is None:
            return self._read(crop)
        if self._worker is None:
            self._worker = ThreadPoolExecutor(max_workers=_ABANDONED + 1, thread_name_prefix="qrreader-zbar")
        job = self._worker.submit(self._read, np.array(crop, dtype=np.uint8, copy=True))
        try:
            return job.result(timeout=timeout)
        except FuturesTimeout:
            # still queued behind stuck calls: it must not run later on a crop nobody waits for (test_zbar_hint.py)
            job.cancel()
            raise TimeoutError(f"ZBar took more than {1e3 * timeout:.0f} ms") from None

    def _read(self, crop: np.ndarray):
        syms = self._scan(False, crop)
        if not syms:
            return None
        c = np.array(crop.shape[::-1], np.float64) / 2.0

        def dist(s):
            return float(np.hypot(*(s.points.mean(axis=0) - c))) if len(s.points) else 0.0

        best = min(syms, key=dist)
        if best.data.isascii():
            data = best.data   # an ASCII text is its own payload: no binary re-read needed
        else:
            raw = self._scan(True, crop)
            data = min(raw, key=dist).data if raw else best.data
        return payload_text(data, best.data.decode("utf-8", errors="replace")), data, best.points
