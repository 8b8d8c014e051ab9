#!/usr/bin/env python3
"""Planning samples each method needs to reach a given success, from the budget ablations.

    python3 scripts/samples_to_success.py [docs/results]

Reads every ablation_budget_<hand>_<setting>.csv (`modex eval ablation`: 5 sample counts at the
default iterations and 4 other iteration counts at the default samples, the same targets for
every method) and, for each success level, takes the fewest planning samples per step (samples x
iterations) at which a method reached it. Writes samples_to_success.csv and prints a markdown
table with MoDex's samples as a share of FM+CEM's ("-": the level was not reached in the grid;
"<=": reached at the grid's smallest budget, so the true figure is that or fewer).
"""
import csv
import glob
import os
import sys

LEVELS = (50, 80, 90)


def fewest(rows, method, level):
    budgets = [int(r["planning_samples"]) for r in rows
               if r["method"] == method and float(r["success_rate"]) >= level]
    return min(budgets) if budgets else None


def main(out):
    table = []
    for path in sorted(glob.glob(os.path.join(out, "ablation_budget_*.csv"))):
        with open(path) as f:
            rows = list(csv.DictReader(f))
        if not rows:
            continue
        hand, setting = rows[0]["hand"], rows[0]["setting"]
        episodes = rows[0]["episodes"]
        floor = min(int(r["planning_samples"]) for r in rows)  # the grid's smallest budget
        for level in LEVELS:
            modex, cem = fewest(rows, "modex", level), fewest(rows, "fm_cem", level)
            ratio = modex / cem if modex and cem else None
            # reached at the grid's smallest budget: the true figure is that or fewer
            bound = "<=" if modex == floor else ""
            table.append({"hand": hand, "setting": setting, "success_level": level,
                          "modex_samples": (bound + str(modex)) if modex else "",
                          "fm_cem_samples": (("<=" if cem == floor else "") + str(cem)) if cem else "",
                          # both at the floor: the grid cannot tell them apart
                          "modex_share": ("both at the grid's floor" if modex == floor and cem == floor
                                          else (bound + f"{ratio:.2f}") if ratio else ""),
                          "episodes_per_point": episodes})
    dst = os.path.join(out, "samples_to_success.csv")
    with open(dst, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0].keys()) if table else ["hand"])
        w.writeheader()
        w.writerows(table)
    print("| hand | setting | success | MoDex samples | FM+CEM samples | MoDex / FM+CEM |")
    print("|---|---|---|---|---|---|")
    for r in table:
        print(f"| {r['hand']} | {r['setting']} | {r['success_level']} % | {r['modex_samples'] or '-'} | "
              f"{r['fm_cem_samples'] or '-'} | {r['modex_share'] or '-'} |")
    print(f"wrote {dst}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/results")
