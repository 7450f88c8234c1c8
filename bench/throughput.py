#!/usr/bin/env python3
"""Node throughput (issue 5): replay camera-sized frames at a camera's rate through the running node.

Starts a roscore of its own and, per backend, the node (`rosrun qrreader qrreader_node`, `~backend`), then
publishes generated robot frames (bench/synth.py: clutter, perspective, blur, lighting, noise; 0, 1 and 5
codes in turn, every text known) at a steady rate, each stamped with rospy.Time.now() just before its
publish call, as a camera driver stamps. Every QRCodeArray that comes back is matched to its frame by the
header stamp (the node copies the image's stamp).

    source tools/env.sh
    python -m bench.throughput                                    # 1920x1080 bgr8 at 30 Hz for 60 s, opencl + numpy
    python -m bench.throughput --seconds 20 --backends opencl --encodings bgr8,mono8 --json out/throughput.json
    python -m bench.throughput --photos ../shared/data/boofcv_qr_v3_dev --seconds 20 --backends default \
        --node-param effort=balanced                              # real photos fitted to 1920x1080, in turn
    python -m bench.throughput --photos ../shared/data/boofcv_qr_v3_dev --seconds 20 --backends default \
        --efforts fast,balanced,thorough --peers zxingcpp         # each level, then the zxing-cpp node (issue 30)

With --photos DIR the frames are real photos (the first --photo-limit, fitted to --size as bench/front.py fits
them: INTER_AREA, never up, so a 4:3 photo is 1440x1080), published in turn; their texts are not known, so
the codes column counts the codes reported. --hold K: each photo for K frames in a row, moved by --drift px
right (and 0.6 of it down) a frame, as a camera sees a scene for a while (the node's ~track). --node-param KEY=VALUE passes _KEY:=VALUE to the node.

Reports per backend and encoding: frames published, answered (processed rate in Hz), dropped (published -
answered, and the node's own counters from /diagnostics: received by its callback, processed, dropped
because a newer frame arrived while it was busy; frames rospy dropped before the callback are the
difference published - received), latency header stamp -> the QRCodeArray's arrival here (p50/p90/p99/max;
the stamp is taken before the publish call, so this includes serialising and sending the frame), codes read
vs expected in the answered frames (missed, wrong, false), node CPU % (its /proc times; 200 % = both cores
of a 2-core machine), this publisher's CPU %, the node's mean decode time (from /diagnostics), and the load
average before and after. Frames are sent after a warm-up of `--warmup` frames (not counted: first-frame
buffer allocation at the new size). Exit status 1 when a code was wrong or false or the node died.
"""
from __future__ import annotations

import argparse
import json
from collections import Counter
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from bench import datasets, rosproc
from bench.soak import Soak
from bench.synth import make_frame

ROOT = Path(__file__).resolve().parents[1]
NODE = "qrreader_throughput"
COUNTERS = {"received": "frames received", "processed": "frames processed",
            "dropped": "frames dropped (a newer one arrived)", "skipped": "frames skipped (unreadable)"}


def make_templates(width, height, encoding, per_count=3, counts=(0, 1, 5), seed=0):
    """[(sensor_msgs/Image without header, frozenset of texts)], code counts in turn: 0, 1, 5, 0, 1, 5, ..."""
    out = []
    for k in range(per_count):
        for n in counts:
            f = make_frame(width, height, n, seed + 100 * k + n)
            out.append((to_image(f.grey, encoding), frozenset(f.texts)))
    return out


def to_image(grey, encoding):
    """sensor_msgs/Image (no header) of a grey frame in the given encoding."""
    import cv2
    from sensor_msgs.msg import Image
    h, w = grey.shape
    if encoding == "mono8":
        data, step = grey, w
    elif encoding in ("bgr8", "rgb8"):
        data, step = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), 3 * w   # grey: the same bytes in either order
    else:
        raise ValueError(f"encoding mono8, bgr8 or rgb8, not {encoding!r}")
    return Image(height=h, width=w, encoding=encoding, step=step, data=np.ascontiguousarray(data).tobytes())


