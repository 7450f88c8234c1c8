"""The public API end to end on generated frames: types, errors, payloads, polarity, mirroring, several codes."""
import cv2
import numpy as np
import pytest

import qrreader

from conftest import modules, place, render


def test_decode_returns_text_bytes_and_corners_in_code_order(numpy_reader):
    img = render("hello qrreader", scale=6, border=4)
    n = modules("hello qrreader")
    (c,) = numpy_reader.decode(img)
    assert c.text == "hello qrreader" and c.data == b"hello qrreader"
    lo, hi = 4 * 6, (4 + n) * 6
    want = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], float)
    assert c.corners.shape == (4, 2) and c.corners.dtype == np.float64
    assert np.abs(c.corners - want).max() <= 2.0
    assert not c.inverted and not c.mirrored
    assert c.version == (n - 17) // 4
    assert np.abs(c.center - want.mean(axis=0)).max() <= 2.0


@pytest.mark.parametrize("k", [0, 1, 2, 3])
@pytest.mark.parametrize("mirror", [False, True])
def test_corner_order_follows_the_code_under_rotation_and_mirroring(numpy_reader, k, mirror):
    img = render("orientation", scale=6, border=4)
    n = modules("orientation")
    lo, hi = 4 * 6, (4 + n) * 6
    truth = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], float)
    side = img.shape[0] - 1
    pts = truth.copy()
    out = img
    for _ in range(k):                     # np.rot90: (x, y) -> (y, side - x)
        out = np.rot90(out)
        pts = np.stack([pts[:, 1], side - pts[:, 0]], axis=1)
    if mirror:
        out = out[:, ::-1]
        pts = np.stack([side - pts[:, 0], pts[:, 1]], axis=1)
    (c,) = numpy_reader.decode(np.ascontiguousarray(out))
    assert c.mirrored == mirror
    assert np.abs(c.corners - pts).max() <= 2.5, (c.corners, pts)


def test_inverted_code(numpy_reader):
    img = 255 - render("light on dark", scale=5, border=4)
    (c,) = numpy_reader.decode(img)
    assert c.text == "light on dark" and c.inverted


def test_several_codes_in_one_frame_and_bgr_bgra_input(numpy_reader):
    frame = np.full((480, 900), 235, np.uint8)
    texts = [f"code number {i}" for i in range(4)]
    for i, t in enumerate(texts):
        c = render(t, scale=4, border=2)
        y, x = 40 + (i // 2) * 220, 40 + (i % 2) * 430
        frame[y:y + c.shape[0], x:x + c.shape[1]] = c
    for img in (frame, cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR), cv2.cvtColor(frame, cv2.COLOR_GRAY2BGRA),
                frame[:, :, None]):
        assert sorted(c.text for c in numpy_reader.decode(img)) == texts


def test_binary_and_invalid_utf8_payload_kept_exactly(numpy_reader):
    payload = bytes(range(256))[::7] + b"\xff\xfe\x00\x80"
    img = render(payload, scale=4, border=4)
    (c,) = numpy_reader.decode(img)
    assert c.data == payload
    assert isinstance(c.text, str) and c.text        # text never raises


def test_utf8_payload(numpy_reader):
    s = "Příliš žluťoučký kůň — 日本語 ✓"
    (c,) = numpy_reader.decode(render(s, scale=4, border=4))
    assert c.text == s and c.data == s.encode("utf-8")


def test_perspective_and_noise(numpy_reader):
    n = modules("perspective and noise")
    code = render("perspective and noise", scale=8, border=4)
    corners = [[150, 80], [430, 140], [420, 330], [140, 400]]
    frame = place(code, n, 8, 4, corners, noise=8)
    (c,) = numpy_reader.decode(frame)
    assert c.text == "perspective and noise"
    assert np.abs(c.corners - np.array(corners)).max() <= 4


