"""Code-likeness probes: cheap questions asked of a candidate before (or instead of) ZBar.

Each answers one question from the grey or thresholded image: how many modules the timing patterns count
(timing_size), whether a left-over finder pattern looks like a real one (finder_like), where a finder pattern
placed by geometry really is (finder_near), and whether a quad's modules change as often as a code's
(transition_rate).
"""
from __future__ import annotations

import cv2
import numpy as np

from .corners import ring_corners
from .jit import njit
from .rectify import homography
from .sampling import samples_at
from .templates import FINDER_CELLS, draw_pattern, match_near


def timing_size(grey: np.ndarray, centres: np.ndarray, module: tuple, pol: int) -> int | None:
    """The size of a code counted on its timing patterns: along row 6 between the top-left and the
    top-right finder, and along column 6 between the top-left and the bottom-left one, the light runs
    are the two separators and the timing pattern's (n - 17) / 2 light modules, so n = 2 * runs + 13.
    Counting transitions does not depend on the module size, which the finders' run widths give only to
    10-20 % on blurred photos (7 % is a version off at v40). module = (the top-left finder's module
    across the first line, across the second): for the step of ~3 modules from the centres to row 6,
    which is searched (the row with the most light runs: data rows alternate about half as often).
    None unless both lines give the same valid size."""
    tl, tr, bl = (np.asarray(c, np.float64) for c in centres)
    sizes = []
    for far, other, m_across in ((tr, bl, module[0]), (bl, tr, module[1])):
        d = far - tl
        length = float(np.hypot(*d))
        across = other - tl
        across = across / max(float(np.hypot(*across)), 1e-9)
        if length < 14 * m_across or m_across < 1.0:
            return None
        # from 2.5 modules past one centre to 2.5 before the other: both ends in the finders' dark rings
        trim = 2.5 * m_across / length
        spm = max(3.0, 2.0 * m_across)              # samples per module: two per pixel
        steps = int(np.ceil(length / m_across * spm))
        pts = timing_points(tl, d, across, _OFFSETS * m_across, trim, steps, grey.shape[1], grey.shape[0])
        if pts.shape[0] == 0:
            return None
        counts = light_runs(grey, pts, int(pol), max(3, int(round(4 * spm)) | 1), spm / 3.0).tolist()
        # the most light runs that two neighbouring offsets agree on: one offset alone is noise, e.g.
        # one sampling the edge between the timing row and a data row of a sharp code (v2-v4 at 4 px
        # per module counted 8, 8, 8, 8, 8, 11, 5 across the offsets)
        pairs = [a for a, b in zip(counts, counts[1:]) if a == b and a > 0]
        if not pairs:
            return None
        sizes.append(2 * max(pairs) + 13)
    n = sizes[0]
    if sizes[0] != sizes[1] or n < 21 or n > 177 or (n - 21) % 4:
        return None
    return n


_OFFSETS = np.arange(2.4, 3.61, 0.2)       # timing_size's lines: 2.4..3.6 modules from the centres' line


@njit
def timing_points(tl, d, across, offsets, trim, steps, w, h):
    """timing_size's sample points, float32 (lines, steps, 2): tl + s d + o across for s in
    np.linspace(trim, 1 - trim, steps) and o in offsets (px), in NumPy's float64 order of operations; (0, steps, 2)
    when one falls outside the w x h frame."""
    s = np.empty(steps)
    step = (1.0 - trim - trim) / (steps - 1)
    for j in range(steps):
        s[j] = j * step + trim
    s[steps - 1] = 1.0 - trim
    pts = np.empty((offsets.shape[0], steps, 2), np.float32)
    for i in range(offsets.shape[0]):
        for j in range(steps):
            x = (tl[0] + s[j] * d[0]) + offsets[i] * across[0]
            y = (tl[1] + s[j] * d[1]) + offsets[i] * across[1]
            if x < 0 or y < 0 or x > w - 1 or y > h - 1:
                return np.empty((0, steps, 2), np.float32)
            pts[i, j, 0] = x
            pts[i, j, 1] = y
    return pts


@njit
def light_runs(grey, pts, pol, k, shortest):
    """timing_size's count along each line of pts (lines, steps, 2) float32: the light runs (dark for pol 1) of at
    least `shortest` samples that touch neither end, light where the sample (cv2.remap's) is above the mean of the
    k around it along the line (cv2.blur's, the ends replicated; compared in integers: k v > their sum, exact)."""
    v = samples_at(grey, pts)
    if pol:
        v = np.int32(255) - v
    lines, steps = v.shape
    counts = np.zeros(lines, np.int64)
    r = k // 2
    for i in range(lines):
        row = v[i]
        s = 0
        for p in range(-r, r + 1):
            s += row[min(max(p, 0), steps - 1)]
        start = -1                                  # where the light run in progress began (-1: none)
        for j in range(steps + 1):
            light = False
            if j < steps:
                light = k * row[j] > s
                s += row[min(j + r + 1, steps - 1)] - row[max(j - r, 0)]
            if light and start < 0:
                start = j
            elif not light and start >= 0:
                if j - start >= shortest and start > 0 and j < steps:
                    counts[i] += 1
                start = -1
    return counts


