"""ROS processes for the bench scripts (soak.py, throughput.py): a roscore of their own on a free port and the
qrreader node started through rosrun, both in their own process groups so that stopping them stops their
children too. test/ros/conftest.py uses free_port() and stop() from here too.

Needs the catkin environment: `source tools/env.sh`.
"""
from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import time
from pathlib import Path
from xmlrpc.client import ServerProxy


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """SIGINT to the process group (roscore's children too), SIGKILL when it lingers."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    except ProcessLookupError:
        pass


def node_pid(node_name: str, caller: str = "/bench") -> int:
    """The process id of a running ROS node (its XML-RPC getPid)."""
    import rosgraph
    uri = rosgraph.Master(caller).lookupNode(node_name)
    code, _, pid = ServerProxy(uri).getPid(caller)
    if code != 1:
        raise RuntimeError(f"getPid failed on {node_name}")
    return int(pid)


def start_roscore(log_dir: Path) -> tuple[subprocess.Popen, str]:
    """roscore on a free port in its own process group, the environment set for it (ROS_MASTER_URI, ROS_IP,
    ROS_HOME = log_dir); returns (Popen, URI) once the master answers. Log: log_dir/roscore.log.
    test/ros/conftest.py's roscore fixture and master() below both start theirs here."""
    import rosgraph
    log_dir.mkdir(parents=True, exist_ok=True)
    port = free_port()
    uri = f"http://127.0.0.1:{port}"
    os.environ.update(ROS_MASTER_URI=uri, ROS_IP="127.0.0.1", ROS_HOME=str(log_dir))
    os.environ.pop("ROS_HOSTNAME", None)
    with open(log_dir / "roscore.log", "w") as core_log:
        core = subprocess.Popen(["roscore", "-p", str(port)], stdout=core_log, stderr=subprocess.STDOUT,
                                start_new_session=True)
    deadline = time.monotonic() + 30
    while not rosgraph.is_master_online(uri):
        if time.monotonic() > deadline or core.poll() is not None:
            stop(core)
            raise RuntimeError(f"roscore did not come up: {(log_dir / 'roscore.log').read_text()[-2000:]}")
        time.sleep(0.1)
    return core, uri


@contextlib.contextmanager
def master(log_dir: Path, caller: str):
    """start_roscore(log_dir), and this process as the rospy node `caller` (once per process: rospy cannot
    re-init); yields the master's URI. Stops roscore on exit."""
    core, uri = start_roscore(log_dir)
    try:
        import rospy
        rospy.init_node(caller, disable_signals=True)
        yield uri
    finally:
        stop(core)


@contextlib.contextmanager
def node(log_path: Path, node_name: str, node_args: list[str], command=None):
    """The qrreader node (or `command`, a list: another node, e.g. bench/peer_node.py) as /node_name with node_args
    (remappings, _params), against the master of the environment; yields (Popen, pid) once it answers getPid.
    Log: log_path. Stops it on exit."""
    import rospy
    command = list(command or ["rosrun", "qrreader", "qrreader_node"])
    with open(log_path, "w") as log:
        proc = subprocess.Popen([*command, f"__name:={node_name}", *node_args],
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            pid = None
            deadline = time.monotonic() + 60
            while pid is None:
                try:
                    pid = node_pid("/" + node_name, caller=rospy.get_name())
                except Exception:
                    if time.monotonic() > deadline or proc.poll() is not None:
                        raise RuntimeError(f"the node did not start: {log_path.read_text()[-2000:]}")
                    time.sleep(0.2)
            yield proc, pid
        finally:
            stop(proc)


@contextlib.contextmanager
def master_and_node(log_dir: Path, node_name: str, node_args: list[str], caller: str):
    """master() and node() together (node log: log_dir/node.log); yields (node Popen, node pid)."""
    with master(log_dir, caller), node(log_dir / "node.log", node_name, node_args) as (proc, pid):
        yield proc, pid


def node_backend(log_path: Path) -> str:
    """The backend the node reported at start ("opencl on <device>", "numpy"), from its log."""
    log = log_path.read_text(errors="replace")
    return next((line.split("backend ", 1)[1].strip() for line in log.splitlines()
                 if "reading" in line and "backend " in line), "?")
