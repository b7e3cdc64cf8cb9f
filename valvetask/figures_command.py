"""``valvesim figures``: the runs, sweeps and notebooks behind every figure of the paper
(:mod:`analysis.figures`).
"""
from __future__ import annotations

from analysis.figures import main as figures_main


def cmd_figures(args) -> int:
    """analysis.figures: the runs, sweeps and notebooks behind every figure."""
    argv = [args.out] + (["--quick"] if args.quick else []) + \
        (["--workers", str(args.workers)] if args.workers is not None else [])
    return figures_main(argv)


def add_commands(sub) -> None:
    """The subcommands of this group, each with its arguments."""
    p = sub.add_parser("figures", help="run what the paper's figures need (the two "
                       "experiments, the sweeps) and write every figure as PNG, the notebooks "
                       "executed")
    p.add_argument("out", help="the folder for the figures, runs, sweeps and notebooks")
    p.add_argument("--quick", action="store_true", help="a few runs per sweep (a minute)")
    p.add_argument("--workers", type=int, help="sweep workers (default: one per core)")
    p.set_defaults(func=cmd_figures)
