#!/usr/bin/env bash
# The XHAND rotation's latency budget at 10 Hz (docs/benchmarks.md): the emulated XHAND
# behind the wire protocol and the bridge (its own 10 Hz clock), the simulated camera,
# the tag tracker and planner_node's ~rotate with a learned rotation model.
#   bash scripts/bench_real_inhand_latency.sh MODEL [object] [csv] [samples] [threads]
# MODEL: an XHAND rotation model (real_inhand.launch's run: <run_dir>/object_model.modex).
set -euo pipefail
model=${1:?usage: bench_real_inhand_latency.sh MODEL [object] [csv]}
object=${2:-cube}
csv=${3:-}
samples=${4:-300}
threads=${5:-1}
[ -f "$model" ] || { echo "no model file $model" >&2; exit 1; }
# a master of its own: a second real_inhand.launch on a running one would replace its nodes
port=${MODEX_BENCH_ROS_PORT:-11411}
export ROS_MASTER_URI=http://localhost:$port
roslaunch -p "$port" modex real_inhand.launch emulated:=true wire:=true rehearse:=false object:="$object" \
  samples:="$samples" threads:="$threads" link:=/tmp/modex_xhand_latency_bench rotate_model:="$(realpath "$model")" > /tmp/modex_latency_launch.log 2>&1 &
launch=$!
trap 'kill $launch 2>/dev/null; wait $launch 2>/dev/null || true' EXIT
sleep 5
rosrun modex rotate_latency_bench _calls:=3 _steps:=100 _csv:="$csv"
