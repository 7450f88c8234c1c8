"""Corners of a code (stage 5).

The three outer corners: from each finder centre, scan outward along the diagonal towards the estimated
corner (3.5 modules along both code axes) through centre block, light ring and dark ring; the corner is
where the dark ring is left. The fourth corner (thesis 4.1.6): start from the parallelogram estimate
TR + BL - TL, move it along one code axis at a time, sample the border line from the neighbouring corner to
it with Bresenham's algorithm, and keep the position where the share of dark modules under the line drops
most (the last row/column of modules -> quiet zone).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, List, Sequence, Union

import cv2
import numpy as np

from . import rings
from .finders import FinderPatterns, chord_module
from .geometry import from_modules, intersect, module_square
from .grouping import Triplet
from .jit import njit
from .templates import ALIGNMENT_CELLS, draw_pattern, match_near


@dataclass
class Quad:
    corners: np.ndarray     # (4, 2) TL, TR, BR, BL outer corners, image px
    size: int               # estimated modules per side
    module: float           # module size, px
    pol: int                # 0 normal, 1 inverted
    finders: tuple          # (tl, tr, bl) indices into the FinderPatterns
    # other guesses of the fourth corner: (2,) image points, or a function that makes them when first asked
    alternatives: Union[Sequence[np.ndarray], Callable[[], Sequence[np.ndarray]], None] = None

    def other_fourths(self) -> List[np.ndarray]:
        """The other guesses of the fourth corner (made now when the quad holds a function for them)."""
        a = self.alternatives
        if callable(a):
            a = self.alternatives = a()
        return list(a or [])

    def scaled(self, f: float) -> "Quad":
        """The quad in pixels of an image f times larger (pixel edges scale with the image)."""
        return Quad(self.corners * f, self.size, self.module * f, self.pol, self.finders,
                    lambda: [a * f for a in self.other_fourths()])

    def with_fourth(self, br: np.ndarray) -> "Quad":
        c = self.corners.copy()
        c[2] = br
        return Quad(c, self.size, self.module, self.pol, self.finders, [])


def bresenham(x0: int, y0: int, x1: int, y1: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of the line (x0, y0)-(x1, y1) by Bresenham's algorithm, in closed form (vectorized): step
    one pixel along the major axis; the minor coordinate is the one the error term selects."""
    dx, dy = x1 - x0, y1 - y0
    n = max(abs(dx), abs(dy))
    if n == 0:
        return np.array([x0]), np.array([y0])
    i = np.arange(n + 1)
    if abs(dx) >= abs(dy):
        xs = x0 + np.sign(dx) * i
        ys = y0 + np.sign(dy) * ((2 * i * abs(dy) + abs(dx)) // (2 * abs(dx)))
    else:
        ys = y0 + np.sign(dy) * i
        xs = x0 + np.sign(dx) * ((2 * i * abs(dx) + abs(dy)) // (2 * abs(dy)))
    return xs, ys


@njit
def line_means(dark, a, b, pol):
    """Share of dark code modules on each of the lines a[i] -> b[i] (int64 (L, 2) arrays), every line's pixels
    those of bresenham()'s closed form, pixels outside the image light (test_corners.py: the NumPy original)."""
    h, w = dark.shape
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        dx, dy = b[i, 0] - a[i, 0], b[i, 1] - a[i, 1]
        adx, ady = abs(dx), abs(dy)
        n = max(adx, ady)
        major, minor = max(n, 1), min(adx, ady)
        sx, sy = np.sign(dx), np.sign(dy)
        s = 0
        step, rest = 0, major           # step = (2 k minor + major) // (2 major), kept without a division
        for k in range(n + 1):
            if rest >= 2 * major:       # minor <= major: it passes 2 major at most once a pixel
                step += 1
                rest -= 2 * major
            if adx >= ady:
                x, y = a[i, 0] + sx * k, a[i, 1] + sy * step
            else:
                x, y = a[i, 0] + sx * step, a[i, 1] + sy * k
            if 0 <= x < w and 0 <= y < h:
                s += dark[y, x] ^ pol
            rest += 2 * minor
        out[i] = s / (n + 1)
    return out


def _sample(dark: np.ndarray, xs: np.ndarray, ys: np.ndarray, pol: int) -> np.ndarray:
    """Module colour (1 = dark module of the code) at pixels; outside the image counts as light."""
    h, w = dark.shape
    inside = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    v = np.zeros(len(xs), np.uint8)
    v[inside] = dark[ys[inside], xs[inside]] ^ pol
    v[~inside] = 0
    return v


def _outer_corner(dark, centre, estimate, pol) -> np.ndarray:
    """Scan from a finder centre towards its estimated outer corner; return the refined corner."""
    d = estimate - centre
    dist = float(np.hypot(*d))
    if dist < 2:
        return estimate
    end = centre + d * 2.0
    xs, ys = bresenham(int(round(centre[0])), int(round(centre[1])), int(round(end[0])), int(round(end[1])))
    v = _sample(dark, xs, ys, pol)
    # centre block (1) -> light ring (0) -> dark ring (1) -> outside (0)
    k0 = np.argmax(v == 0)
    if v[k0] != 0:
        return estimate
    k1 = k0 + np.argmax(v[k0:] == 1)
    if v[k1] != 1:
        return estimate
    k2 = k1 + np.argmax(v[k1:] == 0)
    if v[k2] != 0:
        return estimate
    frac = (k2 - 0.5) / max(len(v) - 1, 1)
    t = frac * 2.0                                 # in units of the estimate distance
    if not (0.6 <= t <= 1.6):
        return estimate
    return centre + d * t


_RUNS_DISAGREE = 1.2    # leg counts from the runs this far apart: count them on the finders' chords


def ring_corners(dark, centre, m, uh, vh, pol, check_only=False):
    """Outer corners of a finder pattern from its dark ring: the ring's pixels (one connected component,
    found from the centre along the code's u axis, 2.5..3.5 modules out) that reach furthest along the
    four diagonals (-u-v, +u-v, +u+v, -u+v). Perspective keeps these extremes at the corners where a
    ray from the centre would exit the ring's side; then a straight line through the ring's outer boundary along
    each side (its middle part, between the rough corners), the corners where adjacent sides meet: sub-pixel, and
    true to the finder's own edges under perspective and rotation (rings.py, compiled). None when the ring is not a
    clean component (check_only: True when it is, and nothing else computed); (corners, None) when the sides
    could not be fitted; else (corners, sides: (point, direction) each, top, right, bottom, left)."""
    status, corners, sides = rings.ring(dark, float(centre[0]), float(centre[1]), float(m), float(uh[0]),
                                        float(uh[1]), float(vh[0]), float(vh[1]), int(pol), bool(check_only))
    if status == rings.NONE:
        return None
    if status == rings.CLEAN:
        return True
    out = list(corners)
    if status == rings.ROUGH:
        return out, None
    return out, [(sides[k, :2].copy(), sides[k, 2:].copy()) for k in range(4)]


def _border_search(dark, pivot, p0, axis, pol, span, step=0.25, skip=0.0):
    """Move p0 along axis (one module vector) over [-span, span] modules; return the offset (modules) at
    which the dark share of the line pivot->p drops most when moving outward."""
    offs = np.arange(-span, span + step / 2, step)
    p = p0[None, :] + offs[:, None] * axis[None, :]
    q0 = pivot[None, :] + skip * (p - pivot[None, :])
    fr = line_means(dark, np.rint(q0).astype(np.int64), np.rint(p).astype(np.int64), int(pol))
    drop = fr[:-1] - fr[1:]
    k = int(np.argmax(drop))
    if drop[k] <= 0.05:
        return 0.0
    return float(offs[k] + step / 2)


def snap_size(modules_between_centres: float) -> int:
    """Modules per side (21, 25, ..., 177) nearest to a finder-centre distance in modules (= size - 7)."""
    k = int(round((modules_between_centres + 7 - 17) / 4.0))
    return 17 + 4 * min(max(k, 1), 40)


def locate(dark: np.ndarray, fp: FinderPatterns, t: Triplet) -> Quad:
    tl, tr, bl = t.tl, t.tr, t.bl
    pol = int(fp.pol[tl])
    A = np.array([fp.x[tl], fp.y[tl]])
    B = np.array([fp.x[tr], fp.y[tr]])
    C = np.array([fp.x[bl], fp.y[bl]])
    u, v = B - A, C - A
    # modules between the finder centres along each leg, with each finder's module size along it
    mu_len = 0.5 * (fp.module_along(tl, u) + fp.module_along(tr, u))
    mv_len = 0.5 * (fp.module_along(tl, v) + fp.module_along(bl, v))
    nu, nv = np.hypot(*u) / max(mu_len, 1e-6), np.hypot(*v) / max(mv_len, 1e-6)
    if max(nu, nv) > _RUNS_DISAGREE * min(nu, nv):
        # both legs are size - 7 modules: the run model misjudged a diagonal foreshortening, the chords do not
        ms = [chord_module(dark, fp.x[i], fp.y[i], d, pol, fp.module[i])
              for i, d in ((tl, u), (tr, u), (tl, v), (bl, v))]
        if None not in ms:
            nu, nv = np.hypot(*u) / (0.5 * (ms[0] + ms[1])), np.hypot(*v) / (0.5 * (ms[2] + ms[3]))
    between = 0.5 * (nu + nv)
    size = snap_size(between)
    n = size - 7
    mu, mv = u / n, v / n
    # each finder's own module size: under perspective the three differ
    uh, vh = u / np.hypot(*u), v / np.hypot(*v)
    m_tl, m_tr, m_bl = (0.5 * float(fp.module_along(i, u) + fp.module_along(i, v)) for i in (tl, tr, bl))
    ring_tl = ring_corners(dark, A, m_tl, uh, vh, pol)
    ring_tr = ring_corners(dark, B, m_tr, uh, vh, pol)
    ring_bl = ring_corners(dark, C, m_bl, uh, vh, pol)
    c_tl = ring_tl[0][0] if ring_tl else _outer_corner(dark, A, A - 3.5 * m_tl * (uh + vh), pol)
    c_tr = ring_tr[0][1] if ring_tr else _outer_corner(dark, B, B + 3.5 * m_tr * (uh - vh), pol)
    c_bl = ring_bl[0][3] if ring_bl else _outer_corner(dark, C, C + 3.5 * m_bl * (vh - uh), pol)
    # fourth corner. Start: where the right edge of the TR finder and the bottom edge of the BL finder
    # meet, which follows perspective; the parallelogram TR + BL - TL when those edges are implausible.
    p_par = c_tr + c_bl - c_tl
    if ring_tr and ring_tr[1] and ring_bl and ring_bl[1]:
        right, bottom = ring_tr[1][1], ring_bl[1][2]
        p_edges = intersect(right[0], right[1], bottom[0], bottom[1])
    else:
        tr2 = ring_tr[0][2] if ring_tr else _outer_corner(dark, B, B + 3.5 * m_tr * (uh + vh), pol)
        bl2 = ring_bl[0][2] if ring_bl else _outer_corner(dark, C, C + 3.5 * m_bl * (uh + vh), pol)
        p_edges = intersect(c_tr, tr2 - c_tr, c_bl, bl2 - c_bl)
    use_edges = p_edges is not None and np.hypot(*(p_edges - p_par)) <= 1.0 * n * np.hypot(*mu)
    span = max(2.0, 0.1 * n)
    skip = 7.0 / size          # the part of the border beside the finder pattern does not move the edge

    def searched(p):
        """Move it along each axis in turn to where the border lines leave the code (thesis 4.1.6)."""
        a = _border_search(dark, c_tr, p, mu, pol, span, skip=skip)
        p = p + a * mu
        b = _border_search(dark, c_bl, p, mv, pol, span, skip=skip)
        p = p + b * mv
        a = _border_search(dark, c_tr, p, mu, pol, min(span, 2.0), skip=skip)
        return p + a * mu

    # a version 1 grid's registration does not move the fourth corner (rectify.sample_modules), so its
    # guesses are kept half a module apart, not one (zxing-cpp qrcode-2/#1086 at 90 and 180 degrees)
    apart = (0.5 if size < 25 else 1.0) * np.hypot(*mu)

    def others(first):
        """The next guesses, each `apart` or more from the ones before: computed only when the first
        quad does not decode (most codes read at once)."""
        out = []
        for q in ([searched(p_edges)] if use_edges else []) + [searched(p_par), p_par]:
            if all(np.hypot(*(q - r)) > apart for r in [first] + out):
                out.append(q)
        return out

    # the edge intersection itself comes first when there is one: on a flat code it is exact, while the
    # search can be pulled in by a sparse last row or column
    p = p_edges if use_edges else searched(p_par)
    corners = np.array([c_tl, c_tr, p, c_bl], dtype=np.float64)
    module = float(np.mean([np.hypot(*(c_tr - c_tl)), np.hypot(*(c_bl - c_tl))]) / size)
    first = p
    return Quad(corners, size, module, pol, (tl, tr, bl), lambda: others(first))


def alignment_quad(grey: np.ndarray, quad: Quad, centres: np.ndarray):
    """zxing's way for version 2 and up: find the bottom-right alignment pattern near where the quad
    puts it (template match within +-4 modules), and take the homography through the three finder
    centres and the alignment centre instead of the four outer corners. It follows perspective and mild
    curvature better than the corners, which sit on the code's (bent) edges. Returns a Quad or None."""
    n = quad.size
    if n < 25:
        return None
    try:
        h0 = from_modules(quad.corners, n)
    except cv2.error:
        return None
    pred = cv2.perspectiveTransform(np.array([[[n - 6.5, n - 6.5]]], np.float32), h0)[0, 0]
    m = quad.module
    if m < 1.0:
        return None
    u = quad.corners[1] - quad.corners[0]
    tmpl = draw_pattern(ALIGNMENT_CELLS, m, float(np.arctan2(u[1], u[0])), quad.pol)
    match = match_near(grey, tmpl, pred, int(np.ceil(4 * m + tmpl.shape[0] / 2)))
    if match is None or match[2] < 0.3:
        return None
    ax = match[0] + tmpl.shape[1] / 2.0
    ay = match[1] + tmpl.shape[0] / 2.0
    mod = np.array([[3.5, 3.5], [n - 3.5, 3.5], [3.5, n - 3.5], [n - 6.5, n - 6.5]], np.float32)
    img = np.array([centres[0], centres[1], centres[2], [ax, ay]], np.float32)
    try:
        h1 = cv2.getPerspectiveTransform(mod, img)
    except cv2.error:
        return None
    corners = cv2.perspectiveTransform(module_square(n).reshape(-1, 1, 2), h1).reshape(4, 2).astype(np.float64)
    if not np.all(np.isfinite(corners)):
        return None
    return Quad(corners, n, quad.module, quad.pol, quad.finders, [])
