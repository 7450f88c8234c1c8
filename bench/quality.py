#!/usr/bin/env python3
"""Quality harness: how many real-world QR codes qrreader and its peers read, with the same rule, on the same images.

Usage (from the repository root):

    .venv/bin/python -m bench.quality ../shared/data --out out/quality
    .venv/bin/python -m bench.quality ../shared/data --readers zbar,zxingcpp,opencv --sets boofcv* --limit 30
    .venv/bin/python -m bench.quality /some/other/folder/with/manifest.csv/files --readers qrreader-numpy

DATA is a folder with a manifest.csv, or with set folders that each hold one (columns file, n_codes,
expected_texts, corners, category, notes).  Scoring (see bench/scoring.py and bench/README.md):

* images with corner labels: a labelled code is found when area(label ∩ reported quad) / area(label) > 0.1 (BoofCV);
  only decoded codes count; one report per label (greedy, largest overlap first); leftovers are false positives.
* images with expected texts only: exact text equality (``hex:`` entries compare bytes); an image passes when all its
  codes are read; scored at every --rotations angle (cv2.rotate).
* images with n_codes == 0: every report is a false positive.

Writes DIR/quality.md, DIR/quality.png, DIR/per_image.csv and DIR/errors.log with --out DIR; prints the tables.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import statistics
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from bench import anchors, datasets, peers
from bench.peers import run_detect, run_reader
from bench.scoring import Report, Truth, score_image

try:
    from tqdm import tqdm
except ImportError:  # pragma: no cover
    tqdm = None


# ------------------------------------------------------------------ running

@dataclass
class Row:
    set: str
    file: str
    group: str
    kind: str
    rotation: int
    reader: str
    n: int = 0
    found: int = 0
    fp: int = 0
    misread: int = 0
    passed: bool = False
    ms: float = float("nan")
    error: str = ""
    located: Optional[int] = None     # labels located by detect() (corner images, readers with detect)
    found_located: Optional[int] = None  # labels located and decoded
    texts: List[str] = field(default_factory=list)


def run(args, log=print):
    peers.install_alarm()
    readers, unavailable = [], {}
    params = peers.parse_params(args.param)
    for name in [r.strip() for r in args.readers.split(",") if r.strip()]:
        try:
            a = peers.make(name, args.backend, params)
        except peers.Unavailable as e:
            unavailable[name] = str(e)
            log(f"reader {name} unavailable: {e}")
            continue
        except Exception as e:  # an adapter bug: leave the reader out, keep the run
            unavailable[name] = f"set-up failed: {type(e).__name__}: {e}"
            log(f"reader {name} unavailable: set-up failed: {type(e).__name__}: {e}")
            continue
        try:
            a.decode(peers.warm_up_image())  # not timed: kernel builds, lazy init
        except Exception as e:  # keep the reader: each image will count its own errors
            log(f"reader {name}: warm-up call raised {type(e).__name__}: {e}")
        readers.append(a)
    rotations = [int(r) % 360 for r in str(args.rotations).split(",") if r.strip() != ""] or [0]
    if 0 not in rotations:
        rotations = [0] + rotations
    sets = datasets.load_sets(args.data, [p for p in (args.sets or "").split(",") if p], args.text_rule, log)
    for ds in sets:
        ds.items = datasets.subsample(ds.items, args.limit)

    units = sum(1 if it.kind == "corners" else len(rotations) for ds in sets for it in ds.items)
    bar = tqdm(total=units, unit="img", file=sys.stderr, dynamic_ncols=True,
               disable=args.quiet or tqdm is None) if tqdm else None
    say = (lambda m: tqdm.write(m, file=sys.stderr)) if bar is not None else (lambda m: print(m, file=sys.stderr))

    rows: List[Row] = []
    unreadable: List[str] = []
    errors: List[str] = []
    t_start = time.perf_counter()
    for ds in sets:
        for it in ds.items:
            rots = [0] if it.kind == "corners" else rotations
            try:
                grey0 = datasets.load_grey(it.path)
            except OSError as e:
                unreadable.append(f"{ds.name}/{it.file}: {e}")
                say(f"unreadable, skipped: {ds.name}/{it.file}: {e}")
                if bar is not None:
                    bar.update(len(rots))
                continue
            for rot in rots:
                img = datasets.rotate(grey0, rot)
                for a in readers:
                    reports, ms, err = run_reader(a, img, args.timeout)
                    if err:
                        errors.append(f"{a.name} {ds.name}/{it.file} rot={rot}: {err}")
                        say(f"error: {a.name} on {ds.name}/{it.file} rot={rot}: {err}")
                    try:
                        sc = score_image(it.truth, reports)
                    except Exception as e:  # a malformed report: count as a miss
                        errors.append(f"{a.name} {ds.name}/{it.file} rot={rot}: scoring: {type(e).__name__}: {e}")
                        sc = score_image(it.truth, [])
                        err = err or f"scoring: {e}"
                    row = Row(ds.name, it.file, it.group, it.kind, rot, a.name, sc.n, sc.found, sc.fp, sc.misread,
                              sc.passed, ms, err, texts=[r.text for r in reports])
                    if it.kind == "corners" and a.has_detect and not args.no_detect:
                        quads, derr = run_detect(a, img, args.timeout)
                        if derr:
                            errors.append(f"{a.name} {ds.name}/{it.file}: {derr}")
                            say(f"error: {a.name} on {ds.name}/{it.file}: {derr}")
                        else:
                            loc = score_image(Truth(n_codes=sc.n, corners=it.truth.corners),
                                              [Report("", b"", q) for q in quads or []])
                            row.located = loc.found
                            row.found_located = len(set(loc.matched) & set(sc.matched))
                    rows.append(row)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix_str(f"{ds.name}/{it.file}"[-40:], refresh=False)
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - t_start
    meta = {
        "readers": [(a.name, a.version, a.has_detect) for a in readers],
        "unavailable": unavailable,
        "rotations": rotations,
        "sets": [(ds.name, str(ds.dir), len(ds.items)) for ds in sets],
        "problems": [p for ds in sets for p in ds.problems],
        "unreadable": unreadable,
        "errors": errors,
        "wall_s": wall,
        "machine": f"{platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        "load_at_start": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "args": getattr(args, "argv_text", " ".join(sys.argv[1:])),
        "limit": args.limit,
        "excluded": set(args.exclude_categories.split(",")) if args.exclude_categories else set(),
        "items": {ds.name: ds.items for ds in sets},
    }
    return rows, meta


# ------------------------------------------------------------------ aggregation

@dataclass
class Agg:
    images: int = 0
    n: int = 0
    found: int = 0
    passed: int = 0
    fp: int = 0
    misread: int = 0
    errors: int = 0
    reported: int = 0
    ms: List[float] = field(default_factory=list)
    located: int = 0
    found_located: int = 0
    located_images: int = 0

    def add(self, r: Row):
        self.images += 1
        self.n += r.n
        self.found += r.found
        self.passed += int(r.passed)
        self.fp += r.fp
        self.misread += r.misread
        self.errors += int(bool(r.error))
        self.reported += len(r.texts)
        if r.ms == r.ms:
            self.ms.append(r.ms)
        if r.located is not None:
            self.located += r.located
            self.found_located += r.found_located
            self.located_images += 1


def aggregate(rows):
    """{(set, group, reader, rotation): Agg} plus {(set, group, reader): Agg over all rotations}."""
    by_rot, by_all = defaultdict(Agg), defaultdict(Agg)
    for r in rows:
        by_rot[(r.set, r.group, r.reader, r.rotation)].add(r)
        by_all[(r.set, r.group, r.reader)].add(r)
    return by_rot, by_all


def pct(a, b):
    return 100.0 * a / b if b else float("nan")


def cell(a, b):
    return f"{a}/{b} ({pct(a, b):.1f}%)" if b else "–"


def med(ms):
    return f"{statistics.median(ms):.1f}" if ms else "–"


# ------------------------------------------------------------------ report

def groups_of(items):
    """Ordered {group: (kind, images, codes)} for a set's items; a mixed group takes corners > text > empty."""
    rank = {"corners": 2, "text": 1, "empty": 0}
    out = {}
    for it in items:
        k, im, n = out.get(it.group, (it.kind, 0, 0))
        k = max(k, it.kind, key=rank.get)
        out[it.group] = (k, im + 1, n + (len(it.truth.corners) if it.truth.corners else it.truth.n_codes))
    return dict(sorted(out.items()))


