"""qrreader.ros.convert with real sensor_msgs and cv_bridge (no master needed)."""
import cv2
import numpy as np
import pytest
from cv_bridge import CvBridge
from sensor_msgs.msg import CompressedImage

from qrreader import QRCode
from qrreader.ros import convert

BRIDGE = CvBridge()
RNG = np.random.default_rng(3)
BGR = RNG.integers(0, 256, (6, 5, 3), dtype=np.uint8)


def msg_of(array, encoding):
    return BRIDGE.cv2_to_imgmsg(array, encoding)


@pytest.mark.parametrize("encoding, array", [
    ("bgr8", BGR),
    ("rgb8", BGR[..., ::-1]),
    ("bgra8", np.dstack([BGR, np.full(BGR.shape[:2], 7, np.uint8)])),
    ("rgba8", np.dstack([BGR[..., ::-1], np.full(BGR.shape[:2], 7, np.uint8)])),
])
def test_colour_encodings_become_bgr(encoding, array):
    out = convert.image_to_array(msg_of(np.ascontiguousarray(array), encoding), BRIDGE)
    assert out.dtype == np.uint8 and np.array_equal(out, BGR)


def test_mono8_passes_through():
    grey = BGR[..., 0].copy()
    assert np.array_equal(convert.image_to_array(msg_of(grey, "mono8"), BRIDGE), grey)


@pytest.mark.parametrize("bigendian", [False, True])
def test_mono16_is_stretched_to_8_bit(bigendian):
    img = np.array([[100, 1100], [2100, 4195]], np.uint16)   # a 12-bit camera's range
    msg = msg_of(img, "mono16")
    if bigendian:
        msg.is_bigendian, msg.data = True, img.astype(">u2").tobytes()
    out = convert.image_to_array(msg, BRIDGE)
    assert out.dtype == np.uint8
    assert out.tolist() == [[0, 62], [125, 255]]


def test_row_padding_is_dropped():
    grey = BGR[..., 1].copy()
    msg = msg_of(grey, "mono8")
    pad = 3
    msg.data = b"".join(bytes(row) + b"\x00" * pad for row in grey)
    msg.step = grey.shape[1] + pad
    assert np.array_equal(convert.image_to_array(msg, BRIDGE), grey)


@pytest.mark.parametrize("break_it", [
    lambda m: setattr(m, "data", m.data[:-1]),
    lambda m: setattr(m, "data", m.data + b"\x00"),
    lambda m: setattr(m, "step", m.step - 1),
    lambda m: setattr(m, "encoding", "no_such_encoding"),
    lambda m: setattr(m, "encoding", "32FC1"),
    lambda m: setattr(m, "width", 0),
])
def test_bad_frames_raise_badframe(break_it):
    msg = msg_of(BGR, "bgr8")
    break_it(msg)
    with pytest.raises(convert.BadFrame):
        convert.image_to_array(msg, BRIDGE)


def test_compressed_png_and_16_bit_png():
    ok, buf = cv2.imencode(".png", BGR)
    out = convert.compressed_to_array(CompressedImage(format="png", data=buf.tobytes()), BRIDGE)
    assert np.array_equal(out, BGR)
    ok, buf = cv2.imencode(".png", np.array([[0, 1000], [2000, 4000]], np.uint16))
    out = convert.compressed_to_array(CompressedImage(format="png", data=buf.tobytes()), BRIDGE)
    assert out.dtype == np.uint8 and out.tolist() == [[0, 64], [128, 255]]


@pytest.mark.parametrize("data", [b"", b"\x89PNG garbage"])
def test_undecodable_compressed_raises_badframe(data):
    with pytest.raises(convert.BadFrame):
        convert.compressed_to_array(CompressedImage(format="png", data=data), BRIDGE)


def test_code_to_msg_keeps_every_field():
    corners = np.array([[10.5, 20.0], [110.0, 21.0], [111.0, 120.5], [9.0, 119.0]])
    code = QRCode(data=b"\x00\xffbin", text="\x00\ufffdbin", corners=corners, inverted=True, mirrored=True,
                  module_size=4.5, size=25)
    m = convert.code_to_msg(code)
    assert bytes(m.data) == b"\x00\xffbin" and m.text == "\x00\ufffdbin"
    assert [(p.x, p.y, p.z) for p in m.corners] == [(x, y, 0.0) for x, y in corners]
    assert (m.center.x, m.center.y) == tuple(code.center)
    assert m.inverted and m.mirrored and m.module_size == 4.5 and m.version == 2
    assert not m.pose_valid and m.pose.pose.orientation.w == 1.0 and m.child_frame_id == ""
