#!/usr/bin/env bash
# The real pipeline with no hardware: real.launch with the emulated XHAND (the
# bridge speaking the wire protocol to the MuJoCo hand on a pseudo-terminal),
# quasi-static models explored and trained in-process, then every library
# gesture through /planner/gesture; prints each result and the touch distances.
# usage: bash scripts/real_gesture_demo.sh [transitions]   (after scripts/setup.sh)
set -euo pipefail
source "$(dirname "$0")/common.sh"
modex_source_ws
transitions="${1:-10000}"
work="$(mktemp -d)"
modex=(rosrun modex modex)
"${modex[@]}" explore --hand xhand --setting quasi_static --transitions "$transitions" --out "$work/xhand.bag" | tail -1
"${modex[@]}" train --bags "$work/xhand.bag" --kind forward --out "$work/fwd.modex" --lr 1e-3 --epochs 100 >/dev/null
"${modex[@]}" train --bags "$work/xhand.bag" --kind inverse --out "$work/inv.modex" --lr 1e-3 --epochs 100 >/dev/null
export ROS_MASTER_URI=http://127.0.0.1:11397
roscore -p 11397 >"$work/roscore.log" 2>&1 &
core=$!
trap 'kill -INT ${launch:-0} 2>/dev/null; sleep 3; kill $core 2>/dev/null; rm -rf "$work"' EXIT
sleep 3
roslaunch modex real.launch emulated:=true rviz:=false forward:="$work/fwd.modex" inverse:="$work/inv.modex" \
  >"$work/launch.log" 2>&1 &
launch=$!
for _ in $(seq 60); do rosservice list 2>/dev/null | grep -q /planner/gesture && break; sleep 1; done
for g in thumbs_up ok scissors rock_and_roll call finger_gun; do
  out=$(rosservice call /planner/gesture "{name: $g}")
  python3 - "$g" "$out" <<'PY'
import sys, re, math
name, out = sys.argv[1], sys.argv[2]
ok = "success: True" in out
tips = [float(x) for x in re.search(r"final_fingertips: \[([^\]]*)\]", out).group(1).split(",")] if ok else []
def d(a, b): return 100 * math.dist(tips[3*a:3*a+3], tips[3*b:3*b+3])
pairs = {"ok": (0, 1), "scissors": (0, 3), "rock_and_roll": (0, 2)}
extra = " thumb-%s %.1f cm" % ({1: "index", 3: "ring", 2: "middle"}[pairs[name][1]], d(*pairs[name])) if ok and name in pairs else ""
msg = re.search(r'message: "([^"]*)"', out)
print("gesture %-14s %s%s" % (name, msg.group(1) if msg else out.strip()[:120], extra))
PY
done
