"""Which threshold passes a frame gets after the first, and why: the reader's strategy as data.

The first pass thresholds the whole frame with the automatic (or given) window and C. What it leaves over
(a PassOutcome: finder patterns that no code used) decides the rest: `plan_passes` returns them as Pass
records, each made by one named rule below. To add a heuristic, add a rule here and a test in
test/unit/test_passes.py; the reader runs whatever the plan says. The measurements behind each rule are in
docs/tuning.md.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, NamedTuple, Optional, Tuple

import numpy as np

from .threshold import MAX_WINDOW

FIRST_SHARE = 1.0        # of the ZBar budget: the first pass may spend all of it,
EXTRA_SHARE = 0.5        # each extra pass half (false triplets of one pass must not starve the next)
_ROI_MODULES = 60        # extra passes look this many modules around each left-over pattern,
_ROI_MODULES_UNLIKE = 30  # this many when none looks like a finder,
_ROI_MIN = 96            # at least this many px,
_ROI_MIN_SIDE = 128      # with box sides powers of two from this (few buffer sizes),
ROI_MAX_FRACTION = 0.75  # and the whole frame when the boxes would cover more than this of it
_READ_SMALL_PIXELS = 250_000  # frames this small get the pass at twice the size after a code read, with
                              # nothing left over too (VGA not: its median 1.6x for no code, docs/tuning.md)
LIGHT_ON_DARK_BIAS = 2   # the light-on-dark pass's offset: -2C (-C reads 4 of 21 blurred 2 px codes, -2C 8: docs/tuning.md)
_TINY_ROI_MODULES = 120  # modules around them (a version 25 code from one of its finders)
TINY_MODULE = 2.5        # left-over finder modules (px) this small get the pass at twice the size around them
NARROW_WINDOW = 41       # the narrow-window pass's window (VGA's automatic one), at least,
_NARROW_RATIO = 0.45     # and this share of the automatic one (1080p's 91 -> 41; 4K's 181 -> 81: a 41 px window
                         # on 4K clutter cost ~230 ms of ZBar on texture crops, docs/tuning.md),
_NARROW_ABOVE = 1.5      # for frames whose automatic window is more than this many times as wide
MAX_LEFT_OVER = 40       # more left-over patterns than this are texture: no more passes, no lost-finder pairs
SHARPEN_SIGMA = 1.5      # the sharpened pass's unsharp mask, px (bench/hardcases.py blur bins, docs/tuning.md),
_SHARPEN_MAX_PIXELS = 4_000_000  # for frames up to this size (12 Mpx photos' blur is wider than 1.5 px: docs/tuning.md)
SMALL_READ = 3.0         # a scaled-down first pass that read modules under this (its px) reads the whole frame again
                         # at full size: the scene's other codes may be smaller still (lots/, native size)


class Spot(NamedTuple):
    """A left-over finder pattern, in frame pixels."""
    x: float
    y: float
    module: float
    finder_like: bool     # probes.finder_like (asked in the first pass only)
    pol: int = 0          # 0 normal, 1 light-on-dark


@dataclass
class PassOutcome:
    """What a pass leaves for the next ones: its left-over finder patterns (none when over MAX_LEFT_OVER: texture)."""
    left: int = 0                     # how many
    want: Optional[int] = None        # a window (frame px) that suits them, when this pass's does not
    spots: Tuple[Spot, ...] = ()
    fit: Optional[int] = None         # the window that suits them in any case


@dataclass(frozen=True)
class Pass:
    """One threshold pass: the frame scaled down by `scale` (0.5: up to twice the size), thresholded with
    `window` (px of the scaled image) and offset C, within `region` boxes (None: the whole frame)."""
    scale: float
    window: int
    C: int
    reason: str
    share: float = EXTRA_SHARE        # of the ZBar budget
    region: Optional[tuple] = None    # disjoint (x0, y0, x1, y1) boxes
    if_nothing_read: bool = False     # skipped when an earlier pass has read a code
    pol: Optional[int] = None         # only the finder patterns of this polarity (None: both)
    sharpen: bool = False             # the frame unsharp-masked (SHARPEN_SIGMA) for this pass, scan and crops
    follow: bool = False              # its own finder-like left-overs get a pass at their window after it (fitted_again)
    clip: Optional[int] = None        # the frame's grey levels above this clipped to it for this pass, scan and crops


def first_pass(shape, options) -> Pass:
    """The whole frame, scaled down by a whole factor to at most options.first_pass_pixels (0: not)."""
    h, w = shape
    f = 1
    if options.first_pass_pixels:
        f = max(1, int(np.ceil(np.sqrt(h * w / options.first_pass_pixels))))
    window = options.auto_window(h // f, w // f)
    return Pass(f, window, options.C, "first" if f == 1 else f"first, {f}x smaller", share=FIRST_SHARE)


def narrow_window(window: int) -> int:
    """The narrow passes' window for a frame of this automatic window: _NARROW_RATIO of it, at least
    NARROW_WINDOW (41 px up to 1080p, 81 at 4K, 115 on 12 Mpx photos)."""
    return max(NARROW_WINDOW, check_odd(round(_NARROW_RATIO * window)))


def plan_passes(outcome: PassOutcome, read_modules: List[float], shape, window: int, options,
                first_scale: float = 1, read_inverted: bool = False, clip: Optional[int] = None) -> List[Pass]:
    """The passes after the first. read_modules: module sizes (px) of the codes the first pass read;
    window: the automatic (or given) one at full resolution; options: the ReaderOptions; first_scale: the
    first pass's (a scaled-down pass of the same scale is not run again); read_inverted: whether one of
    the codes read is light-on-dark; clip: image.bright_marks' level of the frame (None: it has none)."""
    h, w = shape
    auto = options.window is None               # fitted windows only when the user gave none
    small = h * w <= options.small_frame_pixels
    spots = list(outcome.spots)
    like = any(s.finder_like for s in spots)
    left = outcome.left if options.extra_passes else 0
    fit_left = outcome.left if options.fitted_window else 0     # its own switch: fast has it without the others
    if read_modules and not like:
        left = fit_left = 0   # a frame that read codes, and nothing left over looks like a finder: texture
    plan = []
    full = full_size(read_modules, outcome, shape, window, options, first_scale)
    if fit_left and outcome.want is not None and auto and like and not (
            full is not None and 0.6 * full.window <= outcome.want <= 1.6 * full.window):
        # left-overs whose module wants another window (a code's other finders lost to this one); not when
        # the full-size pass after a scaled-down first one has about that window (bench.ab's 4K frame of 5 codes)
        f = 1 if outcome.want <= MAX_WINDOW else int(np.ceil(outcome.want / (0.8 * MAX_WINDOW)))
        plan.append(Pass(f, check_odd(outcome.want // f), options.C, "window fitted to left-overs"))
    if read_modules and small and auto and not plan and options.extra_passes:
        # a small frame's other codes are likely of the size of those read (nominal/image003)
        fitc = check_odd(int(round(6 * float(np.median(read_modules)))))
        if not 0.6 * window <= fitc <= 1.6 * window:
            plan.append(Pass(1, fitc, options.C, "window fitted to codes read"))
    if left and options.C >= 4:
        plan.append(Pass(1, window, options.C // 2, "half offset (faint codes)"))
    if (left or (read_modules and h * w <= _READ_SMALL_PIXELS)) and small and auto and options.extra_passes:
        # small modules hold 1:1:3:1:1 only roughly in whole pixels; at twice the size to half a pixel
        plan.append(Pass(0.5, check_odd(2 * (outcome.fit or window)), options.C, "twice the size (small frame)"))
    if not read_modules and not outcome.left and options.C >= 4 and options.faint_when_empty:
        # nothing at all found: a code of 10-20 grey levels sits at the offset (bench/hardcases.py contrast bins)
        plan.append(Pass(1, window, options.C // 4, "quarter offset (nothing found)"))
    plan = plan[:3 if small else 2]
    if plan:
        # around the left-overs only when they are few; around those that look like finders when some do
        roi = regions([s for s in spots if s.finder_like] or spots, h, w,
                      _ROI_MODULES if like else _ROI_MODULES_UNLIKE)
        plan = [Pass(p.scale, p.window, p.C, p.reason, region=roi if p.scale == 1 else None) for p in plan]
    if full is not None:
        plan.insert(0, full)     # before any other: it is the full-size first pass the others assume
    tiny = [s for s in spots if s.finder_like and s.module <= TINY_MODULE]
    if left and tiny and not small and auto and options.extra_passes and options.tiny_twice:
        # small frames get this pass whole; in a large one, around finder-like left-overs of tiny modules
        # (bench/hardcases.py module 2 px bins at 1280x960; docs/tuning.md)
        roi = regions(tiny, h, w, _TINY_ROI_MODULES)
        plan.append(Pass(0.5, check_odd(2 * (outcome.fit or window)), options.C, "twice the size (tiny modules)",
                         region=roi and tuple((2 * x0, 2 * y0, 2 * x1, 2 * y1) for x0, y0, x1, y1 in roi)))
    f = max(2, int(round(min(h, w) / 600.0)))
    if auto and min(h, w) >= 800 and not small and options.downscale_when_empty and \
            (f != first_scale or first_pass(shape, options).window != check_odd(min(h, w) // f // 6)):
        # ~600 px on the short side: modules too large for any window, blur and print texture shrink with it
        # (after a first pass of this scale too: its window is half as wide, close/image009)
        plan.append(Pass(f, check_odd(min(h, w) // f // 6), options.C, "scaled down (nothing read)",
                         if_nothing_read=True))
    if auto and options.narrow_when_empty and window > _NARROW_ABOVE * NARROW_WINDOW and first_scale == 1:
        # a large frame's window holds clutter that outweighs a faint code's few levels (bench/hardcases.py
        # contrast bins at 1920x1080; docs/tuning.md)
        plan.append(Pass(1, narrow_window(window), options.C // 2, "narrow window (nothing read)",
                         if_nothing_read=True))
    lod = light_on_dark(read_modules, read_inverted, outcome, shape, options, first_scale)
    if lod is not None:
        plan.append(lod)
    third = lost_third(read_modules, outcome, shape, window, options)
    if third is not None:
        plan.append(third)
    sharp = sharpened(read_modules, outcome, shape, window, options, first_scale)
    if sharp is not None:
        plan.append(sharp)
    if clip is not None and options.bright_marks and first_scale == 1:
        # the frame with its bright marks clipped, then stretched (image.bright_marks); last: it reads rarely,
        # and its ZBar calls starved the sharpened pass of a curved code (hard cases combo/arc40_length4_006)
        # at the narrow pass's window: around the marks a dim code's own neighbourhood, not the lit frame's,
        # sets its threshold (bright_spots/image015, bench/hardcases.py marks bins at 1920x1080)
        plan.append(Pass(1, narrow_window(window), options.C, "bright marks clipped", clip=clip))
    return plan


def full_size(read_modules, outcome: PassOutcome, shape, window: int, options,
              first_scale: float = 1) -> Optional[Pass]:
    """After a first pass scaled down (options.first_pass_pixels, fast): the frame at full size, for the codes
    whose modules were too small for it. The whole frame when it read nothing or read small codes
    (SMALL_READ); else around its left-overs that look like finders or are small, if any."""
    if first_scale == 1:
        return None
    if not read_modules:
        return Pass(1, window, options.C, "full size (nothing read scaled down)", share=FIRST_SHARE)
    if min(read_modules) < SMALL_READ * first_scale:
        return Pass(1, window, options.C, "full size (small codes read scaled down)", share=FIRST_SHARE)
    like = [s for s in outcome.spots if s.finder_like or s.module <= 2 * first_scale]
    if not like:
        return None
    return Pass(1, window, options.C, "full size (left-overs)", region=regions(like, *shape, _ROI_MODULES_UNLIKE))


def sharpened(read_modules, outcome: PassOutcome, shape, window: int, options,
              first_scale: float = 1) -> Optional[Pass]:
    """The frame unsharp-masked, last: blur rounds a finder's one-module rings away from 1:1:3:1:1 and its
    crop's edges away from ZBar's (bench/hardcases.py blur, motion and 1.5 px module bins; docs/tuning.md).
    The whole frame when the passes before read nothing; after a code, around the finder-like left-overs only.
    Frames up to _SHARPEN_MAX_PIXELS."""
    if not options.sharpened_frame or first_scale != 1 or shape[0] * shape[1] > _SHARPEN_MAX_PIXELS:
        return None
    if not read_modules:
        return Pass(1, window, options.C, "sharpened (nothing read)", if_nothing_read=True, sharpen=True, follow=True)
    like = [s for s in outcome.spots if s.finder_like]
    if not like or not options.extra_passes:
        return None
    return Pass(1, window, options.C, "sharpened (finder-like left-overs)", region=regions(like, *shape, _ROI_MODULES),
                sharpen=True, follow=True)


def fitted_again(p: Pass, outcome: Optional[PassOutcome], shape, options) -> Optional[Pass]:
    """After a pass that asks for it (p.follow: the sharpened and light-on-dark passes), around its finder-like
    left-overs again at the window that suits them, with its offset, polarity and sharpening: their finders
    show at the automatic window, their small modules read at a narrower one (blur σ 1.7 and 2 px light-on-dark
    codes on dark cards: docs/tuning.md)."""
    like = [s for s in outcome.spots if s.finder_like] if outcome is not None else []
    if not p.follow or not like or outcome.want is None or options.window is not None or outcome.want > MAX_WINDOW:
        return None
    what = "sharpened" if p.sharpen else "light-on-dark" if p.pol == 1 else p.reason
    return Pass(1, check_odd(outcome.want), p.C, f"{what}, window fitted to left-overs",
                region=regions(like, *shape, _ROI_MODULES), sharpen=p.sharpen, pol=p.pol)


def lost_third(read_modules, outcome: PassOutcome, shape, window: int, options) -> Optional[Pass]:
    """Nothing read, but two or more finder-like patterns of one polarity left over: a code whose third finder
    the offset C washed out (glare or shade on one corner, many/image002). Around those patterns again at
    offset -C, for patterns of their polarity."""
    if not options.lost_third or read_modules or options.C <= 0 or not options.extra_passes:
        return None
    for pol in (0, 1):
        like = [s for s in outcome.spots if s.finder_like and s.pol == pol]
        if len(like) >= 2:
            roi = regions(like, *shape, _ROI_MODULES)
            return Pass(1, window, -options.C, "negative offset (a lost third finder)", region=roi, pol=pol)
    return None


def light_on_dark(read_modules, read_inverted: bool, outcome: PassOutcome, shape, options,
                  first_scale: float = 1) -> Optional[Pass]:
    """The frame again at offset -LIGHT_ON_DARK_BIAS * C, for light-on-dark finder patterns only: at +C the
    one-module dark ring of a small one turns light (docs/tuning.md, "Light-on-dark codes"). When the first
    pass read nothing and left no normal finder-like pattern over (no normal code it failed on), or read a
    light-on-dark code and left patterns over."""
    if not options.light_on_dark or options.C <= 0:
        return None
    spots = outcome.spots
    if read_modules and not (read_inverted and spots):
        return None
    if not read_modules and any(s.finder_like and s.pol == 0 for s in spots):
        return None
    h, w = shape
    fw = options.auto_window(int(h // first_scale), int(w // first_scale))
    return Pass(first_scale, fw, -LIGHT_ON_DARK_BIAS * options.C, "light-on-dark offset", pol=1, follow=True)


def outcome_of(spots: List[Spot], modules: np.ndarray, strength: np.ndarray, window: int, scale: float) -> PassOutcome:
    """The PassOutcome of a pass with these left-over spots (their module in pass px and hit counts)."""
    if not spots or len(spots) > MAX_LEFT_OVER:
        return PassOutcome()
    fit = max(int(round(6 * leftover_module(modules, strength) * scale)) | 1, 15)
    want = None if 0.6 * window * scale <= fit <= 1.6 * window * scale else fit
    return PassOutcome(len(spots), want, tuple(spots), fit)


def leftover_module(m: np.ndarray, strength: np.ndarray) -> float:
    """Typical module of the left-over finder patterns, for the next pass's window: their median weighted
    by the square of their hits (a code's lost finders are seen on 20-40 lines, texture's on 4-5)."""
    o = np.argsort(m)
    cw = np.cumsum(np.asarray(strength, np.float64)[o] ** 2)
    return float(m[o][np.searchsorted(cw, 0.5 * cw[-1])])


def check_odd(w: int) -> int:
    """A threshold window: odd, 15..MAX_WINDOW."""
    return min(max(int(w), 15), MAX_WINDOW) | 1


def regions(spots, h: int, w: int, modules: float = _ROI_MODULES):
    """Disjoint boxes (x0, y0, x1, y1) around the spots (x, y, module, ...) out to `modules` modules, or
    None for the whole frame when they would cover more than ROI_MAX_FRACTION of it. Each box holds a
    group of spots whose boxes overlap, so spots far apart get one each (bench/synth.py's 4K texture frame:
    four boxes, 2.6 Mpx instead of 8.3). Sides are powers of two (or the frame's), moved inside the frame
    rather than cut: the OpenCL backend keeps buffers per image size (test_reader: disjoint boxes)."""
    if not spots:
        return None
    a = np.array(spots, np.float64)
    r = np.maximum(modules * a[:, 2], _ROI_MIN)
    groups = [[i] for i in range(len(a))]
    boxes = [_box(a[g], r[g], h, w) for g in groups]
    merged = True
    while merged:               # merge any two groups whose boxes overlap, until none do
        merged = False
        for i in range(len(groups)):
            for j in range(i + 1, len(groups)):
                (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = boxes[i], boxes[j]
                if ax0 < bx1 and bx0 < ax1 and ay0 < by1 and by0 < ay1:
                    groups[i] += groups.pop(j)
                    boxes.pop(j)
                    boxes[i] = _box(a[groups[i]], r[groups[i]], h, w)
                    merged = True
                    break
            if merged:
                break
    if sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in boxes) > ROI_MAX_FRACTION * h * w:
        return None
    return tuple(boxes)


def _box(a: np.ndarray, r: np.ndarray, h: int, w: int):
    """The box of regions() around spots a (x, y, ...) with radii r."""
    lo = np.array([np.min(a[:, 0] - r), np.min(a[:, 1] - r)])
    hi = np.array([np.max(a[:, 0] + r), np.max(a[:, 1] + r)])
    out = []
    for k, size in enumerate((w, h)):
        need = max(int(np.ceil(hi[k] - lo[k])), 1)
        side = max(_ROI_MIN_SIDE, 1 << (need - 1).bit_length())
        if side >= size:
            out.append((0, size))
            continue
        c = 0.5 * (lo[k] + hi[k])
        o = int(min(max(round(c - side / 2), 0), size - side))
        out.append((o, o + side))
    (x0, x1), (y0, y1) = out
    return x0, y0, x1, y1
