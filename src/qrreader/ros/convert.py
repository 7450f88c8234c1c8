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
_COLOUR16 = {"bgr16": cv2.COLOR_BGR2GRAY, "rgb16": cv2.COLOR_RGB2GRAY, "bgra16": cv2.COLOR_BGRA2GRAY,
             "rgba16": cv2.COLOR_RGBA2GRAY}
_BAYER16 = ("bayer_rggb16", "bayer_bggr16", "bayer_gbrg16", "bayer_grbg16")
_FLOAT = ("32FC1", "64FC1")
_OPENCV8 = ("8UC3", "8UC4")      # OpenCV's own channel order: BGR, BGRA
_BGR8 = ("bgr8",)                 # already what the reader takes: a view of the data, no cv_bridge copy
# 4:2:2 YUV, two bytes per pixel: the offset of Y in each pair. ROS calls UYVY "yuv422" and YUYV
# "yuv422_yuy2"; drivers also write the FOURCC names. Y is the luma itself: no colour round trip.
_YUV422 = {"yuv422": 1, "uyvy": 1, "yuv422_yuy2": 0, "yuyv": 0, "yuy2": 0}


def _layout(encoding: str, bridge: CvBridge):
    """(bytes per channel, channels) of an encoding; BadFrame when it is not one we can read."""
    if encoding.lower() in _YUV422:
        return 1, 2
    try:
        dtype, channels = bridge.encoding_to_dtype_with_channels(encoding)
    except (CvBridgeError, TypeError, KeyError, ValueError, RuntimeError) as exc:
        raise BadFrame(f"unsupported encoding {encoding!r}") from exc
    return np.dtype(dtype).itemsize, channels


def image_to_array(msg, bridge: CvBridge) -> np.ndarray:
    """sensor_msgs/Image -> HxW uint8 grey or HxWx3 / HxWx4 uint8 BGR(A); BadFrame when it cannot be read.

    8-bit grey passes through; 16-bit grey, 16-bit colour (turned grey) and float grey are stretched from
    the frame's min..max to 8 bit; yuv422 (UYVY / YUYV) gives its Y plane; 8-bit colour and bayer (16-bit
    bayer after the stretch) go through cv_bridge to bgr8; bgr8 itself (a camera's usual) passes through as a
    read-only view of the message data (cv_bridge would copy the 6 MB of a 1080p frame); 8UC3 / 8UC4 are
    taken as BGR / BGRA.
    is_bigendian and row padding (step > width * pixel size) are honoured.
    """
    encoding = str(msg.encoding)
    itemsize, channels = _layout(encoding, bridge)
    data = msg.data
    if not isinstance(data, (bytes, bytearray)):
        try:
            data = bytes(data)      # a message built in Python may carry a list of ints
        except (TypeError, ValueError) as exc:
            raise BadFrame(f"image data is not bytes: {type(msg.data).__name__}") from exc
    row = msg.width * channels * itemsize
    if msg.width == 0 or msg.height == 0 or msg.step < row or len(data) != msg.step * msg.height:
        raise BadFrame(f"{msg.width}x{msg.height} {encoding}: step {msg.step}, {len(data)} data bytes "
                       f"(need width, height > 0, step >= {row} and step * height bytes)")
    if msg.step != row or data is not msg.data:
        # Debian's cv_bridge ignores step: drop the row padding first.
        padded = np.frombuffer(data, np.uint8).reshape(msg.height, msg.step)
        msg = _copy_with_data(msg, padded[:, :row].tobytes(), row)
    try:
        if encoding.lower() in _YUV422:
            pairs = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width * 2)
            return np.ascontiguousarray(pairs[:, _YUV422[encoding.lower()]::2])
        if encoding in _GREY or encoding in _BGR8:
            return bridge.imgmsg_to_cv2(msg, "passthrough")
        if encoding in _OPENCV8:
            return np.ascontiguousarray(bridge.imgmsg_to_cv2(msg, "passthrough"))
        if encoding in _GREY16:
            return scale16(bridge.imgmsg_to_cv2(msg, "passthrough"))  # passthrough fixes the byte order
        if encoding in _COLOUR16:
            colour = np.ascontiguousarray(bridge.imgmsg_to_cv2(msg, "passthrough"), dtype=np.uint16)
            return scale16(cv2.cvtColor(colour, _COLOUR16[encoding]))
        if encoding in _BAYER16:
            # stretch the raw mosaic (a 12-bit camera would come out nearly black at 16 -> 8 bit), then
            # cv_bridge's 8-bit demosaicing of the same pattern
            mosaic = scale16(bridge.imgmsg_to_cv2(msg, "passthrough"))
            msg = _copy_with_data(msg, mosaic.tobytes(), msg.width, encoding=encoding[:-2] + "8", bigendian=False)
            return bridge.imgmsg_to_cv2(msg, "bgr8")
        if encoding in _FLOAT:
            return scale_float(bridge.imgmsg_to_cv2(msg, "passthrough"))
        # rgb8/rgba8/bgra8/bayer 8-bit ... -> bgr8 (channel order swapped where needed, alpha dropped)
        return bridge.imgmsg_to_cv2(msg, "bgr8")
    except (CvBridgeError, TypeError, ValueError, cv2.error) as exc:
        raise BadFrame(f"cannot convert {encoding!r} to an 8-bit image: {exc}") from exc


