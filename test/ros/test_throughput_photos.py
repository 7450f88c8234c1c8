"""bench/throughput.py --photos: real photos become camera-sized sensor_msgs/Image frames (fitted as bench/front.py
fits them, never up), with the labelled codes counted and no texts to check (a tmp folder; < 1 s)."""
import csv
import json

import cv2
import numpy as np

from bench import throughput


def test_photo_templates_fit_and_count(tmp_path):
    cv2.imwrite(str(tmp_path / "big.png"), np.full((3000, 4000), 200, np.uint8))
    cv2.imwrite(str(tmp_path / "small.png"), np.full((300, 400), 100, np.uint8))
    (tmp_path / "broken.png").write_bytes(b"no image")
    quad = [[0, 0], [10, 0], [10, 10], [0, 10]]
    with open(tmp_path / "manifest.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["file", "n_codes", "expected_texts", "corners", "category", "notes"])
        w.writerow(["big.png", "2", "[]", json.dumps([quad, quad]), "a", ""])
        w.writerow(["small.png", "1", "[]", json.dumps([quad]), "b", ""])
        w.writerow(["broken.png", "1", "[]", json.dumps([quad]), "b", ""])
        w.writerow(["big.png", "9", "[]", json.dumps([quad] * 9), "many", ""])     # left out, as in front.py
    tpl, labelled = throughput.photo_templates(tmp_path, (1920, 1080), "bgr8")
    assert [(m.width, m.height, m.encoding, m.step) for m, _ in tpl] == [(1440, 1080, "bgr8", 4320),
                                                                        (400, 300, "bgr8", 1200)]
    assert all(want is None for _, want in tpl) and labelled == 3
    assert bytes(tpl[1][0].data[:3]) == b"\x64\x64\x64"
    mono, _ = throughput.photo_templates(tmp_path, (640, 480), "mono8", limit=1)
    assert [(m.width, m.height, len(m.data)) for m, _ in mono] == [(640, 480, 640 * 480)]
