"""``valvesim bench sweep``: the sweep pool's costs, each beside a baseline from the same run.

1. overhead per run beyond the run itself: N runs of a short ``two_mass`` (0.5 s) on one pool
   worker against the same runs one after another in this process (warm); budget: at most
   50 ms a run; the same on Dask (a LocalCluster with one worker); budget: at most 0.2 s;
2. the speed-up of 2 workers over 1 on 24 runs of about 1 s of wall time each (``two_mass``
   lengthened to that); budget: at least 1.8 times on 2 cores; beside it the machine's
   ceiling, two processes over one on a pure-Python loop;
3. one worker's memory over 1000 runs of a 1 s ``surge_step`` (200 with --quick): after the
   last run against after the 50th; budget: at most 20 MB more;
4. a sweep of 10,000 short runs (``two_mass``, 0.05 s each; 2,000 with --quick) on 2
   workers: the client's time per row over the last thousand rows against the first
   thousand's, budget at most 1.25 times, and its memory after the last row against after the
   thousandth, budget at most 20 MB more (issue 31: both flat from the first thousand to the
   last).
"""
from __future__ import annotations

import multiprocessing as mp
import tempfile
import time
from pathlib import Path

from orchestrator.sweep import _rss_kb

from models.framework.timing import Report
from orchestrator.api import run
from orchestrator.sweep import load_sweep, run_sweep, runs


def _sweep_file(folder: Path, scenario: str, duration: float, replicates: int) -> Path:
    p = folder / f"{scenario}_{duration:g}_{replicates}.toml"
    p.write_text(f'scenario = "{scenario}"\nreplicates = {replicates}\n[grid]\n'
                 f'"duration" = [{duration!r}]\n')
    return p


def _spin(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def machine_ceiling(n: int = 4_000_000, tasks: int = 8) -> float:
    """The speed-up two spawned processes get over one on this machine for pure CPU work (a
    Python loop, no memory traffic): the most a sweep on 2 workers can get here (on a 2-vCPU
    virtual machine it is below 2)."""
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, [1000, 1000])  # both started
        t0 = time.perf_counter()
        for _ in range(tasks):
            _spin(n)
        one = time.perf_counter() - t0
        t0 = time.perf_counter()
        pool.map(_spin, [n] * tasks, chunksize=1)
        two = time.perf_counter() - t0
    return one / two