def render(rows, meta) -> str:
    by_rot, by_all = aggregate(rows)
    names = [r[0] for r in meta["readers"]]
    rots = meta["rotations"]
    excluded = meta["excluded"]
    L = []
    w = L.append
    w("# qrreader quality benchmark\n")
    w(f"- machine: {meta['machine']}; load average at start {tuple(round(x, 2) for x in meta['load_at_start'])}"
      if meta["load_at_start"] else f"- machine: {meta['machine']}")
    w(f"- command: `python -m bench.quality {meta['args']}`")
    w(f"- wall time: {meta['wall_s']:.0f} s for {len(rows)} reader×image runs"
      + (f" (--limit {meta['limit']} per set)" if meta["limit"] else ""))
    for name, ver, det in meta["readers"]:
        w(f"- `{name}`: {ver}" + ("; detect() available" if det else ""))
    for name, why in meta["unavailable"].items():
        w(f"- `{name}`: **unavailable** — {why}")
    w(f"- rotations for text-labelled and empty images: {', '.join(str(r) for r in rots)}°; "
      "corner-labelled images at 0° only")
    if meta["unreadable"]:
        w(f"- unreadable images skipped: {len(meta['unreadable'])}: " + "; ".join(meta["unreadable"][:10]))
    if meta["problems"]:
        w(f"- manifest rows skipped: {len(meta['problems'])}: " + "; ".join(meta["problems"][:10]))
    err_by_reader = defaultdict(int)
    for e in meta["errors"]:
        err_by_reader[e.split(" ", 1)[0]] += 1
    if err_by_reader:
        w("- reader errors (counted as misses): " + ", ".join(f"{k} {v}" for k, v in err_by_reader.items()))
    w("")
    w("Rule: corner labels — found when area(label ∩ quad)/area(label) > 0.1, decoded codes only, one report per "
      "label; text — exact equality, an image passes when all its codes are read; no-code images — every report is "
      "a false positive. Totals leave out " + (", ".join(sorted(excluded)) if excluded else "nothing")
      + " and symbologies qrreader does not target (groups marked [MicroQRCode], [rMQRCode], ...).\n")

    # ---------- summary
    w("## Summary\n")
    w("| reader | codes found (corner-labelled, 0°) | images passed (text, 0°) | images passed (text, all rotations) "
      "| false positives (no-code images, all rotations) | misreads (text images) | median ms/image |")
    w("|---|---|---|---|---|---|---|")
    for name in names:
        cf = cn = tp = ti = tpa = tia = fpe = mr = 0
        allms = []
        for ds_name, items in meta["items"].items():
            for g, (kind, nim, ncode) in groups_of(items).items():
                if _excluded(g, excluded):
                    continue
                a0 = by_rot.get((ds_name, g, name, 0), Agg())
                aa = by_all.get((ds_name, g, name), Agg())
                allms += aa.ms
                if kind == "corners":
                    cf, cn = cf + a0.found, cn + a0.n
                elif kind == "text":
                    tp, ti = tp + a0.passed, ti + a0.images
                    tpa, tia = tpa + aa.passed, tia + aa.images
                    mr += aa.misread
                else:
                    fpe += aa.fp
        w(f"| {name} | {cell(cf, cn)} | {cell(tp, ti)} | {cell(tpa, tia)} | {fpe} | {mr} | {med(allms)} |")
    w("")

    for ds_name, items in meta["items"].items():
        groups = groups_of(items)
        if not groups:
            continue
        nimg = sum(v[1] for v in groups.values())
        w(f"## {ds_name} ({nimg} images)\n")
        corner_g = [g for g, v in groups.items() if v[0] == "corners"]
        text_g = [g for g, v in groups.items() if v[0] == "text"]
        empty_g = [g for g, v in groups.items() if v[0] == "empty"]
        pub = any(anchors.boofcv_published(ds_name, g) for g in corner_g)

        if corner_g:
            w("### Codes found at 0° (corner labels, overlap > 0.1, decoded)\n")
            hdr = "| category | images | codes | " + " | ".join(names)
            hdr += (" | published full-set % " + "/".join(anchors.BOOFCV_V3_PUBLISHED_COLUMNS) if pub else "")
            w(hdr + " |")
            w("|---" * (3 + len(names) + int(pub)) + "|")
            tot = defaultdict(lambda: [0, 0])
            means = defaultdict(list)
            ordered = sorted(corner_g, key=lambda g: _excluded(g, excluded))
            for g in ordered:
                _, nim, ncode = groups[g]
                ex = _excluded(g, excluded)
                cells = []
                for name in names:
                    a = by_rot.get((ds_name, g, name, 0), Agg())
                    cells.append(cell(a.found, a.n))
                    if not ex:
                        tot[name][0] += a.found
                        tot[name][1] += a.n
                        if a.n:
                            means[name].append(pct(a.found, a.n))
                p = anchors.boofcv_published(ds_name, g)
                extra = (" | " + ("/".join(f"{x:g}" for x in p) if p else "–")) if pub else ""
                w(f"| {g}{' (excluded)' if ex else ''} | {nim} | {ncode} | " + " | ".join(cells) + extra + " |")
            w("| **total** | | | " + " | ".join(f"**{cell(*tot[n])}**" for n in names) + (" | " if pub else "") + " |")
            w("| mean of categories | | | " + " | ".join(
                f"{statistics.mean(means[n]):.1f}%" if means[n] else "–" for n in names) + (" | " if pub else "") + " |")
            w("")

        if text_g:
            w("### Images read correctly (all codes, exact text) at " + "/".join(f"{r}°" for r in rots) + "\n")
            w("| category | images | codes | " + " | ".join(names) + " | maintainers' minimum |")
            w("|---" * (4 + len(names)) + "|")
            tot = defaultdict(lambda: [0] * len(rots))
            tot_n = 0
            for g in sorted(text_g, key=lambda g: _excluded(g, excluded)):
                _, nim, ncode = groups[g]
                ex = _excluded(g, excluded)
                cells = []
                for name in names:
                    vals = [by_rot.get((ds_name, g, name, r), Agg()).passed for r in rots]
                    cells.append(" / ".join(str(v) for v in vals))
                    if not ex:
                        for k, v in enumerate(vals):
                            tot[name][k] += v
                if not ex:
                    tot_n += nim
                a = anchors.min_pass(ds_name, g, nim)
                anc = "–"
                if a:
                    anc = " / ".join(str(a[1][anchors.ROT_INDEX[r]]) if r in anchors.ROT_INDEX else "?" for r in rots)
                    anc += f" ({a[2]})"
                label = g + (" (excluded)" if ex else "")
                w(f"| {label} | {nim} | {ncode} | " + " | ".join(cells) + f" | {anc} |")
            w(f"| **total** | {tot_n} | | " + " | ".join(
                "**" + " / ".join(f"{v}" for v in tot[n]) + f"** ({pct(sum(tot[n]), tot_n * len(rots)):.1f}%)"
                for n in names) + " | |")
            w("")

        if empty_g:
            w("### No-code images: codes reported (must be 0), summed over " + "/".join(f"{r}°" for r in rots) + "\n")
            w("| category | images | " + " | ".join(names) + " |")
            w("|---" * (2 + len(names)) + "|")
            for g in empty_g:
                _, nim, _ = groups[g]
                cells = []
                for name in names:
                    a = by_all.get((ds_name, g, name), Agg())
                    bad = sum(1 for r in rows if r.set == ds_name and r.group == g and r.reader == name and r.fp)
                    cells.append(f"{a.fp} ({bad} runs with a report)" if a.fp else "0")
                w(f"| {g} | {nim} | " + " | ".join(cells) + " |")
            w("")

        w("### False positives / misreads / errors per category (all rotations)\n")
        w("FP = reports matching no code (includes duplicates and misreads), MR = wrong text, E = reader raised.\n")
        w("| category | " + " | ".join(names) + " |")
        w("|---" * (1 + len(names)) + "|")
        for g in groups:
            cells = []
            for name in names:
                a = by_all.get((ds_name, g, name), Agg())
                cells.append(f"{a.fp} / {a.misread} / {a.errors}")
            w(f"| {g} | " + " | ".join(cells) + " |")
        w("")

        w("### Median time per image, ms (all rotations)\n")
        w("| category | " + " | ".join(names) + " |")
        w("|---" * (1 + len(names)) + "|")
        for g in groups:
            w(f"| {g} | " + " | ".join(med(by_all.get((ds_name, g, n), Agg()).ms) for n in names) + " |")
        w("")

        stage_readers = [n for n, _, det in meta["readers"] if n.startswith("qrreader")]
        if corner_g and stage_readers:
            w("### qrreader losses per stage (corner-labelled, 0°)\n")
            for name in stage_readers:
                has_det = dict((n, d) for n, _, d in meta["readers"])[name]
                if not has_det:
                    w(f"`{name}`: no Reader.detect(), located-stage column skipped.\n")
                    continue
                w(f"`{name}`: located = a detect() quad overlaps the label > 0.1; decoded|located = share of "
                  "located codes that decode() read.\n")
                w("| category | codes | located | decoded | decoded \\| located |")
                w("|---|---|---|---|---|")
                tl = tf = tfl = tn = 0
                for g in corner_g:
                    a = by_rot.get((ds_name, g, name, 0), Agg())
                    w(f"| {g} | {a.n} | {cell(a.located, a.n)} | {cell(a.found, a.n)} | "
                      f"{cell(a.found_located, a.located)} |")
                    if not _excluded(g, excluded):
                        tl, tf, tfl, tn = tl + a.located, tf + a.found, tfl + a.found_located, tn + a.n
                w(f"| **total** | {tn} | {cell(tl, tn)} | {cell(tf, tn)} | {cell(tfl, tl)} |")
                w("")
    if meta["errors"]:
        w("## First reader errors\n")
        for e in meta["errors"][:20]:
            w(f"- {e}")
        w("")
    return "\n".join(L)


