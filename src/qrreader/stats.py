"""Telemetry of one frame: what the reader did and why, for people and diagnostics, never for decisions.

`Reader.last_stats` is a FrameStats after every decode(): the passes run with the rule that planned each,
the time per stage, ZBar's work, and how many candidates were rejected for which reason.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field


@dataclass
class PassStats:
    """One threshold pass: why it ran, at what scale and threshold, over how many pixels, what it read."""
    reason: str                 # the planning rule that asked for it (plan.RULES), "first" for the first
    scale: float                # 1 full resolution, 2 half, 0.5 twice the size
    window: int                 # threshold window, px of the pass's image
    C: int                      # threshold offset
    pixels: int = 0             # pixels thresholded (a region pass covers only its boxes)
    boxes: int = 0              # regions (0: the whole frame)
    ms: float = 0.0
    codes: int = 0              # codes this pass added
    zbar_calls: int = 0


@dataclass
class FrameStats:
    """What decode() did on the last frame (telemetry only: nothing reads it back)."""
    passes: list = field(default_factory=list)          # PassStats, in the order run
    threshold_scan_ms: float = 0.0                      # summed over the passes
    finders_ms: float = 0.0
    corners_decode_ms: float = 0.0
    total_ms: float = 0.0
    finder_patterns: int = 0                            # of the first pass
    triplets: int = 0                                   # of the first pass
    candidates: int = 0                                 # located quads tried (Reader.last_candidates)
    failures: int = 0                                   # triplets that did not decode
    zbar_calls: int = 0
    zbar_px: int = 0
    exempt_calls: int = 0                               # ZBar calls past the budget (timing-counted)
    codes: int = 0
    tracked: int = 0                                    # codes read again at the previous frame's corners (track)
    budget_spent: bool = False                          # a pass stopped because its ZBar budget ran out
    cut_short: bool = False                             # the deadline stopped a pass or ZBar call
    rejected: Counter = field(default_factory=Counter)  # reason -> candidates rejected for it

    def summary(self) -> str:
        """One line: passes with their reasons, ZBar work, codes, and whether the deadline cut it short."""
        ps = ", ".join(f"{p.reason}(x{p.scale:g}, w{p.window}, C{p.C}: {p.codes} codes, {p.ms:.1f} ms)"
                       for p in self.passes)
        cut = "; cut short by the deadline" if self.cut_short else ""
        tracked = f" ({self.tracked} tracked)" if self.tracked else ""
        return (f"{len(self.passes)} passes [{ps}]; ZBar {self.zbar_calls} calls, {self.zbar_px / 1e6:.2f} Mpx; "
                f"{self.codes} codes{tracked} in {self.total_ms:.1f} ms{cut}")
