"""Reading a triplet (stages 5-7 for one candidate): its quad located, its guesses tried best first until one
reads: module grids by the grid decoder (qr/), crops by ZBar under the frame's ZBar budget.

The guesses of a quad come from a generator (cf. zxing-cpp's SampleQR): its module grid sampled through the
quad, then registered on the function patterns; then its crop and the crop binarized for ZBar (a code whose grid
the quad misplaces: ZBar finds the code in the crop itself); then the other fourth-corner guesses; then, from
version 2 on, the homography through the alignment pattern; then the bent grid. The caller stops at the first
that reads, so the later guesses cost nothing then. With ReaderOptions.decoder="zbar" every rendering goes to ZBar
(the grids drawn as pictures) in the order the reader had before the grid decoder: the crop first.
"""
from __future__ import annotations

import time

import cv2
import numpy as np

from .corners import Quad, alignment_quad, locate
from .finders import FinderPatterns
from .frame import Frame
from .geometry import area, signed_area
from .grouping import Triplet
from .probes import timing_size, transition_rate
from .qr import read_grid
from .qr.decode import NO_FORMAT, NOT_A_SIZE
from .rectify import PX_PER_MODULE, QUIET, homography, sample_grid
from .renderings import GRIDS, grid_of, render, render_ppm
from .result import QRCode

UNCOUNTED = object()     # a triplet whose timing patterns were not counted yet
_SIZE_FROM_TIMING = 25   # estimated sizes from which the timing patterns are counted
_MIN_TRANSITIONS = 0.36  # an uncounted quad whose modules change less often than this is texture
_LARGE_UNCOUNTED = 60    # uncounted quads this large get the crops only (docs/tuning.md)
_SHARP_SIZE = 33        # codes up to this size get the sharpest fourth corner's grid (larger: it cost more than ZBar)
_REFIT_ERRORS = 6        # a grid read with this many codewords corrected has its corners fitted to the symbol read
                         # (fewer: the corners' error hardly changes, docs/tuning.md "Grid decoder")


def timing_count(grey: np.ndarray, fp: FinderPatterns, t: Triplet, scale: float):
    """probes.timing_size of a triplet found at 1/scale, counted on the full-resolution frame."""
    centres = np.stack([fp.x[[t.tl, t.tr, t.bl]], fp.y[[t.tl, t.tr, t.bl]]], axis=1) * scale
    mod = (float(fp.module_along(t.tl, centres[2] - centres[0])) * scale,
           float(fp.module_along(t.tl, centres[1] - centres[0])) * scale)
    return timing_size(grey, centres, mod, int(fp.pol[t.tl]))


def guesses(frame: Frame, quad: Quad, centres: np.ndarray, crops_only: bool, likely: bool = False):
    """(quad, rendering) pairs to try, most likely first; computed only as far as they are asked for.
    likely: a code is likely here (a small one, or one whose timing patterns counted its size), so the
    sharpened crop is worth its ZBar call too, where the frame's options ask for it. The bent grid, last,
    is gated by its own fit to the code's patterns (bent_grid.MIN_FIT)."""
    zbar = frame.decoder == "zbar"
    aligned = []            # the alignment pattern's quad, once looked for

    def alignment():
        if not aligned:
            aq = alignment_quad(frame.grey, quad, centres) if 25 <= quad.size <= 177 else None
            if aq is not None:
                frame.candidates.append(aq)
            aligned.append(aq)
        return aligned[0]

    if zbar:
        first = ("crop",) if crops_only else ("crop", "grid", "binarized", "plaingrid")
    else:
        # the grids cost no ZBar call; a large uncounted quad (texture, mostly) gets the plain one only
        first = ("plaingrid",) if crops_only else ("plaingrid", "aligned", "grid") + (
            ("sharpgrid",) if quad.size <= _SHARP_SIZE else ()) + ("crop", "binarized")
    for how in first:
        if how == "aligned":
            # the homography through the finder and alignment centres, sampled plain: it reads 2 of 3 of the grids
            # that the registration reads after the plain one failed, at a tenth of its cost (docs/tuning.md)
            if alignment() is not None:
                yield alignment(), "plaingrid"
            continue
        yield quad, how
    if crops_only and not zbar:
        yield quad, "crop"
    if likely and frame.sharpened and not crops_only:
        yield quad, "sharpened"       # blurred codes (bench/hardcases.py blur bins; docs/tuning.md)
    # the fourth corner can be misled by perspective or clutter beside the code: other guesses, the first
    # one's grid too, and every one's for version 1, whose grids are small (zxing-cpp's qrcode-2/#1086.png;
    # every one's for larger codes spent budgets: docs/tuning.md)
    for k, br in enumerate(quad.other_fourths()):
        q = quad.with_fourth(br)
        grid = k == 0 or q.size < 25
        if crops_only:
            hows = ("crop",)
        elif zbar:
            hows = ("crop", "grid", "binarized") if grid else ("crop", "binarized")
        else:
            hows = ("grid", "crop", "binarized") if grid else ("crop", "binarized")
        for how in hows:
            yield q, how
    aq = alignment()
    if aq is not None:
        for how in ("grid",) if crops_only else ("crop", "grid") if zbar else ("grid", "crop"):
            yield aq, how
    if frame.bent:
        # curved codes (bench/hardcases.py cylinder bins; docs/tuning.md), large uncounted ones too: curvature
        # defeats the timing count, and the grid's own fit to the patterns (bent_grid.MIN_FIT) turns texture away
        yield quad, "bentgrid"
        # a bent code's edges mislead the fourth corner by many modules, and its timing patterns do not count:
        # then where the three finders put it by a parallelogram starts the search nearer its patterns
        # (cylinder 40 degrees at 1920x1080; a counted code is flat enough, and under perspective the
        # parallelogram is the worse guess: docs/tuning.md)
        par = quad.corners[1] + quad.corners[3] - quad.corners[0]
        if not likely and np.hypot(*(par - quad.corners[2])) > quad.module:
            yield quad.with_fourth(par), "bentgrid"


