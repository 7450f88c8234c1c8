"""The speed/rate front (issue 14): codes read vs time per image, per reader configuration, set and camera size.

Every reader configuration (a spec: ``qrreader:effort=fast,deadline_ms=200`` passes its keywords to
qrreader.Reader; ``zxingcpp:try_rotate=false,...`` to zxingcpp.read_barcodes, ``zxingcpp-fast`` all three try_*
off; ``zbar``, ``opencv``) reads every image of the sets, at native size and fitted (cv2.INTER_AREA, never up,
labels scaled alike) to each --sizes camera frame, in one process, the readers in turn on each image (their order rotating from image to image), one
wall-clock time (time.perf_counter) and process CPU time each. Scored as bench/quality.py scores (bench/scoring.py:
BoofCV's overlap rule for corner-labelled images, text equality for the text sets, every report a false positive
on the no-code sets, which are also read inverted). Images of categories in --exclude-categories and symbologies
qrreader does not target are left out. An image that needs no scaling at a size is read once and counted at every
such size (the same bytes).

    .venv/bin/python -m bench.front ../shared/data --limit 20                  # a quick look, all default readers
    .venv/bin/python -m bench.front ../shared/data --sets boofcv_qr_v3_dev --sizes 1920x1080 \\
        --readers "qrreader:effort=fast,qrreader:effort=balanced,qrreader,zxingcpp"

Writes --out/front.md (the tables, also printed) and --out/front.png (codes read vs median time, one point per
reader per set and size: the front); --csv FILE: one row per image x size x variant x reader.
"""
from __future__ import annotations

import argparse
import csv
import os
import platform
import subprocess
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List

import numpy as np

from bench import datasets, peers
from bench.scoring import score_image

try:
    from tqdm import tqdm
except ImportError:  # pragma: no cover
    tqdm = None

ROOT = Path(__file__).resolve().parents[1]
SETS = "boofcv_qr_v3_dev,zxing_java_qrcode,zxingcpp_qrcode,zxingcpp_falsepositives"
READERS = "qrreader,zxingcpp,zxingcpp-fast,zbar,opencv"
SIZES = "native,1920x1080,640x480"
REFERENCE = "zxingcpp"  # the ratio columns divide by this reader's figures


@dataclass
class Cell:
    """One reader on one group of images at one size."""
    images: int = 0
    n: int = 0
    found: int = 0
    passed: int = 0
    fp: int = 0
    errors: int = 0
    ms: List[float] = field(default_factory=list)
    cpu_ms: List[float] = field(default_factory=list)

    def add(self, sc, call):
        self.images += 1
        self.n, self.found, self.passed, self.fp = self.n + sc.n, self.found + sc.found, \
            self.passed + int(sc.passed), self.fp + sc.fp
        self.errors += int(bool(call.error))
        self.ms.append(call.ms)
        self.cpu_ms.append(call.cpu_ms)

    def stat(self, q):
        return float(np.percentile(self.ms, q)) if self.ms else float("nan")


def group_names(sets) -> Dict[tuple, str]:
    """{(set, kind): table group}: the set's name, with the kind added where a set holds several kinds."""
    out = {}
    for ds in sets:
        kinds = sorted({it.kind for it in ds.items})
        for k in kinds:
            out[(ds.name, k)] = ds.name if len(kinds) == 1 else f"{ds.name} ({'labelled' if k == 'corners' else k})"
    return out


def make_readers(specs, log):
    readers, unavailable = [], {}
    for spec in specs:
        try:
            a = peers.make_spec(spec)
        except peers.Unavailable as e:
            unavailable[spec] = str(e)
            log(f"reader {spec} unavailable: {e}")
            continue
        try:
            a.decode(peers.warm_up_image())  # not timed: kernel builds, lazy init
        except Exception as e:  # noqa: BLE001 - each image will count its own errors
            log(f"reader {spec}: warm-up call raised {peers.one_line(e)}")
        readers.append(a)
    return readers, unavailable


