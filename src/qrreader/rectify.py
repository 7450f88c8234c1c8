"""Homography rectification (stage 6): the code's four corners onto a square crop with a quiet zone."""
from __future__ import annotations

from typing import Optional

import cv2
import numpy as np

from .image import unsharp

QUIET = 4          # modules of margin around the code in the crop
PX_PER_MODULE = 4  # ZBar reads reliably from about 3 px per module up
GRIDS = ("grid", "plaingrid", "bentgrid")   # render's module grids (the others are crops of the image)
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


def module_centres(corners: np.ndarray, size: int, mx: np.ndarray, my: np.ndarray) -> np.ndarray:
    """Image positions (k, 2) of module centres (mx, my) (module indices) of a code with these corners."""
    src = np.array([[0, 0], [size, 0], [size, size], [0, size]], np.float32)
    h = cv2.getPerspectiveTransform(src, corners.astype(np.float32))
    pts = np.stack([mx + 0.5, my + 0.5], axis=-1).astype(np.float32).reshape(-1, 1, 2)
    return cv2.perspectiveTransform(pts, h).reshape(-1, 2)


def dark_at(grey: np.ndarray, pts: np.ndarray, inverted: bool = False) -> np.ndarray:
    """size x size bool array from the module centres pts (size, size, 2), image px: True where the grey
    there is darker (lighter, inverted) than the mean of the samples around it (max(5, size / 4) modules)."""
    return darker(module_samples(grey, pts), inverted)


