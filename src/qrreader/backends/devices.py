"""OpenCL devices: pyopencl imported on first use (it is optional), every device listed, one selected."""
from __future__ import annotations

import os

from ..errors import BackendError

DEVICE_ENV = "QRREADER_OPENCL_DEVICE"
INSTALL_HINT = ("install pyopencl with a CPU device: apt-get install python3-pyopencl pocl-opencl-icd, "
                "or pip install 'pyopencl[pocl]'; or a GPU driver's OpenCL ICD")


def cl():
    """The pyopencl module, or BackendError naming the packages that provide it."""
    try:
        import pyopencl  # noqa: WPS433 (optional dependency)
    except Exception as exc:  # ImportError, or a broken ICD loader
        raise BackendError(f"pyopencl is not importable ({exc}); {INSTALL_HINT}") from exc
    return pyopencl


def list_devices():
    """[(platform name, device name, device type str, cl.Device)] of every OpenCL device, or []."""
    pcl = cl()
    try:
        platforms = pcl.get_platforms()
    except Exception:  # PLATFORM_NOT_FOUND_KHR when no ICD is installed
        return []
    out = []
    for p in platforms:
        try:
            devs = p.get_devices()
        except Exception:
            continue
        for d in devs:
            out.append((p.name.strip(), d.name.strip(), pcl.device_type.to_string(d.type), d))
    return out


def select_device(selector: str | None = None):
    """Pick a device: selector (or $QRREADER_OPENCL_DEVICE) is 'gpu', 'cpu', 'P:D' indices, or a
    case-insensitive substring of 'platform: device'; default: the first GPU, else the first device."""
    selector = selector or os.environ.get(DEVICE_ENV) or None
    devs = list_devices()
    if not devs:
        raise BackendError(f"no OpenCL platform found ({INSTALL_HINT})")
    names = [f"{p}: {n} [{t}]" for p, n, t, _ in devs]
    if selector is None:
        gpus = [d for d in devs if "GPU" in d[2]]
        return (gpus or devs)[0][3]
    s = selector.strip().lower()
    if s in ("gpu", "cpu", "accelerator"):
        hit = [d for d in devs if s.upper() in d[2].upper()]
    elif ":" in s and all(part.isdigit() for part in s.split(":", 1)):
        pi, di = (int(v) for v in s.split(":", 1))
        try:
            hit = [(None, None, None, cl().get_platforms()[pi].get_devices()[di])]
        except IndexError:
            hit = []
    else:
        hit = [d for d, name in zip(devs, names) if s in name.lower()]
    if not hit:
        raise BackendError(f"no OpenCL device matches {selector!r}; devices: " + "; ".join(names))
    return hit[0][3]
