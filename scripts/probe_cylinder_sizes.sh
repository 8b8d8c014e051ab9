#!/usr/bin/env bash
# How far random actions turn cylinders of other sizes and placements in the upturned
# XHAND (`modex eval rotate-reach`, 200 trials each): is the cylinder's size what keeps
# it from turning? (docs/real_inhand.md, "The cylinder's placement searched").
# Each variant is a copy of config/, models/ and scripts/ in a scratch folder with the
# cylinder's size, mass and top tag changed in config/tags/objects.yaml and its tilt and
# start in scripts/generate_hand_models.py, the scenes regenerated there, and the tool
# run on it through MODEX_ROOT; the repository's own scene is not touched.
#   bash scripts/probe_cylinder_sizes.sh [radii "0.02 0.0225 0.025 0.03"] [half heights "0.03 0.04"]
#        [tilts "-0.12 -0.2 -0.25"] [starts along the palm "centre -0.07 -0.085"]
# One line a variant: its name, mass, tag size, then rotate-reach's two closing lines.
set -euo pipefail
src="$(cd "$(dirname "$0")/.." && pwd)"
radii="${1:-0.02 0.0225 0.025 0.03}"; halves="${2:-0.03 0.04}"
tilts="${3:--0.12 -0.2 -0.25}"; starts="${4:-centre -0.07 -0.085}"
scratch="$(mktemp -d)"; trap 'rm -rf "$scratch"' EXIT
for r in $radii; do for hh in $halves; do for tilt in $tilts; do for along in $starts; do
  # a printed shell: PLA's 1240 kg/m^3 over 40 % of the solid's volume; the tag as large as the cap allows
  m=$(python3 -c "import math; print(round(0.4 * 1240 * math.pi * $r * $r * 2 * $hh, 3))")
  ts=$(python3 -c "print(0.03 if $r < 0.025 else 0.035 if $r < 0.03 else 0.04)")
  name="r${r}_h${hh}_t${tilt}_a${along}"; d="$scratch/$name"
  mkdir -p "$d"; cp -r "$src/config" "$src/models" "$src/scripts" "$d/"
  python3 - "$d" "$r" "$hh" "$m" "$ts" "$tilt" "$along" <<'PY'
import re, sys
d, r, hh, m, ts, tilt, along = sys.argv[1:]
p = d + "/config/tags/objects.yaml"; s = open(p).read()
s2 = re.sub(r"- \{id: 10, size: [0-9.]+, position: \[0\.0, 0\.0, [0-9.]+\]",
            "- {id: 10, size: %s, position: [0.0, 0.0, %s]" % (ts, hh), s)
s2 = re.sub(r"cylinder: \{shape: cylinder, size: \[[0-9., ]+\], mass: [0-9.]+",
            "cylinder: {shape: cylinder, size: [%s, %s], mass: %s" % (r, hh, m), s2)
assert s2.count("id: 10, size: %s" % ts) == 1 and "size: [%s, %s]" % (r, hh) in s2, "objects.yaml changed shape"
open(p, "w").write(s2)
p = d + "/scripts/generate_hand_models.py"; s = open(p).read()
s2 = s.replace('XHAND_SCENE_TILT_BY_SHAPE = {"box": -0.25}', 'XHAND_SCENE_TILT_BY_SHAPE = {"box": -0.25, "cylinder": %s}' % tilt)
if along != "centre":
    s2 = s2.replace('XHAND_START_ALONG_PALM = {"sphere": -0.080, "box": -0.085}',
                    'XHAND_START_ALONG_PALM = {"sphere": -0.080, "box": -0.085, "cylinder": %s}' % along)
assert s2 != s, "generate_hand_models.py changed shape"
open(p, "w").write(s2)
PY
  python3 "$d/scripts/generate_hand_models.py" > /dev/null
  out=$(MODEX_ROOT="$d" rosrun modex modex eval rotate-reach --object cylinder --trials 200 2>&1 | tail -2 | tr '\n' ' ')
  echo "$name mass=$m tag=$ts $out"
  rm -rf "$d"
done; done; done; done
