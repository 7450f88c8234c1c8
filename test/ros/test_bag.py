"""qrreader-make-bag writes bags that ROS's own rosbag API reads: pixels, encodings, topics, stamps."""
import time

import pytest
import cv2
import numpy as np
import rosbag
from cv_bridge import CvBridge

from qrreader.ros import bag

BRIDGE = CvBridge()


@pytest.mark.parametrize("writer", ["rosbag", "rosbags"])
def test_images_to_bag_and_back(tmp_path, writer):
    rng = np.random.default_rng(1)
    frames = [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(3)]
    paths = []
    for i, f in enumerate(frames):
        paths.append(tmp_path / f"{i:02d}.png")
        cv2.imwrite(str(paths[-1]), f)
    out = tmp_path / "out.bag"
    assert bag.main([str(tmp_path), "-o", str(out), "--rate", "4", "--topic", "/cam/image_raw",
                     "--frame-id", "cam", "--start", "1.0", "--writer", writer]) == 0
    msgs = list(rosbag.Bag(str(out)).read_messages())
    assert [t for t, _, _ in msgs] == ["/cam/image_raw"] * 3
    for i, ((_, m, t), f) in enumerate(zip(msgs, frames)):
        assert m._type == "sensor_msgs/Image" and m.encoding == "bgr8" and m.header.frame_id == "cam"
        assert m.header.stamp.to_sec() == 1.0 + i / 4 and t == m.header.stamp
        assert np.array_equal(BRIDGE.imgmsg_to_cv2(m, "passthrough"), f)


@pytest.mark.parametrize("writer", ["rosbag", "rosbags"])
def test_mono_and_compressed(tmp_path, writer):
    frame = np.random.default_rng(2).integers(0, 256, (40, 30, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "a.png"), frame)
    out = tmp_path / "mono.bag"
    assert bag.main([str(tmp_path / "a.png"), "-o", str(out), "--mono", "--writer", writer]) == 0
    (_, m, _), = rosbag.Bag(str(out)).read_messages()
    assert m.encoding == "mono8"
    assert np.array_equal(BRIDGE.imgmsg_to_cv2(m), cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
    out = tmp_path / "png.bag"
    assert bag.main([str(tmp_path / "a.png"), "-o", str(out), "--compressed", "--format", "png",
                     "--writer", writer]) == 0
    (topic, m, _), = rosbag.Bag(str(out)).read_messages()
    assert topic == "/camera/image_raw/compressed" and m.format == "png"
    assert np.array_equal(BRIDGE.compressed_imgmsg_to_cv2(m), frame)


def test_video_frames(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    for i in range(5):
        writer.write(np.full((48, 64, 3), 40 * i, np.uint8))
    writer.release()
    out = tmp_path / "video.bag"
    assert bag.main([str(path), "-o", str(out), "--rate", "10"]) == 0
    assert rosbag.Bag(str(out)).get_message_count() == 5


def test_stamps_start_now_by_default_and_loop_repeats(tmp_path):
    # issue 16: stamps from 1970 made the node's latency figures meaningless outside sim time.
    frames = [np.full((20, 30, 3), v, np.uint8) for v in (10, 200)]
    for i, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"{i}.png"), f)
    out = tmp_path / "loop.bag"
    before = time.time()
    assert bag.main([str(tmp_path), "-o", str(out), "--rate", "5", "--loop", "3"]) == 0
    after = time.time()
    msgs = list(rosbag.Bag(str(out)).read_messages())
    assert len(msgs) == 6
    stamps = [m.header.stamp.to_sec() for _, m, _ in msgs]
    assert before - 0.01 <= stamps[0] <= after + 0.01
    assert stamps == pytest.approx([stamps[0] + i / 5 for i in range(6)], abs=1e-6)
    assert [int(BRIDGE.imgmsg_to_cv2(m)[0, 0, 0]) for _, m, _ in msgs] == [10, 200] * 3
    assert [t for _, _, t in msgs] == [m.header.stamp for _, m, _ in msgs]


@pytest.mark.parametrize("args", [["--loop", "0"], ["--rate", "0"]])
def test_bad_loop_or_rate_is_a_usage_error(tmp_path, args, capsys):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(SystemExit) as exc:
        bag.main([str(tmp_path / "a.png"), "-o", str(tmp_path / "x.bag")] + args)
    assert exc.value.code == 2 and args[0] in capsys.readouterr().err
    assert not (tmp_path / "x.bag").exists()


def test_a_ros_machine_without_rosbags_writes_with_rosbag(tmp_path):
    """issue 30: after catkin_make, `python3 -m qrreader.ros.bag` failed on the missing pip package rosbags; with ROS's
    rosbag importable it needs none (auto), and --writer rosbags says what is missing."""
    import subprocess
    import sys
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((20, 20, 3), np.uint8))
    probe = ("import sys; sys.modules['rosbags'] = None\n"
             "from qrreader.ros import bag\n"
             f"sys.exit(bag.main([{str(tmp_path / 'a.png')!r}, '-o', {str(tmp_path / 'x.bag')!r}] + sys.argv[1:]))\n")
    ok = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert rosbag.Bag(str(tmp_path / "x.bag")).get_message_count() == 1
    bad = subprocess.run([sys.executable, "-c", probe, "--writer", "rosbags"], capture_output=True, text=True)
    assert bad.returncode != 0 and "rosbags" in bad.stderr
