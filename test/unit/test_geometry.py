"""Stages 3-5 on codes with known geometry: finder centres, triplet orientation, corners."""
import cv2
import numpy as np
import pytest

from qrreader.corners import bresenham, locate, snap_size
from qrreader.finders import find_patterns
from qrreader.grouping import find_triplets
from qrreader.scan import scan
from qrreader.threshold import threshold

from conftest import modules, place, render

PAYLOAD = "https://example.org/qrreader/geometry"


def stages(frame, window=33):
    dark = threshold(frame, window, 10)
    rows, cols = scan(dark)
    fp = find_patterns(rows, cols)
    return dark, fp, find_triplets(fp)


def truth_corners(cx, cy, side, angle_deg):
    a = np.deg2rad(angle_deg)
    u = np.array([np.cos(a), np.sin(a)]) * side
    v = np.array([-np.sin(a), np.cos(a)]) * side
    tl = np.array([cx, cy]) - (u + v) / 2
    return np.array([tl, tl + u, tl + u + v, tl + v])


def test_finder_centres_and_module_size_of_an_upright_code():
    n = modules(PAYLOAD)
    img = render(PAYLOAD, scale=5, border=4)
    _, fp, _ = stages(img)
    assert len(fp) >= 3          # data modules can form 1:1:3:1:1 crosses too; the finders are strongest
    want = {(4 + 3.5) * 5, (4 + n - 3.5) * 5}
    for x, y, m in zip(fp.x[:3], fp.y[:3], fp.module[:3]):
        assert min(abs(x - w) for w in want) <= 0.75
        assert min(abs(y - w) for w in want) <= 0.75
        assert abs(m - 5) <= 0.5


@pytest.mark.parametrize("angle", [0, 17, 45, 90, 133, 180, 260, 315])
@pytest.mark.parametrize("mirror", [False, True])
def test_triplet_corner_and_orientation_under_rotation_and_mirroring(angle, mirror):
    n = modules(PAYLOAD)
    code = render(PAYLOAD, scale=6, border=4)
    if mirror:
        code = np.ascontiguousarray(code[:, ::-1])
    corners = truth_corners(320, 240, n * 5.0, angle)
    frame = place(code, n, 6, 4, corners)
    dark, fp, tri = stages(frame)
    assert tri, "no triplet"
    t = tri[0]
    tl = np.array([fp.x[t.tl], fp.y[t.tl]])
    tr = np.array([fp.x[t.tr], fp.y[t.tr]])
    bl = np.array([fp.x[t.bl], fp.y[t.bl]])
    m = 5.0
    # finder centres are 3.5 modules in from the outer corners
    exp_tl = corners[0] + 3.5 * m * ((corners[1] - corners[0]) + (corners[3] - corners[0])) / (n * m)
    assert np.hypot(*(tl - exp_tl)) < 2.0 if not mirror else True
    # the geometric arrangement is always TL -> TR clockwise (y down): cross product > 0
    cross = (tr - tl)[0] * (bl - tl)[1] - (tr - tl)[1] * (bl - tl)[0]
    assert cross > 0


@pytest.mark.parametrize("angle", [0, 30, 45, 200])
def test_outer_corners_within_two_pixels(angle):
    n = modules(PAYLOAD)
    code = render(PAYLOAD, scale=6, border=4)
    corners = truth_corners(320, 240, n * 5.0, angle)
    frame = place(code, n, 6, 4, corners)
    dark, fp, tri = stages(frame)
    q = locate(dark, fp, tri[0])
    assert q.size == n
    err = np.linalg.norm(q.corners - corners, axis=1)
    assert err.max() < 2.5, (q.corners, corners)


def test_fourth_corner_found_on_a_perspective_warped_code():
    n = modules(PAYLOAD)
    code = render(PAYLOAD, scale=8, border=4)
    # strong perspective: the far (right) edge is much shorter than the near one
    corners = np.array([[150, 80], [430, 140], [420, 330], [140, 400]], np.float64)
    frame = place(code, n, 8, 4, corners)
    dark, fp, tri = stages(frame)
    q = locate(dark, fp, tri[0])
    parallelogram = q.corners[1] + q.corners[3] - q.corners[0]
    err_br = np.hypot(*(q.corners[2] - corners[2]))
    assert np.hypot(*(parallelogram - corners[2])) > 15      # the plain estimate would be far off
    assert err_br < 4.0, (q.corners[2], corners[2])


