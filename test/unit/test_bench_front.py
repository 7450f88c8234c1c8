"""bench/front.py and the helpers it shares (reader specs in bench/peers.py, fitting in bench/datasets.py), on a
generated set in tmp_path (no shared data needed; a few seconds)."""
import csv
import json

import cv2
import numpy as np
import pytest

from bench import datasets, front, peers
from bench.scoring import Truth


def test_reader_specs_split_and_parse():
    assert peers.split_specs("zbar, qrreader:effort=fast,deadline_ms=200,zxingcpp,qrreader:backend=numpy") == [
        "zbar", "qrreader:effort=fast,deadline_ms=200", "zxingcpp", "qrreader:backend=numpy"]
    assert peers.parse_spec("qrreader:effort=fast,deadline_ms=200,x=null") == (
        "qrreader", {"effort": "fast", "deadline_ms": 200, "x": None})
    assert peers.parse_spec("zxingcpp:try_invert=false") == ("zxingcpp", {"try_invert": False})
    for bad in ("zbar:x=1", "zxingcpp:try_harder=false", "zxingcpp:try_rotate=1", "qrreader:novalue", "nosuch"):
        with pytest.raises(peers.Unavailable):
            peers.make_spec(bad)
    a = peers.make_spec("zxingcpp-fast")
    assert a.name == "zxingcpp-fast" and "try_invert=False" in a.version


def test_fit_never_scales_up_and_scales_labels_alike():
    img = np.zeros((3000, 4000), np.uint8)
    assert datasets.fit(img, None)[0] is img
    out, sx, sy = datasets.fit(img, (1920, 1080))
    assert out.shape == (1080, 1440) and sx == sy == pytest.approx(0.36)
    assert datasets.fit(img.T, (1920, 1080))[0].shape == (1440, 1080)   # portrait: rotated camera
    small = np.zeros((480, 480), np.uint8)
    assert datasets.fit(small, (1920, 1080)) == (small, 1.0, 1.0)
    t = datasets.scale_truth(Truth(1, ["a"], [np.array([[100, 200], [300, 200], [300, 400], [100, 400]])]), .5, .25)
    assert t.corners[0].tolist() == [[50, 50], [150, 50], [150, 100], [50, 100]] and t.texts == ["a"]
    with pytest.raises(ValueError):
        datasets.parse_size("1920by1080")


def test_front_end_to_end(tmp_path):
    q = cv2.QRCodeEncoder.create().encode("front bench")
    code = cv2.resize(q, None, fx=12, fy=12, interpolation=cv2.INTER_NEAREST)
    img = np.full((900, 1200), 255, np.uint8)
    y, x = 900 - 60 - code.shape[0], 1200 - 60 - code.shape[1]   # far from the origin: an unscaled label misses
    img[y:y + code.shape[0], x:x + code.shape[1]] = code
    d = tmp_path / "tiny"
    d.mkdir()
    cv2.imwrite(str(d / "code.png"), img)
    cv2.imwrite(str(d / "blank.png"), np.full((60, 80), 255, np.uint8))
    s = code.shape[0]
    with open(d / "manifest.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["file", "n_codes", "expected_texts", "corners", "category", "notes"])
        w.writerow(["code.png", "1", "[]", json.dumps([[[x, y], [x + s, y], [x + s, y + s], [x, y + s]]]), "c", ""])
        w.writerow(["blank.png", "0", "[]", "", "empty", ""])
    out = tmp_path / "out"
    rc = front.main([str(tmp_path), "--sets", "tiny", "--readers", "qrreader:backend=numpy,zxingcpp-fast,nosuch",
                     "--sizes", "native,320x240", "--out", str(out), "--csv", str(tmp_path / "rows.csv"), "--quiet"])
    assert rc == 0
    rows = {(r["file"], r["size"], r["variant"], r["reader"]): r for r in csv.DictReader(open(tmp_path / "rows.csv"))}
    for reader in ("qrreader:backend=numpy", "zxingcpp-fast"):
        assert rows[("code.png", "native", "", reader)]["found"] == "1"
        small = rows[("code.png", "320x240", "", reader)]
        assert small["pixels"] == "320x240" and small["found"] == "1"      # read, and scored on scaled labels
        assert rows[("blank.png", "320x240", "inverted", reader)]["fp"] == "0"
        assert float(small["ms"]) > 0
    md = (out / "front.md").read_text()
    assert "## tiny (labelled), 320x240 (1 images, 1 codes)" in md and "**unavailable**" in md
    assert "## tiny (empty) inverted, native (1 images)" in md
    assert "## tiny (empty), 320x240: no image needed scaling" in md   # 80x60: the same bytes as native
    assert (out / "front.png").stat().st_size > 0
    assert front.main([str(tmp_path), "--sizes", "big", "--out", str(out)]) == 2
