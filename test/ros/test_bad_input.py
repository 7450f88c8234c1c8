"""Issue 6, the node: never crash, never lie, on whatever the camera driver sends.

1. convert.py without a master: every encoding of the matrix converts to the right pixels (or BadFrame), every
   malformed message raises BadFrame (never another exception), payloads survive message serialization.
2. A real node process (real roscore): each encoding is read with the right text and corners; after each bad
   message the node is alive, publishes no code for it and reads the next good frame; the skipped count adds up.
3. The environment: no OpenCL at all, a program that fails to build, an OpenCL call failing mid-run (injected
   into the node process through a sitecustomize on PYTHONPATH): one warning, NumPy, the codes still read.
"""
from __future__ import annotations

import io
import itertools
import os
import re
import textwrap
import time

import cv2
import numpy as np
import pytest
import rospy
import segno
from cv_bridge import CvBridge
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Header

import qrreader
from qrreader.msg import QRCodeArray
from qrreader.ros import convert

from conftest import ROOT, NodeProcess, symbol_frame

BRIDGE = CvBridge()
_stamps = itertools.count(5000)
SCALE = 4


def header():
    n = next(_stamps)
    return Header(stamp=rospy.Time(n, 17 * n), frame_id="cam")


def code_grey(text, size=(320, 240), at=(60, 40), scale=SCALE, qr=None):
    """White grey frame with a segno code; its corners TL, TR, BR, BL (pixel edges, no quiet zone)."""
    return symbol_frame(qr or segno.make_qr(text, error="m"), scale, size, at)


def raw_msg(pixels: np.ndarray, encoding: str, bigendian=False, pad=0) -> Image:
    """An Image message from an HxW[xC] array, bytes in the chosen byte order, `pad` bytes after each row."""
    h, w = pixels.shape[:2]
    a = pixels.astype(pixels.dtype.newbyteorder(">" if bigendian else "<")) if pixels.dtype.itemsize > 1 else pixels
    rows = np.ascontiguousarray(a).view(np.uint8).reshape(h, -1)
    if pad:
        rows = np.hstack([rows, np.full((h, pad), 0xAB, np.uint8)])
    return Image(header=header(), height=h, width=w, encoding=encoding, is_bigendian=int(bigendian),
                 step=rows.shape[1], data=rows.tobytes())


def mosaic(bgr: np.ndarray, pattern: str) -> np.ndarray:
    """Bayer mosaic of a BGR image: pattern names the colours at (0,0), (0,1), (1,0), (1,1)."""
    out = np.zeros(bgr.shape[:2], bgr.dtype)
    ch = {"b": 0, "g": 1, "r": 2}
    for (dy, dx), c in zip([(0, 0), (0, 1), (1, 0), (1, 1)], pattern):
        out[dy::2, dx::2] = bgr[dy::2, dx::2, ch[c]]
    return out


def yuv422(grey: np.ndarray, y_first: bool) -> np.ndarray:
    pairs = np.full(grey.shape[:2] + (2,), 128, np.uint8)
    pairs[..., 0 if y_first else 1] = grey
    return pairs                                        # HxWx2: two bytes per pixel


def encode(grey: np.ndarray, encoding: str) -> np.ndarray:
    """The pixels a camera would send in `encoding` for this grey scene (12-bit values for 16-bit encodings)."""
    g16 = grey.astype(np.uint16) * 16 + 7
    bgr = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    table = {
        "mono8": lambda: grey, "8UC1": lambda: grey,
        "mono16": lambda: g16, "16UC1": lambda: g16,
        "bgr8": lambda: bgr, "rgb8": lambda: bgr[..., ::-1], "8UC3": lambda: bgr,
        "bgra8": lambda: cv2.cvtColor(grey, cv2.COLOR_GRAY2BGRA), "rgba8": lambda: cv2.cvtColor(grey, cv2.COLOR_GRAY2RGBA),
        "8UC4": lambda: cv2.cvtColor(grey, cv2.COLOR_GRAY2BGRA),
        "bgr16": lambda: np.dstack([g16] * 3), "rgb16": lambda: np.dstack([g16] * 3),
        "bgra16": lambda: np.dstack([g16] * 4), "rgba16": lambda: np.dstack([g16] * 4),
        "32FC1": lambda: grey.astype(np.float32) / 255.0, "64FC1": lambda: grey.astype(np.float64) * 3.5 - 100,
        "yuv422": lambda: yuv422(grey, False), "uyvy": lambda: yuv422(grey, False),
        "yuyv": lambda: yuv422(grey, True), "yuv422_yuy2": lambda: yuv422(grey, True),
    }
    for p in ("rggb", "bggr", "gbrg", "grbg"):
        table[f"bayer_{p}8"] = lambda p=p: mosaic(bgr, p)
        table[f"bayer_{p}16"] = lambda p=p: mosaic(np.dstack([g16] * 3), p)
    return np.ascontiguousarray(table[encoding]())