def compressed_to_array(msg, bridge: CvBridge) -> np.ndarray:
    """sensor_msgs/CompressedImage (jpeg, png, ...) -> HxW grey, HxWx3 BGR or HxWx4 BGRA, uint8.

    Data that does not decode (truncated, corrupt, empty, not an image) raises BadFrame; a JPEG with a few
    flipped bits may still decode, to a damaged image that is read like any other. 16-bit images are
    turned grey and stretched like mono16."""
    if len(msg.data) == 0:
        raise BadFrame("empty CompressedImage")
    try:
        image = bridge.compressed_imgmsg_to_cv2(msg, "passthrough")
    except (CvBridgeError, cv2.error, TypeError, ValueError) as exc:
        raise BadFrame(f"cannot decode {msg.format!r} image: {exc}") from exc
    if image is None:  # cv2.imdecode returns None on bad data
        raise BadFrame(f"cannot decode {len(msg.data)} bytes of {msg.format!r} image")
    if image.size == 0:
        raise BadFrame(f"{msg.format!r} image is empty: shape {image.shape}")
    if image.dtype == np.uint16:  # 16-bit PNG
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
        return scale16(image)
    if image.dtype != np.uint8:   # e.g. a float TIFF / EXR
        if image.ndim == 2:
            return scale_float(image)
        raise BadFrame(f"{msg.format!r} image is {image.dtype} with shape {image.shape}: not an 8/16-bit image")
    return image


def scale16(image: np.ndarray) -> np.ndarray:
    """16-bit grey -> 8 bit, stretched from the frame's min..max: cameras often fill only 10-12 of 16 bits."""
    image = np.ascontiguousarray(image, dtype=np.uint16)
    return cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX, dtype=cv2.CV_8U)


def scale_float(image: np.ndarray) -> np.ndarray:
    """Float grey (e.g. a ToF camera's intensity, 32FC1) -> 8 bit, stretched from the finite min..max;
    NaN and +-inf become 0."""
    image = np.asarray(image)
    image = image.astype(np.float64 if image.dtype.itemsize > 4 else np.float32)   # native byte order
    finite = np.isfinite(image)
    out = np.zeros(image.shape, np.uint8)
    if finite.any():
        vals = image[finite]
        lo, hi = float(vals.min()), float(vals.max())
        if hi > lo:
            out[finite] = np.rint((vals - lo) * (255.0 / (hi - lo))).clip(0, 255).astype(np.uint8)
    return out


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


def _copy_with_data(msg, data: bytes, step: int, encoding: str | None = None, bigendian: bool | None = None):
    out = type(msg)()
    out.header, out.height, out.width = msg.header, msg.height, msg.width
    out.encoding = msg.encoding if encoding is None else encoding
    out.is_bigendian = msg.is_bigendian if bigendian is None else bigendian
    out.step, out.data = step, data
    return out
