"""Manifest discovery and parsing, image loading (for bench/quality.py).

A set is a folder with a ``manifest.csv`` (columns ``file, n_codes, expected_texts, corners, category, notes``).
``find_sets(path)`` accepts a folder holding a manifest.csv itself, or folders with one one level below (or both).
"""
from __future__ import annotations

import csv
import fnmatch
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import cv2
import numpy as np

from bench.scoring import Truth

TARGET_FORMATS = {"QRCode", "QR", "QRCodeModel2", "QRCodeModel1"}
_FORMAT_RE = re.compile(r"format\s*=\s*([A-Za-z0-9_]+)")
# the BoofCV decoding images carry this note: compare after dropping \r and one trailing \n
_BOOFCV_RULE_RE = re.compile(r"removing \\r and one trailing \\n|removing \r and one trailing \n")


@dataclass
class Item:
    set_name: str
    set_dir: Path
    file: str
    category: str
    truth: Truth
    notes: str = ""
    fmt: str = "QRCode"
    row: int = 0

    @property
    def path(self) -> Path:
        return self.set_dir / self.file

    @property
    def targeted(self) -> bool:
        return self.fmt in TARGET_FORMATS

    @property
    def group(self) -> str:
        """Category used in the tables: symbologies qrreader does not target get their own, flagged group."""
        return self.category if self.targeted else f"{self.category} [{self.fmt}]"

    @property
    def kind(self) -> str:
        """'corners' (BoofCV rule), 'text' (zxing rule) or 'empty' (no code may be reported)."""
        if self.truth.corners:
            return "corners"
        return "text" if self.truth.n_codes > 0 else "empty"


@dataclass
class DataSet:
    name: str
    dir: Path
    items: List[Item] = field(default_factory=list)
    problems: List[str] = field(default_factory=list)


def find_sets(root) -> List[Tuple[str, Path]]:
    """(name, folder) of every set under root: root/manifest.csv and root/*/manifest.csv."""
    root = Path(root)
    out = []
    if (root / "manifest.csv").is_file():
        out.append((root.resolve().name, root))
    if root.is_dir():
        for d in sorted(p for p in root.iterdir() if p.is_dir()):
            if (d / "manifest.csv").is_file():
                out.append((d.name, d))
    return out


def _json_field(value: str, what: str):
    value = (value or "").strip()
    if not value:
        return None
    try:
        return json.loads(value)
    except json.JSONDecodeError as e:
        raise ValueError(f"{what} is not JSON ({e.msg})") from None


def parse_row(row: Dict[str, str], set_name: str, set_dir: Path, lineno: int = 0, text_rule: str = "auto") -> Item:
    """One manifest row -> Item; raises ValueError with a reason for a malformed row."""
    file = (row.get("file") or "").strip()
    if not file:
        raise ValueError("empty 'file'")
    texts = _json_field(row.get("expected_texts"), "expected_texts") or []
    if not isinstance(texts, list) or not all(isinstance(t, str) for t in texts):
        raise ValueError("expected_texts must be a JSON list of strings")
    corners_raw = _json_field(row.get("corners"), "corners")
    corners = None
    if corners_raw:
        corners = []
        for k, c in enumerate(corners_raw):
            a = np.asarray(c, dtype=np.float64)
            if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 3:
                raise ValueError(f"corners[{k}] must be a list of >= 3 [x, y] points, got shape {a.shape}")
            corners.append(a)
    n_raw = (row.get("n_codes") or "").strip()
    if n_raw:
        try:
            n_codes = int(n_raw)
        except ValueError:
            raise ValueError(f"n_codes is not an integer: {n_raw!r}") from None
    else:
        n_codes = len(corners) if corners else len(texts)
    notes = row.get("notes") or ""
    m = _FORMAT_RE.search(notes)
    fmt = m.group(1) if m else "QRCode"
    if text_rule == "auto":
        text_rule = "boofcv" if _BOOFCV_RULE_RE.search(notes) else "exact"
    category = (row.get("category") or "").strip() or "(none)"
    truth = Truth(n_codes=n_codes, texts=texts, corners=corners, text_rule=text_rule)
    return Item(set_name, set_dir, file, category, truth, notes, fmt, lineno)


