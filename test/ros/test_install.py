"""Installed the ROS way (issue 16): the repository, after the README's set-up, in a user's catkin workspace
builds and `roslaunch qrreader qrreader.launch` starts there; and ./demo.sh ends cleanly (exit 0, no red
"REQUIRED process has died" banner)."""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import rosgraph

ROOT = Path(__file__).resolve().parents[2]
# What a clone never holds (the set-up's venvs, git, caches); everything else the set-up may have left in
# the tree is copied along, as it would be there when the repository sits in the user's workspace.
NOT_IN_A_CLONE = {".git", ".venv", ".venv38", ".venv-uv", ".ros", ".pytest_cache", ".hypothesis", "__pycache__"}


def clean_env(**extra) -> dict:
    """A new shell's environment with the README's `source .venv/bin/activate` and nothing from tools/env.sh."""
    env = {"HOME": os.environ["HOME"], "LANG": "C.UTF-8",
           "PATH": f"{ROOT / '.venv' / 'bin'}:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin",
           "VIRTUAL_ENV": str(ROOT / ".venv")}
    env.update(extra)
    return env


def in_ws(ws: Path, cmd: str, env: dict, **kw):
    return subprocess.Popen(["bash", "-c", f"source {ws}/devel/setup.bash && exec {cmd}"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)


def test_the_set_up_leaves_no_catkin_workspace_in_the_tree():
    found = [str(p.relative_to(ROOT)) for p in ROOT.rglob(".catkin_workspace")
             if not NOT_IN_A_CLONE & set(p.relative_to(ROOT).parts)]
    assert found == []


def test_repository_in_a_user_workspace_builds_and_launches(tmp_path, roscore):
    ws = tmp_path / "catkin_ws"
    pkg = ws / "src" / "qrreader"
    shutil.copytree(ROOT, pkg, symlinks=True, ignore=lambda d, names: [n for n in names if n in NOT_IN_A_CLONE])
    env = clean_env()
    build = subprocess.run(["catkin_make", f"-DPYTHON_EXECUTABLE={ROOT / '.venv' / 'bin' / 'python'}"], cwd=ws,
                           env=env, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]

    env = clean_env(ROS_MASTER_URI=os.environ["ROS_MASTER_URI"], ROS_IP="127.0.0.1",
                    ROS_HOME=str(tmp_path / "ros_home"), PYTHONUNBUFFERED="1")
    find = in_ws(ws, "rospack find qrreader", env)
    assert find.communicate(timeout=60)[0].strip() == str(pkg)

    launch = in_ws(ws, "roslaunch qrreader qrreader.launch node_name:=install_check "
                   "image:=/install_check/image_raw", env, start_new_session=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(launch.stdout), daemon=True)
    reader.start()
    master = rosgraph.Master("/test_install")
    try:
        # a fresh workspace compiles every Numba function before the first frame: 41-47 s on the 2-core VM
        deadline = time.monotonic() + 180
        up = False
        while time.monotonic() < deadline and launch.poll() is None and not up:
            pubs, subs, _ = master.getSystemState()
            up = any(t == "/install_check/image_raw" and "/install_check" in n for t, n in subs) and \
                any("reading /install_check/image_raw" in ln for ln in lines)
            time.sleep(0.3)
        assert up, "".join(lines)[-3000:]
        assert not any("multiple files named" in ln for ln in lines)
    finally:
        if launch.poll() is None:
            os.killpg(launch.pid, signal.SIGINT)
            try:
                launch.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(launch.pid, signal.SIGKILL)
                launch.wait()
        reader.join(timeout=5)


def test_demo_ends_cleanly_without_a_red_banner(tmp_path):
    env = clean_env()
    p = subprocess.run(["./demo.sh"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=400)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out[-3000:]
    assert "REQUIRED process" not in out and "\x1b[31m" not in out, out[-3000:]
    n = int(re.search(r"== the demo printed (\d+) codes", out).group(1))
    expected = json.loads((ROOT / "test" / "bags" / "demo.expected.json").read_text())
    texts = {t for fr in expected["frames"] for t in fr["texts"]}
    printed = [json.loads(m) for m in re.findall(r'^\d+\.\d+ camera: (".*") corners', out, re.M)]
    assert 0 < n == len(printed) and set(printed) <= texts