ENCODINGS = ["mono8", "8UC1", "mono16", "16UC1", "bgr8", "rgb8", "bgra8", "rgba8", "8UC3", "8UC4",
             "bgr16", "rgb16", "bgra16", "rgba16", "32FC1", "64FC1",
             "bayer_rggb8", "bayer_bggr8", "bayer_gbrg8", "bayer_grbg8",
             "bayer_rggb16", "bayer_bggr16", "bayer_gbrg16", "bayer_grbg16",
             "yuv422", "uyvy", "yuyv", "yuv422_yuy2"]
MULTIBYTE = [e for e in ENCODINGS if "16" in e or "FC" in e]
VARIANTS = [(e, "plain") for e in ENCODINGS] + [(e, "padded") for e in ENCODINGS] + \
           [(e, "big-endian") for e in MULTIBYTE] + [(e, "big-endian padded") for e in MULTIBYTE[:4]]


def variant_msg(grey, encoding, variant):
    return raw_msg(encode(grey, encoding), encoding, bigendian="big-endian" in variant,
                   pad=13 if "padded" in variant else 0)


# ------------------------------------------------------------------ 1. convert.py, no master

@pytest.mark.parametrize("encoding, variant", VARIANTS, ids=[f"{e}-{v}" for e, v in VARIANTS])
def test_encoding_converts_to_the_scene(encoding, variant):
    """The converted frame, made grey, is the scene itself (8-bit) or its stretched copy (16-bit, float)."""
    rng = np.random.default_rng(len(encoding))
    grey = rng.integers(0, 256, (6, 10), dtype=np.uint8)
    grey[0, 0], grey[0, 1] = 0, 255                           # full range: the stretch is the identity
    out = convert.image_to_array(variant_msg(grey, encoding, variant), BRIDGE)
    assert out.dtype == np.uint8 and out.shape[:2] == grey.shape
    g = out if out.ndim == 2 else cv2.cvtColor(out, cv2.COLOR_BGR2GRAY)
    if encoding.startswith("bayer"):                            # demosaicing a grey mosaic of a random scene
        assert out.ndim == 3 and np.abs(g[2:-2, 2:-2].astype(int) - grey[2:-2, 2:-2]).mean() < 60
    else:
        assert np.abs(g.astype(int) - grey).max() <= 1, (g, grey)


@pytest.mark.parametrize("pattern", ["rggb", "bggr", "gbrg", "grbg"])
@pytest.mark.parametrize("bits", [8, 16])
def test_bayer_patterns_give_the_right_colours(pattern, bits):
    """A uniform colour (B 30, G 120, R 220) mosaicked in each pattern comes back as that colour; 16-bit
    (12-bit values) is stretched so that R (the largest) becomes 255."""
    bgr = np.zeros((16, 16, 3), np.uint16 if bits == 16 else np.uint8)
    k = 16 if bits == 16 else 1
    bgr[...] = np.array([30, 120, 220]) * k
    bgr[0, 0] = 0                                              # a black pixel: the 16-bit stretch starts at 0
    out = convert.image_to_array(raw_msg(mosaic(bgr, pattern), f"bayer_{pattern}{bits}"), BRIDGE).astype(int)
    want = np.array([30, 120, 220]) * (255 / 220 if bits == 16 else 1)
    assert np.abs(out[8, 8] - want).max() <= 3, (out[8, 8], want)


def test_float_frames_ignore_nan_and_inf():
    f = np.linspace(0.0, 1.0, 40, dtype=np.float32).reshape(4, 10)
    f[0, 0], f[1, 1], f[2, 2] = np.nan, np.inf, -np.inf
    out = convert.image_to_array(raw_msg(f, "32FC1"), BRIDGE)
    assert out[0, 0] == out[1, 1] == out[2, 2] == 0 and out.max() == 255
    flat = convert.image_to_array(raw_msg(np.full((3, 3), np.nan, np.float32), "32FC1"), BRIDGE)
    assert flat.dtype == np.uint8 and not flat.any()


