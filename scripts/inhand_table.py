#!/usr/bin/env python3
"""Prints docs/results/inhand.csv as the markdown table docs/inhand.md shows:
    python3 scripts/inhand_table.py [docs/results/inhand.csv]
One row per (task, method, seed, iteration): the transitions the evaluated model
was trained on, success rate and task reward over the iteration's planner
episodes, their drop rate, the held-out one-step object error, ms per planning
step, and the iteration's wall time (training + rollouts)."""
import csv
import sys

path = sys.argv[1] if len(sys.argv) > 1 else "docs/results/inhand.csv"
with open(path) as f:
    rows = list(csv.DictReader(f))
rows.sort(key=lambda r: (r["task"], r["method"], int(r["seed"]), int(r["iteration"])))
print("| task | method | seed | iteration | transitions | success | task reward | drop rate | object error (mm) | ms / plan step | minutes |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for r in rows:
    print("| %s | %s | %s | %s | %s | %.3f | %.2f | %.2f | %.1f | %.0f | %.1f |" % (
        r["task"], r["method"], r["seed"], r["iteration"], r["transitions"], float(r["success_rate"]),
        float(r["task_reward"]), float(r["drop_rate"]), 1000 * float(r["validation_object_error_m"]),
        float(r["ms_per_plan_step"]), (float(r["train_s"]) + float(r["rollout_s"])) / 60))
