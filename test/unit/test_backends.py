"""Backend choice (qrreader.backends.open_backend) and the fallbacks, mostly in fresh interpreters (the OpenCL
program is built once per process). This machine has PoCL's CPU device and no GPU. Failures mid-run:
test_robustness.py."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import render
from qrreader import BackendError

ROOT = Path(__file__).resolve().parents[2]

PROBE = r"""
import logging, sys
logging.basicConfig(level=logging.WARNING, format="WARN %(message)s")
{prelude}
import numpy as np, qrreader
from conftest import render  # test/unit/conftest.py: python -c runs in test/unit, whose folder is on sys.path
r = qrreader.Reader(backend="auto")
print("BACKEND", r.backend_name)
print("TEXT", [c.text for c in r.decode(render("fallback works", scale=4))])
try:
    qrreader.Reader(backend="opencl")
    print("OPENCL OK")
except qrreader.BackendError as e:
    print("OPENCL BackendError", e)
"""


def probe(prelude="", env=None):
    code = PROBE.format(prelude=prelude)
    e = dict(os.environ, **(env or {}))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=120,
                       cwd=Path(__file__).parent)
    assert p.returncode == 0, p.stderr
    return p.stdout, p.stderr


def test_auto_without_a_gpu_is_the_compiled_cpu_backend():
    out, err = probe()
    assert "BACKEND cpu" in out and "fallback works" in out and "OPENCL OK" in out
    assert "WARN" not in err


def test_auto_on_a_named_opencl_device_uses_it():
    from qrreader.backends.devices import DEVICE_ENV
    out, err = probe(env={DEVICE_ENV: "cpu"})
    assert "BACKEND opencl" in out and "fallback works" in out and "WARN" not in err


def test_no_opencl_at_all_is_no_loss_without_a_gpu():
    out, err = probe(prelude="sys.modules['pyopencl'] = None  # as if pyopencl / an ICD loader were missing")
    assert "BACKEND cpu" in out and "fallback works" in out and "OPENCL BackendError" in out
    assert "WARN" not in err
    # the error says what to install, with apt and with pip
    assert all(p in out for p in ("python3-pyopencl", "pocl-opencl-icd", "pyopencl[pocl]")), out


def test_without_numba_compiled_the_cpu_backend_is_numpy_with_one_warning():
    out, err = probe(prelude="sys.modules['pyopencl'] = None", env={"NUMBA_DISABLE_JIT": "1"})
    assert "BACKEND numpy" in out and "fallback works" in out
    assert err.count("WARN") == 1 and "OpenCL unavailable" in err


def test_program_that_fails_to_build_falls_back(tmp_path):
    from qrreader.backends.devices import DEVICE_ENV
    (tmp_path / "threshold.cl").write_text((ROOT / "test" / "data" / "broken_kernels" / "threshold.cl").read_text())
    for f in (ROOT / "kernels").glob("*.cl"):
        if f.name != "threshold.cl":
            (tmp_path / f.name).write_text(f.read_text())
    out, err = probe(env={"QRREADER_KERNEL_DIR": str(tmp_path), DEVICE_ENV: "cpu"})
    assert "BACKEND cpu" in out and "fallback works" in out and "OPENCL BackendError" in out
    assert "failed to build" in err and err.count("WARN") == 1


def test_device_selection_by_parameter_and_environment():
    import qrreader
    from qrreader.backends.devices import DEVICE_ENV, list_devices
    devs = list_devices()
    assert devs, "PoCL (pyopencl[pocl]) should provide a CPU device"
    r = qrreader.Reader(backend="opencl", device="cpu")
    assert r.device_name
    with pytest.raises(qrreader.BackendError, match="no OpenCL device matches"):
        qrreader.Reader(backend="opencl", device="no-such-device")
    out, err = probe(env={DEVICE_ENV: "no-such-device"})
    assert "BACKEND cpu" in out and "no OpenCL device matches" in err


def test_open_backend_gives_what_was_asked_for_and_each_is_a_backend():
    from qrreader.backends import AutoBackend, Backend, CPUBackend, NumpyBackend, OpenCLBackend, open_backend
    np_be, cpu, ocl = open_backend("numpy", device="ignored"), open_backend("cpu"), open_backend("opencl")
    auto, named = open_backend("auto"), open_backend("auto", device="cpu")
    assert type(np_be) is NumpyBackend and type(cpu) is CPUBackend and type(ocl) is OpenCLBackend
    assert type(auto) is CPUBackend and type(named) is AutoBackend
    assert all(isinstance(b, Backend) for b in (np_be, cpu, ocl, named))
    assert (named.name, named.device_name) == ("opencl", ocl.device_name) and np_be.device_name is None
    named.set_profiling(True)          # the active backend's own methods pass through (bench/speed.py uses it)
    grey = render("protocol", scale=3)
    for be in (np_be, cpu, ocl, named):
        dark, rows, cols = be.threshold_scan(grey, 33, 10, 5, 8, 64)
        assert be.last_timing["hits"] == len(rows) + len(cols) > 0
    assert "k_scan_ms" in named.last_timing
    with pytest.raises(ValueError, match="backend must be one of"):
        open_backend("cuda")
    with pytest.raises(BackendError, match="no OpenCL device matches"):
        open_backend("opencl", device="no-such-device")


def test_kernels_are_found_in_the_source_tree_then_an_install_space(tmp_path, monkeypatch):
    from qrreader.backends import kernels
    monkeypatch.delenv(kernels.KERNEL_DIR_ENV, raising=False)
    assert kernels.kernel_dir() == ROOT / "kernels"
    monkeypatch.setenv(kernels.KERNEL_DIR_ENV, str(tmp_path))
    assert kernels.kernel_dirs()[0] == tmp_path
    # an install space: <prefix>/lib/python3/dist-packages/qrreader and <prefix>/share/qrreader/kernels
    site = tmp_path / "prefix" / "lib" / "python3" / "dist-packages"
    shutil.copytree(ROOT / "src" / "qrreader", site / "qrreader", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "kernels", tmp_path / "prefix" / "share" / "qrreader" / "kernels")
    code = "import qrreader.backends.kernels as k; print(k.__file__); print(k.kernel_dir())"
    env = {k: v for k, v in os.environ.items() if k != kernels.KERNEL_DIR_ENV}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       env=dict(env, PYTHONPATH=str(site)), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    where, found = p.stdout.split()
    assert where.startswith(str(site)) and found == str(tmp_path / "prefix" / "share" / "qrreader" / "kernels")
