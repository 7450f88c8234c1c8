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
