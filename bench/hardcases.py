"""Labelled hard cases (issue 15): QR codes drawn with exact corner labels into camera-like frames, one factor
varied at a time, written as a set that bench/quality.py scores as it is.

Each frame: bench/synth.py's clutter (boxes, cables, circles, text, a checkerboard, textured floor), one or two
segno codes (versions 1-25, random payloads, EC L/M/Q/H) printed on a card and placed in 3-D in front of a
pinhole camera (plane, or wrapped on a cylinder), rendered by casting 2-4 x 2-4 rays per pixel into the code's
module grid (so 1.2 px modules are area-sampled, not aliased), then lighting, glare/shadow, optics blur, motion,
sensor noise, JPEG. The label is the projection of the symbol's four outer corners (TL, TR, BR, BL of the symbol
as encoded; pixel centres at integer coordinates, as in OpenCV). Deterministic for (seed, factor, bin, index).

    .venv/bin/python -m bench.hardcases --out out/hardcases [--per-bin 16] [--seed 0] [--size 640x480]
    .venv/bin/python -m bench.hardcases --factors module,blur --per-bin 4 --out /tmp/hc

Output: DIR/manifest.csv (category = factor, notes = bin, e.g. "factor=blur sigma=1.5"), DIR/<factor>/*.png
(.jpg for JPEG bins) and DIR/frames.jsonl (every frame's drawn parameters). Score it with
bench/hardcases_report.py (per-bin table and curves) or bench/quality.py directly.
"""
from __future__ import annotations

import argparse
import csv
import json
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import segno
import segno.consts

from bench import synth
from bench.surfaces import Surface, basis, outline, project

# factor -> [(bin label, parameter overrides)]; defaults in _params (module 3-4 px, tilt <= 20 deg, mild blur)
BINS = {
    "nominal": [("", {})],
    "module": [(f"px={m}", {"module": m}) for m in (1.2, 1.5, 2.0, 2.5, 3.0, 4.0)],
    "blur": [(f"sigma={s}", {"blur": s}) for s in (0.8, 1.1, 1.4, 1.7, 2.0)],
    "motion": [(f"length={n}", {"motion": n}) for n in (2, 3.5, 5, 6.5, 8)],
    "tilt": [(f"deg={t}", {"tilt": t}) for t in (30, 45, 55, 62, 70)],
    "cylinder": [(f"arc={a}", {"arc": a}) for a in (20, 40, 60, 90)],  # degrees of arc the symbol spans
    "jpeg": [(f"quality={q}", {"jpeg": q}) for q in (90, 40, 20, 10)],
    "contrast": [(f"levels={c}", {"contrast": c}) for c in (40, 30, 20, 15, 10)],
    "glare": [(f"peak={p}", {"glare": p}) for p in (100, 200, 300)],
    "shadow": [(f"depth={d}", {"shadow": d, "n_codes": 1}) for d in (0.5, 0.7, 0.85)],  # one edge per frame
    # white pen strokes round each code in a dim scene (BoofCV's bright_spots photos)
    "marks": [(f"strokes={k} light={g}", {"marks": k, "dim": g}) for k, g in ((2, 0.6), (2, 0.35), (4, 0.35))],
    "inverted": [(f"px={m}", {"inverted": True, "module": m}) for m in (2.0, 3.0, 4.0)],
    "occlusion": [(f"area={a}", {"occlude": a}) for a in (0.05, 0.1, 0.15)] + [("finder", {"occlude": "finder"})],
    "combo": [("px=2.5 sigma=1", {"module": 2.5, "blur": 1.0}),
              ("inverted px=2 sigma=0.8", {"inverted": True, "module": 2.0, "blur": 0.8}),
              ("deg=50 quality=40", {"tilt": 50, "jpeg": 40}),
              ("levels=40 depth=0.6", {"contrast": 40, "shadow": 0.6, "n_codes": 1}),
              ("arc=40 length=4", {"arc": 40, "motion": 4})],
}
ALPHABETS = {"numeric": "0123456789", "alphanumeric": "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ $%*+-./:",
             "byte": "".join(chr(c) for c in range(0x21, 0x7F))}
QUIET = 4  # modules of white around the symbol (ISO 18004); the card adds 0-3 more per side


@dataclass
class Code:
    text: str
    version: int
    error: str
    corners: np.ndarray  # (4, 2) TL, TR, BR, BL outer corners of the symbol, frame pixels
    module_px: float


