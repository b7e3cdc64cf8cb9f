"""The vehicle and the arm in the realistic world (issue 29): thrusters weaker astern and dead
about zero; the plant drawn around the autopilot's design values, reproducible from the seed;
the arm's loads: the vehicle's static trim equal to the moment balance of its restoring moment
and the links' weight, no load at the trim configuration, the joints' torques and a stall over
their limit."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from models.arm import UNIT as ARM
from models.lib import girona500 as g500
from models.lib.arm5e import ARM5E, link_points
from models.lib.arm_loads import ArmLoads, Links
from models.lib.gnc import Rzyx
from models.vehicle import UNIT
from models.vehicle.core import MISMATCHED, plant_draw, thruster_response

P = g500.G500()
LINKS = Links(mass=(4.0, 6.0, 5.0, 6.0, 4.0), radius=(0.05, 0.045, 0.045, 0.04, 0.02))
TRIM = (0.0, 1.0723, 1.5269, 0.0)
REACH = (0.0, 0.3, 2.1, 0.0)  # the shoulder lowered: the weight's lever moved aft


def _inputs(u=(0.0,) * 5, **kw):
    out = {k: np.array(v, dtype=float) for k, v in UNIT.defaults("input").items()}
    out["thrust_cmd"] = np.array(u, dtype=float)
    out.update({k: np.asarray(v, float) for k, v in kw.items()})
    return out


def test_astern_thrust_is_its_ratio_of_ahead_and_the_dead_band_gives_none():
    u = np.array([0.6, -0.6, 0.03, -0.04, 0.2])
    eff = thruster_response(u, 0.7, 0.05)
    T = P.thrust(eff)
    np.testing.assert_allclose(T[1], -0.7 * P.thrust(np.array([0.6]))[0])
    assert T[0] == P.thrust(np.array([0.6]))[0] and T[2] == 0.0 and T[3] == 0.0
    np.testing.assert_array_equal(thruster_response(u, 1.0, 0.0), u)
    # in the vehicle: a steady astern surge at the ratio of the thrust, sqrt(0.7) of the speed
    speeds = []
    for ratio in (1.0, 0.7):
        c, _ = UNIT.make_core({"reverse_thrust_ratio": ratio})
        for k in range(3000):
            o = c.step(0.01 * k, 0.01, _inputs((-1.0, -1.0, 0.0, 0.0, 0.0)))
        speeds.append(o["nu"][0])
    assert speeds[0] < -0.5
    np.testing.assert_allclose(speeds[1] / speeds[0], math.sqrt(0.7), rtol=0.02)


def test_the_plant_s_draw_is_reproducible_from_the_seed_and_within_its_spread():
    a = plant_draw(0.2, np.random.default_rng([49, 3]))
    b = plant_draw(0.2, np.random.default_rng([49, 3]))
    assert all(np.array_equal(a[k], b[k]) for k in MISMATCHED)
    many = np.concatenate([plant_draw(0.2, np.random.default_rng([49, s]))["damping_quadratic"]
                           for s in range(500)])
    assert 0.8 <= many.min() and many.max() <= 1.2
    assert abs(many.std() - 0.4 / math.sqrt(12)) < 0.01  # uniform over +-20 %
    c, _ = UNIT.make_core({"plant_spread": 0.2, "seed": 3})
    np.testing.assert_allclose(c.p.damping_quadratic, np.multiply(P.damping_quadratic,
                                                                  a["damping_quadratic"]))
    np.testing.assert_allclose(c.p.thrust_coefficient,
                               P.thrust_coefficient * a["thrust_coefficient"])
    ideal, _ = UNIT.make_core()
    assert ideal.p == P and ideal.factors is None


def _settled_pitch(q, R=None):
    """The vehicle, its net buoyancy held by an equal external force, with the arm's load at
    ``q`` fed back each step: its pitch after 60 s."""
    loads = ArmLoads(ARM5E(), LINKS, TRIM)
    c, out = UNIT.make_core()
    hold = np.array([0.0, 0.0, P.buoyancy - P.weight])
    for k in range(6000):
        w = loads.wrench(q, Rzyx(*out["eta"][3:]), 0.01 if k else None)
        out = c.step(0.01 * k, 0.01, _inputs(force_ext=hold, arm_wrench=w))
    return out["eta"], loads


def test_the_vehicle_trims_where_its_restoring_moment_balances_the_arm_s_weight():
    """The pitch the vehicle settles at, the shoulder lowered, is the root of the moment balance
    about y: the restoring moment of its weight W at BG = 0.28 m (W BG = 385 N m/rad) and the
    links' weight moved from the trim configuration, both turning with the vehicle."""
    eta, loads = _settled_pitch(REACH)
    assert abs(P.weight * 0.28 - 384.6) < 0.1

    def balance(theta):
        R = Rzyx(0.0, theta, 0.0)
        return -g500.restoring(P, np.array([0, 0, 0, 0.0, theta, 0]))[4] + \
            float(loads.wrench(REACH, R, None)[4])
    theta = brentq(balance, -0.6, 0.6)
    assert abs(theta) > math.radians(3.0)  # the effect is there: several degrees
    assert abs(eta[4] - theta) < 2e-4
    assert abs(eta[3]) < 1e-6  # a symmetric arm (slew 0) leaves the roll alone


