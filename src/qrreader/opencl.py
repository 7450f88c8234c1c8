"""OpenCL backend: device choice, the program built once per process, buffers reused across frames.

Runs stages 1-2 (threshold, finder scan) on the device; everything after works on the (small) hit lists.
"""
from __future__ import annotations

import logging
import os
import threading

import numpy as np

from .errors import BackendError
from .kernels import kernel_source
from .scan import Hits

log = logging.getLogger("qrreader")

DEVICE_ENV = "QRREADER_OPENCL_DEVICE"

_programs: dict = {}          # (context, device) -> built program: one build per process
_programs_lock = threading.Lock()


def _cl():
    try:
        import pyopencl as cl  # noqa: WPS433 (optional dependency)
    except Exception as exc:  # ImportError, or a broken ICD loader
        raise BackendError(f"pyopencl is not importable: {exc}") from exc
    return cl


def list_devices():
    """[(platform name, device name, device type str, cl.Device)] of every OpenCL device, or []."""
    cl = _cl()
    try:
        platforms = cl.get_platforms()
    except Exception:  # PLATFORM_NOT_FOUND_KHR when no ICD is installed
        return []
    out = []
    for p in platforms:
        try:
            devs = p.get_devices()
        except Exception:
            continue
        for d in devs:
            out.append((p.name.strip(), d.name.strip(), cl.device_type.to_string(d.type), d))
    return out


def select_device(selector: str | None = None):
    """Pick a device: selector (or $QRREADER_OPENCL_DEVICE) is 'gpu', 'cpu', 'P:D' indices, or a
    case-insensitive substring of 'platform: device'; default: the first GPU, else the first device."""
    selector = selector or os.environ.get(DEVICE_ENV) or None
    devs = list_devices()
    if not devs:
        raise BackendError("no OpenCL platform found (install pyopencl[pocl] for a CPU device, or a GPU driver's ICD)")
    names = [f"{p}: {n} [{t}]" for p, n, t, _ in devs]
    if selector is None:
        gpus = [d for d in devs if "GPU" in d[2]]
        return (gpus or devs)[0][3]
    s = selector.strip().lower()
    if s in ("gpu", "cpu", "accelerator"):
        hit = [d for d in devs if s.upper() in d[2].upper()]
    elif ":" in s and all(part.isdigit() for part in s.split(":", 1)):
        pi, di = (int(v) for v in s.split(":", 1))
        cl = _cl()
        try:
            hit = [(None, None, None, cl.get_platforms()[pi].get_devices()[di])]
        except IndexError:
            hit = []
    else:
        hit = [d for d, name in zip(devs, names) if s in name.lower()]
    if not hit:
        raise BackendError(f"no OpenCL device matches {selector!r}; devices: " + "; ".join(names))
    return hit[0][3]


