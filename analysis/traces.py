"""Plot the recorded signals of results folders against time (read by
:mod:`orchestrator.results_reader`).
"""
from __future__ import annotations

import fnmatch
import math
from pathlib import Path

import numpy as np

from orchestrator.results_reader import load_metrics, load_trace, load_units, signal_field

from .plotting import pyplot


def _labels(folders) -> list[str]:
    """Short names that tell the folders apart: the folder's name, or as many trailing parts
    of its path as it takes."""
    parts = [Path(f).absolute().parts for f in folders]
    for n in range(1, max(len(p) for p in parts) + 1):
        names = ["/".join(p[-n:]) for p in parts]
        if len(set(names)) == len(names):
            return names
    return [str(f) for f in folders]
# one line style per folder (the colour is the signal's)


_STYLES = ("-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)), (0, (1, 3)),
           (0, (8, 3, 2, 3)))


def _match(col: str, patterns) -> bool:
    return any(fnmatch.fnmatchcase(col, p.replace("[", "[[]")) for p in patterns)


def plot_signals(folders, patterns=("*",), title: str | None = None, with_notes: bool = False):
    """Recorded signals matching ``patterns`` (globs over ``unit.variable``) of one or more
    results folders: one panel per unit and physical unit (m, rad, N, m/s on axes of their
    own), legends beside the panels, one line style per folder. A signal some folder lacks is
    named in a note (on the figure, and returned with ``with_notes=True``) rather than dropped.

    Returns the figure, or (figure, notes) with ``with_notes``."""
    plt = pyplot()
    if isinstance(folders, (str, Path)):
        folders = [folders]
    traces = [(Path(f), load_trace(f)) for f in folders]
    names = _labels([f for f, _ in traces])
    notes = []
    units: dict[str, str] = {}
    for f, _ in traces:
        for k, v in load_units(f, notes).items():
            units.setdefault(k, v)
    cols: list[str] = []
    for _, tr in traces:
        cols += [c for c in tr if c != "time" and _match(c, patterns) and c not in cols]
    texts = [c for c in cols if any(c in tr and tr[c].dtype == object for _, tr in traces)]
    if texts:  # a String's values are words: there is no axis to draw them on
        notes.append("Strings not plotted: " + ", ".join(texts[:6])
                     + (f" (and {len(texts) - 6} more)" if len(texts) > 6 else ""))
        cols = [c for c in cols if c not in texts]
    discrete = {c for f, _ in traces for c, k in signal_field(f, "type").items()
                if k in ("Boolean", "Integer", "Enumeration")}
    if not cols:
        recorded = sorted({c for _, tr in traces for c in tr if c != "time"})
        raise ValueError(f"no recorded signal matches {list(patterns)}"
                         + (" (but Strings, which have no axis)" if texts else "") +
                         "; recorded: "
                         + ", ".join(recorded[:30]) + (" ..." if len(recorded) > 30 else ""))
    for name, (f, tr) in zip(names, traces):
        missing = [c for c in cols if c not in tr]
        if missing:
            notes.append(f"{name} has no {', '.join(missing[:8])}"
                         + (f" (and {len(missing) - 8} more)" if len(missing) > 8 else ""))
        if len(tr["time"]) == 0:
            notes.append(f"{name} has no rows (its run ended before the first sample)")
    if len(traces) > 10:
        notes.append(f"{len(traces)} folders: colours repeat after 10")
    panels: dict[tuple, list] = {}
    for c in cols:
        panels.setdefault((c.split(".")[0], units.get(c, "")), []).append(c)
    n = len(panels)
    ncols = 1 if n <= 6 else 2
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, sharex=True, squeeze=False,
                             figsize=(7.5 * ncols + 2.5 * ncols, 2.0 * nrows + 1.2))
    # few folders: a colour per signal, a line style per folder; many: the other way round
    by_folder = len(traces) > 4
    styles = _STYLES
    for ax, ((unit, phys), pcols) in zip(axes.T.ravel(), panels.items()):
        for j, c in enumerate(pcols):
            color = f"C{j % 10}"
            signal_style = styles[j % len(styles)]
            first = next(i for i, (_, tr) in enumerate(traces) if c in tr)
            for i, (folder, tr) in enumerate(traces):
                if c not in tr:
                    continue
                label = c.split(".", 1)[1] if i == first else None
                y = np.where(np.isfinite(tr[c]), tr[c], np.nan)  # inf cannot be drawn
                y[np.abs(y) > 1e300] = np.nan
                if np.isnan(y).sum() > np.isnan(tr[c]).sum():
                    notes.append(f"{names[i]}: {c} has values beyond 1e300 or infinite, "
                                 "not drawn")
                ax.plot(tr["time"], y, lw=1.2, label=label,
                        drawstyle="steps-post" if c in discrete else "default",
                        ls=signal_style if by_folder else styles[i % len(styles)],
                        color=f"C{i % 10}" if by_folder else color)
        ax.set_ylabel(f"{unit}\n[{phys}]" if phys else unit)
        ax.grid(True, alpha=0.3)
        legend = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "fontsize": 7,
                  "frameon": False, "ncol": 1 if len(pcols) <= 8 else 2}
        if by_folder:  # the signals by their line style, in no folder's colour
            from matplotlib.lines import Line2D
            ax.legend(handles=[Line2D([], [], color="0.2", ls=styles[j % len(styles)],
                                      label=c.split(".", 1)[1]) for j, c in enumerate(pcols)],
                      **legend)
        else:
            ax.legend(**legend)
    for ax in axes.T.ravel()[n:]:
        ax.set_visible(False)
    for col in axes.T:  # the lowest panel of each column carries the time axis
        last = [ax for ax in col if ax.get_visible()][-1]
        last.xaxis.set_tick_params(labelbottom=True)
        last.set_xlabel("time [s]")
    if len(traces) > 1:  # which line style is which folder: a legend of its own
        from matplotlib.lines import Line2D
        handles = [Line2D([], [], color=f"C{i % 10}" if by_folder else "0.2",
                          ls="-" if by_folder else styles[i % len(styles)], label=name)
                   for i, name in enumerate(names)]
        fig.legend(handles=handles, loc="lower left", ncol=min(4, len(handles)), fontsize=8,
                   frameon=False, bbox_to_anchor=(0.0, 0.0))
    if notes:
        fig.text(0.99, 0.005, "note: " + "; ".join(notes), fontsize=7, ha="right",
                 va="bottom", color="0.3")
    if title or len(traces) == 1:
        status = load_metrics(traces[0][0]).get("status", "") if len(traces) == 1 else ""
        fig.suptitle(title or f"{traces[0][0].name} ({status})")
    # room for the title above the panels (it once overlapped the first ones)
    fig.tight_layout(rect=(0, 0.03, 1, 0.95 if (title or len(traces) == 1) else 1))
    return (fig, notes) if with_notes else fig
