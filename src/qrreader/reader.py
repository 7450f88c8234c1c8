"""Reader: checks the frame, runs the first pass, plans the rest (plan.py) and runs them, owns the backend.

A pass thresholds the frame (or boxes of it) and scans it for finder patterns (the backend), groups them
into triplets (grouping.py), reads each triplet's code (guesses.py), then tries the left-over pairs as
codes with a lost finder (lost_finders.py). `last_stats` says what a frame got and why (stats.py).
"""
from __future__ import annotations

import threading
import time
from typing import List, Optional

import numpy as np

from .backends import log, open_backend
from .budget import ZBarBudget
from .corners import Quad
from .errors import BackendError
from .finders import FinderPatterns, find_patterns
from .frame import Frame, PassState, covered
from .grouping import find_triplets
from .image import bright_marks, pass_image, stretch_contrast, to_grey
from .lost_finders import complete_pairs
from .options import ReaderOptions
from .passes import (MAX_LEFT_OVER, SHARPEN_SIGMA, Pass, PassOutcome, Spot, first_pass, fitted_again, outcome_of,
                     pass_pixels, runnable)
from .plan import plan_passes
from .result import QRCode
from .stats import FrameStats, PassStats
from .tracking import mark_patterns, read_tracked, tracks_of
from .triplet_reading import read_triplets
from .zbar import ZBar

