"""Benchmarks: each prints its figure beside a baseline measured in the same run, and the ratio.

``valvesim bench master``:

1. master overhead per unit-step on the C test FMU (set inputs, doStep, get outputs, copy
   connections, checks) against fmpy's bare ``FMU2Slave.setReal`` + ``doStep`` + ``getReal``
   on the same FMU; budget: at most 1.5 times the baseline and at most 12 us;
2. a Python unit with 6 inputs and 6 outputs (``lowpass``): one step through its FMU (set,
   doStep, get, as the master makes them) against a direct call of its core; budget: at most
   15 us more;
3. the hot path for FMI 3.0: the master's unit-step on a ring of the C ball as an FMI 3.0 FMU
   (fmus/c/ball3.c) against the same ball as an FMI 2.0 FMU (ball.c), each passing its phase
   (an Enumeration) to the next; budget: at most 1.2 times the FMI 2.0 one.

Figures are medians over repeats; these machines are noisy, so every figure is measured beside
its baseline, interleaved. This benchmark measures the master itself: the lowpass unit it drives
is the framework's test unit, no AUV.
"""
from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from models.framework.build import build_fmu
from models.framework.timing import Report
from models.lowpass.core import LowpassCore
from orchestrator.api import load
from orchestrator.cfmu import build_c_fmu
from orchestrator.fmi import Buffer, Instance
from orchestrator.master import Master

MASTER_BUDGET_RATIO = 1.5
MASTER_BUDGET_US = 12.0
PYUNIT_BUDGET_US = 15.0
FMI3_BUDGET_RATIO = 1.2


def _ring_files(tmp: Path, fmu: Path, n_units: int, steps: int, base_step: float):
    units = "\n".join(f'[units.m{i}]\nfmu = "{fmu}"\nparameters = {{ substeps = 1 }}\n'
                      for i in range(n_units))
    conns = "\n".join(f'[[connections]]\nfrom = "m{i}.x"\nto = "m{(i + 1) % n_units}.x_other"\n'
                      for i in range(n_units))
    (tmp / "ring.toml").write_text(f"[master]\nbase_step = {base_step}\n\n{units}\n{conns}")
    (tmp / "ring_run.toml").write_text(
        f'system = "ring.toml"\nduration = {steps * base_step}\n'
        f'[set]\n"m0.x" = 0.1\n[record]\nsignals = ["m0.x"]\nevery = {steps}\n')
    return tmp / "ring_run.toml"


def bench_ball_ring(fmu: Path, n_units: int, steps: int) -> float:
    """us per unit-step of the master's loop on a ring of C balls (FMI 2.0 or 3.0), each
    passing its phase to the next as an Enumeration."""
    with tempfile.TemporaryDirectory(prefix="valvesim_bench_") as tmp:
        units = "\n".join(f'[units.b{i}]\nfmu = "{fmu}"\nparameters = {{ end_at_rest = false }}'
                          for i in range(n_units))
        conns = "\n".join(f'[[connections]]\nfrom = "b{i}.phase"\n'
                          f'to = "b{(i + 1) % n_units}.leader_phase"' for i in range(n_units))
        (Path(tmp) / "ring.toml").write_text(f"[master]\nbase_step = 0.001\n{units}\n{conns}\n")
        (Path(tmp) / "run.toml").write_text(
            f'system = "ring.toml"\nduration = {steps * 0.001}\n[record]\nsignals = ["b0.h"]\n'
            f"every = {steps}\n")
        r = Master(load(Path(tmp) / "run.toml"), Path(tmp) / "out", progress=False).run()
        if r.status != "completed":
            raise RuntimeError(f"benchmark run failed: {r.status}")
        return r.metrics["loop_wall_time_s"] / (steps * n_units) * 1e6


def bench_fmpy_baseline(fmu: Path, n: int) -> float:
    """us per set+doStep+get through fmpy's FMU2Slave wrappers (the baseline)."""
    md = read_model_description(str(fmu))
    d = extract(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="baseline")
    s.instantiate()
    s.setReal([9], [0.0])
    s.setInteger([1], [1])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vin, vout, vals = [0, 1], [2, 3, 4], [0.0, 0.0]
    h = 1e-3
    t0 = time.perf_counter()
    for k in range(n):
        s.setReal(vin, vals)
        s.doStep(k * h, h)
        vals[0] = s.getReal(vout)[0]
    dt = time.perf_counter() - t0
    s.terminate()
    s.freeInstance()
    return dt / n * 1e6


