"""Benchmarks: each prints its figure beside a baseline measured in the same run, and the ratio.

``valvesim bench master``:

1. master overhead per unit-step on the C test FMU (set inputs, doStep, get outputs, copy
   connections, checks) against fmpy's bare ``FMU2Slave.setReal`` + ``doStep`` + ``getReal``
   on the same FMU; budget: at most 1.5 times the baseline and at most 12 us;
2. a Python unit with 6 inputs and 6 outputs (``lowpass``): one step through its FMU (set,
   doStep, get, as the master makes them) against a direct call of its core; budget: at most
   15 us more.

``valvesim bench vehicle``:

3. one step of the vehicle's core (all RK4 substeps, thrust lag, current) with its compiled
   kernel, against the same step of its numpy reference in the same run; budget: at most 60 us
   (issue 3). The figure includes everything the core does per step, not only the kernel call.

``valvesim bench arm``:

4. the ARM5E's analytic position IK (every solution within the limits) per call, against one
   forward kinematics evaluation (``arm5e.fk``) in the same run; budget: at most 20 us;
5. the CasADi feasibility NLP per call warm-started from joints 0.05 rad away from a solution,
   against the same NLP started cold from the middle of the joint box; budget: at most 2 ms.
   Targets alternate between reachable ones and ones beyond reach (half each).

Figures are medians over repeats; these machines are noisy, so every figure is measured beside
its baseline, interleaved.
"""
from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MASTER_BUDGET_RATIO = 1.5
MASTER_BUDGET_US = 12.0
PYUNIT_BUDGET_US = 15.0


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


