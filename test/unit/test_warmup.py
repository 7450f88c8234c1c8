"""warm_up compiles (or loads) every compiled function a frame uses, with the argument types the frame gives it:
after it, no frame compiles anything (a Numba compile on a node's frame is seconds in its latency tail)."""
import json
import os
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data"

_SCRIPT = r"""
import importlib, json, pkgutil, sys
import cv2, numpy as np
from numba.core.registry import CPUDispatcher
import qrreader

def signatures():
    out = {}
    for info in pkgutil.walk_packages(qrreader.__path__, "qrreader."):
        if ".ros" in info.name:
            continue
        mod = importlib.import_module(info.name)
        for name, f in vars(mod).items():
            if isinstance(f, CPUDispatcher) and f.__module__ == mod.__name__:
                out[f"{info.name}.{name}"] = [str(s) for s in f.signatures]
    return out

readers = [qrreader.Reader(effort=e, backend="cpu") for e in ("thorough", "balanced", "fast")]
for r in readers:
    qrreader.warm_up(r)
before = signatures()
codes = 0
for path in sys.argv[1:]:
    grey = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    for r in readers:
        codes += len(r.decode(grey))
        codes += len(r.decode(np.ascontiguousarray(255 - grey[::2, ::2])))
after = signatures()
print(json.dumps([codes, {k: v for k, v in after.items() if v != before.get(k)}]))
"""


def test_no_frame_compiles_after_warm_up(tmp_path):
    images = sorted(str(p) for p in (DATA / "zxing").iterdir() if p.suffix in (".png", ".jpg", ".webp"))
    images += sorted(str(p) for p in (DATA / "falsepositives").iterdir() if p.suffix in (".png", ".jpg"))[:4]
    script = tmp_path / "run.py"
    script.write_text(_SCRIPT)
    res = subprocess.run([sys.executable, str(script), *images], env=dict(os.environ, NUMBA_DISABLE_JIT="0"),
                         capture_output=True, text=True, check=True, timeout=900)
    codes, compiled = json.loads(res.stdout.strip().splitlines()[-1])
    assert codes > 40                     # the frames read codes: registration, refits and ZBar ran
    assert compiled == {}, f"compiled on a frame after warm_up: {compiled}"