def _excluded(group, excluded):
    return group in excluded or "[" in group


def chart(rows, meta, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_rot, _ = aggregate(rows)
    names = [r[0] for r in meta["readers"]]
    panels = []
    for ds_name, items in meta["items"].items():
        gs = [(g, v[0]) for g, v in groups_of(items).items() if v[0] in ("corners", "text")]
        if gs:
            panels.append((ds_name, gs))
    if not panels or not names:
        return False
    fig, axes = plt.subplots(len(panels), 1, figsize=(max(8, 1.0 * max(len(g) for _, g in panels) + 3),
                                                      3.2 * len(panels)), squeeze=False)
    width = 0.8 / len(names)
    for ax, (ds_name, gs) in zip(axes[:, 0], panels):
        x = np.arange(len(gs))
        for k, name in enumerate(names):
            vals = []
            for g, kind in gs:
                a = by_rot.get((ds_name, g, name, 0), Agg())
                vals.append(pct(a.found, a.n) if kind == "corners" else pct(a.passed, a.images))
            ax.bar(x + (k - (len(names) - 1) / 2) * width, np.nan_to_num(vals), width, label=name)
        ax.set_xticks(x)
        ax.set_xticklabels([g for g, _ in gs], rotation=35, ha="right", fontsize=8)
        ax.set_ylim(0, 105)
        kinds = {k for _, k in gs}
        ax.set_ylabel("% codes found" if kinds == {"corners"} else "% images passed" if kinds == {"text"}
                      else "% found / passed")
        ax.set_title(f"{ds_name} (0°)", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=len(names), loc="upper center", frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_size_inches()[1]))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def write_outputs(rows, meta, out: Path, md: str):
    out.mkdir(parents=True, exist_ok=True)
    (out / "quality.md").write_text(md + "\n", encoding="utf-8")
    with open(out / "per_image.csv", "w", newline="", encoding="utf-8") as f:
        wr = csv.writer(f)
        wr.writerow(["set", "file", "category", "kind", "rotation", "reader", "n", "found", "fp", "misread",
                     "passed", "ms", "located", "found_located", "error", "texts"])
        for r in rows:
            wr.writerow([r.set, r.file, r.group, r.kind, r.rotation, r.reader, r.n, r.found, r.fp, r.misread,
                         int(r.passed), f"{r.ms:.2f}", "" if r.located is None else r.located,
                         "" if r.found_located is None else r.found_located, r.error,
                         json.dumps(r.texts, ensure_ascii=False)])
    (out / "errors.log").write_text("\n".join(meta["unreadable"] + meta["problems"] + meta["errors"]) + "\n",
                                    encoding="utf-8")
    chart(rows, meta, out / "quality.png")


