"""Reader: validates the frame, runs the stages in order, owns the backend."""
from __future__ import annotations

import logging
import threading
import time

import cv2
import numpy as np

from . import scan as _scan
from .corners import Quad, locate
from .errors import BackendError
from .finders import find_patterns
from .grouping import find_triplets
from .image import to_grey
from .opencl import NumpyBackend, OpenCLBackend
from .rectify import PX_PER_MODULE, rectify
from .result import QRCode
from .threshold import auto_window, check_window
from .zbar import ZBar

log = logging.getLogger("qrreader")

BACKENDS = ("auto", "opencl", "numpy")


class Reader:
    """Finds and reads every QR code in a frame.

    backend: "auto" (OpenCL on a GPU if there is one, else on a CPU device, else NumPy with one
    warning), "opencl" (raise BackendError when unavailable) or "numpy".
    device: OpenCL device selector ("gpu", "cpu", "P:D", or a name substring); default
    $QRREADER_OPENCL_DEVICE, else the first GPU, else the first device.
    window: threshold window in px (odd, 3..255); None scales it with the image (33 px at least).
    C: threshold offset in grey levels (a pixel is dark below window mean - C).
    tol_module / tol_centre: ratio tolerances in tenths of a module (5: 0.5..1.5, 8: 2.2..3.8).
    max_candidates: finder triplets tried per frame, best first.
    """

    def __init__(self, backend: str = "auto", device: str | None = None, window: int | None = None,
                 C: int = 10, tol_module: int = _scan.DEFAULT_TOL_MODULE,
                 tol_centre: int = _scan.DEFAULT_TOL_CENTRE, max_hits_per_line: int = _scan.DEFAULT_MAX_HITS,
                 max_candidates: int = 25):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        self.window = None if window is None else check_window(window)
        self.C = int(C)
        self.tol_module = int(tol_module)
        self.tol_centre = int(tol_centre)
        self.max_hits = int(max_hits_per_line)
        self.max_candidates = int(max_candidates)
        self.requested_backend = backend
        self._backend = self._make_backend(backend, device)
        self._zbar = ZBar()
        self._lock = threading.Lock()   # ZBar scanners and device buffers are per reader, not thread-safe
        self.last_timing: dict = {}

    @staticmethod
    def _make_backend(backend, device):
        if backend == "numpy":
            return NumpyBackend()
        try:
            return OpenCLBackend(device)
        except BackendError as exc:
            if backend == "opencl":
                raise
            log.warning("qrreader: OpenCL unavailable (%s); using the NumPy backend", exc)
            return NumpyBackend()

    @property
    def backend_name(self) -> str:
        return self._backend.name

    @property
    def device_name(self):
        return self._backend.device_name

    def _threshold_scan(self, grey):
        window = self.window or auto_window(*grey.shape)
        args = (grey, window, self.C, self.tol_module, self.tol_centre, self.max_hits)
        try:
            return self._backend.threshold_scan(*args)
        except BackendError as exc:
            if self.requested_backend != "auto" or isinstance(self._backend, NumpyBackend):
                raise
            log.warning("qrreader: OpenCL failed during a frame (%s); falling back to the NumPy backend", exc)
            self._backend = NumpyBackend()
            return self._backend.threshold_scan(*args)

    def detect(self, image) -> list[Quad]:
        """Located code candidates (decoded or not), best first: for evaluating the detector alone."""
        grey = to_grey(image)
        with self._lock:
            dark, rows, cols = self._threshold_scan(grey)
            fp = find_patterns(rows, cols)
            return [locate(dark, fp, t) for t in find_triplets(fp, self.max_candidates)]

    def decode(self, image) -> list[QRCode]:
        """Every QR code read in the image (HxW grey, HxWx3 BGR or HxWx4 BGRA uint8)."""
        grey = to_grey(image)
        with self._lock:
            return self._decode(grey)

    def _decode(self, grey: np.ndarray) -> list[QRCode]:
        t0 = time.perf_counter()
        dark, rows, cols = self._threshold_scan(grey)
        t1 = time.perf_counter()
        fp = find_patterns(rows, cols)
        triplets = find_triplets(fp, self.max_candidates)
        t2 = time.perf_counter()
        found: list[QRCode] = []
        used: set = set()
        for t in triplets:
            if {t.tl, t.tr, t.bl} & used:
                continue
            if any(_inside(c.corners, np.array([fp.x[t.tl], fp.y[t.tl]])) for c in found):
                continue
            code = self._read_triplet(grey, dark, fp, t)
            if code is None:
                continue
            if any(c.data == code.data and _inside(c.corners, code.center) for c in found):
                continue
            found.append(code)
            used |= {t.tl, t.tr, t.bl}
        t3 = time.perf_counter()
        self.last_timing = {"threshold_scan_ms": 1e3 * (t1 - t0), "finders_ms": 1e3 * (t2 - t1),
                            "corners_decode_ms": 1e3 * (t3 - t2), "hits": len(rows) + len(cols),
                            "finder_patterns": len(fp), "triplets": len(triplets)}
        return found

    def _read_triplet(self, grey, dark, fp, t):
        for mirrored in (False, True):
            quad = locate(dark, fp, t, mirrored=mirrored)
            for binarize in (False, True):
                res = self._read_quad(grey, quad, binarize)
                if res is not None:
                    text, data = res
                    return QRCode(data=data, text=text, corners=quad.corners, inverted=bool(quad.pol),
                                  mirrored=mirrored, module_size=quad.module, size=quad.size)
        return None

    def _read_quad(self, grey, quad: Quad, binarize: bool):
        if not np.all(np.isfinite(quad.corners)) or _area(quad.corners) < 49:
            return None
        try:
            crop = rectify(grey, quad.corners, quad.size)
        except cv2.error:
            return None
        if quad.pol:
            crop = 255 - crop
        if binarize:
            block = 2 * (3 * PX_PER_MODULE) + 1
            crop = cv2.adaptiveThreshold(crop, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, block, 5)
        res = self._zbar.read(crop)
        if res is None:
            return None
        return res[0], res[1]


def _area(c: np.ndarray) -> float:
    x, y = c[:, 0], c[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _inside(quad: np.ndarray, p: np.ndarray) -> bool:
    return cv2.pointPolygonTest(quad.astype(np.float32).reshape(-1, 1, 2), (float(p[0]), float(p[1])), False) >= 0


_default: Reader | None = None
_default_lock = threading.Lock()


def decode(image, **kwargs) -> list[QRCode]:
    """Read every QR code in an image with a shared default Reader (or a new one when kwargs are given)."""
    global _default
    if kwargs:
        return Reader(**kwargs).decode(image)
    with _default_lock:
        if _default is None:
            _default = Reader()
    return _default.decode(image)
