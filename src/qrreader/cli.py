"""The `qrreader` command: read QR codes from image files, folders (recursive) and videos."""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

IMAGE_EXT = {".png", ".jpg", ".jpeg", ".webp", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".pbm", ".gif", ".jp2"}
VIDEO_EXT = {".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v", ".mpg", ".mpeg"}


def load_image(path) -> np.ndarray:
    """Image in its stored pixel frame (EXIF orientation not applied), BGR or grey uint8.
    Raises OSError when the file cannot be read as an image."""
    data = np.fromfile(str(path), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION) if data.size else None
    if img is None:
        img = _load_with_pillow(path)
    if img is None:
        raise OSError(f"cannot read {path} as an image")
    return img


def _load_with_pillow(path):
    """Pillow reads some files OpenCV refuses (e.g. tiny WebP images); no EXIF transpose here either."""
    try:
        from PIL import Image
        with Image.open(path) as im:
            rgb = np.asarray(im.convert("RGB"))
    except Exception:
        return None
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)


def expand(paths):
    """Files to read: folders are walked recursively (images and videos, sorted)."""
    for p in paths:
        p = Path(p)
        if p.is_dir():
            for root, dirs, files in os.walk(p):
                dirs.sort()
                for f in sorted(files):
                    if Path(f).suffix.lower() in IMAGE_EXT | VIDEO_EXT:
                        yield Path(root) / f
        else:
            yield p


def frames(path: Path):
    """(frame index or None, image) of a file: one for an image, every frame for a video."""
    if path.suffix.lower() in VIDEO_EXT:
        cap = cv2.VideoCapture(str(path))
        if not cap.isOpened():
            raise OSError(f"cannot open {path} as a video")
        i = 0
        try:
            while True:
                ok, frame = cap.read()
                if not ok:
                    break
                yield i, frame
                i += 1
        finally:
            cap.release()
        if i == 0:
            raise OSError(f"no frames could be read from {path}")
    else:
        yield None, load_image(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="qrreader", description=__doc__)
    ap.add_argument("paths", nargs="+", metavar="PATH", help="image files, folders (recursive) or videos")
    ap.add_argument("--backend", choices=("auto", "opencl", "numpy"), default="auto")
    ap.add_argument("--device", default=None, help="OpenCL device: gpu, cpu, P:D or a name substring")
    ap.add_argument("--window", type=int, default=None, help="threshold window in px (odd); default scales with the image")
    ap.add_argument("-C", type=int, default=10, help="threshold offset in grey levels (default 10)")
    ap.add_argument("--json", action="store_true", help="one JSON line per image (per frame for videos)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--camera-info", type=Path, metavar="FILE.yaml",
                    help="ROS camera_info YAML (camera_calibration's format): print each code's pose")
    ap.add_argument("--code-size", type=float, metavar="METRES",
                    help="side of the codes (outer corners, without the quiet zone), for --camera-info")
    ap.add_argument("--rectified", action="store_true",
                    help="the images are rectified: use the YAML's projection matrix, no distortion")
    args = ap.parse_args(argv)
    camera = None
    if args.camera_info is not None or args.code_size is not None:
        from .pose import CameraModel
        if args.camera_info is None or not (args.code_size or 0) > 0:
            ap.error("poses need both --camera-info FILE.yaml and --code-size METRES (> 0)")
        try:
            camera = CameraModel.from_yaml(args.camera_info, rectified=args.rectified)
        except ValueError as exc:
            print(f"qrreader: {exc}", file=sys.stderr)
            return 2
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if hasattr(cv2, "setLogLevel"):
        cv2.setLogLevel(0)  # silent: we report unreadable files ourselves

    from . import Reader
    from .errors import QRReaderError
    try:
        reader = Reader(backend=args.backend, device=args.device, window=args.window, C=args.C)
    except (QRReaderError, ValueError) as exc:
        print(f"qrreader: {exc}", file=sys.stderr)
        return 2

    files = list(expand(args.paths))
    bar = None
    if not args.no_progress and len(files) > 1 and sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=len(files), unit="file", file=sys.stderr)
    failed = 0
    for path in files:
        try:
            for index, img in frames(path):
                t = time.perf_counter()
                codes = reader.decode(img)
                ms = 1e3 * (time.perf_counter() - t)
                poses = _poses(codes, img, camera, args.code_size, path) if camera is not None else None
                _print(path, index, codes, ms, args.json, poses)
        except (OSError, QRReaderError) as exc:
            failed += 1
            msg = f"qrreader: {path}: {exc}"
            (bar.write(msg, file=sys.stderr) if bar else print(msg, file=sys.stderr))
        if bar:
            bar.update(1)
    if bar:
        bar.close()
    return 1 if failed else 0


def _poses(codes, img, camera, side, path):
    """Per code its pose (qrreader.pose) or None; none at all for an image of another size than the
    camera_info's (said once per file)."""
    from .pose import code_pose
    if not camera.fits(img.shape[1], img.shape[0]):
        print(f"qrreader: {path}: {img.shape[1]}x{img.shape[0]} but the camera_info is for "
              f"{camera.width}x{camera.height}: no poses", file=sys.stderr)
        return [None] * len(codes)
    return [code_pose(c, side, camera, img) for c in codes]


def _print(path, index, codes, ms, as_json, poses=None):
    if as_json:
        rec = {"file": str(path)}
        if index is not None:
            rec["frame"] = index
        rec["codes"] = [c.to_dict() for c in codes]
        if poses is not None:
            from .pose import pose_dict
            for d, p in zip(rec["codes"], poses):
                d["pose"] = pose_dict(p) if p is not None else None
        rec["ms"] = round(ms, 2)
        print(json.dumps(rec, ensure_ascii=False), flush=True)
        return
    where = f"{path}" if index is None else f"{path}#{index}"
    for i, c in enumerate(codes):
        pts = " ".join(f"{x:.1f},{y:.1f}" for x, y in c.corners)
        flags = "".join([" inverted" if c.inverted else "", " mirrored" if c.mirrored else ""])
        pose = ""
        if poses is not None:
            p = poses[i]
            pose = " pose: no fit" if p is None else (
                " pose: xyz " + ",".join(f"{v:.4f}" for v in p.tvec) + " m, quaternion xyzw "
                + ",".join(f"{v:.4f}" for v in p.quaternion))
        print(f"{where}: {c.text!r} [{pts}]{flags}{pose}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
