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

from bench import synth

# factor -> [(bin label, parameter overrides)]; defaults in _params (module 3-4 px, tilt <= 20 deg, mild blur)
BINS = {
    "nominal": [("", {})],
    "module": [(f"px={m}", {"module": m}) for m in (1.2, 1.5, 2.0, 2.5, 3.0, 4.0)],
    "blur": [(f"sigma={s}", {"blur": s}) for s in (1.0, 1.5, 2.0, 2.5)],
    "motion": [(f"length={n}", {"motion": n}) for n in (3, 5, 7, 10)],
    "tilt": [(f"deg={t}", {"tilt": t}) for t in (30, 45, 55, 62, 70)],
    "cylinder": [(f"arc={a}", {"arc": a}) for a in (30, 60, 90, 135)],
    "jpeg": [(f"quality={q}", {"jpeg": q}) for q in (90, 50, 30, 20)],
    "contrast": [(f"levels={c}", {"contrast": c}) for c in (40, 25, 15, 10)],
    "glare": [(f"peak={p}", {"glare": p}) for p in (100, 200, 300)],
    "shadow": [(f"depth={d}", {"shadow": d, "n_codes": 1}) for d in (0.5, 0.7, 0.85)],  # one edge per frame
    "inverted": [(f"px={m}", {"inverted": True, "module": m}) for m in (2.0, 3.0, 4.0)],
    "occlusion": [(f"area={a}", {"occlude": a}) for a in (0.05, 0.1, 0.2)] + [("finder", {"occlude": "finder"})],
    "combo": [("px=2 sigma=1", {"module": 2.0, "blur": 1.0}),
              ("inverted px=2 sigma=0.8", {"inverted": True, "module": 2.0, "blur": 0.8}),
              ("deg=50 quality=40", {"tilt": 50, "jpeg": 40}),
              ("levels=25 depth=0.6", {"contrast": 25, "shadow": 0.6, "n_codes": 1}),
              ("arc=90 length=5", {"arc": 90, "motion": 5})],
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
             inverted=False, occlude=None, noise=float(rng.uniform(1.5, 4.0)), n_codes=1 + int(rng.random() < 0.4))
    p.update(over)
    return p


@lru_cache(maxsize=None)
def _capacity(version: int, error: str, mode: str) -> int:
    """Most characters of the mode's alphabet that fit the version (binary search over segno)."""
    lo, hi = 1, 7100
    while lo < hi:
        mid = (lo + hi + 1) // 2
        try:
            segno.make_qr(ALPHABETS[mode][-1] * mid, version=version, error=error, mode=mode, boost_error=False)
            lo = mid
        except segno.DataOverflowError:
            hi = mid - 1
    return lo