def run(args, log):
    peers.install_alarm()
    sizes = [(s.strip(), datasets.parse_size(s)) for s in args.sizes.split(",") if s.strip()]
    readers, unavailable = make_readers(peers.split_specs(args.readers), log)
    excluded = {c for c in args.exclude_categories.split(",") if c}
    sets = datasets.load_sets(args.data, [p for p in args.sets.split(",") if p], "auto", log)
    for ds in sets:
        ds.items = datasets.subsample([it for it in ds.items if it.targeted and it.category not in excluded],
                                      args.limit)
    groups = group_names(sets)
    cells: Dict[tuple, Cell] = defaultdict(Cell)   # (group, size, reader) -> Cell
    scaled: Dict[tuple, int] = defaultdict(int)    # (group, size) -> images scaled down at that size
    rows, problems = [], []
    total = sum(len(ds.items) for ds in sets)
    bar = tqdm(total=total, unit="img", file=sys.stderr, disable=args.quiet) if tqdm else None
    turn = 0
    t_start = time.perf_counter()
    for ds in sets:
        for it in ds.items:
            try:
                grey0 = datasets.load_grey(it.path)
            except OSError as e:
                problems.append(f"{ds.name}/{it.file}: {e}")
                log(f"unreadable, skipped: {ds.name}/{it.file}: {e}")
                continue
            done = {}  # (shape, variant) -> {reader: Call}: an unscaled image is read once for every size
            for size_label, size in sizes:
                img, sx, sy = datasets.fit(grey0, size)
                truth = datasets.scale_truth(it.truth, sx, sy)
                scaled[(groups[(ds.name, it.kind)], size_label)] += int(img is not grey0)
                variants = [("", img)]
                if it.kind == "empty" and not args.no_inverted:
                    variants.append((" inverted", np.ascontiguousarray(255 - img)))
                for variant, im in variants:
                    key = (im.shape, variant)
                    if key not in done:
                        order = readers[turn % len(readers):] + readers[:turn % len(readers)] if readers else []
                        turn += 1
                        done[key] = {a.name: peers.timed_decode(a, im, args.timeout) for a in order}
                    for a in readers:
                        call = done[key][a.name]
                        sc = score_image(truth, call.reports)
                        cells[(groups[(ds.name, it.kind)] + variant, size_label, a.name)].add(sc, call)
                        if call.error:
                            problems.append(f"{a.name} {ds.name}/{it.file} {size_label}{variant}: {call.error}")
                        rows.append([ds.name, it.file, size_label, f"{im.shape[1]}x{im.shape[0]}", variant.strip(),
                                     a.name, sc.n, sc.found, sc.fp, f"{call.ms:.2f}", f"{call.cpu_ms:.2f}",
                                     call.error])
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    meta = dict(readers=[(a.name, a.version) for a in readers], unavailable=unavailable, sizes=[s for s, _ in sizes],
                sets=[(ds.name, len(ds.items)) for ds in sets], problems=problems + [p for ds in sets for p in ds.problems],
                wall_s=time.perf_counter() - t_start, excluded=sorted(excluded), limit=args.limit,
                args=getattr(args, "argv_text", ""), machine=machine(), commit=commit(),
                load=os.getloadavg() if hasattr(os, "getloadavg") else None, scaled=dict(scaled))
    return cells, rows, meta


def machine() -> str:
    cpu = "?"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{platform.platform()}, {cpu}, {os.cpu_count()} CPUs, Python {platform.python_version()}"


def commit() -> str:
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return (head or "?") + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "?"


# ------------------------------------------------------------------ report

def _ratio(a, b):
    return f"{a / b:.1f}x" if b and b == b and a == a else "–"


def render(cells, meta) -> str:
    names = [n for n, _ in meta["readers"]]
    L = ["# Speed/rate front (issue 14)\n"]
    w = L.append
    w(f"- machine: {meta['machine']}" + (f"; load average at start {tuple(round(x, 2) for x in meta['load'])}"
                                         if meta["load"] else ""))
    w(f"- commit: {meta['commit']}; command: `python -m bench.front {meta['args']}`")
    w(f"- wall time: {meta['wall_s']:.0f} s; sets: " + ", ".join(f"{n} ({k} images)" for n, k in meta["sets"])
      + (f" (--limit {meta['limit']} per set, round-robin over categories)" if meta["limit"] else ""))
    for name, ver in meta["readers"]:
        w(f"- `{name}`: {ver}")
    for name, why in meta["unavailable"].items():
        w(f"- `{name}`: **unavailable** — {why}")
    w(f"- left out: categories {', '.join(meta['excluded']) or 'none'}, symbologies other than QR Code")
    if meta["problems"]:
        w(f"- problems (errors count as misses): {len(meta['problems'])}; first: " + "; ".join(meta["problems"][:5]))
    w("\nOne wall-clock time per reader and image (ms); readers in turn on each image, one process. Codes read: "
      "BoofCV's rule (overlap > 0.1, decoded) on labelled photos, exact text on the text sets. Ratios: over "
      f"`{REFERENCE}` in the same run.\n")
    groups = list(dict.fromkeys(g for g, _, _ in cells))
    for g in groups:
        for size in meta["sizes"]:
            present = [n for n in names if (g, size, n) in cells]
            if not present:
                continue
            c0 = cells[(g, size, present[0])]
            empty = c0.n == 0
            base = g.replace(" inverted", "")
            if size != "native" and "native" in meta["sizes"] and not meta["scaled"].get((base, size)):
                w(f"## {g}, {size}: no image needed scaling, the figures at native size hold\n")
                continue
            w(f"## {g}, {size} ({c0.images} images" + ("" if empty else f", {c0.n} codes") + ")\n")
            ref = cells.get((g, size, REFERENCE))
            if empty:
                w("| reader | codes reported (must be 0) | median ms | max ms | sum s | errors |")
                w("|---|---|---|---|---|---|")
            else:
                w("| reader | codes read | images all read | false pos. | median ms | p90 | p99 | max | sum s | "
                  "CPU s | median / zxingcpp | p99 / zxingcpp | errors |")
                w("|---" * 13 + "|")
            for n in present:
                c = cells[(g, size, n)]
                if empty:
                    w(f"| {n} | {c.fp} | {c.stat(50):.1f} | {max(c.ms):.0f} | {sum(c.ms) / 1e3:.2f} | {c.errors} |")
                    continue
                w(f"| {n} | {c.found} ({100 * c.found / c.n:.1f} %) | {c.passed}/{c.images} | {c.fp} | "
                  f"{c.stat(50):.1f} | {c.stat(90):.1f} | {c.stat(99):.0f} | {max(c.ms):.0f} | {sum(c.ms) / 1e3:.2f} | "
                  f"{sum(c.cpu_ms) / 1e3:.2f} | {_ratio(c.stat(50), ref.stat(50)) if ref else '–'} | "
                  f"{_ratio(c.stat(99), ref.stat(99)) if ref else '–'} | {c.errors} |")
            w("")
    return "\n".join(L)


