"""Threshold passes: what a pass is (Pass), what it leaves for the next ones (PassOutcome, Spot), the first pass, the
boxes a local pass thresholds (regions), and which planned passes a frame still runs as it is read (runnable).

Which passes a frame gets after the first, and why, is plan.py's rule table.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, NamedTuple, Optional, Tuple

import numpy as np

from .threshold import MAX_WINDOW

FIRST_SHARE = 1.0        # of the ZBar budget: the first pass may spend all of it,
EXTRA_SHARE = 0.5        # each extra pass half (false triplets of one pass must not starve the next)
ROI_MODULES = 60         # extra passes look this many modules around each left-over pattern,
ROI_MODULES_UNLIKE = 30  # this many when none looks like a finder,
_ROI_MIN = 96            # at least this many px,
_ROI_MIN_SIDE = 128      # with box sides powers of two from this (few buffer sizes),
ROI_MAX_FRACTION = 0.75  # and the whole frame when the boxes would cover more than this of it
MAX_LEFT_OVER = 40       # more left-over patterns than this are texture: no more passes, no lost-finder pairs
SHARPEN_SIGMA = 1.5      # the sharpened pass's unsharp mask, px (bench/hardcases.py blur bins, docs/tuning.md)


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


def runnable(plan: List[Pass], budget, found: list, ms_per_pixel: float, shape):
    """The plan's passes a frame runs, asked one at a time (what was read so far counts): none past the deadline;
    an if_nothing_read pass not once a code is read; a pass whose threshold and scan alone would end past the
    deadline not started (budget.cut_short; a 12 Mpx photo's whole-frame pass: 55-110 ms of kernels); ms_per_pixel:
    what a pass's threshold and scan is costed at."""
    for p in plan:
        if budget.past_deadline():
            return
        if p.if_nothing_read and found:
            continue
        left = budget.remaining()
        if left is not None and ms_per_pixel * pass_pixels(p, shape) > 1e3 * left:
            budget.cut_short = True
            continue
        yield p


def pass_pixels(p: Pass, shape) -> float:
    """How many pixels a pass thresholds: its boxes (in its own pixels), or the whole frame at its scale."""
    if p.region is not None:
        return float(sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in p.region))
    return shape[0] * shape[1] / (p.scale * p.scale)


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
                region=regions(like, *shape, ROI_MODULES), sharpen=p.sharpen, pol=p.pol)


def suits(want: int, window: int, scale: float = 1) -> bool:
    """Whether a window `want` is close enough to a pass's (window x scale) that the pass does for it (0.6-1.6x)."""
    return 0.6 * window * scale <= want <= 1.6 * window * scale


def outcome_of(spots: List[Spot], modules: np.ndarray, strength: np.ndarray, window: int, scale: float) -> PassOutcome:
    """The PassOutcome of a pass with these left-over spots (their module in pass px and hit counts)."""
    if not spots or len(spots) > MAX_LEFT_OVER:
        return PassOutcome()
    fit = max(int(round(6 * leftover_module(modules, strength) * scale)) | 1, 15)
    want = None if suits(fit, window, scale) else fit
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


def regions(spots, h: int, w: int, modules: float = ROI_MODULES):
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
