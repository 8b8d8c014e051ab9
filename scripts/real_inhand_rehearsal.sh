#!/usr/bin/env bash
# The paper's real-world in-hand experiment, rehearsed in simulation through the ROS
# nodes (docs/real_inhand.md): for each object, 20 minutes of random exploration, the
# joint hand model, online learning of the object model within 30 minutes of rollouts,
# then 10 random targets in [0, 90] degrees, success within 3 degrees by the tracker and
# by ground truth. Rows go to docs/results/real_inhand.csv; the table beside the paper's
# 6/10, 2/10, 8/10 is printed at the end. Resumable: run it again and every object
# continues where it stopped (its run in docs/results/real_inhand_runs/<object>).
#   bash scripts/real_inhand_rehearsal.sh [cube|orange|cylinder ...]   (default: all three)
# Budgets: EXPLORE_SECONDS (1200), ONLINE_SECONDS (1800), EVAL_TARGETS (10); WARM_START=true
# plans each step from the last plan shifted (default false: the authors' CEM from mean 0);
# EXPLORE_MODE=hold keeps each random draw of the exploration 2-6 steps (default uniform: new every step);
# MAX_ACTION_CHANGE=0.25 plans smooth sequences, each step's joint targets at most that far from
# the last (default 0: unconstrained; 0.25 is the walk exploration's largest step);
# ORIENTATION_TERM=angle costs the yaw error as |error| (default cosine: 1 - cos, flat near the goal);
# STOP_DEG=2 ends each rotation once the tracker reads it within 2 degrees (default 3, the success
# border: a trial stopped there may be just outside it in truth);
# CAMERA_POSE=tilted renders from config/cameras/tilted.yaml (default: straight above);
# RUN_SUFFIX=_x keeps the run in real_inhand_runs/<object>_x and its rows in
# docs/results/real_inhand_<object>_x.csv (default: the main runs and real_inhand.csv);
# EXPLORATION_FROM=name starts a new run from run <object>name's exploration (its explore bags,
# joint hand model and exploration counters: they do not depend on the planner), so only the
# online phase and the evaluation run (e.g. EXPLORATION_FROM= RUN_SUFFIX=_again: the main run's);
# EVALUATION=name evaluates the run's model again under that name (e.g. with other planner
# settings: WARM_START, MAX_ACTION_CHANGE; EVAL_TARGETS=30 for more targets), rows in
# docs/results/real_inhand_<object><suffix>@<name>.csv.
set -euo pipefail
cd "$(dirname "$0")/.."
objects=("$@")
[ ${#objects[@]} -gt 0 ] || objects=(cube orange cylinder)
tables=()
for object in "${objects[@]}"; do
  echo "== $object"
  start=$(date +%s)
  suffix="${RUN_SUFFIX:-}"
  csv="$PWD/docs/results/real_inhand.csv"
  [ -z "$suffix" ] || csv="$PWD/docs/results/real_inhand_${object}${suffix}.csv"
  [ -z "${EVALUATION:-}" ] || csv="$PWD/docs/results/real_inhand_${object}${suffix}@${EVALUATION}.csv"
  from=""
  [ -z "${EXPLORATION_FROM+set}" ] || from="$PWD/docs/results/real_inhand_runs/$object$EXPLORATION_FROM"
  roslaunch modex real_inhand.launch emulated:=true object:="$object" \
    run_dir:="$PWD/docs/results/real_inhand_runs/$object$suffix" csv:="$csv" camera_pose:="${CAMERA_POSE:-}" \
    explore_seconds:="${EXPLORE_SECONDS:-1200}" online_seconds:="${ONLINE_SECONDS:-1800}" \
    eval_targets:="${EVAL_TARGETS:-10}" rollout_steps:=100 iteration_rollouts:=20 object_epochs:=20 \
    warm_start:="${WARM_START:-false}" explore_mode:="${EXPLORE_MODE:-uniform}" \
    max_action_change:="${MAX_ACTION_CHANGE:-0}" orientation_term:="${ORIENTATION_TERM:-cosine}" \
    stop_deg:="${STOP_DEG:-3}" \
    evaluation:="${EVALUATION:-}" exploration_from:="$from"
  echo "== $object: $(( ($(date +%s) - start) / 60 )) min of wall time"
  [[ " ${tables[*]} " == *" $csv "* ]] || tables+=("$csv")
done
for csv in "${tables[@]}"; do python3 scripts/real_inhand_table.py "$csv"; done