@pytest.mark.parametrize("frame", [
    np.zeros((480, 640), np.uint8),
    np.full((480, 640), 255, np.uint8),
    np.random.default_rng(0).integers(0, 256, (480, 640), dtype=np.uint8),
    (np.indices((480, 640)).sum(axis=0) // 8 % 2 * 255).astype(np.uint8),    # checkerboard
    np.zeros((1, 1), np.uint8),
    np.zeros((1, 500), np.uint8),
])
def test_frames_without_codes_give_nothing(numpy_reader, frame):
    assert numpy_reader.decode(frame) == []


@pytest.mark.parametrize("bad", [
    np.zeros((10, 10), np.float32),
    np.zeros((10, 10), np.uint16),
    np.zeros((10, 10, 2), np.uint8),
    np.zeros((10,), np.uint8),
    np.zeros((0, 10), np.uint8),
    [[0, 1], [1, 0]],
    "image.png",
])
def test_bad_input_raises_a_typed_error(numpy_reader, bad):
    with pytest.raises(qrreader.ImageFormatError) as e:
        numpy_reader.decode(bad)
    message = str(e.value)
    assert isinstance(e.value, ValueError) and ("expected" in message or "empty" in message)


def test_bad_parameters():
    with pytest.raises(ValueError):
        qrreader.Reader(backend="cuda")
    with pytest.raises(ValueError):
        qrreader.Reader(backend="numpy", window=32)


def test_module_level_decode_and_backends_agree(opencl_reader, numpy_reader):
    img = render("module level", scale=5)
    assert [c.text for c in qrreader.decode(img)] == ["module level"]
    assert opencl_reader.backend_name == "opencl" and numpy_reader.backend_name == "numpy"
    a, b = opencl_reader.decode(img), numpy_reader.decode(img)
    assert [(c.text, c.corners.tolist()) for c in a] == [(c.text, c.corners.tolist()) for c in b]


def test_non_contiguous_input(numpy_reader):
    img = render("strided view", scale=5, border=4)
    big = np.full((img.shape[0] * 2, img.shape[1] * 2), 255, np.uint8)
    big[::2, ::2] = img
    big[1::2, :] = big[::2, :]
    big[:, 1::2] = big[:, ::2]
    view = big[::2, ::2]                    # a strided view, not contiguous
    assert not view.flags["C_CONTIGUOUS"]
    assert [c.text for c in numpy_reader.decode(view)] == ["strided view"]


def test_payload_text_rules():
    from qrreader.zbar import payload_text
    assert payload_text("測試 ok".encode("utf-8"), "garbled") == "測試 ok"              # UTF-8 first
    assert payload_text("ﾃﾞｻﾞｲﾝQR".encode("cp932"), "蹬靼翌QR") == "ﾃﾞｻﾞｲﾝQR"            # half-width katakana
    assert payload_text("日本語のテキスト".encode("shift_jis"), "x") == "日本語のテキスト"
    assert payload_text(b"caf\xe9", "café") == "café"                                    # Latin-1: ZBar's text
    assert payload_text(b"\xff\xfe\x80", "\ufffd") == "\ufffd"                            # never raises


def test_shift_jis_payload_read_from_an_image(numpy_reader):
    s = "日本語のテキスト QR"
    img = render(s.encode("shift_jis"), scale=4, border=4)
    (c,) = numpy_reader.decode(img)
    assert c.data == s.encode("shift_jis") and c.text == s


@pytest.mark.parametrize("lost", ["tl", "tr", "bl"])
@pytest.mark.parametrize("angle", [0, 30])
def test_a_code_with_one_finder_lost_is_read(numpy_reader, lost, angle):
    """Glare or a stain over one finder: the two others and the timing patterns between them place the
    third, and the grid rendering draws it."""
    import cv2
    import segno
    m = np.array([list(r) for r in segno.make_qr("one finder lost", version=3, error="h").matrix], np.uint8)
    n, ppm, q = m.shape[0], 5, 8
    img = (np.kron(1 - np.pad(m, q), np.ones((ppm, ppm), np.uint8)) * 255).astype(np.uint8)
    y0, x0 = {"tl": (q, q), "tr": (q, q + n - 7), "bl": (q + n - 7, q)}[lost]
    img[y0 * ppm:(y0 + 7) * ppm, x0 * ppm:(x0 + 7) * ppm] = 205          # washed out
    img = np.pad(img, 60, constant_values=255)
    if angle:
        rot = cv2.getRotationMatrix2D((img.shape[1] / 2, img.shape[0] / 2), angle, 1.0)
        img = cv2.warpAffine(img, rot, img.shape[::-1], flags=cv2.INTER_LINEAR, borderValue=255)
    assert [c.text for c in numpy_reader.decode(img)] == ["one finder lost"]
    # the hypotheses are bounded by lost_finder_hypotheses: none, no code
    assert qrreader.Reader(backend="numpy", lost_finder_hypotheses=0).decode(img) == []


@pytest.mark.parametrize("seed,n", [(1, 1), (101, 1), (201, 1), (205, 5)])
def test_generated_robot_frames_read_in_one_pass(numpy_reader, seed, n):
    """bench/synth.py's 1080p robot frames: every code read in the first pass, and the clutter's
    finder-like runs that are left over (no clean ring, no template match) cost no extra pass; every code
    is read from its grid and the texture triplets of the 5-code frame (neighbouring modules too alike) are
    not crops for ZBar: no ZBar call."""
    from bench.synth import make_frame
    f = make_frame(1920, 1080, n, seed, require_zxing=False)
    got = numpy_reader.decode(f.grey)
    assert sorted(c.text for c in got) == sorted(f.texts)
    assert len(numpy_reader.last_stats.passes) == 1
    assert numpy_reader.last_stats.zbar_calls == 0


def test_zbar_reads_a_crop_the_same_every_time():
    """ZBar's QR decoder draws random numbers from its scanner: with one scanner kept across crops this
    borderline crop (blurred, noisy, skewed v2-v7) read in about 13 of 20 tries; every read must now
    give the same answer, whatever was read before."""
    import segno
    from qrreader.zbar import ZBar
    rng = np.random.default_rng(147)
    v = int(rng.integers(1, 8))
    m = np.array([list(r) for r in segno.make_qr("det147", version=v, error="l").matrix], np.uint8)
    img = (np.kron(1 - np.pad(m, 4), np.ones((4, 4), np.uint8)) * 255).astype(np.float32)
    n = img.shape[0]
    src = np.float32([[0, 0], [n, 0], [n, n], [0, n]])
    h = cv2.getPerspectiveTransform(src, (src + rng.uniform(-0.08, 0.08, (4, 2)) * n).astype(np.float32))
    img = cv2.GaussianBlur(cv2.warpPerspective(img, h, (n, n), borderValue=255), (0, 0), float(rng.uniform(1.0, 2.6)))
    crop = np.clip(img + rng.normal(0, float(rng.uniform(10, 40)), img.shape), 0, 255).astype(np.uint8)
    z = ZBar()
    first = z.read(crop)
    for _ in range(20):
        again = z.read(crop)
        assert (again is None) == (first is None)
        if first is not None:
            assert again[1] == first[1] and np.allclose(again[2], first[2])


def test_extra_pass_regions_are_disjoint_boxes_around_far_apart_left_overs():
    from qrreader.passes import ROI_MAX_FRACTION, regions as _roi
    h, w = 2160, 3840
    # (x, y, module, finder-like): four lone patterns in the corners, 30 modules of 8 px around each
    spots = [(300.0, 300.0, 8.0, False), (3500.0, 300.0, 8.0, False), (300.0, 1900.0, 8.0, False),
             (3500.0, 1900.0, 8.0, False)]
    boxes = _roi(spots, h, w, 30)
    assert boxes is not None and len(boxes) == 4          # one each (a box around all four: the whole frame)
    for (x, y, m, _), (x0, y0, x1, y1) in zip(spots, sorted(boxes, key=lambda b: (b[1], b[0]))):
        assert x0 <= x - 30 * m and x + 30 * m <= x1 and y0 <= y - 30 * m and y + 30 * m <= y1
        assert {x1 - x0, y1 - y0} <= {128, 256, 512, 1024, 2048}
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]
    assert sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in boxes) <= ROI_MAX_FRACTION * h * w
    # two patterns close together: one box around both
    assert len(_roi([(1000.0, 1000.0, 8.0, True), (1300.0, 1100.0, 8.0, True)], h, w, 30)) == 1
    # patterns everywhere: the whole frame
    grid = [(float(x), float(y), 8.0, False) for x in range(200, 3840, 600) for y in range(200, 2160, 500)]
    assert _roi(grid, h, w, 30) is None


