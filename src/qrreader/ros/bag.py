"""qrreader-make-bag: write a ROS 1 bag of camera frames from image files, folders of images or videos.

Writes with ROS 1's own `rosbag` API where it imports (a ROS machine: no pip package needed), else with the PyPI
`rosbags` package (no ROS installation, no master); `--writer` chooses. Frames become
sensor_msgs/Image (bgr8, or mono8 with --mono) or, with --compressed, sensor_msgs/CompressedImage on
TOPIC/compressed; header stamps are START + i / RATE, START = now unless given (stamps from 1970 make
latency figures meaningless without sim time), and --loop N repeats the inputs N times.

    qrreader-make-bag IMAGES_OR_VIDEOS... -o out.bag [--rate 10] [--start SECONDS] [--loop N]
                      [--topic /camera/image_raw] [--frame-id camera] [--mono] [--compressed [--format jpeg|png]]
                      [--writer auto|rosbag|rosbags]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import numpy as np

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm", ".tif", ".tiff", ".webp"}
VIDEO_SUFFIXES = {".mp4", ".avi", ".mkv", ".mov", ".webm", ".mpg", ".mpeg", ".m4v"}

WRITERS = ("auto", "rosbag", "rosbags")


def _rosbags_types():
    """rosbags' ROS 1 message classes (imported when first needed: a ROS machine may write without rosbags)."""
    from rosbags.typesys import Stores, get_typestore
    types = get_typestore(Stores.ROS1_NOETIC)
    return (types, types.types["std_msgs/msg/Header"], types.types["builtin_interfaces/msg/Time"],
            types.types["sensor_msgs/msg/Image"], types.types["sensor_msgs/msg/CompressedImage"])


def have_rosbag() -> bool:
    """Whether ROS 1's rosbag and sensor_msgs import here."""
    try:
        import rosbag  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
    except ImportError:
        return False
    return True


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


def _image_fields(frame: np.ndarray):
    """(height, width, encoding, step, data) of a sensor_msgs/Image: mono8 for a 2-D array, bgr8 for HxWx3 uint8."""
    frame = np.ascontiguousarray(frame, dtype=np.uint8)
    if frame.ndim == 2:
        encoding, channels = "mono8", 1
    elif frame.ndim == 3 and frame.shape[2] == 3:
        encoding, channels = "bgr8", 3
    else:
        raise ValueError(f"need HxW or HxWx3 uint8, got shape {frame.shape}")
    h, w = frame.shape[:2]
    return h, w, encoding, w * channels, frame.reshape(-1)


def _encoded(frame: np.ndarray, fmt: str) -> np.ndarray:
    ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else "." + fmt, frame)
    if not ok:
        raise ValueError(f"cannot encode a frame as {fmt}")
    return buf.reshape(-1)


def image_msg(frame: np.ndarray, secs: int, nsecs: int, frame_id: str, seq: int = 0):
    """sensor_msgs/Image as rosbags' class."""
    _, Header, Time, Image, _ = _rosbags_types()
    h, w, encoding, step, data = _image_fields(frame)
    return Image(header=Header(seq=seq, stamp=Time(sec=secs, nanosec=nsecs), frame_id=frame_id),
                 height=h, width=w, encoding=encoding, is_bigendian=0, step=step, data=data)


def compressed_msg(frame: np.ndarray, secs: int, nsecs: int, frame_id: str, fmt: str = "jpeg",
                   seq: int = 0):
    """sensor_msgs/CompressedImage as rosbags' class."""
    _, Header, Time, _, Compressed = _rosbags_types()
    return Compressed(header=Header(seq=seq, stamp=Time(sec=secs, nanosec=nsecs), frame_id=frame_id),
                      format=fmt, data=_encoded(frame, fmt))


def _write_rosbags(out: Path, topic: str, items, frame_id: str, compressed: bool, fmt: str) -> None:
    from rosbags.rosbag1 import Writer
    types, _, _, Image, Compressed = _rosbags_types()
    msgtype = Compressed.__msgtype__ if compressed else Image.__msgtype__
    with Writer(out) as writer:
        conn = writer.add_connection(topic, msgtype, typestore=types, callerid="/qrreader_make_bag")
        for i, (secs, nsecs), frame in items:
            msg = (compressed_msg(frame, secs, nsecs, frame_id, fmt, seq=i) if compressed
                   else image_msg(frame, secs, nsecs, frame_id, seq=i))
            writer.write(conn, secs * 1_000_000_000 + nsecs, types.serialize_ros1(msg, msgtype))


def _write_rosbag(out: Path, topic: str, items, frame_id: str, compressed: bool, fmt: str) -> None:
    import rosbag
    import rospy
    from sensor_msgs.msg import CompressedImage, Image
    from std_msgs.msg import Header
    with rosbag.Bag(str(out), "w") as b:
        for i, (secs, nsecs), frame in items:
            stamp = rospy.Time(secs, nsecs)
            header = Header(seq=i, stamp=stamp, frame_id=frame_id)
            if compressed:
                msg = CompressedImage(header=header, format=fmt, data=_encoded(frame, fmt).tobytes())
            else:
                h, w, encoding, step, data = _image_fields(frame)
                msg = Image(header=header, height=h, width=w, encoding=encoding, is_bigendian=0, step=step,
                            data=data.tobytes())
            b.write(topic, msg, t=stamp)


def write_bag(out: Path, frames: Iterable[np.ndarray], topic: str = "/camera/image_raw", rate: float = 10.0,
              start: float = 1.0, frame_id: str = "camera", mono: bool = False, compressed: bool = False,
              fmt: str = "jpeg", writer: str = "auto") -> list[tuple[int, int]]:
    """Write the frames to a new bag at `out`; returns the header stamps (secs, nsecs) in order. writer: "rosbag"
    (ROS 1's API), "rosbags" (the PyPI package), "auto" (rosbag where it imports).

    The bag's record time of each message equals its header stamp, so `rosbag play` keeps the spacing.
    """
    if rate <= 0:
        raise ValueError("rate must be > 0")
    if writer not in WRITERS:
        raise ValueError(f"writer must be one of {', '.join(WRITERS)}, got {writer!r}")
    out = Path(out)
    if out.exists():
        out.unlink()  # rosbags refuses to overwrite
    stamps = []

    def items():
        for i, frame in enumerate(frames):
            stamps.append(stamp_of(i, rate, start))
            if mono and frame.ndim == 3:
                frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            yield i, stamps[-1], frame

    use_ros = writer == "rosbag" or (writer == "auto" and have_rosbag())
    write = _write_rosbag if use_ros else _write_rosbags
    write(out, topic + "/compressed" if compressed else topic, items(), frame_id, compressed, fmt)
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
    ap.add_argument("--writer", choices=WRITERS, default="auto",
                    help="rosbag (ROS 1's API), rosbags (the PyPI package, no ROS needed); auto: rosbag where it imports")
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
                       frame_id=args.frame_id, mono=args.mono, compressed=args.compressed, fmt=args.format,
                       writer=args.writer)
    if not stamps:
        args.output.unlink(missing_ok=True)
        print("no frames found", file=sys.stderr)
        return 1
    print(f"wrote {len(stamps)} frames to {args.output} "
          f"({args.topic}{'/compressed' if args.compressed else ''})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