def test_at_the_trim_configuration_the_arm_puts_no_load_on_the_vehicle():
    loads = ArmLoads(ARM5E(), LINKS, TRIM)
    np.testing.assert_allclose(loads.wrench(TRIM, Rzyx(0.1, -0.2, 0.3), None), 0.0, atol=1e-12)


def test_a_moving_link_pushes_back_by_its_mass_and_the_water_s_and_drags():
    """The upper arm swung at a constant rate, then stopped: while it swings at constant rate
    the reaction is its drag and the centripetal push; starting and stopping it adds the
    inertia of its mass plus the water it carries (rho V)."""
    loads = ArmLoads(ARM5E(), LINKS, TRIM)
    dt, rate = 0.01, 0.3
    F = []
    for k in range(60):
        q = (0.0, 0.6 + rate * dt * min(k, 40), 1.5, 0.0)
        F.append(loads.wrench(q, np.eye(3), dt if k else None)[:3])
    F = np.array(F)
    assert np.linalg.norm(F[45:]) < 1e-9  # at rest: no motion load
    # the stop: the links beyond the shoulder decelerate; the impulse on the vehicle is their
    # momentum, mass plus added mass times velocity
    c0, c1 = loads.centres((0, 0.6 + rate * dt * 39, 1.5, 0)), loads.centres(
        (0, 0.6 + rate * dt * 40, 1.5, 0))
    p = sum(loads.inertia[i] * (c1[i] - c0[i]) / dt for i in range(5))
    np.testing.assert_allclose(F[41] * dt, p, rtol=1e-9)


def test_the_joints_torques_hold_the_links_weight_and_a_joint_over_its_limit_stalls():
    loads = ArmLoads(ARM5E(), LINKS, TRIM)
    tau = loads.joint_torques(TRIM)
    assert tau[0] == pytest.approx(0.0, abs=1e-9) and tau[3] == pytest.approx(0.0, abs=1e-9)
    # the shoulder holds every link beyond it: the net weights' lever about its axis
    folded = loads.joint_torques((0.0, 0.0, 0.0, 0.0))
    shoulder = link_points(ARM5E(), (0.0,) * 4)[1]  # its axis is horizontal (y) there
    lever = np.sum(loads.net[1:] * (loads.centres((0.0,) * 4)[1:, 0] - shoulder[0]))
    np.testing.assert_allclose(abs(folded[1]), abs(lever), rtol=1e-9)
    core, out = ARM.make_core({"loads": True, "joint_torque_max": (60.0, 20.0, 60.0, 8.0)})
    start = ARM.defaults("output", "local")
    start["q"] = np.array(REACH)
    out = core.reset(start, ARM.defaults("input"))
    assert abs(out["joint_torque"][1]) > 20.0
    inp = ARM.defaults("input")
    inp["q_cmd"] = np.array([0.2, 0.5, 1.2, 0.5])
    for k in range(100):
        out = core.step(0.01 * k, 0.01, inp)
    assert out["q"][1] == REACH[1]  # stalled
    assert out["q"][0] != 0.0 and out["q"][3] != 0.0  # the others move
    off, o = ARM.make_core()
    assert off.loads is None and not np.any(o["base_wrench"])


def test_random_pushes_come_at_their_rate_with_their_force_and_follow_the_seed():
    """A Poisson process of pushes: over 2000 s at 1/30 per second about 65 of them (within
    four standard deviations), each 150 N horizontal for 1 s; the same seed the same pushes;
    the vehicle moves off by the push's impulse."""
    c, _ = UNIT.make_core({"push_rate": 1 / 30, "push_force": 150.0, "seed": 5},
                          use_kernel=False)
    starts, pushes = 0, []
    was = False
    for k in range(20000):
        f = c.pushes.at(0.1 * k)
        on = bool(np.any(f))
        if on:
            np.testing.assert_allclose(np.linalg.norm(f), 150.0)
            assert f[2] == 0.0
        if on and not was:
            starts += 1
            pushes.append(f.copy())
        was = on
    expected = 2000 / 31  # a push of 1 s then an exponential wait of 30 s on average
    assert abs(starts - expected) < 4 * math.sqrt(expected)
    again, _ = UNIT.make_core({"push_rate": 1 / 30, "push_force": 150.0, "seed": 5})
    first = next(again.pushes.at(0.1 * k).copy() for k in range(20000)
                 if np.any(again.pushes.at(0.1 * k)))
    np.testing.assert_array_equal(first, pushes[0])
    # in the vehicle: a push of 150 N for 1 s from rest gives about its impulse in momentum
    c, out = UNIT.make_core({"push_rate": 10.0, "push_force": 150.0, "push_duration": 0.5,
                             "volume": P.mass / P.rho, "seed": 1})
    t0 = c.pushes.next
    for k in range(int(t0 / 0.01) + 60):
        out = c.step(0.01 * k, 0.01, _inputs())
    assert np.linalg.norm(out["nu"][:2]) > 0.1
