#!/usr/bin/env bash
# Set up everything qrreader needs on a Debian 12 machine (run as root; idempotent):
#   1. Debian packages: ROS 1 (rospy, catkin, rostest, rosbag), cv_bridge, libzbar0, dynamic_reconfigure,
#      tf2_ros, diagnostic_updater, visualization_msgs
#   2. .venv made from Debian's /usr/bin/python3 (--system-site-packages, so rospy and cv_bridge import)
#   3. qrreader installed into it (editable), console scripts in .venv/bin
#   4. the catkin workspace ws/ (ws/src/qrreader: links to this repository's entries), built with catkin_make
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

apt_pkgs=(build-essential cmake python3-venv
  catkin rosbash ros-message-generation
  python3-rospy python3-rostopic python3-rosmsg python3-rosnode python3-rostest librostest-dev
  ros-std-msgs ros-geometry-msgs ros-sensor-msgs
  libstd-msgs-dev libgeometry-msgs-dev libsensor-msgs-dev python3-sensor-msgs
  python3-cv-bridge libzbar0 catkin-lint
  python3-dynamic-reconfigure libdynamic-reconfigure-config-init-mutex-dev
  python3-tf2-ros python3-diagnostic-updater python3-visualization-msgs
  ros-diagnostic-msgs ros-visualization-msgs ros-tf2-msgs libdiagnostic-msgs-dev libvisualization-msgs-dev)
missing=()
for p in "${apt_pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "== installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
fi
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
  echo "== building the catkin workspace ws/"
  # ws/src/qrreader holds one symlink per top-level entry of the repository, not one link to the root:
  # a package that contains its own workspace sends roslaunch's file search (os.walk following links)
  # round the loop ("multiple files named [demo.launch] in package [qrreader]").
  pkg=ws/src/qrreader
  if [ -L "$pkg" ]; then rm "$pkg"; fi
  mkdir -p "$pkg"
  find "$pkg" -maxdepth 1 -xtype l -delete          # links to entries that are gone
  for entry in "$root"/*; do
    case "$(basename "$entry")" in ws|build|ws-build.log) continue ;; esac
    ln -sfn "$entry" "$pkg/$(basename "$entry")"
  done
  # shellcheck disable=SC1091
  source .venv/bin/activate
  (cd ws && catkin_make -DPYTHON_EXECUTABLE="$root/.venv/bin/python" -DCATKIN_ENABLE_TESTING=ON > ../ws-build.log 2>&1) \
    || { tail -40 ws-build.log; echo "catkin_make failed (full log: ws-build.log)"; exit 1; }
fi
echo "== set-up done"