def read_manifest(set_name: str, set_dir, text_rule: str = "auto") -> DataSet:
    set_dir = Path(set_dir)
    ds = DataSet(set_name, set_dir)
    with open(set_dir / "manifest.csv", newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        missing = {"file"} - set(reader.fieldnames or [])
        if missing:
            ds.problems.append(f"{set_name}/manifest.csv: no column {sorted(missing)}")
            return ds
        for lineno, row in enumerate(reader, start=2):
            try:
                ds.items.append(parse_row(row, set_name, set_dir, lineno, text_rule))
            except ValueError as e:
                ds.problems.append(f"{set_name}/manifest.csv line {lineno}: {e}; row skipped")
    return ds


def load_sets(roots, set_patterns, text_rule, log) -> List[DataSet]:
    """The sets under each root whose names match one of set_patterns (globs; all when empty), each folder once;
    log(message) gets the manifests' problems."""
    sets = []
    seen = set()
    for root in roots:
        found = find_sets(root)
        if not found:
            log(f"warning: no manifest.csv in {root} or its sub-folders")
        for name, d in found:
            if set_patterns and not any(fnmatch.fnmatch(name, p) for p in set_patterns):
                continue
            key = str(Path(d).resolve())
            if key in seen:
                continue
            seen.add(key)
            ds = read_manifest(name, d, text_rule)
            for p in ds.problems:
                log("manifest: " + p)
            sets.append(ds)
    return sets


def subsample(items: List[Item], limit: Optional[int]) -> List[Item]:
    """First `limit` items taken round-robin over the categories (so a quick run still covers every category)."""
    if not limit or limit >= len(items):
        return list(items)
    by_cat: Dict[str, List[Item]] = {}
    for it in items:
        by_cat.setdefault(it.group, []).append(it)
    queues = [list(v) for v in by_cat.values()]
    out: List[Item] = []
    while len(out) < limit:
        for q in queues:
            if q and len(out) < limit:
                out.append(q.pop(0))
    order = {id(it): k for k, it in enumerate(items)}
    return sorted(out, key=lambda it: order[id(it)])


def load_grey(path) -> np.ndarray:
    """HxW uint8, stored-pixel frame (EXIF orientation NOT applied). Raises OSError when unreadable."""
    path = str(path)
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE | cv2.IMREAD_IGNORE_ORIENTATION)
    if img is None:
        try:  # formats this OpenCV build lacks: Pillow (never applies EXIF orientation by itself)
            from PIL import Image
            with Image.open(path) as im:
                img = np.asarray(im.convert("L"))
        except Exception as e:  # noqa: BLE001 - any decoder failure means "unreadable"
            raise OSError(f"cannot read image {path}: {e}") from None
    if img is None or img.ndim != 2 or img.size == 0:
        raise OSError(f"cannot read image {path}")
    return np.ascontiguousarray(img)


def rotate(img: np.ndarray, degrees: int) -> np.ndarray:
    codes = {90: cv2.ROTATE_90_CLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_COUNTERCLOCKWISE}
    if degrees % 360 == 0:
        return img
    return np.ascontiguousarray(cv2.rotate(img, codes[degrees % 360]))


def parse_size(text: str) -> Optional[Tuple[int, int]]:
    """'1920x1080' -> (1920, 1080); 'native' -> None. Raises ValueError otherwise."""
    text = text.strip().lower()
    if text == "native":
        return None
    w, sep, h = text.partition("x")
    if not sep or not w.isdigit() or not h.isdigit() or int(w) < 1 or int(h) < 1:
        raise ValueError(f"size must be WxH or 'native', got {text!r}")
    return int(w), int(h)


def fit(img: np.ndarray, size: Optional[Tuple[int, int]]) -> Tuple[np.ndarray, float, float]:
    """img scaled down (cv2.INTER_AREA, never up) to fit a WxH camera frame in either orientation (the long side
    within max(W, H), the short within min(W, H)), as a camera of that resolution would see the scene; returns
    (image, sx, sy), the factors that map label coordinates. size None: the image as it is."""
    h, w = img.shape[:2]
    if size is None:
        return img, 1.0, 1.0
    s = min(1.0, max(size) / max(w, h), min(size) / min(w, h))
    if s >= 1.0:
        return img, 1.0, 1.0
    nw, nh = max(1, round(w * s)), max(1, round(h * s))
    return np.ascontiguousarray(cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA)), nw / w, nh / h


def scale_truth(truth: Truth, sx: float, sy: float) -> Truth:
    """The truth of a scaled image: corner labels scaled alike (texts unchanged)."""
    if not truth.corners or (sx == 1.0 and sy == 1.0):
        return truth
    corners = [np.asarray(c, np.float64) * (sx, sy) for c in truth.corners]
    return Truth(truth.n_codes, list(truth.texts), corners, truth.text_rule)
