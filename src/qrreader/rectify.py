"""Homography rectification (stage 6): the code's four corners onto a square crop with a quiet zone."""
from __future__ import annotations

import cv2
import numpy as np

QUIET = 4          # modules of margin around the code in the crop
PX_PER_MODULE = 4  # ZBar reads reliably from about 3 px per module up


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


def render_grid(grey: np.ndarray, corners: np.ndarray, size: int, ppm: int = PX_PER_MODULE,
                quiet: int = QUIET, inverted: bool = False) -> np.ndarray:
    """Sample the module grid at module centres through the homography, threshold the samples against
    their local mean (a window of about a quarter of the code), and render a clean code: `size` x `size`
    modules of ppm px with a white quiet zone. ZBar then reads a perfect picture; a damaged or
    unevenly lit code that confuses ZBar's own sampling of a crop often reads this way."""
    dst = corners.astype(np.float32)
    src = np.array([[0, 0], [size, 0], [size, size], [0, size]], np.float32)
    h = cv2.getPerspectiveTransform(src, dst)            # module coordinates -> image pixels
    c = np.arange(size, dtype=np.float32) + 0.5
    mx, my = np.meshgrid(c, c)
    pts = cv2.perspectiveTransform(np.stack([mx, my], axis=-1).reshape(-1, 1, 2), h).reshape(size, size, 2)
    vals = cv2.remap(grey, pts[..., 0].copy(), pts[..., 1].copy(), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
    k = max(5, size // 4) | 1
    mean = cv2.blur(vals, (k, k), borderType=cv2.BORDER_REPLICATE)
    dark = vals > mean if inverted else vals < mean
    side = size + 2 * quiet
    out = np.full((side, side), 255, np.uint8)
    out[quiet:quiet + size, quiet:quiet + size] = np.where(dark, 0, 255)
    return cv2.resize(out, (side * ppm, side * ppm), interpolation=cv2.INTER_NEAREST)


def module_centres(corners: np.ndarray, size: int, mx: np.ndarray, my: np.ndarray) -> np.ndarray:
    """Image positions (k, 2) of module centres (mx, my) (module indices) of a code with these corners."""
    src = np.array([[0, 0], [size, 0], [size, size], [0, size]], np.float32)
    h = cv2.getPerspectiveTransform(src, corners.astype(np.float32))
    pts = np.stack([mx + 0.5, my + 0.5], axis=-1).astype(np.float32).reshape(-1, 1, 2)
    return cv2.perspectiveTransform(pts, h).reshape(-1, 2)


def timing_score(dark: np.ndarray, corners: np.ndarray, size: int, pol: int) -> float:
    """Share of the timing-pattern modules (row 6 and column 6 between the finders, alternating dark
    and light) that the binary image shows as expected: about 0.5 for a triplet that is not a code."""
    j = np.arange(8, size - 8)
    mx = np.concatenate([j, np.full_like(j, 6)])
    my = np.concatenate([np.full_like(j, 6), j])
    try:
        p = np.rint(module_centres(corners, size, mx, my)).astype(np.int64)
    except cv2.error:
        return 0.0
    h, w = dark.shape
    inside = (p[:, 0] >= 0) & (p[:, 0] < w) & (p[:, 1] >= 0) & (p[:, 1] < h)
    if not inside.any():
        return 0.0
    got = np.zeros(len(p), np.uint8)
    got[inside] = dark[p[inside, 1], p[inside, 0]] ^ pol
    want = (np.concatenate([j, j]) % 2 == 0).astype(np.uint8)
    return float(np.mean((got == want) & inside))


def sample_modules(grey: np.ndarray, corners: np.ndarray, size: int, inverted: bool = False) -> np.ndarray:
    """size x size bool array, True where a module is dark (light for an inverted code): grey sampled at
    module centres through the homography, thresholded against the local mean of the samples."""
    c = np.arange(size, dtype=np.float32)
    mx, my = np.meshgrid(c, c)
    pts = module_centres(corners, size, mx.ravel(), my.ravel()).reshape(size, size, 2)
    vals = cv2.remap(grey, pts[..., 0].copy(), pts[..., 1].copy(), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
    k = max(5, size // 4) | 1
    mean = cv2.blur(vals, (k, k), borderType=cv2.BORDER_REPLICATE)
    return vals > mean if inverted else vals < mean


def grid_timing_score(modules: np.ndarray) -> float:
    """Share of timing-pattern modules (row and column 6 between the finders) that alternate as they must."""
    n = modules.shape[0]
    j = np.arange(8, n - 8)
    want = j % 2 == 0
    return float(0.5 * (np.mean(modules[6, j] == want) + np.mean(modules[j, 6] == want)))
