"""Where the OpenCL sources (threshold.cl, finder_scan.cl, grouping.cl) are found: the first folder holding all of

1. $QRREADER_KERNEL_DIR, when set (tests point it at a broken program; a relocated install),
2. the source tree's kernels/ (a checkout, the .venv's editable install, catkin's devel space),
3. <prefix>/share/qrreader/kernels of an install space (CMakeLists.txt installs kernels/ there; the library
   is then <prefix>/lib/python3/dist-packages/qrreader, and <prefix> is looked for 2-5 levels above it),
   and sys.prefix/share/qrreader/kernels.

None: BackendError listing every folder looked in. README's library section says the same.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from ..errors import BackendError

KERNEL_DIR_ENV = "QRREADER_KERNEL_DIR"
KERNEL_FILES = ("threshold.cl", "finder_scan.cl", "grouping.cl")


def kernel_dirs() -> list[Path]:
    """The folders looked in, in order."""
    pkg = Path(__file__).resolve().parents[1]          # .../qrreader
    candidates = []
    if os.environ.get(KERNEL_DIR_ENV):
        candidates.append(Path(os.environ[KERNEL_DIR_ENV]))
    candidates.append(pkg.parent.parent / "kernels")    # source tree: src/qrreader/..
    for up in range(2, 6):
        if len(pkg.parents) > up:
            candidates.append(pkg.parents[up] / "share" / "qrreader" / "kernels")
    candidates.append(Path(sys.prefix) / "share" / "qrreader" / "kernels")
    return candidates


def kernel_dir() -> Path:
    candidates = kernel_dirs()
    for c in candidates:
        if all((c / f).is_file() for f in KERNEL_FILES):
            return c
    raise BackendError("OpenCL kernel sources not found; looked in: " + ", ".join(str(c) for c in candidates)
                       + f" (set {KERNEL_DIR_ENV})")


def kernel_source() -> str:
    d = kernel_dir()
    return "\n".join((d / f).read_text() for f in KERNEL_FILES)
