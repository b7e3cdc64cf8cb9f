"""``valvesim plot``: recorded signals of results folders in one figure (registered with the
command line as a plugin: the orchestrator does not import analysis).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from orchestrator.cli.common import fail
from orchestrator.errors import overwrite_problem, truncated
from orchestrator.results_reader import TRACES, TraceError

from .traces import plot_signals


def cmd_plot(args) -> int:
    for f in args.results:
        if not any((Path(f) / t).is_file() for t in TRACES):
            return fail(f"{truncated(str(f), 300)}: no trace.csv or trace.parquet here; "
                        "allowed: results folders written by 'valvesim run'")
    if args.out:
        out = Path(args.out)
    elif len(args.results) == 1:
        out = Path(args.results[0]) / "trace.png"
    else:
        return fail("plot: several results folders and no --out; allowed: --out FILE.png "
                     "(the figure of several runs belongs to none of them)")
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        return fail(f"--out {out}: not a .png, .pdf or .svg file name")
    option = "--out" if args.out else "the figure (plot's default)"
    if overwrite_problem(out, args.force, option):
        return fail(overwrite_problem(out, args.force, option))
    try:
        fig, notes = plot_signals(args.results, args.signals or ["*"], with_notes=True)
    except (TraceError, ValueError) as e:
        return fail(str(e))
    tmp = out.with_name(f".{out.stem}.{os.getpid()}{out.suffix}")
    try:  # whole or not at all: an interrupted save leaves the figure that was there
        fig.savefig(tmp, dpi=100)
        os.replace(tmp, out)
    except OSError as e:
        return fail(f"--out {truncated(str(out), 300)}: cannot write the figure: {e.strerror}")
    finally:
        try:
            tmp.unlink()
        except OSError:
            pass
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    print(out)
    return 0


def add_commands(sub) -> None:
    """The subcommands of this group, each with its arguments."""
    p = sub.add_parser("plot", help="plot recorded signals of results folders to a PNG")
    p.add_argument("results", nargs="+", help="results folders (overlaid)")
    p.add_argument("--signals", nargs="+", metavar="GLOB",
                   help="signals to plot, globs over unit.variable (default: all)")
    p.add_argument("--force", action="store_true", help="replace a figure that exists")
    p.add_argument("--out", help="figure file, .png, .pdf or .svg (default RESULTS/trace.png "
                   "for one folder; required for several)")
    p.set_defaults(func=cmd_plot)
