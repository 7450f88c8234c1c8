"""Effort levels (options.EFFORTS) and the per-frame deadline: what each level runs, and that a deadline stops
a frame of texture that would take seconds (the speed itself is bench/front.py's business)."""
import time
from pathlib import Path

import numpy as np
import pytest

import qrreader
from conftest import render
from qrreader.options import EFFORTS, ReaderOptions

ROOT = Path(__file__).resolve().parents[2]


def test_thorough_is_the_default_reader():
    assert ReaderOptions.preset("thorough") == ReaderOptions()
    assert qrreader.Reader(effort="thorough", backend="numpy").options == ReaderOptions(backend="numpy")


def test_an_effort_is_a_preset_that_overrides_change():
    o = qrreader.Reader(effort="fast", backend="numpy", zbar_budget=20, deadline_ms=40).options
    assert (o.effort, o.extra_passes, o.lost_finders, o.deadline_ms, o.zbar_budget) == ("fast", False, False, 40, 20)
    assert ReaderOptions.preset("balanced").deadline_ms is None     # a time bound is asked for apart
    assert set(EFFORTS) == {"fast", "balanced", "thorough"}


@pytest.mark.parametrize("bad, err", [(dict(effort="quick"), ValueError), (dict(deadline_ms=0), ValueError),
                                      (dict(zbar_calls=3), TypeError), (dict(largest_auto_window=7), ValueError),
                                      (dict(bright_marks="False"), ValueError)])   # a string would read as true
def test_bad_options_are_refused_by_name(bad, err):
    with pytest.raises(err, match="quick|deadline_ms|zbar_calls|largest_auto_window|bright_marks"):
        qrreader.Reader(backend="numpy", **bad)


def test_options_and_effort_together_are_refused():
    with pytest.raises(TypeError, match="not both"):
        qrreader.Reader(ReaderOptions(), effort="fast")


def test_fast_reads_a_plain_code_in_one_pass_at_half_the_size():
    r = qrreader.Reader(effort="fast", backend="numpy")
    frame = np.full((1080, 1920), 255, np.uint8)
    code = render("fast one pass", scale=8)
    frame[300:300 + code.shape[0], 500:500 + code.shape[1]] = code
    assert [c.text for c in r.decode(frame)] == ["fast one pass"]
    assert [p.reason for p in r.last_stats.passes] == ["first, 2x smaller"] and not r.last_stats.cut_short


def test_fast_reads_small_modules_at_full_size_when_half_the_size_read_nothing():
    r = qrreader.Reader(effort="fast", backend="numpy")
    frame = np.full((1080, 1920), 255, np.uint8)
    code = render("small modules", scale=2)
    frame[301:301 + code.shape[0], 501:501 + code.shape[1]] = code   # odd: at half size each px mixes two modules
    assert [c.text for c in r.decode(frame)] == ["small modules"]
    assert [(p.reason, p.codes) for p in r.last_stats.passes] == [("first, 2x smaller", 0),
                                                                  ("full size (nothing read scaled down)", 1)]


def test_a_deadline_cuts_a_frame_of_texture_short():
    """falsepositives-2/01 inverted: rings that ZBar takes up to 0.7 s a crop on (17-30 s a frame without a
    deadline on the 2-core dev VM); with 200 ms the frame ends within a few ZBar-free steps of it."""
    from qrreader.cli import load_image
    img = 255 - load_image(ROOT / "test" / "data" / "falsepositives" / "falsepositives-2_01.webp")
    r = qrreader.Reader(backend="numpy", deadline_ms=200)
    t0 = time.perf_counter()
    assert r.decode(img) == []
    assert time.perf_counter() - t0 < 1.5          # generous: the bound is the deadline plus one step
    assert r.last_stats.cut_short and "cut short" in r.last_stats.summary()


def test_without_a_deadline_a_frame_is_never_cut_short():
    r = qrreader.Reader(backend="numpy")
    r.decode(render("no deadline", scale=4))
    assert not r.last_stats.cut_short and r.last_stats.codes == 1


def test_balanced_spends_at_most_half_of_thoroughs_zbar_pixels_on_texture(monkeypatch):
    """Counted with ZBar stubbed out (nothing decodes in this photo): balanced's 2 Mpx a pass (docs/tuning.md)
    bounds the crops that made its slowest dev photos at 1080p (0-code high_version frames, 4-6 Mpx)."""
    from qrreader import zbar
    from qrreader.cli import load_image
    pixels = []
    monkeypatch.setattr(zbar.ZBar, "_scan", lambda self, scanner, crop: pixels.append(crop.size) or [])
    img = 255 - load_image(ROOT / "test" / "data" / "falsepositives" / "falsepositives-2_01.webp")
    spent = {}
    for effort in ("thorough", "balanced"):
        pixels.clear()
        assert qrreader.Reader(backend="numpy", effort=effort).decode(img) == []
        spent[effort] = sum(pixels)
    assert spent["balanced"] <= 0.6 * spent["thorough"] and spent["balanced"] <= 4_000_000, spent


