"""A decoder of sampled QR code module grids (ISO/IEC 18004): an N x N grid of dark modules -> the payload.

    >>> from qrreader.qr import decode_grid
    >>> got = decode_grid(dark)          # (N, N) bool, True where dark; N = 21, 25, ..., 177
    >>> got.data, got.text, got.version, got.level, got.errors

Modules: layout.py (where function patterns, format/version information and data bits are), bch.py (format and
version information), blocks.py (error-correction blocks), rs.py (Reed-Solomon, compiled), segments.py (the bit
stream's segments, compiled), text.py (bytes and text), decode.py (the steps in order).
"""
from .decode import Decoded, StructuredAppend, decode_grid, read_grid

__all__ = ["decode_grid", "read_grid", "Decoded", "StructuredAppend"]