@dataclass
class Frame:
    grey: np.ndarray
    codes: list = field(default_factory=list)
    params: dict = field(default_factory=dict)
    jpeg: bytes = b""  # the stored file when the frame is JPEG-compressed (grey is its decoded image)


def notes_of(factor: str, label: str) -> str:
    return f"factor={factor}" + (f" {label}" if label else "")


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() or c in ".-" else "_" for c in label.replace("=", "")) or "all"


def _rng(seed, factor, label, index):
    return np.random.default_rng([seed, zlib.crc32(factor.encode()), zlib.crc32(label.encode()), index])


def _params(rng, over):
    p = dict(module=float(rng.uniform(3.0, 4.0)), tilt=float(rng.uniform(0, 20)), arc=0.0,
             blur=float(rng.uniform(0.3, 0.7)), motion=0.0, jpeg=None, contrast=None, glare=0.0, shadow=0.0,
             inverted=False, occlude=None, noise=float(rng.uniform(1.5, 4.0)), n_codes=1 + int(rng.random() < 0.4),
             marks=0, dim=1.0)
    p.update(over)
    return p


@lru_cache(maxsize=None)
def _capacity(version: int, error: str, mode: str) -> int:
    """Most characters of the mode's alphabet that fit: ISO 18004 table 7's data bits less the mode and count
    fields, then checked with segno (a fixed mask: the mask search is most of segno's time)."""
    bits = segno.consts.SYMBOL_CAPACITY[version][segno.consts.ERROR_MAPPING[error.upper()]] - 4
    band = 0 if version < 10 else 1 if version < 27 else 2
    bits -= {"numeric": (10, 12, 14), "alphanumeric": (9, 11, 13), "byte": (8, 16, 16)}[mode][band]
    cap = {"numeric": bits // 10 * 3 + (bits % 10 >= 4) + (bits % 10 >= 7), "alphanumeric": bits // 11 * 2
           + (bits % 11 >= 6), "byte": bits // 8}[mode]  # 3 digits in 10 bits (1: 4, 2: 7); 2 chars in 11 (1: 6)
    while cap > 1:
        try:
            segno.make_qr(ALPHABETS[mode][-1] * cap, version=version, error=error, mode=mode, boost_error=False,
                          mask=0)
            return cap
        except segno.DataOverflowError:
            cap -= 1
    return 1


def _symbol(rng, vmax: int, error: str):
    version = int(rng.integers(1, vmax + 1))
    mode = str(rng.choice(list(ALPHABETS)))
    cap = _capacity(version, error, mode)
    chars = ALPHABETS[mode]
    text = "".join(chars[int(k)] for k in rng.integers(0, len(chars), int(rng.integers(max(1, cap // 3), cap + 1))))
    q = segno.make_qr(text, version=version, error=error, mode=mode, boost_error=False)
    return text, q, np.array(q.matrix, dtype=np.float32)


# ------------------------------------------------------------------ one frame

def _layout(rng, p, w, h, f, pp):
    """Symbols, 3-D surfaces and card boxes for p['n_codes'] codes that fit the frame without overlapping."""
    placed = []
    for i in range(p["n_codes"]):
        error = "h" if p["occlude"] is not None else str(rng.choice(list("lmqh")))
        card_px = (0.8 if i == 0 else 0.5) * min(w, h) / 1.3
        vmax = int(np.clip((int(card_px / p["module"]) - 2 * QUIET - 6 - 17) // 4, 1, 25))
        for attempt in range(8):
            text, q, mat = _symbol(rng, max(1, vmax - 2 * attempt), error)
            n = mat.shape[0]
            box = (-QUIET - rng.uniform(0, 3), -QUIET - rng.uniform(0, 3), n + QUIET + rng.uniform(0, 3),
                   n + QUIET + rng.uniform(0, 3))
            e1, e2 = basis(rng, p["tilt"])
            for _ in range(40):
                centre = np.array([rng.uniform(0.1, 0.9) * w - pp[0], rng.uniform(0.1, 0.9) * h - pp[1], f])
                s = Surface(centre, e1, e2, n, p["module"], p["arc"])
                pts = outline(s, box)
                if np.any(pts[:, 2] <= 1):
                    continue
                poly = project(pts, f, pp)
                lo, hi = poly.min(0), poly.max(0)
                if lo.min() < 3 or hi[0] > w - 4 or hi[1] > h - 4:
                    continue
                if any(np.all(lo < b_hi + 6) and np.all(b_lo < hi + 6) for _, _, _, _, b_lo, b_hi, _ in placed):
                    continue
                placed.append((text, q, mat, s, lo, hi, box))
                break
            else:
                continue
            break
        if not placed:  # a frame without its code would be scored as a no-code image
            raise RuntimeError(f"no placement for a code of {p['module']} px modules in {w}x{h}")
    return placed


def _occluder(rng, n, what):
    """(cu, cv, a, b, angle, grey) ellipse in module coordinates: over one finder, or `what` of the symbol's area
    inside the symbol and clear of the three finders (with their separators)."""
    grey = float(rng.uniform(0, 255))
    if what == "finder":
        cu, cv = [(3.5, 3.5), (n - 3.5, 3.5), (3.5, n - 3.5)][int(rng.integers(0, 3))]
        r = rng.uniform(5.0, 5.5)  # the whole 7 x 7 finder (half-diagonal 4.95 modules)
        return cu, cv, r, r, 0.0, grey
    g = np.arange(0, 8, 0.5) + 0.25
    fu, fv = np.meshgrid(g, g)
    finders = np.concatenate([np.stack([fu, fv], -1).reshape(-1, 2) + off for off in ((0, 0), (n - 8, 0), (0, n - 8))])
    t = np.linspace(0, 2 * np.pi, 48)
    for k in range(400):
        area = what * n * n * (1 - k / 800)
        ratio = rng.uniform(0.5, 1.0)
        a = np.sqrt(area / (np.pi * ratio))
        b, ang = a * ratio, rng.uniform(0, np.pi)
        cu, cv = rng.uniform(a, n - a), rng.uniform(a, n - a)
        ca, sa = np.cos(ang), np.sin(ang)
        rim = np.stack([cu + a * np.cos(t) * ca - b * np.sin(t) * sa, cv + a * np.cos(t) * sa + b * np.sin(t) * ca], -1)
        if rim.min() < 0 or rim.max() > n:
            continue
        du, dv = finders[:, 0] - cu, finders[:, 1] - cv
        if np.any(((du * ca + dv * sa) / a) ** 2 + ((-du * sa + dv * ca) / b) ** 2 <= 1):
            continue
        return cu, cv, a, b, ang, grey
    return None


def _draw(scene, s: Surface, mat, box, light, dark, inverted, occ, f, pp, lo, hi, foreshortened):
    """Composite one card onto the scene (float32, in place): S x S rays per pixel into the module grid."""
    n = mat.shape[0]
    x0, y0 = int(np.floor(lo[0])) - 1, int(np.floor(lo[1])) - 1
    x1, y1 = int(np.ceil(hi[0])) + 2, int(np.ceil(hi[1])) + 2
    k = int(np.clip(np.ceil(7.0 / max(foreshortened, 1e-3)), 2, 4))
    off = (np.arange(k) + 0.5) / k - 0.5
    xs = (np.arange(x0, x1)[None, :, None, None] + off[None, None, None, :] - pp[0]) / f
    ys = (np.arange(y0, y1)[:, None, None, None] + off[None, None, :, None] - pp[1]) / f
    shape = (y1 - y0, x1 - x0, k, k)
    with np.errstate(invalid="ignore"):
        u, v = (np.broadcast_to(c, shape) for c in s.uv(xs, ys))
        inside = (u >= box[0]) & (u < box[2]) & (v >= box[1]) & (v < box[3])
        sym = inside & (u >= 0) & (u < n) & (v >= 0) & (v < n)
    mod = np.zeros(shape, np.float32)
    mod[sym] = mat[v[sym].astype(int), u[sym].astype(int)]
    val = (dark + (light - dark) * mod) if inverted else (light - (light - dark) * mod)
    if occ is not None:
        cu, cv, a, b, ang, grey = occ
        du, dv = u - cu, v - cv
        with np.errstate(invalid="ignore"):
            blob = inside & ((((du * np.cos(ang) + dv * np.sin(ang)) / a) ** 2
                              + ((-du * np.sin(ang) + dv * np.cos(ang)) / b) ** 2) <= 1)
        val = np.where(blob, grey, val)
    alpha = inside.mean(axis=(2, 3))
    paint = np.where(inside, val, 0).mean(axis=(2, 3))
    region = scene[y0:y1, x0:x1]
    region *= 1 - alpha
    region += paint


def _motion_kernel(length, angle):
    size = (int(np.ceil(length)) | 1) + 2
    ker = np.zeros((size, size), np.float64)
    c = (size - 1) / 2
    for t in np.linspace(-length / 2, length / 2, int(length * 16) + 1):
        x, y = c + t * np.cos(angle), c + t * np.sin(angle)
        ix, iy = int(np.floor(x)), int(np.floor(y))
        fx, fy = x - ix, y - iy
        ker[iy, ix] += (1 - fx) * (1 - fy)
        ker[iy, ix + 1] += fx * (1 - fy)
        ker[iy + 1, ix] += (1 - fx) * fy
        ker[iy + 1, ix + 1] += fx * fy
    return (ker / ker.sum()).astype(np.float32)


def make_frame(factor: str, label: str, index: int, seed: int = 0, size=(640, 480), over=None) -> Frame:
    """One labelled frame of a factor's bin (over: the bin's parameter overrides; default BINS[factor])."""
    if over is None:
        over = dict(BINS[factor])[label]
    w, h = size
    rng = _rng(seed, factor, label, index)
    p = _params(rng, over)
    scene = synth._clutter(rng, h, w).astype(np.float32)
    f, pp = 0.9 * w, ((w - 1) / 2.0, (h - 1) / 2.0)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    a = rng.uniform(0, 2 * np.pi)
    grad = np.cos(a) * xx / w + np.sin(a) * yy / h
    gain = 0.6 + 0.5 * (grad - grad.min()) / max(float(np.ptp(grad)), 1e-6)
    sx, sy = rng.uniform(0, w), rng.uniform(0, h)
    gain += 0.2 * np.exp(-((xx - sx) ** 2 + (yy - sy) ** 2) / (2 * (0.3 * w) ** 2))
    gain *= p["dim"]
    light_add = np.zeros_like(scene)
    marks = np.zeros((h, w), np.uint8)
    codes, drawn = [], []
    for text, q, mat, s, lo, hi, box in _layout(rng, p, w, h, f, pp):
        n = mat.shape[0]
        corners = project(s.point(np.array([0, n, n, 0]), np.array([0, 0, n, n])), f, pp)
        ctr = project(s.point(np.array(n / 2), np.array(n / 2)), f, pp)
        g_c = float(gain[int(np.clip(ctr[1], 0, h - 1)), int(np.clip(ctr[0], 0, w - 1))])
        if p["contrast"] is not None:  # the bin's grey-level difference at the code's centre, after lighting
            mid = rng.uniform(90, 170)
            light, dark = (mid + p["contrast"] / 2) / g_c, (mid - p["contrast"] / 2) / g_c
        else:
            light, dark = rng.uniform(170, 235), rng.uniform(15, 60)
        occ = _occluder(rng, n, p["occlude"]) if p["occlude"] is not None else None
        fs = p["module"] * np.cos(np.radians(p["tilt"])) * (np.cos(np.radians(p["arc"]) / 2) if p["arc"] else 1)
        _draw(scene, s, mat, box, light, dark, p["inverted"], occ, f, pp, lo, hi, fs)
        side_px = float(np.linalg.norm(corners[1] - corners[0]) + np.linalg.norm(corners[3] - corners[0])) / 2
        spot = project(s.point(np.array(n / 2 + rng.uniform(-n / 4, n / 4)),
                                np.array(n / 2 + rng.uniform(-n / 4, n / 4))), f, pp)
        if p["shadow"]:
            phi, edge = rng.uniform(0, 2 * np.pi), rng.uniform(0.8, 2.5)
            dist = (xx - spot[0]) * np.cos(phi) + (yy - spot[1]) * np.sin(phi)
            gain *= 1 - p["shadow"] / (1 + np.exp(-np.clip(dist / edge, -50, 50)))
        if p["glare"]:
            sig = rng.uniform(0.12, 0.22) * side_px
            light_add += p["glare"] * np.exp(-((xx - spot[0]) ** 2 + (yy - spot[1]) ** 2) / (2 * sig * sig))
        if p["marks"]:
            _strokes(rng, marks, s, n, p["marks"], side_px / n, f, pp)
        codes.append(Code(text, q.version, q.error, corners, p["module"]))
        drawn.append(dict(version=q.version, error=q.error, mode=q.mode, modules=n, light=round(float(light), 1),
                          dark=round(float(dark), 1), occluder=occ and [round(float(x), 2) for x in occ]))
    g = scene * gain + light_add
    if p["marks"]:
        g = np.where(marks > 0, rng.uniform(240, 255), g).astype(np.float32)   # white ink: lit as it is, not as paper
    g = cv2.GaussianBlur(g, (0, 0), p["blur"])
    if p["motion"]:
        g = cv2.filter2D(g, -1, _motion_kernel(p["motion"], rng.uniform(0, np.pi)), borderType=cv2.BORDER_REFLECT)
    g += rng.normal(0, p["noise"], g.shape).astype(np.float32)
    grey = np.clip(np.round(g), 0, 255).astype(np.uint8)
    jpeg = b""
    if p["jpeg"]:
        _, buf = cv2.imencode(".jpg", grey, [cv2.IMWRITE_JPEG_QUALITY, int(p["jpeg"])])
        jpeg = buf.tobytes()
        grey = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    params = {k: (round(v, 3) if isinstance(v, float) else v) for k, v in p.items()}
    params["codes"] = drawn
    return Frame(grey, codes, params, jpeg)


def _strokes(rng, mask, s: Surface, n: int, k: int, module_px: float, f, pp):
    """k pen strokes along the sides of a code of n modules, 0.5-3 modules out from it (over the quiet
    zone, some touching the finders), 0.7-1.5 modules wide, drawn into mask (uint8, frame px)."""
    for side in rng.permutation(4)[:k] if k <= 4 else rng.integers(0, 4, k):
        d = rng.uniform(0.5, 3.0)
        t = np.linspace(-1.5, n + 1.5, 24)
        wob = rng.normal(0, 0.15, len(t)).cumsum() * 0.3     # a hand-drawn line wanders
        u, v = {0: (t, -d + wob), 1: (n + d + wob, t), 2: (t, n + d + wob), 3: (-d + wob, t)}[int(side)]
        pts = project(s.point(u, v), f, pp)
        width = max(1, int(round(rng.uniform(0.7, 1.5) * module_px)))
        cv2.polylines(mask, [np.round(pts).astype(np.int32).reshape(-1, 1, 2)], False, 255, width, cv2.LINE_AA)


# ------------------------------------------------------------------ a set

def write_set(out, per_bin: int = 16, seed: int = 0, size=(640, 480), factors=None, log=print) -> Path:
    """Generate every bin of `factors` (default all) into out/: manifest.csv, images, frames.jsonl."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    factors = list(factors or BINS)
    unknown = [x for x in factors if x not in BINS]
    if unknown:
        raise ValueError(f"unknown factor(s) {unknown}; known: {', '.join(BINS)}")
    rows, details = [], []
    for factor in factors:
        (out / factor).mkdir(exist_ok=True)
        for label, over in BINS[factor]:
            for i in range(per_bin):
                fr = make_frame(factor, label, i, seed, size, over)
                name = f"{factor}/{_slug(label)}_{i:03d}." + ("jpg" if fr.jpeg else "png")
                if fr.jpeg:
                    (out / name).write_bytes(fr.jpeg)
                else:
                    cv2.imwrite(str(out / name), fr.grey)
                corners = [[[round(float(x), 3), round(float(y), 3)] for x, y in c.corners] for c in fr.codes]
                rows.append([name, len(fr.codes), json.dumps([c.text for c in fr.codes]), json.dumps(corners),
                             factor, notes_of(factor, label)])
                details.append(json.dumps({"file": name, "seed": seed, "size": f"{size[0]}x{size[1]}", "index": i,
                                           **fr.params}))
            log(f"{notes_of(factor, label)}: {per_bin} frames")
    with open(out / "manifest.csv", "w", newline="", encoding="utf-8") as fh:
        wr = csv.writer(fh)
        wr.writerow(["file", "n_codes", "expected_texts", "corners", "category", "notes"])
        wr.writerows(rows)
    (out / "frames.jsonl").write_text("\n".join(details) + "\n", encoding="utf-8")
    return out


def parse_size(text: str):
    """'640x480' -> (640, 480); argparse type, so a bad value is a usage error."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, e.g. 640x480, not {text!r}") from None
    if w < 160 or h < 120:
        raise argparse.ArgumentTypeError(f"size {text!r} is too small for a code on a card (at least 160x120)")
    return w, h


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/hardcases", help="set folder (default: %(default)s)")
    ap.add_argument("--per-bin", type=int, default=16, help="frames per factor bin (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="640x480", type=parse_size, help="frame WxH (default: %(default)s)")
    ap.add_argument("--factors", default="", help=f"comma list of {', '.join(BINS)} (default: all)")
    a = ap.parse_args(argv)
    factors = [x for x in a.factors.split(",") if x] or None
    if factors and set(factors) - set(BINS):
        ap.error(f"unknown factor(s) {sorted(set(factors) - set(BINS))}; known: {', '.join(BINS)}")
    out = write_set(a.out, a.per_bin, a.seed, a.size, factors)
    print(f"wrote {out}/manifest.csv")


if __name__ == "__main__":
    main()