class OpenCLBackend:
    name = "opencl"

    def __init__(self, device: str | None = None):
        cl = _cl()
        self._cl = cl
        dev = select_device(device)
        self.device = dev
        self.device_name = f"{dev.platform.name.strip()}: {dev.name.strip()}"
        try:
            self.ctx = cl.Context([dev])
            self.queue = cl.CommandQueue(self.ctx)
        except Exception as exc:
            raise BackendError(f"cannot create an OpenCL context on {self.device_name}: {exc}") from exc
        self.program = self._build()
        self._k_rows = self.program.box_rows
        self._k_cols = self.program.threshold_cols
        self._k_scan = self.program.finder_scan
        self._shape = None
        self._max_hits = None

    def _build(self):
        key = (self.device.int_ptr, self.ctx.int_ptr)
        with _programs_lock:
            prog = _programs.get(key)
            if prog is None:
                try:
                    prog = self._cl.Program(self.ctx, kernel_source()).build()
                except BackendError:
                    raise
                except Exception as exc:
                    raise BackendError(f"OpenCL program failed to build on {self.device_name}: {exc}") from exc
                _programs[key] = prog
        return prog

    def _buffers(self, h: int, w: int, max_hits: int):
        """(Re)allocate device and host buffers only when the frame size changes."""
        if self._shape == (h, w) and self._max_hits == max_hits:
            return
        cl = self._cl
        mf = cl.mem_flags
        n = h + w
        self.h_counts = np.empty(n, np.int32)
        self.h_pos2 = np.empty((n, max_hits), np.int32)
        self.h_width = np.empty((n, max_hits), np.int32)
        self.h_pol = np.empty((n, max_hits), np.uint8)
        self.h_dark = np.empty((h, w), np.uint8)
        self.d_grey = cl.Buffer(self.ctx, mf.READ_ONLY, h * w)
        self.d_rowsum = cl.Buffer(self.ctx, mf.READ_WRITE, 4 * h * w)
        self.d_dark = cl.Buffer(self.ctx, mf.READ_WRITE, h * w)
        self.d_counts = cl.Buffer(self.ctx, mf.WRITE_ONLY, self.h_counts.nbytes)
        self.d_pos2 = cl.Buffer(self.ctx, mf.WRITE_ONLY, self.h_pos2.nbytes)
        self.d_width = cl.Buffer(self.ctx, mf.WRITE_ONLY, self.h_width.nbytes)
        self.d_pol = cl.Buffer(self.ctx, mf.WRITE_ONLY, self.h_pol.nbytes)
        self._shape = (h, w)
        self._max_hits = max_hits

    def threshold_scan(self, grey: np.ndarray, window: int, c: int, tol1: int, tolc: int, max_hits: int):
        """grey HxW uint8 -> (dark HxW uint8 0/1, row Hits, column Hits)."""
        cl = self._cl
        h, w = grey.shape
        self._buffers(h, w, max_hits)
        q = self.queue
        i32 = np.int32
        try:
            cl.enqueue_copy(q, self.d_grey, grey, is_blocking=False)
            self._k_rows(q, (h,), None, self.d_grey, self.d_rowsum, i32(w), i32(h), i32(window // 2))
            self._k_cols(q, (w,), None, self.d_grey, self.d_rowsum, self.d_dark, i32(w), i32(h),
                         i32(window // 2), i32(c))
            self._k_scan(q, (h + w,), None, self.d_dark, i32(w), i32(h), i32(tol1), i32(tolc), i32(max_hits),
                         self.d_counts, self.d_pos2, self.d_width, self.d_pol)
            cl.enqueue_copy(q, self.h_dark, self.d_dark, is_blocking=False)
            cl.enqueue_copy(q, self.h_counts, self.d_counts, is_blocking=False)
            cl.enqueue_copy(q, self.h_pos2, self.d_pos2, is_blocking=False)
            cl.enqueue_copy(q, self.h_width, self.d_width, is_blocking=False)
            cl.enqueue_copy(q, self.h_pol, self.d_pol, is_blocking=True)
        except Exception as exc:
            raise BackendError(f"OpenCL run failed on {self.device_name}: {exc}") from exc
        counts = self.h_counts
        take = np.arange(max_hits)[None, :] < counts[:, None]
        gid, _ = np.nonzero(take)           # row-major: by line, then slot (= scan order)
        rows = gid < h
        line = np.where(rows, gid, gid - h).astype(np.int32)
        pos2, width, pol = self.h_pos2[take], self.h_width[take], self.h_pol[take]
        row_hits = Hits(line[rows], pos2[rows], width[rows], pol[rows])
        col_hits = Hits(line[~rows], pos2[~rows], width[~rows], pol[~rows])
        return self.h_dark.copy(), row_hits, col_hits


class NumpyBackend:
    name = "numpy"
    device_name = None

    def threshold_scan(self, grey, window, c, tol1, tolc, max_hits):
        from .scan import scan
        from .threshold import threshold
        dark = threshold(grey, window, c)
        rows, cols = scan(dark, tol1, tolc, max_hits)
        return dark, rows, cols
