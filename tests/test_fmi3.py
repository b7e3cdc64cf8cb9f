"""FMI 3.0 co-simulation FMUs as units, on the C test FMU fmus/c/ball3.c (the bouncing ball of
ball.c): Float64, Int32, Boolean, String and Enumeration variables, arrays as vectors, start
values and parameters, connections with FMI 2.0 units, recording; a unit that ends the
simulation, one that discards, one that returns early; what is not supported, refused by
name."""
from __future__ import annotations

import math
import re
import shutil
import zipfile

import numpy as np
import pytest

from orchestrator.api import load, run
from orchestrator.errors import ConfigError
from tests.conftest import read_trace
from tests.test_fmi2_full import RESTITUTION, rest_time


def _system(write, tmp_path, units: dict, connections=(), step=0.01, algorithm="gauss-seidel"):
    text = f'[master]\nbase_step = {step}\nalgorithm = "{algorithm}"\n'
    for name, (fmu, parameters, start) in units.items():
        text += (f'[units.{name}]\nfmu = "{fmu.name}"\nparameters = {{ {parameters} }}\n'
                 f"start = {{ {start} }}\n")
        shutil.copy(fmu, tmp_path / fmu.name)
    for a, b in connections:
        text += f'[[connections]]\nfrom = "{a}"\nto = "{b}"\n'
    return write("system.toml", text)


def _scenario(write, duration, record, extra=""):
    return write("run.toml", f'system = "system.toml"\nduration = {duration}\n{extra}\n'
                 f"[record]\nsignals = {record}\n")


@pytest.mark.parametrize("surface,h0,step", [("concrete", 1.0, 0.01), ("rubber", 0.5, 0.003),
                                              ("sand", 2.0, 0.05)])
def test_an_fmi3_ball_at_rest_ends_the_run_at_its_step_s_end_as_fmpy_does(
        write, ball3_fmu, tmp_path, surface, h0, step):
    """Instantiated without early return, the ball that comes to rest inside a step finishes
    it at rest and asks to end the simulation: the run ends there (exit 0), every row as
    fmpy's to the bit, the last at the end of the step that holds the closed-form rest time."""
    from fmpy import simulate_fmu
    _system(write, tmp_path, {"ball": (ball3_fmu, "", f'h = {h0}, surface = "{surface}"')},
            step=step)
    r = run(_scenario(write, 10.0, '["ball.h", "ball.v", "ball.hv", "ball.bounces", '
                      '"ball.phase", "ball.resting"]'), tmp_path / "out")
    t_rest, n = rest_time(h0, RESTITUTION[surface])
    assert r.exit_code == 0 and r.status.startswith("ended by unit 'ball'"), r.status
    k = math.ceil(t_rest / step - 1e-9)
    assert r.metrics["ended_by"]["time_s"] == pytest.approx(k * step, abs=1e-9)
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert tr["ball.bounces"][-1] == n and tr["ball.resting"][-1] == 1
    np.testing.assert_array_equal(tr["ball.hv[1]"], tr["ball.h"])  # the array, element-wise
    np.testing.assert_array_equal(tr["ball.hv[2]"], tr["ball.v"])
    ref = simulate_fmu(str(ball3_fmu), stop_time=10.0, output_interval=step,
                       start_values={"h": h0, "surface": list(RESTITUTION).index(surface) + 1},
                       output=["h", "v", "bounces", "phase", "resting"])
    assert len(ref) == len(tr["time"])
    np.testing.assert_allclose(ref["time"], tr["time"], rtol=0, atol=1e-12)
    for name in ("h", "v", "bounces", "phase", "resting"):
        np.testing.assert_array_equal(ref[name], tr[f"ball.{name}"], err_msg=name)


