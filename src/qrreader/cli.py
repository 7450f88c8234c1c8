"""The `qrreader` command: read QR codes from image files, folders (recursive) and videos."""
from __future__ import annotations

import argparse
import contextlib
import json
import logging
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from .options import EFFORTS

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


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="qrreader", description=__doc__)
    ap.add_argument("paths", nargs="+", metavar="PATH", help="image files, folders (recursive) or videos")
    ap.add_argument("--backend", choices=("auto", "cpu", "opencl", "numpy"), default="auto")
    ap.add_argument("--device", default=None, help="OpenCL device: gpu, cpu, P:D or a name substring")
    ap.add_argument("--window", type=int, default=None, help="threshold window in px (odd); default scales with the image")
    ap.add_argument("-C", type=int, default=10, help="threshold offset in grey levels (default 10)")
    ap.add_argument("--effort", choices=tuple(EFFORTS), default="thorough",
                    help="fast | balanced | thorough (default: a folder of photos wants every code)")
    ap.add_argument("--deadline-ms", type=float, default=None,
                    help="per image: no new pass or ZBar call after this many ms (default: the effort's)")
    ap.add_argument("--decoder", choices=("grid", "zbar"), default="grid",
                    help="grid: sampled grids by the grid decoder, crops by ZBar (default); zbar: all by ZBar")
    ap.add_argument("--track", action="store_true",
                    help="videos: each frame reads the previous frame's codes first at their corners "
                         "(qrreader.tracking); forgotten at each new file")
    ap.add_argument("--json", action="store_true", help="one JSON line per image (per frame for videos)")
    ap.add_argument("-j", "--jobs", type=int, default=_cores(),
                    help="worker processes for several files, each with its own Reader; output in the same order "
                         "as with 1 (default: the number of cores, here %(default)s)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--camera-info", type=Path, metavar="FILE.yaml",
                    help="ROS camera_info YAML (camera_calibration's format): print each code's pose")
    ap.add_argument("--code-size", type=float, metavar="METRES",
                    help="side of the codes (outer corners, without the quiet zone), for --camera-info")
    ap.add_argument("--rectified", action="store_true",
                    help="the images are rectified: use the YAML's projection matrix, no distortion")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error("--jobs must be at least 1")
    pose = None
    if args.camera_info is not None or args.code_size is not None:
        from .pose import CameraModel
        if args.camera_info is None or not (args.code_size or 0) > 0:
            ap.error("poses need both --camera-info FILE.yaml and --code-size METRES (> 0)")
        try:
            pose = (CameraModel.from_yaml(args.camera_info, rectified=args.rectified), args.code_size)
        except ValueError as exc:
            print(f"qrreader: {exc}", file=sys.stderr)
            return 2
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if hasattr(cv2, "setLogLevel"):
        cv2.setLogLevel(0)  # silent: we report unreadable files ourselves

    from . import Reader, warm_up
    from .errors import QRReaderError
    reader_kwargs = dict(effort=args.effort, backend=args.backend, device=args.device, window=args.window, C=args.C,
                         decoder=args.decoder)
    if args.deadline_ms is not None:
        reader_kwargs["deadline_ms"] = args.deadline_ms
    if args.track:
        reader_kwargs["track"] = True
    try:
        reader = Reader(**reader_kwargs)  # also checks the options before any worker starts
    except (QRReaderError, ValueError) as exc:
        print(f"qrreader: {exc}", file=sys.stderr)
        return 2
    warm_up(reader)                       # the compiled stages before the first file's time is taken

    files = list(expand(args.paths))
    bar = None
    if not args.no_progress and len(files) > 1 and sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=len(files), unit="file", file=sys.stderr)
    jobs = min(args.jobs, len(files))
    failed = 0
    with contextlib.ExitStack() as stack:
        if jobs > 1:
            # spawn, not fork: a forked child would share this process's OpenCL context (test_cli.py::test_jobs_*)
            pool = stack.enter_context(mp.get_context("spawn").Pool(jobs, _worker_init, (reader_kwargs, pose)))
            results = pool.imap(_read_file, files)   # ordered: the output of --jobs 1
        else:
            results = (_read_file(path, reader, lambda i, c, ms, p: _print(path, i, c, ms, args.json, p), pose)
                       for path in files)
        for path, (done, error) in zip(files, results):
            if jobs > 1:
                if isinstance(error, _SetUpError):
                    print(f"qrreader: {error}", file=sys.stderr)
                    return 2
                for index, codes, ms, poses in done:
                    _print(path, index, codes, ms, args.json, poses)
            if error is not None:
                failed += 1
                msg = f"qrreader: {path}: {error}"
                (bar.write(msg, file=sys.stderr) if bar else print(msg, file=sys.stderr))
            if bar:
                bar.update(1)
    if bar:
        bar.close()
    return 1 if failed else 0


class _SetUpError(str):
    """A worker's Reader could not be made (the parent's could): the run stops with exit code 2."""


_worker_reader = None
_worker_pose = None


def _worker_init(reader_kwargs, pose=None):
    global _worker_reader, _worker_pose
    _worker_pose = pose
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if hasattr(cv2, "setLogLevel"):
        cv2.setLogLevel(0)
    from . import Reader, warm_up
    try:
        _worker_reader = Reader(**reader_kwargs)
        warm_up(_worker_reader)
    except Exception as exc:  # noqa: BLE001 - reported by the parent, which then stops
        _worker_reader = _SetUpError(exc)


def _read_file(path, reader=None, emit=None, pose=None):
    """([(frame index or None, codes, ms, poses or None), ...], error message or None) of one file; emit(index,
    codes, ms, poses) is called per frame as it is read (in-process), else the frames are returned (worker
    process). pose: (CameraModel, code side in m) for poses, else None."""
    from .errors import QRReaderError
    if reader is None:
        reader, pose = _worker_reader, _worker_pose
    if isinstance(reader, _SetUpError):
        return [], reader
    done = []
    reader.forget()            # --track: a new file is a new stream
    try:
        for index, img in frames(path):
            t = time.perf_counter()
            codes = reader.decode(img)
            ms = 1e3 * (time.perf_counter() - t)
            poses = _poses(codes, img, pose[0], pose[1], path) if pose is not None else None
            if emit:
                emit(index, codes, ms, poses)
            else:
                done.append((index, codes, ms, poses))
    except (OSError, QRReaderError) as exc:
        return done, str(exc)
    return done, None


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
