"""The realistic world's error budget (issue 29) from an error-budget sweep's folder
(``valvesim sweep error_budget_grasp`` or ``error_budget_turn``): for each world of its grid
(the ideal one, each effect alone, all of them), the success with its Wilson 95 % interval, the
final error's distribution and the failures by class, as a table and a figure. A sweep whose
grid varies the method (an ablation: each fix left out in turn) gets a line per method, and
one that varies both a line per pair.

A grasp sweep's success is its ``success`` metric (the task's valve held, judged on the
truth) and its failures are classed by :func:`analysis.experiments.classify`. A turn sweep's
success is the whole task: ``turned``, ``complete`` and ``verified``; its failures, by the
first rule that holds:

- ``lost panel``, ``lost bottom lock``, ``collision``: as the grasp's;
- ``grasp missed``: the jaws never held the bar (``valve.grip``);
- ``wrist at its limit``: they held it, it did not turn, and the jaws' torque on it reached
  95 % of the wrist's limit (``valve.wrist_max_torque`` as the run set it);
- ``valve not turned``: they held it and it did not turn;
- ``not complete``: it turned, but the task did not release, back off and see it;
- ``other``.

``python -m analysis.budget DIR [--out PNG] [--markdown FILE] [--ablation-out PNG]`` prints
the table (and writes it as Markdown) and draws the figure. An ablation's sweep (lines ``M``
and ``M:-FIX``, issue 30's) gets a second table and figure: each fix's drop, what leaving it
out costs, with Newcombe's interval.
"""
from __future__ import annotations

import argparse
import math
import sys
import tomllib
from pathlib import Path

import numpy as np

from models.valve import UNIT as VALVE
from orchestrator.results_reader import load_trace

from .experiments import classify, upstream_class
from .plotting import pyplot
from .sweeps import (SweepError, analysed, command_problem, read_sweep, success_of,
                     sweep_folder, wilson, world_note)

TURN_CLASSES = ("lost panel", "lost bottom lock", "collision", "grasp missed",
                "wrist at its limit", "valve not turned", "not complete", "other")
TURN_SUCCESS = ("turned", "complete", "verified")
WRIST_SHARE = 0.95  # of the wrist's limit: at it


def _wrist_limit(run: Path) -> float:
    """The wrist's torque limit of a run: valve.wrist_max_torque as its scenario set it (the
    unit's default otherwise)."""
    v = VALVE.defaults("parameter")["wrist_max_torque"]
    f = run / "scenario.toml"
    if f.is_file():
        v = tomllib.loads(f.read_text()).get("set", {}).get("valve.wrist_max_torque", v)
    return float(np.ravel(v)[0])


def classify_turn(tr: dict, wrist_limit: float) -> str:
    """The class of a failed whole task's trace (the module docstring's rules)."""
    t = np.asarray(tr["time"], float)
    if "navigation.landmark" in tr and not np.any(np.asarray(tr["navigation.landmark"]) > 0):
        return "lost panel"
    early = upstream_class(tr, t)
    if early:
        return early
    grip = np.asarray(tr["valve.grip"]) > 0
    if not grip.any():
        return "grasp missed"
    if not tr["valve.turned"][-1] > 0:
        torque = np.abs(np.asarray(tr["valve.contact_torque"], float))
        if torque.max() >= WRIST_SHARE * wrist_limit:
            return "wrist at its limit"
        return "valve not turned"
    if "controller.grasp_state" in tr:
        return "not complete"
    return "other"


def _is_turn(rows) -> bool:
    return bool(rows) and all(c in rows[0] for c in TURN_SUCCESS)


def line(folder: Path, world: str, rows: list) -> dict:
    """One world's line of the budget."""
    turn = _is_turn(rows)
    try:
        ok = [r for r in rows if success_of(r, TURN_SUCCESS if turn else "success")]
    except SweepError as e:
        raise SweepError(f"{folder}: {e}") from None
    k, n = len(ok), len(rows)
    p, lo, hi = wilson(k, n)
    classes = TURN_CLASSES if turn else (
        "lost panel", "lost bottom lock", "collision", "grasp missed", "IK dead end",
        "timeout", "other")
    by = dict.fromkeys(classes, 0)
    for r in rows:
        if r in ok:
            continue
        run = folder / "runs" / r["run_id"]
        try:
            tr = load_trace(run)
            c = classify_turn(tr, _wrist_limit(run)) if turn else classify(tr)
        except (OSError, KeyError, ValueError):
            c = "other"
        by[c] = by.get(c, 0) + 1
    err = np.array([r["final_position_error_m"] for r in rows
                    if r.get("final_position_error_m") is not None], float)
    return {"world": world, "runs": n, "successes": k, "rate": p, "interval": (lo, hi),
            "error_m": err, "failures": by}


BY = ("world", "method")  # what a budget's lines may be of: its grid's worlds, its methods