def read_triplet(frame: Frame, dark: np.ndarray, fp: FinderPatterns, t: Triplet, scale: float = 1,
                 counted=UNCOUNTED):
    """The code of a triplet (found on the frame at 1/scale) or None. counted: the size its timing
    patterns counted (None: they do not count one), UNCOUNTED to count them here when the code is large."""
    grey = frame.grey
    # a triplet whose timing patterns counted a valid size is not texture: it may exceed the budget a little
    exempt = counted is not None and counted is not UNCOUNTED
    quad = locate(dark, fp, t)
    if scale != 1:
        quad = quad.scaled(scale)    # found on the scaled-down frame; read from the full one
    centres = np.stack([fp.x[[t.tl, t.tr, t.bl]], fp.y[[t.tl, t.tr, t.bl]]], axis=1) * scale
    n = 0           # not counted (a small code)
    if quad.size >= _SIZE_FROM_TIMING:
        # the finder spacing over their module gives the size; the timing patterns count it
        n = timing_count(grey, fp, t, scale) if counted is UNCOUNTED else counted
        exempt = n is not None
        if n is not None and n != quad.size:
            quad = Quad(quad.corners, n, quad.module * quad.size / n, quad.pol, quad.finders, quad.alternatives)
    frame.candidates.append(quad)
    if n is None and transition_rate(grey, quad.corners, quad.size) < _MIN_TRANSITIONS:
        frame.stats.rejected["smoother than a code"] += 1
        return None
    # texture's triplets rarely count a size: the sharpened crop (one more ZBar call) only where a code is likely
    for q, how in guesses(frame, quad, centres, crops_only=n is None and quad.size >= _LARGE_UNCOUNTED,
                          likely=n is not None):
        code = read_quad(frame, q, how, exempt)
        if code is not None:
            return code
        if frame.budget.spent:
            break       # the later guesses' crops are as large: refused as well
    frame.stats.rejected["ZBar budget spent" if frame.budget.spent else "no guess read"] += 1
    return None


