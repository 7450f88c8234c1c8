"""Reader: validates the frame, runs the stages in order, owns the backend."""
from __future__ import annotations

import logging
import threading
import time

import cv2
import numpy as np

from . import scan as _scan
from .backends import open_backend
from .corners import Quad, alignment_quad, finder_like, finder_near, locate, timing_size
from .finders import FinderPatterns, find_patterns
from .grouping import Triplet, find_triplets
from .image import to_grey
from .rectify import PX_PER_MODULE, QUIET, homography, rectify, render_grid, transition_rate
from .result import QRCode
from .stats import FrameStats
from .threshold import MAX_WINDOW, auto_window, check_window
from .zbar import ZBar

log = logging.getLogger("qrreader")

BACKENDS = ("auto", "opencl", "numpy")
ZBAR_CALLS_PER_CODE = 6
ZBAR_PIXELS = 4_000_000          # and crop pixels per frame: a noisy 390x390 crop takes ZBar ~0.1 s
ZBAR_PIXELS_PER_CODE = 500_000
UPSAMPLE_MAX_PIXELS = 250_000    # frames up to this size get a pass at twice their size: thumbnails and
                                 # small crops (BoofCV's 550x308 photos, +2 codes). Not VGA: that pass's
                                 # transient arrays raised the node's resident size 177 -> 240-260 MiB
SIZE_FROM_TIMING = 25            # estimated sizes from which the timing patterns are counted
# A triplet of that size whose timing patterns do not count is most likely texture. Measured on the
# BoofCV dev half and the zxing sets: such triplets that read had neighbouring modules differing 0.39-0.51
# of the time (rectify.transition_rate), while 62 below MIN_TRANSITIONS read nothing; and of those of
# an estimated LARGE_UNCOUNTED modules and more 9 of 82 read, all from a crop, while the rest spent
# 87 Mpx of ZBar (crops of 0.5 Mpx of texture take ZBar ~40 ms each). Those get the crops only
# (and the alignment quad's grid).
MIN_TRANSITIONS = 0.36
LARGE_UNCOUNTED = 60
TIMING_RANK = 40                 # triplets per pass whose timing patterns are counted before decoding
UNCOUNTED = object()
ROI_MODULES = 60                 # extra passes: this many modules around each left-over pattern,
ROI_MODULES_UNLIKE = 30          # (this many when none looks like a finder: the same codes on the BoofCV
                                 # dev half and the zxing sets; a 1080p frame of texture 22 -> 18 ms, NumPy)
ROI_MIN = 96                     # at least this many px,
ROI_MIN_SIDE = 128               # sides powers of two from this,
ROI_MAX_FRACTION = 0.75          # and the whole frame when the ROI would be more than this of it
                                 # (0.5 -> 0.75: the same codes, a lone texture pattern at 1080p
                                 # costs a 1024x1024 ROI instead of the frame)
# the spacing sizes that a timing count n (21..177) can agree with: |n - size| <= max(4, n / 5)
SIZE_FITS = (21 - 4.0, 177 + 0.2 * 177)
PAIR_HYPOTHESES = 120            # per pass: third-finder hypotheses whose timing patterns are counted
EXEMPT_CALLS = 30                # ZBar calls and crop pixels per frame for such triplets past the
EXEMPT_PIXELS = 4_000_000        # budget (texture can fool the count now and then)
# ZBar budget shares: the first pass may spend all of zbar_budget / ZBAR_PIXELS, each extra pass half of
# it (false triplets of the first pass must not leave nothing for the pass that finds a code's own
# finders: 5 codes of the BoofCV dev half), and the frame 1.5 times it in all
FIRST_PASS_SHARE = 1.0
EXTRA_PASS_SHARE = 0.5
FRAME_SHARE = 1.5


