"""Bad input is refused before the run, every problem at once, each naming the file, the key
and what is allowed; the CLI exits non-zero with no traceback."""
import re

import pytest

from models.framework.build import builtin_units
from orchestrator.api import load
from orchestrator.cli import main
from orchestrator.config import SYSTEMS_DIR, builtin_names
from orchestrator.errors import ConfigError

SYSTEM_NAMES = builtin_names(SYSTEMS_DIR)

GOOD_SYSTEM = """
[master]
base_step = 0.01

[units.a]
fmu = "lowpass"

[units.m]
fmu = "oscillator"

[[connections]]
from = "a.y[1]"
to = "m.x_other"
"""
GOOD_SCENARIO = 'system = "system.toml"\nduration = 1.0\n'


def problems_of(write, system=GOOD_SYSTEM, scenario=GOOD_SCENARIO, sets=()):
    write("system.toml", system)
    sc = write("scenario.toml", scenario)
    with pytest.raises(ConfigError) as e:
        load(sc, sets)
    return [str(p) for p in e.value.problems], sc.parent


def test_the_good_files_load(write):
    write("system.toml", GOOD_SYSTEM)
    plan = load(write("scenario.toml", GOOD_SCENARIO))
    assert plan.order == ["a", "m"] and plan.n_steps == 100


@pytest.mark.parametrize("edit, file, key, what, allowed", [
    # unknown keys, in the system and in the scenario
    (("system", "base_step = 0.01", "base_step = 0.01\nbase_stp = 2"), "system.toml",
     "master.base_stp", "unknown key", "base_step, algorithm, order"),
    (("scenario", "duration = 1.0", "duration = 1.0\nseeed = 3"), "scenario.toml", "seeed",
     "unknown key", "system, description, seed"),
    # wrong types
    (("system", "base_step = 0.01", 'base_step = "fast"'), "system.toml", "master.base_step",
     "is not a number > 0", "a number > 0"),
    (("scenario", "duration = 1.0", "duration = -1.0"), "scenario.toml", "duration",
     "is not a number > 0", "a number > 0"),
    (("system", 'fmu = "lowpass"', 'fmu = 3'), "system.toml", "units.a.fmu",
     "is not a string", "a string"),
    # a missing FMU file, an unknown built-in unit
    (("system", 'fmu = "lowpass"', 'fmu = "nowhere/gone.fmu"'), "system.toml", "units.a.fmu",
     "FMU file 'nowhere/gone.fmu' not found", "an existing .fmu file"),
    (("system", 'fmu = "lowpass"', 'fmu = "lopass"'), "system.toml", "units.a.fmu",
     "'lopass' is not a built-in unit", "lowpass"),
    # unknown variable in a connection
    (("system", 'from = "a.y[1]"', 'from = "a.why[1]"'), "system.toml", "connections[0].from",
     "unit 'a' has no variable 'why[1]'", "y[1]"),
    (("system", 'to = "m.x_other"', 'to = "q.x_other"'), "system.toml", "connections[0].to",
     "unknown unit 'q'", "a, m"),
    # mismatched vector sizes
    (("system", 'from = "a.y[1]"', 'from = "a.y"'), "system.toml", "connections[0]",
     "a.y has 6 elements, m.x_other has 1", "connections between variables of the same size"),
    (("system", 'fmu = "lowpass"', 'fmu = "lowpass"\nparameters = { tau = [0.1, 0.2] }'),
     "system.toml", "units.a.parameters.tau", "2 values for a vector of size 6",
     "an array of 6 values"),
    # direction of a connection
    (("system", 'to = "m.x_other"', 'to = "m.x"'), "system.toml", "connections[0].to",
     "m.x is an output, not an input", "inputs of m: x_other, f_ext"),
    # step not a multiple of the base step
    (("system", 'fmu = "oscillator"', 'fmu = "oscillator"\nstep = 0.025'), "system.toml",
     "units.m.step", "0.025 s is not an integer multiple of master.base_step = 0.01 s",
     "k * 0.01 for k = 1, 2, ..."),
    # events on variables that do not exist, or cannot be set during the run
    (("scenario", "duration = 1.0", 'duration = 1.0\n[[events]]\ntime = 0.5\n'
      'variable = "m.f_extt"\naction = "override"\nvalue = 1.0'), "scenario.toml",
     "events[0].variable", "unit 'm' has no variable 'f_extt'", "f_ext"),
    (("scenario", "duration = 1.0", 'duration = 1.0\n[[events]]\ntime = 0.5\n'
      'variable = "m.mass"\naction = "override"\nvalue = 1.0'), "scenario.toml",
     "events[0].variable", "m.mass is a fixed parameter and cannot be changed during the run",
     "inputs, outputs and tunable parameters"),
    (("scenario", "duration = 1.0", 'duration = 1.0\n[[events]]\ntime = 0.5\n'
      'variable = "m.f_ext"\naction = "nudge"\nvalue = 1.0'), "scenario.toml",
     "events[0].action", "'nudge' is not an action", "override, bias, reset"),
    (("scenario", "duration = 1.0", 'duration = 1.0\n[[events]]\ntime = 0.5\n'
      'variable = "m.f_ext"\naction = "bias"'), "scenario.toml", "events[0].value",
     "missing: action 'bias' needs a value", "a number"),
    # recording, metrics, stop condition
    (("scenario", "duration = 1.0", 'duration = 1.0\n[record]\nsignals = ["z.*"]'),
     "scenario.toml", "record.signals[0]", "'z.*' matches no variable", "glob patterns"),
    (("scenario", "duration = 1.0", 'duration = 1.0\n[metrics]\npeak = "maximum(m.x)"'),
     "scenario.toml", "metrics.peak", "'maximum(m.x)' is not a reduction", "max_abs"),
    (("scenario", "duration = 1.0", 'duration = 1.0\nstop_when = "m.mass"'),
     "scenario.toml", "stop_when", "m.mass is not a scalar output", "a scalar output"),
    # the system named by the scenario
    (("scenario", 'system = "system.toml"', 'system = "missing.toml"'), "scenario.toml",
     "system", "system 'missing.toml' not found", "a built-in system: " + ", ".join(SYSTEM_NAMES)),
    # not TOML at all
    (("system", "[master]", "[master"), "system.toml", "", "not valid TOML", ""),
])
def test_each_bad_input_is_named_with_file_key_and_allowed(write, edit, file, key, what, allowed):
    which, old, new = edit
    system, scenario = GOOD_SYSTEM, GOOD_SCENARIO
    if which == "system":
        assert old in system
        system = system.replace(old, new, 1)
    else:
        assert old in scenario
        scenario = scenario.replace(old, new, 1)
    problems, folder = problems_of(write, system, scenario)
    prefix = f"{folder / file}: {key}: " if key else f"{folder / file}: "
    hits = [p for p in problems if p.startswith(prefix) and what in p]
    assert hits, problems
    if allowed:
        assert "; allowed: " in hits[0] and allowed in hits[0].split("; allowed: ")[1], hits[0]


