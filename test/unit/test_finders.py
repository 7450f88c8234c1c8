"""Stage 3 (finders: cluster_hits, the plausible clusters and their pairing, compiled) against the NumPy versions
they replaced, on the hits of real scans, and compiled against interpreted (NUMBA_DISABLE_JIT=1)."""
import numpy as np
import pytest

from qrreader.finders import cluster_hits, find_patterns
from qrreader.scan import scan
from qrreader.threshold import threshold

from conftest import compiled_and_interpreted, render


def _connected_labels(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected components of an undirected graph given by edge lists, by min-label propagation with
    pointer jumping (vectorized; converges in a few rounds for the short chains clusters make)."""
    labels = np.arange(n)
    if len(a) == 0:
        return labels
    while True:
        m = np.minimum(labels[a], labels[b])
        new = labels.copy()
        np.minimum.at(new, a, m)
        np.minimum.at(new, b, m)
        new = new[new]
        new = new[new]
        if np.array_equal(new, labels):
            return labels
        labels = new


def cluster_hits_numpy(h):
    n = len(h)
    if n == 0:
        z = np.zeros(0)
        return (z, z, z, z, z, z, np.zeros(0, np.uint8))
    line = h.line.astype(np.int64)
    pos2 = h.pos2.astype(np.int64)
    width = h.width.astype(np.int64)
    pol = h.pol.astype(np.int64)
    span = int(pos2.max()) + 4 * int(width.max()) + 8
    nlines = int(line.max()) + 4
    key = (pol * nlines + line) * span + pos2          # sorted order of hits: pol, line, position
    order = np.argsort(key, kind="stable")
    skey = key[order]
    a_list, b_list = [], []
    tol2 = np.maximum(2, (2 * width) // 7)              # one module, in half pixels
    stol2 = tol2[order]
    for dl in (1, 2):
        # searched in sorted order (nearly sorted needles: several times faster), results by hit
        lo = np.empty(n, np.int64)
        hi = np.empty(n, np.int64)
        lo[order] = np.searchsorted(skey, skey + (dl * span) - stol2, side="left")
        hi[order] = np.searchsorted(skey, skey + (dl * span) + stol2, side="right")
        has = hi > lo
        i = np.nonzero(has)[0]
        j = order[lo[has]]                              # nearest-left candidate in the next line(s)
        # similar total width (perspective changes it slowly from line to line)
        wi, wj = width[i], width[j]
        ok = (4 * wj >= 3 * wi) & (4 * wi >= 3 * wj)
        a_list.append(i[ok])
        b_list.append(j[ok])
    a = np.concatenate(a_list)
    b = np.concatenate(b_list)
    lab = _connected_labels(n, a, b)
    present = np.zeros(n, bool)                         # labels -> 0..k-1 in order (np.unique's inverse)
    present[lab] = True
    lab = (np.cumsum(present) - 1)[lab]
    k = lab.max() + 1
    cnt = np.bincount(lab, minlength=k).astype(np.float64)
    along = np.bincount(lab, pos2 * 0.5, minlength=k) / cnt
    across = np.bincount(lab, line, minlength=k) / cnt
    wmean = np.bincount(lab, width, minlength=k) / cnt
    lo = np.full(k, np.iinfo(np.int64).max)
    hi = np.full(k, -1)
    np.minimum.at(lo, lab, line)
    np.maximum.at(hi, lab, line)
    cpol = np.zeros(k, np.int64)
    cpol[lab] = pol
    return (along, across, lo.astype(np.float64), hi.astype(np.float64), wmean, cnt,
                    cpol.astype(np.uint8))



def frames():
    """A code, a sheet of small codes, and noise: hits of every kind (joined, broken, lone)."""
    rng = np.random.default_rng(4)
    sheet = np.full((420, 640), 255, np.uint8)
    for i in range(12):
        t = render(f"cluster {i}", scale=2 + i % 3, border=4)
        y, x = 10 + (i // 4) * 135, 10 + (i % 4) * 155
        sheet[y:y + t.shape[0], x:x + t.shape[1]] = t[:135, :155]
    noise = (rng.random((300, 400)) * 255).astype(np.uint8)
    return [render("one code", scale=5), sheet, noise, 255 - sheet]


@pytest.mark.parametrize("k", range(4))
def test_cluster_hits_are_the_numpy_clusters(k):
    grey = frames()[k]
    rows, cols = scan(threshold(grey, 33, 10))
    for hits in (rows, cols):
        got = cluster_hits(hits)
        want = cluster_hits_numpy(hits)
        fields = ("along", "across", "lo", "hi", "width", "count", "pol")
        for name, w in zip(fields, want):
            g = getattr(got, name)
            assert g.dtype == np.asarray(w).dtype and np.array_equal(g, w), name
        assert len(hits) == 0 or len(got.along) > 0


def test_hits_out_of_order_cluster_as_the_numpy_version_does():
    """cluster_hits takes the (line, pos2) order Hits promise without sorting again (finders._by_polarity); hits
    in any other order are sorted in full, the same clusters as the NumPy version's."""
    from qrreader.finders import _by_polarity, _lower_bound
    from qrreader.scan import Hits
    rows, _ = scan(threshold(frames()[1], 33, 10))
    rng = np.random.default_rng(9)
    for k in range(3):
        o = rng.permutation(len(rows)) if k else np.arange(len(rows))[::-1]
        hits = Hits(rows.line[o], rows.pos2[o], rows.width[o], rows.pol[o])
        got, want = cluster_hits(hits), cluster_hits_numpy(hits)
        for name, w in zip(("along", "across", "lo", "hi", "width", "count", "pol"), want):
            assert np.array_equal(getattr(got, name), w), name
    line, pos2, pol = (np.ascontiguousarray(a, np.int64) for a in (rows.line, rows.pos2, rows.pol))
    key = (pol * (line.max() + 4) + line) * (pos2.max() + 100) + pos2
    assert np.array_equal(_by_polarity(line, pos2, pol, key), np.argsort(key, kind="mergesort"))
    a = np.sort(rng.integers(0, 50, 200))
    for v in range(-2, 53):
        want = int(np.searchsorted(a, v, side="left"))
        for lo in (0, want // 2, want):                      # any start whose items before it are below v
            assert _lower_bound(a, v, lo) == want


def pair_clusters_numpy(rc, cc):
    """finders._pair_clusters as NumPy had it (the oracle): candidate pairs from a window in the column clusters
    sorted by x, the tests, row-major order, then the best pairs one-to-one."""
    by_x = np.argsort(cc.across, kind="stable")
    sx = cc.across[by_x]
    reach = 2 * (0.5 + 0.5 * (rc.width + cc.width.max()) / 14.0)
    lo = np.searchsorted(sx, rc.along - reach, side="left")
    hi = np.searchsorted(sx, rc.along + reach, side="right")
    cnt = hi - lo
    ri = np.repeat(np.arange(len(rc.along)), cnt)
    ci = by_x[np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt) + np.repeat(lo, cnt)]
    rx, ry = rc.along[ri], rc.across[ri]
    cx, cy = cc.across[ci], cc.along[ci]
    rw, cw = rc.width[ri], cc.width[ci]
    tol = 0.5 + 0.5 * (rw + cw) / 14.0
    cross = ((rx >= cc.lo[ci] - tol) & (rx <= cc.hi[ci] + tol)
             & (cy >= rc.lo[ri] - tol) & (cy <= rc.hi[ri] + tol))
    close = (np.abs(rx - cx) <= 2 * tol) & (np.abs(ry - cy) <= 2 * tol)
    similar = (rw <= 3.0 * cw) & (cw <= 3.0 * rw)
    ok = np.nonzero(cross & close & similar & (rc.pol[ri] == cc.pol[ci]))[0]
    ri, ci = ri[ok], ci[ok]
    o = np.lexsort((ci, ri))
    ri, ci = ri[o], ci[o]
    if len(ri) == 0:
        return ri, ci
    d = np.hypot(rc.along[ri] - cc.across[ci], rc.across[ri] - cc.along[ci])
    o = np.argsort(d, kind="stable")
    ri, ci = ri[o], ci[o]
    _, first_r = np.unique(ri, return_index=True)
    keep = np.zeros(len(ri), bool)
    keep[first_r] = True
    ri2, ci2 = ri[keep], ci[keep]
    o2 = np.argsort(d[o][keep], kind="stable")
    ri2, ci2 = ri2[o2], ci2[o2]
    _, first_c = np.unique(ci2, return_index=True)
    return ri2[np.sort(first_c)], ci2[np.sort(first_c)]


@pytest.mark.parametrize("k", range(4))
def test_cluster_pairs_are_the_numpy_ones(k):
    """The row and column clusters of a code, a sheet, noise and the inverted sheet, and of the same frames with
    every cluster nudged (ties and near misses of each test): the same pairs in the same order."""
    from qrreader.finders import _keep_plausible, _pair_clusters
    rows, cols = scan(threshold(frames()[k], 33, 10))
    rc, cc = _keep_plausible(cluster_hits(rows)), _keep_plausible(cluster_hits(cols))
    rng = np.random.default_rng(k)
    for nudge in (0.0, 0.5, 2.0):
        for c in (rc, cc):
            c.along = c.along + nudge * rng.standard_normal(len(c.along))
        got = _pair_clusters(rc.along, rc.across, rc.lo, rc.hi, rc.width, rc.pol,
                             cc.along, cc.across, cc.lo, cc.hi, cc.width, cc.pol)
        want = pair_clusters_numpy(rc, cc)
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
        assert k == 2 or nudge or len(got[0]) >= 3


def test_plausible_clusters_are_numpys_selection():
    """finders._plausible against the NumPy selection it replaced, on 5,000 random clusters (over MAX_CLUSTERS:
    the most hits kept, ties in order) and on a frame's."""
    from qrreader.finders import MAX_CLUSTERS, Clusters, _keep_plausible
    rng = np.random.default_rng(6)
    n = 5000
    lo = rng.integers(0, 500, n).astype(np.float64)
    rand = Clusters(rng.random(n) * 600, rng.random(n) * 600, lo, lo + rng.integers(0, 40, n),
                    rng.integers(7, 60, n).astype(np.float64), rng.integers(1, 12, n).astype(np.float64),
                    rng.integers(0, 2, n).astype(np.uint8))
    for c in (rand, cluster_hits(scan(threshold(frames()[2], 33, 10))[0])):
        need = np.maximum(2, 0.1 * 3.0 * c.width / 7.0)
        idx = np.nonzero((c.count >= need) & ((c.hi - c.lo + 1) <= 1.5 * c.width))[0]
        if len(idx) > MAX_CLUSTERS:
            idx = idx[np.argsort(-c.count[idx], kind="stable")[:MAX_CLUSTERS]]
            idx.sort()
        got = _keep_plausible(c)
        for f in ("along", "across", "lo", "hi", "width", "count", "pol"):
            assert np.array_equal(getattr(got, f), getattr(c, f)[idx]) and getattr(got, f).dtype == getattr(c, f).dtype
    assert len(_keep_plausible(rand).along) == MAX_CLUSTERS


def test_find_patterns_still_finds_a_code_s_three():
    rows, cols = scan(threshold(render("three finders", scale=6), 33, 10))
    assert len(find_patterns(rows, cols)) == 3


def test_cluster_hits_and_patterns_are_the_same_interpreted(tmp_path):
    np.save(tmp_path / "sheet.npy", frames()[3])          # the inverted sheet: patterns to pair
    script = (
        "import json, numpy as np\n"
        "from qrreader import finders, jit, scan, threshold\n"
        "rng = np.random.default_rng(8)\n"
        "grey = (rng.random((160, 200)) * 255).astype(np.uint8)\n"
        "rows, cols = scan.scan(threshold.threshold(grey, 15, 5))\n"
        "c = finders.cluster_hits(rows)\n"
        f"sheet = np.load({str(tmp_path / 'sheet.npy')!r})\n"
        "fp = finders.find_patterns(*scan.scan(threshold.threshold(sheet, 33, 10)))\n"
        "print(json.dumps([jit.compiled()] + [getattr(c, f).tolist() for f in ('along', 'across', 'lo', 'hi', "
        "'width', 'count', 'pol')] + [fp.x.tolist(), fp.y.tolist(), fp.strength.tolist()]))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted and len(compiled[0]) > 10 and len(compiled[-1]) > 0


def test_module_along_one_direction_is_the_array_one(tmp_path):
    """The compiled path for one pattern and one direction gives the NumPy expression's value bit for bit (Numba's
    np.hypot is NumPy's; math.hypot differs in the last bit on 306 of 200,000 random pairs), compiled and
    interpreted; a zero direction is NaN in both."""
    from qrreader.finders import FinderPatterns
    rng = np.random.default_rng(8)
    k = 500
    fp = FinderPatterns(rng.uniform(0, 100, k), rng.uniform(0, 100, k), rng.uniform(1, 20, k), rng.uniform(1, 20, k),
                        np.zeros(k, np.uint8), np.ones(k))
    d = rng.normal(size=(k, 2)) * 10.0 ** rng.integers(-3, 4, (k, 1))
    d[:5, 0] = 0.0
    d[5, :] = 0.0
    with np.errstate(invalid="ignore"):                     # NumPy's 0 / 0 of the zero direction
        whole = fp.module_along(np.arange(k), d)
        one = np.array([fp.module_along(i, d[i]) for i in range(k)])
    assert np.array_equal(whole, one, equal_nan=True) and np.isnan(one[5]) and np.isfinite(one[:5]).all()
    script = (
        "import json, numpy as np\n"
        "from qrreader import jit\n"
        "from qrreader.finders import _module_along\n"
        "rng = np.random.default_rng(1)\n"
        "v = rng.uniform(0.5, 30, (50, 4))\n"
        "print(json.dumps([jit.compiled(), [float(_module_along(*r)).hex() for r in v]]))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted
