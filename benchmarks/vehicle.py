"""``valvesim bench vehicle``: one step of the vehicle's core (all RK4 substeps, thrust lag,
current) with its compiled kernel, against the same step of its numpy reference in the same
run; budget: at most 60 us (issue 3). The figure includes everything the core does per step,
not only the kernel call."""
from __future__ import annotations

import statistics
import time

import numpy as np

from models.framework.timing import Report
from models.vehicle import UNIT

VEHICLE_BUDGET_US = 60.0


def _vehicle_core(use_kernel: bool):
    # the Gauss-Markov draw is part of the step
    core, _ = UNIT.make_core({"current_on": True}, use_kernel=use_kernel)
    if use_kernel and core.kernel is None:
        raise RuntimeError("the vehicle's compiled kernel is not available (CasADi or gcc "
                           "missing): nothing to benchmark")
    inputs = {"thrust_cmd": np.array([0.6, 0.5, -0.3, 0.4, 0.2]),
              "force_ext": np.array([0.0, 20.0, 0.0]), "torque_ext": np.zeros(3),
              "contact_force": np.zeros(3), "contact_torque": np.zeros(3),
              "arm_wrench": np.zeros(6)}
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
    r = Report(f"valvesim bench vehicle  (median step time, median of {repeats} interleaved "
               "repeats)", out)
    r.row("vehicle core step, compiled kernel, 2 RK4 substeps [us]", o, b,
          f"<= {VEHICLE_BUDGET_US:g} us", ok, ratio_digits=4)
    r.note("(baseline: the same step by the numpy reference)")
    r.note("kernel library: " + fast[0].kernel.path.name)
    return {"vehicle_step_us": o, "numpy_reference_us": b, "ratio": o / b,
            "within_budget": ok, "repeats": repeats}
