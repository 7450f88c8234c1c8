"""Typed errors of the library: callers catch QRReaderError (or ValueError for bad input)."""


class QRReaderError(Exception):
    """Base class of every error qrreader raises on purpose."""


class ImageFormatError(QRReaderError, ValueError):
    """The image is not an HxW uint8 grey, HxWx3 BGR or HxWx4 BGRA array (or cannot be converted)."""


class BackendError(QRReaderError, RuntimeError):
    """The requested backend (e.g. OpenCL) is not available or failed."""


class GridDecodeError(QRReaderError, ValueError):
    """A module grid holds no readable QR code (qr.decode_grid): no format information, Reed-Solomon could not
    correct it, or its segments break the standard; the message says which."""
