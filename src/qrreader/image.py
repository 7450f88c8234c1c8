"""Input checks and grey conversion (stage 0)."""
from __future__ import annotations

from typing import Optional

import cv2
import numpy as np

from .errors import ImageFormatError
from .jit import njit


def to_grey(image) -> np.ndarray:
    """Return a C-contiguous HxW uint8 grey image.

    Accepts HxW uint8 grey, HxWx1, HxWx3 BGR and HxWx4 BGRA uint8 arrays, in any memory layout (views,
    negative or zero strides, Fortran order, read-only); anything else raises ImageFormatError naming what
    was given and what is expected. The input is never modified.
    """
    if not isinstance(image, np.ndarray):
        raise ImageFormatError(
            f"expected a numpy array (HxW grey, HxWx3 BGR or HxWx4 BGRA uint8), got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ImageFormatError(
            f"expected dtype uint8, got {image.dtype} with shape {image.shape} "
            "(scale 16-bit or float images to 8 bit first)")
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (1, 3, 4))):
        raise ImageFormatError(
            f"expected shape HxW, HxWx3 (BGR) or HxWx4 (BGRA), got {image.shape}")
    if image.shape[0] < 1 or image.shape[1] < 1:   # before cvtColor, which asserts on empty input
        raise ImageFormatError(f"empty image: shape {image.shape}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        grey = image
    elif image.shape[2] == 3:
        grey = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_BGR2GRAY)
    else:
        grey = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_BGRA2GRAY)
    return np.ascontiguousarray(grey)


_SAMPLE_PX = 20_000    # frames of 16x this many pixels are sampled first
_SAMPLE_MARGIN = 8     # grey levels of range above min_range that the sample must show (test_image.py)


def _levels(hist: np.ndarray):
    """The 0.5 % and 99.5 % points of a histogram of grey levels."""
    cdf = np.cumsum(hist) / max(hist.sum(), 1.0)
    return int(np.searchsorted(cdf, 0.005)), int(np.searchsorted(cdf, 0.995))


@njit
def _sample_counts(grey, step):
    """How many of every step-th pixel of every step-th row have each grey level (float64, as cv2.calcHist's):
    no copy of the strided sample (with calcHist 0.14 ms of a 1080p frame, this 0.08; test_image.py)."""
    h, w = grey.shape
    even, odd = np.zeros(256, np.int64), np.zeros(256, np.int64)   # two tables: no store waits on the last
    s, wu = np.uint64(step), np.uint64(w)
    for y in range(0, h, step):
        row = grey[y]
        x = np.uint64(0)
        while x + s < wu:
            even[row[x]] += 1
            odd[row[x + s]] += 1
            x += s + s
        if x < wu:
            even[row[x]] += 1
    return (even + odd).astype(np.float64)


def stretch_contrast(grey: np.ndarray, min_range: int = 64) -> np.ndarray:
    """A frame whose grey levels span less than min_range (between the 0.5 % and 99.5 % points: a dark
    or washed-out shot) is stretched to the full range. The threshold offset C is in grey levels, so in
    a frame with 10 levels of contrast nothing would be dark; ZBar likes the contrast too."""
    if grey.size >= 16 * _SAMPLE_PX:
        # every 4th pixel of every 4th row first: a frame of clearly enough contrast (most) costs 1/16 of
        # the histogram (1080p: 0.9 -> 0.1 ms); only the others get the exact range below
        lo, hi = _levels(_sample_counts(grey, 4))
        if hi - lo >= min_range + _SAMPLE_MARGIN:
            return grey
    lo, hi = _levels(cv2.calcHist([np.ascontiguousarray(grey)], [0], None, [256], [0, 256]).ravel())
    if hi - lo >= min_range or hi <= lo:
        return grey
    lut = np.clip((np.arange(256) - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)
    return cv2.LUT(grey, lut)


def unsharp(grey: np.ndarray, sigma: float, amount: float = 1.0) -> np.ndarray:
    """The image unsharp-masked: grey + amount * (grey - its Gaussian blur of `sigma` px), saturated to uint8."""
    return cv2.addWeighted(grey, 1.0 + amount, cv2.GaussianBlur(grey, (0, 0), sigma), -amount, 0)


BRIGHT_SHARE = 0.97      # bright_marks: the clip level is the grey level below this share of the unsaturated pixels,
BRIGHT_TAIL = 0.005, 0.05  # and marks are this share of pixels halfway or more from it to white (more: a
                           # bright region or a binary image, not marks),
BRIGHT_ROOM = 200        # with the level at most this (room above it for marks to bias a window's mean)


def bright_marks(grey: np.ndarray) -> Optional[int]:
    """The level to clip a frame's grey at when it has bright marks (pen strokes, lamps, specular spots:
    0.5-5 % of the pixels far above BRIGHT_SHARE of the rest), else None. Such marks raise the threshold
    window's mean around a code until its quiet zone turns dark (bright_spots/image027: a pen line round a
    code on a dark clipboard). From every 4th pixel of every 4th row; levels of 250 and up count as saturated."""
    hist = cv2.calcHist([np.ascontiguousarray(grey[::4, ::4])], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist[:250]) / max(hist[:250].sum(), 1.0)
    level = int(np.searchsorted(cdf, BRIGHT_SHARE))
    tail = hist[(level + 256) // 2:].sum() / max(hist.sum(), 1.0)
    if level > BRIGHT_ROOM or not BRIGHT_TAIL[0] <= tail <= BRIGHT_TAIL[1]:
        return None
    return level


def pass_image(grey: np.ndarray, scale: float, region=None) -> np.ndarray:
    """The frame at 1/scale for a threshold pass: itself (1); enlarged (scale < 1; within the region's boxes
    only when it has them); or each pixel the mean of a scale x scale block (a whole scale > 1)."""
    if scale == 1:
        return grey
    if scale < 1 and region is not None:
        return enlarged_boxes(grey, scale, region)
    if scale < 1:
        return cv2.resize(grey, (round(grey.shape[1] / scale), round(grey.shape[0] / scale)),
                          interpolation=cv2.INTER_CUBIC)
    # the frame cut to whole blocks first: each pixel the mean of a scale x scale block, as the pass's coordinates
    # (x scale) assume, and OpenCV's fast path (1205 rows: 0.95 -> 0.04 ms, docs/tuning.md)
    h, w = grey.shape[0] // scale, grey.shape[1] // scale
    return cv2.resize(grey[:h * scale, :w * scale], (w, h), interpolation=cv2.INTER_AREA)


def enlarged_boxes(grey: np.ndarray, scale: float, boxes) -> np.ndarray:
    """The frame enlarged by 1/scale within the boxes (in enlarged px) only, light elsewhere: a region pass
    at twice the size costs its boxes, not four times the frame."""
    f = round(1 / scale)
    out = np.full((grey.shape[0] * f, grey.shape[1] * f), 255, np.uint8)
    for x0, y0, x1, y1 in boxes:
        part = grey[y0 // f:-(-y1 // f), x0 // f:-(-x1 // f)]
        big = cv2.resize(part, (part.shape[1] * f, part.shape[0] * f), interpolation=cv2.INTER_CUBIC)
        out[y0:y1, x0:x1] = big[y0 % f:y0 % f + y1 - y0, x0 % f:x0 % f + x1 - x0]
    return out
