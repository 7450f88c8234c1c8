"""Speed benchmark (issue 5): qrreader (the compiled CPU backend, OpenCL on every device found) against ZBar, zxing-cpp
and OpenCV; qrreader-numpy and qrreader:KEY=VALUE,... specs on request.

Frames: generated robot frames (bench/synth.py: clutter, perspective, blur, lighting gradient, noise; every code
readable by zxing-cpp) at each --sizes with each --codes count, plus the images of --photos DIR. Every reader
decodes every frame once untimed (warm-up: kernel build, buffers, lazy imports), then --repeat rounds; in each
round the frames are visited in turn and the readers alternate (their order rotates from round to round), so
that a slow period of this shared machine hits all of them alike. Per frame and reader: the best (min) and the
median wall time (time.perf_counter) and host CPU time (time.process_time, which counts every thread of this
process: PoCL's worker threads and OpenCV's thread pool included) over the rounds, and the codes read.
A stage breakdown of qrreader (Reader.last_timing, and the OpenCL backend's own split: upload, each kernel by
OpenCL profiling events, readback, host post-processing) comes from extra rounds with a profiling queue, after
the timed ones.

    .venv/bin/python -m bench.speed                                # 1080p + 4K, 0/1/5 codes, all readers
    .venv/bin/python -m bench.speed --sizes 1920x1080 --repeat 9 --readers qrreader-cpu,zxingcpp,zbar
    .venv/bin/python -m bench.speed --photos ../shared/data/boofcv_qr_v3_dev/detection/close --photo-limit 4

Writes to --out (default bench/out/): speed.md (the tables, also printed), speed.png (bar chart), speed.csv
(one row per frame x reader x round) and speed.json (everything).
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
from pathlib import Path

import cv2
import numpy as np

from bench import peers
from bench.synth import make_frame

HERE = Path(__file__).resolve().parent

PEERS = ("zxingcpp", "zbar", "opencv")
IMAGE_EXT = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


# ----------------------------------------------------------------------------------------------- readers
class Reader:
    name = "?"
    info = ""

    def decode(self, grey) -> list:
        raise NotImplementedError

    def stages(self) -> dict:
        return {}


class QR(Reader):
    def __init__(self, backend, device=None, label=None, params=None):
        import qrreader
        self.r = qrreader.Reader(backend=backend, device=device, **(params or {}))
        self.name = label or f"qrreader-{backend}"
        self.info = f"backend={self.r.backend_name}" + (f", device={self.r.device_name}" if self.r.device_name else "")
        self._calls = []

    def decode(self, grey):
        self._calls = []
        return [c.text for c in self.r.decode(grey)]

    def _watch(self, on: bool):
        """Collect the backend's own timing of every threshold_scan call of a frame (one per pass)."""
        be = self.r._backend
        if not on:
            be.__dict__.pop("threshold_scan", None)
            return
        orig = type(be).threshold_scan.__get__(be)

        def threshold_scan(*a, **k):
            out = orig(*a, **k)
            self._calls.append(dict(getattr(be, "last_timing", {}) or {}))
            return out
        be.threshold_scan = threshold_scan

    def stages(self):
        st = self.r.last_stats        # qrreader.stats.FrameStats: its numbers, and the passes counted
        d = {k: v for k, v in vars(st).items() if isinstance(v, (int, float))}
        d["passes"] = len(st.passes)
        for t in self._calls:      # summed over the passes
            for k, v in t.items():
                if isinstance(v, (int, float)):
                    d[f"be_{k}"] = d.get(f"be_{k}", 0) + v
        return d

    def set_profiling(self, on: bool):
        f = getattr(self.r._backend, "set_profiling", None)
        if f is not None:
            f(on)
        self._watch(on)


class ZXing(Reader):
    name = "zxingcpp"

    def __init__(self):
        import zxingcpp
        from importlib import metadata
        self.z = zxingcpp
        self.info = f"zxing-cpp {metadata.version('zxing-cpp')}, formats=QRCode"

    def decode(self, grey):
        return [b.text for b in self.z.read_barcodes(grey, formats=self.z.BarcodeFormat.QRCode)]


