"""Read results folders and plot recorded signals against time."""
from __future__ import annotations

import csv
import fnmatch
import json
from pathlib import Path

import numpy as np


def load_trace(folder: str | Path) -> dict[str, np.ndarray]:
    """A results folder's ``trace.csv`` as {column name: values}, ``time`` included."""
    path = Path(folder) / "trace.csv"
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty file, no header")
    header, body = rows[0], rows[1:]
    data = np.array(body, dtype=float).reshape(len(body), len(header))
    return {h: data[:, i] for i, h in enumerate(header)}


def load_metrics(folder: str | Path) -> dict:
    return json.loads((Path(folder) / "metrics.json").read_text())


def plot_signals(folders, patterns=("*",), title: str | None = None):
    """One axis per unit, every recorded signal matching ``patterns`` (globs over
    ``unit.variable``), one line style per results folder."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    if isinstance(folders, (str, Path)):
        folders = [folders]
    traces = [(Path(f), load_trace(f)) for f in folders]
    cols = [c for c in traces[0][1] if c != "time" and any(fnmatch.fnmatchcase(c, p.replace(
        "[", "[[]")) for p in patterns)]
    if not cols:
        raise ValueError(f"no recorded signal matches {list(patterns)}; recorded: "
                         + ", ".join(c for c in traces[0][1] if c != "time"))
    units = sorted({c.split(".")[0] for c in cols}, key=[c.split(".")[0] for c in cols].index)
    fig, axes = plt.subplots(len(units), 1, sharex=True, squeeze=False,
                             figsize=(8, 2.4 * len(units) + 0.6))
    for ax, unit in zip(axes[:, 0], units):
        for (folder, tr), style in zip(traces, ("-", "--", ":", "-.")):
            for c in (c for c in cols if c.split(".")[0] == unit and c in tr):
                label = c if len(traces) == 1 else f"{c} ({folder.name})"
                ax.plot(tr["time"], tr[c], style, label=label)
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    if title or len(traces) == 1:
        status = load_metrics(traces[0][0]).get("status", "") if len(traces) == 1 else ""
        fig.suptitle(title or f"{traces[0][0].name} ({status})")
    fig.tight_layout()
    return fig