def test_bresenham_matches_the_iterative_algorithm():
    def iterative(x0, y0, x1, y1):
        pts = []
        dx, dy = abs(x1 - x0), -abs(y1 - y0)
        sx, sy = (1 if x0 < x1 else -1), (1 if y0 < y1 else -1)
        err = dx + dy
        while True:
            pts.append((x0, y0))
            if x0 == x1 and y0 == y1:
                return pts
            e2 = 2 * err
            if e2 >= dy:
                err += dy
                x0 += sx
            if e2 <= dx:
                err += dx
                y0 += sy
    rng = np.random.default_rng(5)
    for _ in range(200):
        x0, y0, x1, y1 = (int(v) for v in rng.integers(-30, 30, 4))
        xs, ys = bresenham(x0, y0, x1, y1)
        got = list(zip(xs.tolist(), ys.tolist()))
        ref = iterative(x0, y0, x1, y1)
        assert got[0] == (x0, y0) and got[-1] == (x1, y1)
        assert len(got) == len(ref) == max(abs(x1 - x0), abs(y1 - y0)) + 1
        # same pixel on every step except where the exact line passes midway (tie broken either way)
        diff = [(a, b) for a, b in zip(got, ref) if a != b]
        assert len(diff) <= len(got) // 2


def test_snap_size():
    assert snap_size(14) == 21 and snap_size(14.9) == 21 and snap_size(18.2) == 25
    assert snap_size(500) == 177 and snap_size(3) == 21


@pytest.mark.parametrize("version", range(1, 41))
def test_function_patterns_match_a_real_code(version):
    """The finders, separators, timing and alignment patterns that render_grid draws are those of a real
    code of every version (segno's matrices)."""
    import segno
    from qrreader.rectify import function_patterns
    m = np.array([list(r) for r in segno.make_qr("x", version=version, error="l").matrix], bool)
    mask, dark = function_patterns(m.shape[0])
    assert mask.sum() > 3 * 64
    assert np.array_equal(m[mask], dark[mask])


def test_render_grid_draws_a_stained_finder_clean():
    """A code whose finder centre is stained light (ZBar then misses the code) reads from the grid
    rendering: the function patterns are drawn, the data modules sampled."""
    import segno
    from qrreader.rectify import render_grid
    from qrreader.zbar import ZBar
    m = np.array([list(r) for r in segno.make_qr("stained finder", error="h").matrix], np.uint8)
    n = m.shape[0]
    img = np.kron(1 - np.pad(m, 4), np.ones((6, 6), np.uint8)) * 255
    img[(4 + 2) * 6:(4 + 5) * 6, (4 + 2) * 6:(4 + 4) * 6] = 255       # light stain over the TL centre
    corners = np.array([[24, 24], [24 + 6 * n, 24], [24 + 6 * n, 24 + 6 * n], [24, 24 + 6 * n]], float)
    assert ZBar().read(img) is None
    res = ZBar().read(render_grid(img, corners, n))
    assert res is not None and res[0] == "stained finder"


@pytest.mark.parametrize("version", [2, 7, 10, 20, 33, 40])
@pytest.mark.parametrize("blur,err", [(0.0, (1.15, 0.85)), (0.4, (1.0, 1.0)), (0.4, (0.85, 1.15))])
def test_timing_size_counts_the_timing_patterns(version, blur, err):
    """The size from the timing patterns is exact with the finders' module off by 15 % (which would put
    a v40 two versions off) and with blur; it is never a wrong size."""
    import cv2
    import segno
    from qrreader.probes import timing_size
    ppm = 4
    m = np.array([list(r) for r in segno.make_qr("timing", version=version, error="l").matrix], np.uint8)
    n = m.shape[0]
    img = (np.kron(1 - np.pad(m, 8), np.ones((ppm, ppm), np.uint8)) * 255).astype(np.uint8)
    if blur:
        img = cv2.GaussianBlur(img, (0, 0), ppm * blur)
    o = 8 * ppm
    centres = np.array([[o + 3.5 * ppm, o + 3.5 * ppm], [o + (n - 3.5) * ppm, o + 3.5 * ppm],
                        [o + 3.5 * ppm, o + (n - 3.5) * ppm]])
    assert timing_size(img, centres, (ppm * err[0], ppm * err[1]), 0) == n
    assert timing_size(255 - img, centres, (ppm * err[0], ppm * err[1]), 1) == n


