#!/usr/bin/env bash
# Run every test; exit non-zero when any fails. Sets up what it needs first (tools/setup.sh).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"
bash tools/setup.sh
py=.venv/bin/python
status=0

echo "== library tests (pytest, no ROS)"
$py -m pytest -q test/unit || status=1

echo "== library tests on Python 3.8 (ROS Noetic's; tools/py38.sh)"
bash tools/py38.sh || status=1

if [ -d test/ros ] || [ -d test/rostest ]; then
  # shellcheck disable=SC1091
  source tools/env.sh
  export ROS_HOME="$root/.ros"
  if [ -d test/ros ]; then
    echo "== node tests (pytest with a real roscore)"
    $py -m pytest -q test/ros || status=1
  fi
  if command -v catkin_lint >/dev/null; then
    echo "== catkin_lint -W2 --strict"
    catkin_lint -W2 --strict -q "$(tools/ws-path)/src/qrreader" || status=1
  fi
  if [ -d test/rostest ]; then
    echo "== rostest"
    for t in test/rostest/*.test; do
      # rostest's own exit code (not --text, which returns 0 on failure)
      rostest qrreader "$(basename "$t")" || { echo "rostest $(basename "$t") FAILED"; status=1; }
    done
  fi
  echo "== the package with Debian's packages only: /usr/bin/python3, no .venv (tools/system_ws.sh)"
  bash tools/system_ws.sh || status=1
fi
exit $status
