"""Module sampling (sampling.py, compiled) gives bit for bit what the OpenCV calls it stands for give, and the
same compiled and interpreted (NUMBA_DISABLE_JIT=1)."""
import cv2
import numpy as np
import pytest

from qrreader import rectify, sampling
from qrreader.qr.layout import function_patterns

from conftest import compiled_and_interpreted


def random_case(rng):
    size = int(21 + 4 * rng.integers(0, 40))
    h, w = (int(v) for v in rng.integers(40, 300, 2))
    grey = cv2.GaussianBlur(rng.integers(0, 256, (h, w)).astype(np.uint8), (0, 0), float(rng.uniform(0.5, 3)))
    corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float64) + rng.normal(0, 30, (4, 2))
    return grey, corners.astype(np.float32), size


def opencv_centres(corners, size):
    """(homography, module centres (size, size, 2)) as the OpenCV implementation computed them."""
    src = np.array([[0, 0], [size, 0], [size, size], [0, size]], np.float32)
    h = cv2.getPerspectiveTransform(src, corners)
    c = np.arange(size, dtype=np.float32) + 0.5
    mx, my = np.meshgrid(c, c)
    return h, cv2.perspectiveTransform(np.stack([mx, my], -1).reshape(-1, 1, 2), h).reshape(size, size, 2)


def test_the_homography_is_getperspectivetransforms():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        _, corners, size = random_case(rng)
        src = np.array([[0, 0], [size, 0], [size, size], [0, size]], np.float32)
        assert np.array_equal(sampling.homography(src, corners), cv2.getPerspectiveTransform(src, corners))


def test_samples_are_perspectivetransform_then_remap():
    rng = np.random.default_rng(2)
    for _ in range(60):
        grey, corners, size = random_case(rng)
        h, pts = opencv_centres(corners, size)
        ref = cv2.remap(grey, pts, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        assert np.array_equal(sampling.grid_samples(grey, h, size), ref)
        assert np.array_equal(sampling.samples_at(grey, pts), ref)


def test_the_bilinear_weights_are_remaps_far_outside_too():
    grey = np.random.default_rng(3).integers(0, 256, (37, 53)).astype(np.uint8)
    pts = np.random.default_rng(4).uniform(-500, 500, (80, 80, 2)).astype(np.float32)
    ref = cv2.remap(grey, pts, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    assert np.array_equal(sampling.samples_at(grey, pts), ref)


def reference_best(grey, pts, inverted, mask, fdark, deblur=True):
    """rectify.best_dark as it was written with OpenCV (module_samples, darker, blur_deconvolve)."""
    vals = rectify.module_samples(grey, pts)
    best = None
    for v in (vals, rectify.blur_deconvolve(vals, rectify.DEBLUR)) if deblur else (vals,):
        d = rectify.darker(v, inverted)
        sv = int(np.count_nonzero(d[mask] == fdark[mask]))
        if best is None or sv > best[1]:
            best = (d, sv)
    return best


def test_the_decisions_are_the_opencv_ones():
    rng = np.random.default_rng(5)
    for _ in range(120):
        grey, corners, size = random_case(rng)
        h, pts = opencv_centres(corners, size)
        mask, fdark = function_patterns(size)
        for inverted in (False, True):
            for deblur in (False, True):
                ref = reference_best(grey, pts, inverted, mask, fdark, deblur)
                got = sampling.decide_best(sampling.grid_samples(grey, h, size), inverted, mask, fdark, deblur)
                assert np.array_equal(got[0], ref[0]) and got[1] == ref[1]


def test_registration_moves_a_misplaced_fourth_corner_back():
    import segno
    m = np.array(segno.make_qr("registration", version=4, error="l").matrix, bool)
    n, ppm, q = m.shape[0], 6, 4
    img = cv2.GaussianBlur((np.kron(~np.pad(m, q), np.ones((ppm, ppm), bool)) * 255).astype(np.uint8), (0, 0), 1.5)
    true = np.array([[q, q], [q + n, q], [q + n, q + n], [q, q + n]], np.float64) * ppm
    off = true.copy()
    off[2] += (1.5 * ppm, -1.0 * ppm)
    from qrreader.qr import decode_grid, read_grid
    assert read_grid(rectify.sample_grid(img, off, n)[0])[0] is None        # through the misplaced corner
    dark, corners = rectify.sample_grid(img, off, n, register=True)         # on the function patterns
    got = decode_grid(dark)
    assert got.text == "registration" and got.errors > 0
    assert np.abs(corners - true).max() <= 1.0 * ppm
    # on every module of the symbol read (guesses.read_modules): nearer still
    _, fitted = rectify.sample_grid(img, corners, n, register=True, template=(np.ones((n, n), bool), got.modules))
    assert np.abs(fitted - true).max() <= 0.5 * ppm


def test_sampling_is_the_same_interpreted(tmp_path):
    script = (
        "import json, cv2, numpy as np\n"
        "from qrreader import rectify, sampling, jit\n"
        "rng = np.random.default_rng(9)\n"
        "out = [jit.compiled()]\n"
        "for k in range(4):\n"
        "    size = 21 + 8 * k\n"
        "    grey = cv2.GaussianBlur(rng.integers(0, 256, (120, 140)).astype(np.uint8), (0, 0), 1.5)\n"
        "    c = np.array([[5, 6], [130, 9], [128, 112], [4, 110]], np.float64) + rng.normal(0, 2, (4, 2))\n"
        "    got = rectify.sample_grid(grey, c, size, inverted=bool(k % 2), register=True)\n"
        "    out.append(None if got is None else [got[0].astype(int).tolist(), got[1].tolist()])\n"
        "    d, s = sampling.sample_at(grey, c, size, False, *__import__('qrreader.qr.layout', fromlist=['x'])"
        ".function_patterns(size), True)\n"
        "    out.append([d.astype(int).tolist(), int(s)])\n"
        "print(json.dumps(out))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted
