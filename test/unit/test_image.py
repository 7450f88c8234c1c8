"""Stage 0's contrast stretch: a large frame's histogram is sampled first (every 4th pixel of every 4th row),
and the answer is the full histogram's whenever that decides anything."""
import cv2
import numpy as np
import pytest

from qrreader.image import _SAMPLE_PX, stretch_contrast


def _reference(grey, min_range=64):
    """The full-histogram stretch (the one stretch_contrast had before it sampled)."""
    hist = cv2.calcHist([grey], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist) / hist.sum()
    lo, hi = int(np.searchsorted(cdf, 0.005)), int(np.searchsorted(cdf, 0.995))
    if hi - lo >= min_range or hi <= lo:
        return grey
    lut = np.clip((np.arange(256) - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)
    return cv2.LUT(grey, lut)


@pytest.mark.parametrize("levels", [10, 40, 60, 63, 64, 66, 70, 72, 80, 200])
def test_the_sampled_stretch_is_the_full_histograms(levels):
    rng = np.random.default_rng(levels)
    grey = np.clip(100 + rng.uniform(0, levels, (1080, 1920)), 0, 255).astype(np.uint8)
    assert grey.size >= 16 * _SAMPLE_PX
    np.testing.assert_array_equal(stretch_contrast(grey), _reference(grey))


def test_a_sample_that_misses_the_contrast_falls_back_to_the_full_histogram():
    grey = np.full((1080, 1920), 128, np.uint8)
    grey[1::2, :] = np.tile(np.arange(256, dtype=np.uint8), 8)[:1920]   # every other row spans 0..255
    assert np.ptp(grey[::4, ::4]) == 0                                     # the sample sees flat grey
    out = stretch_contrast(grey)
    np.testing.assert_array_equal(out, _reference(grey))
    assert out is grey                                                     # full range: left as it is


def test_sample_counts_are_calchists_of_the_strided_sample():
    """Odd and even widths and heights, steps 1-5, every level present or not: the same counts."""
    from qrreader.image import _sample_counts
    rng = np.random.default_rng(3)
    for h, w in ((1, 1), (1, 7), (9, 1), (37, 61), (64, 64), (101, 200)):
        grey = rng.integers(0, 256, (h, w)).astype(np.uint8)
        for step in range(1, 6):
            want = cv2.calcHist([np.ascontiguousarray(grey[::step, ::step])], [0], None, [256], [0, 256]).ravel()
            np.testing.assert_array_equal(_sample_counts(grey, step), want)


def test_sample_counts_compiled_and_interpreted(tmp_path):
    from conftest import compiled_and_interpreted
    script = (
        "import json, numpy as np\n"
        "from qrreader import jit\n"
        "from qrreader.image import _sample_counts\n"
        "grey = np.random.default_rng(5).integers(0, 256, (83, 117)).astype(np.uint8)\n"
        "print(json.dumps([jit.compiled()] + [_sample_counts(grey, s).tolist() for s in (1, 4)]))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted
