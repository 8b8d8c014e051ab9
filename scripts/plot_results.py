#!/usr/bin/env python3
"""Draws the docs' plots from the CSVs the modex tool writes (Debian's matplotlib):
    /usr/bin/python3 scripts/plot_results.py docs/results
  data_volume.csv            -> data_volume.png   (the paper's Fig. 4(a))
  ablation_budget_*.csv      -> ablation_budget_*.png (Fig. 4(b) and the appendix)
  reach.csv, rl_curves/      -> data_consumption.png (success against training transitions, per hand)
  inhand.csv                 -> inhand_<task>.png (success against transitions, log axis, the paper's points)
Each figure's footer names this command and the commit it was made at.
"""
import csv
import glob
import os
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def provenance():
    """The command and commit a figure came from, for its footer."""
    import subprocess
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository
    try:
        sha = subprocess.run(["git", "-C", here, "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "--", "docs/results", "scripts"],
                               capture_output=True, text=True).stdout.strip()
        sha += " + uncommitted changes" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        sha = "unknown (not a git checkout)"
    return "made by /usr/bin/python3 scripts/plot_results.py %s at commit %s" % (OUT, sha)


def save(fig, path, dpi):
    """Saves a figure with a footer naming the command and commit that made it."""
    fig.text(0.995, 0.004, provenance(), ha="right", va="bottom", fontsize=6, color="0.45")
    fig.savefig(path, dpi=dpi)


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def data_volume(out):
    path = os.path.join(out, "data_volume.csv")
    if not os.path.exists(path):
        return
    r = rows(path)
    fig, ax = plt.subplots(figsize=(6, 4))
    for hand in sorted({x["hand"] for x in r}):
        pts = [(int(x["train_transitions"]), float(x["eval_mse_m2"]) * 1e4) for x in r if x["hand"] == hand]
        dim = [x["action_dim"] for x in r if x["hand"] == hand][0]
        ax.plot(*zip(*sorted(pts)), marker="o", label="%s (%s actions)" % (hand, dim))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("training transitions")
    ax.set_ylabel("held-out one-step MSE (cm$^2$)")
    ax.set_title("Forward-model error against data volume (%s)" % r[0]["setting"])
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save(fig, os.path.join(out, "data_volume.png"), dpi=120)


def budget(out):
    for path in glob.glob(os.path.join(out, "ablation_budget_*.csv")):
        r = rows(path)
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for method in sorted({x["method"] for x in r}):
            m = [x for x in r if x["method"] == method]
            base_it = max(set(x["iterations"] for x in m), key=[x["iterations"] for x in m].count)
            s = sorted((int(x["samples"]), float(x["reach_error_cm"])) for x in m if x["iterations"] == base_it)
            axes[0].plot(*zip(*s), marker="o", label=method)
            base_n = max(set(x["samples"] for x in m), key=[x["samples"] for x in m].count)
            it = sorted((int(x["iterations"]), float(x["reach_error_cm"])) for x in m if x["samples"] == base_n)
            axes[1].plot(*zip(*it), marker="o", label=method)
        axes[0].set_xscale("log")
        axes[0].set_xlabel("samples per CEM iteration")
        axes[1].set_xlabel("CEM iterations")
        for ax in axes:
            ax.set_ylabel("reach error (cm)")
            ax.grid(True, alpha=0.3)
            ax.legend()
        fig.suptitle("Reach error against planning budget: %s %s" % (r[0]["hand"], r[0]["setting"]))
        fig.tight_layout()
        save(fig, path[:-4] + ".png", dpi=120)


def consumption(out):
    """Per hand, sequential setting: success against the transitions trained on (log axis).
    SAC and SAR as learning curves (rl_curves/, 20 evaluation episodes a point) ending in their
    100-episode cell; the model-based methods as points at the data their models saw."""
    path = os.path.join(out, "reach.csv")
    if not os.path.exists(path):
        return
    r = [x for x in rows(path) if x["setting"] == "sequential"]
    hands = ["robotiq", "allegro", "shadow", "myohand"]
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8), sharex=True, sharey=True)
    styles = {"modex": ("o", "C0"), "fm_cem": ("s", "C1"), "fm_bgd": ("^", "C2"), "fm_rs": ("v", "C3"),
              "sac": ("D", "C4"), "sar": ("X", "C5")}
    for ax, hand in zip(axes, hands):
        for method in ("sac", "sar"):
            curve = os.path.join(out, "rl_curves", "%s_sequential_%s.csv" % (hand, method))
            if os.path.exists(curve):
                c = rows(curve)
                pts = [(int(x["steps"]), float(x["success_rate"])) for x in c if int(x["steps"]) > 0]
                ax.plot(*zip(*pts), color=styles[method][1], alpha=0.7, label="%s curve" % method.upper())
        for method, (marker, color) in styles.items():
            pts = [(int(x["train_transitions"]), float(x["success_rate"])) for x in r
                   if x["hand"] == hand and x["method"] == method]
            if pts:
                ax.scatter(*zip(*pts), marker=marker, color=color, s=45, zorder=3, label=method)
        ax.set_xscale("log")
        ax.set_ylim(-3, 103)
        ax.set_title(hand)
        ax.set_xlabel("training transitions")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("success rate (%)")
    seen = {}
    for ax in axes:
        for h, l in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(l, h)
    if seen:
        axes[0].legend(list(seen.values()), list(seen.keys()), fontsize=7, loc="lower left")
    fig.suptitle("Data consumption, sequential reach: model-free learning curves against the model-based methods' data")
    fig.tight_layout()
    save(fig, os.path.join(out, "data_consumption.png"), dpi=110)
    plt.close(fig)


