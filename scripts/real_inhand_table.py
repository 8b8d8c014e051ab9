#!/usr/bin/env python3
"""The rehearsal's table beside the paper's (docs/real_inhand.md): per object and online
budget, successes within 3 degrees by the tracker and by ground truth, and whether they
agree on every trial.  python3 scripts/real_inhand_table.py docs/results/real_inhand.csv"""
import csv
import sys
from collections import OrderedDict

PAPER = {"cube": "6 / 10", "orange": "2 / 10", "cylinder": "8 / 10"}


def main(path):
    groups = OrderedDict()
    with open(path) as f:
        for row in csv.DictReader(f):
            key = (row["object"], row["method"], row["online_minutes"])
            groups.setdefault(key, []).append(row)
    print("| object | method | exploration min | online min | by the tracker | by ground truth | agree | paper |")
    print("|---|---|---|---|---|---|---|---|")
    for (obj, method, online), rows in groups.items():
        tracker = sum(int(r["success_tracker"]) for r in rows)
        truth = sum(int(r["success_truth"]) for r in rows)
        agree = all(r["success_tracker"] == r["success_truth"] for r in rows)
        print(f"| {obj} | {method} | {rows[0]['explore_minutes']} | {online} | {tracker} / {len(rows)} | "
              f"{truth} / {len(rows)} | {'yes' if agree else 'no'} | {PAPER.get(obj, '')} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/real_inhand.csv")
