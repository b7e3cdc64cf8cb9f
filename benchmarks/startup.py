"""``valvesim bench startup``: the start-up of ``valvesim run station_keeping`` (the Girona500
with its autopilot), from the process's start to the first doStep, warm (FMUs built, kernels and
designs cached), median of 5 runs, printed beside its loop time; the baseline is a bare
interpreter that imports numpy and fmpy, measured the same way in the same run. Budget: at most
0.5 s (issue 11; the autopilot's python-control design alone cost about 1.3 s before its gains
were cached). Then what loads pay to find their FMUs up to date, for all the built-in units as
a new process meets them: by the builds' records (issue 25) beside hashing each unit's import
closure parsed with ast (before issue 25)."""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from models.framework import build
from models.framework.build import build_fmu
from models.framework.timing import Report
from models.registry import UNITS

STARTUP_BUDGET_S = 0.5
BASELINE = "import numpy, fmpy"


def _baseline_s() -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", BASELINE], check=True)
    return time.perf_counter() - t0


def _run(tmp: Path, i: int) -> tuple[float, float, float]:
    out = tmp / f"r{i}"
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", "station_keeping", "--out", str(out),
           "--quiet"]
    subprocess.run(cmd, check=True, env=dict(os.environ))
    m = json.loads((out / "metrics.json").read_text())
    return m["process_startup_s"], m["startup_wall_time_s"], m["loop_wall_time_s"]


def _check_builds(units: list, by_record: bool) -> float:
    """Seconds to find each unit's FMU up to date, with nothing memoised (a new process)."""
    d = build.default_fmu_dir()
    build._IMPORTS.clear()
    build._RECORDS.clear()
    t0 = time.perf_counter()
    if by_record:
        fresh = [build.is_fresh(d / f"{u}.fmu", u) for u in units]
    else:
        fresh = [build.built_hash(d / f"{u}.fmu") == build.source_hash(u) for u in units]
    t = time.perf_counter() - t0
    assert all(fresh), "the FMUs are built first"
    return t


def run_startup_bench(quick: bool = False, out=None) -> dict:
    n = 3 if quick else 5
    with tempfile.TemporaryDirectory(prefix="valvesim_startup_") as d:
        tmp = Path(d)
        _run(tmp, -1)  # warm: builds, kernels and designs in their caches
        runs, base = [], []
        for i in range(n):
            runs.append(_run(tmp, i))
            base.append(_baseline_s())
    su = statistics.median(r[0] for r in runs)
    master = statistics.median(r[1] for r in runs)
    loop = statistics.median(r[2] for r in runs)
    b = statistics.median(base)
    ok = su <= STARTUP_BUDGET_S
    r = Report(f"valvesim bench startup  (valvesim run station_keeping, warm, median of {n})",
               out)
    r.row("start-up: process start to the first doStep [s]", su, b,
          f"<= {STARTUP_BUDGET_S:g} s", ok, digits=3)
    r.note(f"(baseline: a process running python -c '{BASELINE}', start to end)")
    r.row("  of which initialising the FMUs (master, to the loop) [s]", master, digits=3)
    r.row("the loop: 3000 steps of 0.01 s [s]", loop, digits=3)
    units = list(UNITS)
    for u in units:
        build_fmu(u)
    rec, parse = [], []
    for _ in range(n):
        rec.append(_check_builds(units, True))
        parse.append(_check_builds(units, False))
    rec_s, parse_s = statistics.median(rec), statistics.median(parse)
    r.row(f"builds checked ({len(units)} units): by their records [s]", rec_s, parse_s,
          digits=4)
    r.note("(baseline: each unit's import closure parsed with ast and hashed, as every load "
           "did before issue 25)")
    return {"startup_s": su, "master_startup_s": master, "loop_s": loop, "baseline_s": b,
            "within_budget": ok, "runs": n, "builds_checked_s": rec_s,
            "builds_parsed_s": parse_s}
