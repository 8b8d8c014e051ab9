#!/usr/bin/env bash
# Keeps a long study's state in the repository, so that a run begun on one machine
# continues on the next (the machines do not keep their files between sessions).
#
#   bash scripts/study_state.sh save    [runs_dir] [state_dir]   # after stopping the runs in runs_dir
#   bash scripts/study_state.sh restore [runs_dir] [state_dir]   # before resuming them
#
# runs_dir (default docs/results/inhand_runs, not committed) holds one directory per
# run plus the pretrained hand model; state_dir (default docs/results/inhand_state,
# committed) holds one xz archive per run directory and the hand model file.
# save archives only what changed since the last save; restore unpacks an archive
# only where its run directory is missing, so it never overwrites newer work.
# Stop the runs first (kill the modex processes): a run writes its state after every
# episode, atomically, so a stopped run's directory is always one it can resume from.
set -euo pipefail
cd "$(dirname "$0")/.."
action="${1:-}"
runs="${2:-docs/results/inhand_runs}"
state="${3:-docs/results/inhand_state}"

# The runs directories of the in-hand studies running now (from each process's --out /
# --runs, resolved against its working directory), one per line.
running_runs_dirs() {
  local pid args out r
  for pid in $(pgrep -f "modex eval inhand"); do
    args="$(tr '\0' '\n' < "/proc/$pid/cmdline" 2>/dev/null)" || continue
    out="$(awk 'p { print; exit } $0 == "--out" { p = 1 }' <<< "$args")"
    r="$(awk 'p { print; exit } $0 == "--runs" { p = 1 }' <<< "$args")"
    r="${r:-${out:-docs/results}/inhand_runs}"
    (cd "/proc/$pid/cwd" 2>/dev/null && realpath -m "$r")
  done
}

case "$action" in
  save)
    running="$(running_runs_dirs)"  # not piped into grep -q: with pipefail, its early exit reads as "no match"
    if grep -qxF "$(realpath -m "$runs")" <<< "$running"; then
      echo "study_state: in-hand runs in $runs are still running; stop them first (pkill -f 'modex eval inhand')" >&2
      exit 1
    fi
    mkdir -p "$state"
    [ -f "$runs/hand_model.modex" ] && cp -p "$runs/hand_model.modex" "$state/hand_model.modex"
    for dir in "$runs"/*/; do
      [ -d "$dir" ] || continue
      name="$(basename "$dir")"
      archive="$state/$name.tar.xz"
      if [ -f "$archive" ] && [ -z "$(find "$dir" -newer "$archive" -type f | head -1)" ]; then
        echo "study_state: $name unchanged"
        continue
      fi
      tar -C "$runs" -cJf "$archive.tmp" "$name"
      mv "$archive.tmp" "$archive"
      echo "study_state: saved $name ($(du -h "$archive" | cut -f1))"
    done
    ;;
  restore)
    [ -d "$state" ] || { echo "study_state: no saved state in $state"; exit 0; }
    mkdir -p "$runs"
    if [ -f "$state/hand_model.modex" ] && [ ! -f "$runs/hand_model.modex" ]; then
      cp -p "$state/hand_model.modex" "$runs/hand_model.modex"
      echo "study_state: restored the hand model"
    fi
    for archive in "$state"/*.tar.xz; do
      [ -f "$archive" ] || continue
      name="$(basename "$archive" .tar.xz)"
      if [ -d "$runs/$name" ]; then
        echo "study_state: $name is already in $runs (kept; not overwritten)"
        continue
      fi
      tar -C "$runs" -xJf "$archive"
      echo "study_state: restored $name"
    done
    ;;
  *)
    echo "usage: $0 save|restore [runs_dir] [state_dir]" >&2
    exit 2
    ;;
esac