def test_the_fmi3_ball_and_the_fmi2_ball_are_the_same_ball_to_the_bit(write, ball_fmu,
                                                                        ball3_fmu, tmp_path):
    """One ball_model.h behind both interfaces: side by side, never ending, on rubber."""
    _system(write, tmp_path, {
        "two": (ball_fmu, "end_at_rest = false", 'surface = "rubber", h = 0.8'),
        "three": (ball3_fmu, "end_at_rest = false", 'surface = "rubber", h = 0.8')})
    r = run(_scenario(write, 6.0, '["*.h", "*.v", "*.bounces", "*.phase", "*.resting"]'),
            tmp_path / "out")
    assert r.status == "completed", r.status
    tr = read_trace(tmp_path / "out" / "trace.csv")
    for name in ("h", "v", "bounces", "phase", "resting"):
        np.testing.assert_array_equal(tr[f"two.{name}"], tr[f"three.{name}"], err_msg=name)
    assert tr["three.bounces"][-1] > 10


@pytest.mark.parametrize("algorithm,lag", [("gauss-seidel", 0), ("jacobi", 1)])
def test_enumerations_and_strings_pass_between_fmi2_and_fmi3_units(
        write, ball_fmu, ball3_fmu, tmp_path, algorithm, lag):
    """An FMI 2.0 leader tells an FMI 3.0 follower its phase (Enumeration: an Integer there,
    an Int64 here) and its phase_name (String), and back the other way round."""
    _system(write, tmp_path, {
        "lead2": (ball_fmu, 'label = "two", end_at_rest = false', ""),
        "lead3": (ball3_fmu, 'label = "three", end_at_rest = false', "h = 0.6"),
        "follow3": (ball3_fmu, "end_at_rest = false", 'surface = "sand"'),
        "follow2": (ball_fmu, "end_at_rest = false", 'surface = "sand"')},
        connections=[("lead2.phase", "follow3.leader_phase"),
                     ("lead2.phase_name", "follow3.leader"),
                     ("lead3.phase", "follow2.leader_phase"),
                     ("lead3.phase_name", "follow2.leader")], algorithm=algorithm)
    r = run(_scenario(write, 3.0, '["*.phase", "*.leader_phase_seen", "follow2.leader_seen", '
                      '"follow3.leader_seen", "lead2.phase_name", "lead3.phase_name"]'),
            tmp_path / "out")
    assert r.status == "completed", r.status
    tr = read_trace(tmp_path / "out" / "trace.csv")
    n = len(tr["time"])
    for lead, follow in (("lead2", "follow3"), ("lead3", "follow2")):
        np.testing.assert_array_equal(tr[f"{follow}.leader_seen"][1 + lag:],
                                      tr[f"{lead}.phase_name"][1:n - lag])
        np.testing.assert_array_equal(tr[f"{follow}.leader_phase_seen"][1 + lag:],
                                      tr[f"{lead}.phase"][1:n - lag])
    assert set(tr["lead3.phase_name"]) == {"three: falling", "three: rising"}


def test_an_fmi3_array_parameter_is_set_whole_by_value_or_by_event(write, ball3_fmu,
                                                                    tmp_path):
    """restitution is a Float64[3] parameter: set whole it changes the ball (rubber at 0.5
    instead of 0.9 rests after as many bounces as the closed form says); one element alone
    is refused, as FMI 3.0 moves an array in one call."""
    _system(write, tmp_path, {"ball": (ball3_fmu, "restitution = [0.8, 0.5, 0.3]",
                                       'surface = "rubber"')})
    r = run(_scenario(write, 10.0, '["ball.bounces", "ball.restitution"]'), tmp_path / "out")
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert tr["ball.bounces"][-1] == rest_time(1.0, 0.5)[1], r.status
    assert [tr[f"ball.restitution[{i}]"][0] for i in (1, 2, 3)] == [0.8, 0.5, 0.3]
    _system(write, tmp_path, {"ball": (ball3_fmu, '"restitution[2]" = 0.5', "")})
    with pytest.raises(ConfigError, match=r"restitution\[2\] is an element of the FMI 3.0 "
                       r"array restitution of 3 values, which is set whole; allowed: "
                       r"restitution = \[3 values\]"):
        load(_scenario(write, 1.0, '["ball.h"]'))
    _system(write, tmp_path, {"ball": (ball3_fmu, "restitution = [0.8, 0.5]", "")})
    with pytest.raises(ConfigError, match=r"2 values for a vector of size 3"):
        load(_scenario(write, 1.0, '["ball.h"]'))
    _system(write, tmp_path, {"ball": (ball3_fmu, "restitution = [0.8, 0.5, 1.5]", "")})
    with pytest.raises(ConfigError, match=r"1.5 is out of the range of restitution\[3\]"):
        load(_scenario(write, 1.0, '["ball.h"]'))