def test_the_exempt_zbar_calls_are_half_the_levels_budget():
    # falsepositives-2/01 (texture whose timing patterns count sizes): fast 31 -> 18 ZBar calls (docs/tuning.md)
    from qrreader.budget import ZBarBudget
    for calls, exempt in ((12, 6), (60, 30)):
        b = ZBarBudget(calls, 10 ** 9)
        b.start_pass(1.0, 0)
        allowed = sum(b.allow(1000, True, 0) for _ in range(3 * calls))
        assert allowed == calls + exempt and b.exempt_calls == exempt


def test_a_pass_is_costed_by_the_pixels_it_thresholds():
    """Under a deadline a pass whose threshold and scan would end past it (at twice the first pass's time per
    pixel) is not started: a 12 Mpx photo's whole-frame pass takes 55-110 ms of kernels (docs/tuning.md)."""
    from qrreader.passes import Pass, pass_pixels
    assert pass_pixels(Pass(1, 41, 10, "whole"), (1080, 1920)) == 1080 * 1920
    assert pass_pixels(Pass(2, 41, 10, "half"), (1080, 1920)) == 540 * 960
    assert pass_pixels(Pass(0.5, 41, 10, "twice"), (480, 640)) == 960 * 1280
    assert pass_pixels(Pass(1, 41, 10, "boxes", region=((0, 0, 128, 256), (512, 0, 640, 128))), (480, 640)) == \
        128 * 256 + 128 * 128


def test_zbar_time_a_frame_is_bounded():
    """ReaderOptions.zbar_ms: no ZBar call starts once a frame has spent it, and the one running is given only
    what is left (one texture crop took 0.46 s of ZBar: falsepositives-2/01); None: no bound."""
    from qrreader.budget import ZBarBudget
    b = ZBarBudget(60, 4_000_000, None, 0.25)
    assert b.allow(1000, False, 0) and abs(b.remaining_zbar() - 0.25) < 1e-9
    b.spend(0.2)
    assert abs(b.remaining_zbar() - 0.05) < 1e-9 and b.allow(1000, False, 0)
    b.spend(0.06)
    assert not b.allow(1000, True, 0) and b.spent and b.remaining_zbar() == 0.0 and not b.cut_short
    assert ZBarBudget(60, 4_000_000, None, None).remaining_zbar() is None
    assert ReaderOptions().zbar_ms == 250.0 and ReaderOptions(zbar_ms=None).zbar_ms is None
    with pytest.raises(ValueError, match="zbar_ms"):
        ReaderOptions(zbar_ms=0)


def test_a_zbar_call_abandoned_while_queued_never_runs():
    """Past a call's timeout ZBar goes on in the background (it cannot be stopped); a call still queued behind
    _ABANDONED + 1 stuck ones is cancelled, not run later on a crop nobody waits for (issue 29)."""
    import threading
    import time

    from qrreader import zbar

    class StuckZBar(zbar.ZBar):
        def __init__(self):
            super().__init__()
            self.ran, self.release = [], threading.Event()

        def _read(self, crop):
            self.ran.append(int(crop[0, 0]))
            self.release.wait(5.0)
            return None

    z = StuckZBar()
    crop = np.zeros((8, 8), np.uint8)
    for k in range(zbar._ABANDONED + 1):                  # every worker stuck
        crop[0, 0] = k
        with pytest.raises(TimeoutError):
            z.read(crop, timeout=0.05)
    crop[0, 0] = 99
    with pytest.raises(TimeoutError):
        z.read(crop, timeout=0.05)                         # queued behind them, then abandoned
    z.release.set()
    time.sleep(0.3)
    assert sorted(z.ran) == list(range(zbar._ABANDONED + 1))


def test_a_pass_that_would_be_skipped_is_not_costed_against_the_deadline():
    """passes.runnable: an if_nothing_read pass after a code read is skipped before it is costed, so it cannot
    mark the frame cut short (the node's cut-short count: issue 29)."""
    import time

    from qrreader.budget import ZBarBudget
    from qrreader.passes import Pass, runnable

    budget = ZBarBudget(60, 4_000_000, time.perf_counter() + 10.0, None)
    plan = [Pass(2, 91, 10, "scaled down (nothing read)", if_nothing_read=True), Pass(1, 41, 5, "cheap")]
    ran = list(runnable(plan, budget, ["a code"], 1e-9, (1080, 1920)))
    assert [p.reason for p in ran] == ["cheap"] and not budget.cut_short
    # a pass whose own cost ends past the deadline is not started, and the frame is cut short
    ran = list(runnable(plan, budget, [], 1.0, (1080, 1920)))          # 1 ms a pixel
    assert ran == [] and budget.cut_short
