"""Per-factor-bin report on the labelled hard cases (issue 15): qrreader and its peers, BoofCV's rule.

Generates the set with bench/hardcases.py when DIR has no manifest.csv, scores it with bench/quality.py as it is
(its per_image.csv: codes found per image and reader), and writes the rate per factor bin per reader as a Markdown
table and PNG curves, the bins where the target reader is below the reference reader (the development target:
at least zxing-cpp's rate in every bin), and a check that the labels are exact (zxing-cpp's corners on the easy
bins against the labels).

    .venv/bin/python -m bench.hardcases_report                      # out/hardcases -> docs/figures/hardcases.*
    .venv/bin/python -m bench.hardcases_report out/hc --per-bin 8 --md out/hc.md --png out/hc.png
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np

from bench import hardcases

ROOT = Path(__file__).resolve().parents[1]
READERS = "qrreader-numpy,zxingcpp,zbar,opencv"
EASY = ("factor=nominal", "factor=module px=3.0", "factor=module px=4.0")  # bins for the label check


def score(set_dir: Path, score_dir: Path, readers: str, timeout: float, detect: bool = True) -> float:
    """bench/quality.py on the set (0 deg; with qrreader's detect() stage unless detect=False); returns its wall
    time in seconds."""
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "bench.quality", str(set_dir), "--readers", readers, "--rotations", "0",
           "--quiet", "--timeout", str(timeout), "--out", str(score_dir)] + ([] if detect else ["--no-detect"])
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def read_manifest(set_dir: Path):
    with open(set_dir / "manifest.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def rates(manifest, per_image_csv: Path):
    """{notes: {reader: [found, n]}} and the readers in the harness's order; a reader with a detect() stage
    also gets "<reader> located": [labels located, n]."""
    notes = {r["file"]: r["notes"] for r in manifest}
    out, readers = defaultdict(lambda: defaultdict(lambda: [0, 0])), []
    with open(per_image_csv, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            if r["file"] not in notes:
                continue
            if r["reader"] not in readers:
                readers.append(r["reader"])
            cell = out[notes[r["file"]]][r["reader"]]
            cell[0] += int(r["found"])
            cell[1] += int(r["n"])
            if r.get("located"):
                loc = out[notes[r["file"]]][r["reader"] + " located"]
                loc[0] += int(r["located"])
                loc[1] += int(r["n"])
    return out, readers


def bin_order():
    """(factor, bin label, notes) in BINS order."""
    return [(f, lab, hardcases.notes_of(f, lab)) for f, bins in hardcases.BINS.items() for lab, _ in bins]


def label_check(set_dir: Path, manifest):
    """zxing-cpp's corners minus the labels, per corner, on the easy bins: (offsets (k, 2), codes compared)."""
    import zxingcpp
    deltas = []
    for r in manifest:
        if r["notes"] not in EASY:
            continue
        grey = cv2.imread(str(set_dir / r["file"]), cv2.IMREAD_GRAYSCALE)
        labels = dict(zip(json.loads(r["expected_texts"]), json.loads(r["corners"])))
        for b in zxingcpp.read_barcodes(grey, formats=zxingcpp.BarcodeFormat.QRCode):
            if b.text in labels:
                p = b.position
                q = [(t.x, t.y) for t in (p.top_left, p.top_right, p.bottom_right, p.bottom_left)]
                deltas.append(np.asarray(q, float) - np.asarray(labels[b.text], float))
    return (np.concatenate(deltas) if deltas else np.zeros((0, 2))), len(deltas)


def _pct(c):
    return 100.0 * c[0] / c[1] if c[1] else float("nan")


def _cpu():
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def _os():
    try:
        for line in open("/etc/os-release", encoding="utf-8"):
            if line.startswith("PRETTY_NAME="):
                return line.split("=", 1)[1].strip().strip('"')
    except OSError:
        pass
    return platform.system()


def _commit():
    try:
        h = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "bench", "src"], cwd=ROOT, capture_output=True,
                               text=True).stdout
        return h.strip() + (" (bench/src modified)" if dirty.strip() else "")
    except OSError:
        return "?"


