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


def module_centres(corners: np.ndarray, size: int, mx: np.ndarray, my: np.ndarray) -> np.ndarray:
    """Image positions (k, 2) of module centres (mx, my) (module indices) of a code with these corners."""
    src = np.array([[0, 0], [size, 0], [size, size], [0, size]], np.float32)
    h = cv2.getPerspectiveTransform(src, corners.astype(np.float32))
    pts = np.stack([mx + 0.5, my + 0.5], axis=-1).astype(np.float32).reshape(-1, 1, 2)
    return cv2.perspectiveTransform(pts, h).reshape(-1, 2)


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


def render_grid(grey: np.ndarray, corners: np.ndarray, size: int, ppm: int = PX_PER_MODULE,
                quiet: int = QUIET, inverted: bool = False) -> np.ndarray:
    """The module grid sampled (sample_modules) and rendered as a clean code: `size` x `size` modules of
    ppm px with a white quiet zone. ZBar then reads a perfect picture; a damaged or unevenly lit code
    that confuses ZBar's own sampling of a crop often reads this way."""
    dark = sample_modules(grey, corners, size, inverted)
    side = size + 2 * quiet
    out = np.full((side, side), 255, np.uint8)
    out[quiet:quiet + size, quiet:quiet + size] = np.where(dark, 0, 255)
    return cv2.resize(out, (side * ppm, side * ppm), interpolation=cv2.INTER_NEAREST)
