"""Homography rectification (stage 6): the code's four corners onto a square crop with a quiet zone."""
from __future__ import annotations

from typing import Optional

import cv2
import numpy as np

from . import sampling as S
from .qr.layout import function_patterns, version_of

QUIET = 4          # modules of margin around the code in the crop
PX_PER_MODULE = 4  # ZBar reads reliably from about 3 px per module up
GRID_PPM = 2       # a re-rendered grid is a perfect picture: ZBar reads versions 1-40 at 2 px a module,
                   # in a quarter of the pixels and time (test_rectify.py::test_grid_renders_read_at_grid_ppm)


def homography(corners: np.ndarray, size: int, ppm: int = PX_PER_MODULE, quiet: int = QUIET) -> np.ndarray:
    """3x3 matrix that maps image pixels to crop pixels (corners TL, TR, BR, BL -> the square)."""
    lo = quiet * ppm
    hi = (quiet + size) * ppm
    dst = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], np.float32)
    return cv2.getPerspectiveTransform(corners.astype(np.float32), dst)


def rectify(grey: np.ndarray, corners: np.ndarray, size: int, ppm: int = PX_PER_MODULE,
            quiet: int = QUIET, background: int = 255) -> np.ndarray:
    """Square uint8 crop of side (size + 2 quiet) * ppm with the code upright. Outside the image the
    crop is `background` (the quiet-zone colour), so a code touching the image border gets its quiet zone."""
    side = (size + 2 * quiet) * ppm
    h = homography(corners, size, ppm, quiet)
    return cv2.warpPerspective(grey, h, (side, side), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                               borderValue=int(background))


