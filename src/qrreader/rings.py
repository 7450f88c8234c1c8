"""A finder pattern's dark ring and its outer corners (stage 5, compiled; corners.ring_corners is the caller).

The ring is the 8-connected component of dark pixels found from the centre along the code's u axis; its outer
boundary (the component's pixels next to the background outside it, as cv2.findContours' external contour has
them), the boundary pixels reaching furthest along the four diagonals, and a least-squares line (cv2.fitLine's
L2 fit) through each side's middle part. One compiled call per finder instead of a flood fill, a contour, four
line fits and some thirty NumPy calls (test_corners.py compares the fills with cv2.floodFill's).
"""
from __future__ import annotations

import numpy as np

from .jit import njit

RING_STEPS = np.linspace(2.6, 3.4, 9)    # modules out from the centre where the ring's seed is looked for
_DIAG = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
NONE, CLEAN, ROUGH, FITTED = 0, 1, 2, 3   # ring(): no clean ring; (check_only) a clean one; rough corners; fitted


_SHIFT = 20        # a pixel on the fill stacks: y << _SHIFT | x (a window is far under 2^20 px wide): no division


@njit
def _fill(roi, sx, sy, comp):
    """comp = the 8-connected component of roi's 1-pixels containing (sx, sy): (area, left, top, right, bottom).
    Filled a run at a time (a row's maximal run of 1-pixels, marked once; the rows beside it searched over the run
    and a pixel either side): a pixel costs a load and a store, not eight neighbour tests."""
    h, w = roi.shape
    runs = np.empty((h * (w // 2 + 1) + 1, 3), np.int64)    # (y, first x, last x): a row holds at most w/2 + 1
    l, r = sx, sx
    while l > 0 and roi[sy, l - 1] != 0:
        l -= 1
    while r < w - 1 and roi[sy, r + 1] != 0:
        r += 1
    comp[sy, l:r + 1] = 1
    runs[0, 0], runs[0, 1], runs[0, 2] = sy, l, r
    n = 1
    area = r - l + 1
    left, top, right, bottom = l, sy, r, sy
    while n:
        n -= 1
        y, l, r = runs[n, 0], runs[n, 1], runs[n, 2]
        for yy in (y - 1, y + 1):
            if yy < 0 or yy >= h:
                continue
            x, end = max(l - 1, 0), min(r + 1, w - 1)
            while x <= end:
                if roi[yy, x] == 0 or comp[yy, x] != 0:
                    x += 1
                    continue
                a, b = x, x                 # an unmarked run: maximal, since every marked one is
                while a > 0 and roi[yy, a - 1] != 0:
                    a -= 1
                while b < w - 1 and roi[yy, b + 1] != 0:
                    b += 1
                comp[yy, a:b + 1] = 1
                runs[n, 0], runs[n, 1], runs[n, 2] = yy, a, b
                n += 1
                area += b - a + 1
                left, right, top, bottom = min(left, a), max(right, b), min(top, yy), max(bottom, yy)
                x = b + 2
    return area, left, top, right, bottom


@njit(inline="always")
def _background_run(comp, by, bx, out, runs, n, y, x):
    """_outer_boundary's run of background through (x, y) of its box (at bx, by in comp): marked in out, pushed on
    runs at n; (n + 1, the run's last x)."""
    bw = out.shape[1]
    a, b = x, x
    while a > 0 and comp[by + y, bx + a - 1] == 0:
        a -= 1
    while b < bw - 1 and comp[by + y, bx + b + 1] == 0:
        b += 1
    out[y, a:b + 1] = 1
    runs[n, 0], runs[n, 1], runs[n, 2] = y, a, b
    return n + 1, b


@njit
def _outer_boundary(comp, left, top, right, bottom):
    """(ys, xs) of comp's pixels next to the background outside it: 4-connected from beyond the window's edge
    (the pixels around the ring's inner hole are not outside), in raster order. Only comp's bounding box and a
    pixel around it are filled, a run at a time as in _fill: every pixel beyond the box reaches the window's edge
    in a straight line, so the border pixels of the box are outside and the fill inside it is the window's
    (test_corners.py compares the boundary with a cv2.floodFill of the whole window)."""
    h, w = comp.shape
    bx, by = max(left - 1, 0), max(top - 1, 0)
    bw, bh = min(right + 1, w - 1) - bx + 1, min(bottom + 1, h - 1) - by + 1
    out = np.zeros((bh, bw), np.uint8)
    runs = np.empty((bh * (bw // 2 + 1) + 1, 3), np.int64)
    n = 0
    for y in range(bh):
        step = 1 if y == 0 or y == bh - 1 else max(bw - 1, 1)     # the box's border: whole rows, end columns
        for x in range(0, bw, step):
            if comp[by + y, bx + x] == 0 and out[y, x] == 0:
                n, _ = _background_run(comp, by, bx, out, runs, n, y, x)
    while n:
        n -= 1
        y, l, r = runs[n, 0], runs[n, 1], runs[n, 2]
        for yy in (y - 1, y + 1):
            if yy < 0 or yy >= bh:
                continue
            x = l
            while x <= r:
                if comp[by + yy, bx + x] != 0 or out[yy, x] != 0:
                    x += 1
                    continue
                n, b = _background_run(comp, by, bx, out, runs, n, yy, x)
                x = b + 2
    ys = np.empty((bottom - top + 1) * (right - left + 1), np.int64)
    xs = np.empty_like(ys)
    k = 0
    for y in range(top, bottom + 1):
        for x in range(left, right + 1):
            if comp[y, x] == 0:
                continue
            oy, ox = y - by, x - bx
            edge = (y == 0 or x == 0 or y == h - 1 or x == w - 1 or out[oy - 1, ox] or out[oy + 1, ox]
                    or out[oy, ox - 1] or out[oy, ox + 1])
            if edge:
                ys[k] = y
                xs[k] = x
                k += 1
    return ys[:k], xs[:k]


@njit
def _fit_line(px, py, sel):
    """cv2.fitLine(DIST_L2) of the float32 points (px, py)[sel]: (vx, vy, x0, y0) as float32 values."""
    n = 0
    x = y = x2 = y2 = xy = 0.0
    for i in range(len(px)):
        if sel[i]:
            a, b = np.float32(px[i]), np.float32(py[i])
            x += np.float64(a)
            y += np.float64(b)
            x2 += np.float64(a * a)             # float products, double sums: OpenCV's fitLine2D_wods
            y2 += np.float64(b * b)
            xy += np.float64(a * b)
            n += 1
    x /= n
    y /= n
    x2 /= n
    y2 /= n
    xy /= n
    dx2 = x2 - x * x
    dy2 = y2 - y * y
    dxy = xy - x * y
    t = np.float32(np.arctan2(2 * dxy, dx2 - dy2) / 2)
    return np.float32(np.cos(t)), np.float32(np.sin(t)), np.float32(x), np.float32(y)


@njit
def _intersect(p0, p1, d0, d1, q0, q1, e0, e1):
    """geometry.intersect of p + s d and q + t e: (ok, x, y)."""
    den = d0 * e1 - d1 * e0
    if abs(den) < 1e-6 * (np.hypot(d0, d1) * np.hypot(e0, e1) + 1e-12):
        return False, 0.0, 0.0
    s = ((q0 - p0) * e1 - (q1 - p1) * e0) / den
    return True, p0 + s * d0, p1 + s * d1


@njit
def ring(dark, cx, cy, m, ux, uy, vx, vy, pol, check_only):
    """The ring of the finder centred at (cx, cy) (module m px, code axes u, v): (status, corners (4, 2), sides
    (4, 4): a point on each side's edge and its direction). status NONE: no clean ring; CLEAN: a clean one
    (check_only); ROUGH: the extreme pixels only (corners); FITTED: the sides' lines met (corners and sides)."""
    corners = np.zeros((4, 2))
    sides = np.zeros((4, 4))
    h, w = dark.shape
    r = int(np.ceil(6 * m)) + 2
    x0, y0 = max(int(cx) - r, 0), max(int(cy) - r, 0)
    x1, y1 = min(int(cx) + r + 1, w), min(int(cy) + r + 1, h)
    if x1 - x0 < 5 or y1 - y0 < 5:
        return NONE, corners, sides
    rw, rh = x1 - x0, y1 - y0
    roi = np.empty((rh, rw), np.uint8)
    for y in range(rh):
        for x in range(rw):
            roi[y, x] = dark[y0 + y, x0 + x] ^ pol
    sx = sy = -1
    for s in RING_STEPS:
        ix = np.int64(np.rint(cx + (s * m) * ux)) - x0
        iy = np.int64(np.rint(cy + (s * m) * uy)) - y0
        if 0 <= ix < rw and 0 <= iy < rh and roi[iy, ix] != 0:
            sx, sy = ix, iy
            break
    if sx < 0:
        return NONE, corners, sides
    comp = np.zeros((rh, rw), np.uint8)
    area, left, top, right, bottom = _fill(roi, sx, sy, comp)
    if not (8 * m * m <= area <= 45 * m * m):      # the ring is 24 modules^2
        return NONE, corners, sides
    if left == 0 or top == 0 or right == rw - 1 or bottom == rh - 1:
        if not (x0 == 0 or y0 == 0 or x1 == w or y1 == h):
            return NONE, corners, sides            # runs out of the window: merged with other dark
    if check_only:
        return CLEAN, corners, sides
    ys, xs = _outer_boundary(comp, left, top, right, bottom)
    n = len(xs)
    px = xs.astype(np.float64) + (x0 + 0.5)
    py = ys.astype(np.float64) + (y0 + 0.5)
    rough = np.empty((4, 2))
    for d in range(4):
        dxd = _DIAG[d, 0] * ux + _DIAG[d, 1] * vx
        dyd = _DIAG[d, 0] * uy + _DIAG[d, 1] * vy
        best, k = -np.inf, -1
        for i in range(n):                          # the furthest along it, the first in raster order on ties
            pr = px[i] * dxd + py[i] * dyd
            if pr > best:
                best, k = pr, i
        rough[d, 0] = px[k] + 0.5 * np.sign(dxd)
        rough[d, 1] = py[k] + 0.5 * np.sign(dyd)
    corners[:] = rough
    length = np.empty(4)
    tan = np.empty((4, 2))
    for k in range(4):
        a = rough[(k + 1) % 4, 0] - rough[k, 0]
        b = rough[(k + 1) % 4, 1] - rough[k, 1]
        length[k] = np.hypot(a, b)
        if length[k] < 3:
            return ROUGH, corners, sides
        tan[k, 0], tan[k, 1] = a / length[k], b / length[k]
    limit = max(1.5, 0.35 * m)
    sel = np.zeros(n, np.bool_)
    for k in range(4):
        nx, ny = tan[k, 1], -tan[k, 0]              # outward for the clockwise order TL, TR, BR, BL
        count = 0
        for i in range(n):
            rx, ry = px[i] - rough[k, 0], py[i] - rough[k, 1]
            t = rx * tan[k, 0] + ry * tan[k, 1]
            dist = abs(rx * nx + ry * ny)
            sel[i] = 0.2 * length[k] <= t <= 0.8 * length[k] and dist <= limit
            count += sel[i]
        if count < 3:
            return ROUGH, corners, sides
        lvx, lvy, lx, ly = _fit_line(px, py, sel)
        # boundary pixel centres lie half a pixel inside the edge
        sides[k, 0] = np.float64(lx) + 0.5 * nx
        sides[k, 1] = np.float64(ly) + 0.5 * ny
        sides[k, 2] = lvx
        sides[k, 3] = lvy
    out = np.empty((4, 2))
    for k in range(4):
        a, b = (k + 3) % 4, k                       # TL from the left and top sides, TR from top and right, ...
        ok, ox, oy = _intersect(sides[a, 0], sides[a, 1], sides[a, 2], sides[a, 3],
                                sides[b, 0], sides[b, 1], sides[b, 2], sides[b, 3])
        if not ok or np.hypot(ox - rough[k, 0], oy - rough[k, 1]) > max(2.0, 0.7 * m):
            return ROUGH, corners, sides
        out[k, 0], out[k, 1] = ox, oy
    corners[:] = out
    return FITTED, corners, sides
