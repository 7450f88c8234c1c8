#!/usr/bin/env bash
# Set up everything qrreader needs on a Debian 12 machine (run as root; idempotent):
#   1. Debian packages (tools/debian-packages.txt): ROS 1 (rospy, catkin, rostest, rosbag), cv_bridge, libzbar0,
#      dynamic_reconfigure, tf2_ros, diagnostic_updater, visualization_msgs
#   2. .venv made from Debian's /usr/bin/python3 (--system-site-packages, so rospy and cv_bridge import)
#   3. qrreader installed into it (editable), console scripts in .venv/bin
#   4. the catkin workspace outside the repository (tools/ws-path; its src/qrreader: links to this
#      repository's entries), built with catkin_make; `source tools/env.sh` enters both
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

# tools/debian-packages.txt: the ROS package's own list (also used by tools/system_ws.sh); python3-venv for .venv
mapfile -t apt_pkgs < <(sed 's/#.*//' tools/debian-packages.txt | tr -s ' ' '\n' | grep -v '^$')
bash tools/apt-install.sh python3-venv "${apt_pkgs[@]}"
# roslaunch/rostest resolve localhost
grep -qE '^127\.0\.0\.1\s+.*\blocalhost\b' /etc/hosts 2>/dev/null || echo "127.0.0.1 localhost" >> /etc/hosts || true

# Always Debian's interpreter: another python3 may be first on PATH and cannot import rospy.
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c 'import rospy' 2>/dev/null; then
  echo "== creating .venv from /usr/bin/python3"
  rm -rf .venv
  /usr/bin/python3 -m venv --system-site-packages .venv
fi
stamp=.venv/.qrreader-reqs
want="$(cat requirements.txt requirements-dev.txt constraints.txt setup.py | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "== installing Python packages into .venv"
  .venv/bin/pip install -q --disable-pip-version-check -c constraints.txt -r requirements-dev.txt
  .venv/bin/pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
  echo "$want" > "$stamp"
fi

if [ -f CMakeLists.txt ]; then
  ws="$(tools/ws-path)"
  # The workspace used to be ws/ in the repository: a second copy of the package for roslaunch to find
  # once the repository sits in a user's catkin_ws/src (test/ros/test_install.py).
  if [ -f ws/.catkin_workspace ]; then
    echo "== removing the old in-tree workspace ws/ (now $ws)"
    rm -rf ws ws-build.log
  fi
  echo "== building the catkin workspace $ws"
  # $ws/src/qrreader holds one symlink per top-level entry of the repository, not one link to the root:
  # rosrun and roslaunch search the package folder (following links), and .venv* (hidden, not linked)
  # would make that slow.
  pkg="$ws/src/qrreader"
  if [ -L "$pkg" ]; then rm "$pkg"; fi
  mkdir -p "$pkg"
  find "$pkg" -maxdepth 1 -xtype l -delete          # links to entries that are gone
  for entry in "$root"/*; do
    case "$(basename "$entry")" in build) continue ;; esac
    ln -sfn "$entry" "$pkg/$(basename "$entry")"
  done
  # cfg/QRReader.cfg reads the parameter table (src/qrreader/ros/params.py), which catkin does not know of
  [ src/qrreader/ros/params.py -nt cfg/QRReader.cfg ] && touch cfg/QRReader.cfg
  # shellcheck disable=SC1091
  source .venv/bin/activate
  (cd "$ws" && catkin_make -DPYTHON_EXECUTABLE="$root/.venv/bin/python" -DCATKIN_ENABLE_TESTING=ON > build.log 2>&1) \
    || { tail -40 "$ws/build.log"; echo "catkin_make failed (full log: $ws/build.log)"; exit 1; }
fi
echo "== set-up done"