def read_quad(frame: Frame, quad: Quad, how: str, exempt: bool = False):
    """One rendering of a located code read: a grid by the grid decoder, a crop (and with decoder="zbar" a drawn
    grid too) by ZBar if the budget allows. The QRCode, or None."""
    if not np.all(np.isfinite(quad.corners)) or area(quad.corners) < 49:
        return None
    if frame.budget.past_deadline():
        frame.budget.spent = True       # no rendering either: the grid's registration takes up to ~20 ms
        return None
    grey = frame.grid_grey if frame.grid_grey is not None and how in GRIDS else frame.grey
    stop = frame.budget.past_deadline
    if how in GRIDS and frame.decoder == "grid":
        read = []

        def accept(dark, corners):
            """A registration round's grid that reads ends the registration."""
            code = read_modules(frame, quad, dark, corners, grey, count=False)
            read.append(code)
            return code is not None

        try:
            got = grid_of(grey, quad.corners, quad.size, quad.pol, how, stop=stop, deblur=frame.deblur,
                          accept=accept if how == "grid" else None)
        except cv2.error:
            return None
        if got is None:
            return None
        return read[-1] if read and read[-1] is not None else read_modules(frame, quad, *got, grey=grey)
    if frame.zbar is None:
        return None     # no ZBar here (reader._zbar): the grids only
    try:
        crop = render(grey, quad.corners, quad.size, quad.pol, how, stop=stop, deblur=frame.deblur, crops=frame.crops)
    except cv2.error:
        return None
    if crop is None:
        return None     # a bent grid that the code's patterns do not fit, or a grid the deadline ended
    if not frame.budget.allow(crop.size, exempt, len(frame.found)):
        return None
    t0 = time.perf_counter()
    try:
        res = frame.zbar.read(crop, timeout=frame.budget.remaining_zbar())
    except TimeoutError:
        # ZBar goes on in the background; no more ZBar this frame (cut short when the deadline was the bound)
        frame.budget.spent = True
        frame.budget.past_deadline()
        return None
    finally:
        frame.budget.spend(time.perf_counter() - t0)
    if res is None:
        return None
    text, data, points = res
    if render_ppm(how) != PX_PER_MODULE:
        points = points * (PX_PER_MODULE / render_ppm(how))    # ZBar's points in crop pixels of 4 ppm
    return to_result(quad, (text, data, points))


def read_modules(frame: Frame, quad: Quad, dark: np.ndarray, corners: np.ndarray, grey: np.ndarray,
                 count: bool = True):
    """The grid decoder on a quad's module grid (sampled through `corners`: the quad's, or registered), as it is
    and transposed (a mirrored code): the QRCode, or None with the reason counted in the frame's stats. A grid
    read with many errors was sampled through corners partly off (error correction read it all the same): its
    corners are fitted again to every module of the symbol read (rectify.sample_grid's registration).
    count: the reason a grid did not read goes into the stats (not for registration rounds' grids)."""
    got, why = read_grid(dark)
    if got is None and why != NOT_A_SIZE:
        got, why2 = read_grid(dark, mirrored=True)
        why = why if why2 == NO_FORMAT else why2
    if got is None:
        if count:
            frame.stats.rejected[why] += 1
        return None
    if got.errors >= _REFIT_ERRORS:
        n = quad.size
        fit = sample_grid(grey, corners, n, bool(quad.pol), register=True, deblur=frame.deblur,
                          template=(np.ones((n, n), bool), got.modules), fourth_only=True)
        if fit is not None:
            corners = fit[1]
    # the three finders' corners are measured (corners.ring_corners), the fourth estimated: the quad's corners are
    # the code's, but for a fourth corner that the grid which read was sampled a module or more away from
    # (registration's shifts centre the samples; they do not move the finders' edges: test_pose.py's sweep)
    out = quad.corners.copy()
    if np.hypot(*(corners[2] - out[2])) >= quad.module:
        out[2] = corners[2]
    # the grid's columns run TL -> TR of the quad; read transposed, the code's own TR is the quad's BL
    corners = out[[0, 3, 2, 1]] if got.mirrored else out
    return QRCode(data=got.data, text=got.text, corners=corners, inverted=bool(quad.pol),
                  mirrored=bool(signed_area(corners) < 0), module_size=quad.module, size=quad.size,
                  level=got.level, mask=got.mask, errors=got.errors, structured_append=got.structured_append)


def to_result(q: Quad, res) -> QRCode:
    """A QRCode from ZBar's (text, data, corner points in crop pixels of PX_PER_MODULE) on a crop of quad q."""
    text, data, points = res
    corners, mirrored = code_order(q, points)
    return QRCode(data=data, text=text, corners=corners, inverted=bool(q.pol), mirrored=mirrored,
                  module_size=q.module, size=q.size)


def code_order(quad: Quad, points: np.ndarray):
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
            # OpenCV's inverse, not NumPy's: OpenBLAS solves even a 3x3 on its threads, which then spin for
            # ~0.1 s on the other core (the node's CPU 104 -> 72 %, docs/tuning.md)
            h = homography(quad.corners, quad.size)
            back = cv2.perspectiveTransform(points.reshape(-1, 1, 2).astype(np.float64), cv2.invert(h)[1])
            corners = back.reshape(4, 2)[[0, 3, 2, 1]]
    return corners, bool(signed_area(corners) < 0)
