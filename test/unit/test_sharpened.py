"""Blurred codes (issue 15): located, but no rendering of the crop reads; the crop unsharp-masked does
(renderings.render "sharpened", the last guess of a quad in `thorough`). Not located at all: the frame
unsharp-masked is (passes.sharpened, the last pass in `thorough`)."""
import numpy as np
import pytest

import qrreader
from bench import hardcases
from qrreader.options import ReaderOptions
from qrreader.renderings import render


@pytest.fixture(scope="module")
def frame():
    # bench/hardcases.py's Gaussian blur sigma 1.7 bin, frame 1: one code, not read at 8ed6dbd
    return hardcases.make_frame("blur", "sigma=1.7", 1)


def test_the_sharpened_guess_reads_a_blurred_code_the_other_renderings_miss(frame):
    text = frame.codes[0].text
    # the sharpened pass reads it too, and so does the deblurred grid (test_deblur.py)
    plain = qrreader.Reader(backend="numpy", sharpened_guess=False, sharpened_frame=False, deblurred_grid=False)
    assert text not in [c.text for c in plain.decode(frame.grey)]
    assert [c.text for c in qrreader.Reader(backend="numpy", deblurred_grid=False).decode(frame.grey)] == [text]


def test_the_sharpened_crop_is_the_crop_with_steeper_edges():
    import cv2
    grey = np.full((200, 200), 160, np.uint8)
    grey[60:140, 60:140] = 90
    grey = cv2.GaussianBlur(grey, (0, 0), 3)                            # a blurred, unclipped edge
    corners = np.array([[60, 60], [140, 60], [140, 140], [60, 140]], np.float64)
    crop, sharp = (render(grey, corners, 21, 0, how) for how in ("crop", "sharpened"))
    assert sharp.shape == crop.shape and sharp.dtype == np.uint8
    mid = crop.shape[0] // 2
    assert sharp[mid, mid] == crop[mid, mid] == 90                       # flat areas stay as they are
    slope = lambda im: np.abs(np.diff(im[mid].astype(int))).max()
    assert slope(sharp) >= 1.2 * slope(crop)


def test_only_thorough_tries_the_sharpened_crop():
    assert ReaderOptions().sharpened_guess
    assert not ReaderOptions.preset("balanced").sharpened_guess and not ReaderOptions.preset("fast").sharpened_guess


def test_the_sharpened_pass_reads_a_blurred_code_that_no_other_pass_locates():
    # bench/hardcases.py blur sigma 1.7, seed 4, frame 1 at 1280x720 (docs/tuning.md, "sharpened frame"):
    # its finders' light rings close up in every other pass's threshold at the automatic window (its lit clutter
    # counts as bright marks, and that pass, at the narrow window, reads it too: without the sharpened pass)
    frame = hardcases.make_frame("blur", "sigma=1.7", 1, seed=4, size=(1280, 720))
    text = frame.codes[0].text
    plain = qrreader.Reader(backend="numpy", sharpened_frame=False, bright_marks=False)
    assert text not in [c.text for c in plain.decode(frame.grey)]
    reader = qrreader.Reader(backend="numpy")
    assert [c.text for c in reader.decode(frame.grey)] == [text]
    assert [p.reason for p in reader.last_stats.passes if p.codes] == ["sharpened (nothing read)"]
    assert not ReaderOptions.preset("balanced").sharpened_frame and not ReaderOptions.preset("fast").sharpened_frame
