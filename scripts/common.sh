# Sourced by the other scripts: where the package and its catkin workspace are.
MODEX_SRC="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ -n "${MODEX_WS:-}" ]; then
  :                                                   # the user named a workspace
elif [ "$(basename "$(dirname "$MODEX_SRC")")" = "src" ]; then
  MODEX_WS="$(cd "$MODEX_SRC/../.." && pwd)"          # cloned into <ws>/src
else
  # no workspace: make one beside the clone, named after it (inside the package,
  # rosrun's search would loop through the src/modex link back into it)
  MODEX_WS="$MODEX_SRC.ws"
fi
export MODEX_SRC MODEX_WS
# Tests and demos stay on loopback.
export ROS_IP=127.0.0.1
export ROS_HOSTNAME=127.0.0.1

modex_source_ws() {
  # setup.bash reads unset variables; relax -u while sourcing it
  set +u
  # shellcheck disable=SC1091
  source "$MODEX_WS/devel/setup.bash"
  set -u
}