def test_every_problem_is_reported_at_once(write):
    system = GOOD_SYSTEM.replace("base_step = 0.01", "base_step = 0.01\nspeed = 1") \
        .replace('to = "m.x_other"', 'to = "m.nothing"')
    scenario = GOOD_SCENARIO + '[[events]]\ntime = 0.1\nvariable = "m.gone"\naction = "reset"\n'
    problems, folder = problems_of(write, system, scenario)
    assert len(problems) == 3, problems
    assert problems[0].startswith(f"{folder / 'system.toml'}: master.speed: unknown key")
    assert any(p.startswith(f"{folder / 'system.toml'}: connections[0].to: unit 'm' has no "
                            "variable 'nothing'") for p in problems)
    assert any(p.startswith(f"{folder / 'scenario.toml'}: events[0].variable: unit 'm' has no "
                            "variable 'gone'") for p in problems)


def test_algebraic_loop_at_initialisation_is_named(write):
    system = """
        [master]
        base_step = 0.01
        [units.p]
        fmu = "panel"
        [units.q]
        fmu = "panel"
        [[connections]]
        from = "p.handle_angle[1]"
        to = "q.handle_turn[1]"
        [[connections]]
        from = "q.handle_angle[1]"
        to = "p.handle_turn[1]"
    """
    problems, folder = problems_of(write, system)
    loop = [p for p in problems if "algebraic loop" in p]
    assert loop, problems
    a, b = r"p\.handle_angle\[1\] -> q\.handle_turn\[1\]", \
        r"q\.handle_angle\[1\] -> p\.handle_turn\[1\]"
    assert re.search(rf"{a} -> {b} -> |{b} -> {a} -> |handle_turn\[1\] -> ", loop[0]), loop[0]
    assert "allowed: break the loop" in loop[0] and "or the Jacobi algorithm" in loop[0]


def test_declared_order_against_feedthrough_is_refused(write):
    # m.f_coupling depends directly on m.x_other, which a provides, and is used onward:
    # a must step before m
    system = GOOD_SYSTEM.replace("base_step = 0.01", 'base_step = 0.01\norder = ["m", "a"]') \
        + '[[connections]]\nfrom = "m.f_coupling"\nto = "a.u[2]"\n'
    problems, folder = problems_of(write, system)
    assert problems == [f"{folder / 'system.toml'}: master.order: m comes before a, but an "
                        "output of m depends directly on an input that a provides; allowed: an "
                        "order with a before m"]
    write("system.toml", system.replace('order = ["m", "a"]', 'order = ["a", "m"]'))
    assert load(folder / "scenario.toml").order == ["a", "m"]


def test_command_line_overrides_are_checked(write):
    problems, _ = problems_of(write, sets=["m.mas=2.0"])
    assert any(p.startswith("command line (--set): --set m.mas") and "no variable 'mas'" in p
               for p in problems), problems
    write("system.toml", GOOD_SYSTEM)
    sc = write("scenario.toml", GOOD_SCENARIO)
    for bad, what in [("m.mass", "no '='"), ("m.mass=fast", "not a TOML value"),
                      ("duration=-2", "is not a number > 0"), ("mass=2", "not a unit.variable")]:
        with pytest.raises(ConfigError, match=re.escape(what)):
            load(sc, [bad])


def test_cli_prints_one_paragraph_without_traceback_and_exits_2(write, capsys):
    write("system.toml", GOOD_SYSTEM.replace('to = "m.x_other"', 'to = "m.x_othr"'))
    sc = write("scenario.toml", GOOD_SCENARIO)
    for cmd in (["validate", str(sc)], ["run", str(sc), "--quiet"]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err
        assert "connections[0].to: unit 'm' has no variable 'x_othr'; allowed: x_other" in err
    assert main(["run", "no_such_scenario"]) == 2
    err = capsys.readouterr().err
    assert "no scenario 'no_such_scenario'" in err and "two_mass" in err
    assert main(["info", "nothing.fmu"]) == 2
    assert "FMU file not found" in capsys.readouterr().err
    assert main(["build", "nounit"]) == 2
    assert "unknown unit(s) nounit; allowed: " + ", ".join(builtin_units()) \
        in capsys.readouterr().err
