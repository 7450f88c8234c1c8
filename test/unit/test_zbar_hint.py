"""A missing ZBar names what to install, apt and pip, for the part that is really missing (issue 16: the
node said "apt install libzbar0" with libzbar0 installed and the Python package pyzbar missing)."""
import subprocess
import sys

import pytest

import qrreader
from qrreader.zbar import missing_hint

PROBE = r"""
import sys, ctypes.util
{prelude}
import qrreader
try:
    qrreader.Reader(backend="numpy")
except qrreader.BackendError as e:
    print("ERROR", e)
else:
    print("NO ERROR")
"""


def probe(prelude):
    p = subprocess.run([sys.executable, "-c", PROBE.format(prelude=prelude)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_pyzbar_missing_names_the_python_package_for_apt_and_pip():
    out = probe("sys.modules['pyzbar'] = None")        # import pyzbar -> ModuleNotFoundError
    assert out.startswith("ERROR ZBar is not available")
    assert "apt install python3-pyzbar" in out and "pip install pyzbar" in out
    assert "libzbar0" not in out


def test_libzbar_missing_names_the_library():
    # pyzbar present, its ctypes lookup finds no libzbar: ImportError("Unable to find zbar shared library")
    out = probe("ctypes.util.find_library = lambda name: None")
    assert out.startswith("ERROR ZBar is not available") and "apt install libzbar0" in out
    assert "Unable to find zbar shared library" in out


def test_with_both_present_there_is_no_error():
    assert probe("") == "NO ERROR\n"


@pytest.mark.parametrize("exc, want", [
    (ModuleNotFoundError("No module named 'pyzbar'", name="pyzbar"), "python3-pyzbar"),
    (ModuleNotFoundError("No module named 'pyzbar.wrapper'", name="pyzbar.wrapper"), "python3-pyzbar"),
    (ImportError("Unable to find zbar shared library"), "libzbar0"),
    (OSError("libzbar.so.0: cannot open shared object file"), "libzbar0"),
])
def test_hint_by_exception(exc, want):
    assert want in missing_hint(exc)