def photo_templates(folder, size, encoding, limit=0, hold=1, drift=0.0):
    """Real photos of a folder fitted to size (datasets.fit: INTER_AREA, never up, either orientation) as
    [(Image, None)] (None: no texts to check) and the number of labelled codes in them. A folder with a
    manifest.csv gives its QR Code rows (category 'many' left out; --photo-limit round-robin over categories),
    any other folder its image files, sorted."""
    folder = Path(folder)
    if (folder / "manifest.csv").is_file():
        ds = datasets.read_manifest(folder.name, folder)
        items = datasets.subsample([it for it in ds.items if it.targeted and it.category != "many"], limit)
        paths = [(it.path, len(it.truth.corners) if it.truth.corners else it.truth.n_codes) for it in items]
    else:
        ext = {".png", ".jpg", ".jpeg", ".bmp", ".webp", ".tif", ".tiff"}
        paths = [(f, 0) for f in sorted(folder.rglob("*")) if f.suffix.lower() in ext][:limit or None]
    out, labelled = [], 0
    for path, n in paths:
        try:
            grey = datasets.fit(datasets.load_grey(path), size)[0]
        except OSError as e:
            print(f"unreadable, skipped: {e}", file=sys.stderr)
            continue
        for f in range(hold):
            m = np.float32([[1, 0, drift * f], [0, 1, 0.6 * drift * f]])
            moved = cv2.warpAffine(grey, m, grey.shape[::-1], borderMode=cv2.BORDER_REPLICATE) if f else grey
            out.append((to_image(moved, encoding), None))
        labelled += n
    if not out:
        raise SystemExit(f"throughput: no readable photo in {folder}")
    return out, labelled


class Diagnostics:
    """The node's latest /diagnostics values (its 'reader' status) and the decode-time means seen."""

    def __init__(self, node_name):
        import rospy
        from diagnostic_msgs.msg import DiagnosticArray
        self.node_name, self.lock = node_name, threading.Lock()
        self.values, self.decode_ms, self.latency_ms = {}, [], []
        self.sub = rospy.Subscriber("/diagnostics", DiagnosticArray, self._on, queue_size=10)

    def _on(self, msg):
        for st in msg.status:
            if st.name.startswith(self.node_name):
                values = {kv.key: kv.value for kv in st.values}
                with self.lock:
                    self.values = values
                    if values.get("decode time mean (ms)", "-") != "-":
                        self.decode_ms.append(float(values["decode time mean (ms)"]))
                    if values.get("latency mean (ms)", "-") != "-":
                        self.latency_ms.append(float(values["latency mean (ms)"]))

    def counters(self):
        with self.lock:
            return {k: int(self.values.get(v, 0)) for k, v in COUNTERS.items()}

    def wait_for_update(self, timeout=5.0):
        with self.lock:
            old = self.values
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if self.values is not old and self.values:
                    return
            time.sleep(0.1)

    def close(self):
        self.sub.unregister()