# The paper's in-hand results as far as they are published (modex-facts.md: the
# project page's figure): (log10 transitions, success) for Ours, and target2's task reward.
PAPER_INHAND = {"reorient8": (4.4, 0.42), "reorient100": (4.4, 0.35)}
PAPER_TARGET2_REWARD = (4.0, 16.0)


def inhand(out):
    path = os.path.join(out, "inhand.csv")
    if not os.path.exists(path):
        return
    r = rows(path)
    # the first runs (2026-12-16: the CEM executed the better of its mean and best sample), thin and dotted
    first_path = os.path.join(out, "inhand_first_runs.csv")
    first = rows(first_path) if os.path.exists(first_path) else []
    for task in sorted({x["task"] for x in r}):
        metric = "task_reward" if task == "target2" else "success_rate"
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4))
        for method in ["ours", "ours_end2end", "pddm", "pddm_msl", "sac"]:
            for seed in sorted({x["seed"] for x in r if x["task"] == task and x["method"] == method}):
                sel = sorted((int(x["transitions"]), float(x[metric]), float(x["drop_rate"])) for x in r
                             if x["task"] == task and x["method"] == method and x["seed"] == seed
                             and int(x["transitions"]) > 0)
                if sel:
                    t, y, d = zip(*sel)
                    label = "%s (seed %s)" % (method, seed)
                    if method == "sac":
                        label += ", deterministic evaluation"
                    ax.plot(t, y, marker="o", ms=3, label=label)
                    ax2.plot(t, d, marker="o", ms=3, label=label)
        for method in ["ours", "ours_end2end", "pddm", "pddm_msl"]:
            sel = sorted((int(x["transitions"]), float(x[metric]), float(x["drop_rate"])) for x in first
                         if x["task"] == task and x["method"] == method)
            if sel:
                t, y, d = zip(*sel)
                label = "%s, first runs (CEM best-of)" % method
                ax.plot(t, y, ls=":", lw=1, marker=".", ms=2, label=label)
                ax2.plot(t, d, ls=":", lw=1, marker=".", ms=2, label=label)
        # the runs under the authors' protocol (--authors true, docs/inhand.md), dashed
        authors_path = os.path.join(out, "inhand_authors", "inhand.csv")
        authors = rows(authors_path) if os.path.exists(authors_path) else []
        for method in ["ours", "ours_end2end", "pddm", "pddm_msl"]:
            sel = sorted((int(x["transitions"]), float(x[metric]), float(x["drop_rate"])) for x in authors
                         if x["task"] == task and x["method"] == method and int(x["transitions"]) > 0)
            if sel:
                t, y, d = zip(*sel)
                label = "%s, the authors' protocol (seed 0)" % method
                ax.plot(t, y, ls="--", marker="s", ms=3, label=label)
                ax2.plot(t, d, ls="--", marker="s", ms=3, label=label)
        # SIM+CEM learns nothing (transitions 0): a level line, the planner with a perfect model;
        # inhand.csv's run executed the CEM's best sample, inhand_simcem_mean/ its final mean
        # (the learned runs' choice)
        mean_path = os.path.join(out, "inhand_simcem_mean", "inhand.csv")
        for rs, how, ls in ((r, "best sample", "--"),
                            (rows(mean_path) if os.path.exists(mean_path) else [], "mean", "-.")):
            for x in rs:
                if x["task"] == task and x["method"] == "sim_cem":
                    for a, v in ((ax, float(x[metric])), (ax2, float(x["drop_rate"]))):
                        a.axhline(v, color="grey", ls=ls, lw=1,
                                  label="sim_cem executing its %s (seed %s, %s episodes)" % (how, x["seed"], x["episodes"]))
        if task in PAPER_INHAND:
            lx, y = PAPER_INHAND[task]
            ax.plot([10 ** lx], [y], "k*", ms=12, label="paper, Ours")
        if task == "target2":
            lx, y = PAPER_TARGET2_REWARD
            ax.plot([10 ** lx], [y], "k*", ms=12, label="paper, Ours")
        for a in (ax, ax2):
            a.set_xscale("log")
            a.set_xlabel("transitions the model was trained on")
            a.grid(True, which="both", alpha=0.3)
        ax.set_ylabel("task reward" if metric == "task_reward" else "success rate (planner episodes)")
        ax2.set_ylabel("drop rate (planner episodes)")
        ax2.set_ylim(-0.05, 1.05)
        ax.set_title("In-hand reorientation: %s" % task)
        ax2.set_title("objects dropped")
        # below both panels: inside, the many lines would hide the paper's point
        handles, labels = ax.get_legend_handles_labels()
        fig.set_size_inches(10, 5.2)
        fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.035), ncol=3, fontsize=8)
        fig.tight_layout(rect=[0, 0.22, 1, 1])
        save(fig, os.path.join(out, "inhand_%s.png" % task), dpi=110)
        plt.close(fig)


