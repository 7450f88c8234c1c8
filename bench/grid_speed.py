#!/usr/bin/env python3
"""The grid decoder alone (qrreader.qr.read_grid, issue 27): time per grid by version and level (a byte segment of
ASCII text filling the symbol), clean and with half of each block's correction capacity used, against ZBar on the same symbol drawn at 2 px a module (the route
the grid decoder replaced) and zxing-cpp on it at 1 px a module.

    .venv/bin/python -m bench.grid_speed [--repeat 200]

Median and p90 of --repeat calls each (one process; compare within a run).
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _times(fn, repeat):
    fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(1e6 * (time.perf_counter() - t0))
    return np.median(out), np.percentile(out, 90)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args(argv)
    import segno
    from qrreader.qr import layout, read_grid
    from qrreader.qr.blocks import blocks
    from qrreader.rectify import draw_grid
    from qrreader.zbar import ZBar
    try:
        import zxingcpp
    except ImportError:
        zxingcpp = None
    rng = np.random.default_rng(0)
    zbar = ZBar()
    print("| symbol | grid decoder, clean: median / p90 µs | with errors (half capacity) | ZBar on its 2 px drawing |"
          " zxing-cpp on a 1 px drawing |")
    print("|---|---|---|---|---|")
    for v, lv in ((1, "M"), (5, "M"), (10, "Q"), (20, "M"), (40, "L"), (40, "H")):
        b = blocks(v, lv)
        cap = int(sum(ln - b.ec for ln in b.lengths))
        text = "".join(chr(c) for c in rng.integers(97, 123, cap - 3))      # a lower-case ASCII text, filling it
        q = segno.make_qr(text, version=v, error=lv.lower(), boost_error=False, mode="byte")
        g = np.array(q.matrix, bool)
        assert read_grid(g)[0] is not None
        # half of each block's capacity: damage() puts one block past it, so take the blocks within
        h = g.copy()
        size = g.shape[0]
        order = layout.data_order(size)
        where = np.empty(len(b.order), np.int64)
        where[b.order] = np.arange(len(b.order))
        flat = h.ravel()
        for off, ln in zip(b.offsets, b.lengths):
            for p in rng.choice(int(ln), (b.ec - b.protection) // 4, replace=False) + off:
                flat[order[8 * where[p] + rng.integers(8)]] ^= True
        got = read_grid(h)[0]
        assert got is not None and got.errors > 0
        clean = _times(lambda: read_grid(g), args.repeat)
        noisy = _times(lambda: read_grid(h), args.repeat)
        pic = draw_grid(g, size)
        zb = _times(lambda: zbar.read(pic), max(10, args.repeat // 10))
        zx = "-"
        if zxingcpp is not None:
            one = np.kron(np.pad(~g, 4, constant_values=True).astype(np.uint8) * 255, np.ones((1, 1), np.uint8))
            t = _times(lambda: zxingcpp.read_barcodes(one, formats=zxingcpp.BarcodeFormat.QRCode), max(10, args.repeat // 10))
            zx = f"{t[0]:.0f} / {t[1]:.0f}"
        print(f"| v{v}-{lv} ({size}x{size}, {len(b.lengths)} blocks) | {clean[0]:.0f} / {clean[1]:.0f} | "
              f"{noisy[0]:.0f} / {noisy[1]:.0f} ({got.errors} codewords) | {zb[0]:.0f} / {zb[1]:.0f} | {zx} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
