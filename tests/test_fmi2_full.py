"""FMI 2.0, the parts valvesim's own units do not use, on the C test FMU fmus/c/ball.c: a
bouncing ball whose step ends the simulation when it comes to rest (fmi2Discard with
fmi2Terminated, FMI 2.0 section 4.2.3), or stops short without ending it; Enumeration and
String inputs, outputs, parameters and connections; their checks before the run; SSP."""
from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from orchestrator.api import load, run
from orchestrator.errors import ConfigError
from tests.conftest import read_trace

RESTITUTION = {"concrete": 0.8, "rubber": 0.9, "sand": 0.3}


def rest_time(h0: float, e: float, g: float = 9.81, v_rest: float = 0.1) -> tuple[float, int]:
    """When a ball dropped from h0 comes to rest, and after how many bounces: the fall,
    then a flight of 2 v_n / g after each bounce n at v_n = e^n v_0 until e^n v_0 < v_rest."""
    v0 = math.sqrt(2 * g * h0)
    t, n = math.sqrt(2 * h0 / g), 1
    while e ** n * v0 >= v_rest:
        t += 2 * e ** n * v0 / g
        n += 1
    return t, n


def _one_ball(write, ball_fmu, tmp_path, step=0.01, duration=10.0, parameters="",
              start="", algorithm="gauss-seidel", record='["ball.*"]', extra="", top=""):
    shutil.copy(ball_fmu, tmp_path / "ball.fmu")
    write("ball.toml", f"""
        [master]
        base_step = {step}
        algorithm = "{algorithm}"
        [units.ball]
        fmu = "ball.fmu"
        parameters = {{ {parameters} }}
        start = {{ {start} }}
        """)
    return write("run.toml", f"""
        system = "ball.toml"
        duration = {duration}
        {top}
        [record]
        signals = {record}
        {extra}
        """)


@pytest.mark.parametrize("surface,h0,step", [("concrete", 1.0, 0.01), ("rubber", 0.5, 0.003),
                                              ("sand", 2.0, 0.05)])
def test_a_ball_at_rest_ends_the_run_at_its_time_with_its_last_row_as_fmpy_does(
        write, ball_fmu, tmp_path, surface, h0, step):
    """The unit ends the run: status "ended by unit", exit 0, the trace complete to the
    unit's last successful time (the closed-form time of rest), every row as fmpy's."""
    from fmpy import simulate_fmu
    sc = _one_ball(write, ball_fmu, tmp_path, step=step,
                   start=f'h = {h0}, surface = "{surface}"')
    r = run(sc, tmp_path / "out")
    t_rest, n = rest_time(h0, RESTITUTION[surface])
    assert r.exit_code == 0
    assert r.status.startswith("ended by unit 'ball' at t = "), r.status
    assert r.metrics["ended_by"]["unit"] == "ball"
    assert r.metrics["ended_by"]["time_s"] == pytest.approx(t_rest, abs=1e-12)
    assert r.metrics["sim_time_s"] == r.metrics["ended_by"]["time_s"]
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert tr["time"][-1] == r.metrics["ended_by"]["time_s"]
    assert tr["ball.resting"][-1] == 1 and tr["ball.resting"][-2] == 0
    assert tr["ball.bounces"][-1] == n
    assert tr["ball.phase"][-1] == 3  # resting
    assert np.all(tr["ball.h"] >= -1e-12)
    # fmpy (its own master) on the same FMU: the same rows, to the bit
    ref = simulate_fmu(str(ball_fmu), stop_time=10.0, output_interval=step,
                       start_values={"h": h0, "surface": list(RESTITUTION).index(surface) + 1},
                       output=["h", "v", "bounces", "phase", "resting"])
    assert len(ref) == len(tr["time"])
    np.testing.assert_array_equal(ref["time"], tr["time"])
    for name in ("h", "v", "bounces", "phase", "resting"):
        np.testing.assert_array_equal(ref[name], tr[f"ball.{name}"], err_msg=name)


