# Sourced by render_gestures.sh and render_reach.sh: the paths, their --render-only flag (shifted
# off the caller's arguments), a temporary folder, and scripts/render_poses.cpp built into it
# against the workspace ($MODEX_WS, default <repository>.ws).
SRC="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WS="${MODEX_WS:-$SRC.ws}"
RENDER_ONLY=false
if [ "${1:-}" = "--render-only" ]; then RENDER_ONLY=true; shift; fi
POSES="$SRC/docs/images/poses"  # the poses drawn, kept: --render-only draws them again
mkdir -p "$POSES"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
g++ -O1 -std=c++17 -I "$SRC/include" -I /usr/include/eigen3 "$SRC/scripts/render_poses.cpp" -o "$TMP/render_poses" \
  -L "$WS/devel/lib" -lmodex_render -lmodex_core -lmujoco -lyaml-cpp -Wl,-rpath,"$WS/devel/lib"
