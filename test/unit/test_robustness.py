"""Issue 6, the library: never crash, never lie.

Every input layout the reader accepts reads the same as its contiguous copy; every other input raises
ImageFormatError; payloads come back exactly (and are never evaluated or used as paths); frames without a
code give no code; an OpenCL failure in the middle of a run falls back to NumPy with one warning and the
frames go on being read (the policy: qrreader.backends; no-platform and build-failure fallbacks:
test_backends.py).
"""
from __future__ import annotations

import ast
import io
import json
import logging
from pathlib import Path

import cv2
import numpy as np
import pytest
import segno

import qrreader
from qrreader.backends import NumpyBackend

ROOT = Path(__file__).resolve().parents[2]


def render_qr(qr, scale=4, border=4) -> np.ndarray:
    buf = io.BytesIO()
    qr.save(buf, kind="png", scale=scale, border=border)
    return cv2.imdecode(np.frombuffer(buf.getvalue(), np.uint8), cv2.IMREAD_GRAYSCALE)


def in_frame(code: np.ndarray, shape=(480, 640), at=(40, 60), background=255) -> np.ndarray:
    frame = np.full(shape, background, np.uint8)
    y, x = at
    frame[y:y + code.shape[0], x:x + code.shape[1]] = code
    return frame


TEXT = "robust layouts 0123"
GREY = render_qr(segno.make_qr(TEXT, error="m"))


@pytest.fixture(params=["numpy", "opencl"])
def reader(request, numpy_reader, opencl_reader):
    return numpy_reader if request.param == "numpy" else opencl_reader


def summary(codes):
    return [(c.text, c.data, np.round(c.corners, 6).tolist(), c.inverted, c.mirrored) for c in codes]


# ------------------------------------------------------------------ accepted layouts

def _layouts(tmp_path):
    g = GREY
    h, w = g.shape
    big = in_frame(g, (h + 100, w + 120), (37, 51))
    wide = np.zeros((h, w, 5), np.uint8)
    wide[..., :3] = g[..., None]
    ro = np.frombuffer(g.tobytes(), np.uint8).reshape(h, w)
    assert not ro.flags.writeable
    mm = np.memmap(tmp_path / "frame.u8", np.uint8, "w+", shape=(h, w))
    mm[:] = g
    bgr = cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)
    return {   # name: (array, mirrored)
        "HxW": (g, False),
        "HxWx1": (g[:, :, None], False),
        "HxWx3 BGR": (bgr, False),
        "HxWx4 BGRA": (cv2.cvtColor(g, cv2.COLOR_GRAY2BGRA), False),
        "ROI view of a larger frame": (big[37:37 + h, 51:51 + w], False),
        "every second pixel": (np.kron(g, np.ones((2, 2), np.uint8))[::2, ::2], False),
        "negative strides (180 deg)": (g[::-1, ::-1], False),
        "mirrored view": (g[:, ::-1], True),
        "transposed view": (g.T, True),
        "Fortran order": (np.asfortranarray(g), False),
        "Fortran BGR": (np.asfortranarray(bgr), False),
        "read-only buffer": (ro, False),
        "memmap": (mm, False),
        "channel view of HxWx5": (wide[..., :3], False),
        "reversed channels (RGB view)": (bgr[..., ::-1], False),
        "zero-stride broadcast BGR": (np.broadcast_to(g[..., None], (h, w, 3)), False),
        "big-endian uint8 dtype": (g.astype(">u1"), False),
    }


LAYOUT_NAMES = [
    "HxW", "HxWx1", "HxWx3 BGR", "HxWx4 BGRA", "ROI view of a larger frame", "every second pixel",
    "negative strides (180 deg)", "mirrored view", "transposed view", "Fortran order", "Fortran BGR",
    "read-only buffer", "memmap", "channel view of HxWx5", "reversed channels (RGB view)",
    "zero-stride broadcast BGR", "big-endian uint8 dtype"]


