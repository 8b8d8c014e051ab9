#!/usr/bin/env bash
# Merges a MoDex study's cells into its results files (after the array: afterany).
#SBATCH --job-name=modex-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=modex-merge-%j.out
set -euo pipefail
MODEX_BIN=${MODEX_BIN:-modex}
exec "$MODEX_BIN" "$@" --merge-only true
