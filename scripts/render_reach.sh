#!/usr/bin/env bash
# A reach episode's start (with the target fingertips in red) and final pose, per setting:
# docs/images/reach_<hand>_<setting>.png. `modex reach` trains small models (the command's
# defaults: 5,000 transitions) and runs MoDex on one episode; render_poses draws it.
# Needs a built workspace and libegl-dev + libgl1-mesa-dri.
# Usage: bash scripts/render_reach.sh [hand (default: allegro)]
set -euo pipefail
SRC="$(cd "$(dirname "$0")/.." && pwd)"
WS="${MODEX_WS:-$SRC.ws}"
HAND="${1:-allegro}"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
bash "$SRC/scripts/build_render_poses.sh" "$WS" "$TMP/render_poses"
for setting in quasi_static sequential; do
  transitions=$([ "$setting" = sequential ] && echo 20000 || echo 10000)
  "$WS/devel/lib/modex/modex" reach --hand "$HAND" --setting "$setting" --method modex --episodes 1 \
    --transitions "$transitions" --max-steps 30 --save-poses "$TMP/$setting.json" | grep -E "^reach"
  "$TMP/render_poses" reach "$TMP/$setting.json" "$TMP/${setting}_" >/dev/null
  /usr/bin/python3 "$SRC/scripts/ppm_to_png.py" --cols 2 "$SRC/docs/images/reach_${HAND}_$setting.png" \
    "$TMP/${setting}_start.ppm" "$TMP/${setting}_final.ppm"
  echo "wrote docs/images/reach_${HAND}_$setting.png"
done
