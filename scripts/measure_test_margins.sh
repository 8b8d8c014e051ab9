#!/usr/bin/env bash
# Measures the margins of the learned-behaviour tests: runs them over several seeds
# (MODEX_TEST_SEED) and under the BLAS and ATen kernels other x86-64 processors pick,
# and prints, per checked quantity, the worst value seen against the threshold.
# A scratch tool for whoever sets a threshold: never run by CI or by the tests.
#
#   bash scripts/measure_test_margins.sh [--seeds "0 1 2"] [--tests "test_gesture test_plan"] [--out DIR]
#
# Kernels: OPENBLAS_CORETYPE picks OpenBLAS's sgemm (Haswell = AVX2; SkylakeX = AVX-512,
# only where this CPU has it; Sandybridge = AVX); ATEN_CPU_CAPABILITY picks libtorch's
# elementwise kernels (avx512 / avx2 / default). Each run is one process per combination.
set -euo pipefail
source "$(dirname "$0")/common.sh"
seeds="0 1 2"
tests="test_gesture test_plan"
out="$(mktemp -d /tmp/modex_margins.XXXX)"
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds="$2"; shift 2 ;;
    --tests) tests="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"
combos=("Haswell:avx2" "Sandybridge:default")
if grep -q avx512f /proc/cpuinfo; then combos=("Haswell:avx512" "SkylakeX:avx512" "${combos[@]}"); fi
bin="$MODEX_WS/devel/lib/modex"
for t in $tests; do
  [ -x "$bin/$t" ] || { echo "no $bin/$t: build the tests first (catkin_make tests)" >&2; exit 1; }
done
for seed in $seeds; do             # every kernel at one seed before the next seed
  for combo in "${combos[@]}"; do
    blas="${combo%%:*}"; aten="${combo##*:}"
    for t in $tests; do
      log="$out/$t.$blas.$aten.seed$seed.log"
      [ -s "$log" ] && grep -q "PASSED\|FAILED" "$log" && continue   # resumable
      echo "== $t  OPENBLAS_CORETYPE=$blas ATEN_CPU_CAPABILITY=$aten MODEX_TEST_SEED=$seed" >&2
      filter="*"
      [ "$t" = test_plan ] && filter="ReachInSim.*"
      OPENBLAS_CORETYPE="$blas" ATEN_CPU_CAPABILITY="$aten" MODEX_TEST_SEED="$seed" \
        "$bin/$t" --gtest_filter="$filter" > "$log" 2>&1 || true
    done
  done
done
python3 - "$out" <<'PY'
import glob, os, re, sys
# The library's thresholds (include/modex/gesture/library.h; no gesture overrides them):
# the test asserts them with an allowance (test_gesture.cpp), the report prints the test's.
LIBRARY = {"cm": 2.0, ">=": 0.9, "<=": 0.8}
def slack(v, op, lim):  # from the threshold towards the ideal value: 1 ideal, 0 on it, < 0 failed
    return (v - lim) / (1 - lim) if op == ">=" else (lim - v) / lim
rows = {}
for log in sorted(glob.glob(sys.argv[1] + "/*.log")):
    run = os.path.basename(log)[:-4].split(".", 1)[1]
    for line in open(log, errors="replace"):
        m = re.match(r"\[ gesture  \] (\S+) (\S+)\s+(pass|FAIL)\s+(margin \S+ \(.*?\)\)\s+)?(.*)$", line)
        if m:
            worst = None  # the tightest criterion against the printed (test) thresholds
            for c in m[5].split("; "):
                t = re.match(r"(.*) ([-0-9.e+]+)( cm)? \((<=|>=) ([0-9.e+-]+)\)", c)
                if not t: continue
                v, op, lim = float(t[2]), t[4], float(t[5])
                lib = LIBRARY["cm"] if t[3] else LIBRARY[op]
                k = (slack(v, op, lim), slack(v, op, lib), c)
                if worst is None or k < worst: worst = k
            if worst:
                # test_gesture runs a second trial only after a miss: its rows are kept apart
                second = " (2nd trial)" if line.rstrip().endswith("(second trial)") else ""
                rows.setdefault("gesture " + m[1] + " " + m[2] + second, []).append((worst[0], worst[1], run, worst[2]))
        m = re.match(r"\[ reach    \] allegro modex success (\d+) % \(>= 70\), error ([0-9.]+) cm", line)
        if m:
            s_, e_ = float(m[1]), float(m[2])
            rows.setdefault("reach success %", []).append(((s_ - 70) / 30, (s_ - 70) / 30, run, m[1] + " %"))
            rows.setdefault("reach error cm", []).append(((1.5 - e_) / 1.5, (1.5 - e_) / 1.5, run, m[2] + " cm"))
print("%-30s %4s %7s %8s  %s" % ("quantity", "runs", "worst", "library", "where (value)"))
for k in sorted(rows):
    v = rows[k]
    worst = min(v)
    fails = sum(1 for x in v if x[0] < 0)
    print("%-30s %4d %+7.3f %+8.3f  %s (%s)%s" % (k, len(v), worst[0], min(x[1] for x in v), worst[2], worst[3],
          "   FAILS in %d" % fails if fails else ""))
print("worst: the tightest criterion's slack from the test's threshold towards the ideal value (1 ideal,")
print("0 on the threshold, < 0 failed); library: the same against the library's own thresholds. Logs:", sys.argv[1])
PY
