"""The valve and the wrist in the realistic world (issue 29): a 5 N m valve turns with the
wrist's 8 N m and stays put with 4 N m, the wrist giving way; what the arm measures of the jaw force and the wrist
torque carries its bias and noise at their stated sizes; the grip is inferred from the
measured jaw forces, not read from the truth, and all of it off is the truth bit for bit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.lib import arm5e, valve_task
from models.lib.valve import Valve, ValvePhysics, half_gap
from models.valve import UNIT as VALVE

JAWS = valve_task.Jaws()
OPEN, CLOSED = 1.337696, -0.05816
REAL = dict(breakaway_torque=5.0, coulomb_torque=3.3)


def _closed(v: Valve) -> ValvePhysics:
    ph = ValvePhysics(v, JAWS, 0.0)
    opening = OPEN
    for _ in range(300):  # the jaws close over 2 s and rest 1 s
        opening = max(CLOSED, opening - (OPEN - CLOSED) / 2.0 * 0.01)
        ph.step(0.01, (0.0, 0.0), 0.0, half_gap(v, JAWS, opening), True)
    return ph


@pytest.mark.parametrize("per_jaw, turns", [(4.0, True), (2.0, False)])  # the wrist: 2 x
def test_a_5_n_m_valve_turns_with_the_wrist_s_8_n_m_and_not_with_4(per_jaw, turns):
    """The wrist rolls on at 0.2 rad/s: with 4 N m per jaw (8 at the wrist, the realistic
    world's) the handle breaks away and reaches its stop; with 2 N m per jaw the jaws' torque
    saturates under the breakaway and the handle stays within a degree."""
    v = Valve(**REAL, jaw_max_torque=4.0, wrist_max_torque=2 * per_jaw)
    ph = _closed(v)
    phi, peak = 0.0, 0.0
    for _ in range(1000):
        phi = min(math.pi / 2 + 0.09, phi + 0.002)
        r = ph.step(0.01, (0.0, 0.0), phi, half_gap(v, JAWS, CLOSED), True)
        peak = max(peak, abs(r["bar_torque"]))
    if turns:  # broke away and turned; the jaws' wind-up leaves it short of the stop
        assert 1.3 < ph.angle < math.pi / 2 + 1e-6
        assert peak >= 5.0 * 0.95  # it took the breakaway
        assert ph.slip == 0.0
    else:
        assert abs(ph.angle) < math.radians(1.0)
        assert peak <= 2 * per_jaw * 1.05 < 5.0  # the wrist's limit, under the breakaway
        assert ph.slip > 1.3  # the wrist gave way by nearly all of the arm's roll


def _core(params):
    eta0 = np.zeros(6)
    x_be = np.array(arm5e.grasp_pose(arm5e.ARM5E(), valve_task.CARRY_Q))
    inputs = {"eta": eta0, "x_be": x_be, "gripper": OPEN,
              "panel_pose": valve_task.panel_at_grasp(eta0, x_be, (0.0, -0.125, 0.11)),
              "handle_angle_start": np.zeros(4)}
    core, out = VALVE.make_core(params, inputs)
    return core, dict(VALVE.defaults("input"), **inputs), out


def _run(params, seconds=3.0):
    """Close the jaws on the bar (2 s) and hold: the outputs of every step."""
    core, inp, out = _core(params)
    outs = [out]
    opening = OPEN
    for k in range(int(seconds / 0.01)):
        opening = max(CLOSED, opening - (OPEN - CLOSED) / 2.0 * 0.01)
        inp["gripper"] = opening
        outs.append(core.step(0.01 * k, 0.01, inp))
    return core, outs


def test_all_off_the_measured_values_are_the_truth():
    _, outs = _run({})
    for o in outs:
        assert o["sensed_force"] == o["contact_force"]
        assert o["sensed_torque"] == o["contact_torque"]
        assert o["sensed_grip"] == o["grip"]


def test_the_measured_force_and_torque_carry_their_bias_and_noise():
    params = {"force_sigma": (1.0, 0.05), "force_bias_sigma": (2.0, 0.2), "seed": 4}
    core, outs = _run(params)
    held = outs[-100:]  # the last second, the bar held
    df = np.array([o["sensed_force"] - o["contact_force"] for o in held])
    dt = np.array([o["sensed_torque"] - o["contact_torque"] for o in held])
    assert abs(dt.mean() - core.bias[2]) < 4 * 0.05 / 10 and abs(dt.std() / 0.05 - 1) < 0.25
    assert abs(df.std() - 1.0) < 0.4  # the larger of two noisy jaws: about the noise
    biases = np.array([_core({**params, "seed": s})[0].bias for s in range(400)])
    assert abs(biases[:, 0].std() / 2.0 - 1) < 0.12 and abs(biases[:, 2].std() / 0.2 - 1) < 0.12


def _closing(core, inp):
    """Close the jaws over 2 s and hold 1 s: the last outputs."""
    for k in range(300):
        inp["gripper"] = max(CLOSED, OPEN - (OPEN - CLOSED) / 2.0 * 0.01 * k)
        o = core.step(0.01 * k, 0.01, inp)
    return o


def test_the_grip_is_inferred_from_the_measured_jaw_forces():
    """The jaws closed on the bar: both measured forces over 10 N, a grip, though no bit says
    so; a bias that takes 12 N off one jaw's reading loses it; jaws closed on nothing feel
    nothing."""
    core, inp, _ = _core({"grip_sensing": True})
    o = _closing(core, inp)
    assert o["sensed_grip"] and o["grip"]
    core, inp, _ = _core({"grip_sensing": True})
    core.bias = np.array([-12.0, 0.0, 0.0])  # one jaw reads 12 N low
    o = _closing(core, inp)
    assert o["grip"] and not o["sensed_grip"]
    core, inp, _ = _core({"grip_sensing": True})
    inp["x_be"] = inp["x_be"] + np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])  # 30 cm off the bar
    o = _closing(core, inp)
    assert not o["sensed_grip"] and not o["grip"] and o["sensed_force"] < 1e-9