def test_data_given_as_a_list_of_ints():
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)
    msg = raw_msg(grey, "mono8")
    msg.data = list(msg.data)
    assert np.array_equal(convert.image_to_array(msg, BRIDGE), grey)


def malformed():
    grey, _ = code_grey("never read")
    good = lambda enc="mono8": raw_msg(encode(grey, enc), enc)   # noqa: E731
    cases = {}

    def case(name, **changes):
        enc = changes.pop("enc", "mono8")
        m = good(enc)
        for k, v in changes.items():
            setattr(m, k, v(m) if callable(v) else v)
        cases[name] = m

    case("data one byte short", data=lambda m: m.data[:-1])
    case("data one byte long", data=lambda m: m.data + b"\0")
    case("data half missing", data=lambda m: m.data[:len(m.data) // 2])
    case("data twice too long", data=lambda m: m.data * 2)
    case("no data", data=b"")
    case("zero width", width=0)
    case("zero height", height=0)
    case("zero width and height, no data", width=0, height=0, step=0, data=b"")
    case("step below the row size", step=lambda m: m.step - 1)
    case("step 0", step=0)
    case("huge width, little data", width=2 ** 31, step=2 ** 31)
    case("huge height", height=2 ** 31 - 1)
    case("bgr8 with mono8 bytes", encoding="bgr8")
    case("mono16 with odd row bytes", encoding="mono16")
    case("yuv422 with mono8 bytes", encoding="yuv422")
    case("32FC1 with bgr8 bytes", enc="bgr8", encoding="32FC1")
    case("bgr16 with bgr8 bytes", enc="bgr8", encoding="bgr16")
    for enc in ["", "MONO8", "mono8 ", "nv12", "nv21", "yuv420", "i420", "jpeg", "png", "8UC2", "16UC3", "8SC1",
                "16SC1", "32SC1", "32SC4", "64FC3", "32FC2", "mono8\0", "bgr8; jpeg compressed", "\u00e9\u00e8"]:
        case(f"encoding {enc!r}", encoding=enc)
    return cases


MALFORMED = malformed()


@pytest.mark.parametrize("name", list(MALFORMED))
def test_malformed_image_raises_badframe_only(name):
    with pytest.raises(convert.BadFrame):
        convert.image_to_array(MALFORMED[name], BRIDGE)


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (9, 1), (2, 2)])
@pytest.mark.parametrize("encoding", ["mono8", "bgr8", "yuv422", "bayer_rggb8", "mono16", "32FC1"])
def test_tiny_frames_convert(shape, encoding):
    grey = np.full(shape, 200, np.uint8)
    try:
        out = convert.image_to_array(raw_msg(encode(grey, encoding), encoding), BRIDGE)
    except convert.BadFrame:
        return                                      # a clear refusal is fine (bayer needs 2x2, ...)
    assert out.dtype == np.uint8 and out.shape[:2] == shape