@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_every_layout_reads_like_its_contiguous_copy(reader, name, tmp_path):
    image, mirrored = _layouts(tmp_path)[name]
    before = np.array(image, copy=True)
    codes = reader.decode(image)
    assert [c.text for c in codes] == [TEXT] and codes[0].data == TEXT.encode()
    assert codes[0].mirrored == mirrored
    assert summary(codes) == summary(reader.decode(np.ascontiguousarray(image)))
    assert np.array_equal(image, before), "the reader modified its input"


# ------------------------------------------------------------------ rejected inputs

REJECTED = {
    "None": None,
    "list of lists": [[0] * 8] * 8,
    "bytes": b"\x00" * 64,
    "0-d array": np.array(7, np.uint8),
    "1-d array": np.zeros(64, np.uint8),
    "HxWx2": np.zeros((8, 8, 2), np.uint8),
    "HxWx5": np.zeros((8, 8, 5), np.uint8),
    "4-d batch": np.zeros((2, 8, 8, 3), np.uint8),
    "uint16": np.zeros((8, 8), np.uint16),
    "int8": np.zeros((8, 8), np.int8),
    "int32": np.zeros((8, 8), np.int32),
    "float32": np.zeros((8, 8), np.float32),
    "float64 NaN": np.full((8, 8), np.nan),
    "bool": np.zeros((8, 8), bool),
    "object": np.empty((8, 8), object),
    "complex": np.zeros((8, 8), np.complex64),
    "0x0": np.zeros((0, 0), np.uint8),
    "0x5": np.zeros((0, 5), np.uint8),
    "5x0": np.zeros((5, 0), np.uint8),
    "5x0x3": np.zeros((5, 0, 3), np.uint8),
    "0x5x4": np.zeros((0, 5, 4), np.uint8),
    "0x5x1": np.zeros((0, 5, 1), np.uint8),
}


@pytest.mark.parametrize("name", list(REJECTED))
def test_bad_input_raises_image_format_error(numpy_reader, name):
    with pytest.raises(qrreader.ImageFormatError) as info:
        numpy_reader.decode(REJECTED[name])
    assert isinstance(info.value, ValueError)
    assert "expected" in str(info.value) or "empty" in str(info.value)


# ------------------------------------------------------------------ sizes

SIZES = [(1, 1), (1, 2), (2, 1), (2, 2), (3, 3), (7, 7), (15, 15), (1, 640), (480, 1), (3, 5000), (5000, 3)]


