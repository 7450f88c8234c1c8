"""Blurred grids (issue 15): blur of half a module or more mixes each module centre with its neighbours, so
a grid's modules are also decided with the neighbours' share taken out (rectify.blur_deconvolve), and the
decision whose function patterns agree better is kept (rectify.best_dark; docs/tuning.md, "deblurred grid")."""
import cv2
import numpy as np
import pytest
import segno

import qrreader
from bench import hardcases
from qrreader import rectify
from qrreader.options import ReaderOptions
from qrreader.zbar import ZBar


@pytest.mark.parametrize("sigma", [3.3, 3.6])
def test_a_grid_blurred_past_half_a_module_reads_deblurred(sigma):
    """Blur of ~0.55-0.6 module (sigma 3.3-3.6 px at 6 px a module) turns lone modules to their
    neighbours' grey: the plain decision has 69-110 of 1369 modules wrong and neither it nor the crop reads;
    with the neighbours' share taken out (rectify.blur_deconvolve) 7-26, chosen by the function patterns,
    and the grid reads (blurred/image005 in the BoofCV set)."""
    m = np.array([list(r) for r in segno.make_qr("blurred grid", version=5, error="l").matrix], bool)
    n, ppm, q = m.shape[0], 6, 4
    img = cv2.GaussianBlur((np.kron(~np.pad(m, q), np.ones((ppm, ppm), bool)) * 255).astype(np.uint8), (0, 0), sigma)
    c = np.array([[q, q], [q + n, q], [q + n, q + n], [q, q + n]], float) * ppm
    centres = ((np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1) + q + 0.5) * ppm).astype(np.float32)
    plain = rectify.darker(rectify.module_samples(img, centres))
    assert (plain != m).sum() > 60
    assert ZBar().read(rectify.draw_grid(plain, n)) is None
    assert ZBar().read(img) is None
    assert (rectify.sample_modules(img, c, n) != m).sum() < 30
    assert ZBar().read(rectify.render_grid(img, c, n))[0] == "blurred grid"


def test_a_sharp_grid_keeps_the_plain_decision():
    """The deblurred decision is taken only where the function patterns agree better: on a code blurred
    by 0.4 module the plain one (no module wrong) stays."""
    m = np.array([list(r) for r in segno.make_qr("sharp grid", version=3, error="l").matrix], bool)
    n, ppm, q = m.shape[0], 6, 4
    img = cv2.GaussianBlur((np.kron(~np.pad(m, q), np.ones((ppm, ppm), bool)) * 255).astype(np.uint8), (0, 0), 2.5)
    centres = ((np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1) + q + 0.5) * ppm).astype(np.float32)
    mask, fdark = rectify.function_patterns(n)
    vals = rectify.module_samples(img, centres)
    assert (rectify.darker(rectify.blur_deconvolve(vals, rectify.DEBLUR)) != m).sum() > 0
    dark, _ = rectify.best_dark(img, centres, False, mask, fdark)
    assert (dark != m).sum() == 0


def test_the_reader_reads_a_blurred_hard_case_by_its_deblurred_grid():
    # bench/hardcases.py's Gaussian blur sigma 1.7 bin, frame 1 (test_sharpened.py's frame): without the
    # sharpened crop and frame, the deblurred grid reads it and the plain one does not
    frame = hardcases.make_frame("blur", "sigma=1.7", 1)
    kw = dict(backend="numpy", sharpened_guess=False, sharpened_frame=False)
    assert [c.text for c in qrreader.Reader(**kw).decode(frame.grey)] == [frame.codes[0].text]
    assert qrreader.Reader(deblurred_grid=False, **kw).decode(frame.grey) == []


def test_every_effort_decides_grids_deblurred_too():
    # it costs no ZBar call: the registration compares one more decision of the same samples
    assert all(ReaderOptions.preset(e).deblurred_grid for e in ("fast", "balanced", "thorough"))


def test_a_sharpened_views_grids_sample_the_grey_before_the_mask():
    # blurred/image045 (BoofCV dev half): only the sharpened pass located its code at the right size, and its
    # grid read from the plain grey, deblurred, not from the unsharp-masked one
    from qrreader.budget import ZBarBudget
    from qrreader.frame import Frame
    grey = cv2.GaussianBlur(np.kron(np.eye(8, dtype=np.uint8) * 255, np.ones((8, 8), np.uint8)), (0, 0), 2)
    f = Frame(grey, ZBar(), ZBarBudget(60, 4_000_000, None))
    sharp = f.sharpened_view(1.5)
    assert sharp.grid_grey is grey and not np.array_equal(sharp.grey, grey)
    assert sharp.clipped_view(200).grid_grey is None           # a clipped view samples its own grey
    assert f.grid_grey is None
