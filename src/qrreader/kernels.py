"""Where the OpenCL sources (kernels/*.cl) are: source tree, catkin install space, or $QRREADER_KERNEL_DIR."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from .errors import BackendError

KERNEL_FILES = ("threshold.cl", "finder_scan.cl")


def kernel_dir() -> Path:
    here = Path(__file__).resolve().parent
    candidates = []
    if os.environ.get("QRREADER_KERNEL_DIR"):
        candidates.append(Path(os.environ["QRREADER_KERNEL_DIR"]))
    candidates.append(here.parent.parent / "kernels")                    # source tree: src/qrreader/..
    # install space: <prefix>/lib/python3/dist-packages/qrreader -> <prefix>/share/qrreader/kernels
    for up in range(2, 6):
        if len(here.parents) > up:
            candidates.append(here.parents[up] / "share" / "qrreader" / "kernels")
    candidates.append(Path(sys.prefix) / "share" / "qrreader" / "kernels")
    for c in candidates:
        if all((c / f).is_file() for f in KERNEL_FILES):
            return c
    raise BackendError("OpenCL kernel sources not found; looked in: " + ", ".join(str(c) for c in candidates)
                       + " (set QRREADER_KERNEL_DIR)")


def kernel_source() -> str:
    d = kernel_dir()
    return "\n".join((d / f).read_text() for f in KERNEL_FILES)
