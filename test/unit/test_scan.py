import cv2
import numpy as np
import pytest

from qrreader.backends import NumpyBackend
from qrreader.scan import scan, scan_lines
from qrreader.threshold import threshold

from conftest import DATA, compiled_and_interpreted, render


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


# --- issue 5: the vectorized NumPy scan against a plain per-line loop, and every OpenCL launch layout ---

def reference_scan_lines(dark, tol1=5, tolc=8, max_hits=64):
    """The kernel's algorithm, one line at a time in plain Python (slow; small images only)."""
    out = []
    for y, v in enumerate(np.asarray(dark)):
        runs, start = [], 0
        found = 0
        for i in range(1, len(v) + 1):
            if i < len(v) and v[i] == v[i - 1]:
                continue
            runs.append((start, i - start, int(v[start])))
            start = i
            if len(runs) >= 5:
                (s0, l0, c0), (_, l1, _), (s2, l2, _), (_, l3, _), (_, l4, _) = runs[-5:]
                t = l0 + l1 + l2 + l3 + l4
                ok = t >= 7 and abs(70 * l2 - 30 * t) <= tolc * t and all(
                    abs(70 * r - 10 * t) <= tol1 * t for r in (l0, l1, l3, l4))
                if ok and (max_hits <= 0 or found < max_hits):
                    out.append((y, 2 * s2 + l2, t, 1 - c0))
                    found += 1
    a = np.array(out, np.int64).reshape(-1, 4)
    return a


def _as_array(h):
    return np.stack([h.line, h.pos2, h.width, h.pol.astype(np.int32)], axis=1) if len(h) else np.zeros((0, 4))


def _images():
    rng = np.random.default_rng(5)
    out = []
    for shape in [(1, 1), (1, 9), (9, 1), (2, 7), (7, 3), (13, 9), (31, 17), (40, 65)]:
        for p in (0.5, 0.15):
            out.append((rng.random(shape) < p).astype(np.uint8))
    # stripes with exact 1:1:3:1:1 patterns in both directions, also touching the borders
    v = line_of([3, 3, 9, 3, 3, 5] * 4, lead=0)[0]
    out.append(np.tile(v, (11, 1)))
    out.append(np.ascontiguousarray(np.tile(v, (11, 1)).T))
    return out


@pytest.mark.parametrize("max_hits", [64, 2, 1, 0])
def test_numpy_scan_equals_the_per_line_reference(max_hits):
    for d in _images():
        for tol in ((5, 8), (8, 8), (3, 4)):
            got = _as_array(scan_lines(d, *tol, max_hits))
            ref = reference_scan_lines(d, *tol, max_hits)
            assert np.array_equal(got, ref), (d.shape, tol, max_hits)
            rows, cols = scan(d, *tol, max_hits)
            assert np.array_equal(_as_array(cols), reference_scan_lines(d.T, *tol, max_hits))


def _backends():
    from qrreader.backends import OpenCLBackend
    small = dict(rows=5, cols=3, scan_rows=7, scan_cols=4)   # many segments per line: exercises their seams
    return [OpenCLBackend(layout="cpu"), OpenCLBackend(layout="gpu"), OpenCLBackend(layout="gpu", segments=small)]


def _grey_images():
    rng = np.random.default_rng(11)
    out = [(rng.integers(0, 2, s, dtype=np.uint8) * 200 + 20).astype(np.uint8)
           for s in [(1, 1), (1, 100), (100, 1), (7, 3), (13, 9), (97, 131), (64, 64), (33, 250),
                     # widths and heights either side of the CPU scan's 64-pixel words and 16-column groups
                     (5, 63), (5, 65), (6, 127), (6, 128), (6, 129), (4, 200), (63, 17), (65, 33), (129, 48)]]
    out.append(render("layouts", scale=3, border=2))
    return out


def test_every_opencl_layout_computes_exactly_what_numpy_computes(opencl_reader):
    ref = NumpyBackend()
    bes = _backends()
    for g in _grey_images():
        for window, c, mh in ((3, 0, 64), (33, 10, 64), (9, -7, 2), (255, 10, 0), (5, 300, 64), (7, -1000, 64)):
            d2, r2, c2 = ref.threshold_scan(g, window, c, 5, 8, mh)
            for be in bes:
                d1, r1, c1 = be.threshold_scan(g, window, c, 5, 8, mh)
                key = (g.shape, window, c, mh, be.layout, be.segments["scan_rows"])
                assert np.array_equal(d1, d2), key
                assert _same(r1, r2) and _same(c1, c2), key
                assert d1.dtype == np.uint8 and r1.line.dtype == np.int32 and r1.pol.dtype == np.uint8


def test_opencl_hit_buffer_overflow_rescans_with_a_larger_buffer(opencl_reader):
    from qrreader.backends import OpenCLBackend
    g = render("overflow", scale=4, border=4)
    d2, r2, c2 = NumpyBackend().threshold_scan(g, 33, 10, 5, 8, 64)
    assert len(r2) + len(c2) > 50
    for layout in ("cpu", "gpu"):
        be = OpenCLBackend(layout=layout)
        be.hits_per_line = 0            # a one-hit buffer: the first frame overflows
        d1, r1, c1 = be.threshold_scan(g, 33, 10, 5, 8, 64)
        assert np.array_equal(d1, d2) and _same(r1, r2) and _same(c1, c2), layout
        assert be.last_timing["hits"] == len(r2) + len(c2)
        d1, r1, c1 = be.threshold_scan(g, 33, 10, 5, 8, 64)    # the grown buffer is kept
        assert _same(r1, r2) and _same(c1, c2)


