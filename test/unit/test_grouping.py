"""Stage 4 on a dense sheet: the lazily gap-tested triplets are those an eager test of every candidate keeps."""
import numpy as np
import pytest

from qrreader.finders import FinderPatterns, chord_module, find_patterns
from qrreader.grouping import (ALT_CORNER, EXHAUSTIVE, MAX_CHORD_CHECKS, MAX_COS, MAX_LEG_RATIO, Triplets,
                               _predicted_triples, find_triplets)
from qrreader.leg_gaps import GAP_MODULES, legs_cross_gap
from qrreader.scan import scan
from qrreader.threshold import threshold

from conftest import compiled_and_interpreted, render


@pytest.fixture(scope="module")
def sheet():
    """8 x 5 codes of 3 px modules side by side, 8 modules of quiet zone between them (a lots-like sheet)."""
    tiles = [render(f"sheet {i:02d}", scale=3, border=4) for i in range(40)]
    side = max(t.shape[0] for t in tiles)
    frame = np.full((5 * side + 40, 8 * side + 40), 255, np.uint8)
    for i, t in enumerate(tiles):
        y, x = 20 + (i // 8) * side, 20 + (i % 8) * side
        frame[y:y + t.shape[0], x:x + t.shape[1]] = t
    dark = threshold(frame, 33, 10)
    fp = find_patterns(*scan(dark))
    assert np.count_nonzero(fp.pol == 0) > EXHAUSTIVE          # the predicted-triples path
    return dark, fp


def test_lazy_gap_test_keeps_what_an_eager_one_keeps(sheet):
    dark, fp = sheet
    every = list(find_triplets(fp, 10 ** 6))                    # scored, sorted, no gap test
    assert len(every) > 2 * Triplets.CHUNK
    tl, tr, bl = (np.array([getattr(t, f) for t in every]) for f in ("tl", "tr", "bl"))
    eager = [t for t, bad in zip(every, legs_cross_gap(dark, fp, tl, tr, bl)) if not bad]
    for limit in (5, 100):
        lazy = find_triplets(fp, limit, dark)
        assert list(lazy) == eager[:limit]
        assert len(lazy) == len(eager[:limit])


def test_only_what_is_read_is_gap_tested(sheet):
    dark, fp = sheet
    lazy = find_triplets(fp, 100, dark)
    first = lazy[0]
    assert lazy.tested == Triplets.CHUNK and first == list(find_triplets(fp, 100, dark))[0]
    with pytest.raises(IndexError):
        find_triplets(fp, 3, dark)[3]


def test_patterns_excluded_while_reading_are_neither_tested_nor_kept(sheet):
    """The reader's set of finders inside codes read grows between chunks: the later chunks skip them."""
    dark, fp = sheet
    used = set()
    lazy = find_triplets(fp, 10 ** 6, dark, exclude=used)
    lazy[0]
    k0 = lazy.known                                             # the first chunk's, tested before the read
    eager = list(find_triplets(fp, 10 ** 6, dark))
    later = eager[k0]                                           # a triplet of a later chunk
    used |= {later.tl, later.tr}                                # a code read that covers two of its finders
    got = list(lazy)
    assert got[:k0] == eager[:k0]
    want = [t for t in eager[k0:] if not {t.tl, t.tr, t.bl} & used]
    assert got[k0:] == want and later not in got and 0 < len(want) < len(eager) - k0


def _nearest_third_by_brute_force(fp, idx):
    """_predicted_triples' definition, measured against every pattern (float32 distances, as there)."""
    p = np.stack([fp.x[idx], fp.y[idx]], axis=1)
    m = fp.module[idx]
    n = len(idx)
    p32 = p.astype(np.float32)
    out = set()
    for a in range(n):
        for b in range(n):
            d = np.hypot(*(p[b] - p[a]))
            mm = 0.5 * (m[a] + m[b])
            if a == b or not (10 * mm <= d <= 200 * mm) or max(m[a], m[b]) > 2.5 * min(m[a], m[b]):
                continue
            v = p[b] - p[a]
            for s in (1.0, -1.0):
                pred = (p[a] + s * np.array([-v[1], v[0]])).astype(np.float32)
                d2 = (pred[0] - p32[:, 0]) ** 2 + (pred[1] - p32[:, 1]) ** 2
                d2[[a, b]] = np.inf
                c = int(np.argmin(d2))                      # the first of the nearest
                if d2[c] <= (0.45 * d) ** 2:
                    out.add(tuple(sorted((a, b, c))))
    return np.array(sorted(out), np.int64).reshape(-1, 3)


def test_predicted_triples_are_the_nearest_thirds_of_all_patterns(sheet):
    _, fp = sheet
    idx = np.nonzero(fp.pol == 0)[0]
    got = _predicted_triples(fp, idx)
    want = _nearest_third_by_brute_force(fp, idx)
    assert len(want) > 100 and np.array_equal(got, want)


def test_opencl_nearest_thirds_give_the_same_triples(sheet):
    """The kernel measures every pattern, NumPy only those in the square: the same triples, and the same
    nearest pattern wherever one lies within the square (ties included: repeated points)."""
    from qrreader.backends import NumpyBackend, OpenCLBackend
    _, fp = sheet
    idx = np.nonzero(fp.pol == 0)[0]
    ocl = OpenCLBackend()
    assert np.array_equal(_predicted_triples(fp, idx, nearest=ocl.nearest_thirds), _predicted_triples(fp, idx))
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 300, (200, 2)).astype(np.float32)
    pts[100:150] = pts[:50]                                     # exact ties: the smaller index wins
    pred = np.concatenate([pts[:50], rng.uniform(-20, 320, (5000, 2)).astype(np.float32)])
    a = rng.integers(0, 200, len(pred))
    b = rng.integers(0, 200, len(pred))
    reach = rng.uniform(1, 60, len(pred))
    want_d, want_i = NumpyBackend.nearest_thirds(pts, pred, a, b, reach)
    got_d, got_i = ocl.nearest_thirds(pts, pred, a, b, reach)
    near = want_d <= reach.astype(np.float32) ** 2 * 0.999     # within reach, where NumPy is exact
    assert near.sum() > 1000
    assert np.array_equal(got_d[near], want_d[near]) and np.array_equal(got_i[near], want_i[near])
    assert np.all(got_d <= want_d)                              # elsewhere the kernel's is the true nearest