def build_parser():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("data", nargs="+", help="folder with manifest.csv, or with set folders holding one")
    p.add_argument("--readers", default=peers.DEFAULT,
                   help=f"comma list of {', '.join(peers.KNOWN)} (default: %(default)s)")
    p.add_argument("--backend", default="auto", help="backend of the plain 'qrreader' reader (default: auto)")
    p.add_argument("--param", action="append", metavar="KEY=VALUE",
                   help="extra qrreader.Reader(**params) keyword (VALUE parsed as JSON, else string); repeatable")
    p.add_argument("--sets", default="", help="comma list of set names (globs allowed); default: all")
    p.add_argument("--limit", type=int, default=0, help="at most N images per set, round-robin over categories")
    p.add_argument("--rotations", default="0,90,180,270",
                   help="rotations (deg) for images without corner labels (default: %(default)s)")
    p.add_argument("--exclude-categories", default="many",
                   help="categories shown but left out of totals (default: %(default)s)")
    p.add_argument("--text-rule", default="auto", choices=["auto", "exact", "boofcv"],
                   help="auto: BoofCV normalisation (drop \\r, one trailing \\n) where the manifest notes ask for "
                        "it, exact elsewhere")
    p.add_argument("--timeout", type=float, default=60.0,
                   help="seconds per reader call before it counts as a miss (0 = none; Python-level alarm)")
    p.add_argument("--no-detect", action="store_true", help="skip qrreader's detect() stage column")
    p.add_argument("--out", type=Path, help="write quality.md, quality.png, per_image.csv, errors.log here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    args.argv_text = " ".join(sys.argv[1:] if argv is None else argv)
    try:
        peers.parse_params(args.param)
    except ValueError as e:
        print(f"quality: --param: {e}", file=sys.stderr)
        return 2
    rows, meta = run(args, log=lambda m: print(m, file=sys.stderr))
    md = render(rows, meta)
    print(md)
    if args.out:
        write_outputs(rows, meta, args.out, md)
        print(f"wrote {args.out}/quality.md, quality.png, per_image.csv, errors.log", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
