"""ReaderOptions: every knob of the reader a user may turn, one sentence and a default each.

    Reader()                                  # the defaults below ("thorough")
    Reader(backend="numpy", C=7)              # overrides
    Reader(effort="fast", deadline_ms=30)     # an effort level (EFFORTS), and overrides on top
    Reader(ReaderOptions(window=41), C=7)     # an options object, and overrides on top

Constants that are not meant to be turned stay private in the module that uses them; the measurements
behind the defaults are in docs/tuning.md.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import scan as _scan
from .backends import BACKENDS
from .threshold import MAX_WINDOW, auto_window, check_window


DECODERS = ("grid", "zbar")

# What each effort level changes from the defaults (= "thorough", today's reader): how much work a frame gets.
# A time bound is deadline_ms, apart (the node sets one). Measured: README, "How fast it reads"; bench/front.py.
EFFORTS = {
    "thorough": {},
    "balanced": {"lost_finders": False, "faint_when_empty": False, "narrow_when_empty": False,
                 "light_on_dark": False, "lost_third": False, "sharpened_guess": False, "bent_grid": False,
                 "sharpened_frame": False, "bright_marks": False, "small_frame_pixels": 250_000, "zbar_budget": 30,
                 "zbar_pixels": 2_000_000, "max_failures": 6},
    "fast": {"extra_passes": False, "lost_finders": False, "faint_when_empty": False, "narrow_when_empty": False,
             "light_on_dark": False, "lost_third": False, "sharpened_guess": False, "bent_grid": False,
             "sharpened_frame": False, "bright_marks": False, "max_failures": 4, "zbar_budget": 12,
             "largest_auto_window": 61, "first_pass_pixels": 1_000_000},
}


@dataclass(frozen=True)
class ReaderOptions:
    effort: str = "thorough"              # the preset these options started from (EFFORTS; ReaderOptions.preset)
    # --- where the per-pixel work runs
    backend: str = "auto"                 # "auto" (OpenCL GPU, else OpenCL CPU, else NumPy), "opencl", "numpy"
    device: Optional[str] = None          # OpenCL device: "gpu", "cpu", "P:D" or part of its name; None: $QRREADER_OPENCL_DEVICE
    # --- threshold and finder scan
    window: Optional[int] = None          # threshold window, odd px 3..255; None: 1/12 of the shorter side (33 at least), and fitted passes
    largest_auto_window: int = 255        # the automatic window at most this (px; fast: 61, docs/tuning.md)
    C: int = 10                           # threshold offset: a pixel is dark below its window mean - C (grey levels)
    tol_module: int = _scan.DEFAULT_TOL_MODULE   # outer runs within 1 -+ tol/10 modules
    tol_centre: int = _scan.DEFAULT_TOL_CENTRE   # centre run within 3 -+ tol/10 modules
    max_hits_per_line: int = _scan.DEFAULT_MAX_HITS  # finder hits kept per row or column
    first_pass_pixels: int = 0            # the first pass on the frame scaled down by a whole factor to at most this many px (0: full size)
    # --- candidates
    max_candidates: int = 300             # finder triplets considered per pass, best first
    max_failures: int = 10                # a pass stops after this many triplets that did not read (+2 per code read)
    # --- passes after the first (plan.plan_passes)
    extra_passes: bool = True             # more passes when finder patterns are left over that no code used
    fitted_window: bool = True            # the pass at the window that finder-like left-overs want, around them (on its own: fast has it, not extra_passes)
    small_frame_pixels: int = 320_000     # frames up to this size (VGA) are small: a pass at twice the size, 3 extra passes
    downscale_when_empty: bool = True     # a frame of 800 px or more on the short side with no code: a pass scaled to ~600 px
    tiny_twice: bool = True               # a large frame's finder-like left-overs of modules up to 2.5 px: around them at twice the size
    narrow_when_empty: bool = True        # a frame with an automatic window over 61 px and no code read: again with 41 px at C / 2
    faint_when_empty: bool = True         # a frame whose first pass read nothing and left nothing to retry: again at a quarter of the offset C
    light_on_dark: bool = True            # a frame that read nothing (or a light-on-dark code) again at offset -2C, for light-on-dark finders
    sharpened_guess: bool = True          # a located code that no rendering read: its crop unsharp-masked once more (blur)
    sharpened_frame: bool = True          # last, the frame unsharp-masked where nothing was read or finders are left (blur)
    bright_marks: bool = True             # a frame with bright marks (image.bright_marks): again with them clipped
    deblurred_grid: bool = True           # a grid's modules also decided with the blur's neighbour share taken out (rectify.best_dark)
    bent_grid: bool = True                # a located code that no rendering read: its grid sampled bent to its patterns (curved)
    lost_third: bool = True               # a frame that read nothing but left finder-like pairs: around them at offset -C, for a third finder
    lost_finders: bool = True             # read two left-over finders as a code whose third finder was lost
    lost_finder_hypotheses: int = 120     # of those, at most this many hypotheses a pass (docs/tuning.md, "Lost finders")
    # --- decoding
    decoder: str = "grid"                 # "grid": module grids by the grid decoder (qr/), crops by ZBar; "zbar": all by ZBar (the thesis)
    # --- time
    deadline_ms: Optional[float] = None   # per frame: no new pass, candidate or ZBar call starts past it; None: none
    track: bool = False                   # a stream: the previous frame's codes read first at their corners (tracking.py)
    # --- ZBar budget (budget.py)
    zbar_budget: int = 60                 # ZBar calls per pass (+6 per code read; extra passes half, the frame 1.5x)
    zbar_pixels: int = 4_000_000          # crop pixels per pass, shared out like the calls
    zbar_ms: Optional[float] = 250.0      # ZBar time a frame: no call starts after this much (texture); None: no bound

    @classmethod
    def preset(cls, effort: str, **overrides) -> "ReaderOptions":
        """The options of an effort level ("fast", "balanced", "thorough"), with overrides on top."""
        if effort not in EFFORTS:
            raise ValueError(f"effort must be one of {', '.join(EFFORTS)}, got {effort!r}")
        return cls(effort=effort, **EFFORTS[effort]).replace(**overrides)

    def __post_init__(self):
        if self.effort not in EFFORTS:
            raise ValueError(f"effort must be one of {', '.join(EFFORTS)}, got {self.effort!r}")
        if self.zbar_ms is not None and not self.zbar_ms > 0:
            raise ValueError(f"zbar_ms must be > 0 (or None for no bound), got {self.zbar_ms!r}")
        if self.deadline_ms is not None and not self.deadline_ms > 0:
            raise ValueError(f"deadline_ms must be > 0 (or None for none), got {self.deadline_ms!r}")
        if self.decoder not in DECODERS:
            raise ValueError(f"decoder must be one of {', '.join(DECODERS)}, got {self.decoder!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.window is not None:
            object.__setattr__(self, "window", check_window(self.window))
        if not 15 <= int(self.largest_auto_window) <= MAX_WINDOW:
            raise ValueError(f"largest_auto_window must be in 15..{MAX_WINDOW}, got {self.largest_auto_window!r}")
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.type in ("bool", bool) and not isinstance(v, (bool, np.bool_)):
                if not (isinstance(v, int) and v in (0, 1)):
                    raise ValueError(f"{f.name} must be True or False, got {v!r}")   # "False" would read as true
                object.__setattr__(self, f.name, bool(v))
        for name in ("C", "tol_module", "tol_centre", "max_hits_per_line", "max_candidates", "max_failures",
                     "small_frame_pixels", "first_pass_pixels", "zbar_budget", "zbar_pixels", "largest_auto_window",
                     "lost_finder_hypotheses"):
            object.__setattr__(self, name, int(getattr(self, name)))

    def auto_window(self, height: int, width: int) -> int:
        """The threshold window of a frame of this size: the given one, else threshold.auto_window's."""
        return self.window or auto_window(height, width, largest=self.largest_auto_window)

    def replace(self, **overrides) -> "ReaderOptions":
        """A copy with some options changed (unknown names raise TypeError, naming them)."""
        unknown = set(overrides) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise TypeError(f"unknown reader option(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **overrides)
