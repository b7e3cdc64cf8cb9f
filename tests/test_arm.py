"""The arm unit: servo rate limits and first-order response, limits, gripper stroke, X_BE; and
the reach system (vehicle + autopilot + arm + reach) through its FMUs."""
import json
import math

import numpy as np
import pytest

from orchestrator.results_reader import load_trace
from models.lib import arm5e
from models.arm import UNIT
from orchestrator.api import run

P = arm5e.ARM5E()


def core(q0=(0.0, 0.5, 1.0, 0.0), jaw0=0.0):
    c, _ = UNIT.make_core()
    start = UNIT.defaults("output", "local")
    start["q"], start["gripper"] = np.array(q0), jaw0
    return c, c.reset(start, UNIT.defaults("input"))


def test_a_large_step_moves_each_joint_at_its_rate_limit():
    c, _ = core()
    cmd = {"q_cmd": np.array([-1.0, 1.5, 2.0, 2.0]), "gripper_cmd": 0.0}
    q = [c.step(k * 0.01, 0.01, cmd)["q"] for k in range(100)]
    np.testing.assert_allclose(q[-1] - [0.0, 0.5, 1.0, 0.0], -np.array([1, -1, -1, -1]) *
                               np.array(P.rate_max) * 1.0, atol=1e-12)


def test_a_small_step_follows_the_first_order_response_exactly():
    c, _ = core()
    dq0 = 0.01  # (q_c - q) / tau = 0.1 rad/s < 0.3 rad/s: never rate limited
    cmd = {"q_cmd": np.array([0.0, 0.5 + dq0, 1.0, 0.0]), "gripper_cmd": 0.0}
    out = [c.step(k * 0.01, 0.01, cmd) for k in range(50)]
    t = np.arange(1, 51) * 0.01
    q2 = np.array([o["q"][1] for o in out])
    np.testing.assert_allclose(q2, 0.5 + dq0 * (1 - np.exp(-t / P.servo_time_constant)),
                               atol=1e-15)
    np.testing.assert_allclose(out[0]["q_dot"][1], (q2[0] - 0.5) / 0.01, rtol=1e-12)


def test_commands_beyond_the_limits_are_clamped_and_the_gripper_strokes_in_2_s():
    c, _ = core(jaw0=P.jaw_min)
    cmd = {"q_cmd": np.array([5.0, -5.0, 9.0, -9.0]), "gripper_cmd": 10.0}
    for k in range(2000):
        out = c.step(k * 0.01, 0.01, cmd)
        if k == 99:
            assert out["gripper"] == pytest.approx(P.jaw_min + (P.jaw_max - P.jaw_min) / 2)
        if k == 199:
            assert out["gripper"] == pytest.approx(P.jaw_max)
    np.testing.assert_allclose(out["q"], [P.q_max[0], P.q_min[1], P.q_max[2], P.q_min[3]],
                               atol=1e-15)
    assert P.within_limits(out["q"], tol=0.0)
    np.testing.assert_allclose(out["x_be"], arm5e.grasp_pose(P, out["q"]))


def test_x_be_is_the_forward_kinematics_of_the_joints():
    c, out = core(q0=(-0.4, 1.1, 1.7, 0.6))
    T = arm5e.pose_matrix(out["x_be"])
    np.testing.assert_allclose(T, arm5e.grasp_frame(arm5e.fk(P, [-0.4, 1.1, 1.7, 0.6])),
                               atol=1e-12)


def test_the_grasp_frame_points_ahead_and_rolls_with_the_wrist():
    """Gripper straight ahead (q2 + q3 = 2.6): G is the vehicle frame's orientation to 2 mrad,
    its x axis the DH roll axis, and turning the wrist by a is G's roll a."""
    for a in (0.0, 0.4, -1.0):
        G = arm5e.grasp_frame(arm5e.fk(P, [0.0, 1.0723, 1.5269, a]))
        T4 = arm5e.fk(P, [0.0, 1.0723, 1.5269, a])
        np.testing.assert_allclose(G[:3, 0], T4[:3, 2], atol=1e-15)
        roll, pitch, yaw = arm5e.pose_vector(G)[3:]
        assert abs(roll - a) < 3e-3 and abs(pitch) < 3e-3 and abs(yaw) < 3e-3