def bench_master(fmu: Path, n_units: int, steps: int) -> float:
    """us per unit-step of the master's loop on a ring of C FMUs."""
    with tempfile.TemporaryDirectory(prefix="valvesim_bench_") as tmp:
        scen = _ring_files(Path(tmp), fmu, n_units, steps, 1e-3)
        plan = load(scen)
        m = Master(plan, Path(tmp) / "out", progress=False)
        r = m.run()
        if r.status != "completed":
            raise RuntimeError(f"benchmark run failed: {r.status}")
        return r.metrics["loop_wall_time_s"] / (steps * n_units) * 1e6


def bench_python_unit(n: int) -> tuple[float, float]:
    """(us per FMU step, us per direct core step) of the lowpass unit (6 in, 6 out)."""
    path = build_fmu("lowpass")
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inst = Instance("bench", path, md, lambda *a: None)
    inst.setup(0.0, None)
    inst.enter_init()
    inst.exit_init()
    names_u = [f"u[{i}]" for i in range(1, 7)]
    names_y = [f"y[{i}]" for i in range(1, 7)]
    bin_ = Buffer("Real", names_u, [vr[n_] for n_ in names_u]).freeze()
    bout = Buffer("Real", names_y, [vr[n_] for n_ in names_y]).freeze()
    bin_.values[:] = np.arange(1.0, 7.0)
    h = 1e-2
    t0 = time.perf_counter()
    for k in range(n):
        inst.write(bin_)
        inst.do_step(k * h, h)
        inst.read(bout)
    fmu_us = (time.perf_counter() - t0) / n * 1e6
    inst.close()
    core = LowpassCore({"tau": np.full(6, 0.2), "settle_tol": 1e-3})
    core.reset({"y": np.zeros(6)}, {"u": np.zeros(6)})
    inputs = {"u": np.arange(1.0, 7.0)}
    t0 = time.perf_counter()
    for k in range(n):
        core.step(k * h, h, inputs)
    core_us = (time.perf_counter() - t0) / n * 1e6
    return fmu_us, core_us


def run_master_bench(quick: bool = False, out=None) -> dict:
    repeats = 3 if quick else 7
    n = 5000 if quick else 20000
    with tempfile.TemporaryDirectory(prefix="valvesim_cfmu_") as tmp:
        fmu = build_c_fmu("mass", Path(tmp))
        ball2, ball3 = build_c_fmu("ball", Path(tmp)), build_c_fmu("ball3", Path(tmp))
        base, ours, fmu_py, core_py, fmi2, fmi3 = [], [], [], [], [], []
        for _ in range(repeats):  # interleaved, so drift hits both alike
            base.append(bench_fmpy_baseline(fmu, n))
            ours.append(bench_master(fmu, 4, n // 4 * 2))
            f, c = bench_python_unit(n // 4)
            fmu_py.append(f)
            core_py.append(c)
            fmi2.append(bench_ball_ring(ball2, 4, n // 4))
            fmi3.append(bench_ball_ring(ball3, 4, n // 4))
    b, o = statistics.median(base), statistics.median(ours)
    f, c = statistics.median(fmu_py), statistics.median(core_py)
    f2, f3 = statistics.median(fmi2), statistics.median(fmi3)
    res = {"master_us": o, "fmpy_baseline_us": b, "master_ratio": o / b,
           "pyunit_fmu_us": f, "pyunit_core_us": c, "pyunit_extra_us": f - c,
           "fmi2_ball_us": f2, "fmi3_ball_us": f3, "fmi3_ratio": f3 / f2, "repeats": repeats}
    ok1 = o / b <= MASTER_BUDGET_RATIO and o <= MASTER_BUDGET_US
    ok2 = f - c <= PYUNIT_BUDGET_US
    ok3 = f3 / f2 <= FMI3_BUDGET_RATIO
    r = Report(f"valvesim bench master  (median of {repeats} interleaved repeats)", out)
    r.row("master overhead per unit-step, C FMU ring of 4 [us]", o, b,
          f"<= {MASTER_BUDGET_RATIO}x and <= {MASTER_BUDGET_US:g} us", ok1)
    r.note("(baseline: fmpy FMU2Slave setReal + doStep + getReal)")
    r.row("Python unit 6 in/6 out, one step via its FMU [us]", f, c)
    r.row("  extra over calling its core directly [us]", f - c, None,
          f"<= {PYUNIT_BUDGET_US:g} us", ok2)
    r.row("FMI 3.0 unit-step, C ball ring of 4 [us]", f3, f2, f"<= {FMI3_BUDGET_RATIO}x", ok3)
    r.note("(baseline: the same ball as an FMI 2.0 FMU, the same ring)")
    res["within_budget"] = ok1 and ok2 and ok3
    return res
