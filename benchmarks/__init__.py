"""Benchmarks: each prints its figure beside a baseline measured in the same run, and the ratio.

One home for every benchmark, above what it measures (the models, the orchestrator, the
valve task): one module per subject, each benchmark a function ``(quick=False, out=None) ->
dict`` (its figures, and ``within_budget``) named in :data:`BENCHMARKS`. ``valvesim bench
NAME`` runs one (:mod:`benchmarks.commands`). A benchmark's last line says whether its figures
are within their budgets. A new benchmark: its function in a module here, its line below.
"""
from __future__ import annotations

import importlib
import sys

# name -> "module:function", imported when a benchmark runs (some import OpenCV, CasADi or
# python-control, which `valvesim list` need not pay for)
BENCHMARKS = {
    "master": "benchmarks.master:run_master_bench",
    "sweep": "benchmarks.sweep:run_sweep_bench",
    "task": "benchmarks.task:run_task_bench",
    "startup": "benchmarks.startup:run_startup_bench",
    "arm": "benchmarks.arm:run_arm_bench",
    "dmp": "benchmarks.controller:run_dmp_bench",
    "navigation": "benchmarks.navigation:run_navigation_bench",
    "valve": "benchmarks.valve:run_valve_bench",
    "vehicle": "benchmarks.vehicle:run_vehicle_bench",
    "vision": "benchmarks.vision:run_vision_bench",
    "replay": "benchmarks.replay:run_replay_bench",
    "trace": "benchmarks.trace:run_trace_bench",
}

EXIT_OVER_BUDGET = 3  # valvesim bench --strict, a figure over its budget


def load(name: str):
    """The function of the benchmark ``name``."""
    module, function = BENCHMARKS[name].split(":")
    return getattr(importlib.import_module(module), function)


def find() -> dict:
    """Every benchmark: name -> function(quick=False, out=None) (each module imported)."""
    return {name: load(name) for name in BENCHMARKS}


def main(name: str, quick: bool = False, strict: bool = False) -> int:
    """Run one benchmark. Its last line says whether every figure is within its budget; the
    exit code is 0 either way (these machines are noisy: a figure is for people to read), or
    with ``strict`` 3 when one is over."""
    if name not in BENCHMARKS:
        shown = name if len(name) <= 60 else name[:57] + "..."
        print(f"valvesim: bench: no benchmark {shown!r}; allowed: "
              f"{', '.join(sorted(BENCHMARKS))}", file=sys.stderr)
        return 2
    res = load(name)(quick=quick)
    ok = res.get("within_budget") if isinstance(res, dict) else None
    if ok is None:
        print(f"{name}: no budget to hold its figures to")
    elif ok:
        print(f"{name}: every figure within its budget")
    else:
        print(f"{name}: OVER BUDGET: a figure above is outside its budget"
              + ("" if strict else " (exit 0; --strict exits 3)"))
    return EXIT_OVER_BUDGET if strict and ok is False else 0