def run_one(templates, pid, alive, diag, rate, frames, warmup, hold=1):
    """One replay (after a warm-up replay that is not counted); Soak's report plus the node's counters, and the
    codes seen per scene (a run of `hold` frames of one photo: what a robot sees while the codes are in view; each
    text counted as often as one of the scene's frames held it)."""
    if warmup:
        w = Soak("/tp/image", "/tp/qr_codes", pid, warmup, rate, alive=alive, templates=templates, real_stamps=True)
        w.run()
        w.close()
    if diag is not None:
        diag.wait_for_update()
        before = diag.counters()
        decode_from, latency_from = len(diag.decode_ms), len(diag.latency_ms)
    load0 = os.getloadavg()
    s = Soak("/tp/image", "/tp/qr_codes", pid, frames, rate, alive=alive, templates=templates, real_stamps=True)

    def progress(i, s):
        print(f"  {i:6d} frames published, {len(s.results):6d} answered", file=sys.stderr, flush=True)

    rep = s.run(progress)
    s.close()
    scenes = {}
    for i, (_, _, texts) in s.results.items():      # a text as often as one frame of the scene held it
        scenes[i // hold] = scenes.get(i // hold, Counter()) | Counter(texts)
    rep["scenes"] = -(-frames // hold)
    rep["codes_seen_in_scenes"] = sum(sum(v.values()) for v in scenes.values())
    rep.pop("rss_series", None)
    rep["loadavg_start"] = [round(v, 2) for v in load0]
    rep["loadavg_end"] = [round(v, 2) for v in os.getloadavg()]
    if diag is None:                        # a peer node: no /diagnostics
        rep["node_counters"] = {k: None for k in list(COUNTERS) + ["lost_before_callback"]}
        rep["node_decode_ms_median_of_5s_windows"] = rep["node_latency_ms_median_of_5s_windows"] = None
        return rep
    diag.wait_for_update()
    time.sleep(0.3)
    diag.wait_for_update()
    after = diag.counters()
    rep["node_counters"] = {k: after[k] - before[k] for k in after}
    rep["node_counters"]["lost_before_callback"] = rep["frames_published"] - rep["node_counters"]["received"]
    dec = diag.decode_ms[decode_from:]
    rep["node_decode_ms_median_of_5s_windows"] = round(float(np.median(dec)), 1) if dec else None
    lat = diag.latency_ms[latency_from:]    # the node's own: stamp -> its publish call
    rep["node_latency_ms_median_of_5s_windows"] = round(float(np.median(lat)), 1) if lat else None
    return rep


def codes_cell(rep):
    c = rep["codes"]
    if "labelled_codes_per_cycle" in rep:   # photos: reported codes, their texts not known
        return (f"{c.get('unchecked', 0)} reported in the answered frames ({rep['labelled_codes_per_cycle']} "
                f"labelled in one cycle of {rep['photos']} photos)")
    return f"{c['read']}/{c['expected']} ({c['wrong']} wrong, {c['false']} false)"


def summary(rep):
    lat, c, n = rep["latency_ms"], rep["codes"], rep["node_counters"]
    return (f"{rep['backend']} {rep['size']} {rep['encoding']} at {rep['rate_target_hz']:g} Hz, "
            f"{rep['duration_s']} s: {rep['frames_published']} published, {rep['frames_answered']} answered "
            f"({rep['rate_processed_hz']} Hz), {rep['dropped']} dropped (node: {n['received']} received, "
            f"{n['dropped']} dropped in its mailbox, {n['lost_before_callback']} never reached it); latency "
            f"stamp->arrival p50 {lat['p50']} / p90 {lat['p90']} / p99 {lat['p99']} / max {lat['max']} ms; "
            f"codes {codes_cell(rep)}, {rep['codes_seen_in_scenes']} seen in {rep['scenes']} scenes; "
            f"node CPU {rep['node_cpu_pct']} %, publisher CPU {rep['publisher_cpu_pct']} %, decode "
            f"{rep['node_decode_ms_median_of_5s_windows']} ms, node's own latency (stamp->publish) "
            f"{rep['node_latency_ms_median_of_5s_windows']} ms; load {rep['loadavg_start'][0]} -> "
            f"{rep['loadavg_end'][0]}")


def table_row(rep):
    lat = rep["latency_ms"]
    return (f"| {rep['backend']} | {rep['encoding']} | {rep['frames_published']} | {rep['rate_processed_hz']} Hz | "
            f"{rep['dropped']} ({100 * rep['dropped'] / max(rep['frames_published'], 1):.0f} %) | "
            f"{lat['p50']} / {lat['p90']} / {lat['p99']} / {lat['max']} ms | {codes_cell(rep)} | "
            f"{rep['codes_seen_in_scenes']} in {rep['scenes']} | {rep['node_cpu_pct']} % | "
            f"{rep['loadavg_start'][0]} / {rep['loadavg_end'][0]} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--rate", type=float, default=30.0, help="frames per second (default 30)")
    ap.add_argument("--seconds", type=float, default=60.0, help="per backend and encoding (default 60)")
    ap.add_argument("--warmup", type=int, default=30, help="frames sent first and not counted (default 30)")
    ap.add_argument("--backends", default="opencl,numpy",
                    help="comma list of auto, opencl, numpy, default (no ~backend: the node's own default)")
    ap.add_argument("--photos", type=Path, help="replay the real photos of this folder (fitted to --size) instead of "
                    "generated frames, e.g. ../shared/data/boofcv_qr_v3_dev")
    ap.add_argument("--photo-limit", type=int, default=60, help="at most N photos (0: all; default 60, ~5 MB each "
                    "as a 1080p bgr8 message)")
    ap.add_argument("--hold", type=lambda v: max(1, int(v)), default=1,
                    help="with --photos: each photo for N frames in a row (default 1)")
    ap.add_argument("--drift", type=float, default=2.0, help="with --hold: px a held photo moves a frame (default 2)")
    ap.add_argument("--node-param", action="append", default=[], metavar="KEY=VALUE",
                    help="a private parameter of the node (_KEY:=VALUE), e.g. effort=balanced; repeatable")
    ap.add_argument("--efforts", default="",
                    help="comma list of ~effort values: each backend's node once per effort (default: the node's own)")
    ap.add_argument("--peers", default="",
                    help="comma list of peer nodes run after ours on the same frames: zxingcpp, pyzbar (bench/peer_node.py: "
                         "the rospy node a user could write instead)")
    ap.add_argument("--encodings", default="bgr8", help="comma list of bgr8, rgb8, mono8")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--log-dir", type=Path, default=Path("/tmp/qrreader-throughput"))
    args = ap.parse_args(argv)
    try:
        w, h = datasets.parse_size(args.size) or (0, 0)
        node_params = [f"_{k}:={v}" for k, v in (p.split("=", 1) for p in args.node_param)]
    except ValueError as e:
        ap.error(f"{e} (--size WxH, --node-param KEY=VALUE)")
    frames = int(round(args.seconds * args.rate))
    commit = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True,
                            text=True).stdout.strip()
    out = {"size": args.size, "rate_hz": args.rate, "frames": frames, "commit": commit, "nproc": os.cpu_count(),
           "photos": str(args.photos) if args.photos else None, "node_params": args.node_param,
           "loadavg_start": [round(v, 2) for v in os.getloadavg()], "runs": []}
    bad = False
    with rosproc.master(args.log_dir, "throughput"):
        diag = Diagnostics(NODE)
        labelled = None
        if args.photos:
            templates = {}
            for e in args.encodings.split(","):
                templates[e], labelled = photo_templates(args.photos, (w, h), e, args.photo_limit, args.hold,
                                                         args.drift)
        else:
            templates = {e: make_templates(w, h, e) for e in args.encodings.split(",")}
        runs = [(b, e) for b in args.backends.split(",") if b for e in (args.efforts.split(",") if args.efforts else [""])]
        runs += [(f"peer:{p}", "") for p in args.peers.split(",") if p]
        for backend, effort in runs:
            label = backend + (f" {effort}" if effort else "")
            log = args.log_dir / f"node-{label.replace(' ', '-').replace(':', '-')}.log"
            peer = backend[5:] if backend.startswith("peer:") else None
            node_args = ["image:=/tp/image", "qr_codes:=/tp/qr_codes"]
            if peer:
                command, node_args = [sys.executable, "-m", "bench.peer_node"], node_args + [f"_reader:={peer}"]
            else:
                command = None
                node_args += ["_stats_period:=0", "_use_camera_info:=false"] + node_params
                node_args += [] if backend == "default" else [f"_backend:={backend}"]
                node_args += [f"_effort:={effort}"] if effort else []
            with rosproc.node(log, NODE, node_args, command) as (node, pid):
                for enc, tpl in templates.items():
                    print(f"{label} {enc}: {frames} frames {args.size} at {args.rate:g} Hz", file=sys.stderr)
                    rep = run_one(tpl, pid, lambda: node.poll() is None, diag if not peer else None, args.rate,
                                  frames, args.warmup, args.hold)
                    rep.update(backend=label, node_backend=peer or rosproc.node_backend(log), encoding=enc,
                               size=args.size, node_alive=node.poll() is None)
                    if args.photos:
                        rep.update(photos=len(tpl) // args.hold, hold=args.hold, drift=args.drift,
                                   labelled_codes_per_cycle=labelled)
                    out["runs"].append(rep)
                    print(summary(rep), file=sys.stderr, flush=True)
                    bad |= bool(rep["codes"]["wrong"] or rep["codes"]["false"] or not rep["node_alive"])
        diag.close()
    out["loadavg_end"] = [round(v, 2) for v in os.getloadavg()]
    print(json.dumps(out, indent=1))
    print(f"\ncommit {commit}, {os.cpu_count()} CPUs, load {out['loadavg_start']} -> {out['loadavg_end']}")
    print("| backend | encoding | frames | processed | dropped | latency p50 / p90 / p99 / max | codes read | "
          "codes seen in scenes | node CPU | load start / end |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for rep in out["runs"]:
        print(table_row(rep))
    for rep in out["runs"]:
        print(summary(rep))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    return int(bad)


if __name__ == "__main__":
    sys.exit(main())