def render(res, readers, target, versus, meta, deltas, n_checked) -> str:
    L = []
    w = L.append
    located = [f"{target} located"] if any(f"{target} located" in c for c in res.values()) else []
    w("# Labelled hard cases: codes found per factor bin\n")
    w(f"- machine: {meta['machine']}; commit {meta['commit']}")
    w(f"- command: `python -m bench.hardcases_report{(' ' + meta['args']) if meta['args'] else ''}`")
    made = f"generated in {meta['gen_s']:.0f} s" if meta["gen_s"] is not None else "an existing set"
    w(f"- set: {meta['frames']} frames ({meta['size']}, {meta['per_bin']} per bin, seed {meta['seed']}), "
      f"{meta['codes']} codes; {made}, scored by bench/quality.py in {meta['score_s']:.0f} s")
    for line in meta["versions"]:
        w(f"- {line}")
    w("\nRule (bench/quality.py): a labelled code is found when it is decoded with its text and the reported quad "
      "covers > 10 % of the label (BoofCV). Bins: one factor varied, the others at nominal (module 3-4 px, tilt "
      "0-20°, optics blur σ 0.3-0.7 px, noise σ 1.5-4, PNG). ▼ marks a bin where "
      f"`{target}` finds fewer codes than `{versus}`."
      + (f" `{target} located`: labels that a quad of its detect() overlaps > 10 %, decoded or not (a code "
         "located but not read is lost in decoding, one not located in finding)." if located else "") + "\n")
    cols = readers + located
    w("| factor | bin | codes | " + " | ".join(cols) + " |")
    w("|---|---|---|" + "---|" * len(cols))
    below, tot = [], defaultdict(lambda: [0, 0])
    for factor, label, notes in bin_order():
        if notes not in res:
            continue
        cells = res[notes]
        n = max(c[1] for c in cells.values())
        worse = target in cells and versus in cells and cells[target][0] < cells[versus][0]
        if worse:
            below.append((factor, label or "-", cells[target], cells[versus]))
        row = []
        for r in cols:
            c = cells.get(r, [0, 0])
            tot[r][0] += c[0]
            tot[r][1] += c[1]
            row.append(f"{c[0]} ({_pct(c):.0f}%)" + (" ▼" if worse and r == target else ""))
        w(f"| {factor} | {label or '-'} | {n} | " + " | ".join(row) + " |")
    w(f"| **all bins** | | {max(c[1] for c in tot.values()) if tot else 0} | "
      + " | ".join(f"**{tot[r][0]} ({_pct(tot[r]):.1f}%)**" for r in cols) + " |")
    w("")
    w(f"## Bins where `{target}` is below `{versus}` ({len(below)})\n")
    for factor, label, a, b in below:
        w(f"- {factor} {label}: {a[0]}/{a[1]} vs {b[0]}/{b[1]} ({_pct(a) - _pct(b):+.0f} points)")
    if not below:
        w("- none")
    w("")
    w("## Label check\n")
    if len(deltas):
        fin = deltas.reshape(-1, 4, 2)[:, [0, 1, 3]].reshape(-1, 2)  # TL, TR, BL: corners of finder patterns
        mean = fin.mean(0)
        d = np.hypot(*(fin - 0.5).T)
        br = np.hypot(*(deltas.reshape(-1, 4, 2)[:, 2] - 0.5).T)
        w(f"zxing-cpp's reported corners minus the labels on {', '.join(EASY)}: {n_checked} codes. Finder "
          f"corners (TL, TR, BL): mean offset ({mean[0]:+.2f}, {mean[1]:+.2f}) px, i.e. zxing-cpp's integer "
          "positions are pixel-corner based, half a pixel right/down of the labels' pixel-centre convention "
          f"(OpenCV's); after that half-pixel shift the distance is median {np.median(d):.2f} px, 95th "
          f"percentile {np.percentile(d, 95):.2f} px, max {d.max():.2f} px. BR corner (no finder; zxing-cpp "
          f"extrapolates it, worst on version 1 without an alignment pattern): median {np.median(br):.2f} px, "
          f"max {br.max():.2f} px.")
    else:
        w("zxing-cpp read no code of the easy bins: labels not checked.")
    return "\n".join(L) + "\n"


