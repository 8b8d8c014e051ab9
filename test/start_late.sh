#!/bin/bash
# A launch-prefix that starts a node late: start_late.sh SECONDS program args...
# (real_inhand_rehearsal.test: a camera slower to come up than the planner)
sleep "$1"
shift
exec "$@"
