#!/bin/bash
# Runs one simulated exploration through ROS with RViz on a virtual X display and saves a screen
# shot of RViz (loading clients/ros/cogniplan_ros/rviz/cogniplan.rviz) every few seconds.
#
#   clients/ros/tools/rviz-snapshot.sh OUT_DIR [SECONDS] [roslaunch args...]
#
# Needs the Debian packages of run-tests.sh plus rviz, xvfb and x11-apps (xwd), a built server
# ($COGNIPLAN_BIN, default target/release/cogniplan) and $PYTHON with numpy and Pillow for the
# PNG conversion (default python3).
set -euo pipefail
HERE=$(cd "$(dirname "$0")/.." && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
OUT=$(mkdir -p "$1" && cd "$1" && pwd); shift
SECONDS_TOTAL=${1:-40}; shift || true
BIN=${COGNIPLAN_BIN:-$ROOT/target/release/cogniplan}
PY=${PYTHON:-python3}

WORK=$(mktemp -d /tmp/cogniplan-rviz.XXXXXX)
free_port() { /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
ROSPORT=$(free_port); HTTP=$(free_port); GRPC=$(free_port); DISP=:$((90 + RANDOM % 100))
export ROS_MASTER_URI=http://127.0.0.1:$ROSPORT ROS_IP=127.0.0.1 ROS_HOSTNAME=127.0.0.1
export ROS_HOME=$WORK/ros_home ROS_LOG_DIR=$WORK/ros_home/log ROS_PACKAGE_PATH=$HERE PYTHONUNBUFFERED=1
export DISPLAY=$DISP LIBGL_ALWAYS_SOFTWARE=1 XDG_RUNTIME_DIR=$WORK
mkdir -p "$ROS_LOG_DIR" "$WORK/pybin"
ln -sf /usr/bin/python3 "$WORK/pybin/python"; ln -sf /usr/bin/python3 "$WORK/pybin/python3"
export PATH=$WORK/pybin:$PATH

PIDS=()
cleanup() {
  for ((i=${#PIDS[@]}-1; i>=0; i--)); do kill -TERM -- "-${PIDS[i]}" 2>/dev/null || kill -TERM "${PIDS[i]}" 2>/dev/null || true; done
  sleep 1
  for p in "${PIDS[@]}"; do kill -KILL -- "-$p" 2>/dev/null || true; done
  echo "logs: $WORK"
}
trap cleanup EXIT

setsid Xvfb "$DISP" -screen 0 1200x900x24 > "$WORK/xvfb.log" 2>&1 & PIDS+=($!)
setsid "$BIN" serve --grpc 127.0.0.1:$GRPC --http 127.0.0.1:$HTTP > "$WORK/server.log" 2>&1 & PIDS+=($!)
setsid roscore -p "$ROSPORT" > "$WORK/roscore.log" 2>&1 & PIDS+=($!)
for i in $(seq 100); do /usr/bin/python3 -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:$HTTP/healthz')" 2>/dev/null && break; sleep 0.2; done
for i in $(seq 100); do rostopic list 2>/dev/null | grep -q rosout && break; sleep 0.2; done
setsid roslaunch cogniplan_ros explore.launch server:=http://127.0.0.1:$HTTP rviz:=true publish_graph:=true "$@" \
  > "$WORK/launch.log" 2>&1 & PIDS+=($!)
for t in $(seq 5 5 "$SECONDS_TOTAL"); do
  sleep 5
  xwd -root -silent > "$WORK/shot.xwd"
  "$PY" "$HERE/tools/xwd2png.py" "$WORK/shot.xwd" "$OUT/rviz-${t}s.png"
done
grep -i "error\|fail\|exception" "$WORK/launch.log" | grep -v "media_export\|librospack" > "$OUT/launch-errors.txt" || true
cp "$WORK/launch.log" "$OUT/launch.log"
echo "saved $(ls "$OUT"/rviz-*.png | wc -l) screen shots in $OUT"
