"""Issue 7's rules without a master: repeat throttling, diagnostics levels, the window rule (the pose
maths moved with qrreader.pose to test/unit/test_pose.py)."""
from __future__ import annotations

from qrreader.ros import diagnostics
from qrreader.ros.barcode import RepeatThrottle
from qrreader.ros.params import odd_window


def test_throttle_follows_zbar_ros():
    t = RepeatThrottle(2.0)
    assert t.allow("a", 10.0)
    assert not t.allow("a", 11.0)          # within 2 s of its publication
    assert t.allow("b", 11.0)              # another payload is independent
    assert not t.allow("a", 12.0)          # seeing it again did not extend the 2 s ...
    assert t.allow("a", 12.01)             # ... so it is published 2 s after the first time
    assert not t.allow("a", 13.0)
    always = RepeatThrottle(0.0)
    assert all(always.allow("a", 1.0) for _ in range(3))


def _snap(t, **kw):
    return diagnostics.Snapshot(t=t, **kw)


def _eval(now, start, **kw):
    args = dict(backend="opencl", requested="auto", device="pthread-cpu", input_topic="/cam/image",
                wanted=True, camera_info="none received yet")
    args.update(kw)
    return diagnostics.evaluate(now, start, 0.05, **args)


def test_diagnostics_levels():
    start = _snap(0.0)
    ok = _eval(_snap(5.0, received=50, processed=45, dropped=5, latency_sum=1.0, latency_n=45), start)
    assert ok.level == diagnostics.OK and "9.0 of 10.0" in ok.message
    assert ok.values["input rate (Hz)"] == "10.00" and ok.values["processed rate (Hz)"] == "9.00"
    assert ok.values["latency mean (ms)"] == "22.2" and ok.values["OpenCL device"] == "pthread-cpu"
    most = _eval(_snap(5.0, received=50, processed=10, dropped=40), start)
    assert most.level == diagnostics.WARN and "dropping most frames" in most.message
    few = _eval(_snap(5.0, received=3, processed=1, dropped=2), start)      # too few frames to judge
    assert few.level == diagnostics.OK
    fallback = _eval(_snap(5.0, received=10, processed=10), start, backend="numpy", requested="auto")
    assert fallback.level == diagnostics.WARN and "NumPy" in fallback.message
    chosen = _eval(_snap(5.0, received=10, processed=10), start, backend="numpy", requested="numpy")
    assert chosen.level == diagnostics.OK
    cpu = _eval(_snap(5.0, received=10, processed=10), start, backend="cpu", requested="auto", device=None)
    assert cpu.level == diagnostics.OK                          # no GPU: the CPU backend is auto's choice
    named = _eval(_snap(5.0, received=10, processed=10), start, backend="cpu", requested="auto", device=None,
                  device_requested="gpu")
    assert named.level == diagnostics.WARN and "'gpu' unavailable: reading on the cpu backend" in named.message
    idle = _eval(_snap(5.0, received=10, idle=10), start, wanted=False)
    assert idle.level == diagnostics.OK and idle.message.startswith("idle")
    unreadable = _eval(_snap(5.0, received=10, skipped=10), start)
    assert unreadable.level == diagnostics.WARN


def test_stats_window_slides():
    s = diagnostics.Stats(window_s=5.0)
    for t in range(0, 12):
        now, start, _ = s.snapshot(float(t), dict(received=10 * t))
    assert now.t == 11.0 and 5.0 <= now.t - start.t <= 6.0
    assert now.received - start.received == 10 * (now.t - start.t)


def test_window_made_odd():
    assert [odd_window(w) for w in (0, 1, 2, 3, 40, 41, 255)] == [0, 3, 3, 3, 41, 41, 255]
