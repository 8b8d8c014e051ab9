#!/usr/bin/env bash
# The README's main job: set up, then bring up a simulated hand headless,
# drive it with random actions and print what was measured.
#   scripts/run_demo.sh [hand] [seconds]      (default: allegro, 5)
set -euo pipefail
HAND="${1:-allegro}"
SECONDS_TO_RUN="${2:-5}"
bash "$(dirname "$0")/setup.sh"
source "$(dirname "$0")/common.sh"
modex_source_ws
# a private master port, so a roscore already running elsewhere is not disturbed
PORT=$((20000 + RANDOM % 20000))
export ROS_MASTER_URI="http://127.0.0.1:$PORT"
roslaunch -p "$PORT" modex demo.launch hand:="$HAND" duration:="$SECONDS_TO_RUN"
