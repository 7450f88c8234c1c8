"""The result type: one decoded QR code."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import diagonal_intersection


@dataclass
class QRCode:
    """One QR code read from a frame.

    corners: float64 array (4, 2), image pixels (x, y), in the code's own order
    top-left, top-right, bottom-right, bottom-left (top-left = the corner of the
    finder pattern that is diagonal to the missing one).
    """

    data: bytes                      # exact payload bytes (ZBar binary mode)
    text: str                        # payload as text (ZBar's charset handling; invalid bytes replaced)
    corners: np.ndarray              # (4, 2) float64
    inverted: bool = False           # light modules on a dark background
    mirrored: bool = False           # the code was read from its mirror image
    module_size: float = 0.0         # mean module size in pixels
    size: int = 0                    # estimated modules per side (21, 25, ... 177); 0 when unknown
    center: np.ndarray = field(default=None)  # (2,) float64, intersection of the diagonals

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
        }

