"""Which threshold passes a frame gets after the first, and why: the reader's strategy as data.

The first pass thresholds the whole frame with the automatic (or given) window and C. What it leaves over
(a passes.PassOutcome: finder patterns that no code used) decides the rest: `plan_passes` asks each rule of RULES
in turn (its ReaderOptions switches, then its condition over one PlanContext) and returns the passes they make;
passes.runnable decides, as the frame is read, which of them still run. To add a heuristic, add a rule to RULES,
its switch to options.py and a test to test/unit/test_passes.py (docs/development.md, "Adding a pass"); the
reader runs whatever the plan says. docs/pipeline.md's pass table is made from RULES (`python
tools/pass_table.py --write`); the measurements behind each rule are in docs/tuning.md.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Callable, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from .passes import (FIRST_SHARE, ROI_MODULES, ROI_MODULES_UNLIKE, Pass, PassOutcome, check_odd, first_pass,
                     regions, suits)
from .threshold import MAX_WINDOW

_READ_SMALL_PIXELS = 250_000  # frames this small get the pass at twice the size after a code read, with
                              # nothing left over too (VGA not: its median 1.6x for no code, docs/tuning.md)
LIGHT_ON_DARK_BIAS = 2   # the light-on-dark pass's offset: -2C (-C reads 4 of 21 blurred 2 px codes, -2C 8: docs/tuning.md)
_TINYROI_MODULES = 120  # modules around them (a version 25 code from one of its finders)
TINY_MODULE = 2.5        # left-over finder modules (px) this small get the pass at twice the size around them
NARROW_WINDOW = 41       # the narrow-window pass's window (VGA's automatic one), at least,
_NARROW_RATIO = 0.45     # and this share of the automatic one (1080p's 91 -> 41; 4K's 181 -> 81: a 41 px window
                         # on 4K clutter cost ~230 ms of ZBar on texture crops, docs/tuning.md),
_NARROW_ABOVE = 1.5      # for frames whose automatic window is more than this many times as wide
LOCAL_CAP = 2            # local passes (Rule.local) a frame gets at most,
LOCAL_CAP_SMALL = 3      # a small frame (options.small_frame_pixels) this many
_SHARPEN_MAX_PIXELS = 4_000_000  # the sharpened pass for frames up to this size (12 Mpx photos' blur is wider than 1.5 px: docs/tuning.md)
SMALL_READ = 3.0         # a scaled-down first pass that read modules under this (its px) reads the whole frame again
                         # at full size: the scene's other codes may be smaller still (lots/, native size)


def narrow_window(window: int) -> int:
    """The narrow passes' window for a frame of this automatic window: _NARROW_RATIO of it, at least
    NARROW_WINDOW (41 px up to 1080p, 81 at 4K, 115 on 12 Mpx photos)."""
    return max(NARROW_WINDOW, check_odd(round(_NARROW_RATIO * window)))


class PlanContext:
    """What a plan is made from: the first pass's outcome, the codes it read, the frame, the options; and what
    the rules ask of them, worked out once."""

    def __init__(self, outcome: PassOutcome, read_modules: Sequence[float], shape, window: int, options,
                 first_scale: float = 1, read_inverted: bool = False, clip: Optional[int] = None):
        self.outcome, self.read_modules, self.shape, self.window = outcome, list(read_modules), shape, window
        self.options, self.first_scale, self.read_inverted, self.clip = options, first_scale, read_inverted, clip
        self.h, self.w = shape
        self.auto = options.window is None                # fitted windows only when the user gave none
        self.small = self.h * self.w <= options.small_frame_pixels
        self.spots = list(outcome.spots)
        self.like = any(s.finder_like for s in self.spots)
        # a frame that read codes, and nothing left over looks like a finder: texture, no pass for its left-overs
        texture = bool(self.read_modules) and not self.like
        self.left = outcome.left if options.extra_passes and not texture else 0
        self.fit_left = outcome.left if options.fitted_window and not texture else 0   # fast has it alone
        self.full = full_size(self)
        self.local_cap = LOCAL_CAP_SMALL if self.small else LOCAL_CAP
        self._roi = None

    def local_region(self):
        """The box(es) of the local passes: around the left-overs that look like finders when some do, else
        around all of them (fewer modules out); None for the whole frame."""
        if self._roi is None:
            like = [s for s in self.spots if s.finder_like]
            self._roi = (regions(like or self.spots, self.h, self.w, ROI_MODULES if self.like else ROI_MODULES_UNLIKE),)
        return self._roi[0]


class Rule(NamedTuple):
    """One planning rule: the pass it asks for, when."""
    name: str                 # the pass's reason (a rule with variants: their common start)
    switches: Tuple[str, ...]  # the ReaderOptions fields that must all be on
    make: Callable            # (PlanContext, the passes planned before it) -> Pass or None
    why: str                  # one sentence
    tuning: str               # its section of docs/tuning.md
    local: bool = False       # one of the local passes: at most ctx.local_cap of them, at scale 1 around the left-overs


def _fitted_to_left_overs(c: PlanContext, before) -> Optional[Pass]:
    want = c.outcome.want
    if not (c.fit_left and want is not None and c.auto and c.like):
        return None
    if c.full is not None and suits(want, c.full.window):
        return None   # the full-size pass after a scaled-down first one has about that window (bench.ab's 4K frame of 5 codes)
    f = 1 if want <= MAX_WINDOW else int(np.ceil(want / (0.8 * MAX_WINDOW)))
    return Pass(f, check_odd(want // f), c.options.C, FITTED_LEFT_OVERS)


def _fitted_to_codes_read(c: PlanContext, before) -> Optional[Pass]:
    if not (c.read_modules and c.small and c.auto) or any(p.reason == FITTED_LEFT_OVERS for p in before):
        return None
    fitc = check_odd(int(round(6 * float(np.median(c.read_modules)))))
    return None if suits(fitc, c.window) else Pass(1, fitc, c.options.C, "window fitted to codes read")


def _half_offset(c: PlanContext, before) -> Optional[Pass]:
    return Pass(1, c.window, c.options.C // 2, "half offset (faint codes)") if c.left and c.options.C >= 4 else None


def _twice_small_frame(c: PlanContext, before) -> Optional[Pass]:
    if not ((c.left or (c.read_modules and c.h * c.w <= _READ_SMALL_PIXELS)) and c.small and c.auto):
        return None
    return Pass(0.5, check_odd(2 * (c.outcome.fit or c.window)), c.options.C, "twice the size (small frame)")


def _quarter_offset(c: PlanContext, before) -> Optional[Pass]:
    if c.read_modules or c.outcome.left or c.options.C < 4:
        return None
    return Pass(1, c.window, c.options.C // 4, "quarter offset (nothing found)")


def _tiny_modules(c: PlanContext, before) -> Optional[Pass]:
    tiny = [s for s in c.spots if s.finder_like and s.module <= TINY_MODULE]
    if not (c.left and tiny and not c.small and c.auto):
        return None
    roi = regions(tiny, c.h, c.w, _TINYROI_MODULES)
    return Pass(0.5, check_odd(2 * (c.outcome.fit or c.window)), c.options.C, "twice the size (tiny modules)",
                region=roi and tuple((2 * x0, 2 * y0, 2 * x1, 2 * y1) for x0, y0, x1, y1 in roi))


def _scaled_down(c: PlanContext, before) -> Optional[Pass]:
    f = max(2, int(round(min(c.h, c.w) / 600.0)))
    window = check_odd(min(c.h, c.w) // f // 6)
    if not (c.auto and min(c.h, c.w) >= 800 and not c.small):
        return None
    if f == c.first_scale and first_pass(c.shape, c.options).window == window:
        return None   # the first pass was this very pass (after a first pass of this scale its window is wider: close/image009)
    return Pass(f, window, c.options.C, "scaled down (nothing read)", if_nothing_read=True)


def _narrow_window(c: PlanContext, before) -> Optional[Pass]:
    if not (c.auto and c.window > _NARROW_ABOVE * NARROW_WINDOW and c.first_scale == 1):
        return None
    return Pass(1, narrow_window(c.window), c.options.C // 2, "narrow window (nothing read)", if_nothing_read=True)


def _light_on_dark(c: PlanContext, before) -> Optional[Pass]:
    if c.options.C <= 0:
        return None
    if c.read_modules and not (c.read_inverted and c.spots):
        return None   # after codes read, only when one of them is light-on-dark and patterns are left
    if not c.read_modules and any(s.finder_like and s.pol == 0 for s in c.spots):
        return None   # nothing read but a normal finder-like pattern left: a normal code the passes fail on
    fw = c.options.auto_window(int(c.h // c.first_scale), int(c.w // c.first_scale))
    return Pass(c.first_scale, fw, -LIGHT_ON_DARK_BIAS * c.options.C, "light-on-dark offset", pol=1, follow=True)


def _lost_third(c: PlanContext, before) -> Optional[Pass]:
    if c.read_modules or c.options.C <= 0:
        return None
    for pol in (0, 1):
        like = [s for s in c.spots if s.finder_like and s.pol == pol]
        if len(like) >= 2:
            return Pass(1, c.window, -c.options.C, "negative offset (a lost third finder)",
                        region=regions(like, c.h, c.w, ROI_MODULES), pol=pol)
    return None


def _sharpened(c: PlanContext, before) -> Optional[Pass]:
    if c.first_scale != 1 or c.h * c.w > _SHARPEN_MAX_PIXELS:
        return None
    if not c.read_modules:
        return Pass(1, c.window, c.options.C, "sharpened (nothing read)", if_nothing_read=True, sharpen=True,
                    follow=True)
    like = [s for s in c.spots if s.finder_like]
    if not like or not c.options.extra_passes:
        return None
    return Pass(1, c.window, c.options.C, "sharpened (finder-like left-overs)",
                region=regions(like, c.h, c.w, ROI_MODULES), sharpen=True, follow=True)


def _bright_marks(c: PlanContext, before) -> Optional[Pass]:
    if c.clip is None or c.first_scale != 1:
        return None
    return Pass(1, narrow_window(c.window), c.options.C, "bright marks clipped", clip=c.clip)


def _full_size(c: PlanContext, before) -> Optional[Pass]:
    return c.full


def full_size(c: PlanContext) -> Optional[Pass]:
    """After a first pass scaled down (options.first_pass_pixels, fast): the frame at full size, for the codes
    whose modules were too small for it. The whole frame when it read nothing or read small codes
    (SMALL_READ); else around its left-overs that look like finders or are small, if any."""
    if c.first_scale == 1:
        return None
    window, C = c.window, c.options.C
    if not c.read_modules:
        return Pass(1, window, C, "full size (nothing read scaled down)", share=FIRST_SHARE)
    if min(c.read_modules) < SMALL_READ * c.first_scale:
        return Pass(1, window, C, "full size (small codes read scaled down)", share=FIRST_SHARE)
    like = [s for s in c.spots if s.finder_like or s.module <= 2 * c.first_scale]
    if not like:
        return None
    return Pass(1, window, C, "full size (left-overs)", region=regions(like, c.h, c.w, ROI_MODULES_UNLIKE))


FITTED_LEFT_OVERS = "window fitted to left-overs"

# The plan, in the order its passes run. Local rules are capped (LOCAL_CAP) and run around the left-overs.
RULES = (
    Rule("full size", (), _full_size,
         "after a first pass scaled down, the frame at full size first: every other pass assumes it",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy"),
    Rule(FITTED_LEFT_OVERS, ("fitted_window",), _fitted_to_left_overs,
         "finder-like left-overs whose module wants another window: a code's other finders lost to this one",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy", local=True),
    Rule("window fitted to codes read", ("extra_passes",), _fitted_to_codes_read,
         "a small frame's other codes are likely of the size of those read (nominal/image003)",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy", local=True),
    Rule("half offset (faint codes)", ("extra_passes",), _half_offset,
         "left-overs may be a faint code's finders, which half the offset C keeps dark",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy", local=True),
    Rule("twice the size (small frame)", ("extra_passes",), _twice_small_frame,
         "small modules hold 1:1:3:1:1 only roughly in whole pixels; at twice the size to half a pixel",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy", local=True),
    Rule("quarter offset (nothing found)", ("faint_when_empty",), _quarter_offset,
         "nothing at all found: a code of 10-20 grey levels sits at the offset (bench/hardcases.py contrast bins)",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy", local=True),
    Rule("twice the size (tiny modules)", ("extra_passes", "tiny_twice"), _tiny_modules,
         "a large frame's finder-like left-overs of modules up to 2.5 px, around them at twice the size (lots/ at 1080p)",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy"),
    Rule("scaled down (nothing read)", ("downscale_when_empty",), _scaled_down,
         "~600 px on the short side: modules too large for any window, blur and print texture shrink with it",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy"),
    Rule("narrow window (nothing read)", ("narrow_when_empty",), _narrow_window,
         "a large frame's window holds clutter that outweighs a faint code's few levels (hardcases contrast bins)",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy"),
    Rule("light-on-dark offset", ("light_on_dark",), _light_on_dark,
         "at +C the one-module dark ring of a small light-on-dark finder turns light; at -2C it stays",
         "light-on-dark-codes-issue-15"),
    Rule("negative offset (a lost third finder)", ("extra_passes", "lost_third"), _lost_third,
         "two finder-like patterns and nothing read: a code whose third finder the offset washed out (many/image002)",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy"),
    Rule("sharpened", ("sharpened_frame",), _sharpened,
         "blur rounds a finder's one-module rings away from 1:1:3:1:1 and its crop's edges away from ZBar's",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy"),
    Rule("bright marks clipped", ("bright_marks",), _bright_marks,
         "bright marks raise the window's mean round a code until its quiet zone turns dark (bright_spots/image015)",
         "passes-srcqrreaderpassespy-options-in-srcqrreaderoptionspy"),
)


def plan_passes(outcome: PassOutcome, read_modules: Sequence[float], shape, window: int, options,
                first_scale: float = 1, read_inverted: bool = False, clip: Optional[int] = None) -> List[Pass]:
    """The passes after the first, in order: RULES, each switched on and asked in turn. read_modules: module
    sizes (px) of the codes the first pass read; window: the automatic (or given) one at full resolution;
    first_scale: the first pass's; read_inverted: whether a code read is light-on-dark; clip:
    image.bright_marks' level of the frame (None: it has none)."""
    c = PlanContext(outcome, read_modules, shape, window, options, first_scale, read_inverted, clip)
    plan: List[Pass] = []
    local = 0
    for rule in RULES:
        if not all(getattr(options, name) for name in rule.switches):
            continue
        p = rule.make(c, plan)
        if p is None:
            continue
        if rule.local:
            if local == c.local_cap:
                continue
            local += 1
            p = replace(p, region=c.local_region() if p.scale == 1 else None)
        plan.append(p)
    return plan


TABLE_BEGIN = "<!-- pass table: generated from src/qrreader/plan.py (python tools/pass_table.py --write) -->"
TABLE_END = "<!-- end of the pass table -->"


def render_table() -> str:
    """RULES as docs/pipeline.md's table (test_passes.py fails while the two differ)."""
    from .options import EFFORTS, ReaderOptions

    rows = [TABLE_BEGIN, "", "| # | pass (`last_stats` reason) | switch (`ReaderOptions`) | on in | local | why |",
                    "|---|---|---|---|---|---|"]
    for k, r in enumerate(RULES, 1):
        on = [e for e in EFFORTS if all(getattr(ReaderOptions.preset(e), name) for name in r.switches)]
        switch = ", ".join(f"`{name}`" for name in r.switches) or "-"
        why = f"{r.why} ([tuning](tuning.md#{r.tuning}))"
        rows.append(f"| {k} | {r.name} | {switch} | {', '.join(on)} | {'yes' if r.local else '-'} | {why} |")
    return "\n".join(rows + ["", TABLE_END])


def replace_table(text: str) -> str:
    start, end = text.index(TABLE_BEGIN), text.index(TABLE_END) + len(TABLE_END)
    return text[:start] + render_table() + text[end:]
