"""probes.timing_points and light_runs (timing_size's compiled points and count) against the NumPy/OpenCV ones they
replaced, and compiled against interpreted."""
import cv2
import numpy as np
import pytest

from qrreader.probes import light_runs, timing_size

from conftest import compiled_and_interpreted, modules, place, render


def reference_light_runs(grey, pts, pol, k, shortest):
    """The count as timing_size made it before it was compiled: cv2.remap, cv2.blur, np.diff of the padded runs."""
    v = cv2.remap(grey, pts[..., 0], pts[..., 1], cv2.INTER_LINEAR).astype(np.float32)
    if pol:
        v = 255.0 - v
    light = (v > cv2.blur(v, (k, 1), borderType=cv2.BORDER_REPLICATE)).astype(np.int8)
    z = np.zeros((pts.shape[0], 1), np.int8)
    e = np.diff(np.concatenate([z, light, z], axis=1), axis=1)
    rs, cs = np.nonzero(e == 1)
    _, ce = np.nonzero(e == -1)
    good = (ce - cs >= shortest) & (cs > 0) & (ce < pts.shape[1])
    return np.bincount(rs[good], minlength=pts.shape[0])


def reference_timing_points(tl, d, across, offsets, trim, steps, w, h):
    """probes.timing_points as NumPy made the points before they were compiled: np.linspace, broadcasting, the
    frame test on the float64 points."""
    s = np.linspace(trim, 1.0 - trim, steps, dtype=np.float64)
    pts = tl[None, None, :] + s[None, :, None] * d[None, None, :] + offsets[:, None, None] * across[None, None, :]
    if pts.min() < 0 or pts[..., 0].max() > w - 1 or pts[..., 1].max() > h - 1:
        return np.empty((0, steps, 2), np.float32)
    return pts.astype(np.float32)


def _lines(rng, shape, n_lines, steps):
    """Random parallel lines of points inside the frame, as timing_size lays them out."""
    h, w = shape
    a = rng.uniform([0, 0], [w - 1, h - 1])
    b = rng.uniform([0, 0], [w - 1, h - 1])
    across = rng.normal(size=2)
    across /= np.hypot(*across)
    s = np.linspace(0.0, 1.0, steps)
    offs = rng.uniform(0, 6) + np.arange(n_lines) * rng.uniform(0.2, 2)
    pts = a[None, None] + s[None, :, None] * (b - a)[None, None] + offs[:, None, None] * across[None, None]
    pts[..., 0] = np.clip(pts[..., 0], 0, w - 1)
    pts[..., 1] = np.clip(pts[..., 1], 0, h - 1)
    return pts.astype(np.float32)


def test_light_runs_is_the_remap_and_blur_count():
    rng = np.random.default_rng(3)
    n = modules("timing oracle", version=7)
    code = render("timing oracle", scale=5, border=4, version=7)
    frames = [rng.integers(0, 256, (90, 120)).astype(np.uint8)]
    for seed, blur in enumerate((0.0, 1.5, 3.0)):
        c = np.array([[60, 50], [420, 70], [400, 410], [80, 390]], float) + rng.normal(0, 20, (4, 2))
        f = place(code, n, 5, 4, c, noise=6, seed=seed)
        frames.append(cv2.GaussianBlur(f, (0, 0), blur) if blur else f)
    checked = 0
    for grey in frames:
        for _ in range(60):
            pts = _lines(rng, grey.shape, int(rng.integers(1, 8)), int(rng.integers(1, 400)))
            k = int(rng.integers(1, 40)) | 1
            pol, shortest = int(rng.integers(0, 2)), float(rng.uniform(0.5, 5))
            got = light_runs(grey, pts, pol, k, shortest)
            assert got.tolist() == reference_light_runs(grey, pts, pol, k, shortest).tolist()
            checked += int(got.sum())
    assert checked > 1000          # the lines crossed runs, not only flat grey


