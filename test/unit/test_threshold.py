import numpy as np
import pytest

from qrreader.threshold import auto_window, check_window, threshold


def brute_force(grey, window, c):
    h, w = grey.shape
    r = window // 2
    out = np.zeros_like(grey)
    for y in range(h):
        for x in range(w):
            win = grey[max(0, y - r):y + r + 1, max(0, x - r):x + r + 1].astype(np.int64)
            # dark when below the window mean minus C (integers: (g + C) * area < sum)
            out[y, x] = (int(grey[y, x]) + c) * win.size < win.sum()
    return out


@pytest.mark.parametrize("window,c", [(3, 0), (5, 10), (9, 3), (33, 10)])
def test_threshold_matches_definition_including_borders(window, c):
    rng = np.random.default_rng(window)
    grey = rng.integers(0, 256, (23, 31), dtype=np.uint8)
    assert np.array_equal(threshold(grey, window, c), brute_force(grey, window, c))


def test_dark_square_on_light_is_dark_and_flat_is_light():
    grey = np.full((60, 60), 220, np.uint8)
    grey[20:30, 20:30] = 30
    d = threshold(grey, 33, 10)
    assert d[20:30, 20:30].all()
    assert d[:, 40:].sum() == 0          # uniform light area: never dark
    assert threshold(np.full((10, 10), 77, np.uint8), 5, 10).sum() == 0


def test_window_rules():
    assert auto_window(300, 400) == 33
    assert auto_window(480, 640) == 41
    assert auto_window(1080, 1920) == 91          # 1080 / 12, odd
    assert auto_window(100000, 100000) == 255
    assert check_window(33) == 33
    for bad in (2, 4, 1, 257):
        with pytest.raises(ValueError):
            check_window(bad)


@pytest.mark.parametrize("shape", [(1, 1), (4, 1), (1, 4), (3, 9), (8, 8), (23, 31), (40, 9)])
@pytest.mark.parametrize("window,c", [(3, 0), (7, -5), (33, 10), (255, 2), (5, 300), (5, -300)])
def test_threshold_matches_definition_for_any_shape_window_and_c(shape, window, c):
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    grey = rng.integers(0, 256, shape, dtype=np.uint8)
    got = threshold(grey, window, c)
    assert got.dtype == np.uint8 and got.shape == shape
    assert np.array_equal(got, brute_force(grey, window, max(min(c, 256), -256)))
    assert np.array_equal(got, brute_force(grey, window, c))     # clamping C changes nothing
