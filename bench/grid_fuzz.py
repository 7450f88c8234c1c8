#!/usr/bin/env python3
"""Fuzz the grid decoder (qrreader.qr, issue 27): module grids that hold no code, or a code damaged past what its
error correction can vouch for, must never read. Three lanes:

- random     grids of random modules at every size 21..177, half of them with the function patterns drawn and
             a valid format word written (so that they reach Reed-Solomon), read as they are and transposed
- near-miss  real codes (segno, random payloads, versions 1-40, levels L-H) with one block damaged past its
             capacity (capacity + 1 to + 6 codewords changed), the other blocks damaged within theirs; with and
             without erasures marked
- photos     the grids the reader samples from photos that hold no code (the false-positive sets, plain and
             inverted): every candidate quad of every pass, sampled plain, and quads of random size and place

    .venv/bin/python -m bench.grid_fuzz --count 1000000 [--seed 0] [--data ../shared/data] [--json out.json]

Prints the grids tried and read per lane (read must be 0: exit status 1 otherwise) and the decoder's time.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from qrreader.qr import read_grid
from qrreader.qr import bch, layout
from qrreader.qr.blocks import blocks

ROOT = Path(__file__).resolve().parents[1]
LEVELS = "LMQH"


def _with_patterns(g, rng):
    """g with the function patterns drawn and both copies of a random valid format word written."""
    size = g.shape[0]
    m, d = layout.function_patterns(size)
    g[m] = d[m]
    word = int(bch.FORMAT_WORDS[rng.integers(32)])
    bits = [(word >> (14 - k)) & 1 for k in range(15)]
    for rows, cols in layout.format_positions(size):
        g[rows, cols] = bits
    if size >= 45:
        vword = int(bch.VERSION_WORDS[(size - 17) // 4 - 7])
        for rows, cols in layout.version_positions(size):
            g[rows, cols] = [(vword >> (17 - k)) & 1 for k in range(18)]
    return g


def random_grids(rng, n):
    """n random grids, each read as it is and transposed: (tries, reads, examples read)."""
    tries = reads = 0
    found = []
    for k in range(n):
        size = 21 + 4 * int(rng.integers(40))
        g = rng.integers(0, 2, (size, size)).astype(bool)
        if k % 2:
            g = _with_patterns(g, rng)
        for mirrored in (False, True):
            tries += 1
            got, _ = read_grid(g, mirrored=mirrored)
            if got is not None:
                reads += 1
                found.append(("random", k, got.text[:40]))
    return tries, reads, found


def _code_pool(rng, n):
    import segno
    pool = []
    while len(pool) < n:
        v, lv = int(rng.integers(1, 41)), LEVELS[int(rng.integers(4))]
        b = blocks(v, lv)
        cap = int(sum(ln - b.ec for ln in b.lengths)) - 3
        payload = bytes(rng.integers(0, 256, int(rng.integers(1, max(2, min(cap, 200))))).tolist())
        try:
            q = segno.make_qr(payload, version=v, error=lv.lower(), boost_error=False)
        except Exception:
            continue
        pool.append((np.array(q.matrix, bool), v, lv, payload))
    return pool


def damage(g, version, level, rng, erase=False):
    """g with one block past its capacity and the others within theirs: (grid, erased or None)."""
    size = g.shape[0]
    b = blocks(version, level)
    order = layout.data_order(size)
    where = np.empty(len(b.order), np.int64)
    where[b.order] = np.arange(len(b.order))
    flat = g.copy().ravel()
    erased = np.zeros(size * size, bool) if erase else None
    bad = int(rng.integers(len(b.lengths)))
    limit = b.ec - b.protection
    for i, (off, ln) in enumerate(zip(b.offsets, b.lengths)):
        f = int(rng.integers(0, limit // 2 + 1)) if erase else 0      # erasures, then errors
        room = limit - f
        e = room // 2 + int(rng.integers(1, 7)) if i == bad else int(rng.integers(0, room // 2 + 1))
        picks = rng.choice(int(ln), min(int(ln), e + f), replace=False) + off
        mods = order[8 * where[picks][:, None] + np.arange(8)]          # (picks, 8) module indices
        wrong, wiped = mods[:e], mods[e:]
        # an error changes at least one bit of its codeword; an erasure is any byte, marked
        flips = rng.integers(0, 2, wrong.shape).astype(bool)
        flips[np.arange(len(wrong)), rng.integers(0, 8, len(wrong))] = True
        flat[wrong] ^= flips
        if len(wiped):
            flat[wiped] = rng.integers(0, 2, wiped.shape).astype(bool)
            erased[wiped] = True
    return flat.reshape(size, size), None if erased is None else erased.reshape(size, size)


def near_misses(rng, n, pool_size=300):
    tries = reads = 0
    found = []
    pool = _code_pool(rng, pool_size)
    for k in range(n):
        g, v, lv, payload = pool[k % len(pool)]
        h, er = damage(g, v, lv, rng, erase=bool(k % 3 == 0))
        tries += 1
        got, _ = read_grid(h, er)
        if got is not None:
            reads += 1
            found.append(("near-miss", k, got.data == payload, got.text[:40]))
    return tries, reads, found


def photo_grids(rng, n, data: Path | None):
    """Grids sampled from photos without a code: the reader's own candidates, and random quads."""
    import cv2
    import qrreader
    import qrreader.guesses as G
    from qrreader.cli import load_image
    from qrreader.rectify import sample_grid
    images = {".png", ".jpg", ".jpeg", ".webp", ".gif", ".bmp", ".pgm", ".tif", ".tiff"}
    files = sorted((ROOT / "test/data/falsepositives").iterdir())
    if data is not None:
        files += sorted((Path(data) / "zxingcpp_falsepositives").rglob("*.*"))
    files = [f for f in files if f.suffix.lower() in images]
    greys = []
    for f in files:
        try:
            img = load_image(f)
        except (OSError, ValueError):
            continue
        g = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        greys += [g, 255 - g]
    tries = reads = 0
    found = []
    quads = []
    orig = G.read_quad

    def spy(frame, quad, how, exempt=False):
        quads.append((frame.grey, quad))
        return orig(frame, quad, how, exempt)

    G.read_quad = spy
    try:
        reader = qrreader.Reader(backend="cpu", lost_finder_hypotheses=400)
        for g in greys:
            codes = reader.decode(g)
            reads += len(codes)
            found += [("photo, reader", c.text[:40]) for c in codes]
    finally:
        G.read_quad = orig
    k = 0
    while tries < n:
        if k < len(quads):
            grey, q = quads[k]
            corners, size, pol = q.corners, q.size, q.pol
        else:
            grey = greys[int(rng.integers(len(greys)))]
            h, w = grey.shape
            size = 21 + 4 * int(rng.integers(40))
            side = rng.uniform(2, 8) * size
            c = rng.uniform([0, 0], [max(w - side, 1), max(h - side, 1)])
            corners = np.array([c, c + [side, 0], c + [side, side], c + [0, side]]) + rng.normal(0, side / 40, (4, 2))
            pol = int(rng.integers(2))
        k += 1
        if not np.all(np.isfinite(corners)):
            continue
        dark, _ = sample_grid(grey, np.asarray(corners, np.float64), size, bool(pol))
        for mirrored in (False, True):
            tries += 1
            got, _ = read_grid(dark, mirrored=mirrored)
            if got is not None:
                reads += 1
                found.append(("photo", k, got.text[:40]))
    return tries, reads, found


def run(count: int, seed: int = 0, data: Path | None = None) -> dict:
    rng = np.random.default_rng(seed)
    lanes = {"random": (random_grids, 0.3), "near-miss": (near_misses, 0.5), "photos": (photo_grids, 0.2)}
    out = {}
    for name, (fn, share) in lanes.items():
        n = max(1, int(count * share))
        t0 = time.perf_counter()
        if name == "random":
            tries, reads, found = fn(rng, (n + 1) // 2)
        elif name == "photos":
            tries, reads, found = fn(rng, n, data)
        else:
            tries, reads, found = fn(rng, n)
        out[name] = {"grids": tries, "read": reads, "seconds": round(time.perf_counter() - t0, 1), "examples": found[:10]}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=1_000_000, help="grids in all (30 %% random, 50 %% near-miss, 20 %% photos)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    data = args.data if args.data.is_dir() else None
    report = run(args.count, args.seed, data)
    print("| lane | grids | read | seconds |")
    print("|---|---|---|---|")
    for name, r in report.items():
        print(f"| {name} | {r['grids']:,} | {r['read']} | {r['seconds']} |")
    total = sum(r["read"] for r in report.values())
    print(f"{sum(r['grids'] for r in report.values()):,} grids, {total} read")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
