#!/usr/bin/env bash
# Builds the package with catkin_make, creating a workspace if there is none.
set -euo pipefail
source "$(dirname "$0")/common.sh"
mkdir -p "$MODEX_WS/src"
if [ ! -e "$MODEX_WS/src/modex" ] && [ "$MODEX_WS/src" != "$(dirname "$MODEX_SRC")" ]; then
  ln -s "$MODEX_SRC" "$MODEX_WS/src/modex"
fi
cd "$MODEX_WS"
# catkin must run Debian's python3 (a pyenv shim cannot import catkin_pkg)
catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 -DPython3_EXECUTABLE=/usr/bin/python3 -DCMAKE_BUILD_TYPE=Release -j"$(nproc)" "$@"
