#!/usr/bin/env bash
# A strip of the simulated camera's frames during one rotation, the tracker's detection
# drawn (docs/real_inhand.md): real_inhand.launch without the rehearsal (its own ROS
# master), one ~rotate call with MODEL from the scene's start, a frame a second.
#   bash scripts/render_rotation_strip.sh MODEL [object] [target_deg] [out.png]
# CAMERA_POSE=tilted renders from config/cameras/tilted.yaml (default: straight above).
set -euo pipefail
SRC="$(cd "$(dirname "$0")/.." && pwd)"
model=${1:?usage: render_rotation_strip.sh MODEL [object] [target_deg] [out.png]}
object=${2:-orange}
target=${3:-45}
out=${4:-$SRC/docs/images/real_inhand_strip.png}
tmp=$(mktemp -d)
port=${MODEX_STRIP_ROS_PORT:-11811}
export ROS_MASTER_URI=http://localhost:$port
roslaunch -p "$port" modex real_inhand.launch emulated:=true rehearse:=false object:="$object" \
  rotate_model:="$(realpath "$model")" camera_pose:="${CAMERA_POSE:-}" > "$tmp/launch.log" 2>&1 &
launch=$!
trap 'kill $launch 2>/dev/null; wait $launch 2>/dev/null || true; rm -rf "$tmp"' EXIT
sleep 5
rosrun modex rotate_latency_bench _calls:=1 _steps:=100 _reset:=true _rotation_deg:="$target" \
  _strip_dir:="$tmp" _strip_every:=1.0 | grep "^call"
frames=$(ls "$tmp"/strip_*.ppm | sort -t_ -k2 -n | head -6)
python3 "$SRC/scripts/ppm_to_png.py" --cols 3 "$out" $frames
echo "wrote $out"
