#!/usr/bin/env bash
# Submits a MoDex study to Slurm as a job array, one cell per task, then a merge job.
#
#   scripts/slurm/submit_study.sh eval reach --out /shared/modex/results --methods sac,sar --settings sequential
#   scripts/slurm/submit_study.sh eval inhand --task reorient8,reorient100 --method ours,pddm --seeds 0,1,2 \
#       --out /shared/modex/results
#   scripts/slurm/submit_study.sh ablation data --out /shared/modex/results/data_volume.csv
#
# Environment: MODEX_BIN (the modex executable on the nodes; default: the workspace's, else
# `modex` on PATH), MODEX_SBATCH (extra sbatch options for every job, e.g. "--partition=cpu
# --time=12:00:00"). Prints the array's and the merge's job ids. Run it from a directory on
# shared storage: the jobs' logs are written there.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if [ $# -lt 2 ]; then
  echo "usage: $0 <study: eval reach|eval inhand|eval ablation|ablation data> [options]" >&2
  exit 2
fi
if [ -z "${MODEX_BIN:-}" ]; then
  for c in "$here/../../../../devel/lib/modex/modex" "${MODEX_WS:-/nonexistent}/devel/lib/modex/modex"; do
    if [ -x "$c" ]; then MODEX_BIN="$(cd "$(dirname "$c")" && pwd)/modex"; break; fi
  done
  MODEX_BIN=${MODEX_BIN:-$(command -v modex || true)}
fi
[ -x "${MODEX_BIN:-}" ] || { echo "$0: no modex executable: set MODEX_BIN" >&2; exit 2; }
export MODEX_BIN
cells=$("$MODEX_BIN" "$@" --list-cells true | wc -l)
if [ "$cells" -lt 1 ]; then
  echo "$0: the study lists no cells" >&2
  exit 1
fi
# shellcheck disable=SC2086
opts=(--parsable --export=ALL ${MODEX_SBATCH:-})
dep=()
if [ "$1 $2" = "eval inhand" ]; then
  pre=$(sbatch "${opts[@]}" "$here/pretrain.sbatch" "$@")
  dep=(--dependency="afterok:${pre%%;*}")
  echo "pretrain job ${pre%%;*}"
fi
array=$(sbatch "${opts[@]}" "${dep[@]}" --array="0-$((cells - 1))" "$here/cell.sbatch" "$@")
array=${array%%;*}
merge=$(sbatch "${opts[@]}" --dependency="afterany:$array" "$here/merge.sbatch" "$@")
merge=${merge%%;*}
echo "array job $array ($cells cells), merge job $merge"
