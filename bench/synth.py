"""Synthetic robot-camera frames for the speed benchmark (bench/speed.py).

make_frame(width, height, n_codes, seed) -> Frame(grey, texts, corners): a cluttered scene (rectangles,
lines, circles, text, a checkerboard patch, a textured floor), 0..n QR codes from segno placed with a random
perspective warp and rotation, then a lighting gradient, Gaussian blur and sensor noise. Deterministic for
a given (size, n_codes, seed). With require_zxing=True (default) a frame is regenerated with the next seed
until zxing-cpp reads every code in it, so that every code is known to be readable by at least one peer.

    .venv/bin/python -m bench.synth --size 1920x1080 --codes 5 --out /tmp/frame.png
"""
from __future__ import annotations

import argparse
import io
from dataclasses import dataclass, field

import cv2
import numpy as np
import segno


@dataclass
class Frame:
    grey: np.ndarray
    texts: list = field(default_factory=list)
    corners: list = field(default_factory=list)   # per code: (4, 2) TL, TR, BR, BL outer corners
    seed: int = 0


def _code_image(text: str, scale: int, error: str) -> tuple[np.ndarray, int]:
    q = segno.make_qr(text, error=error)
    buf = io.BytesIO()
    q.save(buf, kind="png", scale=scale, border=4)
    img = cv2.imdecode(np.frombuffer(buf.getvalue(), np.uint8), cv2.IMREAD_GRAYSCALE)
    return img, q.symbol_size(border=0)[0]


def _clutter(rng, h: int, w: int) -> np.ndarray:
    img = np.empty((h, w), np.float32)
    # floor / wall: low-frequency texture
    small = rng.normal(140, 35, (max(h // 64, 2), max(w // 64, 2))).astype(np.float32)
    img[:] = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    img = np.clip(img, 40, 230).astype(np.uint8)
    s = w / 1920.0
    for _ in range(int(60 * s * s) + 20):                     # boxes, shelves, labels
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        bw, bh = int(rng.integers(10, 250) * s) + 2, int(rng.integers(10, 250) * s) + 2
        cv2.rectangle(img, (x, y), (x + bw, y + bh), int(rng.integers(0, 256)),
                      -1 if rng.random() < 0.6 else max(1, int(rng.integers(1, 6) * s)))
    for _ in range(int(40 * s * s) + 10):                     # cables, edges
        p0 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        p1 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        cv2.line(img, p0, p1, int(rng.integers(0, 256)), max(1, int(rng.integers(1, 8) * s)))
    for _ in range(int(20 * s * s) + 5):
        c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        cv2.circle(img, c, int(rng.integers(5, 80) * s) + 1, int(rng.integers(0, 256)),
                   -1 if rng.random() < 0.5 else 2)
    for _ in range(int(25 * s * s) + 5):                      # printed text (finder-like run patterns)
        org = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        txt = "".join(chr(int(c)) for c in rng.integers(48, 91, int(rng.integers(4, 14))))
        cv2.putText(img, txt, org, cv2.FONT_HERSHEY_SIMPLEX, float(rng.uniform(0.5, 2.5) * s),
                    int(rng.integers(0, 80)), max(1, int(rng.integers(1, 4) * s)))
    # a checkerboard (calibration target): many 1:1 runs
    cs = max(4, int(rng.integers(8, 24) * s))
    n = int(rng.integers(5, 10))
    x0, y0 = int(rng.integers(0, max(w - n * cs, 1))), int(rng.integers(0, max(h - n * cs, 1)))
    for i in range(n):
        for j in range(n):
            if (i + j) % 2 == 0:
                cv2.rectangle(img, (x0 + j * cs, y0 + i * cs), (x0 + (j + 1) * cs - 1, y0 + (i + 1) * cs - 1), 20, -1)
    return img


def _place(rng, frame: np.ndarray, code: np.ndarray, n_mod: int, scale: int, centre, side: float):
    """Warp the code (with its white quiet zone) onto the frame around centre; returns the outer corners."""
    h, w = frame.shape
    lo, hi = 4 * scale, (4 + n_mod) * scale
    q0, q1 = 0, code.shape[0]                                  # include the quiet zone in the warp
    ang = rng.uniform(0, 2 * np.pi)
    half = side / 2.0
    base = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float64) * half
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    dst = base @ rot.T
    dst += rng.uniform(-0.12, 0.12, dst.shape) * side        # perspective: each corner moved up to 12 %
    dst += np.asarray(centre, np.float64)
    src = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], np.float32)
    H = cv2.getPerspectiveTransform(src, dst.astype(np.float32))
    warped = cv2.warpPerspective(code, H, (w, h), flags=cv2.INTER_AREA if side < n_mod * scale else cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=255)
    full = np.array([[q0, q0], [q1, q0], [q1, q1], [q0, q1]], np.float32).reshape(-1, 1, 2)
    poly = cv2.perspectiveTransform(full, H).reshape(-1, 2)
    mask = np.zeros_like(frame)
    cv2.fillConvexPoly(mask, np.round(poly).astype(np.int32), 255)
    np.copyto(frame, warped, where=mask > 0)
    return dst


