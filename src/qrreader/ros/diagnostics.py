"""The node's diagnostics: rates over a sliding window and the status they give (no rospy here, so that the
rules can be tested without a master; node.py hands the result to diagnostic_updater)."""
from __future__ import annotations

import collections
import threading
from dataclasses import dataclass, field

OK, WARN, ERROR = 0, 1, 2

WINDOW_S = 5.0          # rates and shares over the last 5 s
MOST = 0.5              # "dropping most frames": more than half of those received in the window
MIN_FRAMES = 5          # ... and at least this many received (one dropped frame of two is no pattern)
COUNTERS = ("received", "processed", "dropped", "limited", "skipped", "idle", "debug", "cut_short")


@dataclass
class Snapshot:
    t: float
    received: int = 0
    processed: int = 0
    dropped: int = 0
    limited: int = 0
    skipped: int = 0
    idle: int = 0
    debug: int = 0
    cut_short: int = 0
    codes: int = 0
    latency_sum: float = 0.0
    latency_n: int = 0
    latency_max: float = 0.0      # max over the frames since the previous snapshot
    decode_sum: float = 0.0


@dataclass
class Status:
    level: int
    message: str
    values: dict = field(default_factory=dict)


class Stats:
    """What the frame counters do not hold (codes, latency, decode time; thread-safe) and the window of
    snapshots the rates are computed over."""

    def __init__(self, window_s: float = WINDOW_S):
        self.window_s = window_s
        self._lock = threading.Lock()
        self._sums = dict(codes=0, latency_sum=0.0, latency_n=0, decode_sum=0.0)
        self._latency_max = 0.0
        self._history: collections.deque = collections.deque()

    def processed(self, latency_s: float | None, decode_s: float, codes: int) -> None:
        """One processed frame; latency None when the frame has no stamp."""
        with self._lock:
            self._sums["codes"] += codes
            self._sums["decode_sum"] += decode_s
            if latency_s is not None:
                self._sums["latency_sum"] += latency_s
                self._sums["latency_n"] += 1
                self._latency_max = max(self._latency_max, latency_s)

    def snapshot(self, now: float, counts: dict) -> tuple[Snapshot, Snapshot, float]:
        """(now, window start, max latency in the window) after recording `now` with the frame counters;
        the window start is the oldest snapshot not older than window_s."""
        with self._lock:
            snap = Snapshot(t=now, latency_max=self._latency_max, **self._sums,
                            **{k: counts.get(k, 0) for k in COUNTERS})
            self._latency_max = 0.0
        self._history.append(snap)
        while len(self._history) > 2 and now - self._history[1].t >= self.window_s:
            self._history.popleft()
        start = self._history[0]
        return snap, start, max((s.latency_max for s in self._history if s is not start), default=0.0)


def evaluate(now: Snapshot, start: Snapshot, history_max_latency: float, *, backend: str, requested: str,
             device: str | None, input_topic: str, device_requested: str = "", wanted: bool, camera_info: str, expected_type: str = "",
             topic_type: str = "", since_frame: float | None = None, frame_timeout: float = 0.0,
             max_rate: float = 0.0) -> Status:
    """Level, message and key/values for one diagnostics update.

    topic_type: the image topic's type at the master ("" unknown), ERROR when it is not expected_type;
    since_frame: seconds since the last frame (or since subscribing; None: not subscribed), WARN beyond
    frame_timeout (> 0) while somebody listens (wanted); device_requested: the ~device parameter (an OpenCL
    device that does not open is a WARN: the node reads on the CPU)."""
    dt = now.t - start.t
    d = {k: getattr(now, k) - getattr(start, k) for k in COUNTERS + ("codes", "latency_sum", "latency_n",
                                                                      "decode_sum")}
    rate = (lambda n: n / dt) if dt > 0 else (lambda n: 0.0)
    latency = f"{1000 * d['latency_sum'] / d['latency_n']:.1f}" if d["latency_n"] else "-"
    values = {
        "input topic": input_topic,
        "input topic type": topic_type or "no publisher",
        "input rate (Hz)": f"{rate(d['received']):.2f}",
        "processed rate (Hz)": f"{rate(d['processed']):.2f}",
        "dropped rate (Hz)": f"{rate(d['dropped']):.2f}",
        "max_rate (Hz)": f"{max_rate:g}" if max_rate > 0 else "none",
        "window (s)": f"{dt:.1f}",
        "since last frame (s)": f"{since_frame:.1f}" if since_frame is not None else "not subscribed",
        "frames received": str(now.received),
        "frames processed": str(now.processed),
        "frames dropped (a newer one arrived)": str(now.dropped),
        "frames skipped (max_rate)": str(now.limited),
        "frames skipped (unreadable)": str(now.skipped),
        "frames ignored (no subscribers)": str(now.idle),
        "frames cut short (deadline)": str(now.cut_short),
        "codes read": str(now.codes),
        "debug images drawn": str(now.debug),
        "latency mean (ms)": latency,
        "latency max (ms)": f"{1000 * history_max_latency:.1f}" if d["latency_n"] else "-",
        "decode time mean (ms)": f"{1000 * d['decode_sum'] / d['processed']:.1f}" if d["processed"] else "-",
        "backend": backend,
        "backend requested": requested,
        "OpenCL device": device or "none",
        "camera_info": camera_info,
        "subscribers": "yes" if wanted else "none (not processing)",
    }
    if topic_type and expected_type and topic_type != expected_type:
        return Status(ERROR, f"{input_topic} is {topic_type}, the node reads {expected_type} "
                             "(~image_transport / ~compressed)", values)
    problems = []
    if device_requested and requested in ("auto", "opencl") and backend != "opencl":
        problems.append(f"OpenCL device {device_requested!r} unavailable: reading on the {backend} backend")
    elif backend == "numpy" and requested != "numpy":
        problems.append("fell back to the NumPy backend (Numba missing, OpenCL unavailable)")
    if wanted and since_frame is not None and frame_timeout > 0 and since_frame > frame_timeout:
        problems.append(f"no frame on {input_topic} for {since_frame:.0f} s")
    if d["received"] >= MIN_FRAMES and d["dropped"] > MOST * d["received"]:
        problems.append(f"dropping most frames ({d['dropped']} of {d['received']} in {dt:.0f} s): "
                        "the reader is slower than the camera")
    if d["received"] and d["skipped"] == d["received"] and not d["processed"]:
        problems.append(f"every frame unreadable ({d['skipped']} skipped)")
    if problems:
        return Status(WARN, "; ".join(problems), values)
    if not wanted:
        return Status(OK, "idle: nobody subscribes to an output", values)
    if not d["received"]:
        return Status(OK, f"waiting for frames on {input_topic}", values)
    summary = (f"reading {rate(d['processed']):.1f} of {rate(d['received']):.1f} frames/s, latency {latency} ms; "
               f"in {dt:.0f} s {d['dropped']} dropped, {d['limited']} over max_rate, {d['cut_short']} cut short")
    return Status(OK, summary, values)
