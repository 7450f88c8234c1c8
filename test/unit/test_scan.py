import numpy as np
import pytest

from qrreader.opencl import NumpyBackend
from qrreader.scan import scan, scan_lines
from qrreader.threshold import threshold

from conftest import DATA, render


def line_of(runs, first_dark=True, lead=5):
    """One binary line: `lead` light pixels, then the runs alternating from dark (or light)."""
    v = [0] * lead
    c = 1 if first_dark else 0
    for r in runs:
        v += [c] * r
        c ^= 1
    v += [1 - c] * 0
    return np.array([v + [0] * 4], np.uint8)


def test_one_pattern_gives_one_hit_with_centre_and_width():
    hits = scan_lines(line_of([4, 4, 12, 4, 4]))
    assert len(hits) == 1
    # centre run starts at 5 + 8 = 13, length 12 -> centre 19.0 px = 38 half pixels
    assert hits.pos2[0] == 38 and hits.width[0] == 28 and hits.pol[0] == 0


def test_inverted_pattern_found_in_the_same_pass():
    # light:dark:light(3):dark:light inside dark surroundings
    v = np.array([[1] * 5 + [0] * 3 + [1] * 3 + [0] * 9 + [1] * 3 + [0] * 3 + [1] * 5], np.uint8)
    hits = scan_lines(v)
    assert len(hits) == 1 and hits.pol[0] == 1 and hits.width[0] == 21


@pytest.mark.parametrize("runs,found", [
    ([2, 2, 6, 2, 2], True),
    ([1, 1, 3, 1, 1], True),
    ([3, 1, 3, 1, 1], False),     # outer run of 3 in a 9-px pattern: 2.3 modules
    ([2, 2, 2, 2, 2], False),     # no 3-module centre
    ([2, 2, 10, 2, 2], False),    # centre 10 of 18 px = 3.9 modules > 3.8
    ([2, 2, 5, 2, 2], True),      # centre 2.7 modules
])
def test_ratio_tolerances(runs, found):
    assert (len(scan_lines(line_of(runs))) > 0) == found


def test_max_hits_per_line_keeps_the_first():
    runs = [2, 2, 6, 2, 2, 8] * 10
    v = line_of(runs)
    all_hits = scan_lines(v, max_hits=64)
    few = scan_lines(v, max_hits=3)
    assert len(all_hits) >= 10 and len(few) == 3
    assert np.array_equal(few.pos2, all_hits.pos2[:3])


def test_rendered_code_has_row_and_column_hits_at_the_finder_centres():
    img = render("scan test", scale=5, border=4)
    dark = threshold(img, 33, 10)
    rows, cols = scan(dark)
    # finder centres of a code at 4..4+n modules: 3.5 modules in from the corners
    c = (4 + 3.5) * 5
    near = (np.abs(rows.pos2 / 2 - c) <= 1) & (np.abs(rows.line - c) <= 7)
    assert near.sum() >= 10
    assert np.all(rows.width[near] == 35)
    near_c = (np.abs(cols.pos2 / 2 - c) <= 1) & (np.abs(cols.line - c) <= 7)
    assert near_c.sum() >= 10


def _same(a, b):
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("line", "pos2", "width", "pol"))


@pytest.mark.parametrize("shape", [(1, 1), (1, 100), (7, 3), (97, 131), (480, 640)])
def test_opencl_computes_exactly_what_numpy_computes(opencl_reader, shape):
    rng = np.random.default_rng(shape[0])
    grey = rng.integers(0, 256, shape, dtype=np.uint8)
    grey = (grey // 128 * 200 + 20).astype(np.uint8)    # two levels: many runs and hits
    ocl = opencl_reader._backend
    for window, c in ((3, 0), (33, 10)):
        d1, r1, c1 = ocl.threshold_scan(grey, window, c, 5, 8, 64)
        d2, r2, c2 = NumpyBackend().threshold_scan(grey, window, c, 5, 8, 64)
        assert np.array_equal(d1, d2)
        assert _same(r1, r2) and _same(c1, c2)


def test_opencl_equals_numpy_hits_on_real_photos(opencl_reader):
    import cv2
    from qrreader.threshold import auto_window
    files = sorted((DATA / "zxing").glob("*.png"))[:8]
    assert files
    total = 0
    for f in files:
        g = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        w = auto_window(*g.shape)
        d1, r1, c1 = opencl_reader._backend.threshold_scan(g, w, 10, 5, 8, 64)
        d2, r2, c2 = NumpyBackend().threshold_scan(g, w, 10, 5, 8, 64)
        assert np.array_equal(d1, d2) and _same(r1, r2) and _same(c1, c2), f.name
        total += len(r1) + len(c1)
    assert total > 100