def test_timing_size_reads_a_placed_code():
    n = modules("timing oracle", version=7)
    code = render("timing oracle", scale=5, border=4, version=7)
    c = np.array([[60, 50], [420, 70], [400, 410], [80, 390]], float)
    grey = place(code, n, 5, 4, c)
    h = cv2.getPerspectiveTransform(np.float32([[0, 0], [n, 0], [n, n], [0, n]]), np.float32(c))
    centres = cv2.perspectiveTransform(np.float32([[[3.5, 3.5], [n - 3.5, 3.5], [3.5, n - 3.5]]]), h)[0]
    m = np.hypot(*(c[1] - c[0])) / n
    assert timing_size(grey, centres, (m, m), 0) == n


def test_timing_size_is_the_numpy_one(monkeypatch):
    """Over placed codes and guesses of their centres and modules off by up to 2 px and 20 %, a quarter of them
    shifted off the frame: every call's compiled points (or none, outside) and counts are the NumPy ones; the rest
    of timing_size is the Python it was, here run as it is instead of copied."""
    from qrreader import probes
    calls = []
    compiled_points = probes.timing_points

    def points(*a):
        got, ref = compiled_points(*a), reference_timing_points(*a)
        assert np.array_equal(got, ref)
        calls.append(len(ref))
        return got

    def runs(*a):
        got = light_runs(*a)
        assert got.tolist() == reference_light_runs(*a).tolist()
        return got

    monkeypatch.setattr(probes, "timing_points", points)
    monkeypatch.setattr(probes, "light_runs", runs)
    rng = np.random.default_rng(4)
    sizes = []
    for seed, version in enumerate((2, 5, 7, 10)):
        n = modules(f"timing {version}", version=version)
        code = render(f"timing {version}", scale=4, border=4, version=version)
        side = 4.0 * n * rng.uniform(0.8, 1.6)
        c = np.array([[40, 30], [40 + side, 40], [30 + side, 30 + side], [35, 40 + side]]) + rng.normal(0, 8, (4, 2))
        grey = place(code, n, 4, 4, c, shape=(int(side) + 90, int(side) + 90), noise=4, seed=seed)
        h = cv2.getPerspectiveTransform(np.float32([[0, 0], [n, 0], [n, n], [0, n]]), np.float32(c))
        true = cv2.perspectiveTransform(np.float32([[[3.5, 3.5], [n - 3.5, 3.5], [3.5, n - 3.5]]]), h)[0]
        m = np.hypot(*(c[1] - c[0])) / n
        for _ in range(40):
            centres = true + rng.uniform(-2, 2, (3, 2))
            if _ % 4 == 0:
                centres[:, 0] -= 80.0                # the lines run off the frame's left edge
            module = (m * rng.uniform(0.8, 1.2), m * rng.uniform(0.8, 1.2))
            for pol, img in ((0, grey), (1, 255 - grey)):
                size = timing_size(img, centres, module, pol)
                if _ % 4:
                    sizes.append(size)
    assert calls.count(0) > 0 and len(calls) - calls.count(0) > 200     # lines outside the frame, and inside
    assert sizes.count(None) < len(sizes) // 2 and len(set(sizes)) > 3


def test_light_runs_compiled_and_interpreted(tmp_path):
    script = (
        "import json, numpy as np\n"
        "from qrreader import jit\n"
        "from qrreader.probes import light_runs, timing_points\n"
        "rng = np.random.default_rng(9)\n"
        "grey = np.kron(rng.integers(0, 256, (40, 50)), np.ones((4, 4))).astype(np.uint8)\n"
        "pts = np.stack([np.linspace([3 + 9 * i, 2], [190, 150 - 9 * i], 160) for i in range(5)]).astype(np.float32)\n"
        "out = [light_runs(grey, pts, pol, k, 2.0).tolist() for pol in (0, 1) for k in (3, 9, 25)]\n"
        "p = timing_points(np.array([10.5, 20.25]), np.array([150.0, 30.0]), np.array([0.6, 0.8]),"
        " np.arange(2.4, 3.61, 0.2) * 4.2, 0.07, 113, 200, 160)\n"
        "print(json.dumps([jit.compiled(), out, p.ravel().tolist()]))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted
    assert sum(map(sum, compiled[0])) > 0