def test_small_frame_that_read_a_code_tries_a_window_fitted_to_its_module(numpy_reader):
    code = render("fitted window", scale=3, border=4)          # 3 px modules: a 6 * 3 = 19 px window
    frame = np.full((300, 400), 255, np.uint8)
    frame[20:20 + code.shape[0], 30:30 + code.shape[1]] = code
    assert [c.text for c in numpy_reader.decode(frame)] == ["fitted window"]
    passes = numpy_reader.last_stats.passes
    assert (passes[0].reason, passes[0].scale, passes[0].window) == ("first", 1, 33)   # the automatic window
    assert ("window fitted to codes read", 1, 19) in [(p.reason, p.scale, p.window) for p in passes[1:]]


@pytest.mark.parametrize("outer_scale,inner_scale", [(8, 2), (10, 3)])
def test_a_code_inside_a_code_is_read_too(numpy_reader, outer_scale, inner_scale):
    # a "double QR" (zxing's qrcode-2/16.png): the inner code's finders lie inside the outer code read first,
    # at under half its module, so they stay left over for their own triplet (frame.covered)
    outer = render("OUTER CODE http://example.com/outer", scale=outer_scale, border=4, error="h", version=5)
    inner = render("inner", scale=inner_scale, border=1, version=1)
    img = outer.copy()
    y0, x0 = (outer.shape[0] - inner.shape[0]) // 2, (outer.shape[1] - inner.shape[1]) // 2
    img[y0:y0 + inner.shape[0], x0:x0 + inner.shape[1]] = inner
    assert sorted(c.text for c in numpy_reader.decode(img)) == ["OUTER CODE http://example.com/outer", "inner"]


