"""Turning the valve (issue 16): the valve's physics alone (angular momentum, breakaway,
Coulomb, end stops), the jaws' contact and their reaction, determinism, the coupling with the
vehicle on a jammed valve, the grip lost off the bar's plane, and the whole task: valve_turn
from 20 seeded start poses, valve_turn_pushed's safety watch, other handle angles and the
other turning direction."""
from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.sweeps import read_sweep
from orchestrator.results_reader import load_trace
from models.lib import arm5e, valve_task
from models.autopilot import UNIT as AUTOPILOT
from models.lib.girona500 import G500, restoring
from models.lib.valve import Valve, ValvePhysics, half_gap
from models.valve import UNIT as VALVE
from models.vehicle import UNIT as VEHICLE
from orchestrator.api import run
from orchestrator.sweep import load_sweep, run_sweep

JAWS = valve_task.Jaws()
FREE = dict(end_stops=0.0)
OPEN, CLOSED = 1.337696, -0.05816


def _alone(**kw):
    return ValvePhysics(Valve(**kw), JAWS, 0.0)


def test_without_friction_the_angular_momentum_after_an_impulse_stays_constant():
    ph = _alone(breakaway_torque=0.0, coulomb_torque=0.0, **FREE)
    ph.apply_torque_impulse(2e-3)  # N m s: 2 rad/s on 1e-3 kg m2
    L0 = ph.v.inertia * ph.bar.angular_velocity
    worst = 0.0
    for _ in range(100):  # 10 s in 0.1 s steps
        ph.step_alone(0.1)
        worst = max(worst, abs(ph.v.inertia * ph.rate - L0) / abs(L0))
    print(f"largest relative change of the angular momentum over 10 s: {worst:.2e}")
    assert worst <= 1e-6
    assert ph.angle == pytest.approx(20.0, rel=1e-6)  # 2 rad/s for 10 s


@pytest.mark.parametrize("fraction", [0.5, 0.95])
def test_a_torque_below_the_breakaway_leaves_the_handle_within_a_tenth_of_a_degree(fraction):
    ph = _alone(**FREE)
    ph.step_alone(5.0, torque=fraction * ph.v.breakaway_torque)
    print(f"{fraction} of the breakaway for 5 s: {math.degrees(ph.angle):.2e} deg")
    assert abs(math.degrees(ph.angle)) <= 0.1


@pytest.mark.parametrize("applied", [2.3, 4.1, -3.7])
def test_above_the_breakaway_the_acceleration_is_applied_minus_coulomb_over_inertia(applied):
    ph = _alone(**FREE)
    ph.step_alone(0.01, torque=applied)  # broken away
    w0 = ph.rate
    ph.step_alone(0.5, torque=applied)
    alpha = (ph.rate - w0) / 0.5
    v = ph.v
    expected = (applied - math.copysign(v.coulomb_torque, applied)) / v.inertia
    print(f"applied {applied} N m: {alpha:.4f} rad/s2, expected {expected:.4f} (relative "
          f"error {abs(alpha / expected - 1):.1e})")
    assert alpha == pytest.approx(expected, rel=0.02)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_the_end_stops_hold_a_quarter_turn_from_the_start(direction):
    a0 = 0.3
    ph = ValvePhysics(Valve(direction=direction), JAWS, a0)
    ph.step_alone(3.0, torque=4.0 * direction)  # past the breakaway, onto the stop
    assert direction * (ph.angle - a0) == pytest.approx(math.pi / 2, abs=math.radians(0.5))
    ph.step_alone(3.0, torque=-4.0 * direction)  # back onto the start
    assert ph.angle == pytest.approx(a0, abs=math.radians(0.5))


def test_bad_valve_parameters_are_refused_by_name():
    with pytest.raises(ValueError, match="direction must be"):
        Valve.from_params({"direction": 0.5})
    with pytest.raises(ValueError, match="coulomb_torque must not exceed"):
        Valve.from_params({"coulomb_torque": 2.0, "breakaway_torque": 1.0})


def _close(ph, p=(0.0, 0.0), phi=0.0, seconds=3.0):
    """Open jaws at p close over 2 s (the arm's jaw stroke), then rest: the last step."""
    opening, r = OPEN, None
    for k in range(int(round(seconds / 0.01))):
        opening = max(CLOSED, opening - (OPEN - CLOSED) / 2.0 * 0.01)
        r = ph.step(0.01, p, phi, half_gap(ph.v, JAWS, opening), True)
    return r


