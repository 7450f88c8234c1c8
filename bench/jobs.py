"""Images per second on a folder (issue 14): the `qrreader` command with --jobs N beside zxing-cpp in N processes.

Both read the same files (the first --limit images of the folder, sorted, recursively) in a fresh interpreter
each, timed from its start to its end (start-up, loading the files with qrreader.cli.load_image and decoding;
N spawned worker processes for N > 1, as the CLI does): qrreader as `python -m qrreader.cli --jobs N --json`,
zxing-cpp as this module's --worker (read_barcodes, formats=QRCode, its defaults). Runs alternate between the
readers, --repeat times; the table shows the best and the median images per second and the codes reported.

    .venv/bin/python -m bench.jobs ../shared/data/boofcv_qr_v3_dev --limit 60 --jobs 1,2
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMAGE_EXT = {".png", ".jpg", ".jpeg", ".bmp", ".webp", ".tif", ".tiff"}


def images(folder: Path, limit: int):
    files = sorted(p for p in Path(folder).rglob("*") if p.suffix.lower() in IMAGE_EXT)
    return files[:limit] if limit else files


def _zxing_file(path):
    import zxingcpp

    from qrreader.cli import load_image
    try:
        img = load_image(path)
    except OSError as e:
        return str(path), None, str(e)
    found = zxingcpp.read_barcodes(img, formats=zxingcpp.BarcodeFormat.QRCode)
    return str(path), [b.text for b in found], None


def worker_main(jobs: int, files) -> int:
    """zxing-cpp over files in `jobs` spawned processes (1: this one), one JSON line per file, in order."""
    if jobs > 1:
        with mp.get_context("spawn").Pool(jobs) as pool:
            results = list(pool.imap(_zxing_file, files))
    else:
        results = [_zxing_file(f) for f in files]
    for path, texts, err in results:
        print(json.dumps({"file": path, "codes": [{"text": t} for t in texts or []], "error": err}))
    return 0


def timed(cmd):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    recs = [json.loads(line) for line in p.stdout.splitlines() if line.startswith("{")]
    return wall, recs, p


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", nargs="?", type=Path, default=ROOT.parent / "shared" / "data" / "boofcv_qr_v3_dev")
    ap.add_argument("--limit", type=int, default=60, help="the first N images (0: all; default 60)")
    ap.add_argument("--jobs", default="1,2", help="comma list of process counts (default 1,2)")
    ap.add_argument("--repeat", type=int, default=1, help="runs per reader and count (default 1)")
    ap.add_argument("--cli-arg", action="append", default=[], help="extra argument of the qrreader command")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)   # zxing-cpp's side: files follow
    ap.add_argument("files", nargs="*", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:   # the folder argument took the first file
        return worker_main(int(args.jobs), [str(args.folder), *args.files])
    files = [str(f) for f in images(args.folder, args.limit)]
    if not files:
        print(f"jobs: no images in {args.folder}", file=sys.stderr)
        return 2
    counts = [int(j) for j in args.jobs.split(",") if j.strip()]
    cmds = {}
    for n in counts:
        cmds[("qrreader", n)] = [sys.executable, "-m", "qrreader.cli", "--jobs", str(n), "--json", "--no-progress",
                                 *args.cli_arg, *files]
        cmds[("zxingcpp", n)] = [sys.executable, "-m", "bench.jobs", "--worker", "--jobs", str(n), "--", *files]
    res = {k: [] for k in cmds}
    codes = {}
    for r in range(args.repeat):
        for k in (list(cmds) if r % 2 == 0 else list(cmds)[::-1]):
            wall, recs, p = timed(cmds[k])
            if len(recs) < len(files) - p.stderr.count(": cannot read"):
                print(f"jobs: {k} gave {len(recs)} records for {len(files)} files:\n{p.stderr[-2000:]}", file=sys.stderr)
            res[k].append(wall)
            codes[k] = sum(len(rec["codes"]) for rec in recs)
            print(f"{k[0]} --jobs {k[1]}: {wall:.1f} s, {len(files) / wall:.2f} images/s", file=sys.stderr)
    print(f"{len(files)} images of {args.folder} (first {args.limit or 'all'}, sorted), {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f} at the end\n")
    print("| reader | processes | images/s (best) | images/s (median) | wall s (best) | codes reported |")
    print("|---|---|---|---|---|---|")
    for (name, n), walls in res.items():
        print(f"| {name} | {n} | {len(files) / min(walls):.2f} | {len(files) / statistics.median(walls):.2f} | "
              f"{min(walls):.1f} | {codes[(name, n)]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
