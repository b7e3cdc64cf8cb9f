"""Sweep tables (``OUT/sweep.csv`` of ``valvesim sweep``): grouped by a varied parameter, the
success rate with its Wilson 95 % interval, a metric's mean with a bootstrap 95 % interval,
and a figure of either against the parameter.

    from analysis.sweeps import read_sweep, summary, plot
    rows = read_sweep("results/sweeps/push_magnitude")
    table = summary(rows, "events.push.value", "max_deviation_m")
    plot(rows, "events.push.value", "max_deviation_m").savefig("push.png")
"""
from __future__ import annotations

import argparse
import csv
import math
import re
import sys
from pathlib import Path

import numpy as np

from orchestrator.errors import overwrite_problem
from orchestrator.results import finished
from orchestrator.results_reader import TraceError, load_metrics

from .plotting import pyplot

_INTEGER = re.compile(r"[-+]?\d+")


def read_sweep(path) -> list[dict]:
    """The rows of a sweep's table (its folder or the csv itself); integers as int (a seed
    up to 2^63 keeps every digit), other numbers as floats, empty cells as None."""
    p = Path(path)
    if p.is_dir():
        p = p / "sweep.csv"
    with open(p, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k, v in r.items():
            if k in ("run_id", "status"):
                continue
            try:
                r[k] = None if v == "" else int(v) if _INTEGER.fullmatch(v) else float(v)
            except ValueError:
                pass
    return rows


def group(rows: list[dict], by: str) -> dict:
    """Rows by their value of ``by``, in the values' order."""
    out: dict = {}
    for r in rows:
        out.setdefault(r[by], []).append(r)
    return dict(sorted(out.items(), key=lambda kv: (kv[0] is None, kv[0])))


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float, float]:
    """The success rate k/n and its Wilson score interval (95 % by default)."""
    if n == 0:
        return math.nan, math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    # the bounds hold p between them exactly (at k = 0 or n, c - h or c + h is p to rounding)
    return p, min(p, max(0.0, c - h)), max(p, min(1.0, c + h))


def bootstrap_mean(values, n_boot: int = 2000, seed: int = 0,
                   level: float = 0.95) -> tuple[float, float, float]:
    """The mean and its percentile bootstrap interval (seeded: the same numbers every time);
    one value has a mean and no interval (NaN bounds: resampling one value says nothing)."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    if len(x) == 1:
        return float(x[0]), math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), (n_boot, len(x)))].mean(axis=1)
    a = (1 - level) / 2
    return float(x.mean()), float(np.quantile(means, a)), float(np.quantile(means, 1 - a))


# What makes a run a success, by the metrics its scenario defines: the first of these whose
# every column the table has (the grasp's success; the valve turn's turned and complete)
SUCCESS_METRICS = (("success",), ("turned", "complete"))


class SweepError(ValueError):
    """A sweep table that cannot answer what was asked; the message says what it lacks."""


def success_metrics(rows: list[dict], success=None) -> tuple:
    """The columns whose values must all be true for a run to succeed: ``success`` (a name, a
    comma-separated list, or a tuple), else the first of :data:`SUCCESS_METRICS` the table
    has; a table without them is refused (never a success rate from nothing)."""
    cols = set(rows[0]) if rows else set()
    if success:
        names = tuple(n.strip() for n in success.split(",")) if isinstance(success, str) \
            else tuple(success)
        missing = [n for n in names if n not in cols]
        if missing:
            raise SweepError(f"no column {missing[0]!r} for the success; allowed: "
                             + ", ".join(sorted(cols)))
        return names
    for names in SUCCESS_METRICS:
        if all(n in cols for n in names):
            return names
    raise SweepError("the table has no success metric (" + " or ".join(
        " and ".join(n) for n in SUCCESS_METRICS) + "); allowed: a sweep of a scenario "
        "whose metrics define one (the grasp's success, the turn's turned and complete), or "
        "the columns to count as success named (--success NAME[,NAME])")


def success_of(row: dict, metric="success") -> bool:
    """A run's success: it ended well and each of ``metric`` (a column or a tuple of them) is
    true; a column the row lacks is an error (SweepError), not a success."""
    if not finished(row.get("status")):
        return False
    for name in (metric,) if isinstance(metric, str) else metric:
        if name not in row:
            raise SweepError(f"no column {name!r} for the success; allowed: "
                             + ", ".join(row))
        if not row[name]:
            return False
    return True


def summary(rows: list[dict], by: str, metric: str | None = None,
            success=None) -> list[dict]:
    """Per value of ``by``: runs, successes (the columns of :func:`success_metrics`), the
    success rate and its Wilson interval, and the metric's mean with its bootstrap interval
    (over the runs that ended well). With a metric, a table without success columns (and
    ``success`` not named) gives its mean alone (the rates None)."""
    if metric is None or success:
        success = success_metrics(rows, success)
    else:
        try:
            success = success_metrics(rows)
        except SweepError:
            success = None
    out = []
    for value, rs in group(rows, by).items():
        row = {by: value, "runs": len(rs)}
        if success is not None:
            k = sum(success_of(r, success) for r in rs)
            p, lo, hi = wilson(k, len(rs))
            row.update({"successes": k, "rate": p, "rate_low": lo, "rate_high": hi})
        if metric is not None:
            m, mlo, mhi = bootstrap_mean([r.get(metric) for r in rs if finished(r["status"])])
            row.update({metric: m, f"{metric}_low": mlo, f"{metric}_high": mhi})
        out.append(row)
    return out


def sweep_folder(path) -> Path:
    """A sweep's folder from its folder or its sweep.csv."""
    p = Path(path)
    return p.parent if p.name == "sweep.csv" and p.is_file() else p