def test_a_discarding_or_early_returning_fmi3_unit_fails_saying_what_it_did(write, ball3_fmu,
                                                                           tmp_path):
    _system(write, tmp_path, {"ball": (ball3_fmu, "discard_time = 0.2345", "")})
    r = run(_scenario(write, 2.0, '["ball.h"]'), tmp_path / "a")
    f = r.metrics["failure"]
    assert r.exit_code == 1 and f["fmi_status"] == "fmi3Discard" and f["function"] == \
        "fmi3DoStep", f
    assert "computed only up to t = 0.2345 s (lastSuccessfulTime)" in f["message"]
    assert "cannot step past discard_time" in f["message"]
    _system(write, tmp_path, {"ball": (ball3_fmu, "early_return_at_bounce = true", "")})
    r = run(_scenario(write, 2.0, '["ball.h"]'), tmp_path / "b")
    f = r.metrics["failure"]
    t_bounce = math.sqrt(2 / 9.81)
    assert r.exit_code == 1 and f["time_s"] == pytest.approx(math.floor(t_bounce / 0.01) * 0.01)
    early = float(f["message"].split("it returned early, at t = ")[1].split(" s")[0])
    assert early == pytest.approx(t_bounce, abs=1e-12), f  # the first bounce, in closed form
    assert f["fmi_status"] == "fmi3OK with earlyReturn"
    assert "earlyReturnAllowed false" in f["message"]
    tr = read_trace(tmp_path / "b" / "trace.csv")  # the rows before it stay
    assert tr["time"][-1] == pytest.approx(f["time_s"])


def _fmu_with(tmp_path, name: str, variables: str) -> str:
    """An FMI 3.0 FMU of a modelDescription only (what validate reads), ``variables`` in it."""
    xml = (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="3.0" '
           f'modelName="{name}" instantiationToken="{{0}}">\n  <CoSimulation modelIdentifier='
           f'"{name}"/>\n  <ModelVariables>\n    <Float64 name="time" valueReference="0" '
           f'causality="independent" variability="continuous"/>\n{variables}\n'
           f"  </ModelVariables>\n"
           f"  <ModelStructure/>\n</fmiModelDescription>\n")
    with zipfile.ZipFile(tmp_path / f"{name}.fmu", "w") as z:
        z.writestr("modelDescription.xml", xml)
    return f"{name}.fmu"


def test_what_fmi3_brings_that_valvesim_does_not_drive_is_refused_by_name(write, tmp_path):
    """Clocks (clocked co-simulation, event mode) refuse the FMU; a Binary variable, or an
    array sized at run time, is refused where it is used, each naming what is supported."""
    clocked = _fmu_with(tmp_path, "clocked", '    <Clock name="tick" valueReference="1" '
                        'causality="input" variability="discrete" intervalVariability='
                        '"constant" intervalDecimal="0.1"/>')
    write("system.toml", f'[master]\nbase_step = 0.1\n[units.c]\nfmu = "{clocked}"\n')
    sc = write("run.toml", 'system = "system.toml"\nduration = 1.0\n')
    with pytest.raises(ConfigError, match=r"has clocks \(tick\): FMI 3.0 clocks, event mode "
                       r"and intermediate update in co-simulation are not supported"):
        load(sc)
    binary = _fmu_with(tmp_path, "binary", '    <Binary name="blob" valueReference="1" '
                       'causality="output" variability="discrete"/>\n'
                       '    <Float64 name="x" valueReference="2" causality="output" '
                       'variability="continuous"/>')
    write("system.toml", f'[master]\nbase_step = 0.1\n[units.b]\nfmu = "{binary}"\n')
    sc = write("run.toml", 'system = "system.toml"\nduration = 1.0\n[record]\n'
               'signals = ["b.blob"]\n[metrics]\nm = "max(b.blob)"\n')
    with pytest.raises(ConfigError, match=r"b.blob"):
        load(sc)
    write("system.toml", f'[master]\nbase_step = 0.1\n[units.b]\nfmu = "{binary}"\n'
          "[units.b.parameters]\nblob = 3\n")
    with pytest.raises(ConfigError, match=r"b.blob is a Binary variable, which valvesim does "
                       r"not move; allowed: FMI 2.0 Real, .* FMI 3.0 Float64"):
        load(write("run.toml", 'system = "system.toml"\nduration = 1.0\n'))


