"""A missing ZBar names what to install, apt and pip, for the part that is really missing (issue 16: the
node said "apt install libzbar0" with libzbar0 installed and the Python package pyzbar missing). The grid
decoder needs no ZBar: without it the reader warns once and reads the grids (crops are ZBar's);
decoder="zbar" cannot do without it and raises."""
import subprocess
import sys

import pytest

import qrreader
from qrreader.zbar import missing_hint

PROBE = r"""
import sys, ctypes.util, logging
logging.basicConfig(level=logging.WARNING, format="WARN %(message)s", stream=sys.stdout)
{prelude}
import qrreader
try:
    qrreader.Reader(backend="numpy", decoder="zbar")
except qrreader.BackendError as e:
    print("ERROR", e)
else:
    print("NO ERROR")
from conftest import render   # test/unit/conftest.py: the probe runs in test/unit, whose folder is on sys.path
r = qrreader.Reader(backend="numpy")
print("READ", [c.text for c in r.decode(render("no zbar needed", scale=4))])
"""


def probe(prelude):
    from pathlib import Path
    p = subprocess.run([sys.executable, "-c", PROBE.format(prelude=prelude)], capture_output=True, text=True,
                       timeout=120, cwd=Path(__file__).parent)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_pyzbar_missing_names_the_python_package_for_apt_and_pip():
    out = probe("sys.modules['pyzbar'] = None")        # import pyzbar -> ModuleNotFoundError
    assert out.startswith("ERROR ZBar is not available")
    assert "apt install python3-pyzbar" in out and "pip install pyzbar" in out
    assert "libzbar0" not in out
    # the grid decoder reads without it, after one warning
    assert "READ ['no zbar needed']" in out and out.count("WARN") == 1 and "crops are not read" in out


def test_libzbar_missing_names_the_library():
    # pyzbar present, its ctypes lookup finds no libzbar: ImportError("Unable to find zbar shared library")
    out = probe("ctypes.util.find_library = lambda name: None")
    assert out.startswith("ERROR ZBar is not available") and "apt install libzbar0" in out
    assert "Unable to find zbar shared library" in out


def test_with_both_present_there_is_no_error():
    assert probe("") == "NO ERROR\nREAD ['no zbar needed']\n"


@pytest.mark.parametrize("exc, want", [
    (ModuleNotFoundError("No module named 'pyzbar'", name="pyzbar"), "python3-pyzbar"),
    (ModuleNotFoundError("No module named 'pyzbar.wrapper'", name="pyzbar.wrapper"), "python3-pyzbar"),
    (ImportError("Unable to find zbar shared library"), "libzbar0"),
    (OSError("libzbar.so.0: cannot open shared object file"), "libzbar0"),
])
def test_hint_by_exception(exc, want):
    assert want in missing_hint(exc)
