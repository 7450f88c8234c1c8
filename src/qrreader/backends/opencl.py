"""OpenCL backend: the program built once per process, buffers reused across frames (devices: devices.py).

Runs stages 1-2 (threshold, finder scan) on the device; everything after works on the (small) hit lists.
"""
from __future__ import annotations

import os
import threading
import time
from collections import OrderedDict

import numpy as np

from ..errors import BackendError
from ..scan import Hits
from ..threshold import clamp_c
from .devices import cl as _cl, select_device
from .kernels import kernel_source

_programs: dict = {}          # (context, device) -> built program: one build per process
_programs_lock = threading.Lock()

LAYOUT_ENV = "QRREADER_OPENCL_LAYOUT"
LAYOUTS = ("cpu", "gpu")
GPU_SEGMENTS = {"rows": 128, "cols": 64, "scan_rows": 128, "scan_cols": 64}   # pixels per work-item
GPU_LOCAL = 64
MAX_SHAPES = 6     # frame sizes whose buffers are kept: a stream uses up to five (the frame, the scaled-down
                   # one, extra-pass boxes of two sizes, the 2x frame); with 3, a 4K stream reallocated
                   # a set of buffers on most frames
CPU_COLUMNS = 16   # columns per work-item of threshold_cols_pack (8 * QR_CPU_VECS in kernels/finder_scan.cl)
CPU_LOCAL = (1, 8, 8)   # rows, columns, scan. PoCL: without a local size it may put a whole launch
                        # into one work-group (one thread)
NEAREST_LOCAL = {"cpu": 8, "gpu": 64}   # nearest_thirds' work-group: a fixed one, as PoCL builds a kernel per
                                        # local size and chose one per launch size (issue 30: builds in the first
                                        # minute of a node, frames cut short by them)


class _FrameBuffers:
    """The buffers of one frame size."""

    def __init__(self):
        self.pinned = []
        self.capacity = 0