def test_arm_fmu_matches_its_core_bit_for_bit(write, tmp_path):
    write("system.toml", """
        [master]
        base_step = 0.01
        [units.arm]
        fmu = "arm"
        start = { "q[2]" = 0.5, "q[3]" = 1.0 }
    """)
    sc = write("scenario.toml", """
        system = "system.toml"
        duration = 3.0
        [set]
        "arm.q_cmd" = [-0.6, 1.2, 1.05, 1.0]
        "arm.gripper_cmd" = 0.7
        [record]
        signals = ["arm.q", "arm.x_be", "arm.gripper"]
    """)
    run(sc, out=tmp_path / "out")
    tr = load_trace(tmp_path / "out")
    c, out = core(q0=(0.0, 0.5, 1.0, 0.0))
    rows = [np.concatenate([out["q"], out["x_be"], [out["gripper"]]])]
    cmd = {"q_cmd": np.array([-0.6, 1.2, 1.05, 1.0]), "gripper_cmd": 0.7}
    for k in range(300):
        o = c.step(k * 0.01, 0.01, cmd)
        rows.append(np.concatenate([o["q"], o["x_be"], [o["gripper"]]]))
    rows = np.array(rows)
    names = [f"arm.q[{i}]" for i in range(1, 5)] + [f"arm.x_be[{i}]" for i in range(1, 7)] \
        + ["arm.gripper"]
    for j, n in enumerate(names):
        np.testing.assert_array_equal(tr[n], rows[:, j], err_msg=n)


# ----------------------------------------------------------------------------- system test
def test_a_target_20_cm_beyond_reach_is_reached_through_the_vehicle_fallback(tmp_path):
    res = run("reach_beyond", out=tmp_path / "rb")
    assert res.status == "completed"
    tr = load_trace(tmp_path / "rb")
    m = json.loads((tmp_path / "rb" / "metrics.json").read_text())
    t, branch = tr["time"], tr["reach.branch"]
    # 20 cm beyond reach: the arm's IK has no solution at the start
    target = np.array([1.218, 0.0, 0.8])
    assert not arm5e.ik_position(P, target)
    assert max(x for x in np.arange(0.6, 1.2, 1e-3) if arm5e.ik_position(P, (x, 0, 0.8))) \
        == pytest.approx(1.018, abs=1.5e-3)
    assert branch[0] == 1 and branch[-1] == 0
    switches = np.flatnonzero(np.diff(branch) != 0)
    assert len(switches) == 1  # vehicle fallback, then the arm alone: no chattering
    assert 0.5 < t[switches[0] + 1] < 10.0
    # the grasp point in the world, from the vehicle's pose and the arm's X_BE (not from reach)
    ee = []
    for k in range(len(t)):
        eta = [tr[f"vehicle.eta[{i}]"][k] for i in range(1, 7)]
        x_be = [tr[f"arm.x_be[{i}]"][k] for i in range(1, 7)]
        ee.append((arm5e.pose_matrix(eta) @ arm5e.pose_matrix(x_be))[:3, 3])
    err = np.linalg.norm(np.array(ee) - target, axis=1)
    # reach reports what it saw when it last stepped (20 Hz); at rest the two agree
    assert abs(err[-1] - tr["reach.ee_error"][-1]) < 1e-6
    within = np.flatnonzero(err > 0.01)
    t_in = t[within[-1] + 1]
    assert t_in < 15.0, t_in
    assert err[-1] < 0.01 and m["final_ee_error_m"] < 0.01
    assert tr["vehicle.eta[1]"][-1] > 0.15  # the vehicle did move toward the target
    assert m["time_to_1cm_s"] == pytest.approx(t_in, abs=0.051)


def test_reach_fmu_matches_its_core_bit_for_bit(write, tmp_path):
    """The reach unit alone, its inputs held: the FMU's outputs equal the core's."""
    from models.reach import UNIT as REACH
    eta = [0.3, -0.2, 1.0, 0.02, -0.03, 0.4]
    q = [-0.1, 1.1, 1.8, 0.2]
    write("system.toml", """
        [master]
        base_step = 0.05
        [units.reach]
        fmu = "reach"
    """)
    for name, target in (("arm", None), ("vehicle", [2.5, 0.5, 1.6, 0.0, 0.0, 0.3])):
        if target is None:  # a target the arm reaches from where it is
            T = arm5e.pose_matrix(eta) @ arm5e.fk(P, [-0.2, 1.2, 1.6, 0.0])
            target = [*T[:3, 3], 0.0, 0.0, 0.0]
        sc = write(f"{name}.toml", f"""
            system = "system.toml"
            duration = 0.5
            [set]
            "reach.eta" = {eta}
            "reach.q" = {q}
            "reach.ee_target" = {list(map(float, target))}
            [record]
            signals = ["reach.*"]
        """)
        run(sc, out=tmp_path / name)
        tr = load_trace(tmp_path / name)
        c, _ = REACH.make_core()
        inp = {**REACH.defaults("input"), "eta": np.array(eta), "q": np.array(q),
               "ee_target": np.array(target), "ee_velocity": np.zeros(3)}
        outs = [c.reset({}, inp)] + [c.step(k * 0.05, 0.05, inp) for k in range(10)]
        for key in ("q_cmd", "nu_d", "residual"):
            for i in range(len(outs[0][key])):
                np.testing.assert_array_equal(tr[f"reach.{key}[{i + 1}]"],
                                              [o[key][i] for o in outs], err_msg=key)
        np.testing.assert_array_equal(tr["reach.branch"], [o["branch"] for o in outs])
        assert tr["reach.branch"][-1] == (0 if name == "arm" else 1)