def chart(res, readers, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    factors = [f for f in hardcases.BINS if f != "nominal"]
    cols = 4
    fig, axes = plt.subplots((len(factors) + cols - 1) // cols, cols, figsize=(16, 3.1 * ((len(factors) + 3) // 4)),
                             squeeze=False)
    nominal = res.get(hardcases.notes_of("nominal", ""), {})
    for ax, factor in zip(axes.flat, factors):
        bins = [(lab, hardcases.notes_of(factor, lab)) for lab, _ in hardcases.BINS[factor]]
        bins = [b for b in bins if b[1] in res]
        x = np.arange(len(bins))
        for k, r in enumerate(readers):
            ax.plot(x, [_pct(res[nt].get(r, [0, 0])) for _, nt in bins], marker="o", color=f"C{k}",
                    linestyle="none" if factor == "combo" else "-", label=r)
            if any(f"{r} located" in res[nt] for _, nt in bins):  # detect() stage: located, decoded or not
                ax.plot(x, [_pct(res[nt].get(f"{r} located", [0, 0])) for _, nt in bins], marker="x",
                        color=f"C{k}", linestyle="none" if factor == "combo" else ":", label=f"{r} located")
        ax.set_xticks(x)
        ax.set_xticklabels([lab.split("=", 1)[-1] if factor != "combo" else lab.replace(" ", "\n")
                            for lab, _ in bins], fontsize=7 if factor == "combo" else 8)
        key = bins[0][0].split("=")[0] if bins and factor not in ("combo", "occlusion") else ""
        ax.set_title(f"{factor}" + (f" ({key})" if key else ""), fontsize=10)
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(factors):]:
        ax.axis("off")
    for ax in axes[:, 0]:
        ax.set_ylabel("% codes found")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    nom = ", ".join(f"{r} {_pct(nominal[r]):.0f}%" for r in readers if r in nominal)
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), frameon=False, fontsize=9,
               title=f"nominal bin: {nom}" if nom else None, title_fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("set", nargs="?", default="out/hardcases", help="set folder (generated when it has no "
                    "manifest.csv; default: %(default)s)")
    ap.add_argument("--per-bin", type=int, default=16, help="frames per bin when generating (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="640x480", type=hardcases.parse_size, help="frame WxH when generating")
    ap.add_argument("--readers", default=READERS, help="bench/quality.py readers (default: %(default)s)")
    ap.add_argument("--target", default="qrreader-numpy")
    ap.add_argument("--versus", default="zxingcpp")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds per reader call (bench/quality.py)")
    ap.add_argument("--no-detect", action="store_true", help="skip the located column (qrreader's detect())")
    ap.add_argument("--md", type=Path, default=ROOT / "docs/figures/hardcases.md")
    ap.add_argument("--png", type=Path, default=ROOT / "docs/figures/hardcases.png")
    a = ap.parse_args(argv)
    set_dir = Path(a.set)
    t0, gen_s = time.perf_counter(), None
    if not (set_dir / "manifest.csv").is_file():
        hardcases.write_set(set_dir, a.per_bin, a.seed, a.size, log=lambda m: print(m, file=sys.stderr))
        gen_s = time.perf_counter() - t0
    score_dir = set_dir.parent / (set_dir.name + "-score")
    score_s = score(set_dir.resolve(), score_dir.resolve(), a.readers, a.timeout, not a.no_detect)
    manifest = read_manifest(set_dir)
    res, readers = rates(manifest, score_dir / "per_image.csv")
    deltas, n_checked = label_check(set_dir, manifest)
    qmd = (score_dir / "quality.md").read_text(encoding="utf-8").splitlines()
    first = json.loads((set_dir / "frames.jsonl").open(encoding="utf-8").readline() or "{}")
    meta = dict(machine=f"{_os()}, {platform.platform()}, {os.cpu_count()} CPUs, {_cpu()}",
                commit=_commit(), args=" ".join(sys.argv[1:] if argv is None else argv), frames=len(manifest),
                codes=sum(int(r["n_codes"]) for r in manifest), size=first.get("size", "x".join(map(str, a.size))),
                seed=first.get("seed", a.seed),
                per_bin=max(sum(1 for r in manifest if r["notes"] == n) for n in {r["notes"] for r in manifest}),
                gen_s=gen_s, score_s=score_s, versions=[x[2:] for x in qmd if x.startswith("- `")])
    md = render(res, readers, a.target, a.versus, meta, deltas, n_checked)
    a.md.parent.mkdir(parents=True, exist_ok=True)
    a.md.write_text(md, encoding="utf-8")
    chart(res, readers, a.png)
    print(md)
    print(f"wrote {a.md}, {a.png}; harness output in {score_dir}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