class ZBar(Reader):
    name = "zbar"

    def __init__(self):
        from pyzbar import pyzbar
        self.pz = pyzbar
        self.info = "pyzbar.decode(grey, symbols=[QRCODE]), whole frame"

    def decode(self, grey):
        try:
            syms = self.pz.decode(grey, symbols=[self.pz.ZBarSymbol.QRCODE])
        except ValueError:   # pyzbar 0.1.9: unknown ZBarOrientation (structured-append parts); rare
            return ["?"]
        return [s.data.decode("utf-8", "replace") for s in syms]


class OpenCV(Reader):
    name = "opencv"

    def __init__(self):
        self.d = cv2.QRCodeDetectorAruco()
        self.info = f"OpenCV {cv2.__version__} QRCodeDetectorAruco.detectAndDecodeMulti, {cv2.getNumThreads()} threads"

    def decode(self, grey):
        ok, texts, _, _ = self.d.detectAndDecodeMulti(grey)
        return [t for t in (texts or ()) if t] if ok else []


def make_readers(names: list[str], log) -> list[Reader]:
    out = []
    for n in names:
        try:
            if n in ("qrreader-numpy", "qrreader-cpu"):
                out.append(QR(n.split("-")[1]))
            elif n == "qrreader-opencl":
                from qrreader.backends.devices import list_devices
                devs = list_devices()
                if not devs:
                    log(f"  {n}: no OpenCL device, skipped")
                for pi, (pname, dname, dtype, _) in enumerate(devs):
                    sel = f"{pname}: {dname}"
                    label = n if len(devs) == 1 else f"{n}[{dtype.lower()}:{dname[:16]}]"
                    out.append(QR("opencl", device=sel, label=label))
            elif n.startswith("qrreader:"):          # a spec: qrreader:effort=fast,deadline_ms=30 (peers.parse_spec)
                params = peers.parse_spec(n)[1]
                out.append(QR(params.pop("backend", "auto"), params.pop("device", None), label=n, params=params))
            elif n == "zxingcpp":
                out.append(ZXing())
            elif n == "zbar":
                out.append(ZBar())
            elif n == "opencv":
                out.append(OpenCV())
            else:
                raise SystemExit(f"unknown reader {n!r}")
        except SystemExit:
            raise
        except Exception as e:  # noqa: BLE001 - a missing peer must not stop the run
            log(f"  {n}: unavailable ({type(e).__name__}: {e})")
    return out


# ----------------------------------------------------------------------------------------------- frames
def load_frames(args, log) -> list[dict]:
    frames = []
    for size in filter(None, args.sizes.split(",")):
        w, h = (int(v) for v in size.lower().split("x"))
        for n in (int(v) for v in args.codes.split(",")):
            f = make_frame(w, h, n, args.seed)
            frames.append(dict(name=f"{h}p-{n}" if h != 2160 else f"4K-{n}", size=f"{w}x{h}", grey=f.grey,
                               texts=f.texts, group=f"{w}x{h}"))
    if args.photos:
        files = sorted(p for p in Path(args.photos).rglob("*") if p.suffix.lower() in IMAGE_EXT)
        for p in files[:args.photo_limit]:
            g = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_IGNORE_ORIENTATION)
            if g is None:
                log(f"  {p}: unreadable, skipped")
                continue
            frames.append(dict(name=f"photo:{p.stem[:20]}", size=f"{g.shape[1]}x{g.shape[0]}",
                               grey=np.ascontiguousarray(g), texts=None, group="photos"))
    return frames


def codes_read(texts_out, expected):
    if expected is None:
        return len(texts_out)
    left = list(texts_out)
    n = 0
    for t in expected:
        if t in left:
            left.remove(t)
            n += 1
    return n


# ----------------------------------------------------------------------------------------------- timing
def timed(reader, grey):
    c0 = time.process_time()
    t0 = time.perf_counter()
    out = reader.decode(grey)
    t1 = time.perf_counter()
    c1 = time.process_time()
    return 1e3 * (t1 - t0), 1e3 * (c1 - c0), out