def test_enlarged_boxes_match_the_whole_frame_enlarged_within_them():
    from qrreader.image import enlarged_boxes
    grey = np.random.default_rng(3).integers(0, 256, (300, 400), dtype=np.uint8)
    whole = cv2.resize(grey, (800, 600), interpolation=cv2.INTER_CUBIC)
    boxes = ((0, 0, 256, 256), (400, 200, 656, 456))
    out = enlarged_boxes(grey, 0.5, boxes)
    assert out.shape == whole.shape and out[300:, :300].min() == 255          # light outside the boxes
    for x0, y0, x1, y1 in boxes:   # the same pixels away from a box's edge (cubic needs 2 px of context)
        assert np.array_equal(out[y0 + 4:y1 - 4, x0 + 4:x1 - 4], whole[y0 + 4:y1 - 4, x0 + 4:x1 - 4])


def test_grids_are_read_by_the_grid_decoder_and_decoder_zbar_keeps_the_thesis_route():
    import segno
    """The default decoder reads the sampled grid (no ZBar call) and says what it read; decoder="zbar" gives the
    rectified crop to ZBar first, as the thesis did, and reads the same text and bytes."""
    img = render("thesis route", scale=6, error="q")
    grid = qrreader.Reader(backend="numpy")
    zbar = qrreader.Reader(backend="numpy", decoder="zbar")
    a, b = grid.decode(img), zbar.decode(img)
    assert [(c.text, c.data) for c in a] == [(c.text, c.data) for c in b] == [("thesis route", b"thesis route")]
    assert grid.last_stats.zbar_calls == 0 and zbar.last_stats.zbar_calls >= 1
    q = segno.make_qr("thesis route", error="q")          # as conftest.render made it (segno boosts the level)
    assert (a[0].level, a[0].errors, a[0].version, a[0].mask) == (q.error, 0, q.version, q.mask)
    assert (b[0].level, b[0].mask, b[0].errors) == ("", -1, -1)           # ZBar does not say
    with pytest.raises(ValueError, match="decoder must be one of"):
        qrreader.Reader(decoder="quirc")


def test_structured_append_parts_are_read_with_their_place():
    import cv2
    import segno
    seq = segno.make_sequence("part of a longer message, " * 6, symbol_count=3)
    tiles = []
    for q in seq:
        tile = np.kron(np.pad(~np.array(q.matrix, bool), 4, constant_values=True).astype(np.uint8) * 255,
                       np.ones((4, 4), np.uint8))
        tiles.append(cv2.resize(tile, (260, 260), interpolation=cv2.INTER_NEAREST))
    codes = qrreader.Reader(backend="numpy").decode(np.hstack(tiles))
    parts = sorted((c.structured_append.index, c.structured_append.total, c.text) for c in codes)
    assert [p[:2] for p in parts] == [(0, 3), (1, 3), (2, 3)]
    assert "".join(p[2] for p in parts) == "part of a longer message, " * 6
