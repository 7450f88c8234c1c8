"""Issue 6: the node when roscore restarts (a master of its own on another port, so the session's is untouched).

What happens (rospy 1.15 on Debian 12): the connections made before the restart go on working - the camera
that was publishing keeps being read and its subscribers keep getting codes. rospy itself does not register
again with the new master; the node's master watch (ros/master.py, ~master_check_period) does, so a
publisher or subscriber started after the restart finds it (`rosnode list` lists it). About 45 s.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time

import pytest
import rosgraph

from conftest import _free_port, _stop

HELPER = textwrap.dedent("""
    import json, sys, time
    import numpy as np, rospy, segno
    from sensor_msgs.msg import Image
    from std_msgs.msg import Header
    from qrreader.msg import QRCodeArray
    name, seconds = sys.argv[1], float(sys.argv[2])
    rospy.init_node(name, disable_signals=True)
    qr = segno.make_qr("from " + name)
    m = np.array([list(r) for r in qr.matrix], np.uint8)
    code = np.kron(1 - m, np.ones((4, 4), np.uint8)) * 255
    frame = np.full((240, 320), 255, np.uint8)
    frame[40:40 + code.shape[0], 60:60 + code.shape[1]] = code
    def on(msg):
        print(json.dumps({"t": time.time(), "texts": [c.text for c in msg.codes]}), flush=True)
    sub = rospy.Subscriber("/rs/qr_codes", QRCodeArray, on, queue_size=100)
    pub = rospy.Publisher("/rs/image", Image, queue_size=10)
    t_end, i = time.time() + seconds, 0
    while time.time() < t_end:
        i += 1
        pub.publish(Image(header=Header(stamp=rospy.Time(1000 + i)), height=240, width=320, encoding="mono8",
                          step=320, data=frame.tobytes()))
        time.sleep(0.25)
""")


class Master:
    def __init__(self, tmp):
        self.port = _free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        self.tmp = tmp
        self.env = dict(os.environ, ROS_MASTER_URI=self.uri, ROS_IP="127.0.0.1", ROS_HOME=str(tmp))
        self.proc = None
        self.starts = 0

    def start(self):
        self.starts += 1
        log = open(self.tmp / f"roscore{self.starts}.log", "w")
        self.proc = subprocess.Popen(["roscore", "-p", str(self.port)], stdout=log, stderr=subprocess.STDOUT,
                                     env=self.env, start_new_session=True)
        deadline = time.monotonic() + 30
        while not rosgraph.is_master_online(self.uri):
            assert time.monotonic() < deadline and self.proc.poll() is None, "roscore did not come up"
            time.sleep(0.1)

    def stop(self):
        if self.proc is not None:
            _stop(self.proc)

    def spawn(self, args, name):
        log = open(self.tmp / f"{name}.log", "w")
        proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=self.env, start_new_session=True)
        proc.log_path = self.tmp / f"{name}.log"
        return proc

    def helper(self, name, seconds):
        script = self.tmp / "helper.py"
        script.write_text(HELPER)
        return self.spawn([sys.executable, str(script), name, str(seconds)], name)


def answers(proc, since=0.0):
    out = []
    for line in proc.log_path.read_text(errors="replace").splitlines():
        if line.startswith("{"):
            rec = json.loads(line)
            if rec["t"] >= since:
                out.append(rec)
    return out


def wait_answers(proc, since, n, timeout, text=None):
    """The answers since `since` once n of them (n with this text, when given) arrived, or at timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = answers(proc, since)
        if len([r for r in got if text is None or r["texts"] == [text]]) >= n:
            return got
        time.sleep(0.25)
    return answers(proc, since)


@pytest.fixture(scope="module")
def restarted(tmp_path_factory):
    """A node and camera A before a master restart, camera B started after it."""
    tmp = tmp_path_factory.mktemp("master_restart")
    master = Master(tmp)
    master.start()
    node = master.spawn(["rosrun", "qrreader", "qrreader_node", "__name:=qr_restart", "image:=/rs/image",
                         "_effort:=thorough", "_deadline_ms:=0",      # conftest.THOROUGH: no clock in the answers
                         "qr_codes:=/rs/qr_codes"], "node")
    a = b = None
    try:
        a = master.helper("cameraA", 70)
        before = wait_answers(a, 0, 3, 45)
        assert len(before) >= 3, f"no codes before the restart; node log:\n{node.log_path.read_text()[-2000:]}"
        master.stop()
        time.sleep(3)                       # the master is away for a while
        master.start()
        t_restart = time.time()
        b = master.helper("cameraB", 15)
        after_a = wait_answers(a, t_restart + 1, 8, 20, text="from cameraA")
        after_b = wait_answers(b, 0, 1, 15, text="from cameraB")
        nodes = subprocess.run(["rosnode", "list"], env=master.env, capture_output=True, text=True, timeout=30).stdout
        try:
            backend = rosgraph.Master("/restart_test", master_uri=master.uri).getParam("/qr_restart/backend")
        except rosgraph.MasterError:
            backend = None
        yield dict(node=node, after_a=after_a, after_b=after_b, nodes=nodes, backend_param=backend)
    finally:
        for p in (a, b):
            if p is not None:
                _stop(p)
        _stop(node)
        master.stop()


def test_connections_made_before_a_master_restart_keep_working(restarted):
    assert restarted["node"].poll() is None, "the node died with the master"
    # camera A's subscriber hears camera B's codes too once B has found the node (same topics)
    own = [r for r in restarted["after_a"] if r["texts"] == ["from cameraA"]]
    assert len(own) >= 8
    assert all(r["texts"] in (["from cameraA"], ["from cameraB"]) for r in restarted["after_a"])


def test_a_camera_started_after_a_master_restart_is_read(restarted):
    """The node notices the new master (ros/master.py) and registers again: rosnode lists it, camera B
    finds it, and B's subscriber gets the codes."""
    assert "/qr_restart" in restarted["nodes"].split()
    assert ["from cameraB"] in [r["texts"] for r in restarted["after_b"]]
    assert restarted["backend_param"] == "auto"          # its parameters are set again on the new master


def test_no_thread_dies_while_the_master_is_away(restarted):
    log = restarted["node"].log_path.read_text(errors="replace")
    assert "Exception in thread" not in log, log[log.find("Exception in thread"):][:1500]