def _three(tr, bl, module=3.0):
    """FinderPatterns of a corner at the origin, TR at tr and BL at bl (px), all of one module."""
    from qrreader.finders import FinderPatterns
    pts = np.array([[0.0, 0.0], tr, bl])
    m = np.full(3, module)
    return FinderPatterns(pts[:, 0], pts[:, 1], m, m, np.zeros(3, np.uint8), np.full(3, 10))


def test_a_strongly_foreshortened_corner_still_makes_a_triplet():
    """A code tilted ~60 degrees: one leg ~1.5x the other in modules, or the legs 43 degrees off square
    (tilt/deg62 and deg50 + JPEG 40 of bench/hardcases.py measured 1.48-1.78 and |cos| up to 0.74)."""
    def corner(deg, length):
        a = np.deg2rad(deg)
        return len(find_triplets(_three((90.0, 0.0), (length * np.cos(a), length * np.sin(a)))))
    assert corner(130, 45) == 1          # leg ratio 1.53 in modules (1.4 refused it)
    assert corner(130, 40) == 0          # 1.72
    assert corner(137, 70) == 1          # |cos| 0.73 (0.7 refused it)
    assert corner(142, 70) == 0          # |cos| 0.79


def _finder_seen_diagonally(m=12.0):
    """A finder pattern (7 x 7 modules of m px) foreshortened to half along the image diagonal: the
    row and column runs see the same squashed width, the code's axes do not."""
    import cv2
    cells = np.ones((7, 7), np.uint8)
    cells[1:6, 1:6] = 0
    cells[2:5, 2:5] = 1
    big = np.zeros((21, 21), np.uint8)
    big[7:14, 7:14] = cells                              # 1 = dark, on light
    img = np.where(cv2.resize(big, (21 * 8, 21 * 8), interpolation=cv2.INTER_NEAREST) > 0, 20, 230).astype(np.uint8)
    c = 21 * 8 / 2.0
    d = np.array([1.0, 1.0]) / np.sqrt(2)
    squash = np.eye(2) - 0.5 * np.outer(d, d)            # half along the diagonal
    a = (m / 8.0) * squash
    off = np.array([200.0, 200.0]) - a @ np.array([c, c])
    out = cv2.warpAffine(img, np.hstack([a, off[:, None]]), (400, 400), flags=cv2.INTER_LINEAR, borderValue=230)
    return (out < 125).astype(np.uint8), a