def budget(folder) -> dict:
    """Every line, in the grid's order, with the sweep's name and its runs' labels: one a
    world (an error budget), a method (an ablation) or a pair of them, whichever of the two
    the grid varies (``by``)."""
    folder = Path(folder)
    rows = read_sweep(folder)
    by = [k for k in BY if rows and k in rows[0]]
    if not rows or not by:
        raise SweepError(f"{folder}: " + ("its sweep.csv has no runs yet" if not rows else
                         "not an error-budget sweep: its grid varies no world or method") +
                         "; allowed: the folder of valvesim sweep error_budget_grasp or "
                         "error_budget_turn, or a sweep whose grid has world or method")
    groups: dict = {}
    for r in rows:
        groups.setdefault(" / ".join(str(r[k]) for k in by), []).append(r)
    return {"name": folder.resolve().name, "note": world_note(folder), "by": by,
            "lines": [line(folder, w, rs) for w, rs in groups.items()]}


def _label(world: str) -> str:
    """A line's short name: each of its world and method without the file's name."""
    return " / ".join(w.split(":", 1)[1] if ":" in w else w for w in world.split(" / "))


def markdown(b: dict) -> str:
    """The budget as a Markdown table."""
    lines = b["lines"]
    classes = [c for c in lines[0]["failures"] if any(x["failures"].get(c) for x in lines)]
    head = [" / ".join(b.get("by", ["world"])), "success", "Wilson 95 %", "median error",
            "90 % error", *classes]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for x in lines:
        lo, hi = x["interval"]
        e = 1e3 * x["error_m"]
        med, p90 = (f"{np.median(e):.1f} mm", f"{np.percentile(e, 90):.1f} mm") if e.size \
            else ("-", "-")
        out.append("| " + " | ".join([
            f"`{x['world']}`", f"{x['successes']} of {x['runs']}",
            f"{100 * lo:.0f} to {100 * hi:.0f} %", med, p90,
            *[str(x["failures"].get(c, 0)) for c in classes]]) + " |")
    return "\n".join(out)


def _horizontal() -> dict:
    """A horizontal box plot's keyword: orientation from Matplotlib 3.10, vert before it."""
    import matplotlib
    major, minor = (int(x) for x in matplotlib.__version__.split(".")[:2])
    return {"orientation": "horizontal"} if (major, minor) >= (3, 10) else {"vert": False}


def plot_budget(b: dict):
    """Per world: the success with its interval (left), the final error's distribution
    (middle), the failures by class (right)."""
    plt = pyplot()
    lines = b["lines"]
    labels = [_label(x["world"]) for x in lines]
    y = np.arange(len(lines))
    fig, ax = plt.subplots(1, 3, figsize=(15, 0.45 * len(lines) + 1.8), sharey=True)
    rate = np.array([x["rate"] for x in lines])
    err = np.array([[x["rate"] - x["interval"][0] for x in lines],
                    [x["interval"][1] - x["rate"] for x in lines]])
    colours = ["C2" if lab == "ideal" else "C3" if lab in ("realistic", "paper") else "C0"
               for lab in labels]
    ax[0].barh(y, rate, xerr=err, color=colours, alpha=0.85, capsize=3)
    for yi, x in zip(y, lines):  # the count inside a long bar, after a short one
        inside = x["rate"] > 0.25
        ax[0].text(0.01 if inside else x["rate"] + 0.01, yi, f"{x['successes']}/{x['runs']}",
                   va="center", fontsize=8, color="white" if inside else "0.2")
    ax[0].set_yticks(y, labels)
    ax[0].set_xlim(0, 1.02)
    ax[0].set_xlabel("success (Wilson 95 %)")
    ax[0].invert_yaxis()
    errs = [1e3 * x["error_m"] if x["error_m"].size else np.array([np.nan]) for x in lines]
    ax[1].boxplot(errs, positions=y, widths=0.6, showfliers=True, flierprops={"markersize": 3},
                  **_horizontal())
    ax[0].set_yticks(y, labels)  # again: the box plot on the shared axis set its own
    ax[1].set_xscale("log")
    ax[1].set_xlabel("final grasp-point error [mm] (median, quartiles, 1.5 IQR)")
    classes = [c for c in lines[0]["failures"] if any(x["failures"].get(c) for x in lines)]
    left = np.zeros(len(lines))
    for i, c in enumerate(classes):
        v = np.array([x["failures"].get(c, 0) for x in lines], float)
        ax[2].barh(y, v, left=left, color=f"C{(i + 3) % 10}", label=c)
        left += v
    ax[2].set_xlabel("failed runs by class")
    ax[2].set_xlim(0, max(1.0, float(max(x["runs"] for x in lines))))
    if classes:
        ax[2].legend(fontsize=8, loc="upper right")
    else:
        ax[2].text(0.5, 0.5, "no run failed", transform=ax[2].transAxes, ha="center",
                   va="center", color="0.4")
    for a in ax:
        a.grid(True, axis="x", alpha=0.3)
    counts = sorted({x["runs"] for x in lines})
    runs = f"{counts[0]} common start poses" if len(counts) == 1 else \
        f"partial: {counts[0]} to {counts[-1]} runs a world, not yet like for like"
    what = "the paper's method, each effect alone" if b.get("by", ["world"]) == ["world"] \
        else "by " + " and ".join(b["by"])
    fig.suptitle(f"{b['name']}: {what} ({runs}; {b['note']})", fontsize=9)
    fig.tight_layout()
    return fig


