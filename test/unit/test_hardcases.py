"""bench/hardcases.py: deterministic frames whose corner labels sit on the drawn symbol, in a set the harness reads."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from bench import hardcases, surfaces

ROOT = Path(__file__).resolve().parents[2]


def test_same_seed_same_frame_other_seed_other_frame():
    a = hardcases.make_frame("tilt", "deg=45", 3, seed=7)
    b = hardcases.make_frame("tilt", "deg=45", 3, seed=7)
    c = hardcases.make_frame("tilt", "deg=45", 3, seed=8)
    assert np.array_equal(a.grey, b.grey)
    assert [x.text for x in a.codes] == [x.text for x in b.codes]
    assert all(np.array_equal(x.corners, y.corners) for x, y in zip(a.codes, b.codes))
    assert not np.array_equal(a.grey, c.grey)


def _module_to_frame(corners, n):
    src = np.array([[0, 0], [n, 0], [n, n], [0, n]], np.float32)
    return cv2.getPerspectiveTransform(src, np.asarray(corners, np.float32))


def _sample(grey, h, uv):
    p = cv2.perspectiveTransform(np.asarray(uv, np.float64).reshape(-1, 1, 2), h).reshape(-1, 2)
    return np.array([grey[int(round(y)), int(round(x))] for x, y in p], float)


@pytest.mark.parametrize("factor,label", [("nominal", ""), ("tilt", "deg=55"), ("module", "px=4.0")])
def test_label_homography_puts_finder_cores_on_dark_and_their_rings_on_light(factor, label):
    # the label is the symbol's outer corners: module (3.5, 3.5) is a finder's core, (1.5, 3.5) its light ring
    # and (-2, 3.5) the quiet zone; a label off by one module or a corner order swapped fails this
    for i in range(3):
        fr = hardcases.make_frame(factor, label, i)
        for code, drawn in zip(fr.codes, fr.params["codes"]):
            n = drawn["modules"]
            h = _module_to_frame(code.corners, n)
            cores = _sample(fr.grey, h, [(3.5, 3.5), (n - 3.5, 3.5), (3.5, n - 3.5)])
            rings = _sample(fr.grey, h, [(1.5, 3.5), (n - 1.5, 3.5), (3.5, n - 1.5), (3.5, 1.5)])
            quiet = _sample(fr.grey, h, [(-2, 3.5), (n + 2, 3.5), (3.5, n + 2)])
            assert cores.max() < rings.min(), (factor, i, cores, rings)
            assert cores.max() < quiet.min(), (factor, i, cores, quiet)


@pytest.mark.parametrize("arc", [0, 60])
def test_surface_rays_return_the_module_coordinates_they_were_cast_from(arc):
    rng = np.random.default_rng(1)
    e1, e2 = surfaces.basis(rng, 35)
    s = surfaces.Surface(np.array([20.0, -10.0, 576.0]), e1, e2, 33, 3.0, arc)
    u, v = np.meshgrid(np.linspace(-3, 36, 9), np.linspace(-3, 36, 9))
    p = s.point(u, v)
    xs, ys = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
    u2, v2 = s.uv(xs, ys)
    assert np.allclose(u2, u, atol=1e-6) and np.allclose(v2, v, atol=1e-6)


def test_inverted_bin_draws_light_finders_on_a_dark_card():
    fr = hardcases.make_frame("inverted", "px=4.0", 0)
    code, n = fr.codes[0], fr.params["codes"][0]["modules"]
    h = _module_to_frame(code.corners, n)
    assert _sample(fr.grey, h, [(3.5, 3.5)])[0] > _sample(fr.grey, h, [(-2, 3.5), (1.5, 3.5)]).max()


def test_set_is_scored_by_the_quality_harness_as_it_is(tmp_path):
    out = hardcases.write_set(tmp_path / "hc", per_bin=2, factors=["nominal", "jpeg"], log=lambda m: None)
    rows = list(csv.DictReader(open(out / "manifest.csv", newline="", encoding="utf-8")))
    assert len(rows) == 2 + 2 * len(hardcases.BINS["jpeg"])
    assert {r["category"] for r in rows} == {"nominal", "jpeg"}
    assert all(r["file"].endswith(".jpg") == (r["category"] == "jpeg") for r in rows)
    assert rows[-1]["notes"] == "factor=jpeg quality=10"
    assert all(len(json.loads(r["corners"])) == int(r["n_codes"]) == len(json.loads(r["expected_texts"]))
               for r in rows)
    score = tmp_path / "score"
    p = subprocess.run([sys.executable, "-m", "bench.quality", str(out), "--readers", "zbar", "--rotations", "0",
                        "--no-detect", "--quiet", "--out", str(score)], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "manifest" not in (score / "errors.log").read_text()   # no row skipped
    per = list(csv.DictReader(open(score / "per_image.csv", newline="", encoding="utf-8")))
    assert len(per) == len(rows) and {r["kind"] for r in per} == {"corners"}
    nominal = [r for r in per if r["category"] == "nominal"]
    assert sum(int(r["found"]) for r in nominal) == sum(int(r["n"]) for r in nominal)  # easy codes: ZBar reads all


def test_unknown_factor_and_bad_size_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown factor"):
        hardcases.write_set(tmp_path, per_bin=1, factors=["nope"])
    with pytest.raises(SystemExit):
        hardcases.main(["--out", str(tmp_path), "--size", "640by480"])
    assert not (tmp_path / "manifest.csv").exists()
    assert hardcases.parse_size("1280x720") == (1280, 720)


def test_report_flags_the_bins_where_the_target_reads_fewer_than_the_reference(tmp_path):
    from bench import hardcases_report as rep
    manifest = [{"file": "a.png", "notes": "factor=nominal"}, {"file": "b.png", "notes": "factor=blur sigma=1.4"}]
    per = tmp_path / "per_image.csv"
    with open(per, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["file", "reader", "n", "found", "located"])
        w.writerows([["a.png", "q", 2, 2, 2], ["a.png", "z", 2, 2, ""], ["b.png", "q", 2, 0, 1],
                     ["b.png", "z", 2, 1, ""]])
    res, readers = rep.rates(manifest, per)
    assert readers == ["q", "z"] and res["factor=blur sigma=1.4"]["z"] == [1, 2]
    assert res["factor=blur sigma=1.4"]["q located"] == [1, 2] and "z located" not in res["factor=nominal"]
    meta = dict(machine="m", commit="c", args="", frames=2, codes=4, size="640x480", seed=0, per_bin=1, gen_s=0,
                score_s=0, versions=[])
    md = rep.render(res, readers, "q", "z", meta, np.zeros((0, 2)), 0)
    assert "| blur | sigma=1.4 | 2 | 0 (0%) ▼ | 1 (50%) | 1 (50%) |" in md
    assert "| nominal | - | 2 | 2 (100%) | 2 (100%) | 2 (100%) |" in md
    assert "- blur sigma=1.4: 0/2 vs 1/2 (-50 points)" in md