def _symbol(rng, vmax: int, error: str):
    version = int(rng.integers(1, vmax + 1))
    mode = str(rng.choice(list(ALPHABETS)))
    cap = _capacity(version, error, mode)
    chars = ALPHABETS[mode]
    text = "".join(chars[int(k)] for k in rng.integers(0, len(chars), int(rng.integers(max(1, cap // 3), cap + 1))))
    q = segno.make_qr(text, version=version, error=error, mode=mode, boost_error=False)
    return text, q, np.array(q.matrix, dtype=np.float32)


# ------------------------------------------------------------------ geometry (pinhole camera at the origin, +Z)

class Surface:
    """The card in 3-D: module coordinates (u, v) (0..n over the symbol, u right, v down) <-> camera rays."""

    def __init__(self, centre, e1, e2, n_mod, m, arc_deg):
        self.c, self.e1, self.e2, self.n, self.m = centre, e1, e2, n_mod, m
        self.nrm = -np.cross(e1, e2)  # towards the camera
        self.r = (n_mod * m) / np.radians(arc_deg) if arc_deg else None  # cylinder radius, axis along e2

    def point(self, u, v):
        du, dv = (np.asarray(u, float) - self.n / 2) * self.m, (np.asarray(v, float) - self.n / 2) * self.m
        if self.r is None:
            return self.c + du[..., None] * self.e1 + dv[..., None] * self.e2
        th = du / self.r
        return (self.c + (self.r * np.sin(th))[..., None] * self.e1 + (self.r * (np.cos(th) - 1))[..., None] * self.nrm
                + dv[..., None] * self.e2)

    def uv(self, d):
        """Module coordinates where rays d (..., 3) first hit the surface; NaN where they miss."""
        if self.r is None:
            t = (self.c @ self.nrm) / (d @ self.nrm)
            q = t[..., None] * d - self.c
            return self.n / 2 + (q @ self.e1) / self.m, self.n / 2 + (q @ self.e2) / self.m
        a = self.c - self.r * self.nrm  # a point on the axis
        o = -a - (-a @ self.e2) * self.e2
        dp = d - (d @ self.e2)[..., None] * self.e2
        qa, qb, qc = np.einsum("...i,...i", dp, dp), 2 * (dp @ o), o @ o - self.r ** 2
        disc = qb * qb - 4 * qa * qc
        t = (-qb - np.sqrt(np.where(disc >= 0, disc, np.nan))) / (2 * qa)
        q = t[..., None] * d - a
        th = np.arctan2(q @ self.e1, q @ self.nrm)
        return self.n / 2 + th * self.r / self.m, self.n / 2 + (q @ self.e2) / self.m


def _project(p, f, pp):
    return np.stack([f * p[..., 0] / p[..., 2] + pp[0], f * p[..., 1] / p[..., 2] + pp[1]], -1)


def _outline(s: Surface, box, k=24):
    """Frame points along the card's border (sampled: curved on a cylinder)."""
    u0, v0, u1, v1 = box
    t = np.linspace(0, 1, k)
    us = np.concatenate([u0 + (u1 - u0) * t, np.full(k, u1), u1 - (u1 - u0) * t, np.full(k, u0)])
    vs = np.concatenate([np.full(k, v0), v0 + (v1 - v0) * t, np.full(k, v1), v1 - (v1 - v0) * t])
    return s.point(us, vs)


def _basis(rng, tilt_deg):
    a = rng.uniform(0, 2 * np.pi)
    e1, e2 = np.array([np.cos(a), np.sin(a), 0.0]), np.array([-np.sin(a), np.cos(a), 0.0])
    b = rng.uniform(0, np.pi)
    k, t = np.array([np.cos(b), np.sin(b), 0.0]), np.radians(tilt_deg)

    def rot(v):  # Rodrigues about the in-plane axis k
        return v * np.cos(t) + np.cross(k, v) * np.sin(t) + k * (k @ v) * (1 - np.cos(t))
    return rot(e1), rot(e2)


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
            e1, e2 = _basis(rng, p["tilt"])
            for _ in range(40):
                centre = np.array([rng.uniform(0.1, 0.9) * w - pp[0], rng.uniform(0.1, 0.9) * h - pp[1], f])
                s = Surface(centre, e1, e2, n, p["module"], p["arc"])
                pts = _outline(s, box)
                if np.any(pts[:, 2] <= 1):
                    continue
                poly = _project(pts, f, pp)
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
        r = rng.uniform(4.0, 5.0)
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
    d = np.stack([np.broadcast_to(xs, shape), np.broadcast_to(ys, shape), np.ones(shape)], -1)
    with np.errstate(invalid="ignore"):
        u, v = s.uv(d)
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
    light_add = np.zeros_like(scene)
    codes, drawn = [], []
    for text, q, mat, s, lo, hi, box in _layout(rng, p, w, h, f, pp):
        n = mat.shape[0]
        corners = _project(s.point(np.array([0, n, n, 0]), np.array([0, 0, n, n])), f, pp)
        ctr = _project(s.point(np.array(n / 2), np.array(n / 2)), f, pp)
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
        spot = _project(s.point(np.array(n / 2 + rng.uniform(-n / 4, n / 4)),
                                np.array(n / 2 + rng.uniform(-n / 4, n / 4))), f, pp)
        if p["shadow"]:
            phi, edge = rng.uniform(0, 2 * np.pi), rng.uniform(0.8, 2.5)
            dist = (xx - spot[0]) * np.cos(phi) + (yy - spot[1]) * np.sin(phi)
            gain *= 1 - p["shadow"] / (1 + np.exp(-np.clip(dist / edge, -50, 50)))
        if p["glare"]:
            sig = rng.uniform(0.12, 0.22) * side_px
            light_add += p["glare"] * np.exp(-((xx - spot[0]) ** 2 + (yy - spot[1]) ** 2) / (2 * sig * sig))
        codes.append(Code(text, q.version, q.error, corners, p["module"]))
        drawn.append(dict(version=q.version, error=q.error, mode=q.mode, modules=n, light=round(float(light), 1),
                          dark=round(float(dark), 1), occluder=occ and [round(float(x), 2) for x in occ]))
    g = scene * gain + light_add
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
                details.append(json.dumps({"file": name, "seed": seed, "index": i, **fr.params}))
            log(f"{notes_of(factor, label)}: {per_bin} frames")
    with open(out / "manifest.csv", "w", newline="", encoding="utf-8") as fh:
        wr = csv.writer(fh)
        wr.writerow(["file", "n_codes", "expected_texts", "corners", "category", "notes"])
        wr.writerows(rows)
    (out / "frames.jsonl").write_text("\n".join(details) + "\n", encoding="utf-8")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/hardcases", help="set folder (default: %(default)s)")
    ap.add_argument("--per-bin", type=int, default=16, help="frames per factor bin (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="640x480", help="frame WxH (default: %(default)s)")
    ap.add_argument("--factors", default="", help=f"comma list of {', '.join(BINS)} (default: all)")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.lower().split("x"))
    out = write_set(a.out, a.per_bin, a.seed, (w, h), [x for x in a.factors.split(",") if x] or None)
    print(f"wrote {out}/manifest.csv")


if __name__ == "__main__":
    main()
