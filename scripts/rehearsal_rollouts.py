#!/usr/bin/env python3
"""What a rehearsal's online rollouts did, block by block, from its log.

The rehearsal logs one line per rollout ("rehearsal: rollout N (M of 30 min): <how it
ended> ...: yaw A -> B degrees, goal G, error E"). Given a ROS log (a run's
~/.ros/log/<run_id>/rosout.log, or a file of those lines such as
docs/results/real_inhand_<run>_rollouts.txt), prints for each block of --block rollouts how
many were solved (within 3 degrees), how many ended because the tag stayed lost, the median
turn towards the goal and the median final error, then the same over all of them.

  python3 scripts/rehearsal_rollouts.py LOG [--block 40] [--save FILE]

--save writes the rollout lines themselves to FILE (the record kept beside a run's rows).
"""
import argparse
import re
import statistics
import sys

LINE = re.compile(r"rehearsal: rollout (\d+) \([\d.]+ of [\d.]+ min\): (.*?): yaw (\S+) -> (\S+) degrees, "
                  r"goal \S+, error (\S+)")


def parse(path):
    """The rollouts in order of their number (a resumed run's repeat of a number: its last line)."""
    rollouts = {}
    with open(path, errors="replace") as f:
        for raw in f:
            m = LINE.search(raw)
            if m:
                rollouts[int(m.group(1))] = {"outcome": m.group(2), "turn": float(m.group(4)) - float(m.group(3)),
                                             "error": float(m.group(5)),
                                             "line": raw[raw.index("rehearsal: rollout"):].rstrip()}
    return [rollouts[n] for n in sorted(rollouts)]


def summary(rows):
    solved = sum(r["outcome"].startswith("solved") for r in rows)
    lost = sum("held" in r["outcome"] and "in a row" in r["outcome"] for r in rows)
    turn = statistics.median(r["turn"] for r in rows)
    err = statistics.median(abs(r["error"]) for r in rows)
    return f"{len(rows)} rollouts: {solved} solved, {lost} ended with the tag lost, median turn {turn:.1f} deg, median |error| {err:.1f} deg"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log")
    ap.add_argument("--block", type=int, default=40)
    ap.add_argument("--save")
    a = ap.parse_args()
    if a.block < 1:
        sys.exit("--block must be >= 1")
    rows = parse(a.log)
    if not rows:
        sys.exit(f"{a.log}: no 'rehearsal: rollout' lines")
    for b in range(0, len(rows), a.block):
        print(f"rollouts {b}-{min(b + a.block, len(rows)) - 1}: {summary(rows[b:b + a.block])}")
    print(f"all: {summary(rows)}")
    if a.save:
        with open(a.save, "w") as f:
            f.write("\n".join(r["line"] for r in rows) + "\n")


if __name__ == "__main__":
    main()
