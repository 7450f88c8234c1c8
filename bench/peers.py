"""Reader adapters for bench/quality.py: qrreader and its peers behind one interface.

Every adapter takes an HxW uint8 grey image and returns a list of scoring.Report (decoded codes only).
``detect()`` returns candidate quads (located, maybe not decoded) or None when the reader cannot tell.
"""
from __future__ import annotations

from importlib import metadata
from typing import Dict, List, Optional

import cv2
import numpy as np

from bench.scoring import Report

KNOWN = ("qrreader-numpy", "qrreader-opencl", "qrreader", "zbar", "zxingcpp", "opencv")
DEFAULT = "qrreader-numpy,qrreader-opencl,zbar,zxingcpp,opencv"


class Unavailable(Exception):
    """The reader cannot be set up (missing package, no OpenCL device, ...)."""


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "?"


class Adapter:
    name = "?"
    version = "?"

    def decode(self, grey: np.ndarray) -> List[Report]:
        raise NotImplementedError

    def detect(self, grey: np.ndarray) -> Optional[List[np.ndarray]]:
        return None

    @property
    def has_detect(self) -> bool:
        return False


class ZBar(Adapter):
    """pyzbar.decode(grey, symbols=[QRCODE]), same scanner set-up, minus pyzbar 0.1.9's orientation lookup: it
    raises ``ValueError: 4294967295 is not a valid ZBarOrientation`` when ZBar returns ZBAR_ORIENT_UNKNOWN (seen on
    structured-append parts), which would turn a ZBar read into a miss."""
    name = "zbar"

    def __init__(self):
        try:
            from pyzbar import pyzbar, wrapper
        except Exception as e:  # ImportError, or the shared library missing
            raise Unavailable(f"pyzbar: {e}") from None
        self._pz, self._w = pyzbar, wrapper
        self.version = f"pyzbar {_version('pyzbar')}"

    def _scan(self, grey):
        from ctypes import c_void_p, cast, string_at
        pz, w = self._pz, self._w
        pixels, width, height = pz._pixel_data(grey)
        out = []
        with pz._image_scanner() as scanner:
            for sym in set(w.ZBarSymbol).difference([w.ZBarSymbol.QRCODE]):
                w.zbar_image_scanner_set_config(scanner, sym, w.ZBarConfig.CFG_ENABLE, 0)
            w.zbar_image_scanner_set_config(scanner, w.ZBarSymbol.QRCODE, w.ZBarConfig.CFG_ENABLE, 1)
            with pz._image() as img:
                w.zbar_image_set_format(img, pz._FOURCC["L800"])
                w.zbar_image_set_size(img, width, height)
                w.zbar_image_set_data(img, cast(pixels, c_void_p), len(pixels), None)
                if w.zbar_scan_image(scanner, img) < 0:
                    raise RuntimeError("zbar_scan_image: unsupported image format")
                for s in pz._symbols_for_image(img):
                    data = string_at(w.zbar_symbol_get_data(s), w.zbar_symbol_get_data_length(s))
                    pts = [(w.zbar_symbol_get_loc_x(s, k), w.zbar_symbol_get_loc_y(s, k))
                           for k in range(w.zbar_symbol_get_loc_size(s))]
                    out.append((data, pts))
        return out

    def decode(self, grey):
        out = []
        for data, pts in self._scan(np.ascontiguousarray(grey)):
            poly = np.array(pts, dtype=np.float64).reshape(-1, 2)
            out.append(Report(data.decode("utf-8", "replace"), bytes(data), poly if len(poly) >= 3 else None))
        return out


