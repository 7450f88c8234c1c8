"""Stage 5's finder rings (corners.ring_corners): the ring's component from a flood fill at a seed on it,
its outer corners from the component's contour."""
import cv2
import numpy as np
import pytest

from qrreader.corners import line_means, ring_corners

from conftest import compiled_and_interpreted


def _finder(m, angle, touch=False):
    """Binary image (1 = dark) of a finder pattern of m px modules turned by angle about (200, 200), and its
    true outer corners (TL, TR, BR, BL along the turned axes); touch: a dark bar joined to the ring that runs
    out of the search window."""
    k = 16
    cells = np.ones((7, 7), np.uint8)
    cells[1:6, 1:6] = 0
    cells[2:5, 2:5] = 1
    big = cv2.resize(cells * 255, (7 * k, 7 * k), interpolation=cv2.INTER_NEAREST)
    rot = cv2.getRotationMatrix2D((3.5 * k, 3.5 * k), -np.degrees(angle), m / k)
    rot[:, 2] += np.array([200.0, 200.0]) - 3.5 * k
    img = cv2.warpAffine(big, rot, (400, 400), flags=cv2.INTER_AREA)
    dark = (img > 127).astype(np.uint8)
    u = np.array([np.cos(angle), np.sin(angle)])
    v = np.array([-u[1], u[0]])
    if touch:
        p = (np.array([200.0, 200.0]) + 3.2 * m * u).astype(int)
        cv2.line(dark, tuple(int(x) for x in p), tuple(int(x) for x in p + (12 * m * u).astype(int)), 1, max(2, int(m)))
    d = 3.5 * m
    c = np.array([200.0, 200.0])
    return dark, [c - d * u - d * v, c + d * u - d * v, c + d * u + d * v, c - d * u + d * v], u, v


@pytest.mark.parametrize("m,angle", [(4, 0.0), (6, 0.4), (9, 1.1), (12, 2.5)])
def test_the_ring_gives_the_outer_corners(m, angle):
    dark, truth, u, v = _finder(m, angle)
    got = ring_corners(dark, np.array([200.0, 200.0]), m, u, v, 0)
    assert got is not None and got[1] is not None
    assert max(np.hypot(*(a - b)) for a, b in zip(got[0], truth)) <= 1.5   # half a pixel of drawing convention
    assert ring_corners(dark, np.array([200.0, 200.0]), m, u, v, 0, check_only=True) is True
    # an inverted pattern: light ring on dark, pol 1
    assert ring_corners(1 - dark, np.array([200.0, 200.0]), m, u, v, 1, check_only=True) is True


def test_a_ring_merged_with_dark_that_leaves_the_window_is_refused():
    dark, _, u, v = _finder(8, 0.3, touch=True)
    assert ring_corners(dark, np.array([200.0, 200.0]), 8, u, v, 0) is None


def test_zbar_corners_far_from_the_quad_map_back_without_numpy_linalg(monkeypatch):
    # OpenBLAS solved even this 3x3 on its threads, which then spun ~0.1 s on the other core (docs/tuning.md)
    from qrreader.corners import Quad
    from qrreader.guesses import code_order
    from qrreader.rectify import homography

    def refuse(*a, **k):
        raise AssertionError("numpy.linalg called")
    monkeypatch.setattr(np.linalg, "inv", refuse)
    quad = Quad(np.array([[100, 100], [200, 110], [190, 210], [95, 200]], np.float64), 21, 4.8, 0, (0, 1, 2))
    truth = np.array([[120, 120], [220, 130], [210, 230], [115, 220]], np.float64)   # TL, TR, BR, BL
    h = homography(quad.corners, quad.size)
    zbar = cv2.perspectiveTransform(truth[[0, 3, 2, 1]].reshape(-1, 1, 2), h).reshape(4, 2)   # TL, BL, BR, TR
    corners, mirrored = code_order(quad, zbar)
    assert np.abs(corners - truth).max() < 1e-6 and not mirrored


