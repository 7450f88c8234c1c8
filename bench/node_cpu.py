#!/usr/bin/env python3
"""The node's CPU share at a camera's rate, with and without ~max_rate (issue 16 item 6).

Real photos (default ../shared/data/boofcv_qr_v3_dev/detection, sorted, the first --photos of them) fitted
into 640x480 (scaled down to fit, centred on grey) are published as bgr8 at --rate Hz for --seconds, once per
~max_rate value, each to a freshly started node (rosproc.py: a roscore of its own). Reported per run: frames
published, QRCodeArrays that came back, the node's counters from /diagnostics (over max_rate, dropped in the
mailbox) and its CPU share from /proc/<pid>/stat over the publishing time (100 % = one core).

    source .venv/bin/activate; source ws/devel/setup.bash
    python bench/node_cpu.py --max-rates 0,10 --seconds 30
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from bench import rosproc

ROOT = Path(__file__).resolve().parents[1]
NODE = "qrreader_cpu"


def photo_frames(folder: Path, n: int, size=(640, 480)):
    w, h = size
    paths = sorted(folder.rglob("*.jpg"))[:n]
    if not paths:
        raise SystemExit(f"no .jpg photos under {folder}")
    out = []
    for p in paths:
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        s = min(w / img.shape[1], h / img.shape[0], 1.0)
        img = cv2.resize(img, (int(img.shape[1] * s), int(img.shape[0] * s)), interpolation=cv2.INTER_AREA)
        frame = np.full((h, w, 3), 128, np.uint8)
        y, x = (h - img.shape[0]) // 2, (w - img.shape[1]) // 2
        frame[y:y + img.shape[0], x:x + img.shape[1]] = img
        out.append(frame)
    return out


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run(frames, max_rate: float, rate: float, seconds: float, log_dir: Path) -> dict:
    import rospy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Image

    from qrreader.msg import QRCodeArray

    args = ["image:=/cpu/image", "qr_codes:=/cpu/qr_codes", "_stats_period:=0", "_use_camera_info:=false",
            f"_max_rate:={max_rate}"]
    answered, values, lock = [0], {}, threading.Lock()

    def on_array(_msg):
        with lock:
            answered[0] += 1

    def on_diag(msg):
        for st in msg.status:
            if st.name.startswith(NODE):
                values.update({kv.key: kv.value for kv in st.values})

    with rosproc.node(log_dir / f"node-max_rate-{max_rate:g}.log", NODE, args) as (proc, pid):
        pub = rospy.Publisher("/cpu/image", Image, queue_size=1)
        sub = rospy.Subscriber("/cpu/qr_codes", QRCodeArray, on_array, queue_size=100)
        dsub = rospy.Subscriber("/diagnostics", DiagnosticArray, on_diag, queue_size=10)
        deadline = time.monotonic() + 30
        while not (pub.get_num_connections() and sub.get_num_connections()) and time.monotonic() < deadline:
            time.sleep(0.05)
        msgs = [Image(height=f.shape[0], width=f.shape[1], encoding="bgr8", step=3 * f.shape[1],
                      data=f.tobytes()) for f in frames]
        for m in msgs[:10]:                       # warm-up: buffers at this size, not counted
            m.header.stamp = rospy.Time.now()
            pub.publish(m)
            time.sleep(1.0 / rate)
        time.sleep(1.0)
        with lock:
            answered[0] = 0
        base = {k: int(values.get(k, 0)) for k in ("frames received", "frames skipped (max_rate)",
                                                    "frames dropped (a newer one arrived)")}
        n = int(round(seconds * rate))
        cpu0, t0 = cpu_seconds(pid), time.monotonic()
        for i in range(n):
            m = msgs[i % len(msgs)]
            m.header.stamp = rospy.Time.now()
            pub.publish(m)
            time.sleep(max(0.0, t0 + (i + 1) / rate - time.monotonic()))
        cpu1, t1 = cpu_seconds(pid), time.monotonic()
        time.sleep(2.5)                           # the last frame read, a diagnostics update out
        counts = {k: int(values.get(k, 0)) - v for k, v in base.items()}
        for s in (pub, sub, dsub):
            s.unregister()
    return dict(max_rate=max_rate, published=n, answered=answered[0], seconds=round(t1 - t0, 1),
                cpu_pct=round(100 * (cpu1 - cpu0) / (t1 - t0), 1), **counts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--photos-dir", type=Path, default=ROOT.parent / "shared" / "data" / "boofcv_qr_v3_dev" / "detection")
    ap.add_argument("--photos", type=int, default=30)
    ap.add_argument("--rate", type=float, default=30.0)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--max-rates", default="0,10", help="comma list of ~max_rate values (0 = none)")
    ap.add_argument("--log-dir", type=Path, default=Path("/tmp/qrreader-node-cpu"))
    args = ap.parse_args(argv)
    frames = photo_frames(args.photos_dir, args.photos)
    commit = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True,
                            text=True).stdout.strip()
    rows = []
    with rosproc.master(args.log_dir, "node_cpu"):
        for r in (float(v) for v in args.max_rates.split(",")):
            rows.append(run(frames, r, args.rate, args.seconds, args.log_dir))
            print(rows[-1], file=sys.stderr, flush=True)
    print(f"commit {commit}, {os.cpu_count()} CPUs, {len(frames)} photos 640x480 bgr8 at {args.rate:g} Hz, "
          f"load {os.getloadavg()[0]:.2f}")
    print("| ~max_rate | published | answered | over max_rate | dropped (mailbox) | node CPU |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['max_rate']:g} Hz | {r['published']} | {r['answered']} | {r['frames skipped (max_rate)']} | "
              f"{r['frames dropped (a newer one arrived)']} | {r['cpu_pct']} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
