#!/usr/bin/env python3
"""Fuzz the reader (issue 6): never crash, never lie.

Generates inputs of five kinds and checks every answer:

- arrays     random shapes (0-4 dims, sides 0..400), dtypes and memory layouts with random contents: a valid
             image (HxW, HxWx1/3/4 uint8, non-empty) must give a list of codes and no code (there is none in
             it); anything else must raise ImageFormatError
- photos     real photos with known texts (test/data/zxing, or --data sets) mutated 1-3 times: bit flips, crop,
             scale, noise, salt and pepper, blur, JPEG, rotation, perspective, contrast, inversion, occlusion,
             pixelation, colour, memory layout; every code read must carry one of the photo's texts
- files      the same photos and the no-code photos encoded as PNG / JPEG / WebP, the file bytes mutated (bit
             flips, truncation, spliced garbage), decoded with cv2.imdecode as the node does for a
             CompressedImage; undecodable files count as rejected
- codes      segno codes with random payloads (bytes, ASCII, numeric; versions 1-40), modules flipped at random,
             then pixel mutations: every code read must have exactly the payload's bytes
- negatives  frames without a code (noise, checkerboards, text pages, finder-ratio stripes, drawn shapes,
             gradients, mutated no-code photos): any code is a false code

A crash is any exception other than ImageFormatError for invalid input (and any exception at all for a valid
image). Usage:

    .venv/bin/python -m bench.fuzz --seconds 600 [--seed 1] [--backend auto] [--kinds photos,codes]
                                   [--data ../shared/data] [--json out/fuzz.json]
    .venv/bin/python -m bench.fuzz --replay photos:1:123     # one input again, with its description

Exit status 1 when there was a crash, a false code or a wrong code.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

import qrreader

ROOT = Path(__file__).resolve().parents[1]

try:   # OpenCV's own warnings about broken files (the counts say what happened)
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
except AttributeError:
    pass

KINDS = ("arrays", "photos", "files", "codes", "negatives")
SLOW_S = 2.0


@dataclass
class Case:
    kind: str
    ident: str
    image: object
    allowed: frozenset | None = None    # texts (photos) or payload bytes (codes) a code may carry; empty: none
    by_data: bool = False               # compare code.data (codes) rather than code.text (photos)
    ascii_text: bytes | None = None     # codes: an ASCII payload must also come back as exactly this text
    note: list = field(default_factory=list)
    rejected: bool = False              # the input was refused before the reader (undecodable file)


def is_valid_image(x) -> bool:
    return (isinstance(x, np.ndarray) and x.dtype == np.uint8 and x.size > 0
            and (x.ndim == 2 or (x.ndim == 3 and x.shape[2] in (1, 3, 4))))


# ---------------------------------------------------------------- sources

def _decode_hex(t: str) -> str:
    return bytes.fromhex(t[4:]).decode("latin-1") if t.startswith("hex:") else t


def load_sources(data_dir: Path | None):
    """(photos with texts [(name, image, frozenset texts)], no-code photos [(name, image)])."""
    from qrreader.cli import load_image
    photos, empty = [], []
    for c in json.loads((ROOT / "test/data/zxing/expected.json").read_text()):
        photos.append((c["file"], load_image(ROOT / "test/data/zxing" / c["file"]), frozenset(c["expected_texts"])))
    for p in sorted((ROOT / "test/data/falsepositives").iterdir()):
        empty.append((p.name, load_image(p)))
    if data_dir is not None:
        for manifest in sorted(Path(data_dir).glob("*/manifest.csv")):
            if manifest.parent.name.startswith("boofcv"):
                continue   # corners only, no texts: a wrong code could not be told
            for row in csv.DictReader(manifest.open()):
                texts = [_decode_hex(t) for t in json.loads(row["expected_texts"] or "[]")]
                n = int(row["n_codes"] or 0)
                if len(texts) != n:
                    continue
                try:
                    img = load_image(manifest.parent / row["file"])
                except OSError:
                    continue
                name = f"{manifest.parent.name}/{row['file']}"
                if n == 0:
                    empty.append((name, img))
                elif max(img.shape[:2]) <= 1600:
                    photos.append((name, img, frozenset(texts + TRUTH_GAPS.get(name, []))))
    return photos, empty


# Texts that are in a photo but not in its truth: a mutation that brings them out is not a wrong code.
_INNER = "[内側QRコード]\r\n\r\n*ダブルQR*\r\nhttp://d-qr.net/ex/"
_USGS = "The 2005 USGS aerial photography of the Washington Monument is censored."
TRUTH_GAPS = {
    # a "double QR": a small red code inside the large one; the manifest lists only the outer code
    "zxing_java_qrcode/qrcode-2/16.png": [_INNER],
    "zxingcpp_qrcode/qrcode-2/16.webp": [_INNER],
    # zxing's manifest says "photograph"; zxing-cpp's manifest of the same photo, ZBar and zxing-cpp (on it
    # blurred a little) say "photography" (nobody reads the unmutated photo)
    "zxing_java_qrcode/qrcode-2/13.png": [_USGS],
}


def baseline(photos, reader):
    """Drop photos whose unmutated read already disagrees with their truth (an extra, unlabelled code):
    their mutations could not be judged."""
    kept, dropped = [], []
    for name, img, texts in photos:
        extra = {c.text for c in reader.decode(img)} - texts
        if extra:
            dropped.append((name, sorted(extra)))
        else:
            kept.append((name, img, texts))
    return kept, dropped


# ---------------------------------------------------------------- pixel mutations

def _grey(img):
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)


def m_bitflip(rng, img):
    flat = img.copy().reshape(-1)
    k = int(rng.integers(1, max(2, flat.size // int(rng.choice([10, 50, 500])))))
    idx = rng.integers(0, flat.size, k)
    flat[idx] ^= (1 << rng.integers(0, 8, k)).astype(np.uint8)
    return flat.reshape(img.shape), f"bitflip {k}"


def m_crop(rng, img):
    h, w = img.shape[:2]
    y0, x0 = int(rng.integers(0, h)), int(rng.integers(0, w))
    y1, x1 = int(rng.integers(y0 + 1, h + 1)), int(rng.integers(x0 + 1, w + 1))
    return img[y0:y1, x0:x1], f"crop {x0},{y0}-{x1},{y1}"


def m_scale(rng, img):
    f = float(rng.uniform(0.15, 2.2))
    h, w = img.shape[:2]
    size = (max(1, int(w * f)), max(1, int(h * f)))
    if size[0] * size[1] > 4_000_000:
        f = 1.0
        size = (w, h)
    interp = int(rng.choice([cv2.INTER_NEAREST, cv2.INTER_LINEAR, cv2.INTER_AREA, cv2.INTER_CUBIC]))
    return cv2.resize(img, size, interpolation=interp), f"scale {f:.2f}"


def m_noise(rng, img):
    s = float(rng.uniform(1, 50))
    return np.clip(img + rng.normal(0, s, img.shape), 0, 255).astype(np.uint8), f"noise {s:.0f}"


def m_saltpepper(rng, img):
    p = float(rng.uniform(0.001, 0.15))
    out = img.copy()
    mask = rng.random(img.shape[:2]) < p
    out[mask] = rng.choice([0, 255], int(mask.sum()))[:, None] if img.ndim == 3 else rng.choice([0, 255], int(mask.sum()))
    return out, f"salt-and-pepper {p:.3f}"


def m_blur(rng, img):
    s = float(rng.uniform(0.5, 4))
    return cv2.GaussianBlur(img, (0, 0), s), f"blur {s:.1f}"


def m_jpeg(rng, img):
    q = int(rng.integers(3, 70))
    ok, buf = cv2.imencode(".jpg", img if img.ndim == 2 or img.shape[2] != 4 else img[..., :3],
                           [cv2.IMWRITE_JPEG_QUALITY, q])
    return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED), f"jpeg q{q}"


def m_rotate(rng, img):
    a = float(rng.uniform(0, 360))
    h, w = img.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2, h / 2), a, 1.0)
    return cv2.warpAffine(img, m, (w, h), borderValue=int(rng.integers(0, 256))), f"rotate {a:.0f}"


def m_perspective(rng, img):
    h, w = img.shape[:2]
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = src + rng.uniform(-0.15, 0.15, (4, 2)).astype(np.float32) * np.float32([w, h])
    hm = cv2.getPerspectiveTransform(src, dst)
    return cv2.warpPerspective(img, hm, (w, h), borderValue=int(rng.integers(0, 256))), "perspective"


def m_contrast(rng, img):
    a, b = float(rng.uniform(0.1, 2.5)), float(rng.uniform(-100, 100))
    g = float(rng.uniform(0.3, 3))
    out = 255 * (np.clip(img * a + b, 0, 255) / 255) ** g
    return out.astype(np.uint8), f"contrast a{a:.2f} b{b:.0f} gamma{g:.2f}"


def m_invert(rng, img):
    return 255 - img, "invert"


def m_occlude(rng, img):
    out = img.copy()
    h, w = img.shape[:2]
    for _ in range(int(rng.integers(1, 6))):
        y, x = int(rng.integers(0, h)), int(rng.integers(0, w))
        out[y:y + int(rng.integers(1, h // 3 + 2)), x:x + int(rng.integers(1, w // 3 + 2))] = int(rng.integers(0, 256))
    return out, "occlude"


def m_pixelate(rng, img):
    f = float(rng.uniform(0.2, 0.7))
    h, w = img.shape[:2]
    small = cv2.resize(img, (max(1, int(w * f)), max(1, int(h * f))), interpolation=cv2.INTER_AREA)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_NEAREST), f"pixelate {f:.2f}"


def m_colour(rng, img):
    g = _grey(img)
    tint = rng.uniform(0.3, 1.0, 3)
    bgr = np.clip(g[..., None] * tint[None, None, :], 0, 255).astype(np.uint8)
    if rng.random() < 0.3:
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA), "colour bgra"
    return bgr, "colour bgr"


MUTATIONS = [m_bitflip, m_crop, m_scale, m_noise, m_saltpepper, m_blur, m_jpeg, m_rotate, m_perspective,
             m_contrast, m_invert, m_occlude, m_pixelate, m_colour]


def mutate(rng, img, note, n=None):
    for _ in range(int(rng.integers(1, 4)) if n is None else n):
        img, what = MUTATIONS[int(rng.integers(len(MUTATIONS)))](rng, img)
        note.append(what)
        if img is None or img.size == 0:
            break
    return img


def layout(rng, img, note):
    """The same pixels in another memory layout (views, strides, Fortran order, read-only)."""
    k = int(rng.integers(0, 7))
    if k == 0:
        return img
    note.append(["", "fortran", "padded view", "every 2nd of a 2x", "read-only", "hxwx1", "negative-stride pair"][k])
    if k == 1:
        return np.asfortranarray(img)
    if k == 2:
        big = np.zeros((img.shape[0] + 3, img.shape[1] + 5) + img.shape[2:], np.uint8)
        big[2:2 + img.shape[0], 1:1 + img.shape[1]] = img
        return big[2:2 + img.shape[0], 1:1 + img.shape[1]]
    if k == 3:
        return np.repeat(np.repeat(img, 2, 0), 2, 1)[::2, ::2]
    if k == 4:
        out = img.copy()
        out.setflags(write=False)
        return out
    if k == 5 and img.ndim == 2:
        return img[:, :, None]
    if k == 6:
        return img[::-1][::-1]
    return img


# ---------------------------------------------------------------- generators

DTYPES = [np.uint8] * 16 + [np.uint16, np.int8, np.int16, np.int32, np.float32, np.float64, np.bool_, np.complex64,
                           object]


def gen_arrays(rng, sources):
    note = []
    ndim = int(rng.choice([0, 1, 2, 2, 2, 3, 3, 3, 4]))
    sides = [int(rng.choice([0, 1, 2, rng.integers(3, 64), rng.integers(64, 400)], p=[.05, .1, .05, .5, .3]))
             for _ in range(ndim)]
    if ndim >= 3 and rng.random() < 0.8:
        sides[2] = int(rng.choice([1, 2, 3, 4, 5]))
    while np.prod(sides) > 2_000_000:
        sides = [max(1, s // 2) for s in sides]
    dtype = DTYPES[int(rng.integers(len(DTYPES)))]
    shape = tuple(sides)
    mode = int(rng.integers(0, 5))
    if dtype is object:
        arr = np.empty(shape, object)
    elif mode == 0:
        arr = np.full(shape, rng.integers(0, 256)).astype(dtype)
    elif mode == 1 or ndim < 2:
        arr = rng.integers(0, 256, shape).astype(dtype)
    elif mode == 2:
        b = int(rng.integers(1, 12))
        small = rng.integers(0, 2, (-(-shape[0] // b), -(-shape[1] // b)) + shape[2:]) * 255
        arr = small.repeat(b, 0).repeat(b, 1)[:shape[0], :shape[1]].astype(dtype)
    elif mode == 3:
        arr = np.broadcast_to(np.linspace(0, 255, shape[1]).reshape((1, -1) + (1,) * (ndim - 2)), shape).astype(dtype)
    else:
        arr = rng.normal(128, 80, shape).astype(dtype) if np.dtype(dtype).kind in "fc" else \
            rng.integers(0, 256, shape).astype(dtype)
        if np.dtype(dtype).kind == "f" and arr.size:
            arr.reshape(-1)[rng.integers(0, arr.size, 3)] = [np.nan, np.inf, -np.inf]
    note.append(f"{shape} {np.dtype(dtype).name} mode {mode}")
    if isinstance(arr, np.ndarray) and arr.ndim >= 2 and rng.random() < 0.4:
        k = int(rng.integers(0, 4))
        arr = [arr.T if arr.ndim == 2 else arr.transpose(1, 0, *range(2, arr.ndim)), arr[::-1, ::-1],
               np.asfortranarray(arr), arr[:, ::-1]][k]
        note.append(["transposed", "reversed", "fortran", "mirrored"][k])
    return Case("arrays", "", arr, allowed=frozenset(), note=note)


def gen_photos(rng, sources):
    photos = sources["photos"]
    name, img, texts = photos[int(rng.integers(len(photos)))]
    note = [name]
    img = mutate(rng, img, note)
    if img is not None and img.size:
        img = layout(rng, img, note)
    return Case("photos", name, img, allowed=texts, note=note)


def gen_files(rng, sources):
    photos, empty = sources["photos"], sources["empty"]
    if rng.random() < 0.7:
        name, img, texts = photos[int(rng.integers(len(photos)))]
    else:
        (name, img), texts = empty[int(rng.integers(len(empty)))], frozenset()
    note = [name]
    ext = str(rng.choice([".png", ".jpg", ".webp"]))
    params = [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(10, 95))] if ext == ".jpg" else []
    ok, buf = cv2.imencode(ext, img, params)
    data = bytearray(buf.tobytes())
    k = int(rng.integers(0, 4))
    if k == 0:
        n = int(rng.integers(1, 60))
        for i in rng.integers(0, len(data), n):
            data[i] ^= 1 << int(rng.integers(8))
        note.append(f"{ext} {n} bit flips")
    elif k == 1:
        cut = int(rng.integers(0, len(data)))
        data = data[:cut]
        note.append(f"{ext} truncated at {cut}/{len(buf)}")
    elif k == 2:
        at = int(rng.integers(0, len(data)))
        data[at:at] = rng.integers(0, 256, int(rng.integers(1, 2000))).astype(np.uint8).tobytes()
        note.append(f"{ext} garbage spliced at {at}")
    else:
        at, n = int(rng.integers(0, len(data))), int(rng.integers(1, 500))
        data[at:at + n] = bytes(len(data[at:at + n]))
        note.append(f"{ext} {n} bytes zeroed at {at}")
    with quiet_stderr():   # libjpeg / libpng complain on stderr about every broken file
        decoded = cv2.imdecode(np.frombuffer(bytes(data), np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    case = Case("files", name, decoded, allowed=texts, note=note)
    if decoded is None:
        case.rejected = True
    elif decoded.dtype == np.uint16:   # the node stretches 16-bit images first
        case.image = cv2.normalize(decoded, None, 0, 255, cv2.NORM_MINMAX, dtype=cv2.CV_8U)
    return case


@contextlib.contextmanager
def quiet_stderr():
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def gen_codes(rng, sources):
    import segno
    note = []
    k = int(rng.integers(0, 4))
    if k == 0:
        payload = rng.integers(0, 256, int(rng.choice([rng.integers(0, 40), rng.integers(40, 400),
                                                       rng.integers(400, 2953)], p=[.5, .4, .1]))).astype(np.uint8).tobytes()
        qr = segno.make_qr(payload, mode="byte", error=str(rng.choice(list("LMQH"))), boost_error=False) \
            if len(payload) < 1200 else segno.make_qr(payload, mode="byte", error="L", boost_error=False)
        ascii_text = None
    else:
        alphabet = ["0123456789", "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ $%*+-./:",
                    "".join(chr(c) for c in range(32, 127))][k - 1]
        n = int(rng.integers(0, 300))
        text = "".join(rng.choice(list(alphabet), n)) if n else ""
        payload = text.encode()
        qr = segno.make_qr(text, error=str(rng.choice(list("LMQH"))), boost_error=False)
        ascii_text = payload
    note.append(f"v{qr.version}-{qr.error} {qr.mode} {len(payload)} bytes")
    m = np.array([list(r) for r in qr.matrix], np.uint8)
    if rng.random() < 0.5:
        frac = float(rng.choice([0.01, 0.05, 0.15, 0.3]))
        flips = rng.random(m.shape) < frac
        m = m ^ flips
        note.append(f"{int(flips.sum())} modules flipped")
    scale = int(rng.integers(2, 7)) if qr.version < 25 else int(rng.integers(2, 4))
    border = int(rng.integers(1, 6))
    code = np.kron(1 - np.pad(m, border), np.ones((scale, scale), np.uint8)) * 255
    h, w = max(code.shape[0] + 20, int(rng.integers(120, 720))), max(code.shape[1] + 20, int(rng.integers(160, 960)))
    frame = np.full((h, w), int(rng.integers(150, 256)), np.uint8)
    y, x = int(rng.integers(0, h - code.shape[0] + 1)), int(rng.integers(0, w - code.shape[1] + 1))
    frame[y:y + code.shape[0], x:x + code.shape[1]] = code
    if rng.random() < 0.7:
        frame = mutate(rng, frame, note)
    if frame is not None and frame.size:
        frame = layout(rng, frame, note)
    return Case("codes", note[0], frame, allowed=frozenset([payload]), by_data=True, ascii_text=ascii_text, note=note)


def gen_negatives(rng, sources):
    note = []
    k = int(rng.integers(0, 9))
    h, w = int(rng.integers(32, 481)), int(rng.integers(32, 641))
    if k == 0:
        img = rng.integers(0, 256, (h, w), dtype=np.uint8)
        note.append("uniform noise")
    elif k == 1:
        b = int(rng.integers(3, 12))
        img = (rng.integers(0, 2, (h // b + 1, w // b + 1)) * 255).astype(np.uint8).repeat(b, 0).repeat(b, 1)[:h, :w]
        note.append(f"binary noise {b} px")
    elif k == 2:
        sq = int(rng.integers(1, 40))
        yy, xx = np.mgrid[0:h, 0:w]
        img = ((yy // sq + xx // sq) % 2 * 255).astype(np.uint8)
        note.append(f"checkerboard {sq}")
    elif k == 3:
        img = np.full((h, w), 255, np.uint8)
        words = "robot camera QR code frame [##] |||| :::: HHH IIIII 0123 0O0 @@".split()
        y = 15
        scale = float(rng.uniform(0.3, 2.0))
        font = int(rng.choice([cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_PLAIN, cv2.FONT_HERSHEY_DUPLEX,
                               cv2.FONT_HERSHEY_TRIPLEX, cv2.FONT_HERSHEY_SCRIPT_SIMPLEX]))
        while y < h:
            cv2.putText(img, " ".join(rng.choice(words, 8)), (2, y), font, scale, 0, int(rng.integers(1, 5)), cv2.LINE_AA)
            y += int(30 * scale) + 4
        note.append(f"text page {scale:.1f}")
    elif k == 4:
        mod = int(rng.integers(4, 10))
        unit = np.repeat(np.array([0, 1, 0, 0, 0, 1, 0, 1, 1], np.uint8), mod)
        img = ((np.resize(unit, w)[None, :] & np.resize(unit, h)[:, None]) * 255).astype(np.uint8)
        note.append(f"finder-ratio stripes {mod}")
    elif k == 5:
        img = np.full((h, w), int(rng.integers(0, 256)), np.uint8)
        for _ in range(int(rng.integers(1, 40))):
            c = int(rng.integers(0, 256))
            p = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            q = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            [lambda: cv2.rectangle(img, p, q, c, int(rng.choice([-1, 1, 3]))),
             lambda: cv2.circle(img, p, int(rng.integers(1, 80)), c, int(rng.choice([-1, 2]))),
             lambda: cv2.line(img, p, q, c, int(rng.integers(1, 8)))][int(rng.integers(3))]()
        note.append("drawn shapes")
    elif k == 6:
        img = np.tile(np.linspace(0, 255, w).astype(np.uint8), (h, 1))
        note.append("gradient")
    elif k == 7:
        img = cv2.GaussianBlur(rng.integers(0, 256, (h, w), dtype=np.uint8), (0, 0), float(rng.uniform(0.5, 3)))
        note.append("blurred noise")
    else:
        name, img = sources["empty"][int(rng.integers(len(sources["empty"])))]
        note.append(name)
    if rng.random() < 0.5:
        img = mutate(rng, img, note)
    if img is not None and img.size:
        img = layout(rng, img, note)
    return Case("negatives", note[0], img, allowed=frozenset(), note=note)


GENERATORS = {"arrays": gen_arrays, "photos": gen_photos, "files": gen_files, "codes": gen_codes,
              "negatives": gen_negatives}


def make_case(kind, seed, i, sources) -> Case:
    rng = np.random.default_rng([seed, KINDS.index(kind), i])
    case = GENERATORS[kind](rng, sources)
    case.ident = f"{kind}:{seed}:{i}"
    return case


# ---------------------------------------------------------------- checking

def check(case: Case, reader) -> dict:
    """{'status': ok | rejected | crash | false_code | wrong_code, 'ms', 'codes', 'detail'}."""
    out = {"status": "ok", "ms": 0.0, "codes": 0, "detail": ""}
    if case.rejected:
        out["status"] = "rejected"
        return out
    img = case.image
    valid = is_valid_image(img)
    before = np.array(img, copy=True) if valid else None
    t0 = time.perf_counter()
    try:
        codes = reader.decode(img)
    except qrreader.ImageFormatError as exc:
        out["ms"] = 1e3 * (time.perf_counter() - t0)
        if valid:
            out.update(status="crash", detail=f"ImageFormatError for a valid image: {exc}")
        else:
            out["status"] = "rejected"
        return out
    except Exception as exc:  # noqa: BLE001 - exactly what is counted
        out.update(ms=1e3 * (time.perf_counter() - t0), status="crash",
                   detail="".join(traceback.format_exception_only(type(exc), exc)).strip()[-500:])
        out["traceback"] = traceback.format_exc()[-3000:]
        return out
    out["ms"] = 1e3 * (time.perf_counter() - t0)
    out["codes"] = len(codes)
    if not valid:
        out.update(status="crash", detail=f"invalid input accepted: {type(img).__name__} "
                                          f"{getattr(img, 'shape', '')} {getattr(img, 'dtype', '')}")
        return out
    if not np.array_equal(img, before):
        out.update(status="crash", detail="the reader modified its input")
        return out
    for c in codes:
        sane = (isinstance(c.text, str) and isinstance(c.data, bytes) and c.corners.shape == (4, 2)
                and np.all(np.isfinite(c.corners)))
        if not sane:
            out.update(status="crash", detail=f"malformed result {c!r}"[:500])
            return out
        if not case.allowed:
            out.update(status="false_code", detail=f"text {c.text!r}"[:300])
            return out
        key = c.data if case.by_data else c.text
        if key not in case.allowed or (case.ascii_text is not None and c.text != case.ascii_text.decode()):
            out.update(status="wrong_code", detail=f"got {key!r}"[:300] + f", allowed {sorted(case.allowed)!r}"[:300])
            return out
    return out


# ---------------------------------------------------------------- run

def run(seconds=None, count=None, seed=0, kinds=KINDS, reader=None, sources=None, progress=None) -> dict:
    """Round-robin over kinds until `seconds` pass or `count` inputs were tried. Returns the statistics."""
    reader = reader or qrreader.Reader(backend="auto")
    sources = sources or dict(zip(("photos", "empty"), load_sources(None)))
    stats = {k: dict(tried=0, ok=0, rejected=0, crash=0, false_code=0, wrong_code=0, codes_read=0, slow=0,
                     max_ms=0.0, total_ms=0.0) for k in kinds}
    failures = []
    t_end = None if seconds is None else time.monotonic() + seconds
    i = 0
    while (t_end is None or time.monotonic() < t_end) and (count is None or i < count):
        kind = kinds[i % len(kinds)]
        case = make_case(kind, seed, i // len(kinds), sources)
        res = check(case, reader)
        s = stats[kind]
        s["tried"] += 1
        s[res["status"]] += 1
        s["codes_read"] += res["codes"]
        s["max_ms"] = max(s["max_ms"], res["ms"])
        s["total_ms"] += res["ms"]
        s["slow"] += res["ms"] > 1e3 * SLOW_S
        if res["status"] in ("crash", "false_code", "wrong_code") or res["ms"] > 1e3 * SLOW_S:
            failures.append({"case": case.ident, "note": case.note, **res})
        if progress:
            progress(i, case, res)
        i += 1
    total = {k: sum(s[k] for s in stats.values()) for k in ("tried", "ok", "rejected", "crash", "false_code",
                                                              "wrong_code", "codes_read", "slow")}
    total["max_ms"] = max((s["max_ms"] for s in stats.values()), default=0.0)
    return {"seed": seed, "backend": reader.backend_name, "kinds": stats, "total": total, "failures": failures}


def table(report) -> str:
    rows = ["| kind | inputs | read / rejected | codes read | crashes | false codes | wrong codes | mean ms | max ms |",
            "|---|---|---|---|---|---|---|---|---|"]
    for k, s in list(report["kinds"].items()) + [("**all**", report["total"])]:
        mean = (sum(v["total_ms"] for v in report["kinds"].values()) / max(1, s["tried"])) if k == "**all**" \
            else s["total_ms"] / max(1, s["tried"])
        rows.append(f"| {k} | {s['tried']} | {s['ok']} / {s['rejected']} | {s['codes_read']} | {s['crash']} | "
                    f"{s['false_code']} | {s['wrong_code']} | {mean:.0f} | {s['max_ms']:.0f} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="run this long (default 60)")
    ap.add_argument("--count", type=int, help="stop after this many inputs")
    ap.add_argument("--seed", type=int, default=int(time.time()) % 100000)
    ap.add_argument("--backend", default="auto", choices=("auto", "opencl", "numpy"))
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--data", type=Path, help="also the sets in this folder (manifest.csv each), e.g. ../shared/data")
    ap.add_argument("--json", type=Path, help="write the statistics and every failure here")
    ap.add_argument("--replay", help="KIND:SEED:INDEX - run one input again and print what it was")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    reader = qrreader.Reader(backend=args.backend)
    photos, empty = load_sources(args.data)
    photos, dropped = baseline(photos, reader)
    sources = {"photos": photos, "empty": empty}
    if args.replay:
        kind, seed, i = args.replay.split(":")
        case = make_case(kind, int(seed), int(i), sources)
        res = check(case, reader)
        print(json.dumps({"case": case.ident, "note": case.note,
                          "input": f"{type(case.image).__name__} {getattr(case.image, 'shape', '')} "
                                   f"{getattr(case.image, 'dtype', '')}", **res}, indent=1, default=str))
        return int(res["status"] in ("crash", "false_code", "wrong_code"))
    kinds = tuple(k for k in args.kinds.split(",") if k)
    t0 = time.monotonic()

    def progress(i, case, res):
        if not args.quiet and (i % 50 == 0 or res["status"] not in ("ok", "rejected")):
            print(f"[{time.monotonic() - t0:7.1f} s] {i:6d} {case.ident:22s} {res['status']:10s} {res['ms']:8.0f} ms "
                  f"{'; '.join(map(str, case.note))[:90]}", file=sys.stderr, flush=True)

    report = run(seconds=args.seconds if args.count is None else None, count=args.count, seed=args.seed, kinds=kinds,
                 reader=reader, sources=sources, progress=progress)
    report.update(seconds=round(time.monotonic() - t0, 1), photos=len(photos), no_code_photos=len(empty),
                  dropped_photos=dropped, device=reader.device_name)
    print(f"fuzz: seed {args.seed}, backend {report['backend']}, {report['seconds']} s, {len(photos)} photos "
          f"with texts, {len(empty)} without ({len(dropped)} dropped: their unmutated read disagrees)")
    print(table(report))
    bad = [f for f in report["failures"] if f["status"] != "ok"]
    for f in bad[:20]:
        print(f"- {f['status']}: {f['case']} ({'; '.join(map(str, f['note']))}): {f['detail']}")
    slow = [f for f in report["failures"] if f["status"] == "ok"]
    if slow:
        print(f"slow inputs (> {SLOW_S:.0f} s): " + ", ".join(f"{f['case']} {f['ms'] / 1e3:.1f} s "
                                                             f"({'; '.join(map(str, f['note']))[:60]})" for f in slow[:10]))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1, default=str))
    return int(bool(bad))


if __name__ == "__main__":
    sys.exit(main())