def make_frame(width: int = 1920, height: int = 1080, n_codes: int = 1, seed: int = 0,
               require_zxing: bool = True, max_tries: int = 50) -> Frame:
    for k in range(max_tries):
        f = _make(width, height, n_codes, seed + 1000 * k)
        if not require_zxing or n_codes == 0 or _zxing_reads_all(f):
            return f
    raise RuntimeError(f"no frame with {n_codes} zxing-readable codes in {max_tries} tries")


def _make(width, height, n_codes, seed) -> Frame:
    rng = np.random.default_rng([seed, width, height, n_codes])
    img = _clutter(rng, height, width)
    s = min(width, height) / 1080.0
    texts, corners, centres = [], [], []
    for i in range(n_codes):
        text = f"robot-{seed}-{i}-" + "".join(chr(int(c)) for c in rng.integers(65, 91, int(rng.integers(4, 40))))
        error = str(rng.choice(["l", "m", "q"]))
        code, n_mod = _code_image(text, 8, error)
        side = float(rng.uniform(140, 320)) * s * (n_mod / 25.0) ** 0.5
        for _ in range(200):                                  # no overlap with earlier codes
            c = (rng.uniform(side, width - side), rng.uniform(side, height - side))
            if all(np.hypot(c[0] - d[0], c[1] - d[1]) > 0.85 * (side + e) for d, e in centres):
                break
        centres.append((c, side))
        corners.append(_place(rng, img, code, n_mod, 8, c, side))
        texts.append(text)
    g = img.astype(np.float32)
    # lighting: a linear gradient plus a soft spot
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    a = rng.uniform(0, 2 * np.pi)
    grad = (np.cos(a) * xx / width + np.sin(a) * yy / height)
    gain = 0.55 + 0.45 * (grad - grad.min()) / max(float(np.ptp(grad)), 1e-6)
    sx, sy = rng.uniform(0, width), rng.uniform(0, height)
    gain += 0.25 * np.exp(-((xx - sx) ** 2 + (yy - sy) ** 2) / (2 * (0.3 * width) ** 2))
    g *= gain
    sigma = float(rng.uniform(0.6, 1.4)) * s
    g = cv2.GaussianBlur(g, (0, 0), sigma)
    g += rng.normal(0, float(rng.uniform(2, 6)), g.shape).astype(np.float32)
    grey = np.clip(g, 0, 255).astype(np.uint8)
    return Frame(grey, texts, corners, seed)


def _zxing_reads_all(f: Frame) -> bool:
    import zxingcpp
    got = {b.text for b in zxingcpp.read_barcodes(f.grey, formats=zxingcpp.BarcodeFormat.QRCode)}
    return set(f.texts) <= got


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--codes", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, help="PNG file")
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.lower().split("x"))
    f = make_frame(w, h, a.codes, a.seed)
    cv2.imwrite(a.out, f.grey)
    print(f"{a.out}: {w}x{h}, seed {f.seed}, codes: {f.texts}")


if __name__ == "__main__":
    main()