@pytest.mark.parametrize("shape", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_tiny_and_thin_frames_give_no_code(reader, shape):
    rng = np.random.default_rng(shape[0] * 7 + shape[1])
    for img in (np.zeros(shape, np.uint8), np.full(shape, 255, np.uint8),
                rng.integers(0, 256, shape, dtype=np.uint8), rng.integers(0, 256, shape + (3,), dtype=np.uint8)):
        assert reader.decode(img) == []


def test_8k_frame(reader):
    """7680x4320 (8K UHD): the code is read, with pixel coordinates of the full frame."""
    qr = segno.make_qr("eight k frame", error="m")
    code = render_qr(qr, scale=8)
    frame = in_frame(code, (4320, 7680), (3000, 5000), background=230)
    codes = reader.decode(frame)
    assert [c.text for c in codes] == ["eight k frame"]
    n = qr.symbol_size(border=0)[0] * 8
    x0, y0 = 5000 + 4 * 8, 3000 + 4 * 8
    truth = np.array([[x0, y0], [x0 + n, y0], [x0 + n, y0 + n], [x0, y0 + n]], float)
    assert np.abs(codes[0].corners - truth).max() < 4


# ------------------------------------------------------------------ payloads

RNG = np.random.default_rng(2953)
V40_BYTES = RNG.integers(0, 256, 2953, dtype=np.uint8).tobytes()
HOSTILE = [
    "../../../../tmp/qrreader-pwned-path",
    "__import__('pathlib').Path('qrreader-pwned-eval').touch()",
    "$(touch qrreader-pwned-shell); `touch qrreader-pwned-tick`",
    "%s%s%n{0}{__class__.__mro__}\\x00\\u0000",
    "<script>alert(1)</script>\r\n\x1b[2J",
]

PAYLOADS = {   # name: (segno code, exact bytes, expected text or None when only "a str, no exception")
    "binary, all 256 byte values": (segno.make_qr(bytes(range(256)), mode="byte"), bytes(range(256)), None),
    "NUL and control bytes": (segno.make_qr(b"a\x00b\x01\x7f\n", mode="byte"), b"a\x00b\x01\x7f\n", "a\x00b\x01\x7f\n"),
    "invalid UTF-8": (segno.make_qr(b"ab\xff\xfe\xc3(cd\xed\xa0\x80", mode="byte"), b"ab\xff\xfe\xc3(cd\xed\xa0\x80", None),
    "kanji mode": (segno.make_qr("漢字のテキスト、日本語", mode="kanji"), "漢字のテキスト、日本語".encode("shift_jis"),
                   "漢字のテキスト、日本語"),
    "Shift-JIS bytes": (segno.make_qr("こんにちは世界".encode("shift_jis"), mode="byte"), "こんにちは世界".encode("shift_jis"),
                        "こんにちは世界"),
    "ECI UTF-8": (segno.make_qr("Grüße €, 世界 ✓", encoding="utf-8", eci=True), "Grüße €, 世界 ✓".encode(), "Grüße €, 世界 ✓"),
    "UTF-8 without ECI": (segno.make_qr("Grüße €".encode(), mode="byte"), "Grüße €".encode(), "Grüße €"),
    "ISO-8859-1": (segno.make_qr("Grüße", encoding="latin-1"), "Grüße".encode("latin-1"), "Grüße"),
    "empty": (segno.make_qr(""), b"", ""),
    "numeric": (segno.make_qr("0" * 40 + "1234567890"), ("0" * 40 + "1234567890").encode(), "0" * 40 + "1234567890"),
    "largest: version 40-L, 2953 bytes": (segno.make_qr(V40_BYTES, error="L", mode="byte", boost_error=False),
                                          V40_BYTES, None),
}
for i, s in enumerate(HOSTILE):
    PAYLOADS[f"hostile text {i}"] = (segno.make_qr(s), s.encode(), s)


@pytest.mark.parametrize("name", list(PAYLOADS))
def test_payloads_come_back_exactly(reader, name, tmp_path, monkeypatch):
    qr, data, text = PAYLOADS[name]
    if name.startswith("largest"):
        assert qr.version == 40 and qr.error == "L"
    monkeypatch.chdir(tmp_path)
    img = render_qr(qr, scale=3 if qr.version > 20 else 4)
    codes = reader.decode(img)
    assert len(codes) == 1
    code = codes[0]
    assert code.data == data
    assert isinstance(code.text, str)
    if text is not None:
        assert code.text == text
    if name == "invalid UTF-8":
        assert code.text.startswith("ab") and "(cd" in code.text   # the valid parts survive
    if name.startswith("largest"):
        assert code.version == 40
    json.dumps(code.to_dict())                                    # the CLI's output never fails on it
    assert bytes.fromhex(code.to_dict()["data_hex"]) == data
    assert list(tmp_path.iterdir()) == [], "decoding a payload created a file"


def test_cli_prints_hostile_payloads_verbatim(tmp_path, monkeypatch, capsys):
    from qrreader.cli import main
    paths = []
    for i, s in enumerate(HOSTILE):
        p = tmp_path / "in" / f"{i}.png"
        p.parent.mkdir(exist_ok=True)
        cv2.imwrite(str(p), render_qr(segno.make_qr(s)))
        paths.append(str(p))
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["--backend", "numpy", "--json", *paths]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert [[c["text"] for c in line["codes"]] for line in lines] == [[s] for s in HOSTILE]
    assert list(work.iterdir()) == [] and not Path("/tmp/qrreader-pwned-path").exists()


FORBIDDEN_CALLS = {"eval", "exec", "__import__", "system", "popen", "loads", "load", "Popen", "run",
                   "check_output", "call", "literal_eval"}


def test_library_has_no_evaluating_calls():
    """Payloads are data: nothing in src/qrreader evaluates strings, unpickles or runs commands."""
    found = []
    for path in sorted((ROOT / "src" / "qrreader").rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import) or isinstance(node, ast.ImportFrom):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                bad = [n for n in names if n.split(".")[0] in ("pickle", "marshal", "subprocess", "shelve")]
                found += [f"{path.name}:{node.lineno} import {n}" for n in bad]
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
                owner = f.value.id if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) else ""
                if name in ("eval", "exec", "__import__", "literal_eval") or \
                        (owner in ("os", "pickle", "marshal", "yaml", "subprocess") and name in FORBIDDEN_CALLS):
                    found.append(f"{path.name}:{node.lineno} {owner + '.' if owner else ''}{name}()")
    assert found == []


