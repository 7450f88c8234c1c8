"""Guards the reading rate on real photos from falling back: a fixed sample of the BoofCV dev set (the
images qrreader reads in well under 150 ms, every fourth), scored with the harness's BoofCV rule.

The photos are not in the repository (../shared/data, or $QRREADER_SHARED_DATA); without them the test
is skipped. FOUND_AT_LEAST is what this sample reads (57 since 9fca989; 54 when the test was written),
minus two for slack."""
import json
import os
from pathlib import Path

import numpy as np
import pytest

from bench.scoring import Report, Truth, score_image

ROOT = Path(__file__).resolve().parents[2]

DATA = Path(os.environ.get("QRREADER_SHARED_DATA", ROOT.parent / "shared" / "data")) / "boofcv_qr_v3_dev"
FILES = (Path(__file__).parent / "quality_sample.txt").read_text().split()
CODES, FOUND_AT_LEAST = 64, 57 - 2


@pytest.mark.skipif(not (DATA / "manifest.csv").exists(), reason=f"{DATA} not found")
def test_boofcv_sample_rate_does_not_fall(numpy_reader):
    import csv

    from qrreader.cli import load_image
    rows = {r["file"]: r for r in csv.DictReader(open(DATA / "manifest.csv"))}
    total = found = fp = 0
    for f in FILES:
        labels = [np.array(c, float) for c in json.loads(rows[f]["corners"])]
        codes = numpy_reader.decode(load_image(DATA / f))
        s = score_image(Truth(len(labels), [], labels), [Report(c.text, c.data, c.corners) for c in codes])
        total += s.n
        found += s.found
        fp += s.fp
    assert total == CODES
    assert found >= FOUND_AT_LEAST, f"{found}/{total} codes read on the sample (was {FOUND_AT_LEAST + 2})"
    assert fp == 0


# Photos read only since the reader's pass plan changed (a ZBar budget per pass, the fitted window from
# the hit-weighted module of the left-over finders, the scaled-down pass whenever a large frame has no
# code yet), since the grid rendering draws the function patterns and is registered on them, since the
# timing patterns are counted, and since a lost finder is put back from the other two: 22 codes.
RECENT = {"detection/brightness/image007.jpg": 3, "detection/brightness/image009.jpg": 3,
          "detection/close/image005.jpg": 1, "detection/monitor/image007.jpg": 1,
          "detection/glare/image013.jpg": 1, "detection/shadows/image013.jpg": 1,
          "detection/high_version/image004.jpg": 1, "detection/brightness/image027.jpg": 3,
          "detection/bright_spots/image023.jpg": 3, "detection/pathological/image017.png": 1,
          "detection/nominal/image001.jpg": 2, "detection/nominal/image003.jpg": 2,
          "detection/blurred/image025.jpg": 2}


@pytest.mark.skipif(not (DATA / "manifest.csv").exists(), reason=f"{DATA} not found")
def test_photos_read_since_the_detector_changes(numpy_reader):
    import csv

    from qrreader.cli import load_image
    rows = {r["file"]: r for r in csv.DictReader(open(DATA / "manifest.csv"))}
    got = {}
    for f in RECENT:
        labels = [np.array(c, float) for c in json.loads(rows[f]["corners"])]
        codes = numpy_reader.decode(load_image(DATA / f))
        s = score_image(Truth(len(labels), [], labels), [Report(c.text, c.data, c.corners) for c in codes])
        got[f] = s.found
        assert s.fp == 0, f
    assert sum(got.values()) >= sum(RECENT.values()) - 1, got


# fast at 640x480 since its pass at the window that finder-like left-overs want (passes.plan_passes,
# fitted_window; docs/tuning.md): 0 codes each before, 15 in all.
FAST_VGA = {"detection/brightness/image007.jpg": 3, "detection/brightness/image023.jpg": 3,
            "detection/close/image021.jpg": 1, "detection/close/image037.jpg": 1,
            "detection/nominal/image033.jpg": 1, "detection/nominal/image037.jpg": 1,
            "detection/bright_spots/image025.jpg": 3, "detection/damaged/image033.jpg": 1,
            "detection/close/image039.jpg": 1}


@pytest.mark.skipif(not (DATA / "manifest.csv").exists(), reason=f"{DATA} not found")
def test_fast_reads_at_vga_the_codes_of_its_fitted_window_pass():
    import csv

    from bench.datasets import fit
    from qrreader import Reader
    from qrreader.cli import load_image
    rows = {r["file"]: r for r in csv.DictReader(open(DATA / "manifest.csv"))}
    reader = Reader(effort="fast", backend="numpy")
    got = {}
    for f in FAST_VGA:
        image, sx, sy = fit(load_image(DATA / f), (640, 480))
        labels = [np.array(c, float) * (sx, sy) for c in json.loads(rows[f]["corners"])]
        codes = reader.decode(image)
        s = score_image(Truth(len(labels), [], labels), [Report(c.text, c.data, c.corners) for c in codes])
        got[f] = s.found
        assert s.fp == 0, f
    assert sum(got.values()) >= sum(FAST_VGA.values()) - 1, got
