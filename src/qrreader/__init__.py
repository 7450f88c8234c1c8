"""qrreader: find and read every QR code in a frame.

    >>> import qrreader
    >>> reader = qrreader.Reader(backend="auto")   # "opencl" | "numpy" | "auto"
    >>> codes = reader.decode(image)              # HxW uint8 grey, HxWx3 BGR, HxWx4 BGRA
    >>> codes[0].text, codes[0].data, codes[0].corners

The core library never imports ROS; qrreader.ros holds the ROS adapters.
"""
from .errors import BackendError, ImageFormatError, QRReaderError
from .result import QRCode
from .reader import Reader, decode

__all__ = ["Reader", "decode", "QRCode", "QRReaderError", "ImageFormatError", "BackendError"]
__version__ = "0.1.0"