def test_integer_and_float_connections_must_hold_every_value_of_their_source():
    from orchestrator.variables import holds
    assert holds("Int64", "Int32") and holds("Integer", "Int32") and holds("Int32", "Integer")
    assert not holds("Int32", "Int64") and not holds("UInt8", "Int8")
    assert holds("Float64", "Float32") and holds("Real", "Float64")
    assert not holds("Float32", "Real")


def test_an_fmi3_fmu_built_from_python_drains_as_the_closed_form_and_as_fmpy(
        write, tank3_fmu, tmp_path):
    """fmus/python3/tank.py, built by pythonfmu3: Torricelli's tank from 0.8 m, no inflow;
    every row's level is the exact sqrt(h) = sqrt(h0) - k t / (2 A); empty, it ends the run
    at the end of the step that holds t = 2 A sqrt(h0) / k (a String output says so), with
    fmpy's rows (to rounding: fmpy's steps, differences of its time points, are ulps off
    0.1 s, and this FMU does not snap them); run twice in this process, the same trace."""
    from fmpy import simulate_fmu
    _system(write, tmp_path, {"tank": (tank3_fmu, 'label = "west"', "level = 0.8")}, step=0.1)
    sc = _scenario(write, 60.0, '["tank.level", "tank.empty", "tank.steps", "tank.state"]')
    r = run(sc, tmp_path / "out")
    t_empty = 2 * 1.0 * math.sqrt(0.8) / 0.1
    assert r.exit_code == 0 and r.status.startswith("ended by unit 'tank'"), r.status
    k = math.ceil(t_empty / 0.1)
    assert r.metrics["ended_by"]["time_s"] == pytest.approx(k * 0.1, abs=1e-9)
    tr = read_trace(tmp_path / "out" / "trace.csv")
    t = tr["time"]
    exact = np.maximum(math.sqrt(0.8) - 0.1 * t / 2, 0.0) ** 2
    np.testing.assert_allclose(tr["tank.level"], exact, rtol=0, atol=1e-12)
    assert tr["tank.state"][-1] == "west: empty" and tr["tank.state"][1] == "west: draining"
    assert tr["tank.empty"][-1] == 1 and tr["tank.steps"][-1] == k
    ref = simulate_fmu(str(tank3_fmu), stop_time=60.0, output_interval=0.1,
                       start_values={"level": 0.8}, output=["level", "empty", "steps"])
    np.testing.assert_allclose(ref["time"], t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref["level"], tr["tank.level"], rtol=1e-12, atol=1e-15)
    for name in ("empty", "steps"):
        np.testing.assert_array_equal(ref[name], tr[f"tank.{name}"], err_msg=name)
    run(sc, tmp_path / "again")
    assert (tmp_path / "again" / "trace.csv").read_bytes() == \
        (tmp_path / "out" / "trace.csv").read_bytes()


def test_events_info_and_validate_on_an_fmi3_unit(write, ball3_fmu, tmp_path, capsys):
    """An event turns the FMI 3.0 ball's surface (an Enumeration, by item name) to sand before
    its first bounce: it rests as on sand; info names FMI 3.0's types; validate says ok."""
    from orchestrator.cli import main
    _system(write, tmp_path, {"ball": (ball3_fmu, "end_at_rest = false", "")})
    sc = _scenario(write, 3.0, '["ball.bounces", "ball.surface"]',
                   extra='[[events]]\ntime = 0.2\nvariable = "ball.surface"\naction = '
                         '"override"\nvalue = "sand"\n')
    r = run(sc, tmp_path / "out")
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert r.status == "completed" and tr["ball.surface"][-1] == 3
    assert tr["ball.bounces"][-1] == rest_time(1.0, 0.3)[1]
    assert main(["validate", str(sc)]) == 0
    assert "ok: 1 unit" in capsys.readouterr().out
    assert main(["info", str(ball3_fmu)]) == 0
    out = capsys.readouterr().out
    assert "(FMI 3.0, co-simulation)" in out
    assert re.search(r"surface +input +Enumeration \(Surface\)", out)
    assert re.search(r"restitution\[1\.\.3\] +parameter +Float64", out)
    assert re.search(r"bounces +output +Int32", out)