def run_sweep_bench(quick: bool = False, out=None) -> dict:
    n, n_mem = (40, 200) if quick else (200, 1000)
    r = Report(f"valvesim bench sweep  ({n} short runs; speed-up on 1 s runs; memory over "
               f"{n_mem} runs)", out)
    figures = {}
    with tempfile.TemporaryDirectory(prefix="valvesim_sweep_bench_") as tmp:
        tmp = Path(tmp)
        sw = load_sweep(str(_sweep_file(tmp, "two_mass", 0.5, n)))
        todo = runs(sw)
        run(sw.scenario, tmp / "warm", sets=todo[0].sets)  # FMUs built, imports warm
        t0 = time.perf_counter()
        for i, x in enumerate(todo):
            run(sw.scenario, tmp / "seq" / str(i), sets=x.sets)
        seq = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_sweep(sw, tmp / "pool1", workers=1)
        pool = time.perf_counter() - t0
        per = 1e3 * (pool - seq) / n
        r.row("overhead per run on the pool [ms]", per, 1e3 * seq / n, "<= 50 ms", per <= 50)
        r.note("baseline: one run, the same runs one after another in this process")
        figures["overhead_ms"] = per
        try:
            import distributed  # noqa: F401
        except ImportError:
            r.note("Dask: not installed (pip install 'dask[distributed]'): not measured")
        else:
            t0 = time.perf_counter()
            run_sweep(sw, tmp / "dask1", workers=1, scheduler="local")
            dask_per = (time.perf_counter() - t0 - seq) / n
            r.row("overhead per run on Dask (a LocalCluster, 1 worker) [s]", dask_per, seq / n,
                  "<= 0.2 s", dask_per <= 0.2, digits=3)
            r.note("baseline: one run, as above; the cluster's start and stop included")
            figures["dask_overhead_s"] = dask_per
        # speed-up: runs of about 1 s
        t0 = time.perf_counter()
        run(sw.scenario, tmp / "probe", sets=[*todo[0].sets[:-1], "duration=20.0"])
        per_sim_s = (time.perf_counter() - t0) / 20.0
        d = round(max(1.0, 1.0 / max(per_sim_s, 1e-3)), 1)
        long = load_sweep(str(_sweep_file(tmp, "two_mass", d, 24)))
        walls = {}
        for k in (1, 2):
            t0 = time.perf_counter()
            run_sweep(long, tmp / f"long{k}", workers=k)
            walls[k] = time.perf_counter() - t0
        speed = walls[1] / walls[2]
        r.row("speed-up of 2 workers over 1 (24 runs of ~1 s) [x]", speed, 1.0, ">= 1.8 x",
              speed >= 1.8)
        r.note(f"1 worker {walls[1]:.1f} s, 2 workers {walls[2]:.1f} s; two_mass {d:g} s a run")
        figures["speedup"] = speed
        ceiling = machine_ceiling()
        r.row("this machine's ceiling: 2 processes over 1, a pure-Python loop [x]", ceiling,
              1.0, "(what 2 cores give)", True)
        r.note("a few seconds of work each way: as noisy as the machine (1.65 to 1.93 here)")
        figures["ceiling"] = ceiling
        mem = load_sweep(str(_sweep_file(tmp, "surge_step", 1.0, n_mem)))
        c = run_sweep(mem, tmp / "mem", workers=1)
        rss = [kb / 1024 for _, kb in c["rss_kb"]]
        grow = rss[-1] - rss[49]
        r.row(f"worker memory after {n_mem} runs minus after 50 [MB]", grow, rss[49],
              "<= 20 MB", grow <= 20)
        r.note(f"baseline: its memory after 50 runs ({rss[49]:.1f} MB); {c['failed']} failed")
        figures["memory_mb"] = grow
        figures.update(_large(r, tmp, 2_000 if quick else 10_000))
    figures["within_budget"] = figures["overhead_ms"] <= 50 and \
        figures.get("dask_overhead_s", 0.0) <= 0.2 and figures["speedup"] >= 1.8 and \
        figures["memory_mb"] <= 20 and figures["large_ok"]
    return figures


def _large(r: Report, tmp: Path, n: int) -> dict:
    """Figure 4: the client over a sweep of ``n`` short runs, a sample every thousand rows."""
    big = load_sweep(str(_sweep_file(tmp, "two_mass", 0.05, n)))
    marks = []  # (rows, time, client's kB) at every thousandth row

    def on_row(counts):
        if counts["done"] % 1000 == 0:
            marks.append((counts["done"], time.perf_counter(), _rss_kb()))
    t0 = time.perf_counter()
    c = run_sweep(big, tmp / "large", workers=2, on_row=on_row)
    wall = time.perf_counter() - t0
    first = (marks[0][1] - t0) / 1000  # the first thousand: from the sweep's start
    last = (marks[-1][1] - marks[-2][1]) / 1000
    grow = (marks[-1][2] - marks[0][2]) / 1024
    ok_t, ok_m = last <= 1.25 * first, grow <= 20
    r.row(f"{n} runs: client's time per row, last 1000 [ms]", 1e3 * last, 1e3 * first,
          "<= 1.25 x", ok_t)
    r.note("baseline: the first thousand rows' (the pool's start included); per thousand: " +
           ", ".join(f"{1e3 * (b[1] - a[1]) / 1000:.0f}" for a, b in zip(marks, marks[1:])))
    r.row(f"{n} runs: client's memory after the last row minus the 1000th [MB]", grow,
          marks[0][2] / 1024, "<= 20 MB", ok_m)
    r.note(f"{c['done']} rows in {wall / 60:.1f} min, {c['failed']} failed")
    return {"large_row_ms": 1e3 * last, "large_first_row_ms": 1e3 * first,
            "large_memory_mb": grow, "large_ok": ok_t and ok_m and c["failed"] == 0}
