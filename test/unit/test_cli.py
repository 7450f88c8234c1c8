"""The `qrreader` command as a user runs it (the console script in the venv)."""
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import DATA, render

EXE = Path(sys.executable).parent / "qrreader"


def run(*args):
    cmd = [str(EXE)] if EXE.exists() else [sys.executable, "-m", "qrreader.cli"]
    return subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    cv2.imwrite(str(d / "a.png"), render("first file", scale=4))
    (d / "sub").mkdir()
    cv2.imwrite(str(d / "sub" / "b.jpg"), render("second file", scale=4))
    cv2.imwrite(str(d / "sub" / "empty.png"), np.full((100, 100), 255, np.uint8))
    (d / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    # a short video: 5 frames, the code in frames 2 and 3
    code = cv2.cvtColor(cv2.resize(render("video frame", scale=4), (160, 160)), cv2.COLOR_GRAY2BGR)
    vw = cv2.VideoWriter(str(d / "clip.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 5, (320, 240))
    for i in range(5):
        f = np.full((240, 320, 3), 255, np.uint8)
        if i in (2, 3):
            f[40:200, 80:240] = code
        vw.write(f)
    vw.release()
    return d


def test_json_lines_for_files_and_folders(files):
    p = run("--json", "--backend", "numpy", files / "a.png", files / "sub")
    assert p.returncode == 0, p.stderr
    recs = [json.loads(line) for line in p.stdout.splitlines()]
    by = {Path(r["file"]).name: r for r in recs}
    assert set(by) == {"a.png", "b.jpg", "empty.png"}
    assert [c["text"] for c in by["a.png"]["codes"]] == ["first file"]
    assert [c["text"] for c in by["b.jpg"]["codes"]] == ["second file"]
    assert by["empty.png"]["codes"] == []
    c = by["a.png"]["codes"][0]
    assert len(c["corners"]) == 4 and all(len(p) == 2 for p in c["corners"])
    assert isinstance(by["a.png"]["ms"], float)


def test_unreadable_file_is_reported_and_the_rest_goes_on(files):
    p = run("--backend", "numpy", files / "broken.png", files / "missing.png", files / "a.png")
    assert p.returncode == 1
    assert "broken.png" in p.stderr and "missing.png" in p.stderr
    assert "first file" in p.stdout


def test_video_frames_are_numbered(files):
    p = run("--json", "--backend", "numpy", files / "clip.avi")
    assert p.returncode == 0, p.stderr
    recs = [json.loads(line) for line in p.stdout.splitlines()]
    assert [r["frame"] for r in recs] == [0, 1, 2, 3, 4]
    assert [bool(r["codes"]) for r in recs] == [False, False, True, True, False]


def test_track_reads_a_video_as_without_it(files):
    """--track: the same frames read the same codes (frame 3 by its tracked crop, not visible in the output)."""
    plain = run("--json", "--backend", "numpy", files / "clip.avi")
    tracked = run("--json", "--track", "--backend", "numpy", files / "clip.avi", files / "clip.avi")
    assert plain.returncode == tracked.returncode == 0, tracked.stderr
    texts = [[c["text"] for c in json.loads(line)["codes"]] for line in plain.stdout.splitlines()]
    assert [[c["text"] for c in json.loads(line)["codes"]] for line in tracked.stdout.splitlines()] == texts * 2


def test_human_readable_output_and_opencl_backend():
    p = run("--backend", "opencl", DATA / "zxing" / "multi-qrcode-1_1.png")
    assert p.returncode == 0, p.stderr
    assert len(p.stdout.strip().splitlines()) == 4
    assert "SIGMON" in p.stdout


def test_jobs_2_prints_what_jobs_1_prints_in_the_same_order(files):
    """Worker processes (each its own Reader) for a folder: the same lines, errors per file, exit code 1."""
    one = run("--jobs", "1", "--backend", "numpy", files)
    two = run("--jobs", "2", "--backend", "numpy", files)
    assert one.returncode == two.returncode == 1          # broken.png
    assert one.stdout and two.stdout == one.stdout
    assert two.stderr == one.stderr and "broken.png" in two.stderr
    j1 = [json.loads(line) for line in run("--jobs", "1", "--json", "--backend", "numpy", files).stdout.splitlines()]
    j2 = [json.loads(line) for line in run("--jobs", "2", "--json", "--backend", "numpy", files).stdout.splitlines()]
    for r in j1 + j2:
        assert r.pop("ms") >= 0
    assert j2 == j1 and [r.get("frame") for r in j2 if r["file"].endswith("clip.avi")] == [0, 1, 2, 3, 4]


def test_jobs_bad_values_are_refused(files):
    assert run("--jobs", "0", files).returncode == 2
    p = run("--jobs", "2", "--backend", "opencl", "--device", "no-such-device", files)
    assert p.returncode == 2 and "no-such-device" in p.stderr and p.stdout == ""