# ------------------------------------------------------------------ frames without a code

def checkerboard(square, shape=(480, 640)):
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    return ((yy // square + xx // square) % 2 * 255).astype(np.uint8)


def text_page(seed, scale=0.6, thickness=1, font=cv2.FONT_HERSHEY_SIMPLEX, shape=(480, 640)):
    rng = np.random.default_rng(seed)
    words = ("the quick brown fox jumps over the lazy dog QR code robot camera frame 0123456789 "
             "### @@@ [] ||| ::: ((o)) HHH IIII").split()
    img = np.full(shape, 255, np.uint8)
    y = int(25 * scale) + 5
    while y < shape[0]:
        cv2.putText(img, " ".join(rng.choice(words, 10)), (4, y), font, scale, 0, thickness, cv2.LINE_AA)
        y += int(32 * scale) + 6
    return img


def finder_stripes(shape=(480, 640), module=6):
    """Bars in the finder ratio 1:1:3:1:1 over the whole frame, both ways: every line has finder-like runs."""
    unit = np.repeat(np.array([0, 1, 0, 0, 0, 1, 0, 1, 1], np.uint8), module)   # dark=0: 1:1:3:1:1 + gap
    row = np.resize(unit, shape[1])
    col = np.resize(unit, shape[0])
    return ((row[None, :] & col[:, None]) * 255).astype(np.uint8)


def fake_code(seed):
    """Three real finder patterns, timing patterns and random modules: a code whose data cannot decode."""
    qr = segno.make_qr("a real code under the noise", error="l", version=3)
    m = np.array([list(r) for r in qr.matrix], np.uint8)
    rng = np.random.default_rng(seed)
    keep = np.zeros_like(m, bool)
    keep[:9, :9] = keep[:9, -8:] = keep[-8:, :9] = True
    keep[6, :] = keep[:, 6] = True
    m = np.where(keep, m, rng.integers(0, 2, m.shape)).astype(np.uint8)
    code = np.kron(1 - m, np.ones((5, 5), np.uint8)) * 255
    return in_frame(np.pad(code, 20, constant_values=255), (480, 640), (60, 100))


def binary_noise(block, shape, seed=0):
    rng = np.random.default_rng(seed)
    small = rng.random((shape[0] // block, shape[1] // block)) > 0.5
    return (small * 255).astype(np.uint8).repeat(block, 0).repeat(block, 1)


def negatives():
    rng = np.random.default_rng(6)
    out = {"all black": np.zeros((480, 640), np.uint8), "all white": np.full((480, 640), 255, np.uint8),
           "mid grey": np.full((480, 640), 128, np.uint8),
           "uniform noise": rng.integers(0, 256, (480, 640), dtype=np.uint8),
           "colour noise": rng.integers(0, 256, (480, 640, 3), dtype=np.uint8),
           "blurred noise": cv2.GaussianBlur(rng.integers(0, 256, (480, 640), dtype=np.uint8), (0, 0), 2),
           "binary noise, 4 px blocks": binary_noise(4, (480, 640)),
           "gradient": np.tile(np.linspace(0, 255, 640).astype(np.uint8), (480, 1)),
           "finder-ratio stripes": finder_stripes(),
           "finder-ratio stripes, 3 px, 320x240": finder_stripes((240, 320), module=3)}
    for sq in (1, 2, 3, 5, 8, 16, 40):
        out[f"checkerboard {sq} px"] = checkerboard(sq)
    out["checkerboard 8 px, turned 30 deg"] = cv2.warpAffine(
        checkerboard(8), cv2.getRotationMatrix2D((320, 240), 30, 1.0), (640, 480), borderValue=255)
    for i, (scale, thick, font) in enumerate([(0.5, 1, cv2.FONT_HERSHEY_SIMPLEX), (0.9, 2, cv2.FONT_HERSHEY_PLAIN),
                                              (1.4, 3, cv2.FONT_HERSHEY_DUPLEX), (2.0, 6, cv2.FONT_HERSHEY_TRIPLEX),
                                              (0.7, 1, cv2.FONT_HERSHEY_SCRIPT_SIMPLEX)]):
        out[f"text page {i}"] = text_page(i, scale, thick, font)
    out["text page, inverted"] = 255 - text_page(9, 1.0, 2)
    for s in range(3):
        out[f"finders with random modules {s}"] = fake_code(s)
    return out


NEGATIVES = negatives()


@pytest.mark.parametrize("name", list(NEGATIVES))
def test_frames_without_a_code_give_no_code(numpy_reader, name):
    assert numpy_reader.decode(NEGATIVES[name]) == []


@pytest.mark.parametrize("name", ["binary noise 2 px", "finder-ratio stripes 3 px"])
def test_worst_case_frame_time_is_bounded(numpy_reader, name):
    """A 640x480 frame of texture gives no code and bounded work: at most max_failures triplets that do
    not decode per pass, at most four passes. (The time it takes is a benchmark's business:
    bench/fuzz.py reports the slowest inputs; on the 2-core dev VM these two took 0.3-2.5 s.)"""
    img = binary_noise(2, (480, 640)) if name.startswith("binary") else finder_stripes((480, 640), module=3)
    codes = numpy_reader.decode(img)
    t = numpy_reader.last_stats
    assert codes == []
    assert len(t.passes) <= 4
    assert t.failures <= numpy_reader.options.max_failures * len(t.passes)


def test_zbar_work_per_frame_is_bounded(numpy_reader, monkeypatch):
    """Counted, not timed (ZBar is stubbed out: nothing decodes in this photo anyway): at most 10 Mpx of
    crops (4 Mpx in the first pass, 2 in each extra one, 6 in all, and 4 more for triplets whose timing
    patterns counted a valid size)."""
    from qrreader import zbar
    from qrreader.cli import load_image
    pixels = []
    monkeypatch.setattr(zbar.ZBar, "_scan", lambda self, scanner, crop: pixels.append(crop.size) or [])
    img = 255 - load_image(ROOT / "test" / "data" / "falsepositives" / "falsepositives-2_01.webp")
    assert numpy_reader.decode(img) == []
    assert sum(pixels) <= 10_000_000, f"{len(pixels)} ZBar calls, {sum(pixels) / 1e6:.1f} Mpx"


# ------------------------------------------------------------------ OpenCL failing mid-run

class FlakyBackend:
    """Wraps a backend; its threshold_scan raises BackendError from call number fail_at on."""

    def __init__(self, inner, fail_at):
        self.inner, self.fail_at, self.calls = inner, fail_at, 0
        self.name, self.device_name = inner.name, inner.device_name

    def threshold_scan(self, *args):
        self.calls += 1
        if self.calls >= self.fail_at:
            raise qrreader.BackendError("clEnqueueNDRangeKernel: CL_OUT_OF_RESOURCES (injected)")
        return self.inner.threshold_scan(*args)


def frames(n):
    return [(f"frame {i}", in_frame(render_qr(segno.make_qr(f"frame {i}")), (240, 320), (20 + 3 * i, 30)))
            for i in range(n)]


def fallback_warnings(caplog):
    return [r for r in caplog.records if r.name == "qrreader" and r.levelno == logging.WARNING
            and "falling back" in r.getMessage()]


def test_auto_backend_failing_mid_run_falls_back_once_and_keeps_reading(caplog):
    r = qrreader.Reader(backend="auto", device="cpu")        # auto on a named OpenCL device (PoCL here)
    assert r.backend_name == "opencl"
    flaky = r._backend.active = FlakyBackend(r._backend.active, fail_at=4)    # inside backends.AutoBackend
    caplog.set_level(logging.WARNING, logger="qrreader")
    for text, img in frames(8):
        assert [c.text for c in r.decode(img)] == [text]      # the failing frame too
    assert r.backend_name == "cpu" and r.device_name is None and flaky.calls == 4
    warnings = fallback_warnings(caplog)
    assert len(warnings) == 1 and "CL_OUT_OF_RESOURCES" in warnings[0].getMessage()


def test_opencl_call_failing_mid_run_falls_back(caplog, monkeypatch):
    """The failure inside a real OpenCLBackend: pyopencl's enqueue calls start raising after a few frames."""
    import pyopencl as cl
    r = qrreader.Reader(backend="auto", device="cpu")
    assert r.backend_name == "opencl"
    calls = {"n": 0}

    def broken(real):
        def call(*args, **kwargs):
            calls["n"] += 1
            if calls["n"] > 6:
                raise RuntimeError("clEnqueueWriteBuffer failed: DEVICE_NOT_AVAILABLE (injected)")
            return real(*args, **kwargs)
        return call

    monkeypatch.setattr(cl, "enqueue_copy", broken(cl.enqueue_copy))
    monkeypatch.setattr(cl, "enqueue_map_buffer", broken(cl.enqueue_map_buffer))
    caplog.set_level(logging.WARNING, logger="qrreader")
    for text, img in frames(8):
        assert [c.text for c in r.decode(img)] == [text]
    assert calls["n"] > 6, "the injected failure never triggered (backends/opencl.py no longer calls enqueue_copy/map?)"
    assert r.backend_name == "cpu"
    warnings = fallback_warnings(caplog)
    assert len(warnings) == 1 and "DEVICE_NOT_AVAILABLE" in warnings[0].getMessage()


def test_explicit_opencl_backend_failing_raises_a_typed_error():
    r = qrreader.Reader(backend="opencl")
    flaky = r._backend = FlakyBackend(r._backend, fail_at=10 ** 9)
    (text, img), (_, img2) = frames(2)
    assert [c.text for c in r.decode(img)] == [text]
    flaky.fail_at = flaky.calls + 1          # from the next frame's first pass on
    with pytest.raises(qrreader.BackendError, match="injected"):
        r.decode(img2)
    assert r.backend_name == "opencl"     # no silent switch when OpenCL was asked for


def test_host_backend_after_fallback_matches_a_numpy_reader(numpy_reader):
    from qrreader.backends import CPUBackend
    r = qrreader.Reader(backend="auto", device="cpu")
    r._backend.active = FlakyBackend(r._backend.active, fail_at=1)
    for _, img in frames(3):
        assert summary(r.decode(img)) == summary(numpy_reader.decode(img))
    assert isinstance(r._backend.active, CPUBackend)
