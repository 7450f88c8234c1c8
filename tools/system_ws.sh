#!/usr/bin/env bash
# The ROS way, without the .venv: Debian's packages only (tools/debian-packages.txt plus python3-pyopencl,
# python3-pyzbar, python3-numba and pocl-opencl-icd), Debian's /usr/bin/python3, a catkin workspace outside the repository
# with a copy of the package in its src/. Builds it, checks that Debian's pyopencl + PoCL and Debian's Numba read
# exactly what NumPy reads (tools/check_backends.py), and runs the rostest replay there.
#   bash tools/system_ws.sh [WORKSPACE]      (default: a new temporary folder, removed afterwards)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mapfile -t apt_pkgs < <(sed 's/#.*//' "$root/tools/debian-packages.txt" | tr -s ' ' '\n' | grep -v '^$')
bash "$root/tools/apt-install.sh" "${apt_pkgs[@]}" python3-pyopencl python3-pyzbar pocl-opencl-icd python3-yaml \
  python3-numba

if [ -n "${1:-}" ]; then
  ws="$1"; mkdir -p "$ws"
else
  ws="$(mktemp -d /tmp/qrreader-system-ws.XXXXXX)"; temporary=1
fi
ws="$(cd "$ws" && pwd)"
echo "== workspace $ws (the package copied into src/qrreader)"
rm -rf "$ws/src/qrreader" "$ws/build" "$ws/devel"
mkdir -p "$ws/src/qrreader"
# what a clone holds: tracked and untracked files, nothing git ignores (.venv, build outputs)
if git -C "$root" rev-parse --git-dir >/dev/null 2>&1; then
  (cd "$root" && git ls-files -z --cached --others --exclude-standard | xargs -0 cp -P --parents -t "$ws/src/qrreader")
else
  (cd "$root" && tar --exclude='./.venv*' --exclude=./.ros --exclude=./build -cf - .) | tar -xf - -C "$ws/src/qrreader"
fi

# Debian's PoCL chosen explicitly through a vendors folder of its own: with the pyopencl wheel's PoCL
# also around, two platforms would appear (README, "Install it the ROS way").
icd_dir="$ws/opencl-vendors"
mkdir -p "$icd_dir"
cat /etc/OpenCL/vendors/pocl.icd > "$icd_dir/pocl.icd" 2>/dev/null || echo libpocl.so.2 > "$icd_dir/pocl.icd"

# A clean environment: no venv, no other python3 first on PATH (pyenv), no ROS variables from outside.
clean=(env -i "HOME=$HOME" "PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin" "LANG=C.UTF-8"
       "ROS_HOME=$ws/.ros" "OCL_ICD_VENDORS=$icd_dir" "POCL_CACHE_DIR=$ws/pocl-cache")
echo "== catkin_make with /usr/bin/python3"
(cd "$ws" && "${clean[@]}" catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON \
   > "$ws/build.log" 2>&1) || { tail -40 "$ws/build.log"; echo "catkin_make failed (log: $ws/build.log)"; exit 1; }

status=0
in_ws() { (cd "$ws" && "${clean[@]}" bash -c 'source devel/setup.bash && exec "$@"' bash "$@"); }
echo "== Debian's pyopencl and PoCL, and Debian's Numba, against NumPy"
in_ws /usr/bin/python3 src/qrreader/tools/check_backends.py src/qrreader/test/bags/demo.bag \
  src/qrreader/test/data/zxing || status=1
echo "== rostest qrreader replay.test (system python)"
in_ws rostest qrreader replay.test || { echo "rostest replay.test FAILED in the system-python workspace"; status=1; }
# the node must have read on the CPU backend compiled by Debian's Numba (auto without a GPU), not fallen back
grep -rqs "backend cpu" "$ws/.ros/log" || { echo "the node did not run on the cpu backend (logs: $ws/.ros/log)"; status=1; }
if [ -n "${temporary:-}" ]; then
  if [ $status -eq 0 ]; then rm -rf "$ws"; else echo "kept the workspace for a look: $ws"; fi
fi
exit $status
