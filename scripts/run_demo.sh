#!/usr/bin/env bash
# The README's main job: set up everything, then on a default simulated hand
#   1. bring the sim hand node up headless and drive it through ROS with random
#      actions (state rate, fingertip ranges), and
#   2. explore -> train the internal model -> reach held-out fingertip targets
#      with MoDex and FM+CEM, printing success rate and reach error.
#   scripts/run_demo.sh [hand] [setting]      (default: allegro quasi_static)
set -euo pipefail
HAND="${1:-allegro}"
SETTING="${2:-quasi_static}"
bash "$(dirname "$0")/setup.sh"
source "$(dirname "$0")/common.sh"
modex_source_ws
# a private master port, so a roscore already running elsewhere is not disturbed
PORT=$((20000 + RANDOM % 20000))
export ROS_MASTER_URI="http://127.0.0.1:$PORT"
echo "=== 1/2: the sim hand through ROS"
roslaunch -p "$PORT" modex demo.launch hand:="$HAND" duration:=3
echo "=== 2/2: explore -> train -> reach ($HAND, $SETTING)"
rosrun modex modex reach --hand "$HAND" --setting "$SETTING" --method modex,fm_cem --episodes 20
