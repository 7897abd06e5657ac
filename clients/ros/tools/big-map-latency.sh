#!/bin/bash
# The bridge's latency on a SLAM-size map (tools/big_map_probe.py; N >= 2): starts the server
# ($COGNIPLAN_BIN, default target/release/cogniplan), roscore and the bridge alone (sim:=false)
# on free ports, then the probe.
#   clients/ros/tools/big-map-latency.sh [N] [bridge launch args, e.g. n_predictions:=4]
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../../.." && pwd)
BIN=${COGNIPLAN_BIN:-$ROOT/target/release/cogniplan}
N=${1:-4000}
shift || true
WORK=$(mktemp -d /tmp/cogniplan-big-map.XXXXXX)
free_port() { /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
ROSPORT=$(free_port); HTTP=$(free_port); GRPC=$(free_port)
export ROS_MASTER_URI=http://127.0.0.1:$ROSPORT ROS_IP=127.0.0.1 ROS_HOSTNAME=127.0.0.1
export ROS_HOME=$WORK/ros_home ROS_PACKAGE_PATH=$ROOT/clients/ros PYTHONUNBUFFERED=1
mkdir -p "$ROS_HOME" "$WORK/pybin"
ln -sf /usr/bin/python3 "$WORK/pybin/python"; export PATH=$WORK/pybin:$PATH
PIDS=()
cleanup() { for p in "${PIDS[@]}"; do kill -TERM -- "-$p" 2>/dev/null || true; done; echo "logs: $WORK"; }
trap cleanup EXIT
setsid "$BIN" serve --grpc 127.0.0.1:$GRPC --http 127.0.0.1:$HTTP > "$WORK/server.log" 2>&1 & PIDS+=($!)
setsid roscore -p "$ROSPORT" > "$WORK/roscore.log" 2>&1 & PIDS+=($!)
for i in $(seq 100); do /usr/bin/python3 -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:$HTTP/healthz')" 2>/dev/null && break; sleep 0.2; done
for i in $(seq 100); do rostopic list 2>/dev/null | grep -q rosout && break; sleep 0.2; done
setsid roslaunch cogniplan_ros explore.launch server:=http://127.0.0.1:$HTTP sim:=false "$@" > "$WORK/launch.log" 2>&1 & PIDS+=($!)
sleep 4
/usr/bin/python3 -W ignore "$HERE/big_map_probe.py" "$N"