class ZXingCpp(Adapter):
    """zxingcpp.read_barcodes(grey, formats=QRCode) with its defaults (try rotate / downscale / invert). In zxing-cpp
    3.x BarcodeFormat.QRCode also admits Micro QR and rMQR."""
    name = "zxingcpp"

    def __init__(self):
        try:
            import zxingcpp
        except Exception as e:
            raise Unavailable(f"zxingcpp: {e}") from None
        self._z = zxingcpp
        self.version = f"zxing-cpp {_version('zxing-cpp')}"

    def decode(self, grey):
        out = []
        # TextMode.Plain: the decoded text as is (the default HRI mode writes control characters as "<SOH>" and GS1
        # data as "(01)..."), which is what the sets' expected texts (zxing-cpp's own .txt files) hold
        for b in self._z.read_barcodes(grey, formats=self._z.BarcodeFormat.QRCode, text_mode=self._z.TextMode.Plain):
            p = b.position
            poly = np.array([(q.x, q.y) for q in (p.top_left, p.top_right, p.bottom_right, p.bottom_left)],
                            dtype=np.float64)
            out.append(Report(b.text, bytes(b.bytes), poly))
        return out


class OpenCV(Adapter):
    name = "opencv"

    def __init__(self):
        if not hasattr(cv2, "QRCodeDetectorAruco"):
            raise Unavailable(f"OpenCV {cv2.__version__} has no QRCodeDetectorAruco")
        self._det = cv2.QRCodeDetectorAruco()
        self.version = f"OpenCV {cv2.__version__} QRCodeDetectorAruco"

    def decode(self, grey):
        ok, texts, points, _ = self._det.detectAndDecodeMulti(grey)
        if not ok or texts is None:
            return []
        out = []
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 4, 2) if points is not None else None
        for k, t in enumerate(texts):
            if t:  # count only non-empty decoded strings
                out.append(Report(t, t.encode("utf-8", "surrogateescape"), pts[k] if pts is not None else None))
        return out


class QRReader(Adapter):
    def __init__(self, backend: str, params: Dict[str, object]):
        try:
            import qrreader
        except Exception as e:
            raise Unavailable(f"import qrreader failed: {type(e).__name__}: {e}") from None
        try:
            self._r = qrreader.Reader(backend=backend, **params)
        except Exception as e:
            raise Unavailable(f"qrreader.Reader(backend={backend!r}) failed: {type(e).__name__}: {e}") from None
        self.name = f"qrreader-{backend}"
        self.version = f"qrreader {getattr(qrreader, '__version__', '?')} backend={backend}"
        for attr in ("backend_name", "device_name"):
            try:
                v = getattr(self._r, attr, None)
            except Exception:  # noqa: BLE001 - informative only
                v = None
            if v:
                self.version += f", {attr}={v}"

    def decode(self, grey):
        out = []
        for c in self._r.decode(grey):
            data = bytes(getattr(c, "data", b"") or b"")
            text = getattr(c, "text", None)
            if text is None:
                text = data.decode("utf-8", "replace")
            corners = getattr(c, "corners", None)
            out.append(Report(text, data, None if corners is None else np.asarray(corners, np.float64).reshape(-1, 2)))
        return out

    @property
    def has_detect(self):
        return callable(getattr(self._r, "detect", None))

    def detect(self, grey):
        if not self.has_detect:
            return None
        quads = []
        for q in self._r.detect(grey):
            q = getattr(q, "corners", q)
            quads.append(np.asarray(q, dtype=np.float64).reshape(-1, 2))
        return quads


def make(name: str, backend: str = "auto", params: Optional[Dict[str, object]] = None) -> Adapter:
    params = params or {}
    if name == "zbar":
        return ZBar()
    if name == "zxingcpp":
        return ZXingCpp()
    if name == "opencv":
        return OpenCV()
    if name == "qrreader":
        return QRReader(backend, params)
    if name.startswith("qrreader-"):
        return QRReader(name[len("qrreader-"):], params)
    raise Unavailable(f"unknown reader {name!r} (known: {', '.join(KNOWN)})")


def warm_up_image() -> np.ndarray:
    """A small clean code, to run each reader once before timing (kernel builds, lazy imports)."""
    enc = cv2.QRCodeEncoder.create()
    q = enc.encode("qrreader warm-up")
    q = cv2.resize(q, None, fx=4, fy=4, interpolation=cv2.INTER_NEAREST)
    return np.ascontiguousarray(cv2.copyMakeBorder(q, 40, 40, 40, 40, cv2.BORDER_CONSTANT, value=255))