def run(args):
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))
    log("frames ...")
    frames = load_frames(args, log)
    log("readers ...")
    readers = make_readers(peers.split_specs(args.readers), log)
    if not readers:
        raise SystemExit("no reader available")
    log("warm-up ...")
    for r in readers:
        for f in frames:
            r.decode(f["grey"])
    rows = []        # raw: one per frame x reader x round
    log(f"{args.repeat} rounds ...")
    for k in range(args.repeat):
        for fi, f in enumerate(frames):
            order = readers[(k + fi) % len(readers):] + readers[:(k + fi) % len(readers)]
            for r in order:
                wall, cpu, out = timed(r, f["grey"])
                rows.append(dict(frame=f["name"], reader=r.name, round=k, wall_ms=wall, cpu_ms=cpu,
                                 reported=len(out), read=codes_read(out, f["texts"])))
        log(f"  round {k + 1}/{args.repeat}")
    # stage breakdown: extra rounds with a profiling queue (qrreader only), best wall kept
    stages = {}
    qrs = [r for r in readers if isinstance(r, QR)]
    for r in qrs:
        r.set_profiling(True)
    for f in frames:
        for r in qrs:
            best = None
            for _ in range(max(1, args.stage_repeat)):
                wall, cpu, _ = timed(r, f["grey"])
                if best is None or wall < best[0]:
                    best = (wall, cpu, r.stages())
            stages[(f["name"], r.name)] = dict(wall_ms=best[0], cpu_ms=best[1], **best[2])
    for r in qrs:
        r.set_profiling(False)
    return frames, readers, rows, stages


def summarise(frames, readers, rows):
    summ = {}
    for f in frames:
        for r in readers:
            rr = [x for x in rows if x["frame"] == f["name"] and x["reader"] == r.name]
            if not rr:
                continue
            walls = [x["wall_ms"] for x in rr]
            cpus = [x["cpu_ms"] for x in rr]
            summ[(f["name"], r.name)] = dict(
                best_ms=min(walls), median_ms=statistics.median(walls), cpu_ms=min(cpus),
                cpu_median_ms=statistics.median(cpus), read=min(x["read"] for x in rr),
                reported=max(x["reported"] for x in rr),
                expected=None if f["texts"] is None else len(f["texts"]))
    return summ


# ----------------------------------------------------------------------------------------------- output
def fmt(v, d=1):
    return "–" if v is None else (f"{v:.{d}f}" if isinstance(v, float) else str(v))


