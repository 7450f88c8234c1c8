#!/usr/bin/env bash
ls /etc/OpenCL/vendors; ldconfig -p | grep -i opencl
# GPU check of the OpenCL backend (issue 5), offline, a few minutes at most:
#   1. which OpenCL ICDs exist (an NVIDIA driver without its nvidia.icd gets one in a temp folder),
#   2. a Python with numpy, opencv-python-headless and pyopencl (this checkout's .venv, $PYTHON, or a venv
#      built from the wheels in WHEEL_DIR with pip --no-index),
#   3. every OpenCL device: results bit-identical to the NumPy backend (generated frames, odd shapes),
#   4. per-kernel device times (profiling events), upload / readback, host wall and CPU per call, at 1080p
#      and 4K; a small sweep of the GPU segment lengths; whole-frame Reader times when ZBar is there,
#   5. a short table with the issue's GPU targets (1080p: kernels <= 0.3 ms, host CPU <= 2 ms).
#
# usage: bench/gpu_check.sh [WHEEL_DIR]   (env: PYTHON, RUNS=30, QUICK=1 for fewer runs, LAYOUTS=gpu,cpu to force)
set -u
cd "$(dirname "$0")/.."
WHEELS="${1:-${WHEELS:-}}"
echo "== $(date -u +%FT%TZ) $(uname -n) $(nproc) CPUs"
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader

