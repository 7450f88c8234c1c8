"""The one way host code is compiled: Numba's `njit`, cached and releasing the GIL.

    from .jit import njit

    @njit
    def count_dark(dark):          # small, typed by its arrays (C-contiguous uint8 / int32 / float32)
        ...

`cache=True` keeps the machine code beside the module (`__pycache__`), or, where that folder cannot be written (a
system install), in Numba's per-user cache folder; `NUMBA_CACHE_DIR` overrides both. `nogil=True` lets the node's
workers run compiled stages at once. `NUMBA_DISABLE_JIT=1` runs the same functions as plain Python: each has a test
that compares both (conftest.compiled_and_interpreted, beside its module's tests; test_jit.py: a whole reading).
Without Numba installed the functions run as Python too, slowly, with one warning.
"""
from __future__ import annotations

import logging

log = logging.getLogger("qrreader")

try:
    import numba
except ImportError as exc:          # a machine without Numba still reads codes, at Python's speed
    numba = None
    _MISSING = exc
else:
    _MISSING = None

_warned = []


def njit(fn=None, **options):
    """numba.njit(cache=True, nogil=True, **options); the plain function where Numba is missing."""
    def wrap(f):
        if numba is None:
            if not _warned:
                _warned.append(True)
                log.warning("qrreader: Numba is not installed (%s); compiled stages run as Python, slowly "
                            "(pip install numba, or apt install python3-numba)", _MISSING)
            return f
        return numba.njit(cache=True, nogil=True, **options)(f)
    return wrap if fn is None else wrap(fn)


def compiled() -> bool:
    """Whether the njit functions run compiled (Numba present and NUMBA_DISABLE_JIT unset)."""
    if numba is None:
        return False
    from numba.core import config
    return not config.DISABLE_JIT