def _directions():
    import itertools
    d = np.array([v for v in itertools.product((-1, 0, 1), repeat=3) if any(v)], dtype=float)
    return d / np.linalg.norm(d, axis=1)[:, None]


CASES = [(1.5, d) for d in _directions()] + [(0.5, d) for d in _directions()[::5]] + \
    [(3.0, d) for d in _directions()[::6]]


@pytest.mark.slow
def test_the_fig6_command_reaches_targets_in_every_direction_around_the_arm(tmp_path):
    """26 directions around the arm's base at 1.5 m (and some at 0.5 m and 3 m), through the
    FMUs: each reached within 1 cm and handed to the arm within distance / v_max + 15 s (the
    distance from the grasp point at the start), with one switch at most. Along the residual
    alone, targets to the side and behind stalled millimetres short on the vehicle branch."""
    from orchestrator.sweep import run_batch
    base = np.array(P.mount_position)
    q0 = np.zeros(4)
    late, jobs, deadlines = [], [], []
    for i, (r, d) in enumerate(CASES):
        target = base + r * d
        dist = float(np.linalg.norm(target - arm5e.fk(P, q0)[:3, 3]))
        deadlines.append(dist / 0.15 + 15.0)
        jobs.append(("reach_beyond", ["reach.ee_target=[{}, {}, {}, 0.0, 0.0, 0.0]".format(
            *target), f"duration={round(deadlines[-1] + 10.0, 1)}"], tmp_path / f"r{i}_{r}"))
    for (r, d), (_, _, out), deadline, (status, _) in zip(CASES, jobs, deadlines,
                                                          run_batch(jobs, workers=2)):
        assert status == "completed"
        tr = load_trace(out)
        branch = tr["reach.branch"]
        switches = np.flatnonzero(np.diff(branch) != 0)
        handed = tr["time"][switches[0] + 1] if len(switches) else (0.0 if branch[0] == 0
                                                                    else np.inf)
        ok = (tr["reach.ee_error"][-1] < 0.01 and len(switches) <= 1 and branch[-1] == 0
              and handed <= deadline)
        late.append((ok, r, np.round(d, 2).tolist(), handed, deadline,
                     tr["reach.ee_error"][-1]))
    assert all(x[0] for x in late), [x for x in late if not x[0]]


def test_on_the_arm_branch_the_held_pose_drifts_the_target_to_the_centre():
    """centre_gain > 0: while the arm does the work, the pose the autopilot holds moves at
    centre_gain (target - centre) in the vehicle's horizontal frame, at most centre_speed, and
    turns toward the target's heading at most centre_rate; 0 (the default, the paper) holds it
    still."""
    from models.reach import UNIT as REACH
    eta = np.array([1.0, 2.0, 0.5, 0.0, 0.0, 0.3])
    q = np.array([0.0, 1.0723, 1.5269, 0.0])
    T = arm5e.pose_matrix(eta) @ arm5e.grasp_frame(arm5e.fk(P, [0.1, 1.3, 1.3, 0.0]))
    inp = {**REACH.defaults("input"), "eta": eta, "q": q,
           "ee_target": np.array([*T[:3, 3], 0.0, 0.0, 0.0]), "ee_velocity": np.zeros(3)}
    for gain, speed in ((0.0, 0.05), (0.5, 0.05), (0.5, 1.0)):
        c, o = REACH.make_core({"centre_gain": gain, "centre_speed": speed}, inp)
        assert o["branch"] == 0
        held = o["eta_d"].copy()
        o = c.step(0.0, 0.05, inp)
        pos_b = arm5e.pose_matrix(eta)[:3, :3].T @ (T[:3, 3] - eta[:3])
        v = gain * (pos_b - np.array([0.806, 0.0, 0.998]))
        if np.linalg.norm(v) > speed:
            v *= speed / np.linalg.norm(v)
        Rz = arm5e.pose_matrix([0, 0, 0, 0, 0, eta[5]])[:3, :3]
        np.testing.assert_allclose(o["eta_d"][:3] - held[:3], Rz @ v * 0.05, atol=1e-15)
        # and the vehicle turns toward the target's heading (0 here), at most centre_rate
        turn = max(-0.05, min(0.05, gain * (0.0 - eta[5])))
        assert o["eta_d"][3] - held[3] == pytest.approx(turn * 0.05, abs=1e-15)
