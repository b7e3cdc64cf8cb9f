"""``valvesim bench dmp``: the DMP core (:mod:`models.lib.dmp`) on the five default
demonstrations, each resampled to 500 samples (5 x 500 samples x 6 dimensions, 25 Gaussians),
beside movement_primitives' DMP (the bench-only extra: ``pip install -e '.[bench]'``), which
fits one demonstration per call: it is timed on the mean demonstration and on all five in turn.

1. learning: ``DMP.fit`` (the default skill's settings: log stiffness mapping, consistent
   targets); budget: at most 5 ms, and faster than movement_primitives;
2. one reproduction step from a measured state at the controller's tick (0.1 s):
   ``DMP.step`` after ``DMP.tabulate`` (what the controller runs); budget: at most 20 us, and
   faster than movement_primitives' ``step`` at the same dt. Beside it, for the record, the
   step solved afresh (off the tick: the modal solution) and by the 12 x 12 matrix exponential.

Figures are medians of interleaved repeats.
"""
from __future__ import annotations

import statistics

import numpy as np

from models.controller.core import DEFAULT_SKILL
from models.framework.timing import Report
from models.framework.timing import per_call as _each
from models.lib import demos as _demos
from models.lib.dmp import DMP

LEARN_BUDGET_MS = 5.0
STEP_BUDGET_US = 20.0
N_SAMPLES = 500


def _demonstrations():
    out = []
    for t, x in _demos.align_rolls([_demos.read_demo(f) for f in
                                    _demos.demo_files(DEFAULT_SKILL.parent / "demos")]):
        tt = np.linspace(t[0], t[-1], N_SAMPLES)
        out.append((tt - tt[0], np.stack([np.interp(tt, t, x[:, j]) for j in range(6)], 1)))
    return out


def run_dmp_bench(quick: bool = False, out=None) -> dict:
    ds = _demonstrations()
    duration = float(np.mean([t[-1] for t, _ in ds]))
    mean_t = np.linspace(0.0, duration, N_SAMPLES)
    mean_x = np.mean([x for _, x in ds], axis=0)
    try:
        from movement_primitives.dmp import DMP as MP
    except ImportError:
        MP = None
    repeats = 3 if quick else 7
    n_fit, n_step = (5, 200) if quick else (20, 2000)
    skill = DMP(n_states=25, blocks=_demos.BLOCKS)
    skill.fit(ds)
    rng = np.random.default_rng(0)
    ticks = rng.integers(0, int(duration / 0.1), size=n_step) * 0.1
    states = [(t, ds[0][1][int(t / duration * (N_SAMPLES - 1))], rng.normal(0, 0.05, 6))
              for t in ticks]
    fresh = DMP.from_dict(skill.to_dict())            # the same skill, no table
    tabulated = DMP.from_dict(skill.to_dict()).tabulate(0.1)
    if MP is not None:
        mp = MP(n_dims=6, execution_time=duration, dt=0.1, n_weights_per_dim=25)
        mp.imitate(mean_t, mean_x)
        mp.configure(start_y=mean_x[0], goal_y=mean_x[-1])
    fit, fit_mp_mean, fit_mp_all, st, st_fresh, st_expm, st_mp = ([] for _ in range(7))

    def steps(f):
        def go():
            for t, x, v in states:
                f(t, x, v, 0.1)
        return go

    def mp_steps():
        mp.reset()
        y, yd = mean_x[0].copy(), np.zeros(6)
        for _ in range(len(states)):
            y, yd = mp.step(y, yd)

    for _ in range(repeats):
        fit.append(_each(lambda: skill.fit(ds), n_fit))
        st.append(_each(steps(tabulated.step), 1) / n_step)
        st_fresh.append(_each(steps(fresh.step), 1) / n_step)
        st_expm.append(_each(steps(fresh.step_expm), 1) / n_step)
        if MP is not None:
            fit_mp_mean.append(_each(lambda: mp.imitate(mean_t, mean_x), n_fit))
            fit_mp_all.append(_each(lambda: [mp.imitate(t, x) for t, x in ds], n_fit))
            st_mp.append(_each(mp_steps, 1) / n_step)
    med = statistics.median
    fit_ms, step_us = 1e3 * med(fit), 1e6 * med(st)
    fresh_us, expm_us = 1e6 * med(st_fresh), 1e6 * med(st_expm)
    mp_mean_ms = 1e3 * med(fit_mp_mean) if MP is not None else None
    mp_all_ms = 1e3 * med(fit_mp_all) if MP is not None else None
    mp_step_us = 1e6 * med(st_mp) if MP is not None else None
    ok_fit = fit_ms <= LEARN_BUDGET_MS and (mp_all_ms is None or fit_ms < mp_all_ms)
    ok_step = step_us <= STEP_BUDGET_US and (mp_step_us is None or step_us < mp_step_us)
    r = Report(f"valvesim bench dmp  (5 demonstrations x {N_SAMPLES} samples x 6 dimensions, "
               f"25 Gaussians; median of {repeats} interleaved repeats)", out)
    if MP is None:
        r.note("movement_primitives is not installed (pip install -e '.[bench]'): no baseline "
               "from it; the budgets alone")
    r.row("learning, DMP.fit, all five at once [ms]", fit_ms, mp_all_ms,
          f"<= {LEARN_BUDGET_MS:g} ms and faster", ok_fit, digits=3)
    r.note("(baseline: movement_primitives DMP.imitate on each of the five in turn)")
    if MP is not None:
        r.row("  the same beside its fit of the mean demonstration [ms]", fit_ms, mp_mean_ms,
              digits=3)
    r.row("one reproduction step at the 0.1 s tick, tabulated [us]", step_us, mp_step_us,
          f"<= {STEP_BUDGET_US:g} us and faster", ok_step)
    r.note("(baseline: movement_primitives DMP.step, dt 0.1 s, its default RK4 integration)")
    r.row("  solved afresh (off the tick), modal, vs the 12x12 expm [us]", fresh_us, expm_us)
    return {"fit_ms": fit_ms, "step_us": step_us, "step_fresh_us": fresh_us,
            "step_expm_us": expm_us, "mp_fit_mean_ms": mp_mean_ms, "mp_fit_all_ms": mp_all_ms,
            "mp_step_us": mp_step_us, "within_budget": ok_fit and ok_step, "repeats": repeats}