def command_problem(prog: str, folders, files=(), force: bool = False,
                    allowed: str = "the output folder of valvesim sweep") -> int | None:
    """The analysis commands' checks of their arguments, before any work: each file to write
    (``(option, path)`` pairs) new (or ``--force``) in a folder that exists, each folder a
    sweep's (or its sweep.csv). Says the first problem on stderr and returns 2, or None."""
    for option, f in files:
        if not f:
            continue
        problem = overwrite_problem(f, force, option)
        if problem is None and not Path(f).resolve().parent.is_dir():
            problem = (f"{option} {f}: its folder does not exist; allowed: a file in an "
                       "existing folder")
        if problem:
            print(f"{prog}: {problem}", file=sys.stderr)
            return 2
    for folder in folders:
        if not (sweep_folder(folder) / "sweep.csv").is_file():
            print(f"{prog}: {folder}: no sweep.csv there; allowed: {allowed}", file=sys.stderr)
            return 2
    return None


def analysed(prog: str, fn, folder):
    """``fn(folder)``, or None after saying its SweepError on stderr (the analysis commands'
    one way to fail on a sweep that does not fit)."""
    try:
        return fn(folder)
    except SweepError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return None


def world_note(folder) -> str:
    """What world a sweep's runs were made in, from their results' labels (metrics.json):
    "navigation ekf-slam, vision geometric (...)", or "" when the runs do not say."""
    labels = {}
    for m in sorted((Path(folder) / "runs").glob("*/metrics.json"))[:3]:
        try:
            d = load_metrics(m.parent)
        except TraceError:
            continue
        for k in ("navigation", "vision"):
            if isinstance(d.get(k), str):
                labels.setdefault(k, d[k])
    parts = [f"{k} {v}" for k, v in labels.items()]
    if labels.get("vision") == "geometric":
        parts[-1] += " (no images: the image mode's noise model)"
    return ", ".join(parts)


def plot(rows: list[dict], by: str, metric: str | None = None, success=None, ax=None,
         note: str = ""):
    """A metric's mean (or, with ``metric`` None, the success rate) against ``by``, with its
    95 % intervals as error bars (none where a point has one run: nothing to resample);
    ``note`` (say :func:`world_note`) goes into the title. Returns the figure."""
    plt = pyplot()
    s = summary(rows, by, metric, success)
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
    else:
        fig = ax.figure
    x = np.array([r[by] for r in s], dtype=float)
    key = metric if metric is not None else "rate"
    lo_k, hi_k = (f"{metric}_low", f"{metric}_high") if metric else ("rate_low", "rate_high")
    y = np.array([r[key] for r in s])
    err = np.vstack([y - np.array([r[lo_k] for r in s]), np.array([r[hi_k] for r in s]) - y])
    ax.errorbar(x, y, yerr=err, marker="o", capsize=3)
    ax.set_xlabel(by)
    ax.set_ylabel(metric if metric else
                  f"success rate ({' and '.join(success_metrics(rows, success))})")
    per = sorted({r["runs"] for r in s})
    runs = f"{per[0]} run{'s' * (per[0] != 1)} a point" if len(per) == 1 else \
        f"{per[0]} to {per[-1]} runs a point"
    if metric and per[-1] < 2:
        what = "one value a point: no interval"
    else:
        what = "95 % intervals (" + ("bootstrap)" if metric else "Wilson)")
    ax.set_title(f"{len(rows)} runs, {runs}; {what}" + (f"\n{note}" if note else ""),
                 fontsize=9)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def main(argv=None) -> int:
    """``python -m analysis.sweeps SWEEP_DIR --by KEY [--metric NAME] --out FILE.png``."""
    ap = argparse.ArgumentParser(prog="python -m analysis.sweeps", description="a sweep's "
                                 "metric (or success rate) against a varied parameter")
    ap.add_argument("sweep", help="the sweep's folder (its sweep.csv)")
    ap.add_argument("--by", required=True, help="the varied parameter (a sweep.csv column)")
    ap.add_argument("--metric", help="a metric column (default: the success rate)")
    ap.add_argument("--success", help="the columns that must be true for a success, "
                    "comma-separated (default: success, or turned and complete)")
    ap.add_argument("--out", required=True, help="the figure (.png, .pdf, .svg)")
    ap.add_argument("--force", action="store_true", help="replace a figure that exists")
    a = ap.parse_args(argv)
    err = sys.stderr
    if overwrite_problem(a.out, a.force):
        print(f"analysis.sweeps: {overwrite_problem(a.out, a.force)}", file=err)
        return 2
    try:
        rows = read_sweep(a.sweep)
    except OSError as e:
        print(f"analysis.sweeps: {a.sweep}: cannot read its sweep.csv: {e.strerror or e}",
              file=err)
        return 2
    if not rows:
        print(f"analysis.sweeps: {a.sweep}: sweep.csv has no runs yet", file=err)
        return 2
    for col in [a.by] + ([a.metric] if a.metric else []):
        if col not in rows[0]:
            print(f"analysis.sweeps: {a.sweep}: no column {col!r}; allowed: "
                  + ", ".join(rows[0]), file=err)
            return 2
    try:
        table = summary(rows, a.by, a.metric, a.success)
    except SweepError as e:
        print(f"analysis.sweeps: {a.sweep}: {e}", file=err)
        return 2
    folder = Path(a.sweep) if Path(a.sweep).is_dir() else Path(a.sweep).parent
    plot(rows, a.by, a.metric, a.success, note=world_note(folder)).savefig(a.out, dpi=110)
    for r in table:
        print(", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in r.items()))
    print(f"{a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