def jpeg_png(grey):
    return cv2.imencode(".jpg", grey, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes(), cv2.imencode(".png", grey)[1].tobytes()


def bad_compressed():
    grey, _ = code_grey("never read")
    jpg, png = jpeg_png(grey)
    rng = np.random.default_rng(11)

    def flip(data, n):
        d = bytearray(data)
        for i in rng.integers(0, len(d), n):
            d[i] ^= 1 << int(rng.integers(8))
        return bytes(d)

    return {
        "empty": ("jpeg", b""),
        "garbage": ("jpeg", rng.integers(0, 256, 5000, dtype=np.uint8).tobytes()),
        "jpeg header only": ("jpeg", jpg[:20]),
        "jpeg truncated to 90 %": ("jpeg", jpg[:len(jpg) * 9 // 10]),
        "jpeg truncated to half": ("jpeg", jpg[:len(jpg) // 2]),
        "png header only": ("png", png[:33]),
        "png truncated to 90 %": ("png", png[:len(png) * 9 // 10]),
        "png with flipped bits": ("png", flip(png, 8)),
        "png said to be jpeg": ("jpeg", png[:len(png) // 3]),
        "compressedDepth header + png": ("16UC1; compressedDepth", b"\0" * 12 + png),
    }


BAD_COMPRESSED = bad_compressed()


@pytest.mark.parametrize("name", list(BAD_COMPRESSED))
def test_bad_compressed_raises_badframe_only(name):
    fmt, data = BAD_COMPRESSED[name]
    with pytest.raises(convert.BadFrame):
        convert.compressed_to_array(CompressedImage(format=fmt, data=data), BRIDGE)


def test_jpeg_with_flipped_bits_decodes_or_raises_badframe():
    grey, _ = code_grey("flipped")
    jpg, _ = jpeg_png(grey)
    rng = np.random.default_rng(5)
    for _ in range(50):
        d = bytearray(jpg)
        for i in rng.integers(0, len(d), int(rng.integers(1, 30))):
            d[i] ^= 1 << int(rng.integers(8))
        try:
            out = convert.compressed_to_array(CompressedImage(format="jpeg", data=bytes(d)), BRIDGE)
        except convert.BadFrame:
            continue
        assert out.dtype == np.uint8 and out.ndim in (2, 3)


def test_compressed_16_bit_and_alpha_pngs_convert():
    g16 = (np.arange(64, dtype=np.uint16).reshape(8, 8) * 64)
    for img in (g16, np.dstack([g16] * 3), np.dstack([g16] * 4)):
        out = convert.compressed_to_array(CompressedImage(format="png", data=cv2.imencode(".png", img)[1].tobytes()),
                                          BRIDGE)
        assert out.dtype == np.uint8 and out.shape == (8, 8) and out.min() == 0 and out.max() == 255
    bgra = np.zeros((4, 4, 4), np.uint8)
    out = convert.compressed_to_array(CompressedImage(format="png", data=cv2.imencode(".png", bgra)[1].tobytes()),
                                      BRIDGE)
    assert out.shape == (4, 4, 4)


PAYLOADS = {
    "binary, all 256 byte values": (segno.make_qr(bytes(range(256)), mode="byte"), bytes(range(256)), None),
    "invalid UTF-8": (segno.make_qr(b"ok\xff\xfe\xc3(", mode="byte"), b"ok\xff\xfe\xc3(", None),
    "kanji": (segno.make_qr("漢字のテキスト", mode="kanji"), "漢字のテキスト".encode("shift_jis"), "漢字のテキスト"),
    "ECI UTF-8": (segno.make_qr("Grüße €, 世界", encoding="utf-8", eci=True), "Grüße €, 世界".encode(), "Grüße €, 世界"),
    "empty": (segno.make_qr(""), b"", ""),
    "hostile": (segno.make_qr("$(rm -rf /); ../../etc/passwd %s{0}\0"), b"$(rm -rf /); ../../etc/passwd %s{0}\0",
                "$(rm -rf /); ../../etc/passwd %s{0}\0"),
    "v40-L, 2953 bytes": (segno.make_qr(bytes(np.random.default_rng(40).integers(0, 256, 2953, dtype=np.uint8)),
                                        error="L", mode="byte", boost_error=False), None, None),
}


def test_payloads_survive_message_serialization():
    """Every text the reader can return (replacement characters, NUL, kanji) goes into a message and back."""
    from qrreader import QRCode
    texts = ["", "\0", "\ufffd\ufffd", "漢字", "Grüße €", "\U0001F600", "a" * 5000, "\x1b[2J\r\n"]
    codes = [QRCode(data=t.encode("utf-8", "surrogatepass"), text=t, corners=np.eye(4, 2)) for t in texts]
    codes.append(QRCode(data=bytes(range(256)) * 12, text="bin", corners=np.eye(4, 2)))
    msg = convert.codes_to_msg(codes, header())
    buf = io.BytesIO()
    msg.serialize(buf)
    back = QRCodeArray()
    back.deserialize(buf.getvalue())
    assert [c.text for c in back.codes] == texts + ["bin"]
    assert [bytes(c.data) for c in back.codes] == [c.data for c in codes]


# ------------------------------------------------------------------ 2. the node process

def prime(n, compressed=False):
    """Send a small frame until one is answered. The first frame after the connections are made can be
    lost: with ~lazy (the default) the node drops frames while its publisher does not count our subscriber
    yet, which may be a moment after our side counts the connection."""
    for _ in range(15):
        grey = np.full((32, 32), 255, np.uint8)
        msg = CompressedImage(header=header(), format="png", data=cv2.imencode(".png", grey)[1].tobytes()) \
            if compressed else raw_msg(grey, "mono8")
        if n.send(msg, timeout=2.0) is not None:
            return n
    raise AssertionError(f"the node never answered; its log:\n{n.log()[-3000:]}")


@pytest.fixture(scope="module")
def node(ros_node, tmp_path_factory):
    n = NodeProcess("/bad", tmp_path_factory.mktemp("bad") / "node.log", compressed=False,
                    params={"stats_period": 1.0})
    prime(n)
    n.bad_sent = 0
    yield n
    n.stop()


@pytest.fixture(scope="module")
def cnode(ros_node, tmp_path_factory):
    n = NodeProcess("/badc", tmp_path_factory.mktemp("badc") / "node.log", compressed=True, params={})
    prime(n, compressed=True)
    yield n
    n.stop()


def send(n, msg, timeout=20.0):
    """Publish a frame and wait for its array; fail with the node's log when none comes."""
    out = n.send(msg, timeout)
    assert out is not None, f"no QRCodeArray for the frame; node log:\n{n.log()[-3000:]}"
    return out


def assert_code(out, text, corners=None, data=None, tol=2.5):
    assert out is not None, "no QRCodeArray for the frame"
    assert [c.text for c in out.codes] == [text] if text is not None else len(out.codes) == 1
    if data is not None:
        assert bytes(out.codes[0].data) == data
    if corners is not None:
        got = np.array([[p.x, p.y] for p in out.codes[0].corners])
        assert np.abs(got - corners).max() < tol, (got.round(1).tolist(), corners.tolist())


@pytest.mark.parametrize("encoding, variant", VARIANTS, ids=[f"{e}-{v}" for e, v in VARIANTS])
def test_node_reads_every_encoding(node, encoding, variant):
    text = f"{encoding} {variant}"
    grey, corners = code_grey(text)
    msg = variant_msg(grey, encoding, variant)
    # within a module: a conversion error (byte order, padding, Y offset) moves or breaks the whole code;
    # finer corner accuracy is the detector's (demosaiced edges move it by up to ~0.5 module)
    assert_code(send(node, msg), text, corners, tol=SCALE)


def good_after(n, text):
    grey, corners = code_grey(text, at=(100, 60))
    good = raw_msg(grey, "mono8")
    assert_code(send(n, good), text, corners)


def assert_no_code_for(n, stamp):
    out = n.wait_for(stamp, timeout=0.3)
    assert out is None or out.codes == [], "a code published for a frame that has none"


@pytest.mark.parametrize("name", list(MALFORMED))
def test_node_skips_malformed_and_reads_the_next_frame(node, name):
    bad = MALFORMED[name]
    bad.header = header()
    node.pub.publish(bad)
    node.bad_sent += 1
    time.sleep(0.2)                                  # let the worker take it before the good frame replaces it
    good_after(node, "after " + name.encode("ascii", "backslashreplace").decode())
    assert_no_code_for(node, bad.header.stamp)
    assert node.proc.poll() is None, "the node died"


@pytest.mark.parametrize("shape", [(1, 1), (1, 640), (480, 1), (2, 2), (15, 15)])
def test_node_tiny_frames_give_empty_arrays(node, shape):
    msg = raw_msg(np.full(shape, 255, np.uint8), "mono8")
    out = send(node, msg)
    assert out.codes == []
    good_after(node, f"after {shape}")


def test_node_reads_an_8k_frame(node):
    """7680x4320 mono8: 33 MB in one message (more than the 16 MiB socket buffer)."""
    text = "8K frame on the wire"
    grey, corners = code_grey(text, size=(7680, 4320), at=(6100, 3500), scale=8)
    msg = raw_msg(grey, "mono8")
    assert_code(send(node, msg, timeout=60), text, corners, tol=4)
    good_after(node, "after 8K")


@pytest.mark.parametrize("name", list(PAYLOADS))
def test_node_publishes_payloads_exactly(node, name):
    qr, data, text = PAYLOADS[name]
    scale = 2 if qr.version > 20 else SCALE
    grey, corners = code_grey("", size=(640, 480), at=(40, 40), scale=scale, qr=qr)
    if data is None:
        data = bytes(np.random.default_rng(40).integers(0, 256, 2953, dtype=np.uint8))
    out = send(node, raw_msg(grey, "mono8"))
    assert len(out.codes) == 1
    assert bytes(out.codes[0].data) == data
    assert isinstance(out.codes[0].text, str)
    if text is not None:
        assert out.codes[0].text == text
    if qr.version == 40:
        assert out.codes[0].version == 40


@pytest.mark.parametrize("name", list(BAD_COMPRESSED))
def test_compressed_node_skips_bad_data_and_reads_the_next_frame(cnode, name):
    fmt, data = BAD_COMPRESSED[name]
    bad = CompressedImage(header=header(), format=fmt, data=data)
    cnode.pub.publish(bad)
    time.sleep(0.2)
    text = f"after {name}"
    grey, corners = code_grey(text)
    good = CompressedImage(header=header(), format="png", data=cv2.imencode(".png", grey)[1].tobytes())
    assert_code(send(cnode, good), text, corners)
    assert_no_code_for(cnode, bad.header.stamp)
    assert cnode.proc.poll() is None


def test_compressed_node_reads_16_bit_png_and_damaged_jpeg(cnode):
    grey, corners = code_grey("sixteen bit png")
    png16 = cv2.imencode(".png", grey.astype(np.uint16) * 16)[1].tobytes()
    assert_code(send(cnode, CompressedImage(header=header(), format="png", data=png16)), "sixteen bit png", corners)
    grey, corners = code_grey("damaged jpeg")
    jpg = bytearray(jpeg_png(grey)[0])
    jpg[len(jpg) * 3 // 4] ^= 0x10                        # the code is in the upper part of the frame
    out = cnode.send(CompressedImage(header=header(), format="jpeg", data=bytes(jpg)))
    assert out is None or [c.text for c in out.codes] in ([], ["damaged jpeg"])
    good = CompressedImage(header=header(), format="png", data=cv2.imencode(".png", code_grey("next")[0])[1].tobytes())
    assert_code(send(cnode, good), "next")


def test_node_counted_every_bad_frame_as_skipped(node):
    """The node's stats lines (every 1 s) add up to the malformed frames sent, none lost as 'dropped'."""
    if not node.bad_sent:
        pytest.skip("run with the malformed-frame tests")
    good_after(node, "final")
    time.sleep(2.5)
    stats = re.findall(r"(\d+) frames received, (\d+) processed .*?(\d+) dropped .*?(\d+) skipped", node.log())
    skipped = sum(int(s[3]) for s in stats)
    assert skipped == node.bad_sent, (skipped, node.bad_sent, stats[-3:])
    assert node.proc.poll() is None


# ------------------------------------------------------------------ 3. the environment

SITECUSTOMIZE = textwrap.dedent("""
    # test/ros/test_bad_input.py: faults injected into the node process (QRREADER_TEST_INJECT)
    import os, sys
    _mode = os.environ.get("QRREADER_TEST_INJECT", "")
    if _mode == "no-opencl":
        sys.modules["pyopencl"] = None          # as if pyopencl / the ICD loader were missing
    elif _mode.startswith("fail-after:"):
        _limit = int(_mode.split(":")[1])
        import pyopencl as _cl
        _calls = [0]

        def _wrap(real):
            def call(*args, **kwargs):
                _calls[0] += 1
                if _calls[0] > _limit:
                    raise RuntimeError("clEnqueueWriteBuffer failed: DEVICE_NOT_AVAILABLE (injected)")
                return real(*args, **kwargs)
            return call

        _cl.enqueue_copy = _wrap(_cl.enqueue_copy)
        _cl.enqueue_map_buffer = _wrap(_cl.enqueue_map_buffer)
""")


def injected_node(tmp_path, ns, inject=None, kernel_dir=None, device=None):
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
    with pytest.MonkeyPatch.context() as mp:          # only the node process gets these
        mp.setenv("PYTHONPATH", f"{site}:{os.environ.get('PYTHONPATH', '')}")
        if inject:
            mp.setenv("QRREADER_TEST_INJECT", inject)
        if kernel_dir:
            mp.setenv("QRREADER_KERNEL_DIR", str(kernel_dir))
        params = {"backend": "auto", "stats_period": 0}
        if device:
            params["device"] = device           # auto on a named OpenCL device (without one it takes the CPU backend)
        return prime(NodeProcess(ns, tmp_path / "node.log", compressed=False, params=params))


def read_frames(n, count, prefix):
    for i in range(count):
        text = f"{prefix} {i}"
        grey, corners = code_grey(text, at=(40 + 5 * i, 30))
        assert_code(send(n, raw_msg(grey, "mono8")), text, corners)


@pytest.fixture(scope="module")
def nocl_node(ros_node, tmp_path_factory):
    n = injected_node(tmp_path_factory.mktemp("nocl"), "/nocl", inject="no-opencl")
    yield n
    n.stop()


def test_node_without_opencl_runs_on_the_cpu_backend(nocl_node):
    # no GPU here: "auto" takes the compiled CPU backend, and without OpenCL nothing is lost (no warning)
    read_frames(nocl_node, 3, "no OpenCL")
    log = nocl_node.log()
    assert "backend cpu" in log
    assert "OpenCL unavailable" not in log, log[-2000:]


def test_node_with_an_opencl_program_that_fails_to_build_runs_on_the_cpu_backend(ros_node, tmp_path):
    kernels = tmp_path / "kernels"
    kernels.mkdir()
    for f in (ROOT / "kernels").glob("*.cl"):
        (kernels / f.name).write_text(f.read_text())
    (kernels / "threshold.cl").write_text((ROOT / "test" / "data" / "broken_kernels" / "threshold.cl").read_text())
    n = injected_node(tmp_path, "/nobuild", kernel_dir=kernels, device="cpu")
    try:
        read_frames(n, 3, "no build")
        log = n.log()
        assert "backend cpu" in log
        assert log.count("OpenCL unavailable") == 1 and "failed to build" in log, log[-2000:]
    finally:
        n.stop()


def test_node_survives_opencl_failing_mid_run(ros_node, tmp_path):
    """pyopencl's enqueue calls start failing after 20 calls (a few frames): one warning, then the CPU backend,
    and every frame, the failing one included, is read."""
    n = injected_node(tmp_path, "/clfail", inject="fail-after:20", device="cpu")
    try:
        assert "backend opencl" in n.log()
        read_frames(n, 10, "mid-run")
        log = n.log()
        assert log.count("falling back to the cpu backend") == 1, log[-3000:]
        assert "DEVICE_NOT_AVAILABLE (injected)" in log
        assert "skipped" not in log
        assert n.proc.poll() is None
    finally:
        n.stop()


# ------------------------------------------------------------------ 4. a fault after decode (in this process)

class PoisonReader(qrreader.Reader):
    """A real reader whose first code carries a lone surrogate, which no message can serialize: stands for
    any bug or fault after decode (message building, publishing, poses, debug image)."""
    poison = True

    def decode(self, image):
        codes = super().decode(image)
        if codes and self.poison:
            self.poison = False
            codes[0].text = "\ud800 cannot be serialized"
        return codes


def test_worker_survives_an_exception_after_decode(ros_node):
    from qrreader.ros.node import DEFAULTS, QRReaderNode
    node = QRReaderNode(dict(DEFAULTS, stats_period=0), reader=PoisonReader(backend="numpy"))
    pub = rospy.Publisher(node.sub.resolved_name, Image, queue_size=10)
    arrays = {}
    sub = rospy.Subscriber(node.pub.resolved_name, QRCodeArray,
                           lambda m: arrays.setdefault((m.header.stamp.secs, m.header.stamp.nsecs), m), queue_size=10)
    try:
        deadline = time.monotonic() + 20
        while not (pub.get_num_connections() and sub.get_num_connections()) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        pub.publish(raw_msg(code_grey("poisoned frame")[0], "mono8"))
        time.sleep(1.0)
        assert not node.reader.poison, "the poisoned frame was never read"
        got = None
        for _ in range(3):
            good = raw_msg(code_grey("after the poison")[0], "mono8")
            pub.publish(good)
            deadline = time.monotonic() + 5
            key = (good.header.stamp.secs, good.header.stamp.nsecs)
            while key not in arrays and time.monotonic() < deadline:
                time.sleep(0.05)
            got = arrays.get(key)
            if got is not None:
                break
        assert got is not None and [c.text for c in got.codes] == ["after the poison"]
    finally:
        sub.unregister()
        pub.unregister()
        node.sub.unregister()
        node.pub.unregister()
