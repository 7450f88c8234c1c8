"""Curved codes (issue 15): a grid that bends to the finder and alignment patterns (bent_grid.py) reads a
code wrapped on a cylinder that one homography cannot hold."""
import numpy as np
import pytest

from bench import hardcases
from qrreader.bent_grid import bent_centres, fit_spline, spline_at
from qrreader.options import ReaderOptions
from qrreader.renderings import render
from qrreader.zbar import ZBar


@pytest.fixture(scope="module")
def wrapped():
    # bench/hardcases.py cylinder 40 degrees + motion blur 4 px, frame 13: a version 9 code of 3-4 px modules
    return hardcases.make_frame("combo", "arc=40 length=4", 13)


def test_the_bent_grid_reads_a_wrapped_code_the_flat_grid_does_not(wrapped):
    code = wrapped.codes[0]
    n = 17 + 4 * code.version
    zbar = ZBar()
    flat = zbar.read(render(wrapped.grey, code.corners, n, 0, "plaingrid"))
    bent = zbar.read(render(wrapped.grey, code.corners, n, 0, "bentgrid"))
    assert flat is None or flat[0] != code.text
    assert bent is not None and bent[0] == code.text


def test_a_wrong_size_fits_the_patterns_worse(wrapped):
    code = wrapped.codes[0]
    n = 17 + 4 * code.version
    fits = {s: bent_centres(wrapped.grey, code.corners, s, 0)[1] for s in (n - 4, n, n + 4)}
    assert fits[n] > max(fits[n - 4], fits[n + 4])


def test_the_spline_keeps_an_affine_offset_field_and_passes_near_its_points():
    rng = np.random.default_rng(1)
    p = rng.uniform(0, 50, (9, 2))
    affine = p @ np.array([[0.02, -0.01], [0.03, 0.01]]) + np.array([0.5, -1.0])
    q = rng.uniform(0, 50, (20, 2))
    model = fit_spline(p, affine, smoothing=0.0)
    np.testing.assert_allclose(spline_at(model, q), q @ np.array([[0.02, -0.01], [0.03, 0.01]]) + [0.5, -1.0],
                               atol=1e-6)
    bumpy = affine + rng.normal(0, 1.0, affine.shape)
    np.testing.assert_allclose(spline_at(fit_spline(p, bumpy, smoothing=0.0), p), bumpy, atol=1e-6)
    assert np.allclose(spline_at(None, q), 0.0)


def test_only_thorough_bends_the_grid():
    assert ReaderOptions().bent_grid
    assert not ReaderOptions.preset("balanced").bent_grid and not ReaderOptions.preset("fast").bent_grid


def test_a_large_code_whose_curvature_defeats_the_timing_count_is_read_from_the_parallelogram_fourth_corner():
    # bench/hardcases.py cylinder 40 degrees, seed 4, frame 6 at 1920x1080: a version 14 code whose located
    # fourth corner is ~14 modules off its bent edge and whose timing patterns count no size (docs/tuning.md)
    import qrreader
    frame = hardcases.make_frame("cylinder", "arc=40", 6, seed=4, size=(1920, 1080))
    assert [c.text for c in qrreader.Reader(backend="numpy").decode(frame.grey)] == [frame.codes[0].text]
    assert qrreader.Reader(backend="numpy", bent_grid=False).decode(frame.grey) == []


def test_the_parallelogram_bent_grid_is_offered_only_when_the_timing_patterns_counted_no_size():
    from qrreader.corners import Quad
    from qrreader.guesses import guesses

    class _Frame:
        bent, sharpened, candidates, grey, decoder = True, False, [], np.zeros((10, 10), np.uint8), "grid"
    # the fourth corner 10 modules off the parallelogram's; version 1 (no alignment pattern to search for)
    quad = Quad(np.array([[0, 0], [100, 0], [140, 140], [0, 100]], np.float64), 21, 4.0, 0, None, [])
    bent = [q.corners[2].tolist() for q, how in guesses(_Frame(), quad, None, crops_only=True) if how == "bentgrid"]
    assert bent == [[140.0, 140.0], [100.0, 100.0]]
    bent = [q for q, how in guesses(_Frame(), quad, None, crops_only=False, likely=True) if how == "bentgrid"]
    assert len(bent) == 1