def finder_near(grey: np.ndarray, at: np.ndarray, m: float, angle: float, pol: int, radius: float = 4.0,
                templates: dict | None = None):
    """Where a finder pattern (module m px, turned by angle) best matches the grey image within `radius`
    modules of `at` (normalised cross-correlation over its 7x7 modules and a 1-module margin), or None
    when nothing there looks like one (score < 0.5). For a finder placed by geometry, whose real place
    perspective moves by a few modules. `templates`: a dict that keeps the drawn templates by (m, angle,
    pol) for later calls (a pair's hypotheses share their angles; drawing was 2/3 of the cost)."""
    side = max(int(round(9 * m)), 9)
    r = int(np.ceil(radius * m + side / 2))
    x0, y0 = int(at[0]) - r, int(at[1]) - r
    if x0 < 0 or y0 < 0 or x0 + 2 * r > grey.shape[1] or y0 + 2 * r > grey.shape[0] or 2 * r < side:
        return None
    key = (float(m), float(angle), int(pol))
    tmpl = None if templates is None else templates.get(key)
    if tmpl is None:
        tmpl = draw_pattern(FINDER_CELLS, m, angle, pol)
        if templates is not None:
            templates[key] = tmpl
    mx, my, best = match_near(grey, tmpl, at, r)
    if best < 0.5:
        return None
    return np.array([mx + side / 2.0, my + side / 2.0])


FINDER_LIKE_PX = 6.0


def finder_like(grey: np.ndarray, dark: np.ndarray, at: np.ndarray, m: float, pol: int) -> bool:
    """Whether a finder pattern that no code used looks like a real one: its dark ring a clean component
    of the thresholded image (as the corner search wants it), or the grey image matching the 7x7-module
    pattern (normalised cross-correlation >= 0.6 within a module of `at`). A code's finder usually has
    both; texture that holds the 1:1:3:1:1 runs usually neither (bench/synth.py's clutter: 0.03-0.54).
    The match is made with the module scaled to at most FINDER_LIKE_PX px (a 129 px module: 44 -> 22 ms,
    the rest is the ring)."""
    at = np.asarray(at, np.float64)
    if ring_corners(dark, at, m, np.array([1.0, 0.0]), np.array([0.0, 1.0]), pol, check_only=True):
        return True
    r = int(np.ceil(m + 4.5 * m))                    # a module of search around the 9-module template
    x0, y0 = int(at[0]) - r, int(at[1]) - r
    if x0 < 0 or y0 < 0 or x0 + 2 * r > grey.shape[1] or y0 + 2 * r > grey.shape[0]:
        return False
    region = grey[y0:y0 + 2 * r, x0:x0 + 2 * r]
    f = max(1.0, m / FINDER_LIKE_PX)
    if f > 1.0:
        n = max(int(round(2 * r / f)), 1)
        region = cv2.resize(region, (n, n), interpolation=cv2.INTER_AREA)
    side = max(int(round(9 * m / f)), 9)
    if side > region.shape[0]:
        return False
    tmpl = cv2.resize(FINDER_CELLS, (side, side), interpolation=cv2.INTER_AREA)
    if pol:
        tmpl = 255 - tmpl
    res = cv2.matchTemplate(region, tmpl, cv2.TM_CCOEFF_NORMED)
    return float(res.max()) >= 0.6


def transition_rate(grey: np.ndarray, corners: np.ndarray, size: int) -> float:
    """How often neighbouring modules differ (0..1), for telling a code from texture before ZBar: the
    mask makes a code's data look random, so about half its neighbours differ (0.38-0.52 for the codes
    read on the BoofCV dev half and the zxing sets, measured on the reader's 4 px/module crops), while
    smooth texture that merely holds three finder-like blobs changes less often (0.24-0.36; the texture
    triplets of bench/synth.py's 4K frames 0.34-0.36). Each module is the mean of 2x2 samples, dark where
    below the mean of the 5x5 modules around it (so the polarity does not matter)."""
    ppm = 2
    side = size * ppm
    h = homography(corners, size, ppm, 0)
    g = cv2.warpPerspective(grey, h, (side, side), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    g = cv2.resize(g, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32)
    bits = g < cv2.blur(g, (5, 5), borderType=cv2.BORDER_REPLICATE)
    return 0.5 * float(np.mean(bits[:, 1:] != bits[:, :-1]) + np.mean(bits[1:] != bits[:-1]))
