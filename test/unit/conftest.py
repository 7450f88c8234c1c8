"""Test-only generators of QR images with known geometry (segno renders, OpenCV warps)."""
import io
from pathlib import Path

import cv2
import numpy as np
import pytest
import segno

DATA = Path(__file__).resolve().parent.parent / "data"


def render(payload, scale=6, border=4, error="m", version=None) -> np.ndarray:
    """Grey uint8 image of a QR code; the code's outer corners are at border*scale .. (border+n)*scale."""
    q = segno.make_qr(payload, error=error, version=version)
    buf = io.BytesIO()
    q.save(buf, kind="png", scale=scale, border=border)
    return cv2.imdecode(np.frombuffer(buf.getvalue(), np.uint8), cv2.IMREAD_GRAYSCALE)


def modules(payload, error="m", version=None) -> int:
    return segno.make_qr(payload, error=error, version=version).symbol_size(border=0)[0]


def place(code: np.ndarray, modules_per_side: int, scale: int, border: int, corners_dst, shape=(480, 640),
          background=200, noise=0, seed=0):
    """Warp a rendered code onto a frame so that its outer corners (TL, TR, BR, BL) land on corners_dst."""
    lo, hi = border * scale, (border + modules_per_side) * scale
    src = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], np.float32)
    h = cv2.getPerspectiveTransform(src, np.asarray(corners_dst, np.float32))
    frame = cv2.warpPerspective(code, h, (shape[1], shape[0]), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=background)
    # paint the frame outside the warped code's quiet zone with the background
    mask = cv2.warpPerspective(np.full_like(code, 255), h, (shape[1], shape[0]), flags=cv2.INTER_NEAREST)
    frame = np.where(mask > 0, frame, background).astype(np.uint8)
    if noise:
        rng = np.random.default_rng(seed)
        frame = np.clip(frame.astype(np.int16) + rng.normal(0, noise, frame.shape), 0, 255).astype(np.uint8)
    return frame


def compiled_and_interpreted(script: str, tmp_path) -> tuple:
    """The JSON that `script` prints, run once with Numba compiling and once with NUMBA_DISABLE_JIT=1, each in a
    fresh interpreter; asserts that its first item, jit.compiled(), says which run was which."""
    import json
    import os
    import subprocess
    import sys
    path = tmp_path / "run.py"
    path.write_text(script)
    runs = []
    for disable in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=disable)
        res = subprocess.run([sys.executable, str(path)], env=env, capture_output=True, text=True, check=True)
        runs.append(json.loads(res.stdout))
    assert runs[0][0] is True and runs[1][0] is False
    return runs[0][1:], runs[1][1:]


@pytest.fixture(scope="session")
def numpy_reader():
    import qrreader
    return qrreader.Reader(backend="numpy")


@pytest.fixture(scope="session")
def opencl_reader():
    import qrreader
    return qrreader.Reader(backend="opencl")
