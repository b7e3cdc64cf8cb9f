"""The valve task (issue 12): the grasp judgement, the pilot and controller units, the default
demonstrations and skill, the open-loop rollout, and closed-loop grasps through the FMUs."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from orchestrator.results_reader import load_trace
from models.controller import UNIT as CONTROLLER
from models.controller.core import DMP_STATES, ControllerCore, GraspState, load_skill
from models.lib import arm5e, demos, valve_task
from models.lib.arm5e import pose_matrix, pose_vector
from models.panel import UNIT as PANEL
from models.pilot import UNIT as PILOT
from models.pilot.core import Leg
from orchestrator.api import run
from valvetask.recording import valve_transform

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "models" / "controller"
T_WV = valve_transform([])
REPRODUCTION_SEEDS = range(100, 110)  # start poses no demonstration used (those are 0 to 4)


def _eta_set(eta) -> str:
    return "vehicle.eta=[" + ", ".join(repr(float(v)) for v in eta) + "]"


def _xyz(tr, name):
    return np.column_stack([tr[f"{name}[{i}]"] for i in (1, 2, 3)])


# ------------------------------------------------------------------------ the grasp judgement
def _T(x, y, z, roll=0.0, pitch=0.0, yaw=0.0):
    return pose_matrix([x, y, z, roll, pitch, yaw])


def test_the_jaws_hold_the_bar_only_across_it_within_their_play():
    jaws = valve_task.Jaws()
    play = jaws.jaw_half_opening - jaws.bar_radius  # 28.7 mm
    holds = lambda T: valve_task.holds(jaws, valve_task.grasp_geometry(T))  # noqa: E731
    assert holds(_T(0, 0, 0))
    assert holds(_T(0, 0, play - 1e-4)) and not holds(_T(0, 0, play + 1e-4))  # across the jaws
    assert holds(_T(0.019, 0, 0)) and not holds(_T(0.021, 0, 0))  # the jaws' depth: 4 cm
    assert holds(_T(0, 0.049, 0)) and not holds(_T(0, 0.051, 0))  # along the 10 cm bar
    tol = jaws.roll_tolerance
    assert holds(_T(0, 0, 0, tol - 1e-3)) and not holds(_T(0, 0, 0, tol + 1e-3))
    assert holds(_T(0, 0, 0, math.pi - 0.01))  # the bar is symmetric: modulo pi
    a = jaws.approach_tolerance  # the wrist's axis near the valve's, or it cannot turn it
    assert holds(_T(0, 0, 0, yaw=a - 1e-3)) and not holds(_T(0, 0, 0, yaw=a + 1e-3))
    assert holds(_T(0, 0, 0, pitch=a - 1e-3)) and not holds(_T(0, 0, 0, pitch=-a - 1e-3))
    assert not holds(_T(0, 0, 0, yaw=-1.47, pitch=-0.63))  # sideways, along the bar
    # along the bar the offset does not count as "across the jaws": a rolled gripper at a
    # point off the bar's axis measures its offset along its own z
    g = valve_task.grasp_geometry(_T(0, 0.02, 0.01, roll=0.1))
    assert g["lateral"] == pytest.approx(0.01 * math.cos(0.1), abs=1e-12)
    assert g["along_bar"] == pytest.approx(0.02) and g["roll"] == pytest.approx(0.1)


def test_the_panel_judges_the_grasp_when_the_jaws_close_and_holds_it_while_closed():
    core, out = PANEL.make_core({})
    T_WG = valve_task.valve_transform(out["panel_pose"], (0.0, -0.125, 0.11), 0.0) @ _T(0.003, 0, 0)
    eta = np.array([2.5, 0.0, 0.2, 0.0, 0.0, 0.0])
    x_be = arm5e.pose_vector(np.linalg.inv(pose_matrix(eta)) @ T_WG)
    inp = {"eta": eta, "x_be": x_be, "gripper": 1.3, "task_valve": 2,
           "handle_turn": np.zeros(4)}
    o = core.reset({}, inp)
    assert o["nearest_valve"] == 2 and o["grasp_distance"] == pytest.approx(0.003, abs=1e-12)
    assert o["grasped"] == 0 and not o["success"]
    o = core.step(0.0, 0.1, {**inp, "gripper": 0.1})  # closed on the bar
    assert o["grasped"] == 2 and o["success"]
    off = {**inp, "x_be": x_be + [0.0, 0.0, 0.05, 0, 0, 0], "gripper": 0.1}
    assert core.step(0.1, 0.1, off)["grasped"] == 2  # held: the closed jaws carry it
    assert not core.step(0.2, 0.1, {**inp, "task_valve": 3, "gripper": 0.1})["success"]
    core.step(0.3, 0.1, {**off, "gripper": 1.3})  # opened, moved 5 cm down, closed: missed
    o = core.step(0.4, 0.1, off)
    assert o["grasped"] == 0 and not o["success"]


def test_start_poses_are_at_least_2_5_m_back_and_face_the_panel():
    for s in range(200):
        eta = valve_task.start_pose(s, T_WV)
        back = (T_WV[:3, 3] - eta[:3]) @ T_WV[:3, 0]
        assert 3.0 <= back <= 3.6 and abs(eta[5]) <= 0.15
        assert 0.85 <= T_WV[2, 3] - eta[2] <= 1.05
    assert not np.array_equal(valve_task.start_pose(100, T_WV), valve_task.start_pose(101, T_WV))
    np.testing.assert_array_equal(valve_task.start_pose(7, T_WV), valve_task.start_pose(7, T_WV))


# ------------------------------------------------------------------------ the controller core
def _controller(mode, **params):
    inp = {"joystick": np.zeros(4), "grip": 0.0, "eta": np.array([0.2, 0.1, 0.2, 0, 0, 0.3]),
           "x_be": np.array(arm5e.grasp_pose(arm5e.ARM5E(), valve_task.CARRY_Q)),
           "panel_pose": np.array([3.5, 0.0, 1.0, -math.pi / 2, 0.0, math.pi / 2]),
           "handle_angle": np.zeros(4), "panel_known": True}
    core, out = CONTROLLER.make_core({"mode": mode, **params}, inp)
    return core, out, inp


def test_teleoperation_moves_the_target_at_the_joystick_rate_on_a_leash():
    core, out, inp = _controller(0)
    start = out["ee_target"][:3].copy()
    j = np.array([0.02, -0.01, 0.005, 0.1])  # m/s in the vehicle frame, rad/s of roll
    for k in range(20):
        o = core.step(0.1 * k, 0.1, {**inp, "joystick": j})
    R = pose_matrix(inp["eta"])[:3, :3]
    np.testing.assert_allclose(o["ee_target"][:3] - start, R @ j[:3] * 2.0, atol=1e-12)
    np.testing.assert_allclose(o["ee_velocity"], R @ j[:3], atol=1e-15)
    G0 = pose_matrix(out["ee_target"])[:3, :3]
    G = pose_matrix(o["ee_target"])[:3, :3]
    assert valve_task.relative_pose(np.eye(4), _R(G0.T @ G))[3] == pytest.approx(0.2, abs=1e-12)
    for k in range(100):  # the grasp point does not follow (held inputs): the leash holds
        o = core.step(2.0 + 0.1 * k, 0.1, {**inp, "joystick": j})
    assert np.linalg.norm(o["ee_target"][:3] - start) == pytest.approx(0.1, abs=1e-12)
    assert o["gripper_cmd"] == pytest.approx(1.337696)
    o = core.step(12.0, 0.1, {**inp, "grip": 1.0})
    assert o["gripper_cmd"] == pytest.approx(-0.05816) and o["grasp_state"] == 1


def _R(R):
    T = np.eye(4)
    T[:3, :3] = R
    return T


def test_every_controller_state_has_its_handler_and_its_integer_in_the_port():
    """The turn task's dispatch table (ControllerCore.TASK_HANDLERS) has a method of the core
    for every state the DMP's tick does not drive, and none for those it does; grasp_state's
    description numbers the states as GraspState does, and the output is the state's plain
    integer (what the traces record)."""
    handlers = ControllerCore.TASK_HANDLERS
    assert set(handlers).isdisjoint(DMP_STATES)
    assert set(handlers) | set(DMP_STATES) == set(GraspState)
    assert all(getattr(ControllerCore, f.__name__) is f for f in handlers.values())
    desc = next(p.description for p in CONTROLLER.ports if p.name == "grasp_state")
    assert {int(n): w for n, w in re.findall(r"(\d+) (\w+)", desc)} == \
        {s.value: s.name.lower() for s in GraspState}
    core, out, inp = _controller(0)
    o = core.step(0.0, 0.1, {**inp, "grip": 1.0})
    assert type(out["grasp_state"]) is int and out["grasp_state"] == GraspState.APPROACH
    assert type(o["grasp_state"]) is int and o["grasp_state"] == GraspState.CLOSING


def test_the_pilot_flies_its_legs_in_turn_and_outputs_their_integers():
    """The pilot in a closed loop of its own (its joystick's rates move the grasp point, the
    vehicle still): to the via point, to the pre-grasp point, onto the handle, closing, done,
    each in turn; the leg output is the leg's plain integer, numbered as the port's
    description says."""
    eta = np.array([0.2, 0.1, 0.2, 0.0, 0.0, 0.05])
    x_be = np.array(arm5e.grasp_pose(arm5e.ARM5E(), valve_task.CARRY_Q))
    T_WV = pose_matrix(eta) @ pose_matrix(x_be) @ pose_matrix([0.8, 0.2, -0.1, 0.3, 0.0, 0.0])
    inp = dict(PILOT.defaults("input"), eta=eta, x_be=x_be,
               valve_pose=np.tile(pose_vector(T_WV), 4))
    core, o = PILOT.make_core({"seed": 3}, inp)
    legs, dt = [o["leg"]], 0.1
    for k in range(3000):
        if o["done"]:
            break
        j = o["joystick"]  # m/s in the vehicle frame, and the wrist's roll rate (rad/s)
        inp["x_be"] = inp["x_be"] + np.array([*j[:3], j[3], 0.0, 0.0]) * dt
        o = core.step(k * dt, dt, inp)
        legs.append(o["leg"])
    assert o["done"] and all(type(leg) is int for leg in legs)
    assert [leg for i, leg in enumerate(legs) if i == 0 or leg != legs[i - 1]] == list(Leg)
    desc = next(p.description for p in PILOT.ports if p.name == "leg")
    named = {int(n): re.sub(r"\bthe |-| point", "", words)  # "to the via point": "to via"
             for n, words in re.findall(r"(\d+) ([^,]+)", desc)}
    assert named == {leg.value: leg.name.lower().replace("_", " ") for leg in Leg}


def test_a_missing_or_wrong_skill_file_is_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="cannot read the skill file .*nope.json"):
        load_skill(str(tmp_path / "nope.json"))
    (tmp_path / "bad.json").write_text("{\"format\": 3}")
    with pytest.raises(ValueError, match="bad.json is not a skill file"):
        load_skill(str(tmp_path / "bad.json"))
    from models.lib.dmp import DMP
    t = np.linspace(0, 5, 50)
    two_d = DMP(n_states=5).fit([(t, np.column_stack([t, t ** 2]))])
    (tmp_path / "2d.json").write_text(two_d.dumps())
    with pytest.raises(ValueError, match="2-D skill; the grasp approach is 6-D"):
        load_skill(str(tmp_path / "2d.json"))
    d = json.loads((SHIPPED / "skill.json").read_text())
    for change, what in ((("duration_", -5.0), "duration_ .* must be > 0"),
                         (("mu_x_", [[0.0]]), "learned arrays do not fit 25 states")):
        bad = json.loads(json.dumps(d))
        bad["learned"][change[0]] = change[1]
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(ValueError, match=what):
            load_skill(str(tmp_path / "bad.json"))
    (tmp_path / "list.json").write_text("[1]")
    with pytest.raises(ValueError, match="a skill is a JSON object, not a list"):
        load_skill(str(tmp_path / "list.json"))


def test_the_controller_fmu_gives_its_core_s_numbers(unit_alone):
    """Autonomous mode with its inputs held: the FMU's outputs equal the core's, bit for bit."""
    core, out, inp = _controller(1)
    tr = unit_alone("controller", {k: v for k, v in inp.items()
                                   if k not in ("grip", "panel_known")}, 0.1, 3.0)
    outs = [out] + [core.step(0.1 * k, 0.1, inp) for k in range(30)]
    for key in ("ee_target", "ee_velocity", "desired", "measured"):
        for i in range(len(outs[0][key])):
            np.testing.assert_array_equal(tr[f"controller.{key}[{i + 1}]"],
                                          [o[key][i] for o in outs], err_msg=key)
    np.testing.assert_array_equal(tr["controller.phase_time"], [o["phase_time"] for o in outs])


# ------------------------------------------------------------------------ demonstrations
@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    """The default demonstrations and skill, made again: valvesim demos record and learn."""
    from orchestrator.cli import main
    d = tmp_path_factory.mktemp("demos")
    assert main(["demos", "record", "--count", "5", "--seed", "0", "--out", str(d / "demos")]) \
        == 0
    assert main(["learn", str(d / "demos"), "--states", "25", "--out", str(d / "skill.json")]) \
        == 0
    return d


def _arrays(doc, path=""):
    """Every numeric array of a JSON document, by its path (the demonstrations' hashes
    aside: they hash the bytes)."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k != "demonstrations":
                yield from _arrays(v, f"{path}.{k}")
    elif isinstance(doc, list) and doc and not isinstance(doc[0], (str, dict)):
        yield path, np.array(doc, dtype=float)
    elif isinstance(doc, (int, float)) and not isinstance(doc, bool):
        yield path, np.array(doc, dtype=float)


