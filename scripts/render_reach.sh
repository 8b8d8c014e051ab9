#!/usr/bin/env bash
# A reach episode's start (the target fingertips in yellow) and final pose, per setting:
# docs/images/reach_<hand>_<setting>.png. `modex reach` trains models (10,000 quasi-static /
# 20,000 sequential transitions) and runs MoDex on one episode, keeping its poses in
# docs/images/poses/; render_poses draws them. Needs a built workspace and libegl-dev +
# libgl1-mesa-dri. Usage: bash scripts/render_reach.sh [--render-only] [hand (default: allegro)]
set -euo pipefail
# shellcheck source=render_common.sh
source "$(dirname "$0")/render_common.sh"
HAND="${1:-allegro}"
for setting in quasi_static sequential; do
  json="$POSES/reach_${HAND}_$setting.json"
  if [ "$RENDER_ONLY" = false ]; then
    transitions=$([ "$setting" = sequential ] && echo 20000 || echo 10000)
    "$WS/devel/lib/modex/modex" reach --hand "$HAND" --setting "$setting" --method modex --episodes 1 \
      --transitions "$transitions" --max-steps 30 --save-poses "$json" | grep -E "^reach"
  fi
  "$TMP/render_poses" reach "$json" "$TMP/${setting}_" 180 -25 0 >/dev/null
  /usr/bin/python3 "$SRC/scripts/ppm_to_png.py" --cols 2 "$SRC/docs/images/reach_${HAND}_$setting.png" \
    "$TMP/${setting}_start.ppm" "$TMP/${setting}_final.ppm"
  echo "wrote docs/images/reach_${HAND}_$setting.png"
done