def module_samples(grey: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """The grey (float32, size x size) at the module centres pts (size, size, 2), image px."""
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
    """(dark, score): of the plain and the deblurred module decisions (darker), the one whose function
    patterns agree with the standard's in more modules (the plain one on a tie; deblur False: the plain
    one); score is that count."""
    vals = module_samples(grey, pts)
    best = None
    for v in (vals, blur_deconvolve(vals, DEBLUR)) if deblur else (vals,):
        d = darker(v, inverted)
        sv = int(np.count_nonzero(d[mask] == fdark))
        if best is None or sv > best[1]:
            best = (d, sv)
    return best


def sample_modules(grey: np.ndarray, corners: np.ndarray, size: int, inverted: bool = False,
                   register: bool = False, stop=None, deblur: bool = True) -> Optional[np.ndarray]:
    """size x size bool array, True where a module is dark (light for an inverted code): grey sampled at
    module centres through the homography, thresholded against the local mean of the samples.

    register: the variant of the grid kept whose function patterns (finders, timing, alignment) come out
    most like the standard's. For version 2 and up the fourth corner first, moved by up to two modules
    (it is the one estimated, not measured: a shadowed code's was 2 modules off and read once moved),
    then the whole grid shifted by up to a quarter module and scaled by up to 1.5 % (corners a third of
    a module off put the samples on module edges: a lots-sheet code had 35 of 441 modules wrong from
    corners 2.5 px off its labelled ones, and read once registered). A grid whose function patterns agree in
    fewer than HOPELESS of their modules after the first round of candidates is no code's: None (no grid
    that read was below 0.65 there, docs/tuning.md). stop: a callable asked before each registration
    candidate; when it says True (the frame's deadline) the grid is abandoned: None.
    deblur: each grid's modules decided plain and deblurred, the better on the function patterns (best_dark)."""
    c = np.arange(size, dtype=np.float32) + 0.5
    mx, my = np.meshgrid(c, c)
    base = np.stack([mx, my], axis=-1).reshape(-1, 1, 2)
    src = np.array([[0, 0], [size, 0], [size, size], [0, size]], np.float32)

    def centres(h):
        return cv2.perspectiveTransform(base, h).reshape(size, size, 2)

    h = cv2.getPerspectiveTransform(src, corners.astype(np.float32))
    if not (21 <= size <= 177 and (size - 17) % 4 == 0):
        return dark_at(grey, centres(h), inverted)
    mask, fdark = function_patterns(size)
    fdark = fdark[mask]
    dark, score = best_dark(grey, centres(h), inverted, mask, fdark, deblur)
    if not register:
        return dark
    state = {"corners": np.asarray(corners, np.float64), "dark": dark, "score": score}
    stopped = []
    most = len(fdark)          # every function-pattern module right: no candidate can score more

    def consider(cc):
        if stopped or state["score"] == most:
            return
        if stop is not None and stop():
            stopped.append(True)
            return
        d, sv = best_dark(grey, centres(cv2.getPerspectiveTransform(src, cc.astype(np.float32))), inverted,
                          mask, fdark, deblur)
        if sv > state["score"]:
            state.update(corners=cc, dark=d, score=sv)

    def shift_scale():
        c0 = state["corners"]
        h0 = cv2.getPerspectiveTransform(src, c0.astype(np.float32))
        for sc in (1.0, 0.985, 1.015):
            for dx in (-0.25, 0.0, 0.25):
                for dy in (-0.25, 0.0, 0.25):
                    if (sc, dx, dy) != (1.0, 0.0, 0.0):
                        sv = (src - size / 2.0) * sc + size / 2.0 + np.array([dx, dy], np.float32)
                        consider(cv2.perspectiveTransform(sv.reshape(-1, 1, 2), h0).reshape(4, 2).astype(np.float64))

    def fourth():
        for steps in ((-2, -1, 0, 1, 2), (-0.5, 0, 0.5)):
            c0 = state["corners"]
            ex = (c0[2] - c0[3]) / size       # one module along the bottom edge
            ey = (c0[2] - c0[1]) / size       # and along the right edge
            for a in steps:
                for b in steps:
                    if a or b:
                        cc = c0.copy()
                        cc[2] = c0[2] + a * ex + b * ey
                        consider(cc)

    def hopeless():
        return state["score"] < HOPELESS * most

    if size < 25 or size > 101:
        shift_scale()
        return None if stopped or hopeless() else state["dark"]
    # greedy in either order (each can mislead the other), the better of the two
    start = dict(state)
    fourth()
    if hopeless():
        return None
    shift_scale()
    first = dict(state)
    state.update(start)
    shift_scale()
    fourth()
    shift_scale()
    if first["score"] > state["score"]:
        state.update(first)
    return None if stopped else state["dark"]


def alignment_positions(size: int) -> list[int]:
    """Row/column indices of the alignment pattern centres of a code of `size` modules (ISO 18004
    Annex E: the first at 6, the rest evenly spaced from the far side in even steps)."""
    v = (size - 17) // 4
    if v < 2 or (size - 17) % 4:
        return []
    n = v // 7 + 2
    step = 26 if v == 32 else (v * 4 + n * 2 + 1) // (n * 2 - 2) * 2
    return [6] + sorted(size - 7 - i * step for i in range(n - 1))


def function_patterns(size: int) -> tuple[np.ndarray, np.ndarray]:
    """(mask, dark) size x size bool arrays: where a code's function patterns are (finders with their
    separators, timing patterns, alignment patterns) and which of those modules are dark."""
    mask = np.zeros((size, size), bool)
    dark = np.zeros((size, size), bool)
    r = np.arange(7)
    ring = np.maximum(np.abs(r[:, None] - 3), np.abs(r[None, :] - 3))
    finder = (ring != 2)                            # 7x7: dark outer ring and 3x3 centre
    for y, x in ((0, 0), (0, size - 7), (size - 7, 0)):
        y0, x0 = max(y - 1, 0), max(x - 1, 0)
        mask[y0:y + 8, x0:x + 8] = True             # with the light separator
        dark[y:y + 7, x:x + 7] = finder
    t = np.arange(8, size - 8)
    mask[6, t] = mask[t, 6] = True
    dark[6, t] = dark[t, 6] = (t % 2 == 0)
    pos = alignment_positions(size)
    a = np.arange(5)
    al = np.maximum(np.abs(a[:, None] - 2), np.abs(a[None, :] - 2)) != 1
    for cy in pos:
        for cx in pos:
            if (cy, cx) in ((6, 6), (6, pos[-1]), (pos[-1], 6)):
                continue                            # under a finder
            mask[cy - 2:cy + 3, cx - 2:cx + 3] = True
            dark[cy - 2:cy + 3, cx - 2:cx + 3] = al
    return mask, dark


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
    if 21 <= size <= 177 and (size - 17) % 4 == 0:
        mask, fdark = function_patterns(size)
        dark = np.where(mask, fdark, dark)
    side = size + 2 * quiet
    out = np.full((side, side), 255, np.uint8)
    out[quiet:quiet + size, quiet:quiet + size] = np.where(dark, 0, 255)
    return cv2.resize(out, (side * ppm, side * ppm), interpolation=cv2.INTER_NEAREST)


def render_ppm(how: str) -> int:
    """Pixels a module of a rendering (render's `how`): the grids GRID_PPM, the crops PX_PER_MODULE."""
    return GRID_PPM if how in GRIDS else PX_PER_MODULE


def render(grey: np.ndarray, corners: np.ndarray, size: int, pol: int, how: str, stop=None,
           deblur: bool = True) -> Optional[np.ndarray]:
    """One rendering of a located code for ZBar, dark modules on light: "crop" (the homography crop),
    "binarized" (the crop adaptively thresholded), "sharpened" (the crop unsharp-masked), "grid" (the
    module grid sampled, registered on the function patterns and re-rendered clean), "plaingrid" (the same
    unregistered) or "bentgrid" (sampled through a grid that bends to the finder and alignment patterns,
    bent_grid.py; None when they do not fit it). All put the code's corners QUIET modules in from the
    crop's corners, at render_ppm(how) px a module. stop: asked during the grids' searches, which take up to
    ~20 ms (a version 40 code); True abandons them (None): the frame's deadline bounds its overrun.
    deblur: the grids' modules decided deblurred too where that fits the function patterns better (best_dark)."""
    if how in ("grid", "plaingrid"):
        return render_grid(grey, corners, size, inverted=bool(pol), register=how == "grid", stop=stop, deblur=deblur)
    if how == "bentgrid":
        from .bent_grid import bent_dark     # here, not at the top: bent_grid imports rectify
        dark = bent_dark(grey, corners, size, pol, stop, deblur)
        return None if dark is None else draw_grid(dark, size)
    crop = rectify(grey, corners, size, background=0 if pol else 255)
    if pol:
        crop = 255 - crop
    if how == "binarized":
        block = 2 * (3 * PX_PER_MODULE) + 1
        crop = cv2.adaptiveThreshold(crop, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, block, 5)
    elif how == "sharpened":
        # unsharp mask, half a module's sigma: a blurred code's module edges steep enough for ZBar's scanner
        crop = unsharp(crop, 0.5 * PX_PER_MODULE)
    return crop
