#!/bin/bash
# End-to-end tests of clients/ros/cogniplan_ros with a real ROS 1 master (Debian 12 packages,
# no /opt/ros): installs the packages if missing, starts the cogniplan server ($COGNIPLAN_BIN,
# default target/debug/cogniplan, copied to a temp file), roscore, and runs the pytest checker,
# which launches the sim robot and the bridge (explore.launch) per test.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
BIN=${COGNIPLAN_BIN:-$ROOT/target/debug/cogniplan}

PKGS="python3-rosmaster rosout python3-roslaunch python3-rospy python3-std-msgs python3-geometry-msgs \
 python3-nav-msgs python3-sensor-msgs python3-visualization-msgs python3-tf2-ros python3-rostopic \
 python3-rosnode python3-rostest python3-rosunit python3-pytest python3-requests"
missing=""
for p in $PKGS; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing="$missing $p"; done
if [ -n "$missing" ]; then
  echo "installing:$missing"
  [ "$(id -u)" = 0 ] || { echo "need root to apt-get install$missing" >&2; exit 1; }
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $missing \
    || { apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $missing; }
fi

WORK=$(mktemp -d /tmp/cogniplan-ros-test.XXXXXX)
free_port() { /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
ROSPORT=$(free_port); HTTP=$(free_port); GRPC=$(free_port)
export ROS_MASTER_URI=http://127.0.0.1:$ROSPORT ROS_IP=127.0.0.1 ROS_HOSTNAME=127.0.0.1
export ROS_HOME=$WORK/ros_home ROS_LOG_DIR=$WORK/ros_home/log ROS_TEST_RESULTS_DIR=$WORK/ros_home/test_results
export ROS_PACKAGE_PATH=$HERE PYTHONUNBUFFERED=1 COGNIPLAN_HTTP=http://127.0.0.1:$HTTP COGNIPLAN_ROS_LOGS=$WORK
mkdir -p "$ROS_LOG_DIR" "$WORK/pybin"
ln -sf /usr/bin/python3 "$WORK/pybin/python"; ln -sf /usr/bin/python3 "$WORK/pybin/python3"
export PATH=$WORK/pybin:$PATH

PIDS=()
cleanup() {
  for ((i=${#PIDS[@]}-1; i>=0; i--)); do kill -TERM "${PIDS[i]}" 2>/dev/null || true; done
  sleep 1
  for p in "${PIDS[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  rm -f "$WORK/cogniplan"
  echo "logs: $WORK"
}
trap cleanup EXIT

cp "$BIN" "$WORK/cogniplan"
setsid "$WORK/cogniplan" serve --grpc 127.0.0.1:$GRPC --http 127.0.0.1:$HTTP > "$WORK/server.log" 2>&1 &
PIDS+=($!)
setsid roscore -p "$ROSPORT" > "$WORK/roscore.log" 2>&1 &
PIDS+=($!)
for i in $(seq 100); do /usr/bin/python3 -c "import urllib.request; urllib.request.urlopen('$COGNIPLAN_HTTP/healthz')" 2>/dev/null && break; sleep 0.2; done
for i in $(seq 100); do rostopic list 2>/dev/null | grep -q rosout && break; sleep 0.2; done

cd "$HERE/cogniplan_ros/test"
/usr/bin/python3 -W ignore::DeprecationWarning -m pytest -p no:cacheprovider -s -v e2e_checker.py grid_wire_checker.py "$@"
