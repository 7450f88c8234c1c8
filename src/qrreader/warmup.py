"""Warming the compiled stages before the first frame: Numba compiles (or loads from its cache) each function on
its first call, so a node's or a CLI's first frame would pay for all of them (README, "Start-up").

    >>> qrreader.warm_up(reader)     # seconds it took; the node and the CLI call it at start

It reads a version 2 code drawn from the grid below (no encoder needed), and the same code with errors, through
the reader's own backend, then runs the registration, the refit's and the sharpest-fourth-corner search once on it,
the bent grid's sampling, the border search, the finder chord, a large frame's contrast sample and the dense-scene nearest-pattern search (test_warmup.py: no frame
after it compiles anything).
"""
from __future__ import annotations

import time

import numpy as np

# "qrreader warm-up", version 2-M, mask 3 (segno), the 25 x 25 modules packed row by row
_SYMBOL = ("febd3fc152106e8a2bb75565dba722ec12a507faaafe01a000b774258a876a83b922810e0ed7fcbee8cedf655e507d6127c31e2bfb"
           "005145ffa1aa7056d1aba26f85d403ceea0ee5043c0cfe901780")
_TEXT = "qrreader warm-up"
_PPM, _QUIET = 4, 4


def symbol() -> np.ndarray:
    """The warm-up code's modules (25 x 25 bool, True dark)."""
    bits = np.unpackbits(np.frombuffer(bytes.fromhex(_SYMBOL), np.uint8))[:25 * 25]
    return bits.reshape(25, 25).astype(bool)


def picture(modules: np.ndarray) -> np.ndarray:
    """The modules drawn dark on light at _PPM px a module with a quiet zone of _QUIET modules, in a 200 x 200 frame."""
    g = np.pad(~modules, _QUIET, constant_values=True).astype(np.uint8) * 200 + 30
    img = np.kron(g, np.ones((_PPM, _PPM), np.uint8))
    out = np.full((200, 200), 230, np.uint8)
    out[:img.shape[0], :img.shape[1]] = img
    return out


def warm_up(reader=None) -> float:
    """Compile (or load) every compiled stage by reading the warm-up code; seconds spent. RuntimeError when the
    code does not read (a broken install: better at start than at the first frame)."""
    from . import sampling
    from .corners import line_means
    from .finders import chord_module
    from .image import _sample_counts
    from .qr import read_grid
    from .qr.layout import function_patterns
    from .reader import Reader
    from .rectify import best_dark, sample_grid
    t0 = time.perf_counter()
    reader = reader or Reader()
    m = symbol()
    # without the reader's deadline (a cold cache compiles for seconds inside this decode) and outside its stream
    saved = reader.options
    reader.options = saved.replace(deadline_ms=None, track=False)
    try:
        codes = reader.decode(picture(m))
    finally:
        reader.options = saved
    if [c.text for c in codes] != [_TEXT]:
        raise RuntimeError(f"qrreader could not read its warm-up code (got {[c.text for c in codes]})")
    damaged = m.copy()
    damaged[10:13, 14:18] ^= True                   # a few codewords for Reed-Solomon, and the erasure path
    erased = np.zeros_like(m)
    erased[20, 20:23] = True
    if read_grid(damaged, erased)[0] is None or read_grid(damaged.T, mirrored=True)[0] is None:
        raise RuntimeError("qrreader's grid decoder failed its warm-up")
    lo, hi = _QUIET * _PPM, (_QUIET + 25) * _PPM
    corners = np.array([[lo, lo], [hi, lo], [hi + 3, hi + 2], [lo, hi]], np.float64)
    grey = picture(m)
    sample_grid(grey, corners, 25, register=True)
    # the refit's: registered on a read symbol's modules, writable arrays (a signature of their own in Numba)
    sample_grid(grey, corners, 25, register=True, template=(np.ones_like(m), m.copy()), fourth_only=True)
    sampling.sharpest_fourth(grey, corners, 25, 1.5, 0.5)
    mask, fdark = function_patterns(25)
    c = lo + _PPM * (np.arange(25) + 0.5)
    best_dark(grey, np.stack(np.meshgrid(c, c), axis=-1).astype(np.float32), False, mask, fdark)    # the bent grid's
    line_means(grey, np.zeros((1, 2), np.int64), np.ones((1, 2), np.int64), 0)
    chord_module(grey, 50.0, 50.0, (1.0, 0.0), 0, 4.0)         # a triplet whose legs' runs disagree
    _sample_counts(grey, 4)                                    # a large frame's contrast check (the 200 px one is exact)
    # the dense-scene search (more than grouping.EXHAUSTIVE patterns), which the warm-up code does not reach, on the
    # reader's backend (OpenCL: its kernel built for its one work-group size before the first frame)
    pts = np.array([[10, 10], [60, 10], [10, 60]], np.float32)
    reader._nearest_thirds(pts, pts[:1] + 5, np.zeros(1, np.int64), np.ones(1, np.int64), np.ones(1) * 9)
    return time.perf_counter() - t0
