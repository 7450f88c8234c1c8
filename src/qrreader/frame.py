"""The state of one decode(): the frame's and each pass's, handed to the stages that read candidates."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .budget import ZBarBudget
from .finders import FinderPatterns
from .geometry import inside, inside_many
from .image import stretch_contrast, unsharp
from .probes import finder_like
from .stats import FrameStats
from .zbar import ZBar


# a pattern inside a read code at under this share of its module belongs to a code inside it (a "double QR":
# zxing-cpp's qrcode-2/16.webp, test_reader.py), not to the code read
_OWN_MODULE = 0.5


def covered(code, centres: np.ndarray, modules: np.ndarray) -> np.ndarray:
    """Which patterns (centres and modules in frame pixels) a read code covers: inside it, at its scale."""
    return inside_many(code.corners, centres) & (modules >= _OWN_MODULE * code.module_size)


@dataclass
class Frame:
    """One frame being read: its (contrast-stretched) grey image, what was read so far, the ZBar budget."""
    grey: np.ndarray
    zbar: ZBar
    budget: ZBarBudget
    stats: FrameStats = field(default_factory=FrameStats)
    found: list = field(default_factory=list)          # QRCode, in the order read
    relocate: list = field(default_factory=list)       # tracked codes (of found) the first pass may relocate (tracking.py)
    relocations: dict = field(default_factory=dict)    # index in relocate -> triplets tried on it (-1: relocated)
    misses: Optional[list] = None                      # the last frame's triplets that failed (tracking.Miss; track)
    missed: list = field(default_factory=list)         # this frame's, for the next
    candidates: list = field(default_factory=list)     # every located Quad tried (Reader.last_candidates)
    templates: dict = field(default_factory=dict)      # finder_near's drawn templates, for this frame only
    crops: dict = field(default_factory=dict)          # the crops made for ZBar, by quad (renderings.render)
    sharpened: bool = False                            # ReaderOptions.sharpened_guess
    bent: bool = False                                 # ReaderOptions.bent_grid
    deblur: bool = False                               # ReaderOptions.deblurred_grid
    decoder: str = "grid"                              # ReaderOptions.decoder
    grid_grey: Optional[np.ndarray] = None             # what the grids sample, when not grey (sharpened_view)
    _sharp: Optional[np.ndarray] = None                # the grey image unsharp-masked, once made
    _clipped: Optional[np.ndarray] = None              # the grey image clipped (clipped_view), once made

    def accept(self, code, ps: Optional["PassState"] = None) -> bool:
        """Add a code read to `found` (and cover its patterns in the pass, ps) unless it is one read already: the
        same payload with its centre inside that code's corners (test_reader.py: a second read of one code).
        Whether it was added."""
        if any(c.data == code.data and inside(c.corners, code.center) for c in self.found):
            return False
        self.found.append(code)
        if ps is not None:
            ps.cover(code)
        return True

    def sharpened_view(self, sigma: float) -> "Frame":
        """This frame with its grey image unsharp-masked (image.unsharp), sharing what was read and the budget.
        Its grids sample the grey before the mask (grid_grey): they take blur out of their own samples
        (rectify.best_dark), and the mask's overshoot misled them (blurred/image045, test_deblur.py)."""
        if self._sharp is None:
            self._sharp = unsharp(self.grey, sigma)
        # the view's own caches
        return dataclasses.replace(self, grey=self._sharp, grid_grey=self.grey, _sharp=None, _clipped=None)

    def clipped_view(self, level: int) -> "Frame":
        """This frame with its grey levels above `level` set to it and stretched again (image.stretch_contrast: a
        dark frame's code gets the full range), sharing what was read and the budget."""
        if self._clipped is None:
            self._clipped = stretch_contrast(np.minimum(self.grey, np.uint8(level)))
        return dataclasses.replace(self, grey=self._clipped, grid_grey=None, _sharp=None, _clipped=None)


@dataclass
class PassState:
    """One threshold pass: its image (`small`, the frame at 1/scale), the thresholded image and the finder
    patterns found in it, their centres in frame pixels, and the patterns that codes read have used."""
    small: np.ndarray
    dark: np.ndarray
    fp: FinderPatterns
    scale: float
    centres: np.ndarray
    used: set = field(default_factory=set)
    tracked: Optional[np.ndarray] = None   # per pattern: the index in Frame.relocate of the tracked code it is in, or -1
    _like: dict = field(default_factory=dict)

    def finder_like(self, k: int) -> bool:
        """probes.finder_like of pattern k, asked at most once a pass (lost-finder pairs, then left-overs)."""
        if k not in self._like:
            fp = self.fp
            self._like[k] = finder_like(self.small, self.dark, (fp.x[k], fp.y[k]), float(fp.module[k]), int(fp.pol[k]))
        return self._like[k]

    def cover(self, code) -> None:
        """Mark the patterns a code read covers as used (not necessarily its triplet's: guesses.code_order)."""
        self.used |= set(np.nonzero(covered(code, self.centres, self.fp.module * self.scale))[0].tolist())

    def left_over(self) -> list:
        """Indices of the patterns that no code read has used."""
        return [i for i in range(len(self.fp)) if i not in self.used]
