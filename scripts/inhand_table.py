#!/usr/bin/env python3
"""Prints docs/results/inhand.csv as the markdown table docs/inhand.md shows:
    python3 scripts/inhand_table.py [docs/results/inhand.csv]
    python3 scripts/inhand_table.py CSV --compare ours pddm [--past 10000] [--task reorient8]
(the second: two methods' success, each the mean over its seeds, at the transition counts
of the second's first seed).
One row per (task, method, seed, iteration): the transitions the evaluated model
was trained on, success rate and task reward over the iteration's planner
episodes, their drop rate, the held-out one-step object error, ms per planning
step, and the iteration's wall time (training + rollouts)."""
import csv
import sys


def compare(rows, a, b, past, task):
    """At each transition count of b's first seed past `past`: the mean success of a's seeds and
    of b's, each seed's row the one nearest in transitions; then how often a is ahead."""
    def seeds(method):
        out = {}
        for r in rows:
            if r["method"] == method and r["task"] == task:
                out.setdefault(r["seed"], []).append((int(r["transitions"]), float(r["success_rate"])))
        return out
    sa, sb = seeds(a), seeds(b)
    if not sa or not sb:
        sys.exit("no rows of %s or %s on %s" % (a, b, task))
    grid = [t for t, _ in sorted(sb[min(sb)]) if t > past]
    def near(runs, t):
        """The mean over the seeds that reached t (a row within 2,500 transitions, about one
        iteration and a half: a seed stopped early does not stand in with its last row)."""
        rows_at = [min(run, key=lambda x: abs(x[0] - t)) for run in runs.values()]
        rows_at = [r for r in rows_at if abs(r[0] - t) <= 2500]
        return (sum(r[1] for r in rows_at) / len(rows_at) if rows_at else 0.0), len(rows_at)
    print("| transitions (%s seed %s) | %s (mean of %d seeds) | %s (mean of %d seeds) |" % (b, min(sb), a, len(sa), b, len(sb)))
    print("|---|---|---|")
    tally = {"ahead": 0, "level": 0, "behind": 0}
    label = lambda m, n, total: "%.3f" % m if n == total else "%.3f (%d seeds)" % (m, n)
    for t in grid:
        (ma, na), (mb, nb) = near(sa, t), near(sb, t)
        if na == 0:  # no seed of a reached this count (b's first seed always has)
            print("| %d | none yet | %s |" % (t, label(mb, nb, len(sb))))
            continue
        tally["ahead" if ma > mb + 1e-9 else "behind" if ma < mb - 1e-9 else "level"] += 1
        print("| %d | %s | %s |" % (t, label(ma, na, len(sa)), label(mb, nb, len(sb))))
    print("\n%s ahead of %s at %d of %d counts past %d, level at %d, behind at %d" % (
        a, b, tally["ahead"], sum(tally.values()), past, tally["level"], tally["behind"]))


args = sys.argv[1:]
path = args[0] if args and not args[0].startswith("--") else "docs/results/inhand.csv"
with open(path) as f:
    rows = list(csv.DictReader(f))
if "--compare" in args:  # --compare A B [--past 10000] [--task reorient8]
    i = args.index("--compare")
    opt = lambda k, d: args[args.index(k) + 1] if k in args else d
    compare(rows, args[i + 1], args[i + 2], int(opt("--past", "10000")), opt("--task", "reorient8"))
    sys.exit(0)
rows.sort(key=lambda r: (r["task"], r["method"], int(r["seed"]), int(r["iteration"])))
print("| task | method | seed | iteration | transitions | success | task reward | drop rate | object error (mm) | ms / plan step | minutes |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for r in rows:
    print("| %s | %s | %s | %s | %s | %.3f | %.2f | %.2f | %.1f | %.0f | %.1f |" % (
        r["task"], r["method"], r["seed"], r["iteration"], r["transitions"], float(r["success_rate"]),
        float(r["task_reward"]), float(r["drop_rate"]), 1000 * float(r["validation_object_error_m"]),
        float(r["ms_per_plan_step"]), (float(r["train_s"]) + float(r["rollout_s"])) / 60))
