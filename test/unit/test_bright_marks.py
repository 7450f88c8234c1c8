"""Bright marks (issue 15): pen strokes, lamps or specular spots far brighter than the paper raise the
threshold window's mean round a code until its quiet zone turns dark, and no finder pattern is found
(BoofCV bright_spots/image027: white pen lines round a code on a dark clipboard). The frame clipped at
image.bright_marks' level and stretched again reads it (passes: "bright marks clipped", thorough only)."""
import cv2
import numpy as np
import pytest

import qrreader
from qrreader.image import bright_marks
from qrreader.options import ReaderOptions

from conftest import render

INK, PAPER, CLIPBOARD = 15, 90, 25


@pytest.fixture(scope="module")
def marked():
    """A dark scene: a code on grey paper framed by white strokes a module outside it, and a plain code
    elsewhere (read by the first pass, so that no nothing-read pass runs: as in image027)."""
    g = np.full((1200, 1600), CLIPBOARD, np.uint8)
    code = render("bright marks", scale=12)
    n, y0, x0 = code.shape[0], 250, 400
    g[y0 - 80:y0 + n + 80, x0 - 80:x0 + n + 80] = PAPER
    g[y0:y0 + n, x0:x0 + n] = np.where(code < 128, INK, PAPER)
    for o in (4 * 12 - 12, 4 * 12 - 29):            # two strokes round it, the inner one a module outside it
        for a, b in (((o, o), (n - o, o)), ((n - o, o), (n - o, n - o)), ((o, n - o), (n - o, n - o)),
                     ((o, o), (o, n - o))):
            cv2.line(g, (x0 + a[0], y0 + a[1]), (x0 + b[0], y0 + b[1]), 255, 13)
    other = render("plain", scale=6)
    m = other.shape[0]
    g[1140 - m:1140, 1540 - m:1540] = np.where(other < 128, INK, PAPER + 60)
    return cv2.GaussianBlur(g, (0, 0), 1.0)


def test_bright_marks_are_clipped_and_the_code_inside_them_read(marked):
    r = qrreader.Reader(backend="numpy")
    assert sorted(c.text for c in r.decode(marked)) == ["bright marks", "plain"]
    assert [(p.reason, p.codes) for p in r.last_stats.passes] == [("first", 1), ("bright marks clipped", 1)]
    off = qrreader.Reader(backend="numpy", bright_marks=False)
    assert [c.text for c in off.decode(marked)] == ["plain"]


def test_the_clip_level_is_the_paper_and_only_marks_count(marked):
    assert bright_marks(marked) == PAPER
    assert bright_marks(np.where(marked > PAPER + 10, PAPER, marked).astype(np.uint8)) is None   # no marks
    noise = (np.random.default_rng(3).random((480, 640)) < 0.5).astype(np.uint8) * 255
    assert bright_marks(noise) is None           # half the pixels white: a binary image, not marks
    assert bright_marks(np.full((480, 640), 200, np.uint8)) is None


def test_only_thorough_clips_bright_marks():
    assert ReaderOptions().bright_marks
    assert not ReaderOptions.preset("balanced").bright_marks and not ReaderOptions.preset("fast").bright_marks