def test_the_chord_measures_the_module_along_a_diagonally_foreshortened_finder():
    from qrreader.finders import chord_module
    dark, a = _finder_seen_diagonally()
    for axis in (np.array([1.0, 0.0]), np.array([0.0, 1.0])):   # the code's own axes, in the image
        d = a @ axis
        true = 8.0 * float(np.hypot(*d))                     # px per module along that axis (8 px a module drawn)
        got = chord_module(dark, 200.0, 200.0, d, 0, 9.0)
        assert got is not None and abs(got - true) <= 0.08 * true
    assert chord_module(np.zeros((400, 400), np.uint8), 200.0, 200.0, np.array([1.0, 0.0]), 0, 9.0) is None


def reference_chord_module(dark, x, y, d, pol, m):
    """finders.chord_module as NumPy computed it before it was compiled."""
    d = np.asarray(d, np.float64)
    dn = d / max(float(np.hypot(d[0], d[1])), 1e-12)
    h, w = dark.shape
    t = np.arange(0.5, 7.0 * m + 1.0, 0.5)
    ends = []
    for sgn in (1.0, -1.0):
        ix = np.rint(x + sgn * t * dn[0]).astype(np.int64)
        iy = np.rint(y + sgn * t * dn[1]).astype(np.int64)
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        k = len(t) if inside.all() else int(np.argmin(inside))
        v = (dark[iy[:k], ix[:k]] ^ pol) != 0
        flips = np.nonzero(v[1:] != v[:-1])[0] + 1
        if k == 0 or not v[0] or len(flips) < 3:
            return None
        ends.append(t[flips[:3]] - 0.25)
    (a1, b1, c1), (a2, b2, c2) = ends
    unit = (c1 + c2) / 7.0
    rings = np.array([b1 - a1, c1 - b1, b2 - a2, c2 - b2])
    if not (1.8 * unit <= a1 + a2 <= 4.2 * unit and rings.min() >= 0.4 * unit and rings.max() <= 1.8 * unit):
        return None
    return float(unit)


def test_chord_module_is_the_numpy_one():
    """Finder patterns seen diagonally, noise, centres near and past the image's edges, every direction: the
    compiled chord gives the NumPy one's module (or None) every time."""
    from qrreader.finders import chord_module
    rng = np.random.default_rng(11)
    finder, _ = _finder_seen_diagonally()
    noise = (rng.random((400, 400)) < 0.5).astype(np.uint8)
    found = 0
    for dark in (finder, noise, finder[150:260, 120:300]):
        for _ in range(400):
            x, y = rng.uniform(-5, dark.shape[1] + 5), rng.uniform(-5, dark.shape[0] + 5)
            if rng.random() < 0.5:
                x, y = 200.0 + rng.normal(0, 2), 200.0 + rng.normal(0, 2)
            d = rng.normal(size=2)
            pol, m = int(rng.integers(0, 2)), float(rng.uniform(1, 12))
            got = chord_module(dark, x, y, d, pol, m)
            assert got == reference_chord_module(dark, x, y, d, pol, m)
            found += got is not None
    assert found > 50


