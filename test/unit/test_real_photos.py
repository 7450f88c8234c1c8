"""Real photos (Apache-2.0 zxing images in test/data): every rotation, both backends identical, no false codes."""
import json

import cv2
import numpy as np
import pytest

from qrreader.cli import load_image

from conftest import DATA

CASES = json.loads((DATA / "zxing" / "expected.json").read_text())
ROTATIONS = {0: None, 90: cv2.ROTATE_90_CLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_COUNTERCLOCKWISE}


@pytest.mark.parametrize("case", CASES, ids=[c["file"] for c in CASES])
def test_reads_every_expected_text_at_every_rotation(numpy_reader, case):
    img0 = load_image(DATA / "zxing" / case["file"])
    for angle, code in ROTATIONS.items():
        img = img0 if code is None else cv2.rotate(img0, code)
        got = [c.text for c in numpy_reader.decode(img)]
        for text in case["expected_texts"]:
            assert text in got, f"{case['file']} at {angle} deg: missing {text!r}, got {got!r}"
        assert len(got) == len(case["expected_texts"]), f"extra codes at {angle} deg: {got!r}"


def test_multi_code_sheet_reads_all_four(numpy_reader):
    case = next(c for c in CASES if c["file"] == "multi-qrcode-1_1.png")
    got = sorted(c.text for c in numpy_reader.decode(load_image(DATA / "zxing" / case["file"])))
    assert got == sorted(case["expected_texts"]) and len(got) == 4


def test_inverted_photo(numpy_reader):
    case = CASES[0]
    img = 255 - load_image(DATA / "zxing" / case["file"])
    codes = numpy_reader.decode(img)
    assert [c.text for c in codes] == case["expected_texts"] and codes[0].inverted


def test_mirrored_photo(numpy_reader):
    case = CASES[0]
    img = np.ascontiguousarray(load_image(DATA / "zxing" / case["file"])[:, ::-1])
    codes = numpy_reader.decode(img)
    assert [c.text for c in codes] == case["expected_texts"] and codes[0].mirrored


@pytest.mark.parametrize("path", sorted((DATA / "falsepositives").iterdir()), ids=lambda p: p.name)
def test_false_positive_images_give_no_code(numpy_reader, path):
    assert numpy_reader.decode(load_image(path)) == []


def test_backends_give_identical_results_on_every_test_photo(numpy_reader, opencl_reader):
    for case in CASES:
        img = load_image(DATA / "zxing" / case["file"])
        a = [(c.text, c.data, c.corners.tolist(), c.inverted) for c in numpy_reader.decode(img)]
        b = [(c.text, c.data, c.corners.tolist(), c.inverted) for c in opencl_reader.decode(img)]
        assert a == b, case["file"]


@pytest.mark.parametrize("angle", list(ROTATIONS))
def test_grid_at_the_other_fourth_corner(numpy_reader, angle):
    # zxing-cpp's qrcode-2/#1086.png: its first fourth corner falls outside the frame (the code is cut at the
    # bottom); the other ones read only as a re-rendered grid (guesses.guesses). At 90 and 180 degrees only the
    # parallelogram's, 7 px (0.6 module) from the border search's: a version 1 grid's registration does not move
    # its fourth corner, so its guesses are kept half a module apart, each with its grid (corners.locate)
    img = load_image(DATA / "zxing" / "cpp_qrcode-2_1086.png")
    if ROTATIONS[angle] is not None:
        img = cv2.rotate(img, ROTATIONS[angle])
    assert [c.text for c in numpy_reader.decode(img)] == ["H15-03-34"]
