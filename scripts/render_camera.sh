#!/usr/bin/env bash
# The simulated camera's view of the three XHAND object scenes (and the cube's tag
# hidden by a finger), with the tracker's detections drawn, into
# docs/images/sim_camera.png. Rendered headless: MuJoCo 2.2 on EGL (Mesa's
# surfaceless platform, llvmpipe). Needs a built workspace (modex_render,
# modex_vision, modex_core) and libegl-dev + libgl1-mesa-dri.
# Usage: bash scripts/render_camera.sh [workspace]
set -euo pipefail
SRC="$(cd "$(dirname "$0")/.." && pwd)"
WS="${1:-${MODEX_WS:-$SRC.ws}}"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
g++ -O1 -std=c++17 -I "$SRC/include" -I /usr/include/eigen3 -I /usr/include/opencv4 "$SRC/scripts/render_camera.cpp" \
  -o "$TMP/render" -L "$WS/devel/lib" -lmodex_render -lmodex_vision -lmodex_core -lmujoco \
  -lopencv_imgproc -lopencv_core -Wl,-rpath,"$WS/devel/lib"
MODEX_ROOT="$SRC" "$TMP/render" "$TMP/"
python3 "$SRC/scripts/ppm_to_png.py" "$SRC/docs/images/sim_camera.png" \
  "$TMP/cube.ppm" "$TMP/cube_occluded.ppm" "$TMP/orange.ppm" "$TMP/cylinder.ppm"
echo "wrote docs/images/sim_camera.png"
