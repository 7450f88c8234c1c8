#!/usr/bin/env bash
# The README's first command: sets everything up (tools/setup.sh: apt, .venv, the catkin workspace), then
# replays the shipped bag test/bags/demo.bag through the qrreader node and prints every code it reads.
# Plays the bag once and stops by itself (exit 0 when codes were printed). Extra arguments go to
# roslaunch (e.g. backend:=numpy loop:=true).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"
bash tools/setup.sh

# shellcheck disable=SC1091
source tools/env.sh
export ROS_HOME="$root/.ros" ROS_IP=127.0.0.1
# A master of its own on a free port, so a roscore already running here is left alone.
port=$(python -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
export ROS_MASTER_URI="http://127.0.0.1:$port"
mkdir -p "$ROS_HOME"

echo "== demo: roslaunch qrreader demo.launch (master on port $port, logs in .ros/log)"
log="$ROS_HOME/demo.log"
: > "$log"
# roslaunch starts the master, the bag player, the node and the printer. The printer exits 3 s after the
# last frame; then this script ends the launch with SIGINT, as Ctrl-C would (a required printer would end
# it too, under a red "REQUIRED process has died" banner that reads as a failure). timeout is only a
# safety net.
timeout --signal=INT --kill-after=10 300 roslaunch --screen qrreader demo.launch end_launch:=false "$@" \
  > "$log" 2>&1 &
launch=$!
# Ctrl-C (loop:=true) reaches this script; roslaunch, a background job, is told here.
trap 'stopping=1; kill -INT "$launch" 2>/dev/null || true' INT TERM
tail -n +1 -f --pid="$launch" "$log" &
shown=$!
stopping=
while kill -0 "$launch" 2>/dev/null; do
  if [ -z "$stopping" ] && grep -q '^qrreader_print: .* exiting$' "$log"; then
    stopping=1
    kill -INT "$launch" 2>/dev/null || true
  fi
  sleep 0.5 || true     # interrupted by Ctrl-C: keep waiting for roslaunch to shut down
done
status=0
wait "$launch" || status=$?
wait "$shown" 2>/dev/null || true
trap - INT TERM

n=$(grep -c ' corners (' "$log" || true)
echo
echo "== the demo printed $n codes read from the replayed bag (the full output: $log)"
cat <<EOT

On a robot (a ROS 1 master running, the camera on /camera/image_raw):
  source $root/tools/env.sh
  roslaunch qrreader qrreader.launch image:=/camera/image_raw      # compressed:=true for .../compressed
  rostopic echo /qr_codes
Your own bag from images or a video:
  $root/.venv/bin/qrreader-make-bag frames/*.png -o my.bag --rate 10 --topic /camera/image_raw
EOT
if [ "$status" -ne 0 ]; then
  echo "roslaunch exited with status $status"
  exit "$status"
fi
[ "$n" -gt 0 ]
