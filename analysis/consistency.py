"""The filter's consistency where it can be observed (issue 29): the vehicle-to-panel error
(``navigation.relative_error``, the estimate against the truth) over its standard deviations
(``navigation.relative_sigma``, from the filter's covariance), over a sweep's runs grouped by
their world or their method (whichever the grid varies: a filter's ablation is a line per
method).

At each sampled time when every run has its landmark, the normalised error of run j on axis i
is e_ij / sigma_ij. The figures, per line:

- the mean normalised error per axis: the mean over runs and times of (e / sigma)^2, which a
  consistent filter holds at 1;
- the run-averaged NEES (the three axes' squares summed, averaged over the N runs) inside its
  95 % band [chi2_0.025(3N) / N, chi2_0.975(3N) / N] (DESIGN 4.4): the fraction of the times
  inside, and above (overconfident).

The axes are taken apart (the diagonal of the covariance, as the filter outputs it), so the
NEES here is the diagonal's: the cross-covariances between the axes are left out.

``python -m analysis.consistency DIR [DIR ...] [--out PNG]`` prints them, one line per world or
method, and draws them (:func:`plot_consistency`): the run-averaged NEES over time inside its
band, and the mean normalised error per axis against the issue's 0.8 to 1.2.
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
    times = np.asarray(traces[0]["time"][:n], float)[lm][ok]
    runs = len(traces)
    nees = (z ** 2).sum(axis=2).mean(axis=0)  # run-averaged, per time
    lo, hi = chi2.ppf(0.025, 3 * runs) / runs, chi2.ppf(0.975, 3 * runs) / runs
    return {"runs": runs, "times": int(z.shape[1]), "per_axis": (z ** 2).mean(axis=(0, 1)),
            "inside": float(np.mean((nees >= lo) & (nees <= hi))),
            "above": float(np.mean(nees > hi)), "band": (lo, hi), "mean_nees": float(nees.mean()),
            "times_s": times, "nees": nees}


PER_AXIS_TARGET = (0.8, 1.2)  # issue 30: the mean normalised error per axis


def plot_consistency(found: dict, title: str = ""):
    """A figure of :func:`by_line`'s results: per line (a world, a method), the run-averaged
    NEES over time with its 95 % band (left), and the mean normalised error per axis with the
    target band (right)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 3.6), gridspec_kw={"width_ratios": [3, 1]})
    width = 0.8 / max(len(found), 1)
    for j, (name, c) in enumerate(found.items()):
        line, = a.plot(c["times_s"], c["nees"], lw=1.0,
                       label=f"{name}: {100 * c['inside']:.0f} % inside")
        a.axhspan(*c["band"], color=line.get_color(), alpha=0.12, zorder=0)
        b.bar(np.arange(3) + (j - (len(found) - 1) / 2) * width, c["per_axis"], width,
              color=line.get_color(), label=name)
    a.axhline(3.0, color="k", lw=0.6, ls=":")
    a.set_yscale("log")
    a.set_xlabel("time [s]")
    a.set_ylabel(f"run-averaged NEES ({next(iter(found.values()))['runs']} runs)")
    a.legend(loc="upper right", fontsize=8)
    b.axhspan(*PER_AXIS_TARGET, color="0.85", zorder=0)
    b.axhline(1.0, color="k", lw=0.6, ls=":")
    b.set_xticks(range(3), ["x (range)", "y (across)", "z (down)"])
    b.set_ylabel("mean (error / sigma)^2")
    b.legend(fontsize=8)
    fig.suptitle(title or "the vehicle-to-panel error against the filter's covariance",
                 fontsize=10)
    fig.tight_layout()
    return fig


def by_line(folder) -> dict:
    """:func:`consistency` of a sweep's runs, grouped by what its grid varies of the world and
    the method (``world``, ``method`` or "world / method"; its one world where it varies
    neither, "ideal" where it has no world column): the lines of a consistency budget or a
    filter's ablation."""
    folder = Path(folder)
    rows = read_sweep(folder)
    varied = [k for k in ("world", "method") if len({str(r.get(k)) for r in rows}) > 1]
    groups: dict = {}
    for r in rows:
        key = " / ".join(str(r[k]) for k in varied) if varied else r.get("world", "ideal")
        groups.setdefault(key, []).append(r)
    out = {}
    for key, rs in groups.items():
        traces = []
        for r in rs:
            try:
                tr = load_trace(folder / "runs" / r["run_id"])
            except (OSError, TraceError):
                continue
            if "navigation.relative_sigma[1]" in tr:
                traces.append(tr)
        if traces:
            out[key] = consistency(traces)
    return out


def report(name: str, c: dict) -> str:
    ax = ", ".join(f"{v:.2f}" for v in c["per_axis"])
    return (f"{name}: {c['runs']} runs, {c['times']} times; mean normalised error per axis "
            f"(x, y, z) {ax}; run-averaged NEES {c['mean_nees']:.2f} (3 for a consistent "
            f"filter), inside its 95 % band [{c['band'][0]:.2f}, {c['band'][1]:.2f}] "
            f"{100 * c['inside']:.0f} % of the time, above it {100 * c['above']:.0f} %")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.consistency",
                                 description="the vehicle-to-panel error over its covariance, "
                                 "per world or method, from sweeps' folders")
    ap.add_argument("folders", nargs="+", help="sweep output folders (sweep.csv and runs/)")
    ap.add_argument("--out", help="a PNG of the last folder's lines (plot_consistency)")
    a = ap.parse_args(argv)
    bad = command_problem("analysis.consistency", a.folders)
    if bad:
        return bad
    for f in a.folders:
        f = sweep_folder(f)
        found = analysed("analysis.consistency", by_line, f)
        if found is None:
            return 2
        if not found:
            print(f"analysis.consistency: {f}: no run records navigation.relative_error and "
                  "relative_sigma with the landmark; allowed: a sweep of a scenario that "
                  "records them (ekf_consistency, valve_grasp_perturbed_realistic)",
                  file=sys.stderr)
            return 2
        for name, c in found.items():
            print(f"{f.name}, {report(name, c)}")
        if a.out:
            plot_consistency(found, f"{f.name}: the vehicle-to-panel error against the "
                             "filter's covariance").savefig(a.out, dpi=110, format="png")
            print(f"figure: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
