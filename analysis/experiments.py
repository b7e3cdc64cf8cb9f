"""The paper's experiments beyond one run (issue 15): how often the grasp succeeds, and why it
fails when it does, from a sweep's results folders.

A failed run is classified from its trace by these rules, the first that holds:

- ``lost panel``: the navigation never had its landmark, or for more than ``LOST_S`` seconds
  in a row the panel was in view (at least half its face in the image, ``vision.in_view``)
  and no camera detection was taken into the filter (``navigation.since_camera``): the
  detector lost it or the filter's gate refused it;
- ``lost bottom lock``: the DVL without bottom lock (``navigation.dvl_lost``) for
  ``LOCK_S`` seconds in a row (nine of ten pings), where the trace records it (the realistic
  world's bottom lock), and, where the trace records the filter's vehicle-to-panel error
  (the jaws' closes and the true grasp distance, ``controller.grasp_state`` and
  ``panel.grasp_distance``), the grasp point farther than ``CAPTURE_M`` from the valve's centre
  at every close (else the filter's vehicle-to-panel error at the end,
  ``navigation.relative_error``, more than it): a filter that kept the bar within the jaws'
  reach through the loss did not fail on it (every realistic run loses the lock by the
  panel's wall);
- ``collision``: the gripper or the arm came onto a bar with the jaws open
  (``arm.bar_hit``, the realistic world's collisions);
- ``grasp missed``: the jaws closed (``controller.grasp_state`` >= 1) but do not hold the
  task's bar (``panel.success`` 0 at the end);
- ``IK dead end``: the run ended on the reach unit's vehicle branch (``reach.branch`` 1): the
  arm alone could not reach the target;
- ``timeout``: the controller gave up (``grasp_state`` 3, the skill's end plus its timeout)
  or the scenario's duration came first, without a grasp;
- ``other``: none of these (the run failed outright, say).

``python -m analysis.experiments DIR [--out FILE.png]`` prints the success rate with its
Wilson 95 % interval, the final errors' distribution and the failures by class, and draws
them.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from orchestrator.results_reader import load_trace
from models.lib.valve_task import Jaws

from .plotting import pyplot
from .sweeps import (SweepError, analysed, command_problem, read_sweep, success_of,
                     sweep_folder, wilson, world_note)

LOST_S = 5.0  # s: the panel in view this long without an accepted detection: lost
LOCK_S = 2.0  # s: the DVL without bottom lock this long in a row: lost
CAPTURE_M = Jaws().jaw_depth / 2  # m (0.02): the jaws' depth of capture; a filter this near
#                                    the truth at the end had the panel within the grasp's reach
CLASSES = ("lost panel", "lost bottom lock", "collision", "grasp missed", "IK dead end",
           "timeout", "other")


def _longest_run(t: np.ndarray, flag: np.ndarray) -> float:
    """The longest stretch of time (s) over which ``flag`` holds at every sample."""
    best, start = 0.0, None
    for ti, f in zip(t, flag):
        if f and start is None:
            start = ti
        elif not f and start is not None:
            best, start = max(best, ti - start), None
    if start is not None:
        best = max(best, t[-1] - start)
    return float(best)


def lock_lost(t: np.ndarray, lost: np.ndarray) -> bool:
    """Whether the DVL's lost-ping count rose at nine of every ten pings (5 Hz) over some
    ``LOCK_S`` seconds: its bottom lock lost that long."""
    j = 0
    for i in range(len(t)):
        while t[i] - t[j] > LOCK_S + 1e-9:
            j += 1
        if t[i] - t[j] >= LOCK_S - 1e-9 and lost[i] - lost[j] >= 0.9 * 5 * LOCK_S:
            return True
    return False


def _navigation_off(tr: dict) -> bool:
    """Whether the filter had the bar beyond the jaws' reach (``CAPTURE_M``) where it counted:
    where the trace records the jaws' closes and the true grasp distance, at every close
    (the controller believed the grasp point on the bar; the truth was farther than the
    jaws' capture every time); else the filter's vehicle-to-panel error at the end; True
    where the trace records neither."""
    state, truth = tr.get("controller.grasp_state"), tr.get("panel.grasp_distance")
    if state is not None and truth is not None:
        state = np.asarray(state, float)
        closes = np.flatnonzero((state[1:] == 1) & (state[:-1] != 1)) + 1
        if len(closes):
            return float(np.min(np.asarray(truth, float)[closes])) > CAPTURE_M
    keys = [f"navigation.relative_error[{i}]" for i in (1, 2, 3)]
    if not all(k in tr for k in keys):
        return True
    return float(np.linalg.norm([np.asarray(tr[k], float)[-1] for k in keys])) > CAPTURE_M


def upstream_class(tr: dict, t: np.ndarray) -> str | None:
    """The realistic world's classes that come before the grasp's own, where the trace
    records their signals: the bottom lock lost (with the navigation off at the end), a
    collision onto a bar."""
    if "navigation.dvl_lost" in tr and \
            lock_lost(t, np.asarray(tr["navigation.dvl_lost"], float)) and _navigation_off(tr):
        return "lost bottom lock"
    if "arm.bar_hit" in tr and np.any(np.asarray(tr["arm.bar_hit"]) > 0):
        return "collision"
    return None


def classify(tr: dict) -> str:
    """The class of a failed run's trace (module docstring's rules, in their order)."""
    need = ("navigation.landmark", "navigation.since_camera", "vision.in_view",
            "controller.grasp_state", "panel.success", "reach.branch")
    missing = [k for k in need if k not in tr]
    if missing:
        raise KeyError(f"the trace lacks {', '.join(missing)}: record them to classify")
    t = np.asarray(tr["time"], float)
    if not np.any(np.asarray(tr["navigation.landmark"]) > 0):
        return "lost panel"
    since = np.asarray(tr["navigation.since_camera"], float)
    blind = (np.asarray(tr["vision.in_view"], float) >= 0.5) & (since > 0.5)
    if _longest_run(t, blind) > LOST_S:
        return "lost panel"
    early = upstream_class(tr, t)
    if early:
        return early
    state = np.asarray(tr["controller.grasp_state"], float)
    closed = np.any((state == 1) | (state == 2))  # closing, holding (3: failed, never closed)
    if closed and not tr["panel.success"][-1] > 0:
        return "grasp missed"
    if tr["reach.branch"][-1] > 0:
        return "IK dead end"
    if state[-1] == 3 or not np.any(state >= 1):
        return "timeout"
    return "other"


def monte_carlo(folder) -> dict:
    """A sweep's runs: success count and rate with its Wilson interval, the final errors
    (position, m; roll, deg) of every completed run, and each failure's class by run id."""
    folder = Path(folder)
    rows = read_sweep(folder)
    need = ("success", "final_position_error_m", "final_roll_error_deg")
    missing = [c for c in need if rows and c not in rows[0]]
    if not rows or missing:
        raise SweepError(f"{folder}: " + ("its sweep.csv has no runs yet" if not rows else
                         f"not a grasp sweep: its table has no {', '.join(missing)}") +
                         "; allowed: a sweep of a grasp scenario (valve_grasp_monte_carlo, "
                         "valve_grasp_oracle_monte_carlo, ...: their metrics define success "
                         "and the final errors); for any sweep: python -m analysis.sweeps")
    ok = [r for r in rows if success_of(r)]
    k, n = len(ok), len(rows)
    p, lo, hi = wilson(k, n)
    failures = {}
    for r in rows:
        if success_of(r):
            continue
        run = folder / "runs" / r["run_id"]
        try:
            failures[r["run_id"]] = classify(load_trace(run))
        except (OSError, KeyError, ValueError):
            failures[r["run_id"]] = "other"
    pos = np.array([r["final_position_error_m"] for r in rows
                    if r.get("final_position_error_m") is not None], float)
    roll = np.array([r["final_roll_error_deg"] for r in rows
                     if r.get("final_roll_error_deg") is not None], float)
    wall = [r["wall_time_s"] for r in rows if r.get("wall_time_s") is not None]
    return {"name": folder.resolve().name, "world": world_note(folder), "runs": n,
            "successes": k, "rate": p,
            "interval": (lo, hi),
            "position_error_m": pos, "roll_error_deg": roll, "failures": failures,
            "by_class": {c: sum(v == c for v in failures.values()) for c in CLASSES},
            "wall_time_s": float(np.nansum(wall))}


