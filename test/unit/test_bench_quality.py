"""Fast checks of the quality harness (bench/): scoring rules, manifest parsing, set discovery, one tiny end-to-end run.

No shared data needed: everything runs on synthetic polygons and a generated image in tmp_path.
"""
import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from bench import datasets, quality, scoring
from bench.scoring import Report, Truth, score_image


def sq(x, y, s):
    return np.array([[x, y], [x + s, y], [x + s, y + s], [x, y + s]], dtype=float)


# ------------------------------------------------------------------ geometry

def test_area_and_intersection():
    assert scoring.polygon_area(sq(0, 0, 10)) == pytest.approx(100)
    assert scoring.intersection_area(sq(0, 0, 10), sq(5, 5, 10)) == pytest.approx(25)
    assert scoring.intersection_area(sq(0, 0, 10), sq(20, 20, 5)) == 0
    # corner order and orientation do not matter; a crossed ("bow-tie") order is taken as its hull
    bowtie = sq(5, 0, 10)[[0, 2, 1, 3]]
    assert scoring.intersection_area(sq(0, 0, 10)[::-1], bowtie) == pytest.approx(50)
    # rotated square fully inside
    diamond = np.array([[5, 1], [9, 5], [5, 9], [1, 5]], float)
    assert scoring.overlap_fraction(diamond, sq(0, 0, 10)) == pytest.approx(1.0)
    assert scoring.overlap_fraction(sq(0, 0, 10), diamond) == pytest.approx(0.32)
    assert scoring.overlap_fraction(np.zeros((4, 2)), sq(0, 0, 1)) == 0  # degenerate label


def test_overlap_threshold_is_strictly_above_one_tenth():
    label = sq(0, 0, 10)
    just_under = Report("a", b"a", np.array([[0, 0], [1, 0], [1, 10], [0, 10]], float))   # exactly 0.1
    just_over = Report("a", b"a", np.array([[0, 0], [1.2, 0], [1.2, 10], [0, 10]], float))  # 0.12
    assert score_image(Truth(1, corners=[label]), [just_under]).found == 0
    assert score_image(Truth(1, corners=[label]), [just_over]).found == 1
    # a report far larger than the label still finds it (the fraction is of the label's area)
    assert score_image(Truth(1, corners=[label]), [Report("a", b"", sq(-100, -100, 300))]).found == 1


def test_greedy_one_report_per_label():
    labels = [sq(0, 0, 10), sq(8, 0, 10)]
    # one big report over both labels: finds only one of them
    s = score_image(Truth(2, corners=labels), [Report("x", b"", sq(0, 0, 18))])
    assert (s.found, s.fp, s.passed) == (1, 0, False)
    # two reports: the greedy pass assigns each to its best label
    r1 = Report("a", b"", sq(0, 0, 10))
    r2 = Report("b", b"", sq(9, 0, 10))
    s = score_image(Truth(2, corners=labels), [r2, r1])
    assert (s.found, s.fp, s.matched, s.passed) == (2, 0, [0, 1], True)
    # a duplicate report of the same code is a false positive; a report without position matches nothing
    apart = [sq(0, 0, 10), sq(30, 0, 10)]
    s = score_image(Truth(2, corners=apart), [r1, Report("a", b"", sq(0, 0, 10)), Report("c", b"", None)])
    assert (s.found, s.fp) == (1, 2)
    # ... but a second report overlapping a neighbouring label by > 0.1 takes that label (BoofCV's rule)
    s = score_image(Truth(2, corners=labels), [r1, Report("a", b"", sq(0, 0, 10))])
    assert (s.found, s.fp) == (2, 0)


def test_corner_rule_checks_text_when_given():
    t = Truth(1, texts=["good"], corners=[sq(0, 0, 10)])
    assert score_image(t, [Report("bad", b"", sq(0, 0, 10))]).found == 0
    assert score_image(t, [Report("bad", b"", sq(0, 0, 10))]).misread == 1
    assert score_image(t, [Report("good", b"", sq(0, 0, 10))]).found == 1


# ------------------------------------------------------------------ text rule

def test_text_rule_exact_hex_and_multiset():
    t = Truth(2, texts=["A", "A"])
    assert score_image(t, [Report("A")]).found == 1
    assert score_image(t, [Report("A"), Report("A")]).passed
    s = score_image(Truth(1, texts=["A"]), [Report("A"), Report("A"), Report("B")])
    assert (s.found, s.fp, s.misread, s.passed) == (1, 2, 1, True)
    assert score_image(Truth(1, texts=["A"]), [Report("A ")]).found == 0  # exact
    h = Truth(1, texts=["hex:00ff41"])
    assert score_image(h, [Report("\ufffd", b"\x00\xffA")]).found == 1
    assert score_image(h, [Report("hex:00ff41", b"")]).found == 0


def test_boofcv_text_normalisation_only_when_asked():
    dec = "BEGIN\r\nEND\r\n"
    assert score_image(Truth(1, texts=["BEGIN\nEND"], text_rule="boofcv"), [Report(dec)]).found == 1
    assert score_image(Truth(1, texts=["BEGIN\nEND"]), [Report(dec)]).found == 0


def test_codes_without_text_and_empty_images():
    # structured-append style: n_codes=1, no expected text -> any decoded code counts
    assert score_image(Truth(1), [Report("part")]).passed
    assert not score_image(Truth(1), []).passed
    # 2 codes, one text known: another decoded code fills the unknown one
    s = score_image(Truth(2, texts=["A"]), [Report("Z"), Report("A")])
    assert (s.found, s.passed, s.misread) == (2, True, 0)
    assert score_image(Truth(2, texts=["A"]), [Report("Z"), Report("Y")]).found == 1
    # no code in the image: every report is a false positive
    s = score_image(Truth(0), [Report("x"), Report("y")])
    assert (s.n, s.fp, s.passed) == (0, 2, False)
    assert score_image(Truth(0), []).passed


