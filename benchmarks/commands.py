"""``valvesim bench``: run a benchmark (:mod:`benchmarks`), or list them.
"""
from __future__ import annotations

import benchmarks as bench
from orchestrator.cli.common import fail


def cmd_bench(args) -> int:
    if args.list or not args.name:
        for name, where in sorted(bench.BENCHMARKS.items()):
            print(f"{name:<10} {where}")
        return 0 if args.list else fail("bench: name a benchmark; allowed: "
                                         + ", ".join(sorted(bench.BENCHMARKS)))
    try:
        return bench.main(args.name, quick=args.quick, strict=args.strict)
    except RuntimeError as e:  # CasADi wraps a Ctrl-C inside its solvers
        if "KeyboardInterrupt" in str(e):
            raise KeyboardInterrupt from None
        raise


def add_commands(sub) -> None:
    """The subcommands of this group, each with its arguments."""
    p = sub.add_parser("bench", help="run a benchmark: it prints its figures beside a "
                       "baseline measured in the same run, and the ratio")
    p.add_argument("name", help="which benchmark (valvesim bench --list shows them)", nargs="?")
    p.add_argument("--list", action="store_true", help="list the benchmarks and where they live")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--strict", action="store_true", help="exit 3 when a figure is over its "
                   "budget (by default the exit code is 0 and the last line says so)")
    p.set_defaults(func=cmd_bench)


def listing() -> list[tuple[str, list[str]]]:
    """``valvesim list``'s row of benchmarks."""
    return [("benchmarks", sorted(bench.BENCHMARKS))]
