"""The filter's consistency where it can be observed (issue 29): the vehicle-to-panel error
(``navigation.relative_error``, the estimate against the truth) over its standard deviations
(``navigation.relative_sigma``, from the filter's covariance), over a sweep's runs grouped by
their world.

At each sampled time when every run has its landmark, the normalised error of run j on axis i
is e_ij / sigma_ij. The figures, per world:

- the mean normalised error per axis: the mean over runs and times of (e / sigma)^2, which a
  consistent filter holds at 1;
- the run-averaged NEES (the three axes' squares summed, averaged over the N runs) inside its
  95 % band [chi2_0.025(3N) / N, chi2_0.975(3N) / N] (DESIGN 4.4): the fraction of the times
  inside, and above (overconfident).

The axes are taken apart (the diagonal of the covariance, as the filter outputs it), so the
NEES here is the diagonal's: the cross-covariances between the axes are left out.

``python -m analysis.consistency DIR [DIR ...]`` prints them, one line per world.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from orchestrator.results_reader import TraceError, load_trace

from .sweeps import SweepError, analysed, command_problem, read_sweep, sweep_folder


def consistency(traces: list) -> dict:
    """The figures of the module docstring from ``traces`` (dicts of columns, one per run,
    sampled at the same times)."""
    if not traces:
        raise SweepError("no runs to take the consistency of")
    n = min(len(np.asarray(tr["time"])) for tr in traces)
    lm = np.all([np.asarray(tr["navigation.landmark"][:n]) > 0 for tr in traces], axis=0)
    z = []
    for tr in traces:
        e = np.column_stack([np.asarray(tr[f"navigation.relative_error[{i}]"][:n], float)
                             for i in (1, 2, 3)])
        s = np.column_stack([np.asarray(tr[f"navigation.relative_sigma[{i}]"][:n], float)
                             for i in (1, 2, 3)])
        with np.errstate(divide="ignore", invalid="ignore"):
            z.append((e / s)[lm])
    z = np.array(z)  # (runs, times, 3)
    ok = np.all(np.isfinite(z), axis=(0, 2))
    z = z[:, ok]
    runs = len(traces)
    nees = (z ** 2).sum(axis=2).mean(axis=0)  # run-averaged, per time
    lo, hi = chi2.ppf(0.025, 3 * runs) / runs, chi2.ppf(0.975, 3 * runs) / runs
    return {"runs": runs, "times": int(z.shape[1]), "per_axis": (z ** 2).mean(axis=(0, 1)),
            "inside": float(np.mean((nees >= lo) & (nees <= hi))),
            "above": float(np.mean(nees > hi)), "band": (lo, hi), "mean_nees": float(nees.mean())}


def by_world(folder) -> dict:
    """:func:`consistency` of a sweep's runs, grouped by their world (its ``world`` column;
    "ideal" where the grid varies none)."""
    folder = Path(folder)
    rows = read_sweep(folder)
    groups: dict = {}
    for r in rows:
        groups.setdefault(r.get("world", "ideal"), []).append(r)
    out = {}
    for world, rs in groups.items():
        traces = []
        for r in rs:
            try:
                tr = load_trace(folder / "runs" / r["run_id"])
            except (OSError, TraceError):
                continue
            if "navigation.relative_sigma[1]" in tr:
                traces.append(tr)
        if traces:
            out[world] = consistency(traces)
    return out


def report(world: str, c: dict) -> str:
    ax = ", ".join(f"{v:.2f}" for v in c["per_axis"])
    return (f"{world}: {c['runs']} runs, {c['times']} times; mean normalised error per axis "
            f"(x, y, z) {ax}; run-averaged NEES {c['mean_nees']:.2f} (3 for a consistent "
            f"filter), inside its 95 % band [{c['band'][0]:.2f}, {c['band'][1]:.2f}] "
            f"{100 * c['inside']:.0f} % of the time, above it {100 * c['above']:.0f} %")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.consistency",
                                 description="the vehicle-to-panel error over its covariance, "
                                 "per world, from sweeps' folders")
    ap.add_argument("folders", nargs="+", help="sweep output folders (sweep.csv and runs/)")
    a = ap.parse_args(argv)
    bad = command_problem("analysis.consistency", a.folders)
    if bad:
        return bad
    for f in a.folders:
        f = sweep_folder(f)
        found = analysed("analysis.consistency", by_world, f)
        if found is None:
            return 2
        if not found:
            print(f"analysis.consistency: {f}: no run records navigation.relative_error and "
                  "relative_sigma with the landmark; allowed: a sweep of a scenario that "
                  "records them (ekf_consistency, valve_grasp_perturbed_realistic)",
                  file=sys.stderr)
            return 2
        for world, c in found.items():
            print(f"{f.name}, {report(world, c)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
