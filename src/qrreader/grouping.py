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
from functools import lru_cache

import numpy as np

from .finders import FinderPatterns, _chord_module, _module_along
from .jit import njit
from .leg_gaps import legs_cross_gap
from .thirds import nearest_thirds

MAX_PATTERNS = 400    # per polarity, strongest first
EXHAUSTIVE = 40       # up to this many patterns every triple is scored; above, triples are predicted
MAX_TRIPLETS = 100
MAX_LEG_RATIO = 1.6   # the legs' lengths in modules (both are size - 7) may differ this much (tilt: docs/tuning.md)
MAX_COS = 0.75        # |cos| of the angle between the legs: 41..139 degrees (perspective; docs/tuning.md)
ALT_CORNER = 0.9      # the second-longest side this close to the longest: its opposite corner is a candidate too
MAX_CHORD_CHECKS = 4  # near misses of the leg ratio measured again on the finders' chords, per polarity
MAX_GAP_TESTS = 32768  # triplets gap-tested per frame, best first: bounds the cost on textures


@dataclass
class Triplet:
    tl: int   # indices into the FinderPatterns
    tr: int
    bl: int
    score: float


def find_triplets(fp: FinderPatterns, max_triplets: int = MAX_TRIPLETS, dark: np.ndarray | None = None,
                  deadline: float | None = None, nearest=None, exclude: set | None = None) -> "Triplets":
    """Plausible triplets, best first. With the binary image, triplets whose legs cross a gap between
    two codes are dropped (leg_gaps.legs_cross_gap), a chunk at a time as the sequence is read (Triplets);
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
        kept = chunk[~legs_cross_gap(self._dark, self._fp, tl[chunk], tr[chunk], bl[chunk])]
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


@lru_cache(maxsize=None)
def _all_triples(n: int) -> np.ndarray:
    """Every (i < j < k) of n, read-only: at most EXHAUSTIVE + 1 sizes are ever made (a frame made n^3 of them)."""
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    m = (i < j) & (j < k)
    out = np.stack([i[m], j[m], k[m]], axis=1)
    out.flags.writeable = False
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
    f = np.ascontiguousarray
    has = dark is not None
    return _score_rows(f(fp.x, np.float64), f(fp.y, np.float64), f(fp.module_x, np.float64),
                       f(fp.module_y, np.float64), f(fp.pol, np.uint8), f(tri, np.int64),
                       f(dark, np.uint8) if has else np.zeros((1, 1), np.uint8), has)


@njit(error_model="numpy")
def _score_rows(x, y, mx, my, pol, tri, dark, has_dark):
    """_score compiled: NumPy's arithmetic, operation for operation (test_grouping.py keeps the NumPy version)."""
    T = tri.shape[0]
    opp = np.empty((T, 3))
    corner = np.empty(T, np.int64)
    second = np.empty(T, np.int64)
    nalt = 0
    for t in range(T):
        for k in range(3):                          # the side opposite vertex k: between the other two
            i, j = tri[t, 1 if k == 0 else 0], tri[t, 1 if k == 2 else 2]
            dx, dy = x[i] - x[j], y[i] - y[j]
            opp[t, k] = np.sqrt(dx * dx + dy * dy)
        best = 0
        for k in (1, 2):
            if opp[t, k] > opp[t, best]:
                best = k
        corner[t] = best
        for k in range(3):                          # the middle one of a stable sort of the three
            rank = 0
            for j in range(3):
                if opp[t, j] < opp[t, k] or (opp[t, j] == opp[t, k] and j < k):
                    rank += 1
            if rank == 1:
                second[t] = k
        # strong perspective can make a leg longer in pixels than the hypotenuse: where the two longest sides
        # are close, the corner opposite the second is tried as well (test_grouping.py, a 40-degree tilt)
        nalt += opp[t, second[t]] >= ALT_CORNER * opp[t, best]
    R = T + nalt
    row = np.empty(R, np.int64)                     # each candidate's triple and corner: every triple, then the alts
    rc = np.empty(R, np.int64)
    k = T
    for t in range(T):
        row[t], rc[t] = t, corner[t]
        if opp[t, second[t]] >= ALT_CORNER * opp[t, corner[t]]:
            row[k], rc[k] = t, second[t]
            k += 1
    ia, ib, ic = np.empty(R, np.int64), np.empty(R, np.int64), np.empty(R, np.int64)
    u, v = np.empty((R, 2)), np.empty((R, 2))
    lu, lv, cosang = np.empty(R), np.empty(R), np.empty(R)
    nu, nv, ratio, mrat = np.empty(R), np.empty(R), np.empty(R), np.empty(R)
    rest = np.empty(R, np.bool_)
    for r in range(R):
        t, c = row[r], rc[r]
        a, b, cc = tri[t, c], tri[t, (c + 1) % 3], tri[t, (c + 2) % 3]
        ia[r], ib[r], ic[r] = a, b, cc
        u[r, 0], u[r, 1] = x[b] - x[a], y[b] - y[a]
        v[r, 0], v[r, 1] = x[cc] - x[a], y[cc] - y[a]
        lu[r] = np.sqrt(u[r, 0] * u[r, 0] + u[r, 1] * u[r, 1])
        lv[r] = np.sqrt(v[r, 0] * v[r, 0] + v[r, 1] * v[r, 1])
        cosang[r] = (u[r, 0] * v[r, 0] + u[r, 1] * v[r, 1]) / max(lu[r] * lv[r], 1e-9)
        m0, m1, m2 = (0.5 * (mx[tri[t, 0]] + my[tri[t, 0]]), 0.5 * (mx[tri[t, 1]] + my[tri[t, 1]]),
                      0.5 * (mx[tri[t, 2]] + my[tri[t, 2]]))
        mmin, mmax = min(m0, m1, m2), max(m0, m1, m2)
        mrat[r] = mmax / max(mmin, 1e-9) - 1.0
        # both legs span size - 7 modules: count them with the module size along each leg (perspective
        # foreshortens one leg in pixels, not in modules)
        nu[r] = lu[r] / max(0.5 * (_module_along(mx[a], my[a], u[r, 0], u[r, 1])
                                   + _module_along(mx[b], my[b], u[r, 0], u[r, 1])), 1e-9)
        nv[r] = lv[r] / max(0.5 * (_module_along(mx[a], my[a], v[r, 0], v[r, 1])
                                   + _module_along(mx[cc], my[cc], v[r, 0], v[r, 1])), 1e-9)
        ratio[r] = max(lu[r], lv[r]) / max(min(lu[r], lv[r]), 1e-9)
        rest[r] = mmax <= 2.5 * mmin and ratio[r] <= 3.0 and abs(cosang[r]) <= MAX_COS
    if has_dark:
        _chord_checks(x, y, mx, my, pol, dark, ia, ib, ic, u, v, lu, lv, nu, nv, rest)
    keep = np.zeros(R, np.bool_)
    score = np.empty(R)
    for r in range(R):
        legs = 0.5 * (nu[r] + nv[r])
        nratio = max(nu[r], nv[r]) / max(min(nu[r], nv[r]), 1e-9)
        keep[r] = rest[r] and nratio <= MAX_LEG_RATIO and legs >= 10 and legs <= 200
        score[r] = abs(cosang[r]) + (nratio - 1.0) + 0.25 * (ratio[r] - 1.0) + 0.5 * mrat[r]
    idx = np.nonzero(keep)[0]
    tl, tr, bl = ia[idx], np.empty(len(idx), np.int64), np.empty(len(idx), np.int64)
    for k in range(len(idx)):
        r = idx[k]
        pos = u[r, 0] * v[r, 1] - u[r, 1] * v[r, 0] > 0
        tr[k], bl[k] = (ib[r], ic[r]) if pos else (ic[r], ib[r])
    return tl, tr, bl, score[idx]


