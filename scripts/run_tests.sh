#!/usr/bin/env bash
# The README's test command: set up, build, run every gtest and rostest, and
# fail when any test failed or when no test ran at all.
set -euo pipefail
bash "$(dirname "$0")/setup.sh"
# the tests only: Slurm and munge, for test_slurm's one-node cluster (a user's setup does not
# get daemons it did not ask for)
if ! dpkg -s slurm-wlm munge >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends slurm-wlm munge
fi
source "$(dirname "$0")/common.sh"
modex_source_ws
cd "$MODEX_WS"
python3 "$MODEX_SRC/scripts/generate_hand_models.py" --check
rm -rf build/test_results/modex
# every test must build: a test that does not compile must fail the run, not vanish from it
catkin_make tests -DPYTHON_EXECUTABLE=/usr/bin/python3 -DPython3_EXECUTABLE=/usr/bin/python3 -j"$(nproc)"
# run_tests exits 0 even when tests fail: the verdict is catkin_test_results'
catkin_make run_tests_modex -DPYTHON_EXECUTABLE=/usr/bin/python3 -DPython3_EXECUTABLE=/usr/bin/python3 -j1 || true
results="build/test_results/modex"
count=$(find "$results" -name '*.xml' 2>/dev/null | wc -l)
# every test target must have left its result file
missing=0
for t in $(grep -oP '^\s*catkin_add_gtest\(\K\w+' "$MODEX_SRC/CMakeLists.txt"); do
  [ -f "$results/gtest-$t.xml" ] || { echo "run_tests: gtest $t left no result" >&2; missing=1; }
done
for f in $(grep -oP '^\s*add_rostest_gtest\(\w+\s+\K\S+\.test' "$MODEX_SRC/CMakeLists.txt"); do
  name="rostest-$(echo "${f%.test}" | tr '/' '_').xml"
  [ -f "$results/$name" ] || { echo "run_tests: rostest $f left no result ($name)" >&2; missing=1; }
done
if [ "$count" -eq 0 ] || [ "$missing" -ne 0 ]; then
  echo "run_tests: some test did not run" >&2
  exit 1
fi
summary=$(catkin_test_results "$results") && status=0 || status=$?
echo "$summary"
# the failed test cases with the first lines of their messages (a log's tail shows which),
# then a plain closing line: N passed, N failed
python3 - "$results" <<'PY'
import os, sys, glob, xml.etree.ElementTree as ET
tests = failures = errors = skipped = 0
for f in sorted(glob.glob(sys.argv[1] + "/**/*.xml", recursive=True)):
    root = ET.parse(f).getroot()
    suites = [root] if root.tag == "testsuite" else root.findall("testsuite")
    for s in suites:
        tests += int(s.get("tests", 0)); failures += int(s.get("failures", 0))
        errors += int(s.get("errors", 0)); skipped += int(s.get("skipped", s.get("disabled", 0)) or 0)
        for case in s.findall("testcase"):
            for bad in case.findall("failure") + case.findall("error"):
                text = (bad.get("message") or bad.text or "").strip().splitlines()
                print("FAILED %s: %s.%s" % (os.path.basename(f), case.get("classname"), case.get("name")))
                for line in text[:6]:
                    print("    " + line[:300])
if tests == 0:
    print("run_tests: the result files hold no test cases", file=sys.stderr); sys.exit(1)
bad = failures + errors
print("%d passed, %d failed, %d skipped" % (tests - bad - skipped, bad, skipped))
PY
exit "$status"