def chart(cells, meta, path) -> bool:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    names = [n for n, _ in meta["readers"]]
    groups = [g for g in dict.fromkeys(g for g, _, _ in cells)
              if any(cells[k].n for k in cells if k[0] == g)]
    sizes = meta["sizes"]
    if not groups or not names:
        return False
    fig, axes = plt.subplots(len(groups), len(sizes), figsize=(4.2 * len(sizes), 3.4 * len(groups)),
                             squeeze=False)
    markers = "os^Dv<>pPX*h"
    for r, g in enumerate(groups):
        for c, size in enumerate(sizes):
            ax = axes[r, c]
            for k, n in enumerate(names):
                cell = cells.get((g, size, n))
                if not cell or not cell.n:
                    continue
                ax.scatter([max(cell.stat(50), 1e-2)], [100 * cell.found / cell.n], marker=markers[k % len(markers)],
                           s=45, label=n, color=f"C{k % 10}")
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())     # minor labels of a short decade overlap
            ax.set_ylim(0, 103)
            ax.set_title(f"{g}, {size}", fontsize=9)
            ax.set_xlabel("median ms per image", fontsize=8)
            ax.set_ylabel("% codes read", fontsize=8)
            ax.grid(alpha=0.3, which="both")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=min(len(names), 3), loc="upper center", frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.5 / fig.get_size_inches()[1]))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def build_parser():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("data", nargs="*", default=[str(ROOT.parent / "shared" / "data")],
                   help="folder with set folders holding a manifest.csv (default: ../shared/data)")
    p.add_argument("--readers", default=READERS, help="comma list of reader specs (default: %(default)s)")
    p.add_argument("--sets", default=SETS, help="comma list of set names or globs (default: %(default)s)")
    p.add_argument("--sizes", default=SIZES, help="native and/or WxH camera frames (default: %(default)s)")
    p.add_argument("--limit", type=int, default=0, help="at most N images per set, round-robin over categories")
    p.add_argument("--exclude-categories", default="many", help="categories left out (default: %(default)s)")
    p.add_argument("--no-inverted", action="store_true", help="no-code sets: skip the inverted images")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per call before it counts as a miss")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "figures", help="front.md, front.png go here")
    p.add_argument("--csv", type=Path, help="one row per image x size x variant x reader")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    args.argv_text = " ".join(sys.argv[1:] if argv is None else argv)
    try:
        for s in args.sizes.split(","):
            datasets.parse_size(s)
        peers.split_specs(args.readers)
    except ValueError as e:
        print(f"front: {e}", file=sys.stderr)
        return 2
    cells, rows, meta = run(args, log=lambda m: print(m, file=sys.stderr))
    if not meta["readers"] or not cells:
        print("front: nothing was read (no reader available, or no image in the sets)", file=sys.stderr)
        return 1
    md = render(cells, meta)
    print(md)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "front.md").write_text(md + "\n", encoding="utf-8")
    chart(cells, meta, args.out / "front.png")
    if args.csv:
        with open(args.csv, "w", newline="", encoding="utf-8") as f:
            wr = csv.writer(f)
            wr.writerow(["set", "file", "size", "pixels", "variant", "reader", "n", "found", "fp", "ms", "cpu_ms",
                         "error"])
            wr.writerows(rows)
    print(f"wrote {args.out}/front.md, front.png" + (f", {args.csv}" if args.csv else ""), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