def test_chord_module_compiled_and_interpreted(tmp_path):
    script = (
        "import json, numpy as np\n"
        "from qrreader import jit\n"
        "from qrreader.finders import chord_module\n"
        "img = np.zeros((120, 120), np.uint8); img[30:100, 30:100] = 1; img[40:90, 40:90] = 0; img[50:80, 50:80] = 1\n"
        "out = [chord_module(img, 65.0 + e, 65.0, (np.cos(a), np.sin(a)), 0, 10.0) for a in np.linspace(0, 3, 7)"
        " for e in (0.0, 0.3)]\n"
        "print(json.dumps([jit.compiled(), out]))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted and any(v is not None for v in compiled[0])


@pytest.fixture(scope="module")
def tilted():
    """bench/hardcases.py frames of 14 px modules tilted 40 degrees at 1920x1080 (not read at dbd3196;
    zxing-cpp reads them): frame 7's triplet failed the leg ratio (run-model legs 33 and 18 modules for
    22), frame 8's corner finder was not the one opposite the longest side in pixels."""
    from bench import hardcases
    over = dict(module=14.0, blur=2.0, tilt=40)
    return [hardcases.make_frame("close", "m14t40", i, size=(1920, 1080), over=over) for i in (7, 8)]


def test_a_diagonally_foreshortened_code_makes_its_triplet(tilted, numpy_reader):
    for frame in tilted:
        got = [c.text for c in numpy_reader.decode(frame.grey)]
        assert sorted(got) == sorted(c.text for c in frame.codes)


def _long_leg(seed, band=None):
    """Binary image of the top edge of a version 33 code, 5 px modules: three finder centres 142 modules apart
    (TL, TR, BL), the rows at 3.5 and 5 modules below the TL-TR leg random data (a quarter dark), the timing
    row alternating;
    band: (first, last) modules of a light band across all three rows (a quiet zone between two codes)."""
    from qrreader.finders import FinderPatterns
    m, n = 5.0, 142
    rng = np.random.default_rng(seed)
    dark = np.zeros((1000, 1000), np.uint8)
    x0, y0 = 50.0, 50.0
    cols = np.arange(n + 8)
    data = lambda: (rng.random(n + 8) < 0.25).astype(np.uint8)      # sparse dark data: long light runs
    for row, cells in ((3, data()), (4, data()), (6, (cols + 1) % 2)):
        if band is not None:
            cells = cells.copy()
            cells[band[0]:band[1]] = 0
        for c, v in zip(cols, cells):
            y, x = int(y0 + (row - 3) * m), int(x0 + (c - 3) * m)
            dark[y:y + int(m), max(x, 0):x + int(m)] = v
    pts = np.array([[x0, y0], [x0 + n * m, y0], [x0, y0 + n * m]])
    fp = FinderPatterns(pts[:, 0], pts[:, 1], np.full(3, m), np.full(3, m), np.zeros(3, np.uint8), np.full(3, 10))
    return dark, fp


def leg_gap(dark, a, b, c, m, pol, samples, spaced=False):
    """leg_gaps' test of each leg a -> b alone (c: the third pattern): `samples` samples, or (spaced) as
    legs_cross_gap samples a leg."""
    from qrreader.leg_gaps import _leg_gap_rows
    f = np.ascontiguousarray
    return _leg_gap_rows(f(dark, np.uint8), f(a, np.float64), f(b, np.float64), f(c, np.float64), f(m, np.float64),
                         f(pol, np.uint8), int(samples), spaced)


def test_a_long_leg_is_sampled_a_module_apart_so_the_timing_row_makes_no_band():
    """high_version/image010 fitted to 1080p: a 170-module leg sampled 64 times met light modules of the
    timing row and the data rows at a few samples running, a 'band'; its triplet was never made (zxing-cpp
    read the code). Here the samples fall ~2 modules apart, all on the timing row's light modules."""
    i = np.array([0])
    sparse = 0
    for seed in range(30):
        dark, fp = _long_leg(seed)
        p = np.stack([fp.x, fp.y], axis=1)
        assert not leg_gap(dark, p[[0]], p[[1]], p[[2]], fp.module[i], fp.pol[i], 64, spaced=True)[0]
        # 64 samples, ~2 modules apart: every one on the timing row's light modules
        sparse += bool(leg_gap(dark, p[[0]], p[[1]], p[[2]], fp.module[i], fp.pol[i], 64)[0])
    assert sparse >= 20
    dark, fp = _long_leg(0, band=(80, 88))                  # 8 light modules across: a real gap
    p = np.stack([fp.x, fp.y], axis=1)
    assert leg_gap(dark, p[[0]], p[[1]], p[[2]], fp.module[i], fp.pol[i], 64, spaced=True)[0]


def _leg_gap_numpy(dark, a, b, c, m, pol, samples):
    """The NumPy leg test that leg_gaps._leg_gap_rows replaced (its arithmetic, for the comparison below)."""
    h, w = dark.shape
    flat = dark.ravel()
    n = len(a)
    k = np.arange(samples)
    frac = (k + 0.5)[None, :] / samples
    leg = b - a
    length = np.hypot(leg[:, 0], leg[:, 1])
    mods = length / np.maximum(m, 1e-6)
    t_dir = leg / np.maximum(length, 1e-6)[:, None]
    nrm = np.stack([-t_dir[:, 1], t_dir[:, 0]], axis=1)
    side = np.sign(np.einsum("ij,ij->i", c - a, nrm))[:, None]
    s0 = np.clip(4.5 / np.maximum(mods, 1e-6), 0, 0.5)
    s = s0[:, None] + (1 - 2 * s0)[:, None] * frac
    bx, by = a[:, 0:1] + s * leg[:, 0:1], a[:, 1:2] + s * leg[:, 1:2]
    empty = np.ones((n, samples), bool)
    for off in (0.0, 1.5, 3.0):
        o = side * nrm * (off * m)[:, None]
        xi = np.clip((bx + o[:, 0:1]).astype(np.int64), 0, w - 1)
        yi = np.clip((by + o[:, 1:2]).astype(np.int64), 0, h - 1)
        empty &= flat[yi * w + xi] == pol[:, None]
    last = np.maximum.accumulate(np.where(empty, -1, k[None, :]), axis=1)
    return (k[None, :] - last).max(axis=1) * (1 - 2 * s0) * mods / samples >= GAP_MODULES


def test_the_compiled_leg_test_is_the_numpy_one(sheet):
    """leg_gaps._leg_gap_rows on every candidate leg of the sheet and on random legs over it: the NumPy answers."""
    dark, fp = sheet
    rng = np.random.default_rng(5)
    h, w = dark.shape
    a = rng.uniform(-20, [w + 20, h + 20], (4000, 2))
    b = a + rng.normal(0, 150, (4000, 2))
    c = a + rng.normal(0, 150, (4000, 2))
    m = rng.uniform(0.5, 6, 4000)
    pol = rng.integers(0, 2, 4000).astype(np.uint8)
    for samples in (64, 130):
        got = leg_gap(dark, a, b, c, m, pol, samples)
        assert np.array_equal(got, _leg_gap_numpy(dark, a, b, c, m, pol, samples))
        assert 0 < got.sum() < len(got)
    tl, tr, bl, _ = (np.asarray(x) for x in zip(*[(t.tl, t.tr, t.bl, 0) for t in find_triplets(fp, 10 ** 6)]))
    p = np.stack([fp.x, fp.y], axis=1)
    mm = fp.module[np.stack([tl, tr, bl], axis=1)].mean(axis=1)
    got = leg_gap(dark, p[tl], p[tr], p[bl], mm, fp.pol[tl], 64)
    assert np.array_equal(got, _leg_gap_numpy(dark, p[tl], p[tr], p[bl], mm, fp.pol[tl].astype(np.uint8), 64))
    assert got.sum() > 100


def test_both_legs_in_one_call_are_the_two_stage_numpy_test(sheet):
    """legs_cross_gap (one compiled call) against the two-stage version it replaced: the mean module of the three
    patterns, the TL -> TR legs sampled by their length (a module apart past 64 modules), then the TL -> BL legs
    of those without a band; on the sheet's candidates, their modules taken as they are and as a third (legs of
    more than 64 modules)."""
    dark, fp = sheet
    tl, tr, bl = (np.asarray(x) for x in zip(*[(t.tl, t.tr, t.bl) for t in find_triplets(fp, 10 ** 6)]))
    rng = np.random.default_rng(4)
    for shrink in (1.0, 3.0):
        f = FinderPatterns(fp.x, fp.y, fp.module_x / shrink, fp.module_y / shrink, fp.pol, fp.strength)
        p = np.stack([f.x, f.y], axis=1)
        m = f.module[np.stack([tl, tr, bl], axis=1)].mean(axis=1)
        pol = f.pol[tl].astype(np.uint8)
        want, spaced = np.zeros(len(tl), bool), False
        for first in (True, False):
            rows = np.nonzero(~want)[0]
            a, b, c = p[tl[rows]], p[(tr if first else bl)[rows]], p[(bl if first else tr)[rows]]
            mods = np.hypot(*(b - a).T) / np.maximum(m[rows], 1e-6)
            need = np.where(mods > 64, 64 * np.ceil(mods / 64), 64).astype(np.int64)
            spaced |= bool((need > 64).any())
            for n in np.unique(need):
                sel = need == n
                want[rows[sel]] = _leg_gap_numpy(dark, a[sel], b[sel], c[sel], m[rows][sel], pol[rows][sel], int(n))
        got = legs_cross_gap(dark, f, tl, tr, bl)
        assert np.array_equal(got, want) and 0 < got.sum() < len(got)
        assert shrink == 1 or spaced
        order = rng.permutation(len(tl))[:50]
        assert np.array_equal(legs_cross_gap(dark, f, tl[order], tr[order], bl[order]), want[order])


def test_the_compiled_nearest_thirds_give_the_numpy_hits(sheet):
    """The CPU backend's nearest_thirds_compiled: the same triples as NumPy's, and the same nearest pattern and
    distance wherever one lies within the square (ties included)."""
    from qrreader.thirds import nearest_thirds, nearest_thirds_compiled
    _, fp = sheet
    idx = np.nonzero(fp.pol == 0)[0]
    assert np.array_equal(_predicted_triples(fp, idx, nearest=nearest_thirds_compiled), _predicted_triples(fp, idx))
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 300, (200, 2)).astype(np.float32)
    pts[100:150] = pts[:50]
    pred = np.concatenate([pts[:50], rng.uniform(-20, 320, (5000, 2)).astype(np.float32)])
    a, b = rng.integers(0, 200, len(pred)), rng.integers(0, 200, len(pred))
    reach = rng.uniform(1, 60, len(pred))
    want_d, want_i = nearest_thirds(pts, pred, a, b, reach)
    got_d, got_i = nearest_thirds_compiled(pts, pred, a, b, reach)
    near = want_d <= reach.astype(np.float32) ** 2 * 0.999
    assert near.sum() > 1000
    assert np.array_equal(got_d[near], want_d[near]) and np.array_equal(got_i[near], want_i[near])
    assert np.all(got_d[~near] > reach[~near].astype(np.float32) ** 2 * 0.99)


