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

if [ -d test/ros ] || [ -d test/rostest ]; then
  # shellcheck disable=SC1091
  source .venv/bin/activate
  set +u; source ws/devel/setup.bash; set -u
  export ROS_HOME="$root/.ros"
  if [ -d test/ros ]; then
    echo "== node tests (pytest with a real roscore)"
    $py -m pytest -q test/ros || status=1
  fi
  if command -v catkin_lint >/dev/null; then
    echo "== catkin_lint -W2 --strict"
    catkin_lint -W2 --strict -q ws/src/qrreader || status=1
  fi
  if [ -d test/rostest ]; then
    echo "== rostest"
    for t in test/rostest/*.test; do
      # rostest's own exit code (not --text, which returns 0 on failure)
      rostest qrreader "$(basename "$t")" || { echo "rostest $(basename "$t") FAILED"; status=1; }
    done
  fi
fi
exit $status