# ------------------------------------------------------------------ manifests

def write_manifest(folder, rows):
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "manifest.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["file", "n_codes", "expected_texts", "corners", "category", "notes"])
        w.writerows(rows)


def test_manifest_parsing_and_discovery(tmp_path):
    write_manifest(tmp_path / "a", [
        ["x/1.png", "2", "[]", json.dumps([sq(0, 0, 5).tolist(), sq(9, 9, 5).tolist()]), "blurred", ""],
        ["x/2.png", "1", json.dumps(["hi\r\n"]), "", "decoding",
         "synthetic; BoofCV compares after removing \\r and one trailing \\n from the decoded message"],
        ["x/3.png", "0", "[]", "", "fp", "no barcode"],
        ["x/4.png", "1", json.dumps(["m"]), "", "micro", "format=MicroQRCode"],
        ["x/5.png", "1", "not json", "", "bad", ""],
        ["x/6.png", "1", "[]", "[[[0, 0], [1, 1]]]", "bad", ""],
    ])
    write_manifest(tmp_path / "b", [["y.png", "", json.dumps(["t"]), "", "", ""]])
    (tmp_path / "c").mkdir()  # no manifest: ignored
    found = datasets.find_sets(tmp_path)
    assert [n for n, _ in found] == ["a", "b"]
    assert [n for n, _ in datasets.find_sets(tmp_path / "a")] == ["a"]  # a set folder itself

    ds = datasets.read_manifest("a", tmp_path / "a")
    assert [it.file for it in ds.items] == ["x/1.png", "x/2.png", "x/3.png", "x/4.png"]
    assert len(ds.problems) == 2 and "line 6" in ds.problems[0] and "line 7" in ds.problems[1]
    one, two, three, four = ds.items
    assert one.kind == "corners" and len(one.truth.corners) == 2 and one.truth.corners[1].shape == (4, 2)
    assert two.kind == "text" and two.truth.texts == ["hi\r\n"] and two.truth.text_rule == "boofcv"
    assert three.kind == "empty"
    assert not four.targeted and four.group == "micro [MicroQRCode]"
    b = datasets.read_manifest("b", tmp_path / "b").items[0]
    assert (b.truth.n_codes, b.category) == (1, "(none)")  # n_codes defaults to the number of texts


def test_subsample_covers_every_category():
    items = [datasets.Item("s", Path("."), f"{c}{k}", c, Truth(1)) for c in "abc" for k in range(10)]
    picked = datasets.subsample(items, 4)
    assert len(picked) == 4 and {it.category for it in picked} == {"a", "b", "c"}
    assert datasets.subsample(items, 0) == items


def test_unreadable_image_raises_oserror(tmp_path):
    p = tmp_path / "broken.png"
    p.write_bytes(b"not an image")
    with pytest.raises(OSError):
        datasets.load_grey(p)


# ------------------------------------------------------------------ end to end on a generated image

class FakeRaiser:
    name, version, has_detect = "boom", "test", False

    def decode(self, grey):
        raise RuntimeError("kaboom")


def test_end_to_end_tiny_set(tmp_path, monkeypatch):
    q = cv2.QRCodeEncoder.create().encode("hello bench")
    img = cv2.copyMakeBorder(cv2.resize(q, None, fx=6, fy=6, interpolation=cv2.INTER_NEAREST),
                             30, 30, 30, 30, cv2.BORDER_CONSTANT, value=255)
    d = tmp_path / "tiny"
    (d / "img").mkdir(parents=True)
    cv2.imwrite(str(d / "img" / "code.png"), img)
    cv2.imwrite(str(d / "img" / "blank.png"), np.full((50, 50), 255, np.uint8))
    (d / "img" / "broken.png").write_bytes(b"xx")
    s = q.shape[0] * 6
    corners = [[[30, 30], [30 + s, 30], [30 + s, 30 + s], [30, 30 + s]]]
    write_manifest(d, [
        ["img/code.png", "1", json.dumps(["hello bench"]), "", "text", ""],
        ["img/code.png", "1", "[]", json.dumps(corners), "corners", ""],
        ["img/blank.png", "0", "[]", "", "empty", ""],
        ["img/broken.png", "1", "[]", "", "text", ""],
    ])
    real_make = quality.peers.make
    monkeypatch.setattr(quality.peers, "make",
                        lambda name, *a, **k: FakeRaiser() if name == "boom" else real_make(name, *a, **k))
    out = tmp_path / "out"
    rc = quality.main([str(tmp_path), "--readers", "opencv,boom,nosuch", "--rotations", "0,90",
                       "--out", str(out), "--quiet", "--timeout", "0"])
    assert rc == 0
    md = (out / "quality.md").read_text()
    assert "nosuch" in md and "unavailable" in md
    rows = list(csv.DictReader(open(out / "per_image.csv")))
    ocv = {(r["category"], r["rotation"]): r for r in rows if r["reader"] == "opencv"}
    assert ocv[("text", "0")]["passed"] == "1" and ocv[("text", "90")]["passed"] == "1"
    assert ocv[("corners", "0")]["found"] == "1" and ("corners", "90") not in ocv  # corner images: 0° only
    assert ocv[("empty", "0")]["fp"] == "0"
    boom = [r for r in rows if r["reader"] == "boom"]
    assert boom and all(r["error"].startswith("RuntimeError") and r["found"] == "0" for r in boom)
    assert "broken.png" in (out / "errors.log").read_text()
    assert (out / "quality.png").stat().st_size > 0
