"""Scoring rules of the quality harness (pure functions, no I/O; unit-tested in test/unit/test_bench_quality.py).

Rules
-----
* Corner-labelled codes (BoofCV rule): a labelled code is found when
  area(label ∩ reported quad) / area(label) > 0.1.  Only *decoded* codes are reports.  Each report matches at most
  one label and each label at most one report: pairs are taken greedily, largest overlap fraction first.  Reports
  left over are false positives.  Both polygons are replaced by their convex hull first (a reader that returns its
  corners in a crossed order still gets its area; the labels are convex quads anyway).  When the image also has
  expected texts, a pair only counts if the report's text is one of them (each expected text used once).
* Text-labelled codes (zxing rule): a report matches an expected text by exact equality of the text
  (entries written ``hex:<bytes>`` compare the payload bytes instead); each expected entry is used once.  Codes
  counted in ``n_codes`` without an expected text (e.g. structured-append parts) are found by any remaining report.
  An image passes when all its codes are found.  A report whose text is none of the expected texts is a misread.
* ``n_codes == 0``: every report is a false positive.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np

OVERLAP_MIN = 0.1  # BoofCV: area(label ∩ found) / area(label) > 0.1


@dataclass
class Report:
    """One decoded code as a reader reports it."""
    text: str
    data: bytes = b""
    corners: Optional[np.ndarray] = None  # (N, 2) float, N >= 3, or None when the reader gives no position


@dataclass
class Truth:
    n_codes: int
    texts: List[str] = field(default_factory=list)
    corners: Optional[List[np.ndarray]] = None  # list of (4, 2) arrays, or None
    text_rule: str = "exact"  # "exact" | "boofcv" (strip \r and one trailing \n from the decoded text)


@dataclass
class ImageScore:
    n: int              # codes expected in this image
    found: int          # of them found
    fp: int             # reports matching nothing
    misread: int        # reports whose text is not among the expected texts (text-labelled images only)
    passed: bool        # all codes found (n > 0), or nothing reported (n == 0)
    matched: List[int] = field(default_factory=list)  # indices of found labels (corner rule)


# ---------------------------------------------------------------- geometry

def polygon_area(p) -> float:
    """Absolute area of a simple polygon (shoelace)."""
    p = np.asarray(p, dtype=np.float64).reshape(-1, 2)
    if len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def convex_hull(p) -> np.ndarray:
    """Convex hull, counter-clockwise in a y-up frame (Andrew's monotone chain); collinear points dropped."""
    pts = sorted(set((float(x), float(y)) for x, y in np.asarray(p, dtype=np.float64).reshape(-1, 2)))
    if len(pts) < 3:
        return np.array(pts, dtype=np.float64).reshape(-1, 2)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for q in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1], dtype=np.float64)


def _clip(subject: np.ndarray, clipper: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: subject polygon clipped by a convex, counter-clockwise clipper."""
    out = [tuple(q) for q in subject]
    n = len(clipper)
    for i in range(n):
        a, b = clipper[i], clipper[(i + 1) % n]
        ex, ey = b[0] - a[0], b[1] - a[1]

        def inside(q):
            return ex * (q[1] - a[1]) - ey * (q[0] - a[0]) >= 0

        def cut(p, q):
            # intersection of segment p-q with the line a-b
            dx, dy = q[0] - p[0], q[1] - p[1]
            den = ex * dy - ey * dx
            if den == 0:
                return q
            t = (ex * (a[1] - p[1]) - ey * (a[0] - p[0])) / den
            return (p[0] + t * dx, p[1] + t * dy)

        inp, out = out, []
        if not inp:
            break
        prev = inp[-1]
        for cur in inp:
            if inside(cur):
                if not inside(prev):
                    out.append(cut(prev, cur))
                out.append(cur)
            elif inside(prev):
                out.append(cut(prev, cur))
            prev = cur
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def intersection_area(a, b) -> float:
    """Area of hull(a) ∩ hull(b)."""
    ha, hb = convex_hull(a), convex_hull(b)
    if len(ha) < 3 or len(hb) < 3:
        return 0.0
    return polygon_area(_clip(ha, hb))


def overlap_fraction(label, found) -> float:
    """area(label ∩ found) / area(label), both as convex hulls; 0 for a degenerate label."""
    la = polygon_area(convex_hull(label))
    if la <= 0:
        return 0.0
    return intersection_area(label, found) / la


# ---------------------------------------------------------------- text

def normalise(text: str, rule: str) -> str:
    if rule == "boofcv":  # EvaluateQrCodeDecoding: drop \r, then one trailing \n
        text = text.replace("\r", "")
        if text.endswith("\n"):
            text = text[:-1]
    return text


def text_matches(expected: str, report: Report, rule: str = "exact") -> bool:
    if expected.startswith("hex:"):
        try:
            return bytes.fromhex(expected[4:]) == bytes(report.data)
        except ValueError:
            return False
    return normalise(report.text, rule) == expected


def _take_text(pool: List[Optional[str]], report: Report, rule: str) -> bool:
    """Consume the first unused expected text the report matches."""
    for k, e in enumerate(pool):
        if e is not None and text_matches(e, report, rule):
            pool[k] = None
            return True
    return False


# ---------------------------------------------------------------- per image

def score_image(truth: Truth, reports: Sequence[Report], overlap_min: float = OVERLAP_MIN) -> ImageScore:
    reports = list(reports)
    texts = list(truth.texts or [])
    rule = truth.text_rule

    def is_misread(r: Report) -> bool:
        return bool(texts) and not any(text_matches(e, r, rule) for e in texts)

    if truth.corners:  # corner rule
        labels = truth.corners
        pairs = []
        for i, lab in enumerate(labels):
            for j, r in enumerate(reports):
                if r.corners is None:
                    continue
                f = overlap_fraction(lab, r.corners)
                if f > overlap_min:
                    pairs.append((f, i, j))
        pairs.sort(key=lambda t: (-t[0], t[1], t[2]))
        pool: List[Optional[str]] = list(texts)
        used_l, used_r = set(), set()
        for f, i, j in pairs:
            if i in used_l or j in used_r:
                continue
            if texts and not _take_text(pool, reports[j], rule):
                continue
            used_l.add(i)
            used_r.add(j)
        n = len(labels)
        found = len(used_l)
        fp = len(reports) - len(used_r)
        misread = sum(1 for j, r in enumerate(reports) if j not in used_r and is_misread(r))
        return ImageScore(n, found, fp, misread, found == n, sorted(used_l))

    n = int(truth.n_codes)
    if n <= 0:
        return ImageScore(0, 0, len(reports), 0, len(reports) == 0)

    pool = list(texts)
    used = [False] * len(reports)
    found = 0
    for j, r in enumerate(reports):
        if found < n and _take_text(pool, r, rule):
            used[j] = True
            found += 1
    free_slots = max(0, n - len(texts))  # codes counted without an expected text
    for j, r in enumerate(reports):
        if free_slots == 0:
            break
        if not used[j]:  # any other decoded code may be one of the codes without a known text
            used[j] = True
            found += 1
            free_slots -= 1
    found = min(found, n)
    fp = used.count(False)
    misread = sum(1 for j, r in enumerate(reports) if not used[j] and is_misread(r))
    return ImageScore(n, found, fp, misread, found == n)