# --- 1. ICD: NVIDIA's library without its vendor file
ICD_DIR=""
if ! ls /etc/OpenCL/vendors/*.icd 2>/dev/null | xargs -r grep -l -i nvidia >/dev/null 2>&1; then
    NVLIB=$(ldconfig -p | awk '/libnvidia-opencl\.so\.1/ {print $NF; exit}')
    if [ -z "$NVLIB" ]; then
        NVLIB=$(ls /usr/lib/x86_64-linux-gnu/libnvidia-opencl.so.1 /usr/lib64/libnvidia-opencl.so.1 \
                   /usr/local/nvidia/lib64/libnvidia-opencl.so.1 2>/dev/null | head -1)
    fi
    if [ -n "$NVLIB" ]; then
        ICD_DIR=$(mktemp -d /tmp/qrreader-icd.XXXXXX)
        echo "$NVLIB" > "$ICD_DIR/nvidia.icd"
        cp /etc/OpenCL/vendors/*.icd "$ICD_DIR/" 2>/dev/null || true
        echo "== wrote $ICD_DIR/nvidia.icd -> $NVLIB"
    else
        echo "== no libnvidia-opencl.so.1 found"
    fi
fi

# --- 2. Python
pick_python() {
    for p in "${PYTHON:-}" .venv/bin/python python3; do
        [ -n "$p" ] || continue
        if "$p" -c "import numpy, cv2, pyopencl" 2>/dev/null; then echo "$p"; return 0; fi
    done
    return 1
}
PY=$(pick_python || true)
if [ -z "$PY" ] && [ -n "$WHEELS" ]; then
    VENV=/tmp/qrreader-gpu-venv
    echo "== building $VENV from $WHEELS (offline)"
    python3 -m venv "$VENV" || exit 1
    "$VENV/bin/pip" install -q --no-index --find-links "$WHEELS" "numpy<2" "opencv-python-headless<4.12" pyopencl \
        || exit 1
    for opt in segno pyzbar zxing-cpp; do
        "$VENV/bin/pip" install -q --no-index --find-links "$WHEELS" "$opt" 2>/dev/null || echo "   (no $opt wheel)"
    done
    PY="$VENV/bin/python"
fi
if [ -z "$PY" ]; then
    echo "no Python with numpy, cv2 and pyopencl; give a wheel folder: bench/gpu_check.sh WHEEL_DIR"; exit 1
fi
echo "== python: $PY ($("$PY" -c 'import sys; print(sys.version.split()[0])'))"

if [ -n "$ICD_DIR" ]; then
    # keep the pyopencl wheel's own PoCL visible next to the NVIDIA driver
    POCL=$("$PY" -c "import pathlib, pyopencl; l = sorted((pathlib.Path(pyopencl.__file__).parent / '.libs').glob('libpocl*.so*')); print(l[0] if l else '')" 2>/dev/null)
    [ -n "$POCL" ] && echo "$POCL" > "$ICD_DIR/pocl.icd"
    export OCL_ICD_VENDORS="$ICD_DIR"
    echo "== OCL_ICD_VENDORS=$OCL_ICD_VENDORS: $(ls "$ICD_DIR")"
fi

# --- 3-5. checks and timings
export PYTHONPATH="$PWD/src:$PWD:${PYTHONPATH:-}"   # qrreader from this checkout, bench as a package
exec "$PY" - <<'EOF'
import os, statistics, sys, time
import numpy as np

RUNS = int(os.environ.get("RUNS", "10" if os.environ.get("QUICK") else "30"))
import pyopencl as cl
from qrreader.backends import NumpyBackend, OpenCLBackend
from qrreader.backends.devices import list_devices
from qrreader.threshold import auto_window

devs = list_devices()
print("== OpenCL devices:")
for p, n, t, d in devs:
    print(f"   {p}: {n} [{t}] CUs={d.max_compute_units} {d.version} global={d.global_mem_size >> 20} MiB")
if not devs:
    sys.exit("no OpenCL device")


def frames():
    out = []
    try:
        from bench.synth import make_frame
        try:
            import zxingcpp  # noqa: F401
            req = True
        except ImportError:
            req = False
        for w, h in ((1920, 1080), (3840, 2160)):
            for n in (0, 1, 5):
                out.append((f"{h}p-{n}" if h == 1080 else f"4K-{n}", make_frame(w, h, n, 0, require_zxing=req).grey))
    except ImportError as e:       # no segno: blobs and stripes instead of codes
        print(f"   (no synth frames: {e}; random frames instead)")
        rng = np.random.default_rng(0)
        for w, h in ((1920, 1080), (3840, 2160)):
            import cv2
            g = cv2.resize(rng.integers(0, 256, (h // 16, w // 16), dtype=np.uint8), (w, h),
                           interpolation=cv2.INTER_NEAREST)
            out.append((f"{h}p-rnd" if h == 1080 else "4K-rnd", g))
    return out


FR = frames()
rng = np.random.default_rng(1)
ODD = [(rng.integers(0, 2, s, dtype=np.uint8) * 200 + 20).astype(np.uint8)
       for s in [(1, 1), (1, 100), (100, 1), (13, 9), (97, 131), (33, 250)]]
ref = NumpyBackend()


def same(a, b):
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("line", "pos2", "width", "pol"))


def med(v):
    return statistics.median(v) if v else float("nan")


rows = []
for pname, dname, dtype, dev in devs:
    sel = f"{pname}: {dname}"
    layouts = (os.environ["LAYOUTS"].split(",") if os.environ.get("LAYOUTS")
               else ["gpu"] if "GPU" in dtype else ["cpu"])
    for layout in layouts:
        try:
            be = OpenCLBackend(sel, layout=layout)
        except Exception as e:
            print(f"!! {sel} [{layout}]: {e}")
            continue
        # 3. bit-identical
        bad = 0
        for name, g in FR + [(f"odd{g.shape}", g) for g in ODD]:
            for window, c in ((auto_window(*g.shape), 10), (33, 10), (3, 0)):
                d1, r1, c1 = be.threshold_scan(g, window, c, 5, 8, 64)
                d2, r2, c2 = ref.threshold_scan(g, window, c, 5, 8, 64)
                if not (np.array_equal(d1, d2) and same(r1, r2) and same(c1, c2)):
                    bad += 1
                    print(f"!! MISMATCH {sel} [{layout}] {name} window={window} c={c}: dark "
                          f"{np.array_equal(d1, d2)} rows {len(r1)}/{len(r2)} cols {len(c1)}/{len(c2)}")
        print(f"== {sel} [{layout}]: bit-identical to NumPy: {'yes' if not bad else f'NO ({bad} mismatches)'}")
        # stage 4's nearest-pattern kernel (kernels/grouping.cl): the same nearest wherever NumPy's search is exact
        pts = rng.uniform(0, 1900, (300, 2)).astype(np.float32)
        pts[200:250] = pts[:50]                              # exact ties: the smaller index wins
        pred = np.concatenate([pts[:50], rng.uniform(-50, 1950, (70000, 2)).astype(np.float32)])
        ea, eb = rng.integers(0, 300, len(pred)), rng.integers(0, 300, len(pred))
        reach = rng.uniform(1, 200, len(pred))
        wd, wi = ref.nearest_thirds(pts, pred, ea, eb, reach)
        t0 = time.perf_counter()
        gd, gi = be.nearest_thirds(pts, pred, ea, eb, reach)
        t_nt = 1e3 * (time.perf_counter() - t0)
        near = wd <= reach.astype(np.float32) ** 2 * 0.999
        ok = np.array_equal(gd[near], wd[near]) and np.array_equal(gi[near], wi[near]) and np.all(gd <= wd)
        print(f"== {sel} [{layout}]: nearest_thirds (70,050 predictions x 300 patterns) the same as NumPy: "
              f"{'yes' if ok else 'NO'}; {t_nt:.1f} ms wall (first call)")
        # 4. timings
        for name, g in FR:
            if not name.endswith(("-5", "-rnd")):
                continue
            w = auto_window(*g.shape)
            be.set_profiling(False)
            for _ in range(3):
                be.threshold_scan(g, w, 10, 5, 8, 64)
            wall, cpu = [], []
            for _ in range(RUNS):
                c0, t0 = time.process_time(), time.perf_counter()
                be.threshold_scan(g, w, 10, 5, 8, 64)
                wall.append(1e3 * (time.perf_counter() - t0))
                cpu.append(1e3 * (time.process_time() - c0))
            be.set_profiling(True)
            be.threshold_scan(g, w, 10, 5, 8, 64)
            prof = []
            for _ in range(RUNS):
                be.threshold_scan(g, w, 10, 5, 8, 64)
                prof.append(dict(be.last_timing))
            be.set_profiling(False)
            k = {key: med([p[key] for p in prof]) for key in prof[0] if key.endswith("_ms")}
            rows.append(dict(device=f"{dname[:28]} [{layout}]", frame=name, wall=med(wall), cpu=med(cpu),
                             best=min(wall), **k, hits=prof[-1]["hits"]))
        # segment sweep (GPU layout only, 1080p)
        if layout == "gpu":
            g = next((g for n, g in FR if n.startswith("1080")), FR[0][1])
            w = auto_window(*g.shape)
            print(f"   segment sweep on {g.shape[1]}x{g.shape[0]} (median device ms of the three kernels):")
            for seg in (dict(rows=64, cols=32, scan_rows=64, scan_cols=32), dict(rows=128, cols=64, scan_rows=128, scan_cols=64),
                        dict(rows=256, cols=128, scan_rows=256, scan_cols=128), dict(rows=64, cols=64, scan_rows=64, scan_cols=64),
                        dict(rows=128, cols=32, scan_rows=128, scan_cols=32), dict(rows=32, cols=16, scan_rows=32, scan_cols=16)):
                b2 = OpenCLBackend(sel, layout="gpu", segments=seg, profile=True)
                for _ in range(3):
                    b2.threshold_scan(g, w, 10, 5, 8, 64)
                ks = []
                for _ in range(max(5, RUNS // 3)):
                    b2.threshold_scan(g, w, 10, 5, 8, 64)
                    ks.append(dict(b2.last_timing))
                print("     ", seg, " ".join(f"{n}={med([t[f'k_{n}_ms'] for t in ks]):.3f}" for n in ("rows", "cols", "scan")),
                      f"sum={med([t['kernels_ms'] for t in ks]):.3f}")
            # does skipping 8 equal pixels at a time (rows, walk-back) pay on this device? (none measured on PoCL)
            from qrreader.backends.kernels import kernel_source
            for opt in ([], ["-DQR_NO_SKIP8"]):
                b2 = OpenCLBackend(sel, layout="gpu", profile=True)
                prg = cl.Program(b2.ctx, kernel_source()).build(options=opt)
                b2._k_rows, b2._k_cols, b2._k_scan = prg.box_rows, prg.threshold_cols, prg.finder_scan
                ok = True
                for _ in range(3):
                    d1, r1, c1 = b2.threshold_scan(g, w, 10, 5, 8, 64)
                d2, r2, c2 = ref.threshold_scan(g, w, 10, 5, 8, 64)
                ok = np.array_equal(d1, d2) and same(r1, r2) and same(c1, c2)
                ks = []
                for _ in range(max(5, RUNS // 3)):
                    b2.threshold_scan(g, w, 10, 5, 8, 64)
                    ks.append(b2.last_timing["k_scan_ms"])
                print(f"      finder_scan {' '.join(opt) or 'with 8-pixel skips'}: {med(ks):.3f} ms (identical: {ok})")

# whole frame: Reader (needs ZBar)
whole = []
try:
    import qrreader
    readers = [("numpy", qrreader.Reader(backend="numpy"))]
    for pname, dname, dtype, dev in devs:
        readers.append((f"opencl {dname[:24]}", qrreader.Reader(backend="opencl", device=f"{pname}: {dname}")))
    for name, g in FR:
        for rn, r in readers:
            r.decode(g)
            wall, cpu = [], []
            for _ in range(max(3, RUNS // 5)):
                c0, t0 = time.process_time(), time.perf_counter()
                out = r.decode(g)
                wall.append(1e3 * (time.perf_counter() - t0))
                cpu.append(1e3 * (time.process_time() - c0))
            lt = r.last_timing
            whole.append((name, rn, med(wall), med(cpu), len(out), lt.get("passes"), lt.get("threshold_scan_ms"),
                          lt.get("finders_ms"), lt.get("corners_decode_ms")))
except Exception as e:   # no ZBar (libzbar0) on this machine
    print(f"   (whole-frame Reader times skipped: {type(e).__name__}: {e})")

print("\n## threshold_scan per call (median of", RUNS, "runs; ms)")
print("| device [layout] | frame | wall | best | host CPU | kernels | rows | cols | scan | upload | readback | device span | host post | hits |")
print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for r in rows:
    print(f"| {r['device']} | {r['frame']} | {r['wall']:.3f} | {r['best']:.3f} | {r['cpu']:.3f} | {r.get('kernels_ms', 0):.3f} | "
          f"{r.get('k_rows_ms', 0):.3f} | {r.get('k_cols_ms', 0):.3f} | {r.get('k_scan_ms', 0):.3f} | {r.get('upload_ms', 0):.3f} | "
          f"{r.get('readback_ms', 0):.3f} | {r.get('device_span_ms', 0):.3f} | {r.get('host_ms', 0):.3f} | {r['hits']} |")
if whole:
    print("\n## whole frame: Reader.decode (median; ms)")
    print("| frame | reader | wall | CPU | codes | passes | threshold_scan | finders | corners_decode |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for w in whole:
        print(f"| {w[0]} | {w[1]} | {w[2]:.1f} | {w[3]:.1f} | {w[4]} | {w[5]} | {w[6]:.1f} | {w[7]:.1f} | {w[8]:.1f} |")
print("\n## GPU targets (1080p, 5 codes; threshold_scan)")
for r in rows:
    if "[gpu]" in r["device"] and r["frame"].startswith("1080"):
        print(f"- {r['device']}: kernels {r.get('kernels_ms', 0):.3f} ms (<= 0.3 {'ok' if r.get('kernels_ms', 9) <= 0.3 else 'NO'}), "
              f"host CPU {r['cpu']:.3f} ms (<= 2 {'ok' if r['cpu'] <= 2 else 'NO'}), wall {r['wall']:.3f} ms")
EOF