def test_the_compiled_grouping_is_the_same_interpreted(tmp_path):
    """NUMBA_DISABLE_JIT=1: _leg_gap_rows, _nearest_rows and _score_rows run as Python and give the same answers."""
    script = (
        "import json, numpy as np\n"
        "from qrreader import grouping, jit, leg_gaps, thirds\n"
        "rng = np.random.default_rng(2)\n"
        "dark = (rng.random((200, 300)) < 0.5).astype(np.uint8)\n"
        "a = rng.uniform(0, 300, (300, 2)); b = a + rng.normal(0, 80, (300, 2)); c = a + rng.normal(0, 80, (300, 2))\n"
        "m = rng.uniform(0.5, 4, 300); pol = rng.integers(0, 2, 300).astype(np.uint8)\n"
        "gap = leg_gaps._leg_gap_rows(dark, a, b, c, m, pol, 64, False).tolist()\n"
        "pts = rng.uniform(0, 300, (120, 2)).astype(np.float32)\n"
        "pred = rng.uniform(0, 300, (400, 2)).astype(np.float32)\n"
        "d, i = thirds.nearest_thirds_compiled(pts, pred, rng.integers(0, 120, 400), rng.integers(0, 120, 400),"
        " rng.uniform(1, 40, 400))\n"
        "from qrreader.finders import FinderPatterns\n"
        "fp = FinderPatterns(rng.uniform(0, 300, 30), rng.uniform(0, 200, 30), rng.uniform(1, 3, 30),"
        " rng.uniform(1, 3, 30), np.zeros(30, np.uint8), np.ones(30))\n"
        "sc = [a.tolist() for a in grouping._score(fp, grouping._all_triples(30), dark)]\n"
        "print(json.dumps([jit.compiled(), gap, [float(x) for x in d], i.tolist(), sc]))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted and len(compiled[-1][0]) > 0


def score_numpy(fp, tri, dark=None, calls=None):
    """grouping._score as NumPy had it (the oracle); calls: a list that each chord measured is appended to."""
    p = np.stack([fp.x, fp.y], axis=1)[tri]                     # (T, 3, 2)
    mod = fp.module[tri]                                         # (T, 3)
    # side opposite vertex v: between the other two
    opp = np.stack([np.linalg.norm(p[:, 1] - p[:, 2], axis=1),
                    np.linalg.norm(p[:, 0] - p[:, 2], axis=1),
                    np.linalg.norm(p[:, 0] - p[:, 1], axis=1)], axis=1)
    corner = np.argmax(opp, axis=1)
    # strong perspective can make a leg longer in pixels than the hypotenuse: where the two longest sides
    # are close, the corner opposite the second is tried as well (test_grouping.py, a 40-degree tilt)
    second = np.argsort(opp, axis=1, kind="stable")[:, 1]
    alt = np.nonzero(np.take_along_axis(opp, second[:, None], 1)[:, 0] >= ALT_CORNER * opp.max(axis=1))[0]
    if len(alt):
        keep = np.r_[np.arange(len(tri)), alt]
        tri, p, mod, corner = tri[keep], p[keep], mod[keep], np.r_[corner, second[alt]]
    t = np.arange(len(tri))
    a = p[t, corner]
    b = p[t, (corner + 1) % 3]
    c = p[t, (corner + 2) % 3]
    u, v = b - a, c - a
    lu, lv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
    cosang = np.einsum("ij,ij->i", u, v) / np.maximum(lu * lv, 1e-9)
    mmin, mmax = mod.min(axis=1), mod.max(axis=1)
    ia, ib, ic = tri[t, corner], tri[t, (corner + 1) % 3], tri[t, (corner + 2) % 3]
    # both legs span size - 7 modules: count them with the module size along each leg (perspective
    # foreshortens one leg in pixels, not in modules)
    nu = lu / np.maximum(0.5 * (fp.module_along(ia, u) + fp.module_along(ib, u)), 1e-9)
    nv = lv / np.maximum(0.5 * (fp.module_along(ia, v) + fp.module_along(ic, v)), 1e-9)
    ratio = np.maximum(lu, lv) / np.maximum(np.minimum(lu, lv), 1e-9)
    rest = (mmax <= 2.5 * mmin) & (ratio <= 3.0) & (np.abs(cosang) <= MAX_COS)
    if dark is not None:
        nratio = np.maximum(nu, nv) / np.maximum(np.minimum(nu, nv), 1e-9)
        near = np.nonzero(rest & (nratio > MAX_LEG_RATIO) & (nratio <= 2.2))[0]
        chords = {}      # (pattern, pattern it points to): a leg shared by several candidates is measured once

        def chord(i, j, d):
            if (i, j) not in chords:
                if calls is not None:
                    calls.append((i, j))
                chords[i, j] = chord_module(dark, fp.x[i], fp.y[i], d, int(fp.pol[i]), fp.module[i])
            return chords[i, j]

        for k in near[np.argsort(nratio[near], kind="stable")][:MAX_CHORD_CHECKS]:
            ms = [chord(ia[k], ib[k], u[k]), chord(ib[k], ia[k], u[k]), chord(ia[k], ic[k], v[k]),
                  chord(ic[k], ia[k], v[k])]
            if None not in ms:
                nu[k], nv[k] = lu[k] / (0.5 * (ms[0] + ms[1])), lv[k] / (0.5 * (ms[2] + ms[3]))
    legs = 0.5 * (nu + nv)
    nratio = np.maximum(nu, nv) / np.maximum(np.minimum(nu, nv), 1e-9)
    ok = rest & (nratio <= MAX_LEG_RATIO) & (legs >= 10) & (legs <= 200)
    score = (np.abs(cosang) + (nratio - 1.0) + 0.25 * (ratio - 1.0)
             + 0.5 * (mmax / np.maximum(mmin, 1e-9) - 1.0))
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    ok = np.nonzero(ok)[0]
    tl = tri[ok, corner[ok]]
    o1 = tri[ok, (corner[ok] + 1) % 3]
    o2 = tri[ok, (corner[ok] + 2) % 3]
    pos = cross[ok] > 0
    return tl, np.where(pos, o1, o2), np.where(pos, o2, o1), score[ok]


def _corners_of_codes(rng, n_codes):
    """Finder patterns of n_codes codes under random rotation, scale, perspective-like skew and noise, and a
    few strays: triples that pass, fail and nearly fail each test."""
    xs, ys, ms = [], [], []
    for _ in range(n_codes):
        c, m = rng.uniform(100, 900, 2), rng.uniform(1.5, 8)
        size = rng.integers(14, 120)
        a = rng.uniform(0, 2 * np.pi)
        u = np.array([np.cos(a), np.sin(a)]) * size * m * rng.uniform(0.6, 1.4)
        v = np.array([-np.sin(a), np.cos(a)]) * size * m * rng.uniform(0.6, 1.4) + rng.normal(0, 0.2, 2) * size * m
        for p in (c, c + u, c + v):
            xs.append(p[0]); ys.append(p[1]); ms.append(m * rng.uniform(0.7, 1.4))
    for _ in range(3):
        p = rng.uniform(0, 1000, 2)
        xs.append(p[0]); ys.append(p[1]); ms.append(rng.uniform(1, 9))
    mx = np.array(ms) * rng.uniform(0.8, 1.25, len(ms))
    return FinderPatterns(np.array(xs), np.array(ys), mx, np.array(ms), rng.integers(0, 2, len(ms)).astype(np.uint8) * 0,
                          np.ones(len(ms)))


def _same_scores(got, want):
    for g, w in zip(got, want):
        assert g.dtype == w.dtype and np.array_equal(g, w)


def test_the_compiled_scores_are_the_numpy_ones(sheet, tilted):
    """Random codes' patterns (every triple of up to 27), the dense sheet's predicted triples with its binary image,
    and the 40-degree tilts' frames, whose triplets need the chords: the same triplets, scores and order."""
    from qrreader.grouping import _all_triples, _score
    rng = np.random.default_rng(12)
    kept = 0
    for k in range(60):
        fp = _corners_of_codes(rng, 1 + k % 8)
        tri = _all_triples(len(fp))
        got = _score(fp, tri)
        _same_scores(got, score_numpy(fp, tri))
        kept += len(got[0])
    assert kept > 100
    dark, fp = sheet
    idx = np.nonzero(fp.pol == 0)[0]
    tri = idx[_predicted_triples(fp, idx)]
    got = _score(fp, tri, dark)
    _same_scores(got, score_numpy(fp, tri, dark))
    assert len(got[0]) > 40
    chords = []
    for frame in tilted:
        dark = threshold(frame.grey, 91, 10)
        fp = find_patterns(*scan(dark))
        for pol in (0, 1):
            idx = np.nonzero(fp.pol == pol)[0][:EXHAUSTIVE]
            tri = idx[_all_triples(len(idx))]
            _same_scores(_score(fp, tri, dark), score_numpy(fp, tri, dark, chords))
    assert chords                               # the chord checks ran