def test_closed_jaws_squeeze_the_bar_with_the_grip_force_and_centre_on_it():
    v = Valve()
    for lateral in (0.0, 0.006, -0.012):  # the bar off the jaws' middle: the arm gives
        ph = ValvePhysics(v, JAWS, 0.0)
        r = _close(ph, p=(0.004, lateral))
        assert r["both"]
        f = r["contact"]
        if lateral == 0.0:
            assert f[0] == pytest.approx(v.grip_force, rel=0.02)
            assert f[1] == pytest.approx(v.grip_force, rel=0.02)
        # the palm's spring takes the difference; the vehicle feels it
        assert abs(f[0] - f[1]) == pytest.approx(abs(r["force"][1]), rel=0.02, abs=0.05)
        assert abs(math.degrees(ph.angle)) <= 0.1  # the squeeze does not turn it


def test_the_jaws_turn_the_handle_and_the_gripper_feels_the_torque_it_takes():
    ph = ValvePhysics(Valve(), JAWS, 0.0)
    _close(ph)
    phi, torques = 0.0, []
    for k in range(1000):  # 0.2 rad/s for 10 s: past the quarter turn
        phi = min(math.pi / 2 + 0.09, phi + 0.002)
        r = ph.step(0.01, (0.0, 0.0), phi, half_gap(ph.v, JAWS, CLOSED), True)
        torques.append((r["bar_torque"], r["torque"]))
    t = np.array(torques)
    assert ph.angle == pytest.approx(math.pi / 2, abs=1e-6)  # on its stop
    # the torque on the bar and the one on the gripper balance (averaged over each step)
    assert np.max(np.abs(t[:, 0] + t[:, 1])) <= 0.05 * np.max(np.abs(t[:, 0])) + 1e-3
    # while it turns, the jaws' torque is the valve's friction: at most the breakaway
    turning = t[100:700, 0]
    assert ph.v.coulomb_torque * 0.9 <= np.median(turning) <= ph.v.breakaway_torque * 1.05


def _valve_core(params, eta0, x_be):
    inputs = {"eta": eta0, "x_be": x_be, "gripper": OPEN,
              "panel_pose": valve_task.panel_at_grasp(eta0, x_be, (0.0, -0.125, 0.11)),
              "handle_angle_start": np.zeros(4)}
    core, _ = VALVE.make_core(params, inputs)
    return core, dict(VALVE.defaults("input"), **inputs)


def _grasped_roll(roll):
    x = np.array(arm5e.grasp_pose(arm5e.ARM5E(), valve_task.CARRY_Q))
    x[3] += roll
    return x