@pytest.mark.slow
@pytest.mark.xdist_group("regenerated_demos")  # one regeneration for both
def test_the_default_demonstrations_and_skill_regenerate(regenerated):
    """valvesim demos record and learn make the shipped demonstrations and skill again: the
    same files, rows and columns, the demonstrations' numbers to 1e-9 and the skill's to a
    relative 1e-6. Not bit for bit across machines: between the machine that made them and an
    AMD EPYC (Zen 5) here, the demonstrations differ by 1.1e-14 at most and the skill by a
    relative 1.4e-9 (floating-point order); on one machine they are (the next test)."""
    shipped = sorted((SHIPPED / "demos").glob("*.csv"))
    assert [f.name for f in shipped] == [f"demo_0{i}.csv" for i in range(1, 6)]
    for f in shipped:
        t0, x0 = demos.read_demo(f)
        t1, x1 = demos.read_demo(regenerated / "demos" / f.name)
        assert x1.shape == x0.shape, f.name
        np.testing.assert_allclose(t1, t0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(x1, x0, rtol=0, atol=1e-9, err_msg=f.name)
    made = dict(_arrays(json.loads((regenerated / "skill.json").read_text())))
    ship = dict(_arrays(json.loads((SHIPPED / "skill.json").read_text())))
    assert sorted(made) == sorted(ship) and len(ship) > 5
    for k, a in ship.items():
        np.testing.assert_allclose(made[k], a, rtol=1e-6, atol=1e-12, err_msg=k)


@pytest.mark.slow
@pytest.mark.xdist_group("regenerated_demos")  # one regeneration for both
def test_demonstrations_and_skill_are_bit_for_bit_on_one_machine(regenerated, tmp_path):
    """The first demonstration recorded again, and the skill learned again from the
    regenerated demonstrations: the same bytes."""
    from orchestrator.cli import main
    assert main(["demos", "record", "--count", "1", "--seed", "0", "--out",
                 str(tmp_path / "demos")]) == 0
    assert (tmp_path / "demos" / "demo_01.csv").read_bytes() == \
        (regenerated / "demos" / "demo_01.csv").read_bytes()
    assert main(["learn", str(regenerated / "demos"), "--states", "25", "--out",
                 str(tmp_path / "skill.json")]) == 0
    assert (tmp_path / "skill.json").read_bytes() == (regenerated / "skill.json").read_bytes()


def test_the_default_demonstrations_end_at_rest_on_the_handle_from_2_5_m_back():
    for f in demos.demo_files(SHIPPED / "demos"):
        t, x = demos.read_demo(f)
        np.testing.assert_allclose(np.diff(t), 0.1, atol=1e-9)  # 10 Hz
        assert 30.0 < t[-1] < 80.0
        assert np.linalg.norm(x[-1, :3]) < 0.005 and abs(valve_task.bar_angle(x[-1, 3])) < 0.02
        assert np.linalg.norm(x[-1, :3] - x[-11, :3]) < 0.002  # at rest for the last second
        assert -x[0, 0] > 2.5 - 0.8  # the grasp point 0.8 m ahead of a vehicle >= 2.5 m back
    assert len({demos.read_demo(f)[0][-1] for f in demos.demo_files(SHIPPED / "demos")}) == 5


def test_the_open_loop_rollout_stays_with_the_demonstrations():
    """The issue's figures for the default skill, and the authors' stiffness mapping beside."""
    ds = [demos.read_demo(f) for f in demos.demo_files(SHIPPED / "demos")]
    ours = demos.rollout_figures(load_skill(""), ds)
    authors = demos.rollout_figures(
        demos.learn(SHIPPED / "demos", stiffness="linear", consistent=False)[0], ds)
    for name, f in (("log mapping, consistent targets", ours), ("authors' mapping", authors)):
        print(f"{name}: inside the envelope {100 * f['inside_envelope']:.1f} %, RMSE "
              f"{100 * f['rmse_position_m']:.2f} cm and "
              f"{', '.join(f'{a:.2f}' for a in f['rmse_angles_deg'])} deg, end "
              f"{1000 * f['end_error_m']:.2f} mm")
    assert ours["inside_envelope"] >= 0.95
    assert ours["rmse_position_m"] <= 0.015 and max(ours["rmse_angles_deg"]) <= 3.0
    assert ours["end_error_m"] <= 0.005
    assert ours["rmse_position_m"] < authors["rmse_position_m"]


# ------------------------------------------------------------------------ closed loop
@pytest.mark.slow
def test_ten_grasps_from_start_poses_no_demonstration_used(tmp_path):
    from orchestrator.sweep import run_batch
    demo_starts = [valve_task.start_pose(s, T_WV) for s in range(5)]
    jobs = []
    for s in REPRODUCTION_SEEDS:
        eta = valve_task.start_pose(s, T_WV)
        assert min(np.linalg.norm(eta[:3] - d[:3]) for d in demo_starts) > 0.01
        jobs.append(("grasp_oracle", [_eta_set(eta)], tmp_path / str(s)))
    results = []
    for s, (status, m) in zip(REPRODUCTION_SEEDS, run_batch(jobs, workers=2)):
        results.append((s, status, m["success"], m["final_position_error_m"],
                        m["final_roll_error_deg"], m["time_to_grasp_s"]))
        assert m["navigation"] == "oracle"
    print("\n".join(f"seed {s}: {st}, success {ok}, {1000 * e:.2f} mm, {r:.2f} deg, grasp at "
                    f"{tg:.1f} s" for s, st, ok, e, r, tg in results))
    assert all(st == "stopped" and ok == 1.0 and e <= 0.01 and r <= 3.0
               for _, st, ok, e, r, _ in results), results


def test_a_push_off_the_path_is_absorbed_and_the_skill_moves_on(shared_run):
    """250 N sideways for 1 s: the grasp point is thrown over 10 cm off the path the skill takes
    from the same start unpushed; the grasp still ends within 1 cm; the desired pose does not
    go back along the approach, and the grasp point rejoins the path further along."""
    free = shared_run("grasp_oracle")
    pushed = shared_run("grasp_oracle_pushed")
    assert free.metrics["success"] == 1.0 and pushed.metrics["success"] == 1.0
    assert pushed.metrics["final_position_error_m"] <= 0.01
    a, b = load_trace(free.out), load_trace(pushed.out)
    assert b["vehicle.force_ext[2]"].max() == 250.0
    A, B = _xyz(a, "controller.measured"), _xyz(b, "controller.measured")
    dist = np.linalg.norm(B[:, None, :] - A[None, :, :], axis=2)
    off = dist.min(axis=1)
    t = b["time"]
    k0 = int(np.searchsorted(t, 20.0))
    assert off[:k0].max() < 1e-9  # the same run until the push
    assert off.max() >= 0.10
    D = _xyz(b, "controller.desired")
    back = max(D[k0:j + 1, 0].max() - D[j, 0] for j in range(k0, len(t)))
    assert back < 0.02  # along the approach the desired pose never goes back 2 cm
    assert np.all(np.diff(b["controller.phase_time"][k0:]) > 0)
    # where it rejoins the free path (within 2 cm, after the worst): further along it than
    # where the push threw it off, not back there
    worst = int(off.argmax())
    rejoin = worst + int(np.flatnonzero(off[worst:] < 0.02)[0])
    left, joined = int(dist[k0].argmin()), int(dist[rejoin].argmin())
    print(f"off the path by {100 * off.max():.1f} cm at {t[worst]:.1f} s; left it at the free "
          f"run's {a['time'][left]:.1f} s, rejoined it at {t[rejoin]:.1f} s where the free run "
          f"was at {a['time'][joined]:.1f} s; the desired pose went back {100 * back:.2f} cm")
    assert joined > left


def test_a_skill_file_is_found_from_where_it_is_named_and_a_bad_one_refused(tmp_path,
                                                                          monkeypatch):
    """controller.skill names a file (declared type valvesim.File): relative to the scenario
    file that sets it, or to the working directory for --set; the resolved scenario names it
    absolutely, so OUT/scenario.toml reruns from anywhere. A missing file or a folder is bad
    input, before anything runs; a file that is not a skill fails the run naming it."""
    from orchestrator.errors import ConfigError
    (tmp_path / "here").mkdir()
    skill = tmp_path / "here" / "my skill.json"
    skill.write_text((SHIPPED / "skill.json").read_text())
    sc = tmp_path / "here" / "mine.toml"
    sc.write_text('system = "valve_task"\nduration = 1.0\n[set]\n'
                  '"controller.skill" = "my skill.json"\n')
    monkeypatch.chdir(tmp_path)
    assert run(sc, tmp_path / "a").status == "completed"
    text = (tmp_path / "a" / "scenario.toml").read_text()
    assert f'"controller.skill" = "{skill}"' in text
    monkeypatch.chdir(tmp_path / "here")
    r = run("grasp_oracle", tmp_path / "b", sets=['controller.skill="my skill.json"',
                                                  "duration=1"])
    assert r.status == "completed"
    monkeypatch.chdir("/")
    assert run(tmp_path / "b" / "scenario.toml", tmp_path / "c").status == "completed"
    for name, what in (("nope.json", "does not exist"), (".", "is a folder")):
        with pytest.raises(ConfigError, match=f"controller.skill: '{re.escape(name)}' names a "
                           f"file that {what}"):
            run("grasp_oracle", tmp_path / "d", sets=[f'controller.skill="{name}"'])
        assert not (tmp_path / "d").exists()  # nothing ran
    (tmp_path / "list.json").write_text("[1, 2]")
    r = run("grasp_oracle", tmp_path / "e", sets=[f'controller.skill="{tmp_path}/list.json"'])
    assert r.status.startswith("failed") and "list.json is not a skill file (a skill is a " \
        "JSON object, not a list)" in r.status


def test_a_failed_recording_keeps_the_folder_s_demonstrations(tmp_path, capsys):
    from orchestrator.cli import main
    d = tmp_path / "demos"
    d.mkdir()
    for f in (SHIPPED / "demos").glob("*.csv"):
        (d / f.name).write_bytes(f.read_bytes())
    before = {f.name: f.read_bytes() for f in d.glob("*.csv")}
    assert main(["demos", "record", "--count", "2", "--out", str(d), "--force",
                 "--set", "duration=5"]) == 1
    err = capsys.readouterr().err
    assert "demonstration 1 (pilot seed 0): the pilot was not done after 5.0 s" in err
    assert {f.name: f.read_bytes() for f in d.glob("*.csv")} == before
    assert (d / "failed_run_01" / "trace.csv").is_file()
    assert not list(tmp_path.glob(".demos.recording-*"))  # the attempt cleaned up
    for fixed in ("controller.mode=1", "vehicle.eta[6]=0.1", "pilot.seed=3"):
        assert main(["demos", "record", "--count", "1", "--out", str(d), "--set", fixed,
                     "--force"]) == 2
        assert f"{fixed}: the recording sets it itself" in capsys.readouterr().err


def test_learn_names_every_bad_demonstration_and_warns_for_odd_ones(tmp_path, capsys):
    from orchestrator.cli import main
    d = tmp_path / "d"
    d.mkdir()
    good = (SHIPPED / "demos" / "demo_01.csv").read_text()
    (d / "a.csv").write_text("\ufeff\n" + good)  # a byte-order mark, a blank line: fine
    (d / "b.csv").write_text(good.replace("# units: s, m, m, m, rad, rad, rad\n", ""))
    (d / "c.csv").write_text(good.replace("# frame: valve", "# frame: world"))
    assert main(["learn", str(d), "--out", str(tmp_path / "s.json")]) == 2
    err = capsys.readouterr().err
    assert "2 demonstrations refused" in err and "b.csv: no '# units:" in err
    assert "c.csv: frame 'world'" in err and "a.csv" not in err
    (d / "b.csv").unlink()
    lines = good.splitlines()
    far = [",".join([c for c in ln.split(",")[:1]] + [repr(float(v) + (0.3 if k == 0 else 0))
           for k, v in enumerate(ln.split(",")[1:])]) if ln[0].isdigit() else ln
           for ln in lines]
    (d / "c.csv").write_text("\n".join(far) + "\n")
    assert main(["learn", str(d), "--out", str(tmp_path / "s.json")]) == 0
    assert re.search(r"c\.csv: it ends (29|30)\.\d cm from the handle's centre",
                     capsys.readouterr().err)


def test_another_batch_valve_panel_start_and_push_still_grasp_along_the_valve_s_axis(
        tmp_path):
    """Demonstrations of batch 3 on valve 4 of a panel moved and turned (5, 1, 2) m, 0.5 rad;
    the reproduction from a start turned 0.3 rad beyond the start region, pushed -300 N for
    1 s at 30 s: the grasp holds, and the gripper comes in along the valve's axis (the vehicle
    turns to the skill's heading and brings the target to the arm's centre)."""
    from orchestrator.cli import main
    scene = ["panel.panel_position=[5.0, 1.0, 2.0]", "panel.panel_heading=0.5",
             "controller.valve=4"]
    args = [a for s in scene for a in ("--set", s)]
    assert main(["demos", "record", "--count", "3", "--seed", "3", "--out",
                 str(tmp_path / "demos"), *args]) == 0
    assert main(["learn", str(tmp_path / "demos"), "--out", str(tmp_path / "s.json")]) == 0
    eta = valve_task.start_pose(500, valve_transform(scene)) + [0, 0, 0, 0, 0, 0.3]
    sc = tmp_path / "pushed.toml"
    text = (REPO / "orchestrator" / "scenarios" / "grasp_oracle_pushed.toml").read_text()
    text, n = re.subn(r"(?m)^time = [0-9.]+", "time = 30.0", text)
    text, k = re.subn(r"(?m)^value = [0-9.]+", "value = -300.0", text)
    assert n == k == 1
    sc.write_text(text)
    r = run(sc, tmp_path / "run", sets=[*scene, _eta_set(eta),
                                        f'controller.skill="{tmp_path / "s.json"}"'])
    m = r.metrics
    assert m["success"] == 1.0 and m["final_position_error_m"] <= 0.01, m
    assert m["final_roll_error_deg"] <= 3.0
    tr = load_trace(tmp_path / "run")
    assert tr["vehicle.force_ext[2]"].min() == -300.0
    roll, pitch, yaw = (tr[f"panel.grasp_pose[{i}]"][-1] for i in (4, 5, 6))
    assert abs(pitch) < 0.2 and abs(yaw) < 0.2, (pitch, yaw)


def test_demos_record_and_skill_refuse_bad_input_in_one_line(tmp_path, capsys):
    from orchestrator.cli import main
    assert main(["demos", "record", "--count", "0", "--out", str(tmp_path / "d")]) == 2
    assert "--count 0: allowed: an integer >= 1" in capsys.readouterr().err
    assert main(["demos", "record", "--seed", "-1", "--out", str(tmp_path / "d")]) == 2
    assert "--seed -1: allowed: an integer from 0 to" in capsys.readouterr().err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine.csv").write_text("x")
    assert main(["demos", "record", "--out", str(tmp_path / "full")]) == 2
    err = capsys.readouterr().err
    assert "already holds 1 demonstration; allowed: a new or empty folder, or --force" in err
    assert (tmp_path / "full" / "mine.csv").read_text() == "x"  # nothing lost
    (tmp_path / "file").write_text("x")
    assert main(["demos", "record", "--out", str(tmp_path / "file")]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    assert main(["skill", str(tmp_path / "file")]) == 2
    assert "not a skill file" in capsys.readouterr().err
    # a skill whose demonstrations changed warns, naming the file
    d = tmp_path / "demos"
    d.mkdir()
    for f in (SHIPPED / "demos").glob("*.csv"):
        (d / f.name).write_bytes(f.read_bytes())
    assert main(["skill", str(SHIPPED / "skill.json"), "--demos", str(d)]) == 0
    assert "match the skill's SHA-256" in capsys.readouterr().out
    with open(d / "demo_03.csv", "a") as fh:
        fh.write("# edited\n")
    assert main(["skill", str(SHIPPED / "skill.json"), "--demos", str(d)]) == 0
    assert "demo_03.csv changed since the skill was learned" in capsys.readouterr().err


def test_phase_stopping_slows_the_phase_while_the_pose_lags_and_is_off_by_default():
    """Held inputs (the grasp point does not move): without phase stopping the phase runs
    with time; with it (Ijspeert et al. 2013) its rate is 1 / (1 + gain e^2), e the lag of the
    measured position behind the last desired one."""
    free, _, inp = _controller(1)
    stop, _, _ = _controller(1, phase_stop=400.0)
    for k in range(50):
        a = free.step(0.1 * k, 0.1, inp)
        e2 = float(np.sum((stop.desired[:3] - a["measured"][:3]) ** 2))
        before = stop.t_phase
        b = stop.step(0.1 * k, 0.1, inp)
        assert b["phase_time"] - before == pytest.approx(0.1 / (1 + 400.0 * e2), rel=1e-12)
    assert a["phase_time"] == pytest.approx(5.0, abs=1e-9)
    assert b["phase_time"] < 4.0
    assert a["phase"] == pytest.approx(math.exp(-5.0), rel=1e-9)


def test_a_late_push_is_waited_out_before_the_jaws_close(tmp_path):
    """300 N sideways at 44 s, moments before the grasp, turns the vehicle: the controller
    closes only once the approach axis is back within 0.1 rad of the valve's, so the grasp
    holds along the axis (it closed at 26 deg before); time_to_grasp_s is when it is held."""
    text = (REPO / "orchestrator" / "scenarios" / "grasp_oracle_pushed.toml").read_text()
    text, n = re.subn(r"(?m)^time = [0-9.]+", "time = 44.0", text)
    text, k = re.subn(r"(?m)^value = [0-9.]+", "value = 300.0", text)
    assert n == k == 1
    sc = tmp_path / "late.toml"
    sc.write_text(text)
    m = run(sc, tmp_path / "run").metrics
    assert m["success"] == 1.0 and m["final_position_error_m"] <= 0.01
    tr = load_trace(tmp_path / "run")
    t_close = tr["time"][np.flatnonzero(tr["controller.grasp_state"] >= 1)[0]]
    assert t_close > 50.0  # waited for the turn back
    assert abs(tr["panel.grasp_pose[6]"][-1]) < 0.1 and abs(tr["panel.grasp_pose[5]"][-1]) < 0.1
    assert t_close < m["time_to_grasp_s"] < t_close + 2.5  # held as the closing jaws grip