def report(mc: dict) -> str:
    lo, hi = mc["interval"]
    pos, roll = mc["position_error_m"], mc["roll_error_deg"]
    lines = [f"success: {mc['successes']} of {mc['runs']} ({100 * mc['rate']:.1f} %), Wilson "
             f"95 % interval {100 * lo:.1f} to {100 * hi:.1f} %"]
    if pos.size:
        q = np.percentile(1e3 * pos, [50, 90, 100])
        lines.append(f"final position error: median {q[0]:.1f} mm, 90 % {q[1]:.1f} mm, "
                     f"worst {q[2]:.1f} mm")
    if roll.size:
        q = np.percentile(roll, [50, 90, 100])
        lines.append(f"final roll error: median {q[0]:.2f} deg, 90 % {q[1]:.2f} deg, "
                     f"worst {q[2]:.2f} deg")
    lines.append("failures: " + ", ".join(f"{c} {k}" for c, k in mc["by_class"].items()))
    lines.append(f"run time, summed over the runs: {mc['wall_time_s']:.0f} s")
    return "\n".join(lines)


def plot_monte_carlo(mc: dict, title: str | None = None):
    """The final errors' histograms (success threshold marked) and the failures by class."""
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].hist(1e3 * mc["position_error_m"], bins=30, color="C0")
    ax[0].set_xlabel("final grasp-point error [mm]")
    ax[0].set_ylabel("runs")
    ax[1].hist(mc["roll_error_deg"], bins=30, color="C1")
    ax[1].set_xlabel("final roll error [deg]")
    names = list(mc["by_class"])
    ax[2].barh(names, [mc["by_class"][c] for c in names], color="C3")
    ax[2].set_xlabel("failed runs")
    ax[2].set_xlim(0, max(1, *[mc["by_class"][c] for c in names]))  # counts: from 0
    ax[2].xaxis.get_major_locator().set_params(integer=True)
    if not any(mc["by_class"].values()):
        ax[2].text(0.5, 0.5, "no failures", transform=ax[2].transAxes, ha="center",
                   va="center", fontsize=10, color="0.3")
    ax[2].invert_yaxis()
    lo, hi = mc["interval"]
    title = title or f"{mc['name']}, new start poses" + (
        f" ({mc['world']})" if mc.get("world") else "")
    fig.suptitle(f"{title}: {mc['successes']} of {mc['runs']} succeed "
                 f"(Wilson 95 %: {100 * lo:.1f} to {100 * hi:.1f} %)", fontsize=10)
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def _rate_bar(ax, labels, rows_list, title):
    k = [sum(success_of(r) for r in rows) for rows in rows_list]
    n = [len(rows) for rows in rows_list]
    est = [wilson(a, b) if b else (float("nan"),) * 3 for a, b in zip(k, n)]
    y = np.array([e[0] for e in est])
    err = np.array([[e[0] - e[1] for e in est], [e[2] - e[0] for e in est]])
    ax.bar(range(len(labels)), y, yerr=err, capsize=4, color="C0", alpha=0.8)
    ax.set_xticks(range(len(labels)), [f"{lab}\n{a}/{b}" for lab, a, b in zip(labels, k, n)],
                  fontsize=8)
    ax.set_ylim(0.0, 1.05)
    ax.set_ylabel("success rate (Wilson 95 %)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)


def plot_ablations(ablation_dir, oracle_dir, vision_dir):
    """Three panels side by side: oracle against vision (the oracle sweep against the same
    starts of the Monte Carlo), phase stopping off and on, and the camera presets (the
    ablation sweep's grid)."""
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    oracle = read_sweep(oracle_dir)
    n = len(oracle)
    vision = [r for r in read_sweep(vision_dir) if r["point"] < n]  # its first n draws
    _rate_bar(ax[0], ["oracle", "vision (images)"], [oracle, vision],
              f"navigation: the truth or the perception chain (the same {n} starts)")
    rows = read_sweep(ablation_dir)
    stops = sorted({r["controller.phase_stop"] for r in rows})
    _rate_bar(ax[1], [f"phase stop {s:g}" for s in stops],
              [[r for r in rows if r["controller.phase_stop"] == s] for s in stops],
              "phase stopping (every preset)")
    presets = [p for p in ("clean", "mild", "moderate", "severe")
               if any(r["vision.preset"] == p for r in rows)]
    _rate_bar(ax[2], presets, [[r for r in rows if r["vision.preset"] == p] for p in presets],
              "the water: camera presets (phase stop on and off)")
    fig.tight_layout()
    return fig


def plot_phase_stop(folder, by: str = "events.push_y.value"):
    """Success with the phase stopping off and on, at each push of the phase-stop sweep."""
    plt = pyplot()
    rows = read_sweep(folder)
    pushes = sorted({r[by] for r in rows})
    stops = sorted({r["controller.phase_stop"] for r in rows})
    fig, ax = plt.subplots(1, len(pushes), figsize=(4.2 * len(pushes), 3.8), squeeze=False)
    for a, v in zip(ax[0], pushes):
        _rate_bar(a, [f"phase stop {s:g}" for s in stops],
                  [[r for r in rows if r[by] == v and r["controller.phase_stop"] == s]
                   for s in stops], f"push_y {v:g} N for 1 s")
    note = world_note(folder)
    if note:
        fig.suptitle(f"{Path(folder).name}: {note}", fontsize=9)
    fig.tight_layout()
    return fig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.experiments",
                                 description="a Monte Carlo sweep's success rate, final "
                                 "errors and failure classes")
    ap.add_argument("folder", help="the sweep's output folder (its sweep.csv and runs/)")
    ap.add_argument("--out", help="write the figure to this PNG")
    ap.add_argument("--force", action="store_true", help="replace a figure that exists")
    a = ap.parse_args(argv)
    bad = command_problem("analysis.experiments", [a.folder], [("--out", a.out)], a.force)
    if bad:
        return bad
    mc = analysed("analysis.experiments", monte_carlo, sweep_folder(a.folder))
    if mc is None:
        return 2
    print(f"{mc['name']}:")
    print(report(mc))
    for rid, c in sorted(mc["failures"].items()):
        print(f"  {rid}: {c}")
    if a.out:
        fig = plot_monte_carlo(mc)
        fig.savefig(a.out, dpi=110)
        print(f"figure: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
