#!/usr/bin/env python3
"""Rebuild test/bags/demo.bag and demo.expected.json (both committed; run this only to change them).

Frames, at 5 Hz on /camera/image_raw, frame_id "camera":
  zxing photos (Apache-2.0, see README.md): qrcode-1 640x480 as mono8, qrcode-3 240x240 as bgr8
  robot-like 640x480 frames: segno codes warped in perspective onto a cluttered, unevenly lit
  background (seeded, so the same bytes every run), one of them with two codes; one mono8 with none.

    .venv/bin/python test/bags/make_demo_bag.py [--zxing ../shared/data/zxing_java_qrcode] [--check]

--check decodes every frame with both backends first and refuses to write when any frame's texts differ
from the expected ones.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np
import segno

from qrreader.ros.bag import write_bag

HERE = Path(__file__).resolve().parent
RATE = 5.0
START = 1.0
TOPIC = "/camera/image_raw"
FRAME_ID = "camera"

PHOTOS = [  # (file in the zxing set, mono8?)
    ("qrcode-1/1.png", True),
    ("qrcode-1/13.png", True),
    ("qrcode-1/17.png", True),
    ("qrcode-3/01.png", False),
    ("qrcode-3/18.png", False),
    ("qrcode-3/10.png", False),
]


def background(rng: np.random.Generator, w: int = 640, h: int = 480) -> np.ndarray:
    """A cluttered scene: random boxes, lines, circles and noise under a lighting gradient."""
    img = np.empty((h, w, 3), np.uint8)
    img[:] = rng.integers(90, 170, 3)
    for _ in range(25):
        x, y = rng.integers(0, w), rng.integers(0, h)
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        kind = rng.integers(3)
        if kind == 0:
            cv2.rectangle(img, (x, y), (x + int(rng.integers(20, 160)), y + int(rng.integers(20, 120))), colour, -1)
        elif kind == 1:
            cv2.line(img, (x, y), (int(rng.integers(0, w)), int(rng.integers(0, h))), colour, int(rng.integers(1, 6)))
        else:
            cv2.circle(img, (x, y), int(rng.integers(8, 60)), colour, -1)
    yy, xx = np.mgrid[0:h, 0:w]
    light = 0.65 + 0.45 * (xx / w) * (1 - 0.5 * yy / h)  # brighter to the right, darker at the bottom
    img = np.clip(img * light[..., None] + rng.normal(0, 4, img.shape), 0, 255)
    return img.astype(np.uint8)


def paste_code(img: np.ndarray, text: str, quad, rng: np.random.Generator) -> None:
    """Warp a segno code (with its 4-module quiet zone, printed on white) onto quad (TL, TR, BR, BL)."""
    qr = segno.make(text, error="m", micro=False)
    m = np.array([list(row) for row in qr.matrix], np.uint8)
    border, scale = 4, 12
    m = np.pad(m, border)
    label = np.kron(1 - m, np.ones((scale, scale), np.uint8)) * 235 + 10  # dark ink, slightly grey paper
    label = cv2.cvtColor(label, cv2.COLOR_GRAY2BGR)
    s = label.shape[0]
    # quad = outer corners of the symbol; the label includes the quiet zone around it
    q = np.float32(quad)
    src_sym = np.float32([[border * scale, border * scale], [s - border * scale, border * scale],
                          [s - border * scale, s - border * scale], [border * scale, s - border * scale]])
    H = cv2.getPerspectiveTransform(src_sym, q)
    h, w = img.shape[:2]
    warped = cv2.warpPerspective(label, H, (w, h), flags=cv2.INTER_AREA)
    mask = cv2.warpPerspective(np.full((s, s), 255, np.uint8), H, (w, h), flags=cv2.INTER_AREA)
    a = (mask.astype(np.float32) / 255.0)[..., None]
    shade = rng.uniform(0.8, 1.0)
    img[:] = np.clip(img * (1 - a) + warped * shade * a, 0, 255).astype(np.uint8)


def robot_frames():
    """(name, frame, texts) of the generated frames."""
    rng = np.random.default_rng(20240601)
    out = []
    img = background(rng)
    paste_code(img, "DOCK-07", [(250, 140), (400, 150), (392, 300), (243, 288)], rng)
    out.append(("generated: one code, mild perspective", img, ["DOCK-07"]))
    img = background(rng)
    paste_code(img, "https://example.org/robot/shelf/A3", [(330, 90), (520, 150), (470, 360), (280, 290)], rng)
    out.append(("generated: rotated ~20 deg, strong perspective", img, ["https://example.org/robot/shelf/A3"]))
    img = background(rng)
    paste_code(img, "PALLET 4711", [(60, 120), (220, 110), (230, 270), (66, 282)], rng)
    paste_code(img, "PALLET 4712", [(380, 200), (540, 215), (530, 370), (372, 352)], rng)
    out.append(("generated: two codes", img, ["PALLET 4711", "PALLET 4712"]))
    img = cv2.cvtColor(background(rng), cv2.COLOR_BGR2GRAY)  # mono8: keeps the bag under 5 MB
    out.append(("generated: no code", img, []))
    return [(n, cv2.GaussianBlur(f, (3, 3), 0.8), t) for n, f, t in out]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--zxing", type=Path, default=HERE.parents[2] / "shared" / "data" / "zxing_java_qrcode")
    ap.add_argument("--check", action="store_true", help="decode every frame with both backends first")
    args = ap.parse_args()
    photos = []
    for name, mono in PHOTOS:
        img = cv2.imread(str(args.zxing / name), cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION)
        if img is None:
            raise SystemExit(f"cannot read {args.zxing / name}")
        if mono:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        text = (args.zxing / name).with_suffix(".txt").read_bytes().decode("utf-8")  # keep CRLF
        photos.append((f"zxing {name}", img, [text]))
    gen = robot_frames()
    # photos and generated frames mixed, as a moving robot would see them
    p, g = photos, gen
    frames = [p[0], p[1], g[0], p[3], g[1], p[2], g[3], p[4], g[2], p[5]]
    if args.check:
        import qrreader
        for backend in ("numpy", "opencl"):
            reader = qrreader.Reader(backend=backend)
            for name, img, texts in frames:
                got = sorted(c.text for c in reader.decode(img))
                if got != sorted(texts):
                    raise SystemExit(f"{backend}: {name}: read {got}, expected {sorted(texts)}")
        print("check: every frame reads as expected with both backends")
    stamps = write_bag(HERE / "demo.bag", (f for _, f, _ in frames), topic=TOPIC, rate=RATE, start=START,
                       frame_id=FRAME_ID)
    expected = {
        "bag": "demo.bag", "topic": TOPIC, "frame_id": FRAME_ID, "rate_hz": RATE,
        "frames": [{"index": i, "stamp": {"secs": s, "nsecs": ns}, "source": name,
                    "encoding": "mono8" if img.ndim == 2 else "bgr8", "size": [img.shape[1], img.shape[0]],
                    "texts": texts}
                   for i, ((name, img, texts), (s, ns)) in enumerate(zip(frames, stamps))],
    }
    (HERE / "demo.expected.json").write_text(json.dumps(expected, indent=1, ensure_ascii=False) + "\n",
                                             encoding="utf-8")
    print(f"wrote {HERE / 'demo.bag'} ({(HERE / 'demo.bag').stat().st_size / 1e6:.1f} MB, {len(frames)} frames) "
          f"and demo.expected.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
