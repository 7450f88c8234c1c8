#!/usr/bin/env bash
# The README's first command: sets everything up (tools/setup.sh: apt, .venv, catkin workspace ws/), then
# replays the shipped bag test/bags/demo.bag through the qrreader node and prints every code it reads.
# Plays the bag once and stops by itself. Extra arguments go to roslaunch (e.g. backend:=numpy loop:=true).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"
bash tools/setup.sh

# shellcheck disable=SC1091
source .venv/bin/activate
set +u; source ws/devel/setup.bash; set -u   # setup.bash is not `set -u` safe
export ROS_HOME="$root/.ros" ROS_IP=127.0.0.1
# A master of its own on a free port, so a roscore already running here is left alone.
port=$(python -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
export ROS_MASTER_URI="http://127.0.0.1:$port"
mkdir -p "$ROS_HOME"

echo "== demo: roslaunch qrreader demo.launch (master on port $port, logs in .ros/log)"
log="$ROS_HOME/demo.log"
# roslaunch starts the master, the bag player, the node and the printer; the printer ends the launch
# 3 s after the last frame. timeout is only a safety net.
timeout --signal=INT --kill-after=10 300 roslaunch --screen qrreader demo.launch "$@" 2>&1 | tee "$log"

n=$(grep -c ' corners (' "$log" || true)
echo
echo "== the demo printed $n codes read from the replayed bag (the full output: $log)"
cat <<EOT

On a robot (a ROS 1 master running, the camera on /camera/image_raw):
  source $root/.venv/bin/activate && source $root/ws/devel/setup.bash
  roslaunch qrreader qrreader.launch image:=/camera/image_raw      # compressed:=true for .../compressed
  rostopic echo /qr_codes
Your own bag from images or a video:
  $root/.venv/bin/qrreader-make-bag frames/*.png -o my.bag --rate 10 --topic /camera/image_raw
EOT
[ "$n" -gt 0 ]
