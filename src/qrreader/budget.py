"""The ZBar budget of one frame: how many ZBar calls and crop pixels a pass and the frame may spend.

Texture makes triplets that are not codes, and ZBar on a noisy crop takes up to ~0.1 s, so the work is
bounded: each pass may spend its share of `zbar_budget` calls and `zbar_pixels` crop pixels (plus a
code's worth for every code read), the frame FRAME_SHARE times the first pass's share. A triplet whose
timing patterns counted a valid size is not texture: past the budget it may still spend EXEMPT_SHARE of
the budget's calls and EXEMPT_PIXELS pixels a frame (docs/tuning.md, "ZBar budget").
"""
from __future__ import annotations

import time

CALLS_PER_CODE = 6
PIXELS_PER_CODE = 500_000
FRAME_SHARE = 1.5
EXEMPT_SHARE = 0.5      # of the level's zbar_budget: thorough 30 calls, balanced 15, fast 6 (docs/tuning.md)
EXEMPT_PIXELS = 4_000_000


class ZBarBudget:
    """Counts a frame's ZBar work; `allow()` before each call says whether it may be made. With a deadline
    (time.perf_counter() seconds) no call starts past it, and one that runs past it is abandoned (zbar.ZBar)."""

    def __init__(self, calls: int, pixels: int, deadline: float | None = None, seconds: float | None = None):
        self.calls, self.pixels = calls, pixels      # the first pass's share (options.zbar_budget / zbar_pixels)
        self.deadline = deadline
        self.seconds = seconds                       # ZBar time a frame (options.zbar_ms; None: no bound)
        self.used_s = 0.0
        self.cut_short = False                       # a step was refused because of the deadline
        self.used_calls = self.used_px = 0           # the frame's, so far
        self.exempt_calls = self.exempt_px = 0
        self.exempt_max = round(EXEMPT_SHARE * calls)
        self._pass = (calls, pixels, 0, 0, 0)        # this pass: its caps, and the frame's counts at its start
        self.spent = False                           # this pass asked for a call past its budget

    def start_pass(self, share: float, codes: int) -> None:
        """A new pass with `share` of the budget; `codes`: the codes read so far in the frame."""
        self._pass = (share * self.calls, share * self.pixels, self.used_calls, self.used_px, codes)
        self.spent = False

    def allow(self, crop_px: int, exempt: bool, codes: int) -> bool:
        """Whether ZBar may read a crop of crop_px pixels now (and count it if so). exempt: the triplet's
        timing patterns counted a valid size; codes: the codes read so far in the frame."""
        if self.past_deadline():
            self.spent = True
            return False
        if self.seconds is not None and self.used_s >= self.seconds:
            self.spent = True          # a textured frame's crops take up to 0.35 s of ZBar each (docs/tuning.md)
            return False
        calls, px, calls0, px0, codes0 = self._pass
        new = codes - codes0
        over = (self.used_calls - calls0 >= calls + CALLS_PER_CODE * new
                or self.used_px - px0 + crop_px > px + PIXELS_PER_CODE * new
                or self.used_calls >= FRAME_SHARE * self.calls + CALLS_PER_CODE * codes
                or self.used_px + crop_px > FRAME_SHARE * self.pixels + PIXELS_PER_CODE * codes)
        if over:
            if not (exempt and self.exempt_calls < self.exempt_max and self.exempt_px + crop_px <= EXEMPT_PIXELS):
                self.spent = True
                return False
            self.exempt_calls += 1
            self.exempt_px += crop_px
        self.used_calls += 1
        self.used_px += crop_px
        return True

    def spend(self, seconds: float) -> None:
        """A ZBar call took this long (or was abandoned after it)."""
        self.used_s += seconds

    def past_deadline(self) -> bool:
        """Whether the deadline has passed (and so the frame is cut short): no new pass or candidate starts."""
        if self.deadline is not None and time.perf_counter() > self.deadline:
            self.cut_short = True
        return self.cut_short

    def remaining(self):
        """Seconds left before the deadline (None without one)."""
        return None if self.deadline is None else max(self.deadline - time.perf_counter(), 0.0)

    def remaining_zbar(self):
        """How long a ZBar call may run: to the deadline or to the end of the frame's ZBar time, whichever is
        sooner (None: no bound). One texture crop took 0.46 s of ZBar (falsepositives-2/01, docs/tuning.md)."""
        left = self.remaining()
        if self.seconds is not None:
            zb = max(self.seconds - self.used_s, 0.0)
            left = zb if left is None else min(left, zb)
        return left
