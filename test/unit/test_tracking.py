"""Tracking (ReaderOptions.track): in a stream the previous frame's codes are read first at their corners, and
the first pass relocates them by their own finder patterns (tracking.py)."""
import numpy as np

import qrreader
from qrreader import tracking
from conftest import modules, place, render

CORNERS = np.array([[200, 120], [380, 130], [370, 310], [190, 300]], float)


def frame(text, corners, shape=(480, 640), seed=0):
    return place(render(text, scale=6), modules(text), 6, 4, corners, shape=shape, noise=3, seed=seed)


def test_a_code_seen_again_is_read_at_its_last_corners_and_relocated():
    """The second frame, the code moved by 1.5 modules: read by its tracked crop (one ZBar call in all: the
    first pass relocates it without ZBar), with the corners an untracked reader locates on that frame."""
    r = qrreader.Reader(backend="numpy", track=True)
    assert [c.text for c in r.decode(frame("tracked", CORNERS))] == ["tracked"]
    assert r.last_stats.tracked == 0
    moved = frame("tracked", CORNERS + (9.0, 6.0), seed=1)
    again = r.decode(moved)
    assert [c.text for c in again] == ["tracked"]
    assert r.last_stats.tracked == 1 and r.last_stats.zbar_calls == 1
    plain = qrreader.Reader(backend="numpy").decode(moved)
    np.testing.assert_allclose(again[0].corners, plain[0].corners, atol=1e-9)


def test_a_new_scene_costs_no_zbar_call_for_the_old_codes():
    """The camera turned to a wall: the code's thumbnail there no longer looks alike, so no ZBar call."""
    r = qrreader.Reader(backend="numpy", track=True)
    r.decode(frame("gone", CORNERS))
    wall = np.tile(np.linspace(60, 190, 640, dtype=np.float32), (480, 1)).astype(np.uint8)
    assert r.decode(wall) == []
    assert r.last_stats.tracked == 0 and r.last_stats.zbar_calls == 0
    assert r.last_stats.rejected["tracked: the scene changed"] == 1


def test_a_new_code_beside_a_tracked_one_is_found_too():
    """The whole frame is still scanned: a code that comes into view beside a tracked one is read."""
    r = qrreader.Reader(backend="numpy", track=True)
    r.decode(frame("first", CORNERS, shape=(480, 900)))
    two = frame("first", CORNERS, shape=(480, 900))
    second = frame("second", CORNERS + (420, 0), shape=(480, 900), seed=2)
    both = np.minimum(two, second)
    assert sorted(c.text for c in r.decode(both)) == ["first", "second"]
    assert r.last_stats.tracked == 1


def test_without_track_or_at_another_size_a_frame_does_not_depend_on_the_last():
    for r, second in ((qrreader.Reader(backend="numpy"), frame("once", CORNERS)),
                      (qrreader.Reader(backend="numpy", track=True), frame("once", CORNERS, shape=(500, 640)))):
        r.decode(frame("once", CORNERS))
        assert [c.text for c in r.decode(second)] == ["once"]
        assert r.last_stats.tracked == 0


def test_likeness_of_thumbnails():
    """The same crop moved a little stays alike; a flat one or another scene does not."""
    img = frame("alike", CORNERS)
    code = qrreader.Reader(backend="numpy").decode(img)[0]
    t = tracking.tracks_of(img, [code])[0]
    shifted = frame("alike", CORNERS + (6.0, 4.0), seed=3)
    assert tracking.likeness(tracking.thumbnail(shifted, t.quad), t.thumb) > 0.8
    flat = np.full_like(img, 128)
    assert tracking.likeness(tracking.thumbnail(flat, t.quad), t.thumb) == 0.0
    noise = np.random.default_rng(4).integers(0, 256, img.shape).astype(np.uint8)
    assert tracking.likeness(tracking.thumbnail(noise, t.quad), t.thumb) < tracking.MIN_LIKENESS


def test_forget_starts_a_new_stream():
    """Reader.forget() (the CLI calls it at each new file): the next frame tracks nothing."""
    r = qrreader.Reader(backend="numpy", track=True)
    img = frame("forgotten", CORNERS)
    r.decode(img)
    r.decode(img)
    assert r.last_stats.tracked == 1
    r.forget()
    assert [c.text for c in r.decode(img)] == ["forgotten"] and r.last_stats.tracked == 0


def test_a_code_that_stayed_is_read_by_its_grid_without_zbar():
    """The same frame again: the tracked code's module grid at its last corners reads, no ZBar call."""
    r = qrreader.Reader(backend="numpy", track=True)
    img = frame("still", CORNERS)
    r.decode(img)
    assert [c.text for c in r.decode(frame("still", CORNERS, seed=5))] == ["still"]
    assert r.last_stats.tracked == 1 and r.last_stats.zbar_calls == 0


def _stained(seed):
    """A code whose data a stain hides (its finders clean): a triplet that no guess reads, frame after frame."""
    img = frame("a stained code, past what error correction mends", CORNERS, seed=seed)
    img[170:260, 240:330] = 40
    return img


def test_a_triplet_that_failed_is_skipped_until_its_retry(monkeypatch):
    """A stained code's triplet fails on the first frame; on the next RETRY - 1 frames it counts as a failure
    without being read again, on the RETRY-th it is read again; a reader without track reads it every frame."""
    from qrreader import triplet_reading
    calls = []
    real = triplet_reading.read_triplet
    monkeypatch.setattr(triplet_reading, "read_triplet", lambda *a, **k: calls.append(1) or real(*a, **k))
    r = qrreader.Reader(backend="numpy", track=True, extra_passes=False)
    per_frame = []
    for k in range(2 * tracking.RETRY):
        n = len(calls)
        assert r.decode(_stained(k)) == []
        per_frame.append(len(calls) - n)
    tried = [n > 0 for n in per_frame]
    assert tried == [k % tracking.RETRY == 0 for k in range(2 * tracking.RETRY)]
    assert r.last_stats.rejected["tracked: failed before"] >= 1
    plain = qrreader.Reader(backend="numpy", extra_passes=False)
    for k in range(2):
        n = len(calls)
        plain.decode(_stained(k))
        assert len(calls) > n


def test_a_tracked_code_is_relocated_by_a_few_triplets_at_most(monkeypatch):
    """A large code's data makes many triplets inside it: at most RELOCATE_TRIES are located to relocate it, and
    none once one has."""
    from types import SimpleNamespace
    located = []
    far = SimpleNamespace(corners=CORNERS + 500.0, module=6.0, scaled=lambda s: far)
    monkeypatch.setattr(tracking, "locate", lambda dark, fp, t: located.append(t) or far)
    code = qrreader.Reader(backend="numpy").decode(frame("relocated", CORNERS))[0]
    fr = SimpleNamespace(relocate=[code], relocations={})
    ps = SimpleNamespace(tracked=np.zeros(9, int), dark=None, fp=None, scale=1, cover=lambda c: None)
    t = SimpleNamespace(tl=0, tr=1, bl=2)
    for _ in range(10):
        tracking.relocate_by(fr, ps, t)
    assert len(located) == tracking.RELOCATE_TRIES
    near = SimpleNamespace(corners=code.corners + 1.0, module=6.0, scaled=lambda s: near)
    monkeypatch.setattr(tracking, "locate", lambda dark, fp, t: located.append(t) or near)
    fr.relocations.clear()
    for _ in range(10):
        tracking.relocate_by(fr, ps, t)
    assert len(located) == tracking.RELOCATE_TRIES + 1 and fr.relocations[0] == -1
