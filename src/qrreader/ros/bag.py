"""qrreader-make-bag: write a ROS 1 bag of camera frames from image files, folders of images or videos.

Uses the PyPI `rosbags` package, so it needs no ROS installation and no master. Frames become
sensor_msgs/Image (bgr8, or mono8 with --mono) or, with --compressed, sensor_msgs/CompressedImage on
TOPIC/compressed; header stamps are START + i / RATE, START = now unless given (stamps from 1970 make
latency figures meaningless without sim time), and --loop N repeats the inputs N times.

    qrreader-make-bag IMAGES_OR_VIDEOS... -o out.bag [--rate 10] [--start SECONDS] [--loop N]
                      [--topic /camera/image_raw] [--frame-id camera] [--mono] [--compressed [--format jpeg|png]]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import numpy as np
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm", ".tif", ".tiff", ".webp"}
VIDEO_SUFFIXES = {".mp4", ".avi", ".mkv", ".mov", ".webm", ".mpg", ".mpeg", ".m4v"}

_TYPES = get_typestore(Stores.ROS1_NOETIC)
_Header = _TYPES.types["std_msgs/msg/Header"]
_Time = _TYPES.types["builtin_interfaces/msg/Time"]
_Image = _TYPES.types["sensor_msgs/msg/Image"]
_Compressed = _TYPES.types["sensor_msgs/msg/CompressedImage"]


def read_frames(paths: Iterable[Path]) -> Iterator[tuple[str, np.ndarray]]:
    """(name, BGR uint8 frame) for every image (a folder: its images, sorted by name) and video frame."""
    for path in paths:
        path = Path(path)
        if path.is_dir():
            yield from read_frames(sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES))
        elif path.suffix.lower() in VIDEO_SUFFIXES:
            cap = cv2.VideoCapture(str(path))
            if not cap.isOpened():
                raise SystemExit(f"cannot open video {path}")
            i = 0
            while True:
                ok, frame = cap.read()
                if not ok:
                    break
                yield f"{path}#{i}", frame
                i += 1
            cap.release()
        else:
            # Stored pixels as they are: EXIF orientation would move the codes away from the ground truth.
            frame = cv2.imread(str(path), cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION)
            if frame is None:
                raise SystemExit(f"cannot read image {path}")
            yield str(path), frame


def stamp_of(index: int, rate: float, start: float) -> tuple[int, int]:
    ns = round(start * 1e9) + round(index * 1e9 / rate)
    return ns // 1_000_000_000, ns % 1_000_000_000


def image_msg(frame: np.ndarray, secs: int, nsecs: int, frame_id: str, seq: int = 0):
    """sensor_msgs/Image: mono8 for a 2-D array, bgr8 for HxWx3 uint8."""
    frame = np.ascontiguousarray(frame, dtype=np.uint8)
    if frame.ndim == 2:
        encoding, channels = "mono8", 1
    elif frame.ndim == 3 and frame.shape[2] == 3:
        encoding, channels = "bgr8", 3
    else:
        raise ValueError(f"need HxW or HxWx3 uint8, got shape {frame.shape}")
    h, w = frame.shape[:2]
    return _Image(header=_Header(seq=seq, stamp=_Time(sec=secs, nanosec=nsecs), frame_id=frame_id),
                  height=h, width=w, encoding=encoding, is_bigendian=0, step=w * channels,
                  data=frame.reshape(-1))


def compressed_msg(frame: np.ndarray, secs: int, nsecs: int, frame_id: str, fmt: str = "jpeg",
                   seq: int = 0):
    ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else "." + fmt, frame)
    if not ok:
        raise ValueError(f"cannot encode a frame as {fmt}")
    return _Compressed(header=_Header(seq=seq, stamp=_Time(sec=secs, nanosec=nsecs), frame_id=frame_id),
                       format=fmt, data=buf.reshape(-1))


def write_bag(out: Path, frames: Iterable[np.ndarray], topic: str = "/camera/image_raw", rate: float = 10.0,
              start: float = 1.0, frame_id: str = "camera", mono: bool = False, compressed: bool = False,
              fmt: str = "jpeg") -> list[tuple[int, int]]:
    """Write the frames to a new bag at `out`; returns the header stamps (secs, nsecs) in order.

    The bag's record time of each message equals its header stamp, so `rosbag play` keeps the spacing.
    """
    if rate <= 0:
        raise ValueError("rate must be > 0")
    out = Path(out)
    if out.exists():
        out.unlink()  # rosbags refuses to overwrite
    msgtype = _Compressed.__msgtype__ if compressed else _Image.__msgtype__
    stamps = []
    with Writer(out) as writer:
        conn = writer.add_connection(topic + "/compressed" if compressed else topic, msgtype,
                                     typestore=_TYPES, callerid="/qrreader_make_bag")
        for i, frame in enumerate(frames):
            secs, nsecs = stamp_of(i, rate, start)
            if mono and frame.ndim == 3:
                frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            msg = (compressed_msg(frame, secs, nsecs, frame_id, fmt, seq=i) if compressed
                   else image_msg(frame, secs, nsecs, frame_id, seq=i))
            writer.write(conn, secs * 1_000_000_000 + nsecs, _TYPES.serialize_ros1(msg, msgtype))
            stamps.append((secs, nsecs))
    return stamps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="qrreader-make-bag", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("inputs", nargs="+", type=Path, help="image files, folders of images, or videos")
    ap.add_argument("-o", "--output", type=Path, required=True, help="bag to write (overwritten)")
    ap.add_argument("--rate", type=float, default=10.0, help="frames per second of the header stamps (default 10)")
    ap.add_argument("--start", type=float, default=None,
                    help="stamp of the first frame, seconds since the epoch (default: now)")
    ap.add_argument("--loop", type=int, default=1, metavar="N",
                    help="write the inputs N times over, stamps running on (default 1)")
    ap.add_argument("--topic", default="/camera/image_raw", help="image topic (default /camera/image_raw)")
    ap.add_argument("--frame-id", default="camera", help="header frame_id (default camera)")
    ap.add_argument("--mono", action="store_true", help="mono8 instead of bgr8")
    ap.add_argument("--compressed", action="store_true", help="sensor_msgs/CompressedImage on TOPIC/compressed")
    ap.add_argument("--format", choices=("jpeg", "png"), default="jpeg", help="with --compressed (default jpeg)")
    args = ap.parse_args(argv)
    if args.loop < 1:
        ap.error("--loop must be at least 1")
    if args.rate <= 0:
        ap.error("--rate must be > 0")
    start = time.time() if args.start is None else args.start

    def frames():
        for _ in range(args.loop):   # read again per round: a video's frames are not all kept in memory
            for _name, frame in read_frames(args.inputs):
                yield frame

    stamps = write_bag(args.output, frames(), topic=args.topic, rate=args.rate, start=start,
                       frame_id=args.frame_id, mono=args.mono, compressed=args.compressed, fmt=args.format)
    if not stamps:
        args.output.unlink(missing_ok=True)
        print("no frames found", file=sys.stderr)
        return 1
    print(f"wrote {len(stamps)} frames to {args.output} "
          f"({args.topic}{'/compressed' if args.compressed else ''})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
