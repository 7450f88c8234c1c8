"""package.xml names every dependency with a rosdep key that exists (issue 16: `libzbar0` is no key, and pyzbar,
pyopencl and rosbags were not declared): a ROS package of Noetic (rosdep/noetic-packages.yaml), a key of
ros/rosdistro (rosdep/rosdistro-python.yaml, copied from rosdistro) or one of this repository's rosdep source
(rosdep/qrreader.yaml); on Debian 12, whose ROS is no rosdistro distribution, the ROS packages resolve
through rosdep/debian-ros.yaml. The file checks run offline; the last test runs the real rosdep on these
files alone (no GitHub)."""
from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DEP_TAGS = ("depend", "build_depend", "buildtool_depend", "build_export_depend", "exec_depend", "test_depend",
            "doc_depend")
# third-party modules the package imports -> the key that installs them
MODULE_KEYS = {"numpy": "python3-numpy", "numba": "python3-numba", "cv2": "python3-opencv", "pyzbar": "python3-pyzbar",
               "pyopencl": "python3-pyopencl", "rosbags": "python3-rosbags-pip", "tqdm": "python3-tqdm",
               "PIL": "python3-pil", "yaml": "python3-yaml"}


def load(name):
    return yaml.safe_load((ROOT / "rosdep" / name).read_text())


def package_keys():
    root = ET.parse(ROOT / "package.xml").getroot()
    return {e.text.strip() for tag in DEP_TAGS for e in root.iter(tag)}


def test_every_package_xml_key_exists():
    ros, upstream, ours = load("noetic-packages.yaml"), load("rosdistro-python.yaml"), load("qrreader.yaml")
    unknown = sorted(k for k in package_keys() if k not in ros and k not in upstream and k not in ours)
    assert unknown == []
    assert "libzbar0" not in package_keys()


def test_own_keys_do_not_shadow_rosdistro_and_copies_are_used():
    upstream, ours = load("rosdistro-python.yaml"), load("qrreader.yaml")
    assert set(ours) & set(upstream) == set()
    assert set(ours) | set(upstream) <= package_keys()      # no stale entry in either file
    assert set(load("noetic-packages.yaml")) <= package_keys()


@pytest.mark.parametrize("name", ["rosdistro-python.yaml", "qrreader.yaml"])
def test_keys_resolve_on_debian_and_ubuntu(name):
    for key, rule in load(name).items():
        assert "debian" in rule and "ubuntu" in rule, key


def test_debian_names_of_the_ros_packages_are_what_the_set_up_installed():
    deb = load("debian-ros.yaml")
    assert set(deb) == set(load("noetic-packages.yaml"))
    if not shutil.which("dpkg-query"):
        pytest.skip("not a Debian system")
    named = sorted({p for rule in deb.values() for p in rule["debian"]})
    out = subprocess.run(["dpkg-query", "-W", "-f", "${Package} ${Status}\n", *named], capture_output=True,
                         text=True).stdout
    installed = {ln.split()[0] for ln in out.splitlines() if ln.endswith("install ok installed")}
    assert [p for p in named if p not in installed] == []   # tools/debian-packages.txt brings them all


def test_debian_packages_of_the_keys_exist_in_this_release():
    if not shutil.which("apt-cache"):
        pytest.skip("not a Debian system")
    rules = {**load("rosdistro-python.yaml"), **load("qrreader.yaml"), **load("debian-ros.yaml")}
    names = sorted(p for r in rules.values() if isinstance(r["debian"], list) for p in r["debian"])
    out = subprocess.run(["apt-cache", "policy", *names], capture_output=True, text=True, check=True).stdout
    candidates = dict(re.findall(r"^(\S+):\n  Installed: .*\n  Candidate: (.*)$", out, re.M))
    assert [n for n in names if candidates.get(n, "(none)") == "(none)"] == []


def imported_modules():
    mods = set()
    for path in (ROOT / "src" / "qrreader").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                mods |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods.add(node.module.split(".")[0])
    return mods - set(sys.stdlib_module_names) - {"qrreader", "__future__"}


def test_every_imported_module_is_declared():
    keys, ros = package_keys(), load("noetic-packages.yaml")
    undeclared = sorted(m for m in imported_modules()
                        if not (m in ros and m in keys) and MODULE_KEYS.get(m) not in keys)
    assert undeclared == []
    assert {"pyzbar", "pyopencl", "rosbags"} <= imported_modules()


def test_readme_says_how_to_add_the_source():
    readme = (ROOT / "README.md").read_text()
    assert "/etc/ros/rosdep/sources.list.d/" in readme and "rosdep/qrreader.yaml" in readme
    assert "rosdep install --from-paths" in readme


def test_rosdep_resolves_every_key_on_debian_12(tmp_path):
    if not shutil.which("rosdep"):
        pytest.skip("rosdep not installed (apt-get install python3-rosdep2)")
    (tmp_path / "sources").mkdir()
    (tmp_path / "sources" / "10-qrreader.list").write_text(
        f"yaml file://{ROOT}/rosdep/qrreader.yaml\n"
        f"yaml file://{ROOT}/rosdep/rosdistro-python.yaml\n"
        f"yaml file://{ROOT}/rosdep/debian-ros.yaml debian\n")
    (tmp_path / "index.yaml").write_text("distributions: {}\ntype: index\nversion: 4\n")
    env = {"PATH": "/usr/sbin:/usr/bin:/sbin:/bin", "HOME": str(tmp_path), "ROS_HOME": str(tmp_path / "ros"),
           "ROSDEP_SOURCE_PATH": str(tmp_path / "sources"), "ROSDISTRO_INDEX_URL": f"file://{tmp_path}/index.yaml"}
    up = subprocess.run(["rosdep", "update"], env=env, capture_output=True, text=True, timeout=120)
    assert up.returncode == 0, up.stdout + up.stderr
    sim = subprocess.run(["rosdep", "install", "--simulate", "--default-yes", "--from-paths", str(ROOT / "package.xml"),
                          "--os=debian:bookworm"], env=env, capture_output=True, text=True, timeout=120)
    out = sim.stdout + sim.stderr
    assert sim.returncode == 0 and "Cannot locate rosdep definition" not in out, out
