"""Stages 1-2 (threshold, finder line scan) and stage 4's nearest-pattern search behind one protocol, and the one place that picks a backend.

    >>> from qrreader.backends import open_backend
    >>> be = open_backend("auto")          # "auto" | "cpu" | "opencl" | "numpy"; device: see devices.select_device
    >>> dark, rows, cols = be.threshold_scan(grey, 33, 10, 5, 8, 64)
    >>> be.name, be.device_name, be.last_timing

Modules: cpu.py (CPUBackend, compiled: one fused pass on the calling thread), numpy.py (NumpyBackend, the
NumPy/OpenCV reference), opencl.py (OpenCLBackend), devices.py (pyopencl import, device listing and selection),
kernels.py (where the .cl sources are found).

The policy (README, "Failures and fallbacks"): "cpu" is the compiled CPU backend (NumPy, with one warning, where
Numba is missing); "numpy" is NumPy; "opencl" is OpenCL or BackendError, also when a device call fails later;
"auto" is OpenCL on a GPU (the device selector's, or the first GPU) when it opens and its program builds, else
the compiled CPU backend: on a CPU it reads a frame in less time than PoCL and on one core (docs/tuning.md,
"Backends on a CPU"); with an OpenCL device named (device= or $QRREADER_OPENCL_DEVICE) "auto" uses that device.
When an OpenCL call fails mid-run "auto" logs one warning and runs that call and every later one on the CPU
backend (AutoBackend).
"""
from __future__ import annotations

import logging
import os
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import BackendError
from ..scan import Hits
from .. import jit
from .cpu import CPUBackend
from .devices import DEVICE_ENV, list_devices
from .numpy import NumpyBackend
from .opencl import OpenCLBackend

log = logging.getLogger("qrreader")

BACKENDS = ("auto", "cpu", "opencl", "numpy")

__all__ = ["Backend", "BACKENDS", "AutoBackend", "CPUBackend", "NumpyBackend", "OpenCLBackend", "BackendError",
           "open_backend", "host_backend"]


def host_backend():
    """The backend that runs on the host: the compiled CPU backend, or NumPy where Numba is missing (or
    NUMBA_DISABLE_JIT=1: the compiled pass interpreted would take minutes a frame)."""
    return CPUBackend() if jit.compiled() else NumpyBackend()


@runtime_checkable
class Backend(Protocol):
    """What the reader needs of a backend; results are bit-identical across backends (test_scan.py)."""

    name: str                   # "cpu" | "numpy" | "opencl": the backend that runs the calls now
    device_name: str | None     # "platform: device" of OpenCL, None for NumPy
    last_timing: dict           # the last call's times in ms (total_ms, ...) and "hits"

    def threshold_scan(self, grey: np.ndarray, window: int, c: int, tol_module: int, tol_centre: int,
                       max_hits: int) -> tuple[np.ndarray, Hits, Hits]:
        """grey HxW uint8 -> (dark HxW uint8 0/1, row Hits, column Hits); BackendError when it cannot run."""
        ...

    def nearest_thirds(self, points: np.ndarray, pred: np.ndarray, a: np.ndarray, b: np.ndarray,
                       reach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stage 4 in dense scenes: thirds.nearest_thirds (its contract, the same answers on every backend)."""
        ...


class AutoBackend:
    """backend="auto" once OpenCL opened: OpenCL until a call raises BackendError, then one warning and
    the host backend (host_backend) for that call and all later ones (test_robustness.py's mid-run tests). name / device_name /
    last_timing are the active backend's; other attributes (set_profiling, layout, ...) are passed to it."""

    def __init__(self, active: Backend):
        self.active = active

    @property
    def name(self) -> str:
        return self.active.name

    @property
    def device_name(self):
        return self.active.device_name

    @property
    def last_timing(self) -> dict:
        return self.active.last_timing

    def threshold_scan(self, grey, window, c, tol_module, tol_centre, max_hits):
        args = (grey, window, c, tol_module, tol_centre, max_hits)
        try:
            return self.active.threshold_scan(*args)
        except BackendError as exc:
            self._fall_back(exc)
            return self.active.threshold_scan(*args)

    def nearest_thirds(self, points, pred, a, b, reach):
        try:
            return self.active.nearest_thirds(points, pred, a, b, reach)
        except BackendError as exc:
            self._fall_back(exc)
            return self.active.nearest_thirds(points, pred, a, b, reach)

    def _fall_back(self, exc):
        if isinstance(self.active, (CPUBackend, NumpyBackend)):
            raise exc
        self.active = host_backend()
        log.warning("qrreader: OpenCL failed during a frame (%s); falling back to the %s backend", exc,
                    self.active.name)

    def __getattr__(self, attr):
        if attr == "active":            # not set yet (copy, pickle): no recursion
            raise AttributeError(attr)
        return getattr(self.active, attr)


def open_backend(requested: str = "auto", device: str | None = None) -> Backend:
    """The backend for Reader(backend=requested, device=device), by the policy in this module's docstring.
    device: OpenCL device selector (devices.select_device; ignored by "cpu" and "numpy")."""
    if requested not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {requested!r}")
    if requested == "numpy":
        return NumpyBackend()
    if requested == "cpu":
        if not jit.compiled():
            log.warning("qrreader: the cpu backend needs Numba (pip install numba, or apt install python3-numba); "
                        "using the NumPy backend")
        return host_backend()
    named = device or os.environ.get(DEVICE_ENV)
    if requested == "auto" and not named and jit.compiled() and not _has_gpu():
        return CPUBackend()            # no GPU: the compiled pass beats PoCL, on one core
    try:
        ocl = OpenCLBackend(device)
    except BackendError as exc:
        if requested == "opencl":
            raise
        host = host_backend()
        log.warning("qrreader: OpenCL unavailable (%s); using the %s backend", exc, host.name)
        return host
    return ocl if requested == "opencl" else AutoBackend(ocl)


def _has_gpu() -> bool:
    """Whether an OpenCL GPU device is listed (without building anything)."""
    try:
        return any("GPU" in kind for _, _, kind, _ in list_devices())
    except BackendError:
        return False
