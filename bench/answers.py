#!/usr/bin/env python3
"""The reader's answers image by image, for checking that a change reads exactly what it read before.

    python -m bench.answers ../shared/data --backend numpy --out before.jsonl    # one JSON line per image x rotation
    python -m bench.answers --diff before.jsonl after.jsonl                       # exit 1 when they differ

Every image of every set (a folder with manifest.csv) is read grey, as bench/quality.py reads it; corner-labelled
images at 0 degrees, the others at 0, 90, 180 and 270 (cv2.rotate). A line holds the codes read (text, payload
hex, corners rounded to 1e-4 px, in the reader's order). `--diff` reports images whose texts or payloads differ,
or whose corners moved by more than --tol px (0.01).
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROTATIONS = {0: None, 90: cv2.ROTATE_90_CLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_COUNTERCLOCKWISE}


def _items(root: Path):
    """(set, file, path, labelled) of every manifest row below root."""
    for manifest in sorted(root.rglob("manifest.csv")):
        set_name = manifest.parent.name
        with open(manifest, newline="") as f:
            for row in csv.DictReader(f):
                corners = json.loads(row.get("corners") or "[]")
                yield set_name, row["file"], manifest.parent / row["file"], bool(corners)


def _load(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_IGNORE_ORIENTATION)
    if img is None:
        from PIL import Image
        img = np.asarray(Image.open(path).convert("L"))
    return img


def record(root: Path, out: Path, params: dict) -> None:
    import qrreader
    reader = qrreader.Reader(**params)
    t0 = time.perf_counter()
    n = 0
    with open(out, "w") as f:
        for set_name, file, path, labelled in _items(root):
            grey = _load(path)
            for rot in ([0] if labelled else sorted(ROTATIONS)):
                img = grey if ROTATIONS[rot] is None else cv2.rotate(grey, ROTATIONS[rot])
                codes = reader.decode(img)
                f.write(json.dumps({"set": set_name, "file": file, "rotation": rot,
                                    "codes": [{"text": c.text, "data": c.data.hex(),
                                               "corners": np.round(c.corners, 4).tolist()} for c in codes]}) + "\n")
                n += 1
    print(f"{n} image x rotation runs, {time.perf_counter() - t0:.0f} s, backend {reader.backend_name} -> {out}")


def diff(a: Path, b: Path, tol: float) -> int:
    def load(p):
        return {(r["set"], r["file"], r["rotation"]): r["codes"] for r in map(json.loads, open(p))}
    ra, rb = load(a), load(b)
    bad = 0
    for key in sorted(set(ra) | set(rb)):
        ca, cb = ra.get(key), rb.get(key)
        same = ca is not None and cb is not None and len(ca) == len(cb) and all(
            x["text"] == y["text"] and x["data"] == y["data"]
            and np.abs(np.subtract(x["corners"], y["corners"])).max() <= tol for x, y in zip(ca, cb))
        if not same:
            bad += 1
            print(f"{key}: {[c['text'] for c in ca or []]} -> {[c['text'] for c in cb or []]}")
    print(f"{len(set(ra) | set(rb))} runs compared, {bad} differ (texts, payloads, corners within {tol} px)")
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", type=Path, help="folder holding the sets (manifest.csv files)")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--backend", default="numpy")
    ap.add_argument("--param", action="append", default=[], help="KEY=VALUE passed to qrreader.Reader")
    ap.add_argument("--diff", nargs=2, type=Path, metavar=("A", "B"))
    ap.add_argument("--tol", type=float, default=0.01)
    args = ap.parse_args(argv)
    if args.diff:
        return diff(*args.diff, args.tol)
    if args.data is None or args.out is None:
        ap.error("DATA and --out are needed to record")
    params = {"backend": args.backend}
    for kv in args.param:
        k, v = kv.split("=", 1)
        params[k] = json.loads(v) if v[:1].isdigit() or v in ("true", "false", "null") else v
    record(args.data, args.out, params)
    return 0


if __name__ == "__main__":
    sys.exit(main())