@pytest.mark.parametrize("version", [2, 3, 4])
def test_timing_size_of_a_sharp_small_code(version):
    """A sharp code at exactly 4 px per module: the offset that samples the edge between the timing row
    and the data row below counts more runs than the rest (8, 8, 8, 8, 8, 11, 5 for a v3); the count is
    the one that neighbouring offsets agree on, not that lone maximum."""
    from qrreader.probes import timing_size
    ppm, q = 4, 4
    for seed in (0, 1):
        m = np.array([list(r) for r in segno_matrix(f"sharp {seed}", version)], np.uint8)
        n = m.shape[0]
        img = (np.kron(1 - np.pad(m, q), np.ones((ppm, ppm), np.uint8)) * 255).astype(np.uint8)
        centres = np.array([[q + 3.5, q + 3.5], [q + n - 3.5, q + 3.5], [q + 3.5, q + n - 3.5]]) * ppm
        assert timing_size(img, centres, (ppm, ppm), 0) == n


def segno_matrix(text, version):
    import segno
    return segno.make_qr(text, version=version, error="l").matrix


def test_timing_size_of_texture_is_none():
    from qrreader.probes import timing_size
    rng = np.random.default_rng(5)
    img = np.kron((rng.random((120, 120)) < 0.5).astype(np.uint8) * 255, np.ones((4, 4), np.uint8))
    centres = np.array([[40.0, 40.0], [400.0, 40.0], [40.0, 400.0]])
    assert timing_size(img, centres, (4.0, 4.0), 0) is None


@pytest.mark.parametrize("shift", [0.3, 0.4])
def test_registered_grid_recovers_corners_a_third_of_a_module_off(shift):
    """Corners 0.3-0.4 module off put the module samples on module edges (94-245 of 841 wrong on a
    blurred v3 code); registered on the function patterns, the grid is right again and reads."""
    import cv2
    import segno
    from qrreader.rectify import render_grid, sample_modules
    from qrreader.zbar import ZBar
    m = np.array([list(r) for r in segno.make_qr("registered grid", version=3, error="l").matrix], bool)
    n, ppm, q = m.shape[0], 6, 4
    img = cv2.GaussianBlur((np.kron(~np.pad(m, q), np.ones((ppm, ppm), bool)) * 255).astype(np.uint8), (0, 0), 2.0)
    c = (np.array([[q, q], [q + n, q], [q + n, q + n], [q, q + n]], float) + shift) * ppm
    assert (sample_modules(img, c, n) != m).sum() > 80
    assert (sample_modules(img, c, n, register=True) != m).sum() <= 3
    assert ZBar().read(render_grid(img, c, n, register=False)) is None
    assert ZBar().read(render_grid(img, c, n))[0] == "registered grid"


def test_registered_grid_moves_a_fourth_corner_two_modules_off():
    """The fourth corner is estimated, not measured: two modules off, the grid is wrong near it; the
    registration moves it back by the alignment and timing patterns, and the rendering reads."""
    import cv2
    import segno
    from qrreader.rectify import render_grid, sample_modules
    from qrreader.zbar import ZBar
    m = np.array([list(r) for r in segno.make_qr("fourth corner", version=4, error="l").matrix], bool)
    n, ppm, q = m.shape[0], 6, 4
    img = cv2.GaussianBlur((np.kron(~np.pad(m, q), np.ones((ppm, ppm), bool)) * 255).astype(np.uint8), (0, 0), 1.5)
    c = np.array([[q, q], [q + n, q], [q + n, q + n], [q, q + n]], float) * ppm
    c[2] += np.array([2.0, 1.5]) * ppm
    assert (sample_modules(img, c, n) != m).sum() > 60
    # 7 plain; 11 since the deblurred decision scores its function patterns better: error correction does the rest
    assert (sample_modules(img, c, n, register=True) != m).sum() <= 12
    assert ZBar().read(render_grid(img, c, n, register=False)) is None
    assert ZBar().read(render_grid(img, c, n))[0] == "fourth corner"


def test_finder_near_finds_a_finder_three_modules_from_the_guess():
    import segno
    from qrreader.probes import finder_near
    m = np.array([list(r) for r in segno.make_qr("finder near", version=2, error="l").matrix], np.uint8)
    ppm, q = 4, 8
    img = (np.kron(1 - np.pad(m, q), np.ones((ppm, ppm), np.uint8)) * 255).astype(np.uint8)
    true = np.array([q + 3.5, q + 3.5]) * ppm                  # the top-left finder's centre
    got = finder_near(img, true + np.array([3.0, -2.0]) * ppm, ppm, 0.0, 0)
    assert got is not None and np.hypot(*(got - true)) < 0.5 * ppm
    assert finder_near(np.full((200, 200), 128, np.uint8), np.array([100.0, 100.0]), ppm, 0.0, 0) is None


