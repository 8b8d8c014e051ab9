#!/usr/bin/env bash
# Renders a few in-hand scene variants (offscreen MuJoCo through EGL/Mesa) into
# docs/images/inhand_variants.png. Needs a built workspace (modex_core, modex_render) and
# libegl-dev + libgl1-mesa-dri; the EGL context is modex_render's. Usage: bash scripts/render_inhand.sh [workspace]
set -euo pipefail
SRC="$(cd "$(dirname "$0")/.." && pwd)"
WS="${1:-${MODEX_WS:-$SRC.ws}}"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
g++ -O1 -std=c++17 -I "$SRC/include" -I /usr/include/eigen3 "$SRC/scripts/render_inhand.cpp" -o "$TMP/render" \
  -L "$WS/devel/lib" -lmodex_render -lmodex_vision -lmodex_core -lmujoco -Wl,-rpath,"$WS/devel/lib"
"$TMP/render" "$TMP/" target2 box reorient8 ellipsoid_large reorient8 capsule_large reorient100 cylinder_00 >/dev/null
python3 "$SRC/scripts/ppm_to_png.py" "$SRC/docs/images/inhand_variants.png" \
  "$TMP/target2_box.ppm" "$TMP/reorient8_ellipsoid_large.ppm" "$TMP/reorient8_capsule_large.ppm" "$TMP/reorient100_cylinder_00.ppm"
echo "wrote docs/images/inhand_variants.png"
