"""Benchmarks: each prints its figure beside a baseline measured in the same run, and the ratio.

One home for every benchmark, above what it measures (the models, the orchestrator, the
valve task): one module per subject, each with ``BENCHMARKS = {name: function(quick=False,
out=None)}``. ``valvesim bench NAME`` runs one (:mod:`benchmarks.commands`); :func:`find` lists
them all. A benchmark's last line says whether its figures are within their budgets.
"""
from __future__ import annotations

import importlib
import sys

# the modules holding benchmarks, imported when a benchmark is asked for (some import OpenCV,
# CasADi or python-control, which `valvesim list` need not pay for)
MODULES = ("benchmarks.master", "benchmarks.sweep", "benchmarks.task", "benchmarks.startup",
           "benchmarks.arm", "benchmarks.controller", "benchmarks.navigation",
           "benchmarks.valve", "benchmarks.vehicle", "benchmarks.vision")

EXIT_OVER_BUDGET = 3  # valvesim bench --strict, a figure over its budget


def find() -> dict:
    """Every benchmark: name -> function(quick=False, out=None)."""
    found = {}
    for module in MODULES:
        found.update(importlib.import_module(module).BENCHMARKS)
    return found


def main(name: str, quick: bool = False, strict: bool = False) -> int:
    """Run one benchmark. Its last line says whether every figure is within its budget; the
    exit code is 0 either way (these machines are noisy: a figure is for people to read), or
    with ``strict`` 3 when one is over."""
    found = find()
    if name not in found:
        shown = name if len(name) <= 60 else name[:57] + "..."
        print(f"valvesim: bench: no benchmark {shown!r}; allowed: {', '.join(sorted(found))}",
              file=sys.stderr)
        return 2
    res = found[name](quick=quick)
    ok = res.get("within_budget") if isinstance(res, dict) else None
    if ok is None:
        print(f"{name}: no budget to hold its figures to")
    elif ok:
        print(f"{name}: every figure within its budget")
    else:
        print(f"{name}: OVER BUDGET: a figure above is outside its budget"
              + ("" if strict else " (exit 0; --strict exits 3)"))
    return EXIT_OVER_BUDGET if strict and ok is False else 0
