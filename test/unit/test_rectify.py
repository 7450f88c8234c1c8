"""Rectification renderings (stage 6): the re-rendered grid is drawn at rectify.GRID_PPM px a module, and
what ZBar reads from it comes back in the crops' 4 px-a-module coordinates (guesses.read_quad, decoder="zbar")."""
import numpy as np
import pytest

from qrreader.rectify import GRID_PPM, PX_PER_MODULE, QUIET, sample_modules
from qrreader.renderings import render, render_ppm
from qrreader.zbar import ZBar

from conftest import modules, place, render as code_image


@pytest.mark.parametrize("version", [1, 2, 7, 10, 25, 40])
def test_grid_renders_read_at_grid_ppm(version):
    """A perspective view of the code, re-rendered as its grid at 2 px a module: ZBar reads it, and its
    corner points lie where the quad's corners are in the crop (within a module at 4 ppm)."""
    text = "grid %02d" % version
    n = modules(text, error="l", version=version)
    scale = 6 if version < 25 else 3
    corners = np.array([[60, 50], [60 + 8 * n * scale // 10, 70], [50 + 8 * n * scale // 10, 40 + 8 * n * scale // 10],
                        [40, 60 + 8 * n * scale // 10]], np.float64)
    side = 80 + n * scale
    grey = place(code_image(text, scale=scale, border=4, error="l", version=version), n, scale, 4, corners,
                 shape=(side, side))
    crop = render(grey, corners, n, 0, "grid")
    assert crop.shape == ((n + 2 * QUIET) * GRID_PPM,) * 2
    res = ZBar().read(crop)
    assert res is not None and res[0] == text
    points = res[2] * (PX_PER_MODULE / render_ppm("grid"))
    lo, hi = QUIET * PX_PER_MODULE, (QUIET + n) * PX_PER_MODULE
    expect = np.array([[lo, lo], [lo, hi], [hi, hi], [hi, lo]], np.float64)   # ZBar's TL, BL, BR, TR
    assert np.abs(points - expect).max() <= PX_PER_MODULE


def test_the_crops_keep_four_px_a_module():
    assert GRID_PPM < PX_PER_MODULE
    assert render_ppm("grid") == render_ppm("plaingrid") == GRID_PPM
    assert {render_ppm(h) for h in ("crop", "binarized", "sharpened")} == {PX_PER_MODULE}


@pytest.mark.parametrize("how", ["grid", "bentgrid"])
def test_a_stop_that_says_true_abandons_the_grids_searches(how):
    """The frame's deadline is asked during the registration and the bent grid's pattern search (up to
    ~20 ms for a version 40 code): past it the rendering ends as None; unasked, the same grid as before.
    The fourth corner is a module off, so that the registration has candidates to try."""
    text = "stop %s" % how
    n = modules(text, error="l", version=7)
    corners = np.array([[40, 40], [40 + 5 * n, 40], [40 + 5 * n, 40 + 5 * n], [40, 40 + 5 * n]], np.float64)
    grey = place(code_image(text, scale=5, border=4, error="l", version=7), n, 5, 4, corners,
                 shape=(80 + 5 * n, 80 + 5 * n))
    corners[2] += (5.0, 4.0)
    asked = []

    def stop():
        asked.append(1)
        return len(asked) > 3
    assert render(grey, corners, n, 0, how, stop=stop) is None and len(asked) == 4
    assert np.array_equal(render(grey, corners, n, 0, how, stop=lambda: False), render(grey, corners, n, 0, how))
    assert ZBar().read(render(grey, corners, n, 0, how))[0] == text


def test_a_grid_whose_patterns_all_agree_tries_no_candidate():
    """Registration keeps a candidate only when it scores more: from a grid whose function patterns agree in
    every module none can, so none is sampled (the deadline is never asked) and the grid is the plain one."""
    text = "all agree"
    n = modules(text, error="l", version=7)
    corners = np.array([[40, 40], [40 + 5 * n, 40], [40 + 5 * n, 40 + 5 * n], [40, 40 + 5 * n]], np.float64)
    grey = place(code_image(text, scale=5, border=4, error="l", version=7), n, 5, 4, corners,
                 shape=(80 + 5 * n, 80 + 5 * n))
    asked = []
    dark = sample_modules(grey, corners, n, register=True, stop=lambda: asked.append(1))
    assert asked == [] and np.array_equal(dark, sample_modules(grey, corners, n))


def test_a_grid_with_few_patterns_right_after_the_first_round_is_none():
    """Texture where a v7 code's corners would be: its function patterns agree in about half their modules,
    under HOPELESS after the fourth corner's candidates, so the registration gives up (no grid, no ZBar
    call); a real code a module off is registered and read."""
    n = 45
    corners = np.array([[40, 40], [40 + 5 * n, 40], [40 + 5 * n, 40 + 5 * n], [40, 40 + 5 * n]], np.float64)
    noise = np.random.default_rng(3).integers(0, 256, (80 + 5 * n, 80 + 5 * n)).astype(np.uint8)
    assert sample_modules(noise, corners, n) is not None
    assert sample_modules(noise, corners, n, register=True) is None
    assert render(noise, corners, n, 0, "grid") is None
