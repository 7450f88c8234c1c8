#!/usr/bin/env bash
# The library tests (test/unit) on Python 3.8, the interpreter of ROS Noetic on Ubuntu 20.04, in .venv38
# (the library only: no ROS there). setup.py's python_requires says >=3.8 because of this run.
# The interpreter: $QRREADER_PY38, else pyenv's 3.8.*, else python3.8 on PATH, else (CI=true only) one
# that uv (from PyPI) installs. Without one it says so and exits 1 under CI, 0 elsewhere.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

find_py38() {
  local c
  for c in "${QRREADER_PY38:-}" "$(ls -d "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.8.*/bin/python 2>/dev/null | sort -V | tail -1)" \
           "$(command -v python3.8 || true)"; do
    if [ -n "$c" ] && [ -x "$c" ] && "$c" -c 'import sys; assert sys.version_info[:2] == (3, 8)' 2>/dev/null; then
      echo "$c"; return 0
    fi
  done
  if [ "${CI:-}" = "true" ]; then
    # a fresh Debian 12 has no 3.8: uv fetches a standalone CPython build
    /usr/bin/python3 -m venv .venv-uv >/dev/null && .venv-uv/bin/pip install -q uv >/dev/null \
      && .venv-uv/bin/uv python install 3.8 >/dev/null && .venv-uv/bin/uv python find 3.8 && return 0
  fi
  return 1
}

if ! py38="$(find_py38)"; then
  echo "no Python 3.8 found (pyenv install 3.8, or QRREADER_PY38=/path/to/python3.8)"
  [ "${CI:-}" = "true" ] && exit 1
  exit 0
fi
if [ ! -x .venv38/bin/python ] || ! .venv38/bin/python -c 'import sys; assert sys.version_info[:2] == (3, 8)' 2>/dev/null; then
  echo "== creating .venv38 from $py38"
  rm -rf .venv38
  "$py38" -m venv .venv38
fi
stamp=.venv38/.qrreader-reqs
want="$(cat requirements.txt requirements-dev.txt constraints.txt setup.py | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "== installing Python packages into .venv38"
  # the same requirements; pip picks the newest releases that still support 3.8 (numpy 1.24, pyopencl 2025.1)
  .venv38/bin/pip install -q --disable-pip-version-check -c constraints.txt -r requirements-dev.txt
  .venv38/bin/pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
  echo "$want" > "$stamp"
fi
.venv38/bin/python -c 'import sys; print("Python", sys.version.split()[0])'
# Deselected: the bench's zxingcpp-fast peer passes try_invert, a keyword of zxing-cpp 3.x, which needs
# Python 3.9; 3.8 gets zxing-cpp 2.3 (a bench peer, not the library). The pip test builds the same wheel as on
# 3.11 and compiles every Numba function again in a fresh venv (6 min here): once per CI is enough.
exec .venv38/bin/python -m pytest -q -p no:cacheprovider test/unit \
  --deselect test/unit/test_bench_front.py::test_front_end_to_end --ignore test/unit/test_pip_install.py