def module_samples(grey: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """The grey (float32, size x size) at the module centres pts (size, size, 2), image px (cv2.remap's bilinear,
    which _bilinear computes bit for bit)."""
    return cv2.remap(grey, np.ascontiguousarray(pts, np.float32), None, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(np.float32)   # one 2-channel map: the same samples


def darker(vals: np.ndarray, inverted: bool = False) -> np.ndarray:
    """True where a module sample is darker (lighter, inverted) than the mean of those around it
    (max(5, size / 4) modules)."""
    k = max(5, vals.shape[0] // 4) | 1
    mean = cv2.blur(vals, (k, k), borderType=cv2.BORDER_REPLICATE)
    return vals > mean if inverted else vals < mean


_NEIGHBOURS = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], np.float32) / 4
DEBLUR = 1.0        # blur_deconvolve's amount for the grids (docs/tuning.md: 0.5 and 2 read fewer)
HOPELESS = 0.55     # sample_modules: below this share of right function-pattern modules a grid is no code's


def blur_deconvolve(vals: np.ndarray, amount: float) -> np.ndarray:
    """Module samples (size x size float32) with their neighbours' share taken out: v + amount * (v - mean
    of the 4 neighbours). Blur of half a module or more mixes each module centre with its neighbours, until a
    lone module is nearer its surroundings' grey than its own (blurred/image005's timing patterns)."""
    return vals + amount * (vals - cv2.filter2D(vals, -1, _NEIGHBOURS, borderType=cv2.BORDER_REPLICATE))


def best_dark(grey: np.ndarray, pts: np.ndarray, inverted: bool, mask: np.ndarray, fdark: np.ndarray,
              deblur: bool = True):
    """(dark, score): of the plain and the deblurred module decisions (darker, blur_deconvolve) of the grey at
    pts (size, size, 2), the one whose function patterns (mask, fdark: size x size) agree with the standard's
    in more modules (the plain one on a tie; deblur False: the plain one); score is that count."""
    return S.decide_best(S.samples_at(grey, np.ascontiguousarray(pts, np.float32)), bool(inverted), mask, fdark,
                         deblur)


def sample_modules(grey: np.ndarray, corners: np.ndarray, size: int, inverted: bool = False,
                   register: bool = False, stop=None, deblur: bool = True) -> Optional[np.ndarray]:
    """The module grid of sample_grid alone (size x size bool), or None."""
    got = sample_grid(grey, corners, size, inverted, register, stop, deblur)
    return None if got is None else got[0]


class _Accepted(Exception):
    """sample_grid's accept() took the grid of a registration round: no more rounds."""


def sample_grid(grey: np.ndarray, corners: np.ndarray, size: int, inverted: bool = False,
                register: bool = False, stop=None, deblur: bool = True, template=None, accept=None,
                fourth_only: bool = False):
    """(size x size bool array, True where a module is dark (light for an inverted code), the corners it was
    sampled through): grey sampled at module centres through the homography, thresholded against the local
    mean of the samples (sampling.py). None when registering gave up or was stopped.

    register: the variant of the grid kept whose function patterns (finders, timing, alignment) come out
    most like the standard's. For version 2 and up the fourth corner first, moved by up to two modules
    (it is the one estimated, not measured: a shadowed code's was 2 modules off and read once moved),
    then the whole grid shifted by up to a quarter module and scaled by up to 1.5 % (corners a third of
    a module off put the samples on module edges: a lots-sheet code had 35 of 441 modules wrong from
    corners 2.5 px off its labelled ones, and read once registered). A grid whose function patterns agree in
    fewer than HOPELESS of their modules after the first round of candidates is no code's: None (no grid
    that read was below 0.65 there, docs/tuning.md). stop: a callable asked between the rounds of candidates;
    when it says True (the frame's deadline) the grid is abandoned: None.
    deblur: each grid's modules decided plain and deblurred, the better on the function patterns (best_dark).
    template: (mask, dark) size x size to register on instead of the function patterns (a symbol read: all of
    its modules, for its corners). accept(dark, corners): asked of the kept grid, before registering and after
    each round that changed it; True ends the registration there (the grid decoder read it: the rounds left
    could only have moved it within what reads). fourth_only: the fourth corner's two rounds alone, for a refit
    that keeps only that corner (guesses.read_modules: the same corner error on the BoofCV dev half at 1080p as
    all seven rounds, for 32 candidate grids instead of 142; docs/tuning.md)."""
    corners = np.ascontiguousarray(corners, np.float64)
    inverted = bool(inverted)
    if not version_of(size):
        h = S.homography(S._unit(size), corners.astype(np.float32))
        out = np.empty((size, size), np.bool_)
        S.decide(S.grid_samples(grey, h, size).astype(np.int64), inverted, out)
        return out, corners
    # C-contiguous bool (a mirrored symbol's modules are a transpose): one compiled signature, warm_up's
    mask, fdark = (function_patterns(size) if template is None
                   else (np.ascontiguousarray(a, np.bool_) for a in template))
    dark, score = S.sample_at(grey, corners, size, inverted, mask, fdark, deblur)
    most = int(np.count_nonzero(mask))      # every function-pattern module right: no candidate can score more
    if not register:
        return dark, corners
    if score < HOPELESS * most:
        return None                         # before any round too: no grid that read started below it
    state = (corners.copy(), dark, np.array([score], np.int64))     # the candidate kept: updated in place
    asked = [-1]                            # the score of the last grid accept() was asked of
    args = (grey, size, inverted, mask, fdark, deblur)
    coarse, fine = np.array([-2.0, -1.0, 0.0, 1.0, 2.0]), np.array([-0.5, 0.0, 0.5])

    def offer():
        if accept is not None and state[2][0] != asked[0]:
            asked[0] = state[2][0]
            if accept(state[1], state[0]):
                raise _Accepted

    def rounds(*which):
        """False when stop() said so before one of them."""
        for r in which:
            if state[2][0] >= most:
                break                       # every module right: no candidate can score more
            if stop is not None and stop():
                return False
            if r == "shift":
                S.shift_scale_round(*args, *state, most)
            else:
                S.fourth_round(*args, *state, most, coarse if r == "fourth" else fine)
            offer()
        return True

    def hopeless():
        return state[2][0] < HOPELESS * most

    def copy():
        return state[0].copy(), state[1].copy(), state[2].copy()

    def restore(saved):
        for a, b in zip(state, saved):
            a[:] = b

    try:
        offer()
        if fourth_only:
            rounds("fourth", "fine")
            return state[1], state[0]
        if size < 25 or size > 101:
            if not rounds("shift"):
                return None
            return None if hopeless() else (state[1], state[0])
        # greedy in either order (each can mislead the other), the better of the two
        start = copy()
        if not rounds("fourth", "fine"):
            return None
        if hopeless():
            return None
        if not rounds("shift"):
            return None
        first = copy()
        restore(start)
        asked[0] = -1
        if not rounds("shift", "fourth", "fine", "shift"):
            return None
        if first[2][0] > state[2][0]:
            restore(first)
        return state[1], state[0]
    except _Accepted:
        return state[1], state[0]


def render_grid(grey: np.ndarray, corners: np.ndarray, size: int, ppm: int = GRID_PPM,
                quiet: int = QUIET, inverted: bool = False, register: bool = True, stop=None,
                deblur: bool = True) -> Optional[np.ndarray]:
    """The module grid sampled (sample_modules) and rendered as a clean code: `size` x `size` modules of
    ppm px with a white quiet zone, the function patterns (finders, timing, alignment) drawn as the
    standard has them. ZBar then reads a perfect picture; a damaged, stained or unevenly lit code
    that confuses ZBar's own sampling of a crop, or its finder search, often reads this way (ZBar finds
    the code by its finder patterns first: a stain in one of them hides the whole code from it).
    None when stop (sample_modules) ended it."""
    dark = sample_modules(grey, corners, size, inverted, register=register, stop=stop, deblur=deblur)
    return None if dark is None else draw_grid(dark, size, ppm, quiet)


def draw_grid(dark: np.ndarray, size: int, ppm: int = GRID_PPM, quiet: int = QUIET) -> np.ndarray:
    """A sampled module grid (True = dark) drawn as a clean code for ZBar: the function patterns as the
    standard has them, ppm px a module, a white quiet zone."""
    if version_of(size):
        mask, fdark = function_patterns(size)
        dark = np.where(mask, fdark, dark)
    side = size + 2 * quiet
    out = np.full((side, side), 255, np.uint8)
    out[quiet:quiet + size, quiet:quiet + size] = np.where(dark, 0, 255)
    return cv2.resize(out, (side * ppm, side * ppm), interpolation=cv2.INTER_NEAREST)
