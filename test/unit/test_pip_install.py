"""pip install of the library (issues 29 and 30): a wheel built from this checkout, installed with its
dependencies into a fresh venv (no system site-packages, nothing of the .venv), gives a working library and
`qrreader` command, and OpenCL through the [pocl] extra: the kernels travel in the wheel, and the installed
reader reads the zxing test images as this checkout does."""
import json
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
IMAGES = ROOT / "test" / "data" / "zxing"


def run(cmd, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=1200, **kw)
    assert p.returncode == 0, f"{cmd}\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return p.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pip")
    src = tmp / "src"           # what a clone holds, so that no build/ of an earlier build goes into the wheel
    files = run(["git", "-C", str(ROOT), "ls-files", "--cached", "--others", "--exclude-standard"]).splitlines()
    for f in files:
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=True, system_site_packages=False).create(env_dir)
    py = env_dir / "bin" / "python"
    # the wheel built in that venv with its own setuptools and wheel (an interpreter's bundled setuptools may lack
    # bdist_wheel: Python 3.8's), as a user's `pip wheel .` would
    run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", "setuptools>=61", "wheel"])
    run([str(py), "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp / "dist"), str(src)])
    wheel = next((tmp / "dist").glob("qrreader-*.whl"))
    # the .venv's pins (numpy<2 beside Debian's cv_bridge) are not the library's: pip picks what it resolves
    run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", "--only-binary", ":all:",
         f"{wheel}[pocl]"])
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV", "QRREADER_"))}
    env["PATH"] = f"{env_dir / 'bin'}:/usr/bin:/bin"
    return env_dir, env


def test_the_wheel_holds_the_kernels_and_installs_the_command(installed):
    env_dir, env = installed
    assert sorted(p.name for p in (env_dir / "share" / "qrreader" / "kernels").glob("*.cl")) == \
        sorted(p.name for p in (ROOT / "kernels").glob("*.cl"))
    out = run([str(env_dir / "bin" / "qrreader"), "--json", "--effort", "fast"] + [str(p) for p in sorted(IMAGES.glob("*.png"))],
              env=env, cwd=str(env_dir))
    lines = [json.loads(x) for x in out.splitlines()]
    assert sum(len(x["codes"]) for x in lines) > 0


def test_the_installed_reader_reads_what_the_checkout_reads_on_opencl(installed):
    env_dir, env = installed
    script = (
        "import json, sys, numpy, cv2, qrreader\n"
        "from pathlib import Path\n"
        "r = qrreader.Reader(backend='opencl')\n"
        "print(json.dumps([r.backend_name, qrreader.__file__] + [[c.text for c in r.decode(cv2.imread(str(p), 0))]\n"
        "    for p in sorted(Path(sys.argv[1]).glob('*.png'))]))\n")
    got = json.loads(run([str(env_dir / "bin" / "python"), "-c", script, str(IMAGES)], env=env, cwd=str(env_dir)))
    assert got[0] == "opencl" and str(env_dir) in got[1]
    import cv2
    import qrreader
    ours = qrreader.Reader(backend="numpy")
    want = [[c.text for c in ours.decode(cv2.imread(str(p), 0))] for p in sorted(IMAGES.glob("*.png"))]
    assert got[2:] == want and any(want)