class OpenCLBackend:
    """Stages 1-2 on an OpenCL device. Two launch layouts of the same kernels, bit-identical results:

    - "cpu" (CPU devices, e.g. PoCL): one work-item per row for the row sums, 16 columns per work-item with
      int8 vectors for the column threshold (it writes the dark image, and its rows and columns packed 64 px
      a word), one work-item per line for the finder scan of the packed lines (the run boundaries of 64 px
      from one shift and xor). Device buffers are
      allocated in host memory (ALLOC_HOST_PTR) and read through mappings: no copies besides the one into
      the returned dark image.
    - "gpu": lines cut into segments (GPU_SEGMENTS pixels) for many work-items, columns read in place
      (coalesced), results copied into pinned (ALLOC_HOST_PTR, mapped once) host memory.

    Hits are compacted on the device (atomic counter, one buffer); only as many as were found are read back.
    layout: None = by device type, or $QRREADER_OPENCL_LAYOUT; segments: override GPU_SEGMENTS (tests).
    """

    name = "opencl"
    hits_per_line = 16      # initial hit buffer: this many per line on average (it grows when a frame needs more)

    def __init__(self, device: str | None = None, layout: str | None = None, segments: dict | None = None,
                 profile: bool = False):
        cl = _cl()
        self._cl = cl
        dev = select_device(device)
        self.device = dev
        self.device_name = f"{dev.platform.name.strip()}: {dev.name.strip()}"
        layout = layout or os.environ.get(LAYOUT_ENV) or ("cpu" if dev.type & cl.device_type.CPU else "gpu")
        if layout not in LAYOUTS:
            raise BackendError(f"OpenCL layout must be one of {LAYOUTS}, got {layout!r}")
        self.layout = layout
        self.is_gpu = bool(dev.type & cl.device_type.GPU)
        self.segments = dict(GPU_SEGMENTS, **(segments or {}))
        try:
            self.ctx = cl.Context([dev])
        except Exception as exc:
            raise BackendError(f"cannot create an OpenCL context on {self.device_name}: {exc}") from exc
        self.profile = False
        self.set_profiling(profile)
        self.program = self._build()
        self._k_rows = self.program.box_rows
        self._k_cols = self.program.threshold_cols
        self._k_cols_pack = self.program.threshold_cols_pack
        self._k_scan_bits = self.program.scan_bits
        self.cpu_local = CPU_LOCAL
        # CPU layout: the input frame and the returned dark image are wrapped as USE_HOST_PTR buffers
        self.zero_copy_input = self.zero_copy_output = layout == "cpu"
        self._k_scan = self.program.finder_scan
        self._k_nearest = self.program.nearest_thirds
        self._sets: OrderedDict = OrderedDict()     # (h, w) -> _FrameBuffers
        self.last_timing: dict = {}

    def set_profiling(self, on: bool = True):
        """Recreate the queue with (or without) OpenCL profiling events; last_timing then has per-kernel
        device times (k_rows_ms, k_cols_ms, k_scan_ms), upload_ms and readback_ms."""
        cl = self._cl
        props = cl.command_queue_properties.PROFILING_ENABLE if on else 0
        try:
            self.queue = cl.CommandQueue(self.ctx, properties=props)
        except Exception as exc:
            raise BackendError(f"cannot create an OpenCL queue on {self.device_name}: {exc}") from exc
        self.profile = bool(on)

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

    def _host_array(self, bufs, shape, dtype):
        """Pinned host memory (GPU layout): an ALLOC_HOST_PTR buffer mapped once, kept mapped."""
        cl = self._cl
        nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
        buf = cl.Buffer(self.ctx, cl.mem_flags.ALLOC_HOST_PTR | cl.mem_flags.READ_WRITE, max(nbytes, 1))
        arr, _ = cl.enqueue_map_buffer(self.queue, buf, cl.map_flags.READ | cl.map_flags.WRITE, 0, shape, dtype)
        bufs.pinned.append(buf)
        return arr

    def _buffers(self, h: int, w: int, capacity: int | None = None) -> "_FrameBuffers":
        """Device and host buffers of one frame size, allocated once and kept for the last MAX_SHAPES sizes
        (the reader's passes may alternate between the full and a scaled-down frame); the hit buffer grows
        when a frame overflowed it."""
        cl = self._cl
        mf = cl.mem_flags
        host = mf.ALLOC_HOST_PTR if self.layout == "cpu" else 0
        b = self._sets.get((h, w))
        if b is None:
            b = _FrameBuffers()
            b.d_grey = cl.Buffer(self.ctx, mf.READ_ONLY | host, h * w)
            b.d_rowsum = cl.Buffer(self.ctx, mf.READ_WRITE, 2 * h * w)
            b.d_dark = cl.Buffer(self.ctx, mf.READ_WRITE | host, h * w)
            b.d_counter = cl.Buffer(self.ctx, mf.READ_WRITE | host, 4)
            if self.layout == "cpu":     # the dark image packed 64 px a word: rows, and columns
                b.words, b.col_words = -(-w // 64), -(-h // 64)
                b.d_bits = cl.Buffer(self.ctx, mf.READ_WRITE, 8 * b.words * h)
                b.d_col_bits = cl.Buffer(self.ctx, mf.READ_WRITE, 8 * b.col_words * w)
            if self.layout == "gpu":
                b.h_grey = self._host_array(b, (h, w), np.uint8)
                b.h_dark = self._host_array(b, (h, w), np.uint8)
                b.h_counter = self._host_array(b, (1,), np.int32)
            self._sets[(h, w)] = b
            while len(self._sets) > MAX_SHAPES:
                self._sets.popitem(last=False)
        else:
            self._sets.move_to_end((h, w))
        cap = max(capacity or 0, self.hits_per_line * (h + w), 1)
        if cap > b.capacity:
            b.d_hits = cl.Buffer(self.ctx, mf.READ_WRITE | host, 16 * cap)
            if self.layout == "gpu":
                b.h_hits = self._host_array(b, (cap, 4), np.int32)
            b.capacity = cap
        return b

    @staticmethod
    def _global(n: int, local):
        return (max(1, -(-n // local) * local),) if local else (max(1, n),)

    @staticmethod
    def _local(local):
        return (local,) if local else None

    def _enqueue(self, b, d_grey, d_dark, h, w, window, c, tol1, tolc, max_hits, rows_and_threshold=True):
        """Enqueue the kernels; returns their events (rows, cols, scan)."""
        i32 = np.int32
        q = self.queue
        r = window // 2
        mh = i32(max_hits if max_hits > 0 else np.iinfo(np.int32).max)
        ev = []
        if self.layout == "cpu":
            lr, lc, ls = self.cpu_local
            if rows_and_threshold:
                ev.append(self._k_rows(q, self._global(h, lr), self._local(lr), d_grey, b.d_rowsum,
                                       i32(w), i32(h), i32(r), i32(w), b.d_counter))
                ev.append(self._k_cols_pack(q, self._global(-(-w // CPU_COLUMNS), lc), self._local(lc), d_grey,
                                            b.d_rowsum, d_dark, b.d_bits, i32(8 * b.words), b.d_col_bits,
                                            i32(b.col_words), i32(w), i32(h), i32(r), i32(c)))
            # rows and columns from the packed lines the column kernel wrote (again after an overflow)
            ev.append(self._k_scan_bits(q, self._global(h + w, ls), self._local(ls), b.d_bits, b.d_col_bits,
                                        i32(w), i32(h), i32(b.words), i32(b.col_words), i32(tol1), i32(tolc),
                                        mh, b.d_counter, b.d_hits, i32(b.capacity)))
        else:
            s = self.segments
            loc = GPU_LOCAL
            if rows_and_threshold:
                n_rows = h * -(-w // s["rows"])
                ev.append(self._k_rows(q, self._global(n_rows, loc), (loc,), d_grey, b.d_rowsum, i32(w),
                                       i32(h), i32(r), i32(s["rows"]), b.d_counter))
                n_cols = w * -(-h // s["cols"])
                ev.append(self._k_cols(q, self._global(n_cols, loc), (loc,), d_grey, b.d_rowsum,
                                       d_dark, i32(w), i32(h), i32(r), i32(c), i32(s["cols"])))
            n_scan = h * -(-w // s["scan_rows"]) + w * -(-h // s["scan_cols"])
            ev.append(self._k_scan(q, self._global(n_scan, loc), (loc,), d_dark, d_dark, i32(w), i32(h),
                                   i32(1), i32(w), i32(s["scan_rows"]), i32(s["scan_cols"]), i32(1), i32(1),
                                   i32(tol1), i32(tolc), mh, b.d_counter, b.d_hits, i32(b.capacity)))
        return ev

    def threshold_scan(self, grey: np.ndarray, window: int, c: int, tol1: int, tolc: int, max_hits: int):
        """grey HxW uint8 -> (dark HxW uint8 0/1, row Hits, column Hits)."""
        try:
            return self._threshold_scan(np.ascontiguousarray(grey, dtype=np.uint8), int(window), clamp_c(c),
                                        int(tol1), int(tolc), int(max_hits))
        except BackendError:
            raise
        except Exception as exc:
            raise BackendError(f"OpenCL run failed on {self.device_name}: {exc}") from exc

    def nearest_thirds(self, points: np.ndarray, pred: np.ndarray, a: np.ndarray, b: np.ndarray, reach: np.ndarray):
        """thirds.nearest_thirds on the device (kernels/grouping.cl): every pattern measured, so the answer
        is exact for every prediction (reach is NumPy's search window, not needed here)."""
        try:
            return self._nearest_thirds(points, pred, a, b)
        except BackendError:
            raise
        except Exception as exc:
            raise BackendError(f"OpenCL run failed on {self.device_name}: {exc}") from exc

    def _nearest_thirds(self, points, pred, a, b):
        cl = self._cl
        m, n = len(pred), len(points)
        best = np.full(m, np.inf, np.float32)
        idx = np.full(m, n, np.int32)
        if m and n:
            mf = cl.mem_flags
            m8 = -(-m // 8) * 8                               # 8 predictions a work-item (kernels/grouping.cl)
            cols = np.zeros((4, m8), np.float32)
            cols[0, :m], cols[1, :m] = pred[:, 0], pred[:, 1]
            ex = np.zeros((2, m8), np.int32)
            ex[0, :m], ex[1, :m] = a, b
            ins = [np.ascontiguousarray(points, np.float32), cols[0], cols[1], ex[0], ex[1]]
            d_pts, d_x, d_y, d_a, d_b = (cl.Buffer(self.ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=x) for x in ins)
            out_best = np.empty(m8, np.float32)
            out_idx = np.empty(m8, np.int32)
            d_best = cl.Buffer(self.ctx, mf.WRITE_ONLY, out_best.nbytes)
            d_idx = cl.Buffer(self.ctx, mf.WRITE_ONLY, out_idx.nbytes)
            loc = NEAREST_LOCAL[self.layout]
            # work-items past m8 / 8 return at once (kernels/grouping.cl)
            self._k_nearest(self.queue, self._global(m8 // 8, loc), (loc,), d_pts, np.int32(n), d_x, d_y, d_a, d_b,
                            np.int32(m8), d_best, d_idx)
            cl.enqueue_copy(self.queue, out_best, d_best)
            cl.enqueue_copy(self.queue, out_idx, d_idx, is_blocking=True)
            best, idx = out_best[:m], out_idx[:m]
        return best, idx.astype(np.int64)

    def _threshold_scan(self, grey, window, c, tol1, tolc, max_hits):
        cl = self._cl
        t0 = time.perf_counter()
        h, w = grey.shape
        b = self._buffers(h, w)
        q = self.queue
        mf = cl.map_flags
        dark = np.empty((h, w), np.uint8)
        if self.layout == "cpu":
            if self.zero_copy_input:
                # the caller's array is the device buffer for this call: no copy (PoCL: host memory is device
                # memory). Its lifetime ends with this call, after the last kernel has finished.
                d_grey = cl.Buffer(self.ctx, cl.mem_flags.READ_ONLY | cl.mem_flags.USE_HOST_PTR, hostbuf=grey)
                e_up = None
            else:
                d_grey = b.d_grey
                e_up = cl.enqueue_copy(q, d_grey, grey, is_blocking=False)
            if self.zero_copy_output:
                # the returned array is the kernels' output buffer: no copy
                d_dark = cl.Buffer(self.ctx, cl.mem_flags.READ_WRITE | cl.mem_flags.USE_HOST_PTR, hostbuf=dark)
            else:
                d_dark = b.d_dark
            ev = self._enqueue(b, d_grey, d_dark, h, w, window, c, tol1, tolc, max_hits)
            cnt, e_cnt = cl.enqueue_map_buffer(q, b.d_counter, mf.READ, 0, (1,), np.int32, wait_for=ev)
            t1 = time.perf_counter()
            e_cnt.wait()
            n = int(cnt[0])
            del cnt
            t2 = time.perf_counter()
            if n > b.capacity:                       # overflow: a larger hit buffer, scan again
                b = self._buffers(h, w, 2 * n)
                cl.enqueue_fill_buffer(q, b.d_counter, np.int32(0), 0, 4)
                ev += self._enqueue(b, d_grey, d_dark, h, w, window, c, tol1, tolc, max_hits, rows_and_threshold=False)
                cnt, e_cnt = cl.enqueue_map_buffer(q, b.d_counter, mf.READ, 0, (1,), np.int32, wait_for=ev)
                e_cnt.wait()
                n = int(cnt[0])
                del cnt
            # mapping makes the device's writes visible to the host (with USE_HOST_PTR: in `dark` itself)
            m_dark, e_d = cl.enqueue_map_buffer(q, d_dark, mf.READ, 0, (h, w), np.uint8)
            m_hits, e_h = cl.enqueue_map_buffer(q, b.d_hits, mf.READ, 0, (max(n, 1), 4), np.int32)
            e_h.wait()
            e_d.wait()
            if not self.zero_copy_output or m_dark.ctypes.data != dark.ctypes.data:
                np.copyto(dark, m_dark)
            rec = m_hits[:n].copy()
            del m_dark, m_hits                             # pyopencl unmaps when the arrays go
            e_rb = (e_d, e_h)
        else:
            np.copyto(b.h_grey, grey)
            d_grey = b.d_grey
            e_up = cl.enqueue_copy(q, d_grey, b.h_grey, is_blocking=False)
            d_dark = b.d_dark
            ev = self._enqueue(b, d_grey, d_dark, h, w, window, c, tol1, tolc, max_hits)
            e_d = cl.enqueue_copy(q, b.h_dark, b.d_dark, is_blocking=False)
            e_cnt = cl.enqueue_copy(q, b.h_counter, b.d_counter, is_blocking=False)
            t1 = time.perf_counter()
            e_cnt.wait()
            n = int(b.h_counter[0])
            t2 = time.perf_counter()
            if n > b.capacity:
                b = self._buffers(h, w, 2 * n)
                cl.enqueue_fill_buffer(q, b.d_counter, np.int32(0), 0, 4)
                ev += self._enqueue(b, d_grey, d_dark, h, w, window, c, tol1, tolc, max_hits, rows_and_threshold=False)
                cl.enqueue_copy(q, b.h_counter, b.d_counter, is_blocking=True)
                n = int(b.h_counter[0])
            e_h = cl.enqueue_copy(q, b.h_hits[:max(n, 1)], b.d_hits, is_blocking=False) if n else None
            e_d.wait()
            if e_h is not None:
                e_h.wait()
            np.copyto(dark, b.h_dark)
            rec = b.h_hits[:n].copy()
            e_rb = (e_d, e_h) if e_h is not None else (e_d,)
        t3 = time.perf_counter()
        row_hits, col_hits = split_hits(rec, h, w, max_hits)
        t4 = time.perf_counter()
        tm = {"total_ms": 1e3 * (t4 - t0), "enqueue_ms": 1e3 * (t1 - t0), "wait_ms": 1e3 * (t2 - t1),
              "readback_host_ms": 1e3 * (t3 - t2), "host_ms": 1e3 * (t4 - t3), "hits": n}
        if self.profile:
            def ms(e):
                return 1e-6 * (e.profile.end - e.profile.start)
            names = ["rows", "cols", "scan"] if len(ev) >= 3 else ["scan"]
            for name, e in zip(names + [f"rescan{k}" for k in range(len(ev))], ev):
                tm[f"k_{name}_ms"] = ms(e)
            tm["kernels_ms"] = sum(ms(e) for e in ev)
            tm["upload_ms"] = ms(e_up) if e_up is not None else 0.0
            tm["readback_ms"] = sum(ms(e) for e in e_rb)
            tm["device_span_ms"] = 1e-6 * (max(e.profile.end for e in e_rb) - (e_up or ev[0]).profile.start)
        self.last_timing = tm
        return dark, row_hits, col_hits


def split_hits(rec: np.ndarray, h: int, w: int, max_hits: int):
    """(n, 4) int32 records (line id, pos2, width, pol) in any order -> (row Hits, column Hits) sorted by
    (line, pos2), at most max_hits per line (the first along the line)."""
    if len(rec) == 0:
        return Hits.empty(), Hits.empty()
    key = rec[:, 0].astype(np.int64) * (2 * max(h, w) + 2) + rec[:, 1]
    rec = rec[np.argsort(key, kind="stable")]
    ids = rec[:, 0]
    if max_hits > 0:
        first = np.searchsorted(ids, ids, side="left")
        keep = (np.arange(len(ids)) - first) < max_hits
        if not keep.all():
            rec = rec[keep]
            ids = rec[:, 0]
    k = int(np.searchsorted(ids, h, side="left"))
    rows, cols = rec[:k], rec[k:]
    row_hits = Hits(np.ascontiguousarray(rows[:, 0]), np.ascontiguousarray(rows[:, 1]),
                    np.ascontiguousarray(rows[:, 2]), rows[:, 3].astype(np.uint8))
    col_hits = Hits(cols[:, 0] - np.int32(h), np.ascontiguousarray(cols[:, 1]), np.ascontiguousarray(cols[:, 2]),
                    cols[:, 3].astype(np.uint8))
    return row_hits, col_hits
