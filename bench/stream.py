#!/usr/bin/env python3
"""Tracking on a stream (ReaderOptions.track): what reading the previous frame's codes first saves.

Each photo of a set, fitted to --fit as bench/front.py fits it, is held for --hold frames, moving --drift px right
and 0.6 of it down a frame (cv2.warpAffine, the border replicated), as a camera sees a scene for a while. Two
Readers of the same options, one with track=True, read every frame in turn (who goes first alternates); frames 2
and later of each photo are counted: codes reported, time per frame (median, p90, p99, max, sum). Then the photos
in turn, one frame each (nothing to track): the same figures, for what tracking costs when the scene changes.

    python -m bench.stream ../shared/data/boofcv_qr_v3_dev --fit 1920x1080 --reader effort=balanced --step 2
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

import qrreader
from bench import datasets
from bench.peers import parse_params


def held(grey: np.ndarray, frames: int, drift: float):
    """The photo and its frames moved by k * (drift, 0.6 drift) px, k = 1 .. frames - 1."""
    yield grey
    for k in range(1, frames):
        m = np.float32([[1, 0, drift * k], [0, 1, 0.6 * drift * k]])
        yield cv2.warpAffine(grey, m, grey.shape[::-1], borderMode=cv2.BORDER_REPLICATE)


def row(name: str, codes: int, ms: list) -> str:
    a = np.array(ms)
    return (f"| {name} | {codes} | {np.median(a):.1f} | {np.percentile(a, 90):.1f} | {np.percentile(a, 99):.1f} | "
            f"{a.max():.0f} | {a.sum() / 1e3:.2f} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path, help="a set's folder (with manifest.csv)")
    ap.add_argument("--fit", default="1920x1080", help="camera size the photos are fitted to ('native': none)")
    ap.add_argument("--reader", default="", help="KEY=VALUE,... for both Readers (effort=balanced,...)")
    ap.add_argument("--hold", type=int, default=4, help="frames per photo (default 4)")
    ap.add_argument("--drift", type=float, default=3.0, help="px a held photo moves a frame (default 3)")
    ap.add_argument("--step", type=int, default=1, help="every N-th photo (default 1: all)")
    args = ap.parse_args(argv)

    kw = parse_params(args.reader.split(",")) if args.reader else {}
    ds = datasets.read_manifest(args.folder.name, args.folder)
    size = datasets.parse_size(args.fit)
    photos = [datasets.fit(datasets.load_grey(it.path), size)[0] for it in ds.items[::max(args.step, 1)]]
    readers = [qrreader.Reader(**kw), qrreader.Reader(**dict(kw, track=True))]
    for r in readers:
        r.decode(photos[0])
    names = ("untracked", "tracked")

    ms, codes, tracked = [[], []], [0, 0], 0
    for i, photo in enumerate(photos):
        for r in readers:
            r.forget()
        for k, frame in enumerate(held(photo, args.hold, args.drift)):
            for j in ((0, 1) if (i + k) % 2 else (1, 0)):
                t = time.perf_counter()
                got = readers[j].decode(frame)
                dt = 1e3 * (time.perf_counter() - t)
                if k:
                    ms[j].append(dt)
                    codes[j] += len(got)
                    tracked += readers[j].last_stats.tracked
    print(f"{len(photos)} photos of {ds.name}, fitted to {args.fit}, Reader({args.reader}), each for {args.hold} "
          f"frames moving {args.drift:g} px a frame; frames 2-{args.hold}:\n")
    print("| reader | codes reported | median ms | p90 ms | p99 ms | max ms | sum s |\n|---|---|---|---|---|---|---|")
    for j in (0, 1):
        print(row(names[j], codes[j], ms[j]))
    print(f"\ntracked reads: {tracked}; sum tracked/untracked {sum(ms[1]) / max(sum(ms[0]), 1e-9):.2f}\n")

    ms, codes = [[], []], [0, 0]
    for r in readers:
        r.forget()
    for i, photo in enumerate(photos):
        for j in ((0, 1) if i % 2 else (1, 0)):
            t = time.perf_counter()
            codes[j] += len(readers[j].decode(photo))
            ms[j].append(1e3 * (time.perf_counter() - t))
    print("The photos in turn (nothing to track):\n")
    print("| reader | codes reported | median ms | p90 ms | p99 ms | max ms | sum s |\n|---|---|---|---|---|---|---|")
    for j in (0, 1):
        print(row(names[j], codes[j], ms[j]))
    print(f"\nsum tracked/untracked {sum(ms[1]) / max(sum(ms[0]), 1e-9):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