def reference_line_means(dark, a, b, pol):
    """corners.line_means as NumPy computed it before it was compiled: every line's Bresenham pixels at once."""
    d = b - a
    ad = np.abs(d)
    n = ad.max(axis=1)
    k = np.arange(int(n.max()) + 1)[None, :]
    valid = k <= n[:, None]
    xmajor = (ad[:, 0] >= ad[:, 1])[:, None]
    major = np.maximum(n, 1)[:, None]
    minor = ad.min(axis=1)[:, None]
    step_minor = (2 * k * minor + major) // (2 * major)
    sx, sy = np.sign(d[:, 0])[:, None], np.sign(d[:, 1])[:, None]
    xs = a[:, 0:1] + sx * np.where(xmajor, k, step_minor)
    ys = a[:, 1:2] + sy * np.where(xmajor, step_minor, k)
    h, w = dark.shape
    inside = valid & (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    v = np.zeros(xs.shape, np.uint8)
    v[inside] = dark[ys[inside], xs[inside]] ^ pol
    return v.sum(axis=1) / valid.sum(axis=1)


def test_line_means_is_the_numpy_one():
    """Lines in every direction, of length 0 up, partly or wholly outside the image: the same shares."""
    rng = np.random.default_rng(7)
    dark = (rng.random((60, 80)) < 0.4).astype(np.uint8)
    for _ in range(200):
        a = rng.integers(-20, 100, (int(rng.integers(1, 12)), 2))
        b = a + rng.integers(-40, 41, a.shape) * int(rng.integers(0, 2))
        for pol in (0, 1):
            assert np.array_equal(line_means(dark, a, b, pol), reference_line_means(dark, a, b, pol))


def test_line_means_compiled_and_interpreted(tmp_path):
    script = (
        "import json, numpy as np\n"
        "from qrreader import jit\n"
        "from qrreader.corners import line_means\n"
        "rng = np.random.default_rng(2)\n"
        "dark = (rng.random((50, 70)) < 0.5).astype(np.uint8)\n"
        "a = rng.integers(-10, 80, (40, 2)); b = a + rng.integers(-30, 31, (40, 2))\n"
        "print(json.dumps([jit.compiled(), line_means(dark, a, b, 0).tolist(), line_means(dark, a, b, 1).tolist()]))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted


def reference_component(roi, sx, sy):
    """rings._fill's component by cv2.floodFill (8-connected), and rings._outer_boundary's pixels: the
    component's pixels at the window's edge or 4-beside background that a 4-connected fill from beyond the
    window's edge reaches, in raster order."""
    h, w = roi.shape
    mask = np.zeros((h + 2, w + 2), np.uint8)
    cv2.floodFill(roi.copy(), mask, (int(sx), int(sy)), 2, 0, 0, 8 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
    comp = mask[1:-1, 1:-1]
    free = np.pad(1 - comp, 1, constant_values=1)      # a ring of background round the window: its outside
    outside = np.zeros((h + 4, w + 4), np.uint8)
    cv2.floodFill(free.copy(), outside, (0, 0), 2, 0, 0, 4 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
    out = outside[1:-1, 1:-1]
    near = (out[:-2, 1:-1] | out[2:, 1:-1] | out[1:-1, :-2] | out[1:-1, 2:]).astype(bool)
    edge = np.zeros_like(near)
    edge[0, :] = edge[-1, :] = edge[:, 0] = edge[:, -1] = True
    ys, xs = np.nonzero(comp.astype(bool) & (near | edge))
    return comp, ys, xs


def _blobs(rng, h, w):
    """Random dark blobs, finder-like rings among them, some reaching the window's edge."""
    img = (rng.random((h, w)) < rng.uniform(0.2, 0.6)).astype(np.uint8)
    img = cv2.morphologyEx(img, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
    cv2.circle(img, c, int(rng.integers(3, 20)), 1, int(rng.integers(1, 5)))
    return img


def test_ring_fills_are_opencvs_component_and_outer_boundary():
    """rings' run-at-a-time fills against cv2.floodFill: the same component, area and box, the same outer
    boundary in the same order, on random blobs (holes, specks, touching the window's edge) and drawn finders."""
    from qrreader import rings
    rng = np.random.default_rng(11)
    cases = []
    for _ in range(300):
        img = _blobs(rng, int(rng.integers(5, 70)), int(rng.integers(5, 70)))
        ys, xs = np.nonzero(img)
        if len(ys):
            k = int(rng.integers(len(ys)))
            cases.append((img, int(xs[k]), int(ys[k])))
    for m, angle in ((4, 0.0), (6, 0.4), (9, 1.1), (12, 2.5)):
        dark = _finder(m, angle, touch=angle == 0.4)[0]
        roi = np.ascontiguousarray(dark[200 - 6 * m:200 + 6 * m, 200 - 6 * m:200 + 6 * m])
        cases.append((roi, int(6 * m + 3 * m * np.cos(angle)), int(6 * m + 3 * m * np.sin(angle))))
    for roi, sx, sy in cases:
        comp_ref, ys_ref, xs_ref = reference_component(roi, sx, sy)
        comp = np.zeros_like(roi)
        area, left, top, right, bottom = rings._fill(roi, sx, sy, comp)
        assert np.array_equal(comp, comp_ref)
        ry, rx = np.nonzero(comp_ref)
        assert (area, left, top, right, bottom) == (len(ry), rx.min(), ry.min(), rx.max(), ry.max())
        ys, xs = rings._outer_boundary(comp, left, top, right, bottom)
        assert np.array_equal(ys, ys_ref) and np.array_equal(xs, xs_ref)


def test_ring_compiled_and_interpreted(tmp_path):
    """rings.ring on drawn finders (both polarities, with and without check_only), compiled and interpreted; the
    drawings are made here and handed to the script as a file."""
    cases = [(m, angle, *_finder(m, angle)) for m, angle in ((4, 0.0), (6, 0.4), (9, 1.1), (12, 2.5))]
    np.savez(tmp_path / "finders.npz", m=[c[0] for c in cases], dark=np.stack([c[2] for c in cases]),
             u=np.stack([c[4] for c in cases]), v=np.stack([c[5] for c in cases]))
    script = (
        "import json, numpy as np\n"
        "from qrreader import jit, rings\n"
        f"f = np.load({str(tmp_path / 'finders.npz')!r})\n"
        "out = [jit.compiled()]\n"
        "for m, dark, u, v in zip(f['m'], f['dark'], f['u'], f['v']):\n"
        "    for pol, img in ((0, dark), (1, 1 - dark)):\n"
        "        for check in (False, True):\n"
        "            s, c, sd = rings.ring(np.ascontiguousarray(img), 200.0, 200.0, float(m), u[0], u[1], v[0], v[1],"
        " pol, check)\n"
        "            out.append([int(s), c.tolist(), sd.tolist()])\n"
        "print(json.dumps(out))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert [c[0] for c in compiled] == [c[0] for c in interpreted]
    # the fitted sides' float32 cos and sin: libm's compiled, NumPy's interpreted, a last bit apart
    for c, i in zip(compiled, interpreted):
        assert np.allclose(c[1], i[1], rtol=0, atol=1e-4) and np.allclose(c[2], i[2], rtol=0, atol=1e-5)