def test_a_jammed_valve_held_for_10_s_couples_stably_with_the_vehicle():
    """The jaws close on a jammed handle (breakaway 1000 N m), the wrist wound 10 deg against
    it; the vehicle, holding station on its autopilot, feels the reaction at its 0.01 s step
    for 10 s: the handle does not move, the vehicle rolls to the static balance of the
    reaction against its restoring moment, and nothing oscillates more at the end than at the
    start."""
    eta0 = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    core, vin = _valve_core({"breakaway_torque": 1000.0, "coulomb_torque": 1000.0}, eta0,
                            _grasped_roll(0.0))
    veh, vo = VEHICLE.make_core({}, use_kernel=False)
    vo = veh.reset({"eta": eta0, "nu": np.zeros(6), "thrust": np.zeros(5)},
                   VEHICLE.defaults("input"))
    ap, _ = AUTOPILOT.make_core()
    ain = AUTOPILOT.defaults("input")
    ain.update(mode=2, eta_d=np.array([0.0, 0.0, 0.5, 0.0]), eta=eta0.copy(), nu=np.zeros(6))
    ao = ap.reset({}, ain)
    vehin = VEHICLE.defaults("input")
    for k in range(300):  # close the jaws (3 s)
        vin["gripper"] = max(CLOSED, OPEN - k * 0.01 * (OPEN - CLOSED) / 2)
        core.step(k * 0.01, 0.01, vin)
    vin["x_be"] = _grasped_roll(math.radians(10.0))
    rolls, rates, torques, grips = [], [], [], []
    for k in range(1000):
        t = 3.0 + k * 0.01
        vin["eta"] = vo["eta"].copy()
        out = core.step(t, 0.01, vin)
        vehin["contact_force"] = out["reaction_force"]
        vehin["contact_torque"] = out["reaction_torque"]
        vehin["thrust_cmd"] = ao["thrust_cmd"].copy()
        vo = veh.step(t, 0.01, vehin)
        if k % 5 == 4:
            ain["eta"], ain["nu"] = vo["eta"].copy(), vo["nu"].copy()
            ao = ap.step(t, 0.05, ain)
        rolls.append(vo["eta"][3])
        rates.append(float(np.linalg.norm(vo["nu"])))
        torques.append(out["contact_torque"])
        grips.append(out["grip"])
    assert all(grips) and abs(out["handle_angle"]) <= math.radians(0.1)
    tq = float(np.mean(torques[-100:]))
    assert tq >= 1.0  # the wrist's wind-up holds the jammed handle with over 1 N m
    # the static balance of the roll: the reaction's torque about the stem against the
    # restoring moment (about W BG) and the arm's compliance on the lever from the roll axis
    # to the grasp point (the vehicle rolling moves the jaws across the bar)
    p = G500()
    d = 1e-6
    k_roll = (restoring(p, [0, 0, 0, d, 0, 0])[3] - restoring(p, [0, 0, 0, -d, 0, 0])[3]) \
        / (2 * d)
    x_be = _grasped_roll(0.0)
    k_arm = Valve().arm_stiffness * (x_be[1] ** 2 + x_be[2] ** 2)
    balance = -tq / (k_roll + k_arm)
    first, last = np.ptp(rolls[100:300]), np.ptp(rolls[-200:])
    print(f"jammed: {tq:.2f} N m held; roll stiffness {k_roll:.0f} + {k_arm:.0f} N m/rad; "
          f"final roll {math.degrees(rolls[-1]):.4f} deg (static balance "
          f"{math.degrees(balance):.4f});"
          f" roll swing over 1 to 3 s {math.degrees(first):.4f} deg, over the last 2 s "
          f"{math.degrees(last):.4f} deg; final speed {rates[-1]:.1e}")
    assert last <= first
    assert rates[-1] <= 1e-3
    assert 350.0 <= k_roll <= 420.0  # W BG, about 385 N m/rad (the issue)
    assert rolls[-1] == pytest.approx(balance, rel=0.4)


def test_the_grip_is_lost_when_the_grasp_point_leaves_the_bars_plane():
    eta0 = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    x_be = _grasped_roll(0.0)
    core, vin = _valve_core({}, eta0, x_be)
    for k in range(300):
        vin["gripper"] = max(CLOSED, OPEN - k * 0.01 * (OPEN - CLOSED) / 2)
        out = core.step(k * 0.01, 0.01, vin)
    assert out["grip"] and out["in_plane"]
    for k in range(100):  # back along the stem at 5 cm/s
        vin["x_be"] = x_be.copy()
        vin["x_be"][0] -= 0.0005 * (k + 1)
        out = core.step(3.0 + k * 0.01, 0.01, vin)
        if not out["in_plane"]:
            break
    assert out["depth"] == pytest.approx(-JAWS.jaw_depth / 2, abs=0.001)
    assert not out["grip"] and out["contact_force"] == 0.0
    assert out["slips"] == 1  # the bar out of the closed jaws


def test_the_grip_is_lost_when_the_approach_axis_tilts_past_its_limit():
    eta0 = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    core, vin = _valve_core({}, eta0, _grasped_roll(0.0))
    for k in range(300):
        vin["gripper"] = max(CLOSED, OPEN - k * 0.01 * (OPEN - CLOSED) / 2)
        out = core.step(k * 0.01, 0.01, vin)
    assert out["grip"]
    # the vehicle pitches about the grasp point (the arm held): the approach axis tilts
    x_be0 = _grasped_roll(0.0)
    T_WG = valve_task.grasp_in_world(eta0, x_be0)
    for k in range(1, 200):
        pitch = math.radians(0.25 * k)
        eta = eta0.copy()
        eta[4] = pitch
        # keep the grasp point where it was: move the vehicle's origin about it
        R = arm5e.pose_matrix([0, 0, 0, 0, pitch, 0])[:3, :3]
        eta[:3] = T_WG[:3, 3] - R @ x_be0[:3]
        vin["eta"] = eta
        out = core.step(3.0 + k * 0.01, 0.01, vin)
        if not out["in_plane"]:
            break
    assert out["tilt"] == pytest.approx(JAWS.approach_tolerance, abs=math.radians(0.3))
    assert abs(out["depth"]) < 0.005 and not out["grip"]


def test_the_valve_core_is_deterministic_bit_for_bit():
    def once():
        eta0 = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
        core, vin = _valve_core({}, eta0, _grasped_roll(0.0))
        rows = []
        for k in range(800):
            vin["gripper"] = max(CLOSED, OPEN - k * 0.01 * (OPEN - CLOSED) / 2)
            if k >= 300:
                vin["x_be"] = _grasped_roll(min(1.66, 0.004 * (k - 300)))
            out = core.step(k * 0.01, 0.01, vin)
            rows.append([out["handle_angle"], out["contact_force"], out["contact_torque"],
                         *out["reaction_force"], *out["reaction_torque"]])
        return np.array(rows)
    a, b = once(), once()
    assert np.array_equal(a, b)
    assert math.degrees(a[-1, 0]) == pytest.approx(90.0, abs=0.01)


# ---------------------------------------------------------------------------- the whole task
@pytest.fixture(scope="module")
def pushed(shared_run):
    r = shared_run("valve_turn_pushed")
    return r, load_trace(r.out)


def test_the_valve_figure_draws_a_turn_and_names_what_another_run_lacks(pushed, tmp_path):
    from analysis.valve import main, plot_turn
    r, _ = pushed
    fig = plot_turn(r.out)
    assert len(fig.axes) == 5  # four panels and the roll's twin axis
    assert main([str(r.out), "--out", str(tmp_path / "turn.png")]) == 0
    assert (tmp_path / "turn.png").stat().st_size > 20_000
    other = run("two_mass", tmp_path / "two_mass")
    with pytest.raises(ValueError, match="lacks valve.handle_angle"):
        plot_turn(other.out)


def test_valve_turn_pushed_opens_in_time_lets_go_and_completes(pushed):
    r, tr = pushed
    m = r.metrics
    t = tr["time"]
    limit = 80.0  # the controller's force_limit
    force = tr["valve.contact_force"]
    cross = int(np.flatnonzero(force > limit)[0])
    opened = cross + int(np.flatnonzero(tr["controller.gripper_cmd"][cross:] > 1.0)[0])
    # the bar out of the jaws for good: the first sample after which the grip stays off for
    # 0.5 s (as the jaws open, a contact can come and go for a step)
    grip = tr["valve.grip"][cross:] > 0.5
    held = np.convolve(grip, np.ones(50), "full")[49:]  # grips among this sample and 49 next
    out = cross + int(np.flatnonzero(held[:len(grip)] == 0)[0])
    # (an open jaw can touch the bar again as the pushed vehicle swings: printed, no test)
    touch = tr["valve.contact_force"][cross:] > 0.0
    near = np.convolve(touch, np.ones(50), "full")[49:][:len(touch)]
    free = cross + int(np.flatnonzero(near == 0)[0])
    t_open, t_out, t_free = t[opened] - t[cross], t[out] - t[cross], t[free] - t[cross]
    print(f"limit crossed at {t[cross]:.2f} s; open command after {t_open:.2f} s, the bar out "
          f"of the jaws after {t_out:.2f} s, no jaw touching it after {t_free:.2f} s; largest "
          f"contact force {m['max_contact_force_n']:.1f} N; retries {m['retries']}; the valve "
          f"at {m['final_valve_angle_deg']:.2f} deg")
    assert 52.0 <= t[cross] <= 53.0  # the push's, in the turn
    assert t_open <= 0.1 and t_out <= 0.5
    assert m["max_contact_force_n"] <= 1.5 * limit
    assert m["complete"] == 1.0 and m["turned"] == 1.0 and m["retries"] >= 1
    assert abs(m["final_valve_angle_deg"] - 90.0) <= 5.0


@pytest.mark.slow
def test_valve_turn_from_20_seeded_start_poses(tmp_path):
    sw = load_sweep("valve_turn_starts")
    run_sweep(sw, tmp_path / "sweep", workers=2)
    rows = read_sweep(tmp_path / "sweep")
    assert len(rows) == 20
    ok = [r for r in rows if r["turned"] == 1.0 and r["complete"] == 1.0
          and abs(r["final_valve_angle_deg"] - 90.0) <= 5.0]
    seen = [r["seen_angle_error_deg"] for r in ok]
    force = [r["max_contact_force_n"] for r in rows]
    print(f"valve_turn, 20 start poses: {len(ok)} turned and at the viewing pose; the "
          f"camera's angle within {max(seen):.2f} deg of the truth (median "
          f"{np.median(seen):.2f}); contact force at most {max(force):.1f} N; retries "
          f"{sum(r['retries'] for r in rows):.0f}; done in "
          f"{min(r['time_to_done_s'] for r in ok):.1f} to "
          f"{max(r['time_to_done_s'] for r in ok):.1f} s")
    assert len(ok) >= 19
    assert max(seen) <= 3.0
    # the viewing pose: the vehicle 3 m behind the valve, the camera 2.55 m from the panel
    assert all(r["view_distance_m"] >= 2.95 for r in ok)
    assert all(r["verified"] == 1.0 for r in ok)


