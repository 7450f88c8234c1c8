"""Codes with one finder lost (glare, a stain, a blurred corner): two left-over finder patterns of a similar
module, and the third where a code's geometry puts it.

For a pair the third finder may be on either side of it, with either one at the top-left corner, or the
pair may be the diagonal: six hypotheses. One is read only when the timing patterns between the three
count a size that agrees with the finders' spacing (texture and neighbours' finders rarely have them).
Perspective moves the third finder a few modules from where square geometry puts it, so when the first
guess does not read, a finder-pattern search near it gives a second one, for pairs that both look like
finders (probes.finder_like; it was most of a 4K frame of texture's cost when asked of every pair).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .finders import FinderPatterns
from .frame import Frame, PassState
from .grouping import Triplet
from .guesses import read_triplet
from .passes import MAX_LEFT_OVER
from .probes import finder_near, timing_size

_SIZE_FITS = (21 - 4.0, 177 + 0.2 * 177)   # the spacing sizes a timing count n (21..177) can agree with


@dataclass
class Hypothesis:
    pts: np.ndarray    # (3, 2) frame px: top-left, top-right, bottom-left finder centres (one made up)
    new: int           # which of the three is made up
    spaced: float      # the code size that the finders' spacing gives
    module: float      # module along the code's axis, in pass pixels
    angle: float       # the code's x axis, radians


class _PairSearch:
    """The pairs of left-over patterns and their hypotheses, in order, at most `most` in all."""

    def __init__(self, fp: FinderPatterns, shape, scale: float, most: int):
        self.fp, self.shape, self.scale, self.most = fp, shape, scale, most
        self.tries = 0
        self.exhausted = False

    def pairs(self, left: list, used: set):
        fp = self.fp
        for a in range(len(left)):
            for b in range(a + 1, len(left)):
                if self.exhausted:
                    return
                i, j = left[a], left[b]
                if i in used or j in used or fp.pol[i] != fp.pol[j]:
                    continue
                mi, mj = float(fp.module[i]), float(fp.module[j])
                if max(mi, mj) > 1.4 * min(mi, mj):
                    continue
                mm = 0.5 * (mi + mj)
                P = np.array([fp.x[i], fp.y[i]], np.float64)
                d = float(np.hypot(*(np.array([fp.x[j], fp.y[j]], np.float64) - P)))
                if 13 * mm <= d <= 250 * mm:
                    yield i, j

    def hypotheses(self, i: int, j: int):
        fp, scale = self.fp, self.scale
        h, w = self.shape
        P = np.array([fp.x[i], fp.y[i]], np.float64)
        Q = np.array([fp.x[j], fp.y[j]], np.float64)
        u = Q - P
        mm = 0.5 * (float(fp.module[i]) + float(fp.module[j]))
        d = float(np.hypot(*u))
        r = np.array([-u[1], u[0]])
        mid = 0.5 * (P + Q)
        # (top-left, the other two) of each hypothesis; the adjacent side is d, the diagonal d
        for tl, others, side, new in ((P, (Q, P + r), d, 2), (P, (Q, P - r), d, 2), (Q, (P, Q + r), d, 2),
                                      (Q, (P, Q - r), d, 2), (mid + 0.5 * r, (P, Q), d / np.sqrt(2), 0),
                                      (mid - 0.5 * r, (P, Q), d / np.sqrt(2), 0)):
            pts = np.array([tl, others[0], others[1]]) * scale
            if pts.min() < 4 * mm * scale or np.any(pts[:, 0] > w - 4 * mm * scale) \
                    or np.any(pts[:, 1] > h - 4 * mm * scale):
                continue
            if self.tries >= self.most:
                self.exhausted = True
                return
            self.tries += 1
            # the module along the hypothesis's code axis: undoes the stretch a turned pattern's runs show
            ax = others[0] - tl
            ma = 0.5 * float(fp.module_along(i, ax) + fp.module_along(j, ax))
            spaced = side / ma + 7
            if _SIZE_FITS[0] <= spaced <= _SIZE_FITS[1]:
                yield Hypothesis(pts, new, spaced, ma, float(np.arctan2(ax[1], ax[0])))


def complete_pairs(frame: Frame, ps: PassState, most: int) -> None:
    """Read the lost-finder hypotheses of the pass's left-over pairs, at most `most` of them (options.
    lost_finder_hypotheses); adds to frame.found and ps.used."""
    left = ps.left_over()
    if len(left) < 2 or len(left) > MAX_LEFT_OVER:
        return
    fp, scale, grey = ps.fp, ps.scale, frame.grey
    search = _PairSearch(fp, grey.shape, scale, most)
    for i, j in search.pairs(left, ps.used):
        pol = int(fp.pol[i])
        for hyp in search.hypotheses(i, j):
            if frame.budget.past_deadline():
                return
            code = None
            for g in (hyp.pts, None):
                if g is None:       # looked for only when the first guess does not read
                    if not (ps.finder_like(i) and ps.finder_like(j)):
                        break
                    near = finder_near(grey, hyp.pts[hyp.new], hyp.module * scale, hyp.angle, pol,
                                       templates=frame.templates)
                    if near is None or np.hypot(*(near - hyp.pts[hyp.new])) <= hyp.module * scale:
                        break
                    g = hyp.pts.copy()
                    g[hyp.new] = near
                n = timing_size(grey, g, (hyp.module * scale, hyp.module * scale), pol)
                if n is None or abs(n - hyp.spaced) > max(4.0, 0.2 * n):
                    frame.stats.rejected["lost finder: timing patterns disagree"] += 1
                    continue
                code = _read_hypothesis(frame, ps, g / scale, hyp.module, pol, n)
                if code is not None:
                    break
            if code is not None and frame.accept(code, ps):
                break


def _read_hypothesis(frame: Frame, ps: PassState, pts: np.ndarray, mm: float, pol: int, n: int):
    """guesses.read_triplet on the two finders found and a third put where the hypothesis says."""
    fp = ps.fp
    k = len(fp)
    ext = FinderPatterns(np.concatenate([fp.x, pts[:, 0]]), np.concatenate([fp.y, pts[:, 1]]),
                         np.concatenate([fp.module_x, [mm] * 3]), np.concatenate([fp.module_y, [mm] * 3]),
                         np.concatenate([fp.pol, [pol] * 3]).astype(fp.pol.dtype),
                         np.concatenate([fp.strength, [0] * 3]).astype(fp.strength.dtype))
    return read_triplet(frame, ps.dark, ext, Triplet(k, k + 1, k + 2, 0.0), ps.scale, n)
