"""Tracking (ReaderOptions.track, for a stream): the previous frame's codes read again first, at their corners.

A camera at 30 Hz sees a code in about the same place for many frames. Its module grid at the last corners reads
without ZBar while it has moved less than about a third of a module; else its crop there reads in one ZBar call,
wherever in the crop's quiet zone (4 modules) the code has moved, since ZBar finds the code in the crop itself. The first pass still scans the whole frame (new codes are found as without tracking): a
triplet of finder patterns inside a tracked code gives it this frame's located corners (relocate), without
ZBar; the other triplets touching it are not read, and the passes that codes not read or finder patterns
left over would ask for are not planned. Each code keeps a thumbnail of its crop: where this frame's no longer
looks like it (a new scene, the camera turned away), no ZBar call is made.

A triplet that no guess read (a damaged code, texture) is as likely to fail again on the next frame: its finder
centres are kept (Miss), and a triplet this frame whose three centres lie within MISS_MODULES of a miss's is
skipped (counted as a failure) until it has been skipped RETRY - 1 frames in a row, then tried again.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List

import cv2
import numpy as np

from .corners import Quad, locate
from .frame import Frame, PassState, covered
from .geometry import diagonal_intersection, signed_area
from .guesses import read_quad
from .rectify import rectify
from .result import QRCode

MAX_TRACKED = 64       # codes of the previous frame tried at most (a sheet of 60 is the densest scene seen)
THUMB = 8              # thumbnail side, px: 8 x 8 means of the crop (quiet zone included)
MIN_LIKENESS = 0.5     # normalised correlation of the thumbnails below which a code is not tried (test_tracking.py)
RETRY = 3              # a triplet that failed is tried again on every RETRY-th frame while it stays (docs/tuning.md)
MISS_MODULES = 2.0     # how far (its modules, at least MISS_PX) a miss's finder centres may move a frame
MISS_PX = 4.0
RELOCATE_TRIES = 3     # triplets inside a tracked code located a frame at most, to relocate it (relocate_by)


@dataclass
class Track:
    """A code read in the previous frame: where, and what its crop looked like."""
    quad: Quad           # its corners clockwise in the image (a mirrored code's reversed), as located
    thumb: np.ndarray    # THUMB x THUMB float32


@dataclass
class Miss:
    """A triplet that no guess read: its finder centres (TL, TR, BL, frame pixels), its module, and the frames in a
    row it has been skipped since."""
    centres: np.ndarray
    module: float
    skipped: int = 0


def known_miss(misses: List[Miss], centres: np.ndarray, module: float):
    """The miss of the last frame whose centres are each within MISS_MODULES of these (None if none)."""
    for m in misses:
        reach = max(MISS_MODULES * max(m.module, module), MISS_PX)
        if np.all(np.hypot(*(m.centres - centres).T) <= reach):
            return m
    return None


def thumbnail(grey: np.ndarray, quad: Quad) -> np.ndarray:
    """The quad's crop (1 px a module, quiet zone included) shrunk to THUMB x THUMB means."""
    crop = rectify(grey, quad.corners, quad.size, ppm=1)
    return cv2.resize(crop, (THUMB, THUMB), interpolation=cv2.INTER_AREA).astype(np.float32)


def likeness(a: np.ndarray, b: np.ndarray) -> float:
    """Normalised correlation of two thumbnails (-1..1; 0 when either is flat)."""
    a, b = a - a.mean(), b - b.mean()
    den = float(np.sqrt((a * a).sum() * (b * b).sum()))
    return float((a * b).sum()) / den if den > 1e-6 else 0.0


def tracks_of(grey: np.ndarray, codes: List[QRCode]) -> List[Track]:
    """The tracks of a frame's codes (those of a known size), at most MAX_TRACKED."""
    out = []
    for code in codes[:MAX_TRACKED]:
        if code.size < 21 or not np.all(np.isfinite(code.corners)):
            continue
        corners = code.corners[[0, 3, 2, 1]] if signed_area(code.corners) < 0 else code.corners
        quad = Quad(np.array(corners, np.float64), code.size, code.module_size, int(code.inverted), (), [])
        try:
            out.append(Track(quad, thumbnail(grey, quad)))
        except cv2.error:
            continue
    return out


def read_tracked(frame: Frame, tracks: List[Track]) -> int:
    """Reads each track's crop on this frame where its thumbnail still looks alike; adds the codes read to
    frame.found and frame.relocate (their corners the last frame's, or ZBar's where the code moved by more
    than two modules: guesses.code_order) and returns how many."""
    n = 0
    for t in tracks:
        if frame.budget.past_deadline():
            break
        try:
            alike = likeness(thumbnail(frame.grey, t.quad), t.thumb) >= MIN_LIKENESS
        except cv2.error:
            continue
        if not alike:
            frame.stats.rejected["tracked: the scene changed"] += 1
            continue
        # its module grid at the last corners first (no ZBar: a code that moved under a third of a module reads
        # so, docs/tuning.md "Tracking"), then its crop for ZBar, which finds it anywhere in the quiet zone
        code = (read_quad(frame, t.quad, "plaingrid", exempt=True) if frame.decoder == "grid" else None) \
            or read_quad(frame, t.quad, "crop", exempt=True)
        if code is None:
            frame.stats.rejected["tracked: not read again"] += 1
            continue
        if not frame.accept(code):
            continue
        frame.relocate.append(code)
        n += 1
    return n


def mark_patterns(frame: Frame, ps: PassState) -> None:
    """ps.tracked: for each of the pass's finder patterns, the index in frame.relocate of the tracked code it
    is in, or -1."""
    ps.tracked = np.full(len(ps.fp), -1)
    for k, code in enumerate(frame.relocate):
        ps.tracked[covered(code, ps.centres, ps.fp.module * ps.scale)] = k


def relocate_by(frame: Frame, ps: PassState, t) -> None:
    """A triplet whose three patterns are inside one tracked code gives it this frame's located corners: the best
    RELOCATE_TRIES such triplets of a code at most, until one does (a large code's data makes hundreds of
    triplets inside it: 300 locates, 140 ms a frame on high_version/image006 at 1080p, docs/tuning.md)."""
    k = {int(ps.tracked[i]) for i in (t.tl, t.tr, t.bl)}
    if len(k) != 1 or min(k) < 0:
        return
    k = k.pop()
    tries = frame.relocations.get(k, 0)
    if tries < 0 or tries >= RELOCATE_TRIES:
        return                                       # relocated (-1), or tried enough
    code = frame.relocate[k]
    quad = locate(ps.dark, ps.fp, t)
    if relocate(code, quad.scaled(ps.scale) if ps.scale != 1 else quad):
        ps.cover(code)
        frame.relocations[k] = -1
    else:
        frame.relocations[k] = tries + 1


def relocate(code: QRCode, quad: Quad) -> bool:
    """A tracked code's corners from a quad located this frame by finder patterns inside it, in the code's
    order (each of its corners the nearest of the quad's, all within two modules); False when they do not
    match so (the code keeps its corners)."""
    d = np.linalg.norm(code.corners[:, None, :] - quad.corners[None, :, :], axis=2)
    idx = np.argmin(d, axis=1)
    if len(set(idx.tolist())) < 4 or d[np.arange(4), idx].max() > 2 * code.module_size:
        return False
    code.corners = quad.corners[idx].astype(np.float64)
    code.center = diagonal_intersection(code.corners)
    code.module_size = float(quad.module)
    return True
