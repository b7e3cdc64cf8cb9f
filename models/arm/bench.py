"""``valvesim bench arm``:

1. the ARM5E's analytic position IK (every solution within the limits) per call, against one
   forward kinematics evaluation (``arm5e.fk``) in the same run; budget: at most 20 us;
2. the CasADi feasibility NLP per call warm-started from joints 0.05 rad away from a solution,
   against the same NLP started cold from the middle of the joint box; budget: at most 2 ms.
   Targets alternate between reachable ones and ones beyond reach (half each).
"""
from __future__ import annotations

import statistics

import numpy as np

from ..framework.timing import Report, median_call
from ..lib import arm5e

IK_BUDGET_US = 20.0
FEASIBILITY_BUDGET_MS = 2.0


def run_arm_bench(quick: bool = False, out=None) -> dict:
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
        ik.append(median_call(lambda t: arm5e.ik_position(p, t), [(t,) for t in targets]))
        fk.append(median_call(lambda q: arm5e.fk(p, q), [(q,) for q in qs]))
        fw.append(median_call(feas, warm))
        fc.append(median_call(feas, cold))
    ik_us, fk_us = statistics.median(ik) * 1e6, statistics.median(fk) * 1e6
    fw_ms, fc_ms = statistics.median(fw) * 1e3, statistics.median(fc) * 1e3
    ok1, ok2 = ik_us <= IK_BUDGET_US, fw_ms <= FEASIBILITY_BUDGET_MS
    r = Report(f"valvesim bench arm  (median per call, median of {repeats} interleaved repeats)",
               out)
    r.row("analytic position IK, all solutions [us]", ik_us, fk_us, f"<= {IK_BUDGET_US:g} us",
          ok1)
    r.note("(baseline: one forward kinematics, arm5e.fk)")
    r.row("CasADi feasibility NLP, warm start [ms]", fw_ms, fc_ms,
          f"<= {FEASIBILITY_BUDGET_MS:g} ms", ok2, digits=3)
    r.note("(baseline: the same NLP from the middle of the joint box)")
    return {"ik_us": ik_us, "fk_us": fk_us, "feasibility_warm_ms": fw_ms,
            "feasibility_cold_ms": fc_ms, "within_budget": ok1 and ok2, "repeats": repeats}


BENCHMARKS = {"arm": run_arm_bench}
