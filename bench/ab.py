#!/usr/bin/env python3
"""A/B of two library trees in one process, the trees alternating on the same frames (ratios hold when the
machine's speed drifts).

    git worktree add /tmp/old <commit>
    python -m bench.ab --old /tmp/old --repeat 9 [--backend opencl] [--sizes 1920x1080,3840x2160]

The other tree's src/qrreader is imported as `qrreader_old` (its imports are relative; its kernels/ is
copied as in a source tree). Frames: bench/synth.py's generated robot frames with 0, 1 and 5 codes per size. Prints
per frame the best and median wall time of each tree and new/old ratios of both.

    python -m bench.ab --old /tmp/old --photos ../shared/data --set boofcv_qr_v3_dev --fit 1920x1080 \
        --reader effort=balanced,deadline_ms=90

--photos: every photo of the set, fitted as bench/front.py fits it, read once by each tree in turn (who goes
first alternates): codes reported and time per photo (median, p90, p99, max, sum) per tree, and new/old ratios.
"""
from __future__ import annotations

import argparse
import importlib.util
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.peers import parse_params
from bench.synth import make_frame


def load_old(tree: Path):
    tmp = Path(tempfile.mkdtemp(prefix="qrreader-ab-"))
    pkg = tmp / "src" / "qrreader_old"
    shutil.copytree(tree / "src" / "qrreader", pkg)
    shutil.copytree(tree / "kernels", tmp / "kernels")          # found as in a source tree
    spec = importlib.util.spec_from_file_location("qrreader_old", pkg / "__init__.py",
                                                  submodule_search_locations=[str(pkg)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules["qrreader_old"] = mod
    spec.loader.exec_module(mod)
    return mod


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", type=Path, required=True, help="checkout of the other tree (a git worktree)")
    ap.add_argument("--backend", default="opencl")
    ap.add_argument("--old-backend", help="the other tree's backend, when it differs (a tree before a backend existed)")
    ap.add_argument("--sizes", default="1920x1080,3840x2160")
    ap.add_argument("--codes", default="0,1,5")
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--photos", type=Path, help="folder holding the sets: A/B on real photos instead")
    ap.add_argument("--set", default="boofcv_qr_v3_dev")
    ap.add_argument("--fit", default="1920x1080", help="camera size the photos are fitted to ('native': none)")
    ap.add_argument("--reader", default="", help="KEY=VALUE,... for both trees' Reader (effort=balanced,...)")
    args = ap.parse_args(argv)
    import qrreader
    old = load_old(args.old)
    kw = dict(backend=args.backend, **parse_params([p for p in args.reader.split(",") if p.strip()]))
    readers = {"new": qrreader.Reader(**kw), "old": old.Reader(**dict(kw, backend=args.old_backend or args.backend))}
    if args.photos:
        return photos(args, readers)
    frames = []
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.split("x"))
        for n in (int(c) for c in args.codes.split(",")):
            frames.append((f"{size} {n} codes", make_frame(w, h, n, 0, require_zxing=False).grey))
    times = {(name, tree): [] for name, _ in frames for tree in readers}
    for name, g in frames:                                   # warm-up: program builds, buffers
        for r in readers.values():
            r.decode(g)
    for k in range(args.repeat):
        for name, g in frames:
            for tree, r in (list(readers.items())[::-1] if k % 2 else readers.items()):   # who goes first alternates
                t0 = time.perf_counter()
                r.decode(g)
                times[(name, tree)].append(1e3 * (time.perf_counter() - t0))
    print(f"| frame | new best / median ms | old best / median ms | new/old best | new/old median |")
    print("|---|---|---|---|---|")
    for name, _ in frames:
        a, b = np.array(times[(name, "new")]), np.array(times[(name, "old")])
        print(f"| {name} | {a.min():.1f} / {np.median(a):.1f} | {b.min():.1f} / {np.median(b):.1f} | "
              f"{a.min() / b.min():.2f} | {np.median(a) / np.median(b):.2f} |")
    return 0


def photos(args, readers) -> int:
    from bench import datasets
    sets = datasets.load_sets([args.photos], [args.set], "auto", lambda *a: None)
    items = [it for ds in sets for it in ds.items if it.targeted]
    size = datasets.parse_size(args.fit)
    ms = {tree: [] for tree in readers}
    codes = {tree: 0 for tree in readers}
    imgs = [np.ascontiguousarray(datasets.fit(datasets.load_grey(it.path), size)[0]) for it in items]
    for r in readers.values():               # an untimed pass first: the old tree compiles its Numba functions in
        for img in imgs:                     # this process, each on first use (12-23 s on one photo, in its tail)
            r.decode(img)
    for k, img in enumerate(imgs):
        for tree, r in (list(readers.items())[::-1] if k % 2 else readers.items()):
            t0 = time.perf_counter()
            codes[tree] += len(r.decode(img))
            ms[tree].append(1e3 * (time.perf_counter() - t0))
    print(f"{len(items)} photos of {args.set}, fitted to {args.fit}, Reader({args.reader or ''})")
    print("| tree | codes reported | median ms | p90 ms | p99 ms | max ms | sum s |")
    print("|---|---|---|---|---|---|---|")
    stats = {}
    for tree in readers:
        a = np.array(ms[tree])
        stats[tree] = [np.median(a), np.percentile(a, 90), np.percentile(a, 99), a.max(), a.sum() / 1e3]
        print(f"| {tree} | {codes[tree]} | " + " | ".join(f"{v:.1f}" if i < 4 else f"{v:.2f}"
                                                       for i, v in enumerate(stats[tree])) + " |")
    print("| new/old | | " + " | ".join(f"{a / b:.2f}" for a, b in zip(stats["new"], stats["old"])) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
