"""The result type: one decoded QR code."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .geometry import diagonal_intersection
from .qr.decode import StructuredAppend


@dataclass
class QRCode:
    """One QR code read from a frame.

    corners: float64 array (4, 2), image pixels (x, y), in the code's own order
    top-left, top-right, bottom-right, bottom-left (top-left = the corner of the
    finder pattern that is diagonal to the missing one).
    """

    data: bytes                      # exact payload bytes (qr/text.py's rules)
    text: str                        # payload as text (ECI, Shift-JIS, UTF-8 as ZBar reads them; never raises)
    corners: np.ndarray              # (4, 2) float64
    inverted: bool = False           # light modules on a dark background
    mirrored: bool = False           # the code was read from its mirror image
    module_size: float = 0.0         # mean module size in pixels
    size: int = 0                    # estimated modules per side (21, 25, ... 177); 0 when unknown
    center: np.ndarray = field(default=None)  # (2,) float64, intersection of the diagonals
    level: str = ""                  # error correction "L", "M", "Q", "H" ("" when ZBar read it)
    mask: int = -1                   # data mask 0..7 (-1 when ZBar read it)
    errors: int = -1                 # codewords Reed-Solomon corrected (-1 when ZBar read it)
    structured_append: Optional[StructuredAppend] = None   # (index, total, parity) of a structured-append part

    def __post_init__(self):
        self.corners = np.asarray(self.corners, dtype=np.float64).reshape(4, 2)
        if self.center is None:
            self.center = diagonal_intersection(self.corners)

    @property
    def version(self) -> int:
        """QR version estimated from the module count (0 when unknown)."""
        return (self.size - 17) // 4 if self.size >= 21 else 0

    def to_dict(self) -> dict:
        return {
            "text": self.text,
            "data_hex": self.data.hex(),
            "corners": [[round(float(x), 2), round(float(y), 2)] for x, y in self.corners],
            "center": [round(float(self.center[0]), 2), round(float(self.center[1]), 2)],
            "inverted": bool(self.inverted),
            "mirrored": bool(self.mirrored),
            "module_size": round(float(self.module_size), 3),
            "version": self.version,
            "level": self.level,
            "errors": self.errors,
            "structured_append": None if self.structured_append is None else [
                self.structured_append.index, self.structured_append.total, self.structured_append.parity],
        }

