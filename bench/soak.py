#!/usr/bin/env python3
"""Soak the running node (issue 6): many frames at a steady rate; memory, rate, latency, wrong codes.

Starts a roscore of its own (free port) and the node (`rosrun qrreader qrreader_node`), publishes 640x480
frames at a steady rate - half with codes (8 texts at different places and sizes), half without (noise, blank,
checkerboard, text) - and records every QRCodeArray that comes back, the node's resident memory (VmRSS from
/proc/PID/status, PID from the node's XML-RPC getPid) and its CPU time once a second.

    source tools/env.sh
    python -m bench.soak --frames 10000 --rate 20 [--encoding bgr8] [--backend auto] [--json out/soak.json]

Reports: frames published / answered (the node keeps only the newest frame, so a frame that arrives while
it is busy is dropped, never queued), processed rate, latency (publish -> array) percentiles and its first
vs last tenth (a backlog would make it grow), wrong / false / missed codes, RSS at the first answer, after the
warm-up (10 % of the frames) and at the end, with the growth in %. Exit status 1 when a code was wrong or
false, the node died, or memory grew by 5 % or more.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from bench import rosproc
from bench.rosproc import node_pid  # noqa: F401  (test/ros/test_soak.py uses soak.node_pid)

ROOT = Path(__file__).resolve().parents[1]
BASE_SECS = 200000            # header stamps: BASE_SECS + frame index (real_stamps=False)


def make_frames(size=(640, 480), encoding="bgr8"):
    """16 frames: (sensor_msgs/Image without header, frozenset of expected texts)."""
    import cv2
    import segno
    from sensor_msgs.msg import Image
    w, h = size
    rng = np.random.default_rng(10000)
    out = []
    for k in range(8):
        text = f"soak frame {k}: " + "x" * (k * 7)
        qr = segno.make_qr(text, error="m")
        m = np.array([list(r) for r in qr.matrix], np.uint8)
        scale = 3 + k % 4
        code = np.kron(1 - np.pad(m, 4), np.ones((scale, scale), np.uint8)) * 255
        frame = np.full((h, w), 235, np.uint8)
        frame = cv2.GaussianBlur(np.clip(frame + rng.normal(0, 6, frame.shape), 0, 255).astype(np.uint8), (3, 3), 0)
        y = int(rng.integers(0, h - code.shape[0]))
        x = int(rng.integers(0, w - code.shape[1]))
        frame[y:y + code.shape[0], x:x + code.shape[1]] = code
        out.append((frame, frozenset([text])))
    yy, xx = np.mgrid[0:h, 0:w]
    empty = [rng.integers(0, 256, (h, w), dtype=np.uint8), np.full((h, w), 128, np.uint8),
             ((yy // 16 + xx // 16) % 2 * 255).astype(np.uint8),
             cv2.GaussianBlur(rng.integers(0, 256, (h, w), dtype=np.uint8), (0, 0), 2)]
    page = np.full((h, w), 255, np.uint8)
    for i, yline in enumerate(range(30, h, 34)):
        cv2.putText(page, f"line {i}: the quick brown fox jumps over the lazy dog 0123", (8, yline),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.8, 0, 2, cv2.LINE_AA)
    empty += [page, np.zeros((h, w), np.uint8), np.full((h, w), 255, np.uint8),
              np.tile(np.linspace(0, 255, w).astype(np.uint8), (h, 1))]
    out += [(f, frozenset()) for f in empty]
    msgs = []
    for frame, texts in out:
        if encoding == "mono8":
            data, step = frame, w
        elif encoding in ("bgr8", "rgb8"):
            data, step = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR), 3 * w
        else:
            raise ValueError(f"--encoding mono8, bgr8 or rgb8, not {encoding!r}")
        msgs.append((Image(height=h, width=w, encoding=encoding, step=step, data=data.tobytes()), texts))
    # interleave: code, no code, code, ...
    return [msgs[(i // 2) if i % 2 == 0 else 8 + i // 2] for i in range(16)]


def proc_sample(pid: int):
    """(VmRSS in kB, CPU seconds) of a process, or None when it is gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    rss = next(int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS:"))
    cpu = (int(stat[11]) + int(stat[12])) / os.sysconf("SC_CLK_TCK")
    return rss, cpu


class Soak:
    """Publisher, subscriber and sampler in this (rospy-initialised) process, against a running node.

    templates: [(sensor_msgs/Image without header, frozenset of expected texts)], published in turn (default
    make_frames(encoding)). real_stamps: stamp each frame with rospy.Time.now() at publish and measure the
    latency from that stamp to the QRCodeArray's arrival (as a camera driver stamps); otherwise the stamps
    are BASE_SECS + frame index and the latency is measured from the publish call (monotonic clock)."""

    def __init__(self, image_topic, codes_topic, pid, frames, rate, alive=lambda: True, encoding="bgr8",
                 templates=None, real_stamps=False):
        import rospy
        from sensor_msgs.msg import Image

        from qrreader.msg import QRCodeArray
        self.rospy, self.pid, self.frames, self.rate, self.alive = rospy, pid, frames, float(rate), alive
        self.templates = templates if templates is not None else make_frames(encoding=encoding)
        self.real_stamps = real_stamps
        self.pub = rospy.Publisher(image_topic, Image, queue_size=10)
        self.t_pub = {}
        self.stamps = {}           # (secs, nsecs) -> frame index
        self.results = {}          # frame index -> (arrival monotonic, arrival - stamp in s, texts)
        self.lock = threading.Lock()
        self.sub = rospy.Subscriber(codes_topic, QRCodeArray, self._on_array, queue_size=1000, buff_size=2 ** 20)
        self.samples = []          # (time, frames published, rss kB, cpu s)

    def _on_array(self, msg):
        t = time.monotonic()
        since_stamp = (self.rospy.Time.now() - msg.header.stamp).to_sec()
        i = self.stamps.get((msg.header.stamp.secs, msg.header.stamp.nsecs))
        with self.lock:
            if i is not None and i not in self.results:
                self.results[i] = (t, since_stamp, [c.text for c in msg.codes])

    def wait_connected(self, timeout=60):
        deadline = time.monotonic() + timeout
        while not (self.pub.get_num_connections() and self.sub.get_num_connections()):
            if time.monotonic() > deadline or not self.alive():
                raise RuntimeError("the node did not connect")
            time.sleep(0.05)
        time.sleep(1.0)   # the node's side counts our subscriber a moment later (lazy processing)

    def _sampler(self, stop):
        while not stop.is_set():
            s = proc_sample(self.pid)
            if s is None:
                break
            self.samples.append((time.monotonic(), len(self.t_pub), *s))
            stop.wait(1.0)

    def run(self, progress=None):
        from sensor_msgs.msg import Image
        from std_msgs.msg import Header
        self.wait_connected()
        stop = threading.Event()
        sampler = threading.Thread(target=self._sampler, args=(stop,), daemon=True)
        sampler.start()
        t0 = time.monotonic()
        cpu0 = time.process_time()
        period = 1.0 / self.rate
        late = 0
        for i in range(self.frames):
            target = t0 + i * period
            now = time.monotonic()
            if now < target:
                time.sleep(target - now)
            elif now - target > period:
                late += 1
            t = self.templates[i % len(self.templates)][0]
            stamp = self.rospy.Time.now() if self.real_stamps else self.rospy.Time(BASE_SECS + i, 0)
            self.stamps[(stamp.secs, stamp.nsecs)] = i
            msg = Image(header=Header(stamp=stamp, frame_id="soak"), height=t.height,
                        width=t.width, encoding=t.encoding, step=t.step, data=t.data)   # data shared, not copied
            self.t_pub[i] = time.monotonic()
            self.pub.publish(msg)
            if progress and i % 500 == 0:
                progress(i, self)
            if i % 200 == 0 and not self.alive():
                break
        t_end = time.monotonic()
        self.own_cpu_pct = 100.0 * (time.process_time() - cpu0) / max(1e-9, t_end - t0)
        deadline = t_end + 5.0
        while time.monotonic() < deadline and (self.frames - 1) not in self.results:
            time.sleep(0.1)
        time.sleep(1.0)
        stop.set()
        sampler.join(3)
        return self.report(t0, t_end, late)

    def report(self, t0, t_end, late):
        published = len(self.t_pub)
        wrong = false = missed = 0
        codes = dict(expected=0, read=0, missed=0, wrong=0, false=0)   # codes (not frames) in answered frames
        lat = []
        for i, (t, since_stamp, texts) in sorted(self.results.items()):
            want = self.templates[i % len(self.templates)][1]
            lat.append(since_stamp if self.real_stamps else t - self.t_pub[i])
            if want is None:   # a real photo without texts (throughput.py --photos): codes counted, not checked
                codes["unchecked"] = codes.get("unchecked", 0) + len(texts)
                continue
            got = set(texts)
            codes["expected"] += len(want)
            codes["read"] += len(got & want)
            codes["missed"] += len(want - got)
            codes["false" if not want else "wrong"] += len(got - want) + len(texts) - len(got)
            if not want and got:
                false += 1
            elif got - want or len(texts) != len(set(texts)):
                wrong += 1
            elif want - got:
                missed += 1
        lat = np.array(lat) if lat else np.zeros(1)
        tenth = max(1, len(lat) // 10)
        rss = [(n, r) for _, n, r, _ in self.samples]
        warm_n = max(1, published // 10)
        rss_first = rss[0][1] if rss else 0
        rss_warm = next((r for n, r in rss if n >= warm_n), rss[-1][1] if rss else 0)
        rss_end = rss[-1][1] if rss else 0
        half = [(n, r) for n, r in rss if n >= published // 2]
        slope = float(np.polyfit([n for n, _ in half], [r for _, r in half], 1)[0] * 1000) if len(half) > 3 else 0.0
        cpu = (self.samples[-1][3] - self.samples[0][3]) / max(1e-9, self.samples[-1][0] - self.samples[0][0]) \
            if len(self.samples) > 1 else 0.0
        duration = t_end - t0
        return {
            "frames_published": published, "frames_answered": len(self.results),
            "dropped": published - len(self.results), "publish_late": late,
            "rate_target_hz": self.rate, "rate_published_hz": round(published / duration, 2),
            "rate_processed_hz": round(len(self.results) / duration, 2), "duration_s": round(duration, 1),
            "latency_from": "header stamp (publish time) -> arrival" if self.real_stamps else "publish -> arrival",
            "latency_ms": {"p50": round(1e3 * float(np.percentile(lat, 50)), 1),
                           "p90": round(1e3 * float(np.percentile(lat, 90)), 1),
                           "p95": round(1e3 * float(np.percentile(lat, 95)), 1),
                           "p99": round(1e3 * float(np.percentile(lat, 99)), 1),
                           "max": round(1e3 * float(lat.max()), 1),
                           "first_tenth_mean": round(1e3 * float(lat[:tenth].mean()), 1),
                           "last_tenth_mean": round(1e3 * float(lat[-tenth:].mean()), 1)},
            "wrong_codes": wrong, "false_codes": false, "missed_codes": missed, "codes": codes,
            "rss_kb": {"first": rss_first, "after_warmup": rss_warm, "end": rss_end,
                       "max": max((r for _, r in rss), default=0), "warmup_frames": warm_n},
            "rss_growth_pct": round(100.0 * (rss_end - rss_warm) / rss_warm, 2) if rss_warm else None,
            "rss_slope_kb_per_1000_frames_second_half": round(slope, 1),
            "node_cpu_pct": round(100 * cpu, 1), "publisher_cpu_pct": round(getattr(self, "own_cpu_pct", 0.0), 1),
            "rss_series": [(n, r) for n, r in rss][:: max(1, len(rss) // 200)],
        }

    def close(self):
        self.sub.unregister()
        self.pub.unregister()


def progress(i, s):
    last = s.samples[-1] if s.samples else (0, 0, 0, 0)
    print(f"  {i:6d} frames published, {len(s.results):6d} answered, RSS {last[2] / 1024:.1f} MiB",
          file=sys.stderr, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=10000)
    ap.add_argument("--rate", type=float, default=20.0, help="frames per second (default 20)")
    ap.add_argument("--encoding", default="bgr8", choices=("bgr8", "rgb8", "mono8"))
    ap.add_argument("--backend", default="auto", choices=("auto", "opencl", "numpy"))
    ap.add_argument("--json", type=Path)
    ap.add_argument("--log-dir", type=Path, default=Path("/tmp/qrreader-soak"))
    args = ap.parse_args(argv)

    node_args = ["image:=/soak/image", "qr_codes:=/soak/qr_codes", f"_backend:={args.backend}", "_stats_period:=30.0"]
    with rosproc.master_and_node(args.log_dir, "qrreader_soak", node_args, caller="soak") as (node, pid):
        soak = Soak("/soak/image", "/soak/qr_codes", pid, args.frames, args.rate, alive=lambda: node.poll() is None,
                    encoding=args.encoding)
        rep = soak.run(progress)
        rep["node_alive"] = node.poll() is None
        rep["encoding"] = args.encoding
        rep["size"] = "640x480"
        rep["node_backend"] = rosproc.node_backend(args.log_dir / "node.log")
        soak.close()
    series = rep.pop("rss_series")
    print(json.dumps(rep, indent=1))
    r = rep["rss_kb"]
    print(f"\nsoak: {rep['frames_published']} {rep['size']} {rep['encoding']} frames at {rep['rate_target_hz']:g} Hz "
          f"in {rep['duration_s']} s: {rep['frames_answered']} answered ({rep['rate_processed_hz']} Hz), "
          f"{rep['dropped']} dropped; latency p50 {rep['latency_ms']['p50']} ms, p99 {rep['latency_ms']['p99']} ms "
          f"(first tenth {rep['latency_ms']['first_tenth_mean']} ms, last {rep['latency_ms']['last_tenth_mean']} ms); "
          f"RSS {r['first'] / 1024:.1f} MiB first, {r['after_warmup'] / 1024:.1f} after {r['warmup_frames']} frames, "
          f"{r['end'] / 1024:.1f} at the end ({rep['rss_growth_pct']:+.2f} %); wrong {rep['wrong_codes']}, "
          f"false {rep['false_codes']}, missed {rep['missed_codes']}; node CPU {rep['node_cpu_pct']} %")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(dict(rep, rss_series=series), indent=1))
    bad = rep["wrong_codes"] or rep["false_codes"] or not rep["node_alive"] or (rep["rss_growth_pct"] or 0) >= 5
    return int(bool(bad))


if __name__ == "__main__":
    sys.exit(main())
