"""``valvesim bench trace``: a run's trace as CSV (the default) and as Parquet ([record]
format = "parquet"). One run of ``valve_grasp_perturbed`` (geometric vision; with --quick its
first 10 s), its trace written once each way; the figures beside CSV's:

1. the file's size;
2. the time :func:`orchestrator.results_reader.load_trace` takes to read it back (median of
   interleaved repeats after one of each, which imports pyarrow), the values equal to the
   bit;
3. the run's writing of it: its loop time with each format (Parquet is written as CSV while the
   run goes and converted at its end, so that a crash leaves a valid prefix).

No budget: the figures are for choosing a format.
"""
from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from models.framework.timing import Report
from orchestrator.api import run
from orchestrator.results_reader import PARQUET, load_trace

REPEATS = 7


def run_trace_bench(quick: bool = False, out=None) -> dict:
    sets = ['vision.mode="geometric"', "record.frames=false"] + \
        (["duration=10.0"] if quick else [])
    with tempfile.TemporaryDirectory(prefix="valvesim_bench_trace_") as d:
        csv_run = run("valve_grasp_perturbed", Path(d) / "csv", sets=sets)
        pq_run = run("valve_grasp_perturbed", Path(d) / "parquet",
                     sets=sets + ['record.format="parquet"'])
        a, b = Path(d) / "csv", Path(d) / "parquet"
        sizes = ((a / "trace.csv").stat().st_size, (b / PARQUET).stat().st_size)
        load_trace(a), load_trace(b)  # warm: pyarrow imported, the files in the page cache
        ta, tb = [], []
        for _ in range(3 if quick else REPEATS):  # interleaved: the machine's drift shared
            t0 = time.perf_counter()
            x = load_trace(a)
            ta.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            y = load_trace(b)
            tb.append(time.perf_counter() - t0)
        same = list(x) == list(y) and all(
            np.array_equal(x[k], y[k], equal_nan=x[k].dtype != object) for k in x)
        rows, cols = len(x["time"]), len(x)
    rep = Report(f"valvesim bench trace  (valve_grasp_perturbed, geometric: {rows} rows, "
                 f"{cols} columns; baseline: CSV)", out)
    rep.row("the trace's size [MB]", sizes[1] / 1e6, sizes[0] / 1e6, digits=3)
    rep.row("load_trace [s]", statistics.median(tb), statistics.median(ta), digits=4)
    rep.note(f"median of {len(ta)} interleaved loads; the values equal to the bit: {same}")
    loop = (pq_run.metrics["loop_wall_time_s"], csv_run.metrics["loop_wall_time_s"])
    rep.row("the run's loop, writing the trace [s]", loop[0], loop[1], digits=2)
    rep.note("(Parquet: CSV as the run goes, converted at its end)")
    return {"size_mb": sizes[1] / 1e6, "csv_size_mb": sizes[0] / 1e6,
            "load_s": statistics.median(tb), "csv_load_s": statistics.median(ta),
            "same": same, "within_budget": same}
