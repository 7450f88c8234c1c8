"""The compiled stages run as plain Python under NUMBA_DISABLE_JIT=1 (jit.py) to the same answers: a whole reading,
end to end, on small frames (each compiled function has its own test beside its module's tests as well)."""
import json

from conftest import compiled_and_interpreted

_SCRIPT = r"""
import json
import cv2
import numpy as np
import qrreader
from qrreader import jit, warmup

frames = [warmup.picture(warmup.symbol())]
damaged = warmup.symbol().copy()
damaged[10:13, 14:18] ^= True
tilted = warmup.picture(damaged)
h = cv2.getPerspectiveTransform(np.float32([[0, 0], [200, 0], [200, 200], [0, 200]]),
                                np.float32([[12, 6], [190, 20], [178, 196], [4, 185]]))
frames.append(cv2.warpPerspective(tilted, h, (200, 200), flags=cv2.INTER_LINEAR, borderValue=230))
frames.append(np.ascontiguousarray(255 - frames[1]))
out = []
for effort in ("thorough", "fast"):
    r = qrreader.Reader(effort=effort, backend="cpu")
    for g in frames:
        for c in r.decode(g):
            out.append([effort, c.text, c.errors, np.round(c.corners, 6).tolist()])
print(json.dumps([jit.compiled(), out]))
"""


def test_a_reading_is_the_same_interpreted(tmp_path):
    compiled, interpreted = compiled_and_interpreted(_SCRIPT, tmp_path)
    assert compiled == interpreted
    texts = [row[1] for row in compiled[0]]
    assert texts.count("qrreader warm-up") >= 4          # plain and tilted with errors, at both levels
