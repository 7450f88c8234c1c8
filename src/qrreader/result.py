"""The result type: one decoded QR code."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
            self.center = _diagonal_intersection(self.corners)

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


def _diagonal_intersection(c: np.ndarray) -> np.ndarray:
    """Centre of a quad: intersection of TL-BR and TR-BL (mean of corners when degenerate)."""
    p, r = c[0], c[2] - c[0]
    q, s = c[1], c[3] - c[1]
    den = r[0] * s[1] - r[1] * s[0]
    if abs(den) < 1e-9:
        return c.mean(axis=0)
    t = ((q[0] - p[0]) * s[1] - (q[1] - p[1]) * s[0]) / den
    return p + t * r