class Reader:
    """Finds and reads every QR code in a frame. Options: options.ReaderOptions (its fields are the keyword
    arguments, e.g. Reader(backend="numpy", C=7)); effort: a preset of them ("fast", "balanced", "thorough"),
    applied before the overrides; `last_stats` tells what the last frame cost and why."""

    def __init__(self, options: Optional[ReaderOptions] = None, effort: Optional[str] = None, **overrides):
        if effort is not None:
            if options is not None:
                raise TypeError("give options or effort, not both (ReaderOptions.preset(effort, ...) makes both)")
            options = ReaderOptions.preset(effort)
        self.options = (options or ReaderOptions()).replace(**overrides)
        self.requested_backend = self.options.backend
        self._backend = open_backend(self.options.backend, self.options.device)
        self._zbar = _zbar(self.options.decoder)
        self._lock = threading.Lock()   # ZBar scanners and device buffers are per reader, not thread-safe
        self.last_stats = FrameStats()
        self.last_candidates: list = []
        self._tracks: list = []         # options.track: the last frame's codes (tracking.Track) and its shape
        self._tracks_shape = None
        self._misses: list = []         # options.track: the last frame's triplets that failed (tracking.Miss)

    @property
    def backend_name(self) -> str:
        return self._backend.name

    @property
    def device_name(self):
        return self._backend.device_name

    def _threshold_scan(self, grey, window, c):
        o = self.options
        return self._backend.threshold_scan(grey, window, c, o.tol_module, o.tol_centre, o.max_hits_per_line)

    def _nearest_thirds(self, points, pred, a, b, reach):
        return self._backend.nearest_thirds(points, pred, a, b, reach)

    def forget(self) -> None:
        """Forget the last frame's codes (options.track): the next frame is read as the first of a stream."""
        with self._lock:
            self._tracks, self._tracks_shape, self._misses = [], None, []

    def detect(self, image) -> List[Quad]:
        """Every located code candidate that decode() tries (decoded or not), in the order tried: for
        evaluating the detector alone. After decode(), the same list is in `last_candidates`."""
        self.decode(image)
        return list(self.last_candidates)

    def decode(self, image) -> List[QRCode]:
        """Every QR code read in the image (HxW grey, HxWx3 BGR or HxWx4 BGRA uint8)."""
        grey = to_grey(image)
        with self._lock:
            return self._decode(grey)

    def _decode(self, grey: np.ndarray) -> List[QRCode]:
        """The first pass, then the passes that its left-overs ask for (plan.plan_passes)."""
        t0 = time.perf_counter()
        o = self.options
        grey = stretch_contrast(grey)
        deadline = None if o.deadline_ms is None else t0 + 1e-3 * o.deadline_ms
        budget = ZBarBudget(o.zbar_budget, o.zbar_pixels, deadline, None if o.zbar_ms is None else 1e-3 * o.zbar_ms)
        frame = Frame(grey, self._zbar, budget, sharpened=o.sharpened_guess,
                      bent=o.bent_grid, deblur=o.deblurred_grid, decoder=o.decoder)
        window = o.auto_window(*grey.shape)
        first = first_pass(grey.shape, o)
        if o.track:
            frame.misses = self._misses if self._tracks_shape == grey.shape else []
            if self._tracks and self._tracks_shape == grey.shape:
                frame.stats.tracked = read_tracked(frame, self._tracks)
        outcome = self._run(frame, first, first=True)
        clip = bright_marks(grey) if o.bright_marks else None
        # twice the first pass's threshold and scan time per pixel: what a later pass is costed at (passes.runnable)
        rate = 2.0 * frame.stats.threshold_scan_ms / max(pass_pixels(first, grey.shape), 1)
        plan = plan_passes(outcome, [c.module_size for c in frame.found], grey.shape, window, o, first.scale,
                           any(c.inverted for c in frame.found), clip)
        for p in runnable(plan, frame.budget, frame.found, rate, grey.shape):
            outcome = self._run(frame, p)
            nxt = fitted_again(p, outcome, grey.shape, o)
            if nxt is not None and not frame.budget.past_deadline():
                self._run(frame, nxt)
        s = frame.stats
        s.total_ms = 1e3 * (time.perf_counter() - t0)
        s.candidates, s.codes = len(frame.candidates), len(frame.found)
        b = frame.budget
        s.zbar_calls, s.zbar_px, s.exempt_calls, s.cut_short = b.used_calls, b.used_px, b.exempt_calls, b.cut_short
        self.last_stats, self.last_candidates = s, frame.candidates
        if o.track:
            self._tracks, self._tracks_shape, self._misses = tracks_of(grey, frame.found), grey.shape, frame.missed
        return frame.found

    def _run(self, frame: Frame, p: Pass, first: bool = False) -> Optional[PassOutcome]:
        """One threshold pass; adds what it reads to frame.found. The first and p.follow ones return their PassOutcome."""
        if p.clip is not None:
            frame = frame.clipped_view(p.clip)
        if p.sharpen:
            # scan and crops from the sharpened frame: the crops' edges are what ZBar needs steeper (docs/tuning.md)
            frame = frame.sharpened_view(SHARPEN_SIGMA)
        grey, scale = frame.grey, p.scale
        small = pass_image(grey, scale, p.region)
        t0 = time.perf_counter()
        calls0, codes0 = frame.budget.used_calls, len(frame.found)
        frame.budget.start_pass(p.share, len(frame.found))
        dark, fp, t_scan = self._scan(small, p)
        if p.pol is not None:
            fp = fp.take(np.nonzero(fp.pol == p.pol)[0])
        t1 = time.perf_counter()
        if frame.found and len(fp):
            # patterns inside codes already read (an earlier pass) can only make the same codes again; a tracked
            # code's stay, to relocate it (tracking.py)
            c, m = np.stack([fp.x, fp.y], axis=1) * scale, fp.module * scale
            inside_ = np.zeros(len(fp), bool)
            for code in frame.found:
                if not any(code is t for t in frame.relocate):
                    inside_ |= covered(code, c, m)
            fp = fp.take(np.nonzero(~inside_)[0])
        ps = PassState(small, dark, fp, scale, np.stack([fp.x, fp.y], axis=1) * scale)
        if frame.relocate:
            mark_patterns(frame, ps)
        # ps.used grows as codes are read: the triplets not tested yet skip the finders in them
        triplets = find_triplets(fp, self.options.max_candidates, dark, frame.budget.deadline, self._nearest_thirds,
                                 exclude=ps.used)
        t2 = time.perf_counter()
        read_triplets(frame, ps, triplets, self.options.max_failures)
        for code in frame.relocate:
            ps.cover(code)          # relocated or not, no pass is planned for its patterns
        frame.relocate.clear()
        if not frame.budget.spent and self.options.lost_finders:
            complete_pairs(frame, ps, self.options.lost_finder_hypotheses)
        t3 = time.perf_counter()
        s = frame.stats
        s.threshold_scan_ms += 1e3 * t_scan
        s.finders_ms += 1e3 * (t2 - t0 - t_scan)
        s.corners_decode_ms += 1e3 * (t3 - t2)
        s.budget_spent |= frame.budget.spent
        s.passes.append(PassStats(p.reason, p.scale, p.window, p.C, dark.size if p.region is None else
                                  int(pass_pixels(p, grey.shape)), len(p.region or ()),
                                  1e3 * (t3 - t0), len(frame.found) - codes0, frame.budget.used_calls - calls0))
        if not (first or p.follow):
            return None
        if first:
            s.finder_patterns, s.triplets = len(fp), triplets.known
        left = ps.left_over()
        if not left or len(left) > MAX_LEFT_OVER:
            return PassOutcome()   # nothing left over, or a texture's worth: no more passes
        asks = self.options.extra_passes or self.options.fitted_window or (first and scale != 1)   # the passes that ask
        like = ps.finder_like if asks else (lambda i: False)
        spots = [Spot(float(fp.x[i]) * scale, float(fp.y[i]) * scale, float(fp.module[i]) * scale, like(i),
                      int(fp.pol[i]))
                 for i in left]
        return outcome_of(spots, fp.module[left], fp.strength[left], p.window, scale)

    def _scan(self, small: np.ndarray, p: Pass):
        """Threshold and finder patterns of the pass's image, or of its region boxes only (light outside):
        (dark, FinderPatterns, seconds spent in the backend)."""
        if p.region is None:
            t0 = time.perf_counter()
            dark, rows, cols = self._threshold_scan(small, p.window, p.C)
            t = time.perf_counter() - t0
            return dark, find_patterns(rows, cols), t
        dark = np.zeros(small.shape, np.uint8)
        parts, t = [], 0.0
        for x0, y0, x1, y1 in p.region:                  # disjoint boxes (passes.regions)
            t0 = time.perf_counter()
            part, rows, cols = self._threshold_scan(small[y0:y1, x0:x1], p.window, p.C)
            t += time.perf_counter() - t0
            dark[y0:y1, x0:x1] = part
            fp = find_patterns(rows, cols)
            fp.x, fp.y = fp.x + x0, fp.y + y0
            parts.append(fp)
        return dark, FinderPatterns.concat(parts), t


_zbar_warned = []


def _zbar(decoder: str):
    """A ZBar for the crops; without pyzbar or libzbar the grid decoder still reads the grids (one warning a
    process), decoder="zbar" cannot: BackendError saying what to install."""
    try:
        return ZBar()
    except BackendError as exc:
        if decoder == "zbar":
            raise
        if not _zbar_warned:
            _zbar_warned.append(True)
            log.warning("qrreader: %s; module grids are read, crops are not read", exc)
        return None


_default: Optional[Reader] = None
_default_lock = threading.Lock()


def decode(image, **kwargs) -> List[QRCode]:
    """Read every QR code in an image with a shared default Reader (or a new one when kwargs are given)."""
    global _default
    if kwargs:
        return Reader(**kwargs).decode(image)
    with _default_lock:
        if _default is None:
            _default = Reader()
    return _default.decode(image)