class Reader:
    """Finds and reads every QR code in a frame.

    backend: "auto" (OpenCL on a GPU if there is one, else on a CPU device, else NumPy with one
    warning), "opencl" (raise BackendError when unavailable) or "numpy".
    device: OpenCL device selector ("gpu", "cpu", "P:D", or a name substring); default
    $QRREADER_OPENCL_DEVICE, else the first GPU, else the first device.
    window: threshold window in px (odd, 3..255); None scales it with the image (33 px at least).
    C: threshold offset in grey levels (a pixel is dark below window mean - C).
    tol_module / tol_centre: ratio tolerances in tenths of a module (5: 0.5..1.5, 8: 2.2..3.8).
    max_candidates: finder triplets considered per pass, best first.
    max_failures: a pass stops decoding after this many triplets that did not decode, plus two for
    every code it read (dense scenes need more tries).
    zbar_budget: ZBar calls per pass (plus ZBAR_CALLS_PER_CODE for every code read; extra passes half,
    the frame 1.5 times it): bounds the work a texture can cause (a code reads in 1-3 calls; one textured
    photo made 162 calls, 20 Mpx, 23 s on the 2-core dev VM before this budget, 5.7 s with it), and so do
    ZBAR_PIXELS of crops.
    """

    def __init__(self, backend: str = "auto", device: str | None = None, window: int | None = None,
                 C: int = 10, tol_module: int = _scan.DEFAULT_TOL_MODULE,
                 tol_centre: int = _scan.DEFAULT_TOL_CENTRE, max_hits_per_line: int = _scan.DEFAULT_MAX_HITS,
                 max_candidates: int = 300, max_failures: int = 10, zbar_budget: int = 60):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        self.window = None if window is None else check_window(window)
        self.C = int(C)
        self.tol_module = int(tol_module)
        self.tol_centre = int(tol_centre)
        self.max_hits = int(max_hits_per_line)
        self.max_candidates = int(max_candidates)
        self.max_failures = int(max_failures)
        self.zbar_budget = int(zbar_budget)
        self._timing: dict = {"zbar_calls": 0, "zbar_px": 0, "codes": 0}
        self.requested_backend = backend
        self._backend = open_backend(backend, device)
        self._zbar = ZBar()
        self._exempt = False
        self._templates: dict = {}
        self._lock = threading.Lock()   # ZBar scanners and device buffers are per reader, not thread-safe
        self.last_timing: dict = {}
        self.last_stats = FrameStats()
        self.last_candidates: list = []

    @property
    def backend_name(self) -> str:
        return self._backend.name

    @property
    def device_name(self):
        return self._backend.device_name

    def _threshold_scan(self, grey, window, c=None):
        return self._backend.threshold_scan(grey, window, self.C if c is None else c, self.tol_module,
                                            self.tol_centre, self.max_hits)

    def detect(self, image) -> list[Quad]:
        """Every located code candidate that decode() tries (decoded or not), in the order tried: for
        evaluating the detector alone. After decode(), the same list is in `last_candidates`."""
        self.decode(image)
        return list(self.last_candidates)

    def decode(self, image) -> list[QRCode]:
        """Every QR code read in the image (HxW grey, HxWx3 BGR or HxWx4 BGRA uint8)."""
        grey = to_grey(image)
        with self._lock:
            return self._decode(grey)

    def _decode(self, grey: np.ndarray) -> list[QRCode]:
        """Up to four passes: the frame with the automatic (or given) window and C. When finder patterns
        are left over that no code used: again with a window fitted to them if theirs does not suit, and
        with half the threshold offset (faint codes), around the left-overs only when they are few; in a
        frame of up to 0.25 Mpx also at twice the size. When still nothing was read in a larger frame: the
        frame scaled down (modules too large for any window, and blur and print texture, shrink with it;
        measured on the BoofCV dev half: +7 codes, close and monitor photos, over running it only when no
        other pass was planned)."""
        timing = {"threshold_scan_ms": 0.0, "finders_ms": 0.0, "corners_decode_ms": 0.0, "passes": 0,
                  "failures": 0, "zbar_calls": 0, "zbar_px": 0}
        found: list[QRCode] = []
        self.last_candidates = []
        self._timing = timing
        self._templates = {}     # finder_near's drawn templates, for this frame only
        timing["codes"] = 0
        grey = stretch_contrast(grey)
        h, w = grey.shape
        window = self.window or auto_window(h, w)
        left, want, spots, fit = self._pass(grey, 1, window, self.C, found, timing, share=FIRST_PASS_SHARE,
                                            first=True)
        # the extra passes at full resolution look only around the left-over patterns when they are
        # few (a code whose other finders were lost lies within its size of the one found), and around
        # those that look like finders when some do (a texture pattern elsewhere need not widen it to
        # the whole frame; the same codes on the BoofCV dev half and the zxing sets)
        like = any(s[3] for s in spots)
        roi = _roi([s for s in spots if s[3]] or spots, h, w, ROI_MODULES if like else ROI_MODULES_UNLIKE)
        if found and not like:
            # a frame that read codes, and what is left over looks like no finder: texture, no more
            # passes (on the BoofCV dev half every code an extra pass read beside one read in the first
            # came with a left-over that does; of frames with nothing read, 3 that gained did not, and
            # the same rule there lost a code: those keep their passes)
            left = 0
        plan = []
        # more passes when finder patterns are left over that no code used (a code whose other finders
        # this threshold lost): with half the offset C always; with a window fitted to them when theirs
        # disagrees with this one, even for one pattern (a code's other two finders lost to a window
        # twice too large: +1 on the BoofCV dev half). (Measured there: requiring two patterns for any
        # retry lost 7 of 542 codes; requiring a failed triplet too lost 14.)
        if left >= 1 and want is not None and self.window is None and like:
            # (not when no left-over looks like a finder: the same codes on the BoofCV dev half and
            # the zxing sets, and a 4K frame of texture 4 -> 3 passes, 108-196 -> 62-77 ms)
            f = 1 if want <= MAX_WINDOW else int(np.ceil(want / (0.8 * MAX_WINDOW)))
            plan.append((f, check_odd(want // f), self.C))
        small = h * w <= UPSAMPLE_MAX_PIXELS
        if found and small and self.window is None and not plan:
            # a small frame's other codes are likely of the size of those read: a window fitted to their
            # module when this one does not suit it (nominal/image003 of the BoofCV dev half: two 3 px
            # codes side by side, the second's finders lost to the 33 px window; +1 there, nothing lost
            # there or on the zxing sets)
            fitc = check_odd(int(round(6 * float(np.median([c.module_size for c in found])))))
            if not 0.6 * window <= fitc <= 1.6 * window:
                plan.append((1, fitc, self.C))
        if left >= 1 and self.C >= 4:
            plan.append((1, window, self.C // 2))
        if (left >= 1 or found) and small and self.window is None:
            # a small frame's codes have small modules: runs of 2-4 px hold the 1:1:3:1:1 ratio only
            # roughly; interpolated to twice the size their widths come out to half a pixel. Also
            # when a code was read and nothing is left over: its neighbours' finders may be lost
            # altogether (+1 on the BoofCV dev half, blurred/image025; not when nothing was read:
            # no code more, and the zxing sets' thumbnails 28 -> 41 s)
            plan.append((0.5, check_odd(2 * (fit or window)), self.C))
        for scale, win, c in plan[:3 if small else 2]:
            self._pass(grey, scale, win, c, found, timing, share=EXTRA_PASS_SHARE, roi=roi if scale == 1 else None)
        if not found and self.window is None and min(h, w) >= 800 and not small:
            # about 600 px on the short side (a quarter of the pixels or fewer: cheap); a window of a
            # sixth of it holds the finder centre of a code that fills the frame, and the averaging
            # removes blur, noise and print texture
            f = max(2, int(round(min(h, w) / 600.0)))
            self._pass(grey, f, check_odd(min(h, w) // f // 6), self.C, found, timing, share=EXTRA_PASS_SHARE)
        self.last_timing = timing
        self.last_stats = FrameStats(threshold_scan_ms=timing["threshold_scan_ms"], finders_ms=timing["finders_ms"],
                                     corners_decode_ms=timing["corners_decode_ms"], failures=timing["failures"],
                                     zbar_calls=timing["zbar_calls"], zbar_px=timing["zbar_px"], codes=len(found),
                                     candidates=len(self.last_candidates))
        return found

    def _pass(self, grey, scale, window, c, found, timing, share, roi=None, first=False):
        """One threshold pass over the frame (scaled down by `scale`); adds what it reads to `found`.
        Returns (finder patterns left over, a window in full-resolution pixels that suits them better or
        None when this one suits them, their positions and modules and whether they look like finders
        (x, y, module, finder-like; the last False unless `first`) for the next passes,
        the window that suits them in any case): the finder's 3-module centre must fit in the window;
        small blurred modules want a small one."""
        if scale == 1:
            small = grey
        elif scale < 1:
            small = cv2.resize(grey, (round(grey.shape[1] / scale), round(grey.shape[0] / scale)),
                               interpolation=cv2.INTER_CUBIC)
        else:
            small = cv2.resize(grey, (grey.shape[1] // scale, grey.shape[0] // scale),
                               interpolation=cv2.INTER_AREA)
        t0 = time.perf_counter()
        timing["passes"] += 1
        # each pass its own ZBar budget: false triplets of one pass (texture, a neighbour's finders)
        # must not leave nothing for the pass that finds the code's own finders
        timing["zbar_over"] = False
        timing["budget"] = (share * self.zbar_budget, share * ZBAR_PIXELS,
                            timing["zbar_calls"], timing["zbar_px"], len(found))
        if roi is None:
            dark, rows, cols = self._threshold_scan(small, window, c)
            t1 = time.perf_counter()
            fp = find_patterns(rows, cols)
        else:
            dark = np.zeros(small.shape, np.uint8)      # light outside: the later stages see the frame
            parts, t_find = [], 0.0
            for x0, y0, x1, y1 in roi:                  # disjoint rectangles (see _roi)
                part, rows, cols = self._threshold_scan(small[y0:y1, x0:x1], window, c)
                dark[y0:y1, x0:x1] = part
                tf = time.perf_counter()
                p = find_patterns(rows, cols)
                p.x = p.x + x0
                p.y = p.y + y0
                parts.append(p)
                t_find += time.perf_counter() - tf
            fp = FinderPatterns.concat(parts)
            t1 = time.perf_counter() - t_find
        if found and len(fp):
            # patterns inside codes already read (an earlier pass) can only make the same codes again
            c = np.stack([fp.x, fp.y], axis=1) * scale
            inside = np.zeros(len(fp), bool)
            for code in found:
                inside |= _inside_many(code.corners, c)
            fp = fp.take(np.nonzero(~inside)[0])
        centres = np.stack([fp.x, fp.y], axis=1) * scale           # full-resolution pixels
        failures, found_before = 0, len(found)
        triplets = find_triplets(fp, self.max_candidates, dark)
        t2 = time.perf_counter()
        used: set = set()
        # after the first failure, the triplets whose timing patterns count a valid size first (of the
        # best TIMING_RANK): a code's own finders have them between them, a texture's or a neighbour's
        # rarely; the ZBar budget and the failure limit then go to them before the others (high_version
        # photos: a v40 code's right triplet ranked 9th, behind 8 false ones that spent the budget).
        # Not before: a frame whose triplets all read needs no count (5 codes at 1080p: 14 ms saved).
        head = min(len(triplets), TIMING_RANK)
        sizes = [UNCOUNTED] * head
        order = list(range(len(triplets)))
        ranking, deferred = False, []
        pos = 0
        while pos < len(order):
            k = order[pos]
            pos += 1
            if k is None:                # the end of the ranked head: the triplets that did not count
                order[pos:pos] = deferred
                continue
            t = triplets[k]
            if timing.get("zbar_over"):
                break
            if failures >= self.max_failures + 2 * (len(found) - found_before):
                break   # textures make many triplets that are not codes; real ones sort first, and a
                #         scene that yields codes (a sheet of them) earns more tries
            if {t.tl, t.tr, t.bl} & used:
                continue   # a finder inside a code read (this pass; earlier passes' were dropped above)
            if ranking and k < head and sizes[k] is UNCOUNTED:
                # counted on its turn, so that a triplet skipped above is never counted (5 codes at
                # 1080p: 34 -> 2 counts, 13 ms); one that does not count waits for the end of the head
                sizes[k] = self._timing_size(grey, fp, t, scale)
                if sizes[k] is None:
                    deferred.append(k)
                    continue
            code = self._read_triplet(grey, dark, fp, t, scale, sizes[k] if k < head else UNCOUNTED)
            if code is None:
                failures += 1
                timing["failures"] += 1
                if failures == 1:
                    ranking = True
                    order = order[:pos] + [j for j in order[pos:] if j < head] + [None] + \
                        [j for j in order[pos:] if j >= head]
                continue
            if any(c.data == code.data and _inside(c.corners, code.center) for c in found):
                continue
            found.append(code)
            timing["codes"] = len(found)
            # the finders this code covers (not necessarily the triplet's: see _code_order)
            used |= set(np.nonzero(_inside_many(code.corners, centres))[0].tolist())
        like: dict = {}    # finder index -> finder_like, asked at most once a pass (pairs, then spots)

        def finder_ish(k):
            if k not in like:
                like[k] = finder_like(small, dark, (fp.x[k], fp.y[k]), float(fp.module[k]), int(fp.pol[k]))
            return like[k]
        if not timing.get("zbar_over"):
            self._complete_pairs(grey, small, dark, fp, used, scale, found, timing, centres, finder_ish)
        t3 = time.perf_counter()
        timing["threshold_scan_ms"] += 1e3 * (t1 - t0)
        timing["finders_ms"] += 1e3 * (t2 - t1)
        timing["corners_decode_ms"] += 1e3 * (t3 - t2)
        timing.setdefault("finder_patterns", len(fp))
        timing.setdefault("triplets", len(triplets))
        left = [i for i in range(len(fp)) if i not in used]
        if not left or len(left) > 40:
            return 0, None, [], None   # nothing left over, or a texture's worth: no more passes
        # (x, y, module, finder-like: asked in the first pass only; see _decode)
        spots = [(float(fp.x[i]) * scale, float(fp.y[i]) * scale, float(fp.module[i]) * scale,
                  first and finder_ish(i))
                 for i in left]
        fit = max(int(round(6 * _leftover_module(fp, left) * scale)) | 1, 15)
        if 0.6 * window * scale <= fit <= 1.6 * window * scale:
            return len(left), None, spots, fit
        return len(left), fit, spots, fit

    def _complete_pairs(self, grey, small, dark, fp, used, scale, found, timing, centres, finder_ish):
        """Codes with one finder lost (glare, a stain, a blurred corner): two left-over finders of a
        similar module, and the third where a code's geometry puts it (the pair adjacent, either one
        the top-left corner, the code on either side; or the pair diagonal). A hypothesis is read only
        when the timing patterns between the three count a size that agrees with the finders' spacing:
        texture and neighbours' finders rarely have them. The second guess (a finder-pattern search near
        the first) only for a pair that both look like finders (corners.finder_like): it was most of the
        cost of a 4K frame of texture (54 searches, 57 ms), and so gated it changed no code read on the
        BoofCV dev half and the zxing sets. Adds to `found` and `used`. (`small`: the frame at this
        pass's scale, the one `dark` and `fp` are of; `finder_ish(k)`: the pass's cached finder_like.)"""
        left = [i for i in range(len(fp)) if i not in used]
        if len(left) < 2 or len(left) > 40:
            return
        h, w = grey.shape
        tries = 0
        for a in range(len(left)):
            for b in range(a + 1, len(left)):
                i, j = left[a], left[b]
                if i in used or j in used or fp.pol[i] != fp.pol[j]:
                    continue
                P = np.array([fp.x[i], fp.y[i]], np.float64)
                Q = np.array([fp.x[j], fp.y[j]], np.float64)
                u = Q - P
                mi, mj = float(fp.module[i]), float(fp.module[j])
                if max(mi, mj) > 1.4 * min(mi, mj):
                    continue
                mm = 0.5 * (mi + mj)
                d = float(np.hypot(*u))
                if d < 13 * mm or d > 250 * mm:
                    continue
                r = np.array([-u[1], u[0]])
                mid = 0.5 * (P + Q)
                # (top-left, the other two) of each hypothesis; the adjacent side is d, the diagonal d
                for tl, others, side, new in ((P, (Q, P + r), d, 2), (P, (Q, P - r), d, 2), (Q, (P, Q + r), d, 2),
                                              (Q, (P, Q - r), d, 2), (mid + 0.5 * r, (P, Q), d / np.sqrt(2), 0),
                                              (mid - 0.5 * r, (P, Q), d / np.sqrt(2), 0)):
                    pts = np.array([tl, others[0], others[1]]) * scale
                    if pts.min() < 4 * mm * scale or np.any(pts[:, 0] > w - 4 * mm * scale) \
                            or np.any(pts[:, 1] > h - 4 * mm * scale):
                        continue
                    if tries >= PAIR_HYPOTHESES:
                        return
                    tries += 1
                    # the module along the hypothesis's code axis: undoes the stretch that a turned
                    # pattern's row and column runs show
                    ax = others[0] - tl
                    ma = 0.5 * float(fp.module_along(i, ax) + fp.module_along(j, ax))
                    spaced = side / ma + 7           # the size the finders' spacing gives
                    if not SIZE_FITS[0] <= spaced <= SIZE_FITS[1]:
                        continue    # no count of 21..177 could agree with it (below): none is made
                    # perspective moves the third finder a few modules from where square geometry puts
                    # it: its pattern, if still there, nearby, as a second guess
                    code = None
                    for g in (pts, None):
                        if g is None:       # looked for only when the first guess does not read
                            if not (finder_ish(i) and finder_ish(j)):
                                break
                            near = finder_near(grey, pts[new], ma * scale, float(np.arctan2(ax[1], ax[0])),
                                               int(fp.pol[i]), templates=self._templates)
                            if near is None or np.hypot(*(near - pts[new])) <= ma * scale:
                                break
                            g = pts.copy()
                            g[new] = near
                        n = timing_size(grey, g, (ma * scale, ma * scale), int(fp.pol[i]))
                        if n is None or abs(n - spaced) > max(4.0, 0.2 * n):
                            continue
                        code = self._read_hypothesis(grey, dark, fp, g / scale, ma, int(fp.pol[i]), scale, n)
                        if code is not None:
                            break
                    if code is None or any(c.data == code.data and _inside(c.corners, code.center) for c in found):
                        continue
                    found.append(code)
                    timing["codes"] = len(found)
                    used |= set(np.nonzero(_inside_many(code.corners, centres))[0].tolist())
                    break

    def _read_hypothesis(self, grey, dark, fp, pts, mm, pol, scale, n):
        """_read_triplet on the two finders found and a third put where the hypothesis says."""
        k = len(fp)
        x = np.concatenate([fp.x, [pts[0, 0], pts[1, 0], pts[2, 0]]])
        y = np.concatenate([fp.y, [pts[0, 1], pts[1, 1], pts[2, 1]]])
        ext = FinderPatterns(x, y, np.concatenate([fp.module_x, [mm] * 3]), np.concatenate([fp.module_y, [mm] * 3]),
                             np.concatenate([fp.pol, [pol] * 3]).astype(fp.pol.dtype),
                             np.concatenate([fp.strength, [0] * 3]).astype(fp.strength.dtype))
        return self._read_triplet(grey, dark, ext, Triplet(k, k + 1, k + 2, 0.0), scale, n)

    @staticmethod
    def _timing_size(grey, fp, t, scale):
        centres = np.stack([fp.x[[t.tl, t.tr, t.bl]], fp.y[[t.tl, t.tr, t.bl]]], axis=1) * scale
        mod = (float(fp.module_along(t.tl, centres[2] - centres[0])) * scale,
               float(fp.module_along(t.tl, centres[1] - centres[0])) * scale)
        return timing_size(grey, centres, mod, int(fp.pol[t.tl]))

    def _read_triplet(self, grey, dark, fp, t, scale=1, counted=None):
        """Try the renderings of a triplet's code, most likely first (measured on the zxing sets: the
        plain crop of the first quad reads ~95 % of what is read at all). ZBar reads mirrored codes
        by itself; its corner points then give the code's own corner order and whether it was mirrored."""
        # a triplet whose timing patterns counted a valid size is not texture, which is what the ZBar
        # budget is for: it gets its tries even when the budget is spent (on the BoofCV dev half all
        # such triplets that failed cost 281 ZBar calls, 7.8 Mpx; the others 1,160 calls, 78 Mpx)
        self._exempt = counted is not None and counted is not UNCOUNTED
        quad = locate(dark, fp, t)
        if scale != 1:
            quad = quad.scaled(scale)    # found on the scaled-down frame; read from the full one
        centres = np.stack([fp.x[[t.tl, t.tr, t.bl]], fp.y[[t.tl, t.tr, t.bl]]], axis=1) * scale
        n = 0           # not counted (a small code)
        if quad.size >= SIZE_FROM_TIMING:
            # the finder spacing over their module gives the size; the timing patterns count it
            n = self._timing_size(grey, fp, t, scale) if counted is UNCOUNTED else counted
            self._exempt = n is not None
            if n is not None and n != quad.size:
                quad = Quad(quad.corners, n, quad.module * quad.size / n, quad.pol, quad.finders,
                            quad.alternatives)
        self.last_candidates.append(quad)
        if n is None and transition_rate(grey, quad.corners, quad.size) < MIN_TRANSITIONS:
            return None                  # uncounted and smoother than a code: texture
        crops_only = n is None and quad.size >= LARGE_UNCOUNTED
        # the fourth corner can be misled by perspective or clutter beside the code: other guesses
        for how in ("crop",) if crops_only else ("crop", "grid", "binarized", "plaingrid"):
            res = self._read_quad(grey, quad, how)
            if res is not None:
                return _result(quad, res)
        for br in quad.other_fourths():
            q = quad.with_fourth(br)
            for how in ("crop",) if crops_only else ("crop", "binarized"):
                res = self._read_quad(grey, q, how)
                if res is not None:
                    return _result(q, res)
        # version 2 and up: the homography through the alignment pattern
        size = quad.size
        if size < 25 or size > 177:
            return None
        aq = alignment_quad(grey, quad, centres)
        if aq is not None:
            self.last_candidates.append(aq)
            for how in ("grid",) if crops_only else ("crop", "grid"):
                res = self._read_quad(grey, aq, how)
                if res is not None:
                    return _result(aq, res)
        return None

    def _read_quad(self, grey, quad: Quad, how: str):
        """ZBar on one rendering of a located code: the homography crop, the crop binarized, or the
        module grid sampled and re-rendered clean. Both put the code's corners at the same crop pixels."""
        if not np.all(np.isfinite(quad.corners)) or _area(quad.corners) < 49:
            return None
        try:
            if how in ("grid", "plaingrid"):
                crop = render_grid(grey, quad.corners, quad.size, inverted=bool(quad.pol), register=how == "grid")
            else:
                crop = rectify(grey, quad.corners, quad.size, background=0 if quad.pol else 255)
                if quad.pol:
                    crop = 255 - crop
                if how == "binarized":
                    block = 2 * (3 * PX_PER_MODULE) + 1
                    crop = cv2.adaptiveThreshold(crop, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, block, 5)
        except cv2.error:
            return None
        t = self._timing
        calls, px, calls0, px0, codes0 = t.get("budget", (self.zbar_budget, ZBAR_PIXELS, 0, 0, 0))
        new = t["codes"] - codes0
        n = t["codes"]
        over = (t["zbar_calls"] - calls0 >= calls + ZBAR_CALLS_PER_CODE * new
                or t["zbar_px"] - px0 + crop.size > px + ZBAR_PIXELS_PER_CODE * new
                or t["zbar_calls"] >= FRAME_SHARE * self.zbar_budget + ZBAR_CALLS_PER_CODE * n
                or t["zbar_px"] + crop.size > FRAME_SHARE * ZBAR_PIXELS + ZBAR_PIXELS_PER_CODE * n)
        if over:
            # past the budget only a triplet with counted timing patterns, and only so far
            if not (self._exempt and t.get("exempt_calls", 0) < EXEMPT_CALLS
                    and t.get("exempt_px", 0) + crop.size <= EXEMPT_PIXELS):
                t["zbar_over"] = True      # spent: on textures ZBar can take 50 ms a crop
                return None
            t["exempt_calls"] = t.get("exempt_calls", 0) + 1
            t["exempt_px"] = t.get("exempt_px", 0) + crop.size
        t["zbar_calls"] += 1
        t["zbar_px"] += crop.size
        return self._zbar.read(crop)


def _roi(spots, h: int, w: int, modules: float = ROI_MODULES):
    """Disjoint rectangles (x0, y0, x1, y1) around the left-over finder patterns (x, y, module, ...) out to
    `modules` modules, or None for the whole frame when they would cover more than ROI_MAX_FRACTION of
    it. Each is the box of a group of patterns whose boxes overlap, so that patterns far apart get a
    rectangle each (bench/synth.py's 4K frame of texture, four left-overs far apart: four boxes, 2.6 Mpx
    instead of the frame's 8.3). A box's sides are powers of two (at least ROI_MIN_SIDE) or the frame's, moved inside the
    frame rather than cut: the OpenCL backend keeps buffers, and PoCL its compiled work-group variants,
    per image size, so a few sizes only (with sizes on a 64 px grid the node's memory grew 26 % over a
    500-frame soak)."""
    if not spots:
        return None
    a = np.array(spots, np.float64)
    r = np.maximum(modules * a[:, 2], ROI_MIN)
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
    return boxes


def _box(a: np.ndarray, r: np.ndarray, h: int, w: int):
    """The box of _roi around patterns a (x, y, ...) with radii r."""
    lo = np.array([np.min(a[:, 0] - r), np.min(a[:, 1] - r)])
    hi = np.array([np.max(a[:, 0] + r), np.max(a[:, 1] + r)])
    out = []
    for k, size in enumerate((w, h)):
        need = max(int(np.ceil(hi[k] - lo[k])), 1)
        side = max(ROI_MIN_SIDE, 1 << (need - 1).bit_length())
        if side >= size:
            out.append((0, size))
            continue
        c = 0.5 * (lo[k] + hi[k])
        o = int(min(max(round(c - side / 2), 0), size - side))
        out.append((o, o + side))
    (x0, x1), (y0, y1) = out
    return x0, y0, x1, y1


def _leftover_module(fp, left) -> float:
    """Typical module size of the left-over finder patterns, for the window of the next pass: their
    median weighted by the square of their hits. A code's lost finders are big, seen on 20-40 lines
    each; texture makes many small ones of 4-5 hits that would pull a plain median down (a dark
    4032x3024 photo: four finders of two codes at 16-17 px among 32 texture patterns at 2-6 px asked for a
    window of 21, not ~99; weighted by hits alone the two sides came out even, and the grey conversion
    decided between them)."""
    idx = np.asarray(left)
    m = fp.module[idx]
    o = np.argsort(m)
    cw = np.cumsum(np.asarray(fp.strength, np.float64)[idx][o] ** 2)
    return float(m[o][np.searchsorted(cw, 0.5 * cw[-1])])


def check_odd(w: int) -> int:
    """A threshold window: odd, 15..MAX_WINDOW."""
    return min(max(int(w), 15), MAX_WINDOW) | 1


def _result(q: Quad, res) -> QRCode:
    text, data, points = res
    corners, mirrored = _code_order(q, points)
    return QRCode(data=data, text=text, corners=corners, inverted=bool(q.pol), mirrored=mirrored,
                  module_size=q.module, size=q.size)


def stretch_contrast(grey: np.ndarray, min_range: int = 64) -> np.ndarray:
    """A frame whose grey levels span less than min_range (between the 0.5 % and 99.5 % points: a dark
    or washed-out shot) is stretched to the full range. The threshold offset C is in grey levels, so in
    a frame with 10 levels of contrast nothing would be dark; ZBar likes the contrast too."""
    hist = cv2.calcHist([grey], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist) / max(hist.sum(), 1.0)
    lo = int(np.searchsorted(cdf, 0.005))
    hi = int(np.searchsorted(cdf, 0.995))
    if hi - lo >= min_range or hi <= lo:
        return grey
    lut = np.clip((np.arange(256) - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)
    return cv2.LUT(grey, lut)


def _code_order(quad: Quad, points: np.ndarray):
    """The code's corners in its own order (TL, TR, BR, BL) and whether it is mirrored.

    ZBar reports a QR code's corners as TL, BL, BR, TR of the code, in crop pixels. When each lies
    within two modules of a crop corner of our quad, our (sub-pixel) corners are kept, reordered; when
    not, the triplet was not the code's own (in a dense scene, one finder from a neighbour) and ZBar's
    corners, mapped back to the image, stand. A mirrored code has its corners counter-clockwise."""
    corners = quad.corners
    if points is not None and len(points) == 4:
        lo = QUIET * PX_PER_MODULE
        hi = (QUIET + quad.size) * PX_PER_MODULE
        crop_corners = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], np.float64)
        d = np.linalg.norm(points[:, None, :] - crop_corners[None, :, :], axis=2)
        idx = np.argmin(d, axis=1)                     # ZBar's TL, BL, BR, TR -> our corner index
        if len(set(idx.tolist())) == 4 and d[np.arange(4), idx].max() <= 2 * PX_PER_MODULE:
            corners = quad.corners[[idx[0], idx[3], idx[2], idx[1]]]
        else:
            h = homography(quad.corners, quad.size)
            back = cv2.perspectiveTransform(points.reshape(-1, 1, 2).astype(np.float64), np.linalg.inv(h))
            back = back.reshape(4, 2)
            corners = back[[0, 3, 2, 1]]
    return corners, bool(_signed_area(corners) < 0)


def _signed_area(c: np.ndarray) -> float:
    x, y = c[:, 0], c[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _area(c: np.ndarray) -> float:
    x, y = c[:, 0], c[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _inside_many(quad: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Which points lie inside a convex quad (either winding)."""
    e = np.roll(quad, -1, axis=0) - quad                       # edges
    rel = pts[:, None, :] - quad[None, :, :]
    cross = e[None, :, 0] * rel[:, :, 1] - e[None, :, 1] * rel[:, :, 0]
    return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)


def _inside(quad: np.ndarray, p: np.ndarray) -> bool:
    return cv2.pointPolygonTest(quad.astype(np.float32).reshape(-1, 1, 2), (float(p[0]), float(p[1])), False) >= 0


_default: Reader | None = None
_default_lock = threading.Lock()


def decode(image, **kwargs) -> list[QRCode]:
    """Read every QR code in an image with a shared default Reader (or a new one when kwargs are given)."""
    global _default
    if kwargs:
        return Reader(**kwargs).decode(image)
    with _default_lock:
        if _default is None:
            _default = Reader()
    return _default.decode(image)