def tables(frames, readers, summ, stages, args, env) -> str:
    L = []
    L.append("# qrreader speed benchmark\n")
    L.append(f"Machine: {env['machine']}, load {os.getloadavg()[0]:.1f} at the end. Rounds: {args.repeat} (best = min over rounds, med = median); "
             "readers alternate within each round. CPU = time.process_time(), all threads of the process "
             "(PoCL worker threads, OpenCV's pool); CPU > wall means several threads worked.\n")
    L.append("Readers: " + "; ".join(f"**{r.name}** ({r.info})" for r in readers) + "\n")
    L.append("## Wall time, CPU time and codes read per frame\n")
    L.append("| frame | size | reader | best ms | med ms | CPU ms | read | × zxing-cpp | × ZBar |")
    L.append("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for f in frames:
        zx = summ.get((f["name"], "zxingcpp"))
        zb = summ.get((f["name"], "zbar"))
        for r in readers:
            s = summ.get((f["name"], r.name))
            if s is None:
                continue
            read = f"{s['read']}/{s['expected']}" if s["expected"] is not None else f"{s['reported']}"
            rz = s["best_ms"] / zx["best_ms"] if zx else None
            rb = s["best_ms"] / zb["best_ms"] if zb else None
            L.append(f"| {f['name']} | {f['size']} | {r.name} | {s['best_ms']:.1f} | {s['median_ms']:.1f} | "
                     f"{s['cpu_ms']:.1f} | {read} | {fmt(rz, 2)} | {fmt(rb, 2)} |")
    # medians over the frames of a group
    L.append("\n## Medians over the frames of each group (best ms per frame)\n")
    groups = sorted({f["group"] for f in frames}, key=lambda g: [f["group"] for f in frames].index(g))
    L.append("| group | reader | wall ms | CPU ms | × zxing-cpp | × ZBar | codes read |")
    L.append("|---|---|---:|---:|---:|---:|---:|")
    for g in groups:
        fs = [f for f in frames if f["group"] == g]
        for r in readers:
            ss = [summ.get((f["name"], r.name)) for f in fs]
            if any(s is None for s in ss):
                continue
            rz = [s["best_ms"] / summ[(f["name"], "zxingcpp")]["best_ms"] for f, s in zip(fs, ss)
                  if (f["name"], "zxingcpp") in summ]
            rb = [s["best_ms"] / summ[(f["name"], "zbar")]["best_ms"] for f, s in zip(fs, ss)
                  if (f["name"], "zbar") in summ]
            read = sum(s["read"] for s in ss)
            exp = sum(s["expected"] for s in ss) if all(s["expected"] is not None for s in ss) else None
            L.append(f"| {g} | {r.name} | {statistics.median(s['best_ms'] for s in ss):.1f} | "
                     f"{statistics.median(s['cpu_ms'] for s in ss):.1f} | "
                     f"{fmt(statistics.median(rz) if rz else None, 2)} | {fmt(statistics.median(rb) if rb else None, 2)} | "
                     f"{read}{'/' + str(exp) if exp is not None else ''} |")
    if stages:
        L.append("\n## qrreader stage breakdown (profiling queue; best of "
                 f"{args.stage_repeat} extra runs; ms)\n")
        L.append("All columns summed over the passes. threshold_scan = the backend call as the reader times it; "
                 "inside it for OpenCL: upload (event time), kernels (event times; rows = row sums, cols = column "
                 "threshold (CPU layout: it also packs the lines 64 px a word), scan = finder scan (CPU layout: of the "
                 "packed rows and columns)), readback = host time "
                 "from the counter being ready to the dark image and hits copied out, host = sorting/splitting the "
                 "hits; for NumPy: threshold + scan. finders = clustering + triplets; corners_decode = corners, "
                 "crops and ZBar. FPs / triplets: of the first pass.\n")
        L.append("| frame | reader | wall | passes | threshold_scan | upload | kernels | readback | host | "
                 "finders | corners_decode | FPs | triplets |")
        L.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for f in frames:
            for r in readers:
                s = stages.get((f["name"], r.name))
                if s is None:
                    continue
                kern = s.get("be_kernels_ms")
                kd = ""
                if any(k.startswith("be_k_") for k in s):
                    kd = " (" + " ".join(f"{k[5:-3]} {s[k]:.2f}" for k in s if k.startswith("be_k_")) + ")"
                if "be_threshold_ms" in s:        # NumPy backend: threshold + scan in the kernels column
                    kern = None
                    kd = f"threshold {s['be_threshold_ms']:.2f} + scan {s['be_scan_ms']:.2f}"
                L.append(f"| {f['name']} | {r.name} | {s['wall_ms']:.1f} | {s.get('passes')} | "
                         f"{s.get('threshold_scan_ms', 0):.1f} | {fmt(s.get('be_upload_ms'), 2)} | "
                         f"{fmt(kern, 2) if kern is not None else ''}{kd} | "
                         f"{fmt(s.get('be_readback_host_ms'), 2)} | {fmt(s.get('be_host_ms'), 2)} | "
                         f"{s.get('finders_ms', 0):.1f} | {s.get('corners_decode_ms', 0):.1f} | "
                         f"{s.get('finder_patterns', '–')} | {s.get('triplets', '–')} |")
    L.append("\n## Issue 5 targets (this run)\n")
    L.extend(targets(frames, readers, summ))
    return "\n".join(L) + "\n"


def targets(frames, readers, summ):
    out = []
    qrs = [r.name for r in readers if r.name.startswith("qrreader")]
    if not qrs or not any(r.name == "zxingcpp" for r in readers) or not any(r.name == "zbar" for r in readers):
        return ["(needs qrreader, zxingcpp and zbar in --readers)"]
    for f in frames:
        k = {"1920x1080": 1.0, "3840x2160": 1.5}.get(f["group"])
        if k is None:       # the issue sets targets for 1080p and (within 1.5x) 4K only
            continue
        zx = summ[(f["name"], "zxingcpp")]["best_ms"]
        zb = summ[(f["name"], "zbar")]["best_ms"]
        best = min(qrs, key=lambda n: summ[(f["name"], n)]["best_ms"])
        s = summ[(f["name"], best)]
        ok_all = s["read"] == s["expected"]
        line = (f"- {f['name']}: best qrreader = {best} {s['best_ms']:.1f} ms = {s['best_ms'] / zx:.2f}× zxing-cpp "
                f"(target ≤ {1.0 * k:.2f}) {'✔' if s['best_ms'] <= 1.0 * k * zx else '✘'}, "
                f"{s['best_ms'] / zb:.2f}× ZBar (target ≤ {0.15 * k:.3g}) {'✔' if s['best_ms'] <= 0.15 * k * zb else '✘'}, "
                f"read {s['read']}/{s['expected']} {'✔' if ok_all else '✘'}")
        if ("qrreader-numpy" in qrs):
            n = summ[(f["name"], "qrreader-numpy")]["best_ms"]
            line += (f"; numpy {n:.1f} ms = {n / zb:.2f}× ZBar (target ≤ {0.5 * k:.2g}) "
                     f"{'✔' if n <= 0.5 * k * zb else '✘'}")
        out.append(line)
    return out


def chart(frames, readers, summ, path: Path, machine: str):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    groups = []
    for f in frames:
        if f["group"] not in groups:
            groups.append(f["group"])
    fig, axes = plt.subplots(1, len(groups), figsize=(max(7.0, 5.5 * len(groups)), 4.6), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, g in zip(axes[0], groups):
        fs = [f for f in frames if f["group"] == g]
        n = len(readers)
        wbar = 0.8 / n
        x = np.arange(len(fs))
        for i, r in enumerate(readers):
            v = [summ.get((f["name"], r.name), {}).get("best_ms", np.nan) for f in fs]
            bars = ax.bar(x - 0.4 + wbar * (i + 0.5), v, wbar, label=r.name, color=colours[i % len(colours)])
            for b, val in zip(bars, v):
                if np.isfinite(val):
                    ax.text(b.get_x() + b.get_width() / 2, val, f"{val:.0f}" if val >= 10 else f"{val:.1f}",
                            ha="center", va="bottom", fontsize=6, rotation=90)
        ax.set_xticks(x)
        ax.set_xticklabels([f["name"] for f in fs], rotation=30 if g == "photos" else 0, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("time per frame [ms] (best of rounds, log)")
        ax.set_title(g)
        ax.grid(axis="y", alpha=0.3, which="both")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"QR reading time per frame: qrreader (NumPy, OpenCL) vs ZBar, zxing-cpp, OpenCV\n{machine}",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def machine_info():
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return dict(machine=f"{cpu}, {os.cpu_count()} logical CPUs, load {os.getloadavg()[0]:.1f} at start",
                python=sys.version.split()[0], numpy=np.__version__, opencv=cv2.__version__)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1920x1080,3840x2160")
    ap.add_argument("--codes", default="0,1,5")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--photos", help="folder of real photos (searched recursively)")
    ap.add_argument("--photo-limit", type=int, default=6)
    ap.add_argument("--readers", default="qrreader-cpu,qrreader-opencl,zxingcpp,zbar,opencv")
    ap.add_argument("--repeat", type=int, default=5, help="timed rounds (best of N)")
    ap.add_argument("--stage-repeat", type=int, default=3, help="extra profiled runs for the stage breakdown")
    ap.add_argument("--out", default=str(HERE / "out"))
    ap.add_argument("--no-chart", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    env = machine_info()
    frames, readers, rows, stages = run(args)
    summ = summarise(frames, readers, rows)
    md = tables(frames, readers, summ, stages, args, env)
    print(md)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "speed.md").write_text(md)
    with open(out / "speed.csv", "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        wr.writeheader()
        wr.writerows(rows)
    (out / "speed.json").write_text(json.dumps(dict(
        env=env, args=vars(args), readers={r.name: r.info for r in readers},
        summary={f"{k[0]}|{k[1]}": v for k, v in summ.items()},
        stages={f"{k[0]}|{k[1]}": v for k, v in stages.items()}), indent=1))
    if not args.no_chart:
        chart(frames, readers, summ, out / "speed.png", env["machine"])
    print(f"written: {out}/speed.md, speed.png, speed.csv, speed.json", file=sys.stderr)


if __name__ == "__main__":
    main()
