#!/usr/bin/env python3
"""The rehearsal's table beside the paper's (docs/real_inhand.md): per object and online
budget, successes within 3 degrees by the tracker and by ground truth, and whether they
agree on every trial (else on how many).
  python3 scripts/real_inhand_table.py docs/results/real_inhand.csv [--first N]
--first N counts only each group's first N trials (an evaluation of 30 targets begins with the
rehearsal's 10)."""
import argparse
import csv
from collections import OrderedDict

PAPER = {"cube": "6 / 10", "orange": "2 / 10", "cylinder": "8 / 10"}


def main(path, first=None):
    groups = OrderedDict()
    with open(path) as f:
        for row in csv.DictReader(f):
            key = (row["object"], row["method"], row["online_minutes"])
            rows = groups.setdefault(key, [])
            if first is None or len(rows) < first:
                rows.append(row)
    print("| object | method | exploration min | online min | by the tracker | by ground truth | agree | paper |")
    print("|---|---|---|---|---|---|---|---|")
    for (obj, method, online), rows in groups.items():
        tracker = sum(int(r["success_tracker"]) for r in rows)
        truth = sum(int(r["success_truth"]) for r in rows)
        agreeing = sum(r["success_tracker"] == r["success_truth"] for r in rows)
        agree = "yes" if agreeing == len(rows) else f"{agreeing} of {len(rows)} trials"
        print(f"| {obj} | {method} | {rows[0]['explore_minutes']} | {online} | {tracker} / {len(rows)} | "
              f"{truth} / {len(rows)} | {agree} | {PAPER.get(obj, '')} |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", nargs="?", default="docs/results/real_inhand.csv")
    parser.add_argument("--first", type=int, help="only each group's first N trials")
    args = parser.parse_args()
    if args.first is not None and args.first < 1:
        parser.error("--first must be >= 1")
    main(args.csv, args.first)
