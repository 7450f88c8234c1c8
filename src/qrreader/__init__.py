"""qrreader: find and read every QR code in a frame.

    >>> import qrreader
    >>> reader = qrreader.Reader(backend="auto")   # "auto" | "cpu" | "opencl" | "numpy"
    >>> codes = reader.decode(image)              # HxW uint8 grey, HxWx3 BGR, HxWx4 BGRA
    >>> codes[0].text, codes[0].data, codes[0].corners

The core library never imports ROS; qrreader.ros holds the ROS adapters.
"""
from .errors import BackendError, GridDecodeError, ImageFormatError, QRReaderError
from .result import QRCode
from .reader import Reader, decode
from .warmup import warm_up

__all__ = ["Reader", "decode", "warm_up", "QRCode", "QRReaderError", "ImageFormatError", "BackendError",
           "GridDecodeError"]
__version__ = "0.2.0"
