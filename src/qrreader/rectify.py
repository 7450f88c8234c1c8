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
            quiet: int = QUIET) -> np.ndarray:
    """Square uint8 crop of side (size + 2 quiet) * ppm with the code upright."""
    side = (size + 2 * quiet) * ppm
    h = homography(corners, size, ppm, quiet)
    return cv2.warpPerspective(grey, h, (side, side), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