def bench_fmpy_baseline(fmu: Path, n: int) -> float:
    """us per set+doStep+get through fmpy's FMU2Slave wrappers (the baseline)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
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
    from .api import load
    from .master import Master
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
    from fmpy import read_model_description
    from models.framework.build import build_fmu
    from models.lowpass.core import LowpassCore
    from .fmi import Buffer, Instance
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
    from .cfmu import build_c_fmu
    repeats = 3 if quick else 7
    n = 5000 if quick else 20000
    with tempfile.TemporaryDirectory(prefix="valvesim_cfmu_") as tmp:
        fmu = build_c_fmu("mass", Path(tmp))
        base, ours, fmu_py, core_py = [], [], [], []
        for _ in range(repeats):  # interleaved, so drift hits both alike
            base.append(bench_fmpy_baseline(fmu, n))
            ours.append(bench_master(fmu, 4, n // 4 * 2))
            f, c = bench_python_unit(n // 4)
            fmu_py.append(f)
            core_py.append(c)
    b, o = statistics.median(base), statistics.median(ours)
    f, c = statistics.median(fmu_py), statistics.median(core_py)
    res = {"master_us": o, "fmpy_baseline_us": b, "master_ratio": o / b,
           "pyunit_fmu_us": f, "pyunit_core_us": c, "pyunit_extra_us": f - c,
           "repeats": repeats}
    ok1 = o / b <= MASTER_BUDGET_RATIO and o <= MASTER_BUDGET_US
    ok2 = f - c <= PYUNIT_BUDGET_US
    w = (out or sys.stdout).write
    w(f"valvesim bench master  (median of {repeats} interleaved repeats)\n\n")
    w(f"{'figure':<58}{'measured':>10}{'baseline':>10}{'ratio':>8}  budget\n")
    w(f"{'master overhead per unit-step, C FMU ring of 4 [us]':<58}{o:>10.2f}{b:>10.2f}"
      f"{o / b:>8.2f}  <= {MASTER_BUDGET_RATIO}x and <= {MASTER_BUDGET_US:g} us: "
      f"{'ok' if ok1 else 'OVER'}\n")
    w(f"{'  (baseline: fmpy FMU2Slave setReal + doStep + getReal)':<58}\n")
    w(f"{'Python unit 6 in/6 out, one step via its FMU [us]':<58}{f:>10.2f}{c:>10.2f}"
      f"{f / c:>8.2f}\n")
    w(f"{'  extra over calling its core directly [us]':<58}{f - c:>10.2f}{'':>10}{'':>8}"
      f"  <= {PYUNIT_BUDGET_US:g} us: {'ok' if ok2 else 'OVER'}\n")
    res["within_budget"] = ok1 and ok2
    return res


VEHICLE_BUDGET_US = 60.0


def _vehicle_core(use_kernel: bool):
    from models.vehicle import UNIT
    # the Gauss-Markov draw is part of the step
    core, _ = UNIT.make_core({"current_on": True}, use_kernel=use_kernel)
    if use_kernel and core.kernel is None:
        raise RuntimeError("the vehicle's compiled kernel is not available (CasADi or gcc "
                           "missing): nothing to benchmark")
    inputs = {"thrust_cmd": np.array([0.6, 0.5, -0.3, 0.4, 0.2]),
              "force_ext": np.array([0.0, 20.0, 0.0]), "torque_ext": np.zeros(3)}
    return core, inputs


def _time_steps(core, inputs, n: int, h: float = 0.01) -> float:
    samples = []
    for k in range(n):
        t0 = time.perf_counter()
        core.step(k * h, h, inputs)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1e6


def run_vehicle_bench(quick: bool = False, out=None) -> dict:
    repeats = 3 if quick else 7
    n_fast, n_ref = (2000, 50) if quick else (20000, 200)
    fast, ref = _vehicle_core(True), _vehicle_core(False)
    ours, base = [], []
    for _ in range(repeats):
        ours.append(_time_steps(*fast, n_fast))
        base.append(_time_steps(*ref, n_ref))
    o, b = statistics.median(ours), statistics.median(base)
    ok = o <= VEHICLE_BUDGET_US
    w = (out or sys.stdout).write
    w(f"valvesim bench vehicle  (median step time, median of {repeats} interleaved repeats)\n\n")
    w(f"{'figure':<58}{'measured':>10}{'baseline':>10}{'ratio':>8}  budget\n")
    w(f"{'vehicle core step, compiled kernel, 2 RK4 substeps [us]':<58}{o:>10.2f}{b:>10.2f}"
      f"{o / b:>8.4f}  <= {VEHICLE_BUDGET_US:g} us: {'ok' if ok else 'OVER'}\n")
    w(f"{'  (baseline: the same step by the numpy reference)':<58}\n")
    w(f"{'  kernel library: ' + fast[0].kernel.path.name:<58}\n")
    return {"vehicle_step_us": o, "numpy_reference_us": b, "ratio": o / b,
            "within_budget": ok, "repeats": repeats}


IK_BUDGET_US = 20.0
FEASIBILITY_BUDGET_MS = 2.0


def _median_call(fn, args_list) -> float:
    samples = []
    for args in args_list:
        t0 = time.perf_counter()
        fn(*args)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def run_arm_bench(quick: bool = False, out=None) -> dict:
    from models import arm5e
    p = arm5e.ARM5E()
    rng = np.random.default_rng(0)
    lo, hi = np.array(p.q_min), np.array(p.q_max)
    n = 200 if quick else 2000
    qs = rng.uniform(lo, hi, size=(n, 4))
    targets = [arm5e.fk(p, q)[:3, 3] for q in qs]
    feas = arm5e.Feasibility(p)
    mid = 0.5 * (lo + hi)
    nf = 50 if quick else 300
    far = [t + 0.3 * t / np.linalg.norm(t) for t in targets[:nf]]  # beyond reach, mostly
    warm = [((far[i] if i % 2 else targets[i]), np.clip(qs[i] + 0.05, lo, hi)) for i in range(nf)]
    cold = [(t, mid) for t, _ in warm]
    repeats = 3 if quick else 5
    ik, fk, fw, fc = [], [], [], []
    for _ in range(repeats):
        ik.append(_median_call(lambda t: arm5e.ik_position(p, t), [(t,) for t in targets]))
        fk.append(_median_call(lambda q: arm5e.fk(p, q), [(q,) for q in qs]))
        fw.append(_median_call(feas, warm))
        fc.append(_median_call(feas, cold))
    ik_us, fk_us = statistics.median(ik) * 1e6, statistics.median(fk) * 1e6
    fw_ms, fc_ms = statistics.median(fw) * 1e3, statistics.median(fc) * 1e3
    ok1, ok2 = ik_us <= IK_BUDGET_US, fw_ms <= FEASIBILITY_BUDGET_MS
    w = (out or sys.stdout).write
    w(f"valvesim bench arm  (median per call, median of {repeats} interleaved repeats)\n\n")
    w(f"{'figure':<58}{'measured':>10}{'baseline':>10}{'ratio':>8}  budget\n")
    w(f"{'analytic position IK, all solutions [us]':<58}{ik_us:>10.2f}{fk_us:>10.2f}"
      f"{ik_us / fk_us:>8.2f}  <= {IK_BUDGET_US:g} us: {'ok' if ok1 else 'OVER'}\n")
    w(f"{'  (baseline: one forward kinematics, arm5e.fk)':<58}\n")
    w(f"{'CasADi feasibility NLP, warm start [ms]':<58}{fw_ms:>10.3f}{fc_ms:>10.3f}"
      f"{fw_ms / fc_ms:>8.2f}  <= {FEASIBILITY_BUDGET_MS:g} ms: {'ok' if ok2 else 'OVER'}\n")
    w(f"{'  (baseline: the same NLP from the middle of the joint box)':<58}\n")
    return {"ik_us": ik_us, "fk_us": fk_us, "feasibility_warm_ms": fw_ms,
            "feasibility_cold_ms": fc_ms, "within_budget": ok1 and ok2, "repeats": repeats}


BENCHMARKS = {"master": run_master_bench, "vehicle": run_vehicle_bench, "arm": run_arm_bench}


def main(name: str, quick: bool = False) -> int:
    if name not in BENCHMARKS:
        print(f"valvesim: no benchmark {name!r}; allowed: {', '.join(BENCHMARKS)}",
              file=sys.stderr)
        return 2
    BENCHMARKS[name](quick=quick)
    return 0
