#!/usr/bin/env bash
# Builds scripts/render_poses.cpp against a built workspace. Usage: build_render_poses.sh WS OUT
set -euo pipefail
SRC="$(cd "$(dirname "$0")/.." && pwd)"
WS="$1"
g++ -O1 -std=c++17 -I "$SRC/include" -I /usr/include/eigen3 "$SRC/scripts/render_poses.cpp" -o "$2" \
  -L "$WS/devel/lib" -lmodex_render -lmodex_core -lmujoco -lyaml-cpp -Wl,-rpath,"$WS/devel/lib"
