"""sensor_msgs images -> numpy arrays the reader accepts; qrreader.QRCode -> qrreader/QRCode messages."""
from __future__ import annotations

import cv2
import numpy as np
from cv_bridge import CvBridge, CvBridgeError
from geometry_msgs.msg import Point

from qrreader.msg import QRCode as QRCodeMsg
from qrreader.msg import QRCodeArray


class BadFrame(ValueError):
    """The message cannot be turned into an image (unknown encoding, wrong data length, undecodable)."""


_GREY = ("mono8", "8UC1")
_GREY16 = ("mono16", "16UC1")


def image_to_array(msg, bridge: CvBridge) -> np.ndarray:
    """sensor_msgs/Image -> HxW uint8 grey or HxWx3 uint8 BGR (colour encodings through cv_bridge)."""
    try:
        dtype, channels = bridge.encoding_to_dtype_with_channels(msg.encoding)
    except (CvBridgeError, TypeError) as exc:
        raise BadFrame(f"unsupported encoding {msg.encoding!r}") from exc
    row = msg.width * channels * np.dtype(dtype).itemsize
    if msg.width == 0 or msg.height == 0 or msg.step < row or len(msg.data) != msg.step * msg.height:
        raise BadFrame(f"{msg.width}x{msg.height} {msg.encoding}: step {msg.step}, {len(msg.data)} data bytes "
                       f"(need step >= {row} and step * height bytes)")
    if msg.step != row:
        # Debian's cv_bridge ignores step: drop the row padding first.
        padded = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)
        msg = _copy_with_data(msg, padded[:, :row].tobytes(), row)
    try:
        if msg.encoding in _GREY:
            return bridge.imgmsg_to_cv2(msg, "passthrough")
        if msg.encoding in _GREY16:
            return scale16(bridge.imgmsg_to_cv2(msg, "passthrough"))  # passthrough fixes the byte order
        # rgb8/rgba8/bgra8/bayer/yuv422 ... -> bgr8 (channel order swapped where needed, alpha dropped)
        return bridge.imgmsg_to_cv2(msg, "bgr8")
    except (CvBridgeError, TypeError, ValueError) as exc:
        raise BadFrame(f"cv_bridge cannot convert {msg.encoding!r} to an 8-bit image: {exc}") from exc


def compressed_to_array(msg, bridge: CvBridge) -> np.ndarray:
    """sensor_msgs/CompressedImage (jpeg, png, ...) -> HxW grey, HxWx3 BGR or HxWx4 BGRA, uint8."""
    if len(msg.data) == 0:
        raise BadFrame("empty CompressedImage")
    try:
        image = bridge.compressed_imgmsg_to_cv2(msg, "passthrough")
    except (CvBridgeError, cv2.error) as exc:
        raise BadFrame(f"cannot decode {msg.format!r} image: {exc}") from exc
    if image is None:  # cv2.imdecode returns None on bad data
        raise BadFrame(f"cannot decode {len(msg.data)} bytes of {msg.format!r} image")
    if image.dtype == np.uint16:  # 16-bit PNG
        return scale16(image)
    return image


def scale16(image: np.ndarray) -> np.ndarray:
    """16-bit grey -> 8 bit, stretched from the frame's min..max: cameras often fill only 10-12 of 16 bits."""
    image = np.ascontiguousarray(image, dtype=np.uint16)
    return cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX, dtype=cv2.CV_8U)


def code_to_msg(code) -> QRCodeMsg:
    m = QRCodeMsg()
    m.text = code.text
    m.data = bytes(code.data)
    m.corners = [Point(float(x), float(y), 0.0) for x, y in np.asarray(code.corners).reshape(4, 2)]
    m.center = Point(float(code.center[0]), float(code.center[1]), 0.0)
    m.inverted = bool(code.inverted)
    m.mirrored = bool(code.mirrored)
    m.module_size = float(code.module_size)
    m.version = int(code.version)
    m.pose_valid = False
    m.pose.pose.orientation.w = 1.0  # identity, not the invalid all-zero quaternion
    return m


def codes_to_msg(codes, header) -> QRCodeArray:
    out = QRCodeArray()
    out.header.stamp = header.stamp
    out.header.frame_id = header.frame_id
    out.codes = [code_to_msg(c) for c in codes]
    return out


def _copy_with_data(msg, data: bytes, step: int):
    out = type(msg)()
    out.header, out.height, out.width = msg.header, msg.height, msg.width
    out.encoding, out.is_bigendian = msg.encoding, msg.is_bigendian
    out.step, out.data = step, data
    return out
