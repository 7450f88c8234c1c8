"""Local adaptive threshold (stage 1), NumPy reference of kernels/threshold.cl.

A pixel is dark when it is below the mean of its window minus C. The window is clamped at the image
border (the mean is taken over the pixels that exist), and the test is done in integers,
(grey + C) * area < window_sum, so that the OpenCL kernel and this code agree bit for bit.
"""
from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

MAX_WINDOW = 255  # window sums stay below 2**24, exact in float32 and int32


def auto_window(height: int, width: int, minimum: int = 33, largest: int = MAX_WINDOW) -> int:
    """Window for an image size: the thesis's 33 px at least, 1/12 of the shorter side above that, so
    that large modules (the 3x3 finder centre) still sit inside one window. Measured on the zxing sets and
    generated perspective codes: 1/8 loses small blurred modules, 1/16 large ones; the reader's second
    pass with a window fitted to left-over finder patterns covers both ends. largest: at most this
    (ReaderOptions.largest_auto_window)."""
    w = max(minimum, int(round(min(height, width) / 12.0)))
    w = min(w, largest, MAX_WINDOW)
    return w | 1  # odd


def check_window(window: int) -> int:
    window = int(window)
    if window < 3 or window > MAX_WINDOW or window % 2 == 0:
        raise ValueError(f"threshold window must be odd and in 3..{MAX_WINDOW}, got {window}")
    return window


def window_area(n: int, radius: int) -> np.ndarray:
    """Number of pixels of a clamped 1-D window at each position of a line of length n."""
    i = np.arange(n)
    return (np.minimum(i + radius, n - 1) - np.maximum(i - radius, 0) + 1).astype(np.int32)


def clamp_c(c: int) -> int:
    """C outside -256..256 means the same as its end of the range (nothing dark / everything dark); clamped,
    (grey + C) * area stays far inside int32 in the kernel."""
    return int(min(max(int(c), -256), 256))


@lru_cache(maxsize=4)
def _area_f32(h: int, w: int, r: int) -> np.ndarray:
    """HxW float32 number of pixels in each clamped window (exact: at most 255 * 255)."""
    return np.ascontiguousarray(window_area(h, r)[:, None] * window_area(w, r)[None, :], dtype=np.float32)


def threshold(grey: np.ndarray, window: int, c: int) -> np.ndarray:
    """HxW uint8 image -> HxW uint8, 1 where dark, 0 where light.

    In float32 with OpenCV (vectorized, multi-threaded), exactly the kernel's integer test: the window sums
    are integers below 2**24 (exact), and so is (grey + C) * area unless it is at least 2**24, which is more
    than any sum; rounding keeps the order of the two sides."""
    grey = np.ascontiguousarray(grey, dtype=np.uint8)
    h, w = grey.shape
    r = window // 2
    c = clamp_c(c)
    # Unnormalized box sum with zero padding = sum over the clamped window.
    sums = cv2.boxFilter(grey, cv2.CV_32F, (window, window), normalize=False, borderType=cv2.BORDER_CONSTANT)
    if h < 8 or w < 8:   # OpenCV takes 1x1 .. 4x1 arrays for scalars; tiny images the plain way
        area = window_area(h, r)[:, None] * window_area(w, r)[None, :]
        return ((grey.astype(np.int32) + c) * area < sums.astype(np.int32)).astype(np.uint8)
    lhs = cv2.add(grey, c, dtype=cv2.CV_32F)
    cv2.multiply(lhs, _area_f32(h, w, r), dst=lhs)
    dark = cv2.compare(lhs, sums, cv2.CMP_LT)          # 255 / 0
    return np.bitwise_and(dark, 1, out=dark)