def test_an_event_on_a_connected_enumeration_input_holds_in_fmi2_and_fmi3(
        write, ball_fmu, ball3_fmu, tmp_path):
    """An override on an input a connection feeds holds over the connection for its duration
    (once logged and lost for an Enumeration, the input being known by its type where it was
    looked up by its calls' type)."""
    _system(write, tmp_path, {
        "lead": (ball_fmu, "end_at_rest = false", ""),
        "two": (ball_fmu, "end_at_rest = false", ""),
        "three": (ball3_fmu, "end_at_rest = false", "")},
        connections=[("lead.phase", "two.leader_phase"), ("lead.phase", "three.leader_phase")])
    events = "".join(f'[[events]]\ntime = 0.1\nvariable = "{u}.leader_phase"\naction = '
                     f'"override"\nvalue = "resting"\nduration = 0.2\n' for u in ("two", "three"))
    r = run(_scenario(write, 0.6, '["lead.phase", "*.leader_phase_seen", "*.leader_phase"]',
                      extra=events), tmp_path / "out")
    assert r.status == "completed", r.status
    tr = read_trace(tmp_path / "out" / "trace.csv")
    t = tr["time"]
    held = (t > 0.1 + 1e-9) & (t < 0.3 - 1e-9)
    for u in ("two", "three"):
        assert np.all(tr[f"{u}.leader_phase_seen"][held] == 3), u
        after = t > 0.31
        np.testing.assert_array_equal(tr[f"{u}.leader_phase_seen"][after],
                                      tr["lead.phase"][after])


def test_an_fmi3_array_parameter_goes_through_ssp_and_back(write, ball3_fmu, tmp_path):
    """SSP has no arrays: the elements go one by one and are gathered again on import."""
    from orchestrator.ssp_export import export_ssp
    _system(write, tmp_path, {"ball": (ball3_fmu, "restitution = [0.7, 0.6, 0.2]", "")})
    sc = _scenario(write, 3.0, '["ball.h", "ball.bounces"]')
    export_ssp(load(sc), tmp_path / "b.ssp")
    sc2 = write("from_ssp.toml", sc.read_text().replace('"system.toml"', '"b.ssp"'))
    plan = load(sc2)
    got = {v.name: x for v, x in plan.start_values["ball"]}
    assert [got[f"restitution[{i}]"] for i in (1, 2, 3)] == [0.7, 0.6, 0.2]
    run(sc, tmp_path / "a")
    run(sc2, tmp_path / "b")
    assert (tmp_path / "a" / "trace.csv").read_bytes() == (tmp_path / "b" / "trace.csv").read_bytes()


def test_events_on_array_elements_and_messages_about_arrays(write, ball3_fmu, tmp_path):
    """A master-side modifier may take one element of an FMI 3.0 output array; a parameter
    array takes one value only as a whole array, and the message says so."""
    _system(write, tmp_path, {"ball": (ball3_fmu, "end_at_rest = false", "")})
    sc = _scenario(write, 0.5, '["ball.hv", "ball.h"]', extra='[[events]]\ntime = 0.2\n'
                   'variable = "ball.hv[1]"\naction = "bias"\nvalue = 10.0\n')
    assert run(sc, tmp_path / "out").status == "completed"
    tr = read_trace(tmp_path / "out" / "trace.csv")
    late = tr["time"] > 0.21
    np.testing.assert_allclose(tr["ball.hv[1]"][late], tr["ball.h"][late] + 10.0, atol=1e-12)
    _system(write, tmp_path, {"ball": (ball3_fmu, "restitution = 0.5", "")})
    with pytest.raises(ConfigError, match=r"one value for a vector of size 3; allowed: an "
                       r"array of 3 values \(an FMI 3.0 array is set whole\)"):
        load(_scenario(write, 1.0, '["ball.h"]'))
