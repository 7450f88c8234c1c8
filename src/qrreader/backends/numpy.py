"""NumPy backend: stages 1-2 on the host, the reference the OpenCL kernels are tested against bit for bit."""
from __future__ import annotations

import time

from ..thirds import nearest_thirds
from ..scan import scan
from ..threshold import threshold


class NumpyBackend:
    """Stages 1-2 on the host: threshold.threshold (OpenCV box filter, float32 compare) and scan.scan
    (vectorized run-length scan), bit-identical to the kernels."""

    name = "numpy"
    device_name = None

    nearest_thirds = staticmethod(nearest_thirds)   # stage 4's search in dense scenes (kernels/grouping.cl)

    def __init__(self):
        self.last_timing: dict = {}

    def threshold_scan(self, grey, window, c, tol1, tolc, max_hits):
        t0 = time.perf_counter()
        dark = threshold(grey, window, c)
        t1 = time.perf_counter()
        rows, cols = scan(dark, tol1, tolc, max_hits)
        t2 = time.perf_counter()
        self.last_timing = {"total_ms": 1e3 * (t2 - t0), "threshold_ms": 1e3 * (t1 - t0), "scan_ms": 1e3 * (t2 - t1),
                            "hits": len(rows) + len(cols)}
        return dark, rows, cols