def newcombe(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float, float]:
    """p1 - p2 and its 95 % interval by Newcombe's hybrid score method (1998, method 10) from
    the two Wilson intervals. For two independent samples; for runs paired by common random
    numbers it is conservative (too wide, never too narrow)."""
    p1, l1, u1 = wilson(k1, n1)
    p2, l2, u2 = wilson(k2, n2)
    d = p1 - p2
    return d, d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2), \
        d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)


def ablation(b: dict) -> list:
    """An ablation's drops: for each line ``M:-FIX`` of a line ``M`` (the whole method) in
    the same world, what leaving the fix out costs, p(M) - p(M:-FIX), with its interval (the
    drop the fix prevents); [] when the budget has no such lines."""
    lines = {x["world"]: x for x in b["lines"]}
    out = []
    for key, x in lines.items():
        parts = key.split(" / ")
        method = parts[-1]
        name, _, fixes = method.partition(":")
        if not fixes.startswith("-") or "," in fixes:
            continue
        full = lines.get(" / ".join(parts[:-1] + [name]))
        if full is None:
            continue
        d, lo, hi = newcombe(full["successes"], full["runs"], x["successes"], x["runs"])
        out.append({"line": key, "fix": fixes[1:], "without": x, "with": full,
                    "drop": d, "interval": (lo, hi)})
    return out


def ablation_markdown(rows: list) -> str:
    """The ablation's drops as a Markdown table."""
    out = ["| fix left out | success without it | with every fix | the drop it prevents "
           "(Newcombe 95 %) |", "|---|---|---|---|"]
    for r in rows:
        w, f = r["without"], r["with"]
        lo, hi = r["interval"]
        out.append(f"| `{r['fix']}` | {w['successes']} of {w['runs']} | {f['successes']} of "
                   f"{f['runs']} | {100 * r['drop']:+.0f} points ({100 * lo:+.0f} to "
                   f"{100 * hi:+.0f}) |")
    return "\n".join(out)


def plot_ablation(rows: list):
    """Each fix's drop (the success it prevents losing) with its interval."""
    plt = pyplot()
    y = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(7, 0.5 * len(rows) + 1.5))
    d = np.array([r["drop"] for r in rows])
    err = np.array([[r["drop"] - r["interval"][0] for r in rows],
                    [r["interval"][1] - r["drop"] for r in rows]])
    ax.barh(y, 100 * d, xerr=100 * err, color=["C3" if r["interval"][0] > 0 else "0.6"
                                              for r in rows], capsize=3)
    ax.axvline(0.0, color="0.3", lw=0.8)
    ax.set_yticks(y, [r["fix"] for r in rows])
    ax.invert_yaxis()
    ax.set_xlabel("success lost without the fix (points; Newcombe 95 %)")
    ax.set_title("the ablation: each fix left out in turn", fontsize=10)
    fig.tight_layout()
    return fig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.budget",
                                 description="an error-budget sweep's table and figure")
    ap.add_argument("folder", help="the sweep's output folder (its sweep.csv and runs/)")
    ap.add_argument("--out", help="write the figure to this PNG")
    ap.add_argument("--markdown", help="write the table to this Markdown file")
    ap.add_argument("--ablation-out", help="an ablation's (lines M and M:-FIX): write the "
                    "figure of each fix's drop to this PNG")
    ap.add_argument("--force", action="store_true", help="replace files that exist")
    a = ap.parse_args(argv)
    bad = command_problem("analysis.budget", [a.folder],
                          [("--out", a.out), ("--markdown", a.markdown),
                           ("--ablation-out", a.ablation_out)], a.force,
                          "the output folder of valvesim sweep error_budget_grasp or "
                          "error_budget_turn")
    if bad:
        return bad
    b = analysed("analysis.budget", budget, sweep_folder(a.folder))
    if b is None:
        return 2
    table = markdown(b)
    drops = ablation(b)
    if drops:
        table += "\n\n" + ablation_markdown(drops)
    print(table)
    if a.markdown:
        Path(a.markdown).write_text(table + "\n")
    if a.out:
        plot_budget(b).savefig(a.out, dpi=110, format="png")  # the name as given
        print(f"figure: {a.out}")
    if a.ablation_out:
        if not drops:
            print(f"analysis.budget: {a.folder} has no ablation (lines M and M:-FIX of one "
                  "method): no --ablation-out figure", file=sys.stderr)
            return 2
        plot_ablation(drops).savefig(a.ablation_out, dpi=110, format="png")
        print(f"figure: {a.ablation_out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
