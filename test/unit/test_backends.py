"""Backend choice and the fallback to NumPy, in fresh interpreters (the OpenCL program is built once per process)."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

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
    print("OPENCL BackendError")
"""


def probe(prelude="", env=None):
    code = PROBE.format(prelude=prelude)
    e = dict(os.environ, **(env or {}))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=120,
                       cwd=Path(__file__).parent)
    assert p.returncode == 0, p.stderr
    return p.stdout, p.stderr


def test_auto_uses_opencl_when_there_is_a_device():
    out, err = probe()
    assert "BACKEND opencl" in out and "fallback works" in out and "OPENCL OK" in out
    assert "WARN" not in err


def test_no_opencl_at_all_falls_back_to_numpy_with_one_warning():
    out, err = probe(prelude="sys.modules['pyopencl'] = None  # as if pyopencl / an ICD loader were missing")
    assert "BACKEND numpy" in out and "fallback works" in out and "OPENCL BackendError" in out
    assert err.count("WARN") == 1 and "OpenCL unavailable" in err


def test_program_that_fails_to_build_falls_back(tmp_path):
    (tmp_path / "threshold.cl").write_text((ROOT / "test" / "data" / "broken_kernels" / "threshold.cl").read_text())
    (tmp_path / "finder_scan.cl").write_text((ROOT / "kernels" / "finder_scan.cl").read_text())
    out, err = probe(env={"QRREADER_KERNEL_DIR": str(tmp_path)})
    assert "BACKEND numpy" in out and "fallback works" in out and "OPENCL BackendError" in out
    assert "failed to build" in err


def test_device_selection_by_parameter_and_environment():
    import qrreader
    from qrreader.opencl import DEVICE_ENV, list_devices
    devs = list_devices()
    assert devs, "PoCL (pyopencl[pocl]) should provide a CPU device"
    r = qrreader.Reader(backend="opencl", device="cpu")
    assert r.device_name
    with pytest.raises(qrreader.BackendError, match="no OpenCL device matches"):
        qrreader.Reader(backend="opencl", device="no-such-device")
    out, err = probe(env={DEVICE_ENV: "no-such-device"})
    assert "BACKEND numpy" in out