def adaptation(out):
    """adaptation.csv: one panel per hand, the one-step error against fine-tune epochs, one line
    per fault scenario (epoch 0: the unchanged model right after the fault), the healthy model's
    error on healthy data dotted."""
    path = os.path.join(out, "adaptation.csv")
    if not os.path.exists(path):
        return
    r = rows(path)
    hands = sorted({x["hand"] for x in r})
    if not hands:
        return
    fig, axes = plt.subplots(1, len(hands), figsize=(4.5 * len(hands), 4), squeeze=False)
    for ax, hand in zip(axes[0], hands):
        sel = [x for x in r if x["hand"] == hand]
        healthy = [float(x["error_mm"]) for x in sel if int(x["epoch"]) == -1]
        for scen in sorted({x["scenario"] for x in sel}, key=lambda n: (n.startswith("fatigue"), n)):
            pts = sorted((int(x["epoch"]), float(x["error_mm"])) for x in sel
                         if x["scenario"] == scen and int(x["epoch"]) >= 0)
            if pts:
                e, y = zip(*pts)
                ax.plot(e, y, marker="o", ms=2, ls="--" if scen.startswith("fatigue") else "-", label=scen)
        if healthy:
            ax.axhline(sum(healthy) / len(healthy), color="k", ls=":", lw=1, label="healthy model, healthy hand")
        ax.set_yscale("log")
        ax.set_xlabel("fine-tune epochs (0: right after the fault)")
        ax.set_ylabel("one-step prediction error, RMS (mm)")
        ax.set_title("%s, %s" % (hand, sel[0]["setting"]))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, os.path.join(out, "adaptation.png"), dpi=110)
    plt.close(fig)


def adaptation_online(out, stem="adaptation_online"):
    """adaptation_online.csv (in-process) or adaptation_online_ros.csv (through ROS): one panel per
    hand and scenario, reach success per block of targets against the targets reached, with online
    adaptation (solid) and without (dashed); the fault's target dotted."""
    path = os.path.join(out, stem + ".csv")
    if not os.path.exists(path):
        return
    r = rows(path)
    panels = sorted({(x["hand"], x["setting"]) for x in r})
    if not panels:
        return
    per = {p: [] for p in panels}
    for x in r:
        key = (x["hand"], x["setting"])
        if x["scenario"] not in per[key]:
            per[key].append(x["scenario"])
    cols = max(len(v) for v in per.values())
    fig, axes = plt.subplots(len(panels), cols, figsize=(2.6 * cols, 2.3 * len(panels)), squeeze=False,
                             sharex=True, sharey=True)
    for row, (hand, setting) in enumerate(panels):
        scens = sorted(per[(hand, setting)], key=lambda n: (n.startswith("fatigue"), n))
        for col in range(cols):
            ax = axes[row][col]
            if col >= len(scens):
                ax.axis("off")
                continue
            scen = scens[col]
            fault_target = None
            for adapt, style in (("on", "-"), ("off", "--")):
                sel = [x for x in r if (x["hand"], x["setting"], x["scenario"], x["adapt"]) ==
                       (hand, setting, scen, adapt)]
                if not sel:
                    continue
                sel.sort(key=lambda x: int(x["block"]))
                xs = [int(x["first_target"]) + int(x["targets"]) for x in sel]
                ax.plot(xs, [100 * float(x["success"]) for x in sel], ls=style, marker="o", ms=2,
                        label="online adaptation" if adapt == "on" else "no adaptation")
                for x in sel:  # the fault came after the last block that ended before fault_step
                    if int(x["steps_end"]) <= int(x["fault_step"]):
                        fault_target = int(x["first_target"]) + int(x["targets"])
            if fault_target is not None:
                ax.axvline(fault_target, color="k", ls=":", lw=1, label="fault")
            ax.set_ylim(-5, 105)
            ax.set_title("%s %s: %s" % (hand, setting.replace("_", "-"), scen), fontsize=7)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
            if row == len(panels) - 1:
                ax.set_xlabel("targets reached", fontsize=7)
            if col == 0:
                ax.set_ylabel("success per block (%)", fontsize=7)
            if row == 0 and col == 0:
                ax.legend(fontsize=6)
    fig.tight_layout()
    save(fig, os.path.join(out, stem + ".png"), dpi=110)
    plt.close(fig)


OUT = "docs/results"

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "docs/results"
    OUT = out
    data_volume(out)
    budget(out)
    consumption(out)
    inhand(out)
    adaptation(out)
    adaptation_online(out)
    adaptation_online(out, "adaptation_online_ros")