GEOMETRIC = ('vision.mode="geometric"',)


@pytest.mark.parametrize("case", ["angle_80_deg", "the_other_way"])
def test_other_handle_angles_and_the_other_turning_direction(tmp_path, case):
    """A handle at 80 deg (its grasp roll is chosen so that the quarter turn fits in the wrist's
    limits) and a valve turning the other way (direction -1, turn_angle -90 deg)."""
    sets = {"angle_80_deg": ("panel.handle_angle_0=[0.0, 1.3963, 0.0, 0.0]",),
            "the_other_way": ("valve.direction=-1.0", "controller.turn_angle=-1.5707963")}[case]
    r = run("valve_turn", tmp_path / case, sets=GEOMETRIC + sets)
    m = r.metrics
    tr = load_trace(tmp_path / case)
    want = -90.0 if case == "the_other_way" else 90.0
    print(f"{case}: turned {m['final_valve_angle_deg']:.2f} deg, retries {m['retries']}, "
          f"wrist roll {np.degrees(tr['arm.q[4]'].min()):.1f} to "
          f"{np.degrees(tr['arm.q[4]'].max()):.1f} deg")
    assert m["complete"] == 1.0 and m["turned"] == 1.0 and m["verified"] == 1.0
    assert abs(m["final_valve_angle_deg"] - want) <= 5.0
    assert np.abs(tr["arm.q[4]"]).max() <= math.pi - 0.15  # inside the limits throughout
    turning = tr["controller.grasp_state"] == 4
    q4 = tr["arm.q[4]"][turning]
    if case == "angle_80_deg":  # grasped at -100 deg (not 80: +90 would pass the limit)
        assert math.degrees(q4[0]) == pytest.approx(-100.0, abs=8.0)
        assert math.degrees(q4[-1]) == pytest.approx(-5.0, abs=8.0)
    else:  # from about 0 down by the turn
        assert math.degrees(q4[-1] - q4[0]) == pytest.approx(-95.0, abs=8.0)


def test_the_valve_fmu_matches_its_core_bit_for_bit(unit_fmus, tmp_path):
    """The valve FMU (fmpy's FMU2Slave, the same inputs each step) and its core give the same
    handle angle, contact force and reaction, bit for bit, through a grasp and a turn."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    fmu = unit_fmus["valve"]
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    where = extract(str(fmu), unzipdir=str(tmp_path / "valve"))
    s = FMU2Slave(guid=md.guid, unzipDirectory=where,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="valve")
    eta0 = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    core, vin = _valve_core({}, eta0, _grasped_roll(0.0))

    def put(inputs):
        names, values = [], []
        for k in ("eta", "x_be", "panel_pose", "handle_angle_start"):
            v = np.asarray(inputs[k], float)
            names += [f"{k}[{i + 1}]" for i in range(len(v))]
            values += [float(x) for x in v]
        names.append("gripper")
        values.append(float(inputs["gripper"]))
        s.setReal([vr[n] for n in names], values)

    outs = ["handle_angle", "contact_force", "contact_torque", *(f"reaction_force[{i}]"
            for i in (1, 2, 3)), *(f"reaction_torque[{i}]" for i in (1, 2, 3))]
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    put(vin)
    s.exitInitializationMode()
    worst = 0.0
    for k in range(700):
        vin["gripper"] = max(CLOSED, OPEN - k * 0.01 * (OPEN - CLOSED) / 2)
        if k >= 300:
            vin["x_be"] = _grasped_roll(min(1.66, 0.004 * (k - 300)))
        put(vin)
        s.doStep(currentCommunicationPoint=k * 0.01, communicationStepSize=0.01)
        o = core.step(k * 0.01, 0.01, vin)
        got = s.getReal([vr[n] for n in outs])
        want = [o["handle_angle"], o["contact_force"], o["contact_torque"],
                *o["reaction_force"], *o["reaction_torque"]]
        worst = max(worst, max(abs(a - b) for a, b in zip(got, want)))
        assert got == want, f"step {k}"
    s.terminate()
    s.freeInstance()
    assert math.degrees(o["handle_angle"]) > 80.0 and worst == 0.0
