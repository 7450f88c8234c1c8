"""Grouping of finder patterns into codes (stage 4): triplets forming the right-angled corner of a code.

For three patterns of one polarity and similar module size (within 2.5x: perspective), the corner (top-left) is the one opposite
the longest side; the two legs must be of similar length, meet at roughly a right angle (perspective
allowed), and be 10..200 modules long (versions 1..40 have 14..170 modules between finder centres).
Which leg is top-right follows from the sign of the cross product in image coordinates (y down); for a
mirrored code that is the mirror's arrangement, which ZBar reads all the same (reader.py takes the code's own
corner order from ZBar's corner points).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .finders import FinderPatterns, chord_module
from .jit import njit
from .thirds import nearest_thirds

MAX_PATTERNS = 400    # per polarity, strongest first
EXHAUSTIVE = 40       # up to this many patterns every triple is scored; above, triples are predicted
MAX_TRIPLETS = 100
MAX_LEG_RATIO = 1.6   # the legs' lengths in modules (both are size - 7) may differ this much (tilt: docs/tuning.md)
MAX_COS = 0.75        # |cos| of the angle between the legs: 41..139 degrees (perspective; docs/tuning.md)
ALT_CORNER = 0.9      # the second-longest side this close to the longest: its opposite corner is a candidate too
MAX_CHORD_CHECKS = 4  # near misses of the leg ratio measured again on the finders' chords, per polarity
MAX_GAP_TESTS = 32768  # triplets gap-tested per frame, best first: bounds the cost on textures
GAP_MODULES = 6.0   # a light band this long across a leg is a quiet zone, not code


@dataclass
class Triplet:
    tl: int   # indices into the FinderPatterns
    tr: int
    bl: int
    score: float


def find_triplets(fp: FinderPatterns, max_triplets: int = MAX_TRIPLETS, dark: np.ndarray | None = None,
                  deadline: float | None = None, nearest=None, exclude: set | None = None) -> "Triplets":
    """Plausible triplets, best first. With the binary image, triplets whose legs cross a gap between
    two codes are dropped (see _legs_cross_gap), a chunk at a time as the sequence is read (Triplets);
    past `deadline` (time.perf_counter()) no more are tested (a sheet of 60 codes gap-tests 18,000 triplets).
    nearest: the backend's nearest_thirds (default NumPy's), for scenes of more than EXHAUSTIVE patterns.
    exclude: a set of pattern indices (the reader's, growing as it reads codes): candidates with one are
    neither tested nor kept."""
    parts = []
    for pol in (0, 1):
        idx = np.nonzero(fp.pol == pol)[0][:MAX_PATTERNS]
        if len(idx) < 3:
            continue
        tri = _all_triples(len(idx)) if len(idx) <= EXHAUSTIVE else _predicted_triples(fp, idx, deadline, nearest)
        if deadline is not None and time.perf_counter() > deadline:
            return Triplets.empty()                            # no time left to read one anyway
        if len(tri):
            parts.append(_score(fp, idx[tri], dark))
    if not parts:
        return Triplets.empty()
    tl, tr, bl, score = (np.concatenate(x) for x in zip(*parts))
    order = np.argsort(score, kind="stable")
    return Triplets(fp, (tl, tr, bl, score), order, max_triplets, dark, deadline, exclude)


class Triplets:
    """find_triplets' answer: a sequence of Triplet, best first, whose gap test runs a chunk of candidates at a
    time when an item not yet tested is asked for. A reader that stops early (its deadline, its budget) does
    not pay for the rest: a 60-code sheet's 18,000 candidates took ~100 ms before its first code was read
    (lots/image001 at 1920x1080, 0 codes with a 90 ms deadline). Read in full it holds what a list made
    at once would (test_grouping.py)."""

    CHUNK = 512

    def __init__(self, fp: FinderPatterns, cand, order: np.ndarray, max_triplets: int,
                 dark: np.ndarray | None, deadline: float | None, exclude: set | None = None):
        self._fp, self._cand, self._dark, self._deadline = fp, cand, dark, deadline
        self._max = max_triplets
        if dark is None:
            order = order[:max_triplets]
            self._order = order[:0]
            self._items = [self._make(i) for i in order]
        else:
            self._order = order[:MAX_GAP_TESTS]
            self._items = []
        self._tested = 0
        self._exclude = set() if exclude is None else exclude   # read as it is when each chunk is tested

    @classmethod
    def empty(cls) -> "Triplets":
        return cls(None, None, np.zeros(0, np.int64), 0, None, None)

    def _make(self, i) -> Triplet:
        tl, tr, bl, score = self._cand
        return Triplet(int(tl[i]), int(tr[i]), int(bl[i]), float(score[i]))

    @property
    def done(self) -> bool:
        return (self._tested >= len(self._order) or len(self._items) >= self._max
                or (self._deadline is not None and time.perf_counter() > self._deadline))

    def _grow(self) -> None:
        tl, tr, bl, _ = self._cand
        chunk = self._order[self._tested:self._tested + self.CHUNK]
        self._tested += len(chunk)
        if self._exclude:
            used = np.fromiter(self._exclude, np.int64)
            chunk = chunk[~(np.isin(tl[chunk], used) | np.isin(tr[chunk], used) | np.isin(bl[chunk], used))]
        kept = chunk[~_legs_cross_gap(self._dark, self._fp, tl[chunk], tr[chunk], bl[chunk])]
        self._items.extend(self._make(i) for i in kept[:self._max - len(self._items)])

    def __getitem__(self, k: int) -> Triplet:
        while k >= len(self._items) and not self.done:
            self._grow()
        return self._items[k]

    def __len__(self) -> int:
        while not self.done:
            self._grow()
        return len(self._items)

    def __iter__(self):
        k = 0
        while True:
            try:
                yield self[k]
            except IndexError:
                return
            k += 1

    @property
    def known(self) -> int:
        """Triplets made so far (without testing more)."""
        return len(self._items)

    @property
    def tested(self) -> int:
        """Candidates gap-tested so far."""
        return self._tested


def _all_triples(n: int) -> np.ndarray:
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    m = (i < j) & (j < k)
    return np.stack([i[m], j[m], k[m]], axis=1)




def _legs_cross_gap(dark: np.ndarray, fp: FinderPatterns, tl: np.ndarray, tr: np.ndarray, bl: np.ndarray,
                    samples: int = 64) -> np.ndarray:
    """For each triplet, whether one of its legs (TL-TR, TL-BL) crosses a light band of GAP_MODULES or
    more: three lines along the leg, at module rows 3.5, 5 and 6.5 (timing pattern side), sampled
    between the two finder patterns; a band where all three are light. Inside a code the data and the
    timing pattern break such runs; between two codes of a dense sheet the quiet zones do not. This
    keeps the grid of a sheet of codes from forming right-angled triplets across neighbours. The second
    leg is sampled only where the first has no band (each row's figures are its own: the same answers)."""
    p = np.stack([fp.x, fp.y], axis=1)
    m = fp.module[np.stack([tl, tr, bl], axis=1)].mean(axis=1)
    pol = fp.pol[tl].astype(np.uint8)
    bad = _leg_crosses_gap(dark, p[tl], p[tr], p[bl], m, pol, samples)
    rest = np.nonzero(~bad)[0]
    bad[rest] = _leg_crosses_gap(dark, p[tl[rest]], p[bl[rest]], p[tr[rest]], m[rest], pol[rest], samples)
    return bad


def _leg_crosses_gap(dark, a, b, c, m, pol, samples):
    """_legs_cross_gap for one leg a -> b of each row (c: the third pattern, on the code's side). A leg of
    more modules than samples gets a sample a module: sparser, the timing line's light modules lined up
    into false bands (high_version/image010 at 1080p, a 170-module leg: its triplet was never made)."""
    mods = np.hypot(*(b - a).T) / np.maximum(m, 1e-6)
    need = np.where(mods > samples, samples * np.ceil(mods / samples), samples).astype(np.int64)
    return _leg_gap_rows(*_rows(dark, a, b, c, m, pol), need)


def _leg_gap(dark, a, b, c, m, pol, samples: int):
    """Whether each leg a -> b crosses a light band of GAP_MODULES, sampled `samples` times along it."""
    return _leg_gap_rows(*_rows(dark, a, b, c, m, pol), np.full(len(a), samples, np.int64))


def _rows(dark, a, b, c, m, pol):
    """The compiled leg test's arguments, in the dtypes and layouts it is compiled for."""
    f = np.ascontiguousarray
    return (f(dark, np.uint8), f(a, np.float64), f(b, np.float64), f(c, np.float64), f(m, np.float64),
            f(pol, np.uint8))


@njit
def _leg_gap_rows(dark, a, b, c, m, pol, samples):
    """For each row, whether its leg a -> b crosses a light band (dark == pol on all three lines, module rows
    3.5, 5 and 6.5 towards c) of GAP_MODULES or more, sampled samples[i] times between the two finders' outer
    rings: the arithmetic of the NumPy version it replaced, step for step (test_grouping.py compares both)."""
    h, w = dark.shape
    n = a.shape[0]
    out = np.zeros(n, np.bool_)
    for i in range(n):
        k_n = samples[i]
        lx, ly = b[i, 0] - a[i, 0], b[i, 1] - a[i, 1]
        length = np.hypot(lx, ly)
        mods = length / max(m[i], 1e-6)                       # modules between the centres
        tx, ty = lx / max(length, 1e-6), ly / max(length, 1e-6)
        nx, ny = -ty, tx
        side = np.sign((c[i, 0] - a[i, 0]) * nx + (c[i, 1] - a[i, 1]) * ny)   # towards the code's interior
        s0 = min(max(4.5 / max(mods, 1e-6), 0.0), 0.5)
        last, longest = -1, 0
        for k in range(k_n):
            s = s0 + (1 - 2 * s0) * ((k + 0.5) / k_n)
            bx, by = a[i, 0] + s * lx, a[i, 1] + s * ly
            empty = True
            for off in (0.0, 1.5, 3.0):
                om = off * m[i]
                xi = min(max(np.int64(bx + side * nx * om), 0), w - 1)
                yi = min(max(np.int64(by + side * ny * om), 0), h - 1)
                if dark[yi, xi] != pol[i]:
                    empty = False
                    break
            if not empty:
                last = k
            longest = max(longest, k - last)
        out[i] = longest * (1 - 2 * s0) * mods / k_n >= GAP_MODULES
    return out


_CHUNK = 8192  # predictions per nearest_thirds call (a deadline is checked between them)


def _predicted_triples(fp: FinderPatterns, idx: np.ndarray, deadline: float | None = None,
                       nearest=None) -> np.ndarray:
    """Dense scenes (dozens of codes): instead of all n^3 triples, for every ordered pair (corner a,
    leg b) of plausible length, look for a third pattern near a + (b - a) turned by +-90 degrees: the
    nearest pattern (the smallest index on ties), when within 0.45 of the leg. `nearest`: the backend's
    nearest_thirds (NumPy's or the OpenCL kernel's: the same triples, test_grouping.py)."""
    nearest = nearest or nearest_thirds
    p = np.stack([fp.x[idx], fp.y[idx]], axis=1)
    m = fp.module[idx]
    n = len(idx)
    a, b = np.nonzero(~np.eye(n, dtype=bool))
    d = np.hypot(*(p[b] - p[a]).T)
    mm = 0.5 * (m[a] + m[b])
    ok = (d >= 10 * mm) & (d <= 200 * mm) & (np.maximum(m[a], m[b]) <= 2.5 * np.minimum(m[a], m[b]))
    a, b, d = a[ok], b[ok], d[ok]
    p32 = p.astype(np.float32)
    r2 = (0.45 * d) ** 2
    reach = 0.45 * d * 1.001 + 1.0      # half the square that holds every pattern within the radius (float32 slack)
    v = p[b] - p[a]
    found = []
    for s in (1.0, -1.0):
        pred = (p[a] + s * np.stack([-v[:, 1], v[:, 0]], axis=1)).astype(np.float32)
        for lo in range(0, len(a), _CHUNK):
            if deadline is not None and time.perf_counter() > deadline:
                return np.zeros((0, 3), int)
            sl = slice(lo, lo + _CHUNK)
            best, c = nearest(p32, pred[sl], a[sl], b[sl], reach[sl])
            hit = best <= r2[sl]
            found.append(np.stack([a[sl][hit], b[sl][hit], c[hit]], axis=1))
    tri = np.concatenate(found) if found else np.zeros((0, 3), int)
    tri = np.sort(tri, axis=1).astype(np.int64)
    # unique rows through one int64 key each (np.unique(axis=0) sorts structured rows: 30 ms on a 60-code sheet)
    u = np.unique((tri[:, 0] * n + tri[:, 1]) * n + tri[:, 2])
    return np.stack([u // (n * n), (u // n) % n, u % n], axis=1)


def _score(fp: FinderPatterns, tri: np.ndarray, dark: np.ndarray | None = None):
    """(tl, tr, bl, score) arrays of the plausible triples among tri (T, 3). With the binary image, the
    best MAX_CHORD_CHECKS that fail only the leg ratio (by up to 2.2x) have their legs counted again with the modules
    measured along them (finders.chord_module): a code tilted diagonally to the image axes."""
    p = np.stack([fp.x, fp.y], axis=1)[tri]                     # (T, 3, 2)
    mod = fp.module[tri]                                         # (T, 3)
    # side opposite vertex v: between the other two
    opp = np.stack([np.linalg.norm(p[:, 1] - p[:, 2], axis=1),
                    np.linalg.norm(p[:, 0] - p[:, 2], axis=1),
                    np.linalg.norm(p[:, 0] - p[:, 1], axis=1)], axis=1)
    corner = np.argmax(opp, axis=1)
    # strong perspective can make a leg longer in pixels than the hypotenuse: where the two longest sides
    # are close, the corner opposite the second is tried as well (test_grouping.py, a 40-degree tilt)
    second = np.argsort(opp, axis=1, kind="stable")[:, 1]
    alt = np.nonzero(np.take_along_axis(opp, second[:, None], 1)[:, 0] >= ALT_CORNER * opp.max(axis=1))[0]
    if len(alt):
        keep = np.r_[np.arange(len(tri)), alt]
        tri, p, mod, corner = tri[keep], p[keep], mod[keep], np.r_[corner, second[alt]]
    t = np.arange(len(tri))
    a = p[t, corner]
    b = p[t, (corner + 1) % 3]
    c = p[t, (corner + 2) % 3]
    u, v = b - a, c - a
    lu, lv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
    cosang = np.einsum("ij,ij->i", u, v) / np.maximum(lu * lv, 1e-9)
    mmin, mmax = mod.min(axis=1), mod.max(axis=1)
    ia, ib, ic = tri[t, corner], tri[t, (corner + 1) % 3], tri[t, (corner + 2) % 3]
    # both legs span size - 7 modules: count them with the module size along each leg (perspective
    # foreshortens one leg in pixels, not in modules)
    nu = lu / np.maximum(0.5 * (fp.module_along(ia, u) + fp.module_along(ib, u)), 1e-9)
    nv = lv / np.maximum(0.5 * (fp.module_along(ia, v) + fp.module_along(ic, v)), 1e-9)
    ratio = np.maximum(lu, lv) / np.maximum(np.minimum(lu, lv), 1e-9)
    rest = (mmax <= 2.5 * mmin) & (ratio <= 3.0) & (np.abs(cosang) <= MAX_COS)
    if dark is not None:
        nratio = np.maximum(nu, nv) / np.maximum(np.minimum(nu, nv), 1e-9)
        near = np.nonzero(rest & (nratio > MAX_LEG_RATIO) & (nratio <= 2.2))[0]
        chords = {}      # (pattern, pattern it points to): a leg shared by several candidates is measured once

        def chord(i, j, d):
            if (i, j) not in chords:
                chords[i, j] = chord_module(dark, fp.x[i], fp.y[i], d, int(fp.pol[i]), fp.module[i])
            return chords[i, j]

        for k in near[np.argsort(nratio[near], kind="stable")][:MAX_CHORD_CHECKS]:
            ms = [chord(ia[k], ib[k], u[k]), chord(ib[k], ia[k], u[k]), chord(ia[k], ic[k], v[k]),
                  chord(ic[k], ia[k], v[k])]
            if None not in ms:
                nu[k], nv[k] = lu[k] / (0.5 * (ms[0] + ms[1])), lv[k] / (0.5 * (ms[2] + ms[3]))
    legs = 0.5 * (nu + nv)
    nratio = np.maximum(nu, nv) / np.maximum(np.minimum(nu, nv), 1e-9)
    ok = rest & (nratio <= MAX_LEG_RATIO) & (legs >= 10) & (legs <= 200)
    score = (np.abs(cosang) + (nratio - 1.0) + 0.25 * (ratio - 1.0)
             + 0.5 * (mmax / np.maximum(mmin, 1e-9) - 1.0))
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    ok = np.nonzero(ok)[0]
    tl = tri[ok, corner[ok]]
    o1 = tri[ok, (corner[ok] + 1) % 3]
    o2 = tri[ok, (corner[ok] + 2) % 3]
    pos = cross[ok] > 0
    return tl, np.where(pos, o1, o2), np.where(pos, o2, o1), score[ok]
