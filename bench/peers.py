"""Reader adapters for bench/quality.py: qrreader and its peers behind one interface.

Every adapter takes an HxW uint8 grey image and returns a list of scoring.Report (decoded codes only).
``detect()`` returns candidate quads (located, maybe not decoded) or None when the reader cannot tell.
"""
from __future__ import annotations

import json
import signal
import time
from dataclasses import dataclass, field
from importlib import metadata
from typing import Dict, List, Optional, Tuple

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

    OPTIONS = ("try_rotate", "try_downscale", "try_invert", "is_pure")  # read_barcodes' bool keywords (3.x)

    def __init__(self, **options):
        try:
            import zxingcpp
        except Exception as e:
            raise Unavailable(f"zxingcpp: {e}") from None
        bad = sorted(set(options) - set(self.OPTIONS))
        if bad or not all(isinstance(v, bool) for v in options.values()):
            raise Unavailable(f"zxingcpp options are booleans among {', '.join(self.OPTIONS)}; got {options}")
        self._z, self._options = zxingcpp, options
        self.version = f"zxing-cpp {_version('zxing-cpp')}" + "".join(f" {k}={v}" for k, v in options.items())

    def decode(self, grey):
        out = []
        # TextMode.Plain: the decoded text as is (the default HRI mode writes control characters as "<SOH>" and GS1
        # data as "(01)..."), which is what the sets' expected texts (zxing-cpp's own .txt files) hold
        for b in self._z.read_barcodes(grey, formats=self._z.BarcodeFormat.QRCode, text_mode=self._z.TextMode.Plain,
                                       **self._options):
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


def split_specs(text: str) -> List[str]:
    """Reader specs from a comma list: 'zbar,qrreader:effort=fast,deadline_ms=200,zxingcpp' ->
    ['zbar', 'qrreader:effort=fast,deadline_ms=200', 'zxingcpp'] (a token with '=' and no ':' belongs to the
    spec before it; reader names hold no '=')."""
    out: List[str] = []
    for tok in (t.strip() for t in text.split(",")):
        if not tok:
            continue
        if "=" in tok and ":" not in tok and out:
            out[-1] += "," + tok
        else:
            out.append(tok)
    return out


def parse_spec(spec: str) -> Tuple[str, Dict[str, object]]:
    """'qrreader:effort=fast,deadline_ms=200' -> ('qrreader', {'effort': 'fast', 'deadline_ms': 200})."""
    name, _, rest = spec.partition(":")
    return name.strip(), parse_params([p for p in rest.split(",") if p.strip()])


# zxing-cpp's Python binding has no try_harder: its fast set-up turns off the three extra searches instead
ALIASES = {"zxingcpp-fast": "zxingcpp:try_rotate=false,try_downscale=false,try_invert=false"}


def make_spec(spec: str) -> Adapter:
    """The adapter of a reader spec, named by the spec: qrreader[-numpy|-opencl][:KEY=VALUE,...] (keywords of
    qrreader.Reader, backend included), zxingcpp[:try_rotate=false,...] (read_barcodes' options), zbar, opencv,
    or an ALIASES name."""
    label = spec if spec in ALIASES else None
    spec = ALIASES.get(spec, spec)
    try:
        name, params = parse_spec(spec)
    except ValueError as e:
        raise Unavailable(f"reader spec {spec!r}: {e}") from None
    if name in ("zbar", "opencv") and params:
        raise Unavailable(f"reader {name} takes no options (got {spec!r})")
    if name == "zxingcpp":
        a = ZXingCpp(**params)
    elif name == "qrreader":
        a = QRReader(str(params.pop("backend", "auto")), params)
    else:
        a = make(name, params=params)
    a.name = label or spec
    return a


def warm_up_image() -> np.ndarray:
    """A small clean code, to run each reader once before timing (kernel builds, lazy imports)."""
    enc = cv2.QRCodeEncoder.create()
    q = enc.encode("qrreader warm-up")
    q = cv2.resize(q, None, fx=4, fy=4, interpolation=cv2.INTER_NEAREST)
    return np.ascontiguousarray(cv2.copyMakeBorder(q, 40, 40, 40, 40, cv2.BORDER_CONSTANT, value=255))


# ------------------------------------------------------------------ timed calls (the same for every reader)

class ImageTimeout(Exception):
    pass


def _alarm(signum, frame):
    raise ImageTimeout("timed out")


def install_alarm():
    """SIGALRM raises ImageTimeout: the --timeout of run_reader / timed_decode (a Python-level alarm, which
    cannot interrupt a C call)."""
    if hasattr(signal, "SIGALRM"):
        signal.signal(signal.SIGALRM, _alarm)


def one_line(e: BaseException) -> str:
    return " ".join(f"{type(e).__name__}: {e}".split())[:300]


@dataclass
class Call:
    reports: List[Report] = field(default_factory=list)
    ms: float = float("nan")       # wall time, time.perf_counter
    cpu_ms: float = float("nan")   # this process's CPU time, every thread (PoCL's, OpenCV's pool) included
    error: str = ""


def timed_decode(adapter, img, timeout_s=0.0) -> Call:
    """adapter.decode(img) timed (wall and process CPU); never raises: an error is a miss with its message."""
    use_alarm = timeout_s and hasattr(signal, "setitimer")
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, timeout_s)
        reports, err = adapter.decode(img), ""
    except Exception as e:  # one reader failing on one image is a miss, never an abort
        reports, err = [], one_line(e)
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
    t1, c1 = time.perf_counter(), time.process_time()
    return Call(reports, (t1 - t0) * 1e3, (c1 - c0) * 1e3, err)


def run_reader(adapter, img, timeout_s):
    """(reports, ms, error) — never raises."""
    c = timed_decode(adapter, img, timeout_s)
    return c.reports, c.ms, c.error


def run_detect(adapter, img, timeout_s):
    use_alarm = timeout_s and hasattr(signal, "setitimer")
    try:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, timeout_s)
        return adapter.detect(img), ""
    except Exception as e:
        return None, "detect: " + one_line(e)
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)


def parse_value(v: str):
    """JSON where it parses (numbers, true/false/null, quoted strings), else the string itself."""
    try:
        return json.loads(v)
    except json.JSONDecodeError:
        return v


def parse_params(pairs) -> Dict[str, object]:
    """["KEY=VALUE", ...] -> {KEY: parse_value(VALUE)}."""
    params = {}
    for p in pairs or []:
        k, sep, v = p.partition("=")
        if not sep or not k.strip():
            raise ValueError(f"expected KEY=VALUE, got {p!r}")
        params[k.strip()] = parse_value(v.strip())
    return params
