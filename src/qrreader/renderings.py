"""The renderings of a located code (stage 6's dispatcher): module grids sampled from the frame, and crops of it.

A grid ("plaingrid": sampled through the quad's homography; "grid": the same registered on the function patterns;
"sharpgrid": the fourth corner moved to where the samples are sharpest; "bentgrid": through a grid that bends to
its patterns, bent_grid.py) is a size x size array of dark modules that
the grid decoder reads (qr/). A crop ("crop": the homography crop; "binarized": it adaptively thresholded;
"sharpened": it unsharp-masked) is a picture for ZBar. With ReaderOptions.decoder="zbar" the grids are drawn as
clean pictures for ZBar too (rectify.draw_grid), the thesis's route.
"""
from __future__ import annotations

from typing import Optional

import cv2
import numpy as np

from . import sampling as S
from .bent_grid import bent_dark
from .image import unsharp
from .rectify import GRID_PPM, PX_PER_MODULE, draw_grid, rectify, sample_grid

GRIDS = ("grid", "plaingrid", "sharpgrid", "bentgrid")   # the module grids (the others are crops of the frame)
SHARP_SPAN = 1.5     # sharpgrid: the fourth corner searched this many modules along each edge (docs/tuning.md)


def grid_of(grey: np.ndarray, corners: np.ndarray, size: int, pol: int, how: str, stop=None,
            deblur: bool = True, accept=None):
    """(the module grid of a located code: size x size bool, True where a module is dark in the code's own terms,
    light-on-dark codes included; the corners it was sampled through, registered for "grid") for how in GRIDS;
    None when a bent grid's patterns do not fit it or stop (the frame's deadline, asked during the searches that
    take up to ~20 ms on a version 40 code) ended it. accept: rectify.sample_grid's, for the registered grid."""
    if how == "bentgrid":
        dark = bent_dark(grey, corners, size, pol, stop, deblur)
        return None if dark is None else (dark, np.asarray(corners, np.float64))
    if how == "sharpgrid":
        # the fourth corner where the samples are sharpest: the function patterns see nothing of it in a version 1
        # code, and too little in the others, where ZBar still read the crop (docs/tuning.md, "Grid decoder")
        corners = S.sharpest_fourth(grey, np.ascontiguousarray(corners, np.float64), size, SHARP_SPAN, 0.5)
    return sample_grid(grey, corners, size, bool(pol), register=how == "grid", stop=stop, deblur=deblur,
                       accept=accept)


def render_ppm(how: str) -> int:
    """Pixels a module of a rendering for ZBar: the drawn grids GRID_PPM, the crops PX_PER_MODULE."""
    return GRID_PPM if how in GRIDS else PX_PER_MODULE


def render(grey: np.ndarray, corners: np.ndarray, size: int, pol: int, how: str, stop=None,
           deblur: bool = True, crops: Optional[dict] = None) -> Optional[np.ndarray]:
    """One rendering of a located code as a picture for ZBar, dark modules on light: a crop, or a grid (grid_of)
    drawn clean with the function patterns as the standard has them. The code's corners lie QUIET modules in from
    the picture's corners, at render_ppm(how) px a module; None where grid_of gives none. crops: a dict that keeps
    the frame's crops by quad, for its other crop renderings (the binarized crop follows the plain one)."""
    if how in GRIDS:
        got = grid_of(grey, corners, size, pol, how, stop, deblur)
        return None if got is None else draw_grid(got[0], size)
    key = (np.asarray(corners, np.float64).tobytes(), size, pol)
    kept = None if crops is None else crops.get(key)
    if kept is not None and kept[0] is grey:
        crop = kept[1]
    else:
        crop = rectify(grey, corners, size, background=0 if pol else 255)
        if pol:
            crop = 255 - crop
        crop.flags.writeable = False
        if crops is not None:
            crops[key] = (grey, crop)
    if how == "binarized":
        block = 2 * (3 * PX_PER_MODULE) + 1
        crop = cv2.adaptiveThreshold(crop, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, block, 5)
    elif how == "sharpened":
        # unsharp mask, half a module's sigma: a blurred code's module edges steep enough for ZBar's scanner
        crop = unsharp(crop, 0.5 * PX_PER_MODULE)
    return crop
