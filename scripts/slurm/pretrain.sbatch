#!/usr/bin/env bash
# The in-hand study's hand model, once, before its cells (they all read it).
#SBATCH --job-name=modex-pretrain
#SBATCH --cpus-per-task=1
#SBATCH --output=modex-pretrain-%j.out
set -euo pipefail
MODEX_BIN=${MODEX_BIN:-modex}
export OPENBLAS_NUM_THREADS=1
exec "$MODEX_BIN" "$@" --pretrain-only true