def test_opencl_buffers_are_reused_and_results_owned_by_the_caller(opencl_reader):
    from qrreader.backends import OpenCLBackend
    be = OpenCLBackend(layout="cpu", profile=True)
    a = render("first", scale=4)
    b = np.ascontiguousarray(a[::-1])
    d_a, _, _ = be.threshold_scan(a, 33, 10, 5, 8, 64)
    keep = d_a.copy()
    buf = be._buffers(*a.shape).d_dark
    be.threshold_scan(b, 33, 10, 5, 8, 64)
    assert be._buffers(*a.shape).d_dark is buf      # same size: no new device buffers
    small = np.ascontiguousarray(a[::2, ::2])
    be.threshold_scan(small, 15, 10, 5, 8, 64)      # a scaled-down pass in between keeps them too
    be.threshold_scan(a, 33, 10, 5, 8, 64)
    assert be._buffers(*a.shape).d_dark is buf
    assert np.array_equal(d_a, keep)        # the earlier result was not overwritten
    t = be.last_timing
    assert {"k_rows_ms", "k_cols_ms", "k_scan_ms", "kernels_ms", "upload_ms"} <= set(t)


def test_a_stream_of_4k_frames_allocates_no_buffers_after_the_first(monkeypatch):
    """The frame, its scaled-down pass and the extra passes' boxes of two sizes: every size keeps its
    buffers (the generated 4K texture frame makes four boxes; with three sizes kept, most frames
    allocated a set anew)."""
    import qrreader
    from qrreader.backends import opencl
    from bench.synth import make_frame
    frame = make_frame(3840, 2160, 0, 0).grey
    r = qrreader.Reader(backend="opencl")
    r.decode(frame)
    sizes = set(r._backend._sets)
    assert len(sizes) >= 4, sizes
    made = []
    orig = opencl._FrameBuffers.__init__
    monkeypatch.setattr(opencl._FrameBuffers, "__init__", lambda self: made.append(1) or orig(self))
    r.decode(frame)
    r.decode(frame)
    assert made == []


# --- issue 28: the compiled CPU backend's one fused pass ---

def test_the_cpu_backend_computes_exactly_what_numpy_computes():
    from qrreader.backends import CPUBackend
    ref, be = NumpyBackend(), CPUBackend()
    for g in _grey_images():
        for window, c, mh in ((3, 0, 64), (33, 10, 64), (9, -7, 2), (255, 10, 0), (5, 300, 64), (7, -1000, 64)):
            d1, r1, c1 = be.threshold_scan(g, window, c, 5, 8, mh)
            d2, r2, c2 = ref.threshold_scan(g, window, c, 5, 8, mh)
            assert np.array_equal(d1, d2) and _same(r1, r2) and _same(c1, c2), (g.shape, window, c, mh)
            assert d1.dtype == np.uint8 and r1.line.dtype == np.int32 and r1.pol.dtype == np.uint8
    for tol in ((5, 8), (8, 8), (3, 4)):        # other tolerances, on a frame with every kind of run
        g = render("tolerances", scale=2, border=1)
        d1, r1, c1 = be.threshold_scan(g, 15, 5, *tol, 64)
        d2, r2, c2 = ref.threshold_scan(g, 15, 5, *tol, 64)
        assert _same(r1, r2) and _same(c1, c2)


def test_the_cpu_backend_on_real_photos():
    from qrreader.backends import CPUBackend
    be, ref = CPUBackend(), NumpyBackend()
    for f in sorted((DATA / "zxing").rglob("*.png"))[:6]:
        g = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        for w in (33, 91):
            d1, r1, c1 = be.threshold_scan(g, w, 10, 5, 8, 64)
            d2, r2, c2 = ref.threshold_scan(g, w, 10, 5, 8, 64)
            assert np.array_equal(d1, d2) and _same(r1, r2) and _same(c1, c2), f.name


def test_the_cpu_pass_is_the_same_interpreted(tmp_path):
    """NUMBA_DISABLE_JIT=1 runs backends/cpu.py's pass as Python: the same dark image and hits (a small frame:
    interpreted it is slow)."""
    script = (
        "import json, numpy as np\n"
        "from qrreader.backends.cpu import threshold_scan\n"
        "from qrreader import jit\n"
        "g = (np.random.default_rng(3).integers(0, 2, (37, 45)) * 200 + 20).astype(np.uint8)\n"
        "g[5:12, 4:11] = 20; g[6:11, 5:10] = 220; g[7:10, 6:9] = 20\n"
        "d, r, c = threshold_scan(g, 9, 5, 5, 8, 64)\n"
        "print(json.dumps([jit.compiled(), d.tolist(), r.tolist(), c.tolist()]))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted and compiled[1]
