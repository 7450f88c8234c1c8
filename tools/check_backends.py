#!/usr/bin/env python3
"""The OpenCL and the compiled CPU backends read exactly what the NumPy backend reads, on whatever pyopencl,
OpenCL driver and Numba this interpreter has (tools/system_ws.sh: Debian's python3-pyopencl, pocl-opencl-icd
and python3-numba).

    check_backends.py BAG_OR_IMAGE_FOLDER...

Exit 0 when every frame gives the same codes (texts, payload bytes, corners to 1e-6 px) on all three, at least
one code was read, the OpenCL reader really ran on OpenCL and the CPU one compiled (no fallback); 1 otherwise.
"""
import argparse
import sys
from pathlib import Path

import cv2
import numpy as np


def frames(path: Path):
    if path.is_dir():
        for p in sorted(path.iterdir()):
            img = cv2.imread(str(p), cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION)
            if img is not None:
                yield p.name, img
    else:
        import rosbag
        from cv_bridge import CvBridge
        bridge = CvBridge()
        with rosbag.Bag(str(path)) as bag:
            for i, (_, msg, _) in enumerate(bag.read_messages()):
                yield f"{path.name}#{i}", bridge.imgmsg_to_cv2(msg, "bgr8")


def codes(reader, img):
    return [(c.text, bytes(c.data), np.round(np.asarray(c.corners, np.float64), 6).tolist())
            for c in reader.decode(img)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("inputs", nargs="+", type=Path)
    args = ap.parse_args(argv)
    import pyopencl
    import qrreader
    print(f"pyopencl {'.'.join(map(str, pyopencl.VERSION))} from {Path(pyopencl.__file__).parent}")
    import numba
    ocl = qrreader.Reader(backend="opencl")
    cpu = qrreader.Reader(backend="cpu")
    ref = qrreader.Reader(backend="numpy")
    print(f"OpenCL device: {getattr(ocl, 'device_name', '?')}; numba {numba.__version__} from "
          f"{Path(numba.__file__).parent}")
    n_frames = n_codes = bad = 0
    for path in args.inputs:
        for name, img in frames(path):
            a, c, b = codes(ocl, img), codes(cpu, img), codes(ref, img)
            n_frames += 1
            n_codes += len(b)
            if a != b or c != b:
                bad += 1
                print(f"DIFFERENT {name}: opencl {a} cpu {c} numpy {b}")
    if ocl.backend_name != "opencl" or cpu.backend_name != "cpu":
        print(f"a reader fell back: {ocl.backend_name}, {cpu.backend_name}")
        return 1
    print(f"{n_frames} frames, {n_codes} codes, {bad} frames differ")
    return 0 if bad == 0 and n_codes > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
