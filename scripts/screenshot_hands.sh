#!/usr/bin/env bash
# Pictures of each hand in rviz, headless under Xvfb, for the docs:
#   scripts/screenshot_hands.sh [hand ...]   -> docs/images/<hand>.png
# Needs: apt-get install xvfb x11-apps imagemagick (not part of the setup).
set -euo pipefail
source "$(dirname "$0")/common.sh"
modex_source_ws
HANDS=("$@"); [ ${#HANDS[@]} -eq 0 ] && HANDS=(robotiq allegro shadow myohand xhand)
mkdir -p "$MODEX_SRC/docs/images"
DISPLAY_NUM=:77
Xvfb $DISPLAY_NUM -screen 0 1280x800x24 >/dev/null 2>&1 &
XVFB=$!
trap 'kill $XVFB 2>/dev/null || true' EXIT
sleep 2
for hand in "${HANDS[@]}"; do
  PORT=$((20000 + RANDOM % 20000))
  export ROS_MASTER_URI="http://127.0.0.1:$PORT"
  DISPLAY=$DISPLAY_NUM roslaunch -p "$PORT" modex sim.launch hand:="$hand" rviz:=true >/tmp/modex_shot_$hand.log 2>&1 &
  LAUNCH=$!
  sleep 15
  DISPLAY=$DISPLAY_NUM xwd -root -silent | /usr/bin/convert xwd:- "$MODEX_SRC/docs/images/$hand.png"
  kill -INT $LAUNCH; wait $LAUNCH || true
  echo "wrote docs/images/$hand.png"
done
