"""``valvesim bench valve``: the valve unit's step with the jaws closed on the handle and
turning it (the costly state: the jaws' springs and contact impulses each substep), beside the
same pymunk space stepped alone (its substeps, nothing evaluated between them), measured in
the same run; and one ``valve_turn`` run with images in the loop (the whole task), its loop
time beside the time it simulates (real time), on one pinned core. Budgets (issue 16): the
valve's step at most 300 us; the loop at least 8 times faster than real time. Figures are
medians of interleaved repeats.
"""
from __future__ import annotations

import math
import statistics

import numpy as np

from benchmarks.task import measure, table
from models.framework.timing import Report, per_call
from models.lib import arm5e, valve_task
from models.valve import UNIT

STEP_BUDGET_US = 300.0
LOOP_BUDGET = 8.0
OPEN, CLOSED = 1.337696, -0.05816


def turning_core():
    """A valve core whose jaws have closed on the handle (valve 2, at the vehicle's grasp
    point), and a function that steps it on, the wrist turning at 0.2 rad/s (back and forth
    within the quarter turn, so that it never rests on a stop)."""
    eta = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    x_be = np.array(arm5e.grasp_pose(arm5e.ARM5E(), valve_task.CARRY_Q))
    panel = valve_task.panel_at_grasp(eta, x_be, (0.0, -0.125, 0.11))
    inputs = dict(UNIT.defaults("input"), eta=eta, x_be=x_be.copy(), gripper=OPEN,
                  panel_pose=panel, handle_angle_start=np.zeros(4))
    core, _ = UNIT.make_core({}, inputs)
    for k in range(300):  # the jaws close (2 s) and rest
        inputs["gripper"] = max(CLOSED, OPEN - k * 0.01 * (OPEN - CLOSED) / 2)
        core.step(k * 0.01, 0.01, inputs)
    state = {"k": 0}

    def step():
        k = state["k"] = state["k"] + 1
        u = (0.002 * k) % 2.8
        x = x_be.copy()
        x[3] += u if u < 1.4 else 2.8 - u   # 0 to 1.4 rad and back
        inputs["x_be"] = x
        core.step(3.0 + 0.01 * k, 0.01, inputs)
    return core, step


def run_valve_bench(quick: bool = False, out=None) -> dict:
    repeats, n = (5, 200) if quick else (9, 600)
    r = Report(f"valvesim bench valve  (median of {repeats} interleaved repeats; the loop on "
               "one core)", out)
    core, step = turning_core()
    ph = core.physics
    sub = int(round(0.01 / ph.v.substep))
    h = 0.01 / sub
    alone = turning_core()[0].physics.space  # a copy of the same scene: the unit's untouched

    def space_alone():
        for _ in range(sub):
            alone.step(h)
    rows = {"unit": [], "space": []}
    for _ in range(repeats):
        rows["unit"].append(per_call(step, n))
        rows["space"].append(per_call(space_alone, n))
    us = {k: 1e6 * statistics.median(v) for k, v in rows.items()}
    assert core.grip, "the bench's jaws lost the handle"
    r.row("valve unit's step, jaws turning the handle [us]", us["unit"], us["space"],
          f"<= {STEP_BUDGET_US:g} us", us["unit"] <= STEP_BUDGET_US, digits=1)
    r.note(f"baseline: the same pymunk space's {sub} substeps of {1e3 * h:g} ms alone "
           f"(handle at {math.degrees(ph.angle):.1f} deg)")
    figures = {"step_us": us["unit"], "space_us": us["space"]}
    status, m, cores = measure("image", "valve_turn")
    if status not in ("completed", "stopped"):
        r.note(f"valve_turn: the run {status}")
        figures["speed"] = None
        return figures
    sim, loop = m["sim_time_s"], m["loop_wall_time_s"]
    speed = sim / loop
    r.row("valve_turn, images: simulated seconds per loop second [x]", speed, 1.0,
          f">= {LOOP_BUDGET:g} x", speed >= LOOP_BUDGET, digits=1, ratio_digits=1)
    r.note(f"{sim:.1f} s simulated, loop {loop:.2f} s, start-up "
           f"{m['startup_wall_time_s']:.2f} s apart; turned {m.get('turned')}, complete "
           f"{m.get('complete')}")
    parts, _ = table(m, cores)
    for name, calls, c in parts[:5]:
        r.note(f"  {name:<22}{1e3 * calls:9.2f} ms per simulated s (FMI calls)" +
               (f", core {1e3 * c:.2f}" if c is not None else ""))
    figures["speed"] = speed
    return figures
