#!/usr/bin/env bash
# The library's gestures on every hand as a grid of offscreen renders: docs/images/gestures_<hand>.png.
# For each hand: `modex gesture` realises the hand's library gestures in sim (quasi-static models
# trained on 10,000 random transitions, as docs/results/gestures.txt) and saves each final pose
# in docs/images/poses/; render_poses draws them. Needs a built workspace and libegl-dev +
# libgl1-mesa-dri.
# Usage: bash scripts/render_gestures.sh [--render-only] [hands]
#   hands: default allegro shadow myohand xhand (Robotiq has no gesture conventions);
#   --render-only: draw the poses kept in docs/images/poses/ again, without planning
set -euo pipefail
# shellcheck source=render_common.sh
source "$(dirname "$0")/render_common.sh"
HANDS="${*:-allegro shadow myohand xhand}"
for hand in $HANDS; do
  echo "== $hand"
  json="$POSES/gestures_$hand.json"
  if [ "$RENDER_ONLY" = false ]; then
    "$WS/devel/lib/modex/modex" gesture --hand "$hand" --transitions 10000 --save-poses "$json" | grep -E "^gesture|passed" || true
  fi
  case "$hand" in  # azimuth elevation distance (0: from the fingers' size): the palm's side
    myohand) view="100 -20 0" ;;
    xhand) view="270 -30 0" ;;
    *) view="180 -20 0" ;;
  esac
  # shellcheck disable=SC2086
  "$TMP/render_poses" gestures "$json" "$TMP/${hand}_" $view >/dev/null
  names=$(/usr/bin/python3 -c "import json,sys; print(' '.join(g['name'] for g in json.load(open(sys.argv[1]))['gestures']))" "$json")
  ppms=()
  for n in $names; do ppms+=("$TMP/${hand}_$n.ppm"); done
  /usr/bin/python3 "$SRC/scripts/ppm_to_png.py" --cols 3 "$SRC/docs/images/gestures_$hand.png" "${ppms[@]}"
  echo "wrote docs/images/gestures_$hand.png ($names)"
done
