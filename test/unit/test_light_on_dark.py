"""Light-on-dark codes of 2 px modules (issue 15): at offset +C the one-module dark ring of their finders turns
light, so the first pass finds no finder; passes.light_on_dark's pass at -2C finds and reads them."""
import cv2
import numpy as np
import pytest

import qrreader
from bench import hardcases
from qrreader.finders import find_patterns
from qrreader.image import stretch_contrast
from qrreader.options import ReaderOptions
from qrreader.scan import scan
from qrreader.threshold import auto_window, threshold


@pytest.fixture(scope="module")
def frame():
    # bench/hardcases.py's inverted 2 px bin, frame 9: one version-25 code, read by zxing-cpp, not at 0aa0f5a
    return hardcases.make_frame("inverted", "px=2.0", 9)


def _finder_centres(code, n):
    h = cv2.getPerspectiveTransform(np.float32([[0, 0], [n, 0], [n, n], [0, n]]), np.float32(code.corners))
    return cv2.perspectiveTransform(np.float32([[[3.5, 3.5], [n - 3.5, 3.5], [3.5, n - 3.5]]]), h)[0]


def test_the_dark_ring_of_small_light_on_dark_finders_survives_minus_twice_the_offset_not_plus(frame):
    code = frame.codes[0]
    centres = _finder_centres(code, frame.params["codes"][0]["modules"])
    grey = stretch_contrast(frame.grey)
    window = auto_window(*grey.shape)

    def found(c):
        fp = find_patterns(*scan(threshold(grey, window, c)))
        return sum(bool(np.any((fp.pol == 1) & (np.hypot(fp.x - x, fp.y - y) <= 3 * code.module_px)))
                   for x, y in centres)

    assert found(10) == 0
    assert found(-20) == 3


def test_the_light_on_dark_pass_reads_the_code_the_others_miss(frame):
    text = frame.codes[0].text
    off = qrreader.Reader(backend="numpy", light_on_dark=False, sharpened_frame=False)   # the sharpened pass reads it too
    assert text not in [c.text for c in off.decode(frame.grey)]
    r = qrreader.Reader(backend="numpy")
    codes = r.decode(frame.grey)
    assert [c.text for c in codes] == [text] and codes[0].inverted
    by_reason = {p.reason: p for p in r.last_stats.passes}
    assert by_reason["light-on-dark offset"].codes == 1 and by_reason["light-on-dark offset"].C == -20


def test_only_thorough_runs_the_light_on_dark_pass():
    assert ReaderOptions().light_on_dark
    assert not ReaderOptions.preset("balanced").light_on_dark and not ReaderOptions.preset("fast").light_on_dark


def test_small_light_on_dark_codes_on_dark_cards_are_read_at_the_window_their_left_overs_want():
    # bench/hardcases.py inverted 2 px, seed 7, frame 6 at 550x311: two codes on dark cards, the kind of photo
    # the held-out half missed; the light-on-dark pass at window 33 finds their finders, 15 reads them
    frame = hardcases.make_frame("inverted", "px=2.0", 6, seed=7, size=(550, 311))
    r = qrreader.Reader(backend="numpy")
    assert sorted(c.text for c in r.decode(frame.grey)) == sorted(c.text for c in frame.codes)
    last = r.last_stats.passes[-1]
    assert (last.reason, last.C, last.codes) == ("light-on-dark, window fitted to left-overs", -20, 2)