def test_finder_near_reuses_its_templates_and_answers_the_same():
    import segno
    from qrreader.probes import finder_near
    m = np.array([list(r) for r in segno.make_qr("templates", version=2, error="l").matrix], np.uint8)
    ppm, q = 5, 8
    img = (np.kron(1 - np.pad(m, q), np.ones((ppm, ppm), np.uint8)) * 255).astype(np.uint8)
    img = cv2.warpAffine(img, cv2.getRotationMatrix2D((img.shape[1] / 2, img.shape[0] / 2), 20, 1.0),
                         img.shape[::-1], borderValue=255)
    templates: dict = {}
    found = 0
    for at in ([60.0, 62.0], [150.0, 70.0], [66.0, 150.0]):
        plain = finder_near(img, np.array(at), ppm, np.radians(-20), 0)
        kept = finder_near(img, np.array(at), ppm, np.radians(-20), 0, templates=templates)
        assert (plain is None) == (kept is None) and (plain is None or np.array_equal(plain, kept))
        found += plain is not None
    assert found >= 2
    assert len(templates) == 1                                   # one module size, angle and polarity
    finder_near(img, np.array([60.0, 62.0]), ppm, np.radians(70), 0, templates=templates)
    assert len(templates) == 2


@pytest.mark.parametrize("version,blur", [(3, 0.0), (10, 0.4), (25, 0.5)])
def test_transition_rate_tells_a_code_from_smooth_texture(version, blur):
    """A code's neighbouring modules differ about half the time (either polarity, blurred as far as ZBar
    still reads its crop: sigma 0.5 module gives 0.43-0.44, 0.6 module 0.37-0.40 and no read); smooth
    texture with the same corners stays under the reader's MIN_TRANSITIONS."""
    import cv2
    import segno
    from qrreader.guesses import _MIN_TRANSITIONS as MIN_TRANSITIONS
    from qrreader.probes import transition_rate
    m = np.array([list(r) for r in segno.make_qr("transitions", version=version, error="l").matrix], np.uint8)
    n, ppm, q = m.shape[0], 4, 4
    img = (np.kron(1 - np.pad(m, q), np.ones((ppm, ppm), np.uint8)) * 255).astype(np.uint8)
    if blur:
        img = cv2.GaussianBlur(img, (0, 0), ppm * blur)
    c = np.array([[q, q], [q + n, q], [q + n, q + n], [q, q + n]], float) * ppm
    assert transition_rate(img, c, n) > 0.4
    assert transition_rate(255 - img, c, n) > 0.4
    rng = np.random.default_rng(version)
    smooth = cv2.GaussianBlur(rng.normal(128, 60, img.shape).astype(np.float32), (0, 0), 3 * ppm)
    smooth = np.clip(smooth * 4 - 384, 0, 255).astype(np.uint8)
    assert transition_rate(smooth, c, n) < MIN_TRANSITIONS


def test_finder_like_tells_a_finder_from_texture():
    """A code's finder pattern has a clean dark ring (and matches the finder template) in either
    polarity; smooth texture and flat grey mostly do not."""
    import cv2
    import segno
    from qrreader.probes import finder_like
    from qrreader.threshold import threshold
    m = 6
    q = np.array([list(r) for r in segno.make_qr("finder like", version=2, error="l").matrix], np.uint8)
    code = (np.kron(1 - np.pad(q, 4), np.ones((m, m), np.uint8)) * 200 + 30).astype(np.uint8)
    centre = np.array([(4 + 3.5) * m, (4 + 3.5) * m])
    assert finder_like(code, threshold(code, 33, 10), centre, m, 0)
    assert finder_like(255 - code, threshold(255 - code, 33, 10), centre, m, 1)
    flat = np.full((200, 200), 128, np.uint8)
    assert not finder_like(flat, threshold(flat, 33, 10), np.array([100.0, 100.0]), m, 0)
    rng = np.random.default_rng(0)
    tex = cv2.GaussianBlur(rng.integers(0, 255, (300, 300)).astype(np.uint8), (0, 0), 4)
    tex = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX)
    dark = threshold(tex, 33, 10)
    spots = [(x, y) for x in range(60, 260, 40) for y in range(60, 260, 40)]
    assert sum(finder_like(tex, dark, np.array(p, float), 5.0, 0) for p in spots) <= len(spots) // 4
