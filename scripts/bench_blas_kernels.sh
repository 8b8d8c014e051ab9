#!/usr/bin/env bash
# The planner's and the trainer's speed on both BLAS kernels a machine can give them:
# the environment's (a machine may set OPENBLAS_CORETYPE to an older kernel, as this
# project's machines do: Haswell, AVX2) and OpenBLAS's own pick for the CPU (the
# variable unset: Cooperlake / SkylakeX, AVX-512, on an AVX-512 CPU). Each round runs
# every command once per kernel, alternating, so both see the same machine state.
#
#   bash scripts/bench_blas_kernels.sh [rounds=3]     # docs/benchmarks.md, "The BLAS kernel"
#
# Prints the bench lines (openblas_core= names the kernel) with the round in front.
# --compare-python needs Debian's python3-torch; the Python child inherits the same
# kernel, so each ratio is between two programs on one kernel.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/common.sh
modex_source_ws
rounds="${1:-3}"
modex() { rosrun modex modex "$@"; }
commands=(
  "bench plan --hand myohand --setting sequential --method modex --threads 1 --repeats 31 --naive false"
  "bench plan --hand myohand --setting sequential --method modex --threads 2 --repeats 31 --naive false"
  "bench plan --hand myohand --setting sequential --method fm_cem --threads 1 --repeats 31 --naive false --compare-python true"
  "bench plan --hand myohand --setting sequential --method fm_cem --threads 2 --repeats 31 --naive false --compare-python true"
  "bench train --transitions 20000 --epochs 2 --threads 1 --compare-python true"
  "bench train --transitions 20000 --epochs 2 --threads 2 --compare-python true"
)
for ((r = 1; r <= rounds; ++r)); do
  for c in "${commands[@]}"; do
    for kernel in environment openblas; do
      if [ "$kernel" = environment ]; then
        out="$(modex $c 2>&1)" || true
      else
        out="$(env -u OPENBLAS_CORETYPE bash -c "source '$MODEX_WS/devel/setup.bash'; rosrun modex modex $c" 2>&1)" || true
      fi
      grep -E "^bench |python|ratio|windows" <<< "$out" | sed "s/^/round=$r kernel=$kernel | /"
    done
  done
done