def test_a_ball_that_does_not_end_the_run_rests_to_the_end(write, ball_fmu, tmp_path):
    sc = _one_ball(write, ball_fmu, tmp_path, parameters="end_at_rest = false", duration=6.0)
    r = run(sc, tmp_path / "out")
    assert r.status == "completed" and r.exit_code == 0
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert tr["time"][-1] == pytest.approx(6.0)
    assert tr["ball.resting"][-1] == 1 and tr["ball.h"][-1] == 0.0


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_unit_that_ends_a_system_run_is_named_and_the_others_keep_their_rows(
        write, ball_fmu, tmp_path, algorithm):
    """Two balls, the follower on sand (it rests first) ending the run: every row up to its
    step is there, the last at its time of rest; under either algorithm."""
    sc = _two_balls(write, ball_fmu, tmp_path, algorithm=algorithm,
                    follower='start = { h = 1.0, surface = "sand" }')
    r = run(sc, tmp_path / "out")
    t_rest, _ = rest_time(1.0, 0.3)
    assert r.exit_code == 0 and r.status.startswith("ended by unit 'follower'"), r.status
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert tr["time"][-1] == pytest.approx(t_rest, abs=1e-12)
    k = int(t_rest // 0.01)
    np.testing.assert_allclose(tr["time"][:-1], np.arange(k + 1) * 0.01, atol=1e-12)
    assert "ended the simulation" in (tmp_path / "out" / "log.txt").read_text()


def test_a_step_that_stops_short_without_ending_the_run_is_a_failure_that_says_so(
        write, ball_fmu, tmp_path):
    sc = _one_ball(write, ball_fmu, tmp_path, parameters="discard_time = 0.2345")
    r = run(sc, tmp_path / "out")
    assert r.exit_code == 1
    f = r.metrics["failure"]
    assert f["unit"] == "ball" and f["fmi_status"] == "fmi2Discard" and f["function"] == \
        "fmi2DoStep"
    assert f["time_s"] == pytest.approx(0.23)
    assert "computed only up to t = 0.2345 s (fmi2LastSuccessfulTime)" in f["message"]
    assert "did not end the simulation (fmi2Terminated false)" in f["message"]
    assert "cannot step past discard_time" in f["message"]  # what the unit logged
    tr = read_trace(tmp_path / "out" / "trace.csv")  # the rows before it are kept
    assert tr["time"][-1] == pytest.approx(0.23)


def _two_balls(write, ball_fmu, tmp_path, algorithm="gauss-seidel", follower="",
               connections=None, record=None, extra=""):
    shutil.copy(ball_fmu, tmp_path / "ball.fmu")
    connections = connections or [("leader.phase", "follower.leader_phase"),
                                  ("leader.phase_name", "follower.leader")]
    conns = "\n".join(f'[[connections]]\nfrom = "{a}"\nto = "{b}"' for a, b in connections)
    write("balls.toml", f"""
        [master]
        base_step = 0.01
        algorithm = "{algorithm}"
        [units.leader]
        fmu = "ball.fmu"
        parameters = {{ label = "first, \\"the leader\\"", end_at_rest = false }}
        [units.follower]
        fmu = "ball.fmu"
        {follower}
        """ + conns + "\n")
    record = record or ('["*.h", "*.phase", "*.leader_phase_seen", "follower.leader_seen", '
                        '"leader.phase_name"]')
    return write("run.toml", f"""
        system = "balls.toml"
        duration = 3.0
        [record]
        signals = {record}
        {extra}
        """)


@pytest.mark.parametrize("algorithm,lag", [("gauss-seidel", 0), ("jacobi", 1)])
def test_enumerations_and_strings_pass_through_connections_and_are_recorded(
        write, ball_fmu, tmp_path, algorithm, lag):
    """The leader's phase (an Enumeration) and phase_name (a String, with a comma and quotes)
    reach the follower, which passes them on: equal row by row (Gauss-Seidel) or one step
    late (Jacobi); the trace keeps the String as text, signals.json names the items."""
    import json
    sc = _two_balls(write, ball_fmu, tmp_path, algorithm=algorithm,
                    follower='start = { h = 0.7, surface = "rubber" }')
    r = run(sc, tmp_path / "out")
    assert r.status == "completed", r.status
    tr = read_trace(tmp_path / "out" / "trace.csv")
    names = tr["leader.phase_name"]
    assert set(names) == {'first, "the leader": falling', 'first, "the leader": rising'}
    seen = tr["follower.leader_seen"]
    phase, seen_phase = tr["leader.phase"], tr["follower.leader_phase_seen"]
    n = len(names)
    np.testing.assert_array_equal(seen[1 + lag:], names[1:n - lag])
    np.testing.assert_array_equal(seen_phase[1 + lag:], phase[1:n - lag])
    assert set(np.unique(phase)) == {1, 2}
    # the leader (concrete, from 1 m) and the follower (rubber, from 0.7 m) bounce apart
    assert np.any(tr["leader.phase"] != tr["follower.phase"])
    signals = json.loads((tmp_path / "out" / "signals.json").read_text())
    assert signals["leader.phase"]["type"] == "Enumeration"
    assert signals["leader.phase"]["items"] == {"falling": 1, "rising": 2, "resting": 3}
    assert signals["leader.phase_name"]["type"] == "String"


def test_a_glob_records_the_enumerations_and_a_string_by_its_exact_name(write, ball_fmu,
                                                                          tmp_path):
    sc = _two_balls(write, ball_fmu, tmp_path, record='["leader.*", "follower.phase_name"]')
    plan = load(sc)
    assert "leader.phase" in plan.record and "leader.surface" in plan.record
    assert "leader.phase_name" not in plan.record and "leader.label" not in plan.record
    assert "follower.phase_name" in plan.record


def test_an_event_sets_an_enumeration_by_its_item_s_name(write, ball_fmu, tmp_path):
    """At t = 0.2 s, before the first bounce (at 0.4515 s), the surface turns to sand (the
    event names the item): the ball rests when and after as many bounces as on sand."""
    sc = _one_ball(write, ball_fmu, tmp_path, parameters="end_at_rest = false", duration=3.0,
                   extra='[[events]]\ntime = 0.2\nvariable = "ball.surface"\naction = '
                         '"override"\nvalue = "sand"\n')
    r = run(sc, tmp_path / "out")
    assert r.status == "completed", r.status
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert tr["ball.surface"][-1] == 3
    t_rest, n = rest_time(1.0, 0.3)
    resting = tr["time"][np.argmax(tr["ball.resting"] > 0)]
    assert resting == pytest.approx(math.ceil(t_rest / 0.01) * 0.01)
    assert tr["ball.bounces"][-1] == n


@pytest.mark.parametrize("where,text,match", [
    ("start", 'surface = 7', r"7 is not the value of an item of the Enumeration surface "
     r"\(Surface\).*allowed: one of its items: 1 \(concrete\), 2 \(rubber\) or 3 \(sand\)"),
    ("start", 'surface = "ice"', r"'ice' is not an item of the Enumeration surface"),
    ("start", 'surface = 1.5', r"the Enumeration surface \(Surface\) got 1.5"),
    ("start", "surface = true", r"the Enumeration surface \(Surface\) got true"),
    ("parameters", 'label = 3', r"label is String, got 3.*allowed: a string"),
    ("start", 'leader = 2', r"leader is String, got 2"),
])
def test_a_bad_enumeration_or_string_value_is_refused_before_the_run(write, ball_fmu, tmp_path,
                                                                      where, text, match):
    sc = _one_ball(write, ball_fmu, tmp_path, **{where: text})
    with pytest.raises(ConfigError, match=match) as e:
        load(sc)
    assert str(tmp_path / "ball.toml") in str(e.value)


@pytest.mark.parametrize("src,dst,match", [
    ("leader.phase", "follower.surface", r"leader.phase is an Enumeration of items 1 "
     r"\(falling\), 2 \(rising\) or 3 \(resting\), follower.surface one of 1 \(concrete\)"),
    ("leader.bounces", "follower.leader_phase", r"leader.bounces is Integer, "
     r"follower.leader_phase is Enumeration"),
    ("leader.phase_name", "follower.leader_phase", r"is String, .* is Enumeration"),
    ("leader.resting", "follower.leader", r"is Boolean, .* is String"),
])
def test_a_connection_between_other_types_or_other_enumerations_is_refused(
        write, ball_fmu, tmp_path, src, dst, match):
    sc = _two_balls(write, ball_fmu, tmp_path, connections=[(src, dst)])
    with pytest.raises(ConfigError, match=match):
        load(sc)


@pytest.mark.parametrize("top,extra,match", [
    ("", '[[events]]\ntime = 1.0\nvariable = "ball.surface"\naction = "bias"\nvalue = 1\n',
     r"cannot bias the Enumeration ball.surface.*allowed: override or reset"),
    ("", '[[events]]\ntime = 1.0\nvariable = "ball.surface"\naction = "override"\nvalue = 9\n',
     r"9 is not the value of an item"),
    ('stop_when = "ball.phase_name"', "", r"ball.phase_name is a String output"),
    ("", '[metrics]\nlast = "final(ball.phase_name)"\n', r"'ball.phase_name' is a String; allowed: .*a "
     r"reduction takes numbers"),
])
def test_events_stop_conditions_and_metrics_refuse_what_an_enumeration_or_string_cannot_do(
        write, ball_fmu, tmp_path, top, extra, match):
    sc = _one_ball(write, ball_fmu, tmp_path, extra=extra, top=top)
    with pytest.raises(ConfigError, match=match):
        load(sc)


def test_the_ball_system_exports_to_ssp_and_runs_from_it_bit_for_bit(write, ball_fmu,
                                                                     tmp_path):
    """Enumeration connectors and values in the SSP archive (its SSD valid against the SSP
    1.0 schemas), imported again: the same trace to the bit."""
    from orchestrator.ssp_export import export_ssp
    sc = _two_balls(write, ball_fmu, tmp_path, follower='start = { surface = "sand" }')
    plan = load(sc)
    archive = tmp_path / "balls.ssp"
    export_ssp(plan, archive)
    import zipfile
    with zipfile.ZipFile(archive) as z:
        ssd = z.read("SystemStructure.ssd").decode()
        ssv = z.read("resources/follower.ssv").decode()
    assert '<ssc:Enumeration name="Phase"/>' in ssd
    assert '<ssc:Item name="sand" value="3"/>' in ssd
    assert '<ssv:Enumeration value="sand" name="Surface"/>' in ssv
    r1 = run(sc, tmp_path / "toml")
    sc2 = write("from_ssp.toml", sc.read_text().replace('"balls.toml"', '"balls.ssp"'))
    r2 = run(sc2, tmp_path / "ssp")
    assert r1.status == r2.status and r1.status.startswith("ended by unit 'follower'")
    assert (tmp_path / "toml" / "trace.csv").read_bytes() == \
        (tmp_path / "ssp" / "trace.csv").read_bytes()


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_slower_unit_s_rows_are_those_the_readme_says(write, ball_fmu, tmp_path, algorithm):
    """The ball stepping every 0.03 s on a 0.01 s base step, against the ball on a 0.03 s base
    step (its values at 0, 0.03, 0.06, ...): under Gauss-Seidel the rows of 0.01 and 0.02 s
    already show its outputs at 0.03 s (the end of its current step); under Jacobi they show
    those at 0 s (its latest step end), and the row of 0.03 s those at 0.03 s."""
    shutil.copy(ball_fmu, tmp_path / "ball.fmu")
    for name, base, step in (("slow", 0.01, 0.03), ("ref", 0.03, 0.03)):
        write(f"{name}.toml", f"""
            [master]
            base_step = {base}
            algorithm = "{algorithm}"
            [units.ball]
            fmu = "ball.fmu"
            step = {step}
            parameters = {{ end_at_rest = false }}
            """)
        write(f"run_{name}.toml", f"""
            system = "{name}.toml"
            duration = 0.3
            [record]
            signals = ["ball.h"]
            """)
        assert run(tmp_path / f"run_{name}.toml", tmp_path / name).status == "completed"
    slow = read_trace(tmp_path / "slow" / "trace.csv")["ball.h"]
    ref = read_trace(tmp_path / "ref" / "trace.csv")["ball.h"]
    assert len(slow) == 31 and len(ref) == 11
    k = np.arange(31)
    at = np.ceil(k / 3).astype(int) if algorithm == "gauss-seidel" else k // 3
    np.testing.assert_array_equal(slow, ref[at])


def test_plot_leaves_strings_out_with_a_note_and_draws_enumerations_as_steps(
        write, ball_fmu, tmp_path, capsys):
    from analysis.traces import plot_signals
    from orchestrator.cli import main
    sc = _two_balls(write, ball_fmu, tmp_path)
    assert run(sc, tmp_path / "out").status == "completed"
    fig, notes = plot_signals([tmp_path / "out"], ["*"], with_notes=True)
    assert any(n.startswith("Strings not plotted: follower.leader_seen") for n in notes), notes
    lines = [ln for ax in fig.axes for ln in ax.get_lines()]
    steps = {ln.get_label(): ln.get_drawstyle() for ln in lines}
    assert steps["phase"] == "steps-post" and steps["h"] == "default", steps
    assert main(["plot", str(tmp_path / "out")]) == 0
    assert main(["plot", str(tmp_path / "out")]) == 2
    assert "the figure (plot's default) " in capsys.readouterr().err


def test_the_messages_name_strings_enumerations_and_origins_as_they_are(write, ball_fmu,
                                                                         tmp_path, capsys):
    """A glob that matches only Strings says how Strings are recorded; an Enumeration cannot
    stop a run (its items are all non-zero); --set stop_when is blamed on the command line;
    true is written true; info lists the Enumerations' items."""
    from orchestrator.cli import main
    sc = _two_balls(write, ball_fmu, tmp_path, record='["*.phase_name"]')
    with pytest.raises(ConfigError, match=r"'\*.phase_name' matches only Strings "
                       r"\(follower.phase_name, leader.phase_name\), and a String is recorded "
                       r"by its exact name.*allowed: their exact names, e.g. "
                       r"follower.phase_name"):
        load(sc)
    sc = _one_ball(write, ball_fmu, tmp_path, top='stop_when = "ball.phase"')
    with pytest.raises(ConfigError, match=r"stop_when: ball.phase is an Enumeration output "
                       r"\(its items are numbers, none of them false"):
        load(sc)
    sc = _one_ball(write, ball_fmu, tmp_path)
    with pytest.raises(ConfigError, match=r"command line \(--set\): --set stop_when: "
                       r"ball.phase_name is a String output"):
        load(sc, sets=['stop_when="ball.phase_name"'])
    with pytest.raises(ConfigError, match=r"the Enumeration surface \(Surface\) got true;"):
        load(sc, sets=["ball.surface=true"])
    assert main(["info", str(ball_fmu)]) == 0
    out = capsys.readouterr().out
    assert "enumerations:\n  Surface: 1 concrete, 2 rubber, 3 sand\n  Phase: 1 falling, " \
        "2 rising, 3 resting" in out


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_around_a_ring_the_first_row_holds_each_state_s_start(write, c_fmu, tmp_path,
                                                             algorithm):
    """Two C masses in a ring of connections (no direct feedthrough): the unit initialised
    first reads its neighbour's position before that neighbour is read, and once got 0 there
    (x_other 0 and a coupling force of the wrong sign in the row at t = 0); it now gets the
    neighbour's start value."""
    shutil.copy(c_fmu, tmp_path / "mass.fmu")
    write("ring.toml", f"""
        [master]
        base_step = 0.01
        algorithm = "{algorithm}"
        [units.m1]
        fmu = "mass.fmu"
        start = {{ x = 0.1 }}
        [units.m2]
        fmu = "mass.fmu"
        start = {{ x = 0.2 }}
        [[connections]]
        from = "m1.x"
        to = "m2.x_other"
        [[connections]]
        from = "m2.x"
        to = "m1.x_other"
        """)
    sc = write("run.toml", 'system = "ring.toml"\nduration = 0.05\n[record]\n'
               'signals = ["*.x", "*.x_other", "*.f_coupling"]\n')
    assert run(sc, tmp_path / "out").status == "completed"
    tr = read_trace(tmp_path / "out" / "trace.csv")
    assert tr["m1.x_other"][0] == 0.2 and tr["m2.x_other"][0] == 0.1
    assert tr["m1.f_coupling"][0] == pytest.approx(5.0 * (0.2 - 0.1))
    assert tr["m2.f_coupling"][0] == pytest.approx(5.0 * (0.1 - 0.2))
