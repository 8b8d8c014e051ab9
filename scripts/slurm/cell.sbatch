#!/usr/bin/env bash
# One cell of a MoDex study: sbatch --array=0-<N-1> cell.sbatch <modex study arguments>
# (submit_study.sh computes N and submits the merge). Each array task runs
#   modex <arguments> --cell $SLURM_ARRAY_TASK_ID
# on one core; the cell writes its own file under the study's --out directory, which
# must be on storage every node sees.
#SBATCH --job-name=modex-cell
#SBATCH --cpus-per-task=1
#SBATCH --output=modex-cell-%A_%a.out
set -euo pipefail
MODEX_BIN=${MODEX_BIN:-modex}
export OPENBLAS_NUM_THREADS=1   # one GEMM stream per cell
exec "$MODEX_BIN" "$@" --cell "${SLURM_ARRAY_TASK_ID:?not run as a Slurm array task}"
