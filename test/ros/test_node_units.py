"""Issues 13 and 16 without a master: the mailbox and the rate limit driven alone, and the diagnostics rules
for a silent camera, a wrong image type and the summary (frames over max_rate, frames cut short)."""
from __future__ import annotations

import threading
import time

from qrreader.ros import diagnostics
from qrreader.ros.mailbox import Mailbox, RateLimit


def test_mailbox_keeps_the_newest_and_counts_the_dropped():
    box = Mailbox()
    assert box.take(timeout=0.01) is None
    assert box.put("a") is False
    assert box.put("b") is True and box.put("c") is True     # a and b were never taken
    assert box.take(0) == "c" and box.take(timeout=0.01) is None
    assert box.dropped == 2


def test_mailbox_wakes_a_waiting_taker():
    box, got = Mailbox(), []
    taker = threading.Thread(target=lambda: got.append(box.take(timeout=5.0)))
    taker.start()
    time.sleep(0.1)
    t0 = time.monotonic()
    box.put("frame")
    taker.join(5.0)
    assert got == ["frame"] and time.monotonic() - t0 < 1.0


def test_mailbox_under_a_slow_taker_drops_but_never_loses_the_last():
    """A producer at 1 kHz, a taker 20x slower: every item is either taken or counted dropped, and the
    last one put is taken."""
    box, taken, n = Mailbox(), [], 400
    done = threading.Event()

    def take():
        while True:             # until the box is empty once the producer is done
            item = box.take(timeout=0.2)
            if item is None and done.is_set():
                return
            if item is not None:
                taken.append(item)
                time.sleep(0.02)

    taker = threading.Thread(target=take)
    taker.start()
    for i in range(n):
        box.put(i)
        time.sleep(0.001)
    done.set()
    taker.join(10.0)
    assert not taker.is_alive()
    assert taken[-1] == n - 1 and taken == sorted(taken)
    assert len(taken) + box.dropped == n and box.dropped > n // 2


def test_rate_limit_takes_every_third_frame_of_a_jittery_30hz_camera():
    limit = RateLimit(10.0)
    jitter = [0.004, -0.003, 0.002, -0.004, 0.0, 0.003]
    times = [i / 30.0 + jitter[i % len(jitter)] for i in range(300)]     # 10 s
    accepted = [t for t in times if limit.accept(t)]
    assert 99 <= len(accepted) <= 101
    gaps = [b - a for a, b in zip(accepted, accepted[1:])]
    assert min(gaps) > 0.08 and max(gaps) < 0.12               # no frame lost to jitter: every third


def test_rate_limit_bounds_any_stretch_and_restarts_after_a_pause():
    limit = RateLimit(5.0)
    accepted = [t for t in (i / 1000.0 for i in range(3000)) if limit.accept(t)]    # 1 kHz for 3 s
    assert len(accepted) <= 3 * 5 + 1
    assert limit.accept(10.0) and not limit.accept(10.05)       # after a pause: now, then a period later
    limit.set_rate(0)
    assert all(limit.accept(10.06) for _ in range(5))


def _eval(now, start=None, **kw):
    args = dict(backend="opencl", requested="auto", device="pthread-cpu", input_topic="/cam/image",
                wanted=True, camera_info="none received yet", expected_type="sensor_msgs/Image")
    args.update(kw)
    return diagnostics.evaluate(now, start or diagnostics.Snapshot(t=0.0), 0.05, **args)


def test_no_frame_for_frame_timeout_is_a_warning():
    quiet = diagnostics.Snapshot(t=5.0)
    waiting = _eval(quiet, since_frame=2.0, frame_timeout=5.0)
    assert waiting.level == diagnostics.OK and waiting.message.startswith("waiting for frames")
    silent = _eval(quiet, since_frame=7.5, frame_timeout=5.0)
    assert silent.level == diagnostics.WARN and "no frame on /cam/image for 8 s" in silent.message
    assert _eval(quiet, since_frame=7.5, frame_timeout=0.0).level == diagnostics.OK        # 0: never
    assert _eval(quiet, since_frame=None, frame_timeout=5.0).level == diagnostics.OK       # not subscribed
    idle = _eval(quiet, since_frame=7.5, frame_timeout=5.0, wanted=False)                  # nobody listens
    assert idle.level == diagnostics.OK and idle.message.startswith("idle")


def test_wrong_image_type_is_an_error():
    st = _eval(diagnostics.Snapshot(t=5.0), topic_type="sensor_msgs/CompressedImage")
    assert st.level == diagnostics.ERROR
    assert "/cam/image is sensor_msgs/CompressedImage, the node reads sensor_msgs/Image" in st.message
    assert st.values["input topic type"] == "sensor_msgs/CompressedImage"
    assert _eval(diagnostics.Snapshot(t=5.0), topic_type="sensor_msgs/Image").level == diagnostics.OK
    assert _eval(diagnostics.Snapshot(t=5.0), topic_type="").values["input topic type"] == "no publisher"


def test_summary_names_rate_latency_dropped_limited_and_cut_short():
    now = diagnostics.Snapshot(t=5.0, received=150, processed=45, dropped=5, limited=100, cut_short=3,
                               latency_sum=1.8, latency_n=45)
    st = _eval(now, since_frame=0.01, frame_timeout=5.0, max_rate=10.0)
    assert st.level == diagnostics.OK
    assert st.message == ("reading 9.0 of 30.0 frames/s, latency 40.0 ms; in 5 s 5 dropped, 100 over max_rate, "
                          "3 cut short")
    v = st.values
    assert v["frames skipped (max_rate)"] == "100" and v["frames cut short (deadline)"] == "3"
    assert v["max_rate (Hz)"] == "10" and v["since last frame (s)"] == "0.0"
    # frames over max_rate are not "dropped": no "slower than the camera" warning for them
    assert "dropping" not in st.message