@njit(error_model="numpy")
def _chord_checks(x, y, mx, my, pol, dark, ia, ib, ic, u, v, lu, lv, nu, nv, rest):
    """The best MAX_CHORD_CHECKS candidates that fail the leg ratio alone (by up to 2.2x) counted again on the
    finders' chords (nu, nv updated in place); a leg shared by several is measured once (the first direction)."""
    R = len(nu)
    nr = np.empty(R)
    for r in range(R):
        nr[r] = max(nu[r], nv[r]) / max(min(nu[r], nv[r]), 1e-9)
    near = np.nonzero(rest & (nr > MAX_LEG_RATIO) & (nr <= 2.2))[0]
    near = near[np.argsort(nr[near], kind="mergesort")][:MAX_CHORD_CHECKS]
    keys = np.empty((4 * MAX_CHORD_CHECKS, 2), np.int64)   # (pattern, pattern it points to) -> its chord
    vals = np.empty(4 * MAX_CHORD_CHECKS)
    nk = 0
    ms = np.empty(4)
    for r in near:
        for q in range(4):
            i, j = (ia[r], ib[r]) if q == 0 else (ib[r], ia[r]) if q == 1 else (ia[r], ic[r]) if q == 2 else (ic[r], ia[r])
            d = u[r] if q < 2 else v[r]
            got = -2.0
            for e in range(nk):
                if keys[e, 0] == i and keys[e, 1] == j:
                    got = vals[e]
                    break
            if got == -2.0:
                got = _chord_module(dark, x[i], y[i], d[0], d[1], np.int64(pol[i]), 0.5 * (mx[i] + my[i]))
                keys[nk, 0], keys[nk, 1], vals[nk] = i, j, got
                nk += 1
            ms[q] = got
        if ms.min() >= 0:                           # no chord None (-1)
            nu[r], nv[r] = lu[r] / (0.5 * (ms[0] + ms[1])), lv[r] / (0.5 * (ms[2] + ms[3]))
