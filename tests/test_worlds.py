"""Worlds (orchestrator/world.py) and scenarios that extend others: a world's values go over
the scenario's [set] and under --set, only for the units the system has, effect by effect; the
realistic world's file names a source for every effect; a bad world, effect or value is
refused naming the file and key; every result names its world."""
from __future__ import annotations

import pytest

from orchestrator.api import load
from orchestrator.errors import ConfigError, Problems
from orchestrator.world import METHOD as METHOD_KIND, WORLDS_DIR, load_world
from test_bad_input import GOOD_SYSTEM

SYSTEM = GOOD_SYSTEM  # a lowpass unit a and an oscillator m (tests/test_bad_input.py)
def _preset(kind: str, parts: dict) -> str:
    """A world's ("effects") or a method's ("fixes") file: each part's description and its
    [set]."""
    out = [f'description = "a test {kind}"']
    for name, (what, sets) in parts.items():
        out += [f"[{kind}.{name}]", f'description = "{what}"', 'source = "chosen"',
                f"[{kind}.{name}.set]", *(f'"{k}" = {v}' for k, v in sets.items())]
    return "\n".join(out) + "\n"


WORLD = _preset("effects", {
    "slow": ("a slower filter", {"a.tau": "[2.0, 2.0, 2.0, 2.0, 2.0, 2.0]"}),
    "stiff": ("a stiffer spring, and a unit the system lacks",
              {"m.stiffness": "9.0", "vehicle.mass": "1.0"})})


def _start(plan, unit, name):
    """A start value by name; a vector's elements (name[1], ...) as a list."""
    vals = [value for var, value in plan.start_values[unit]
            if var.name == name or var.name.startswith(name + "[")]
    return vals[0] if len(vals) == 1 else (vals or None)


@pytest.fixture
def files(write):
    write("system.toml", SYSTEM)
    world = write("test_world.toml", WORLD)
    return write, world


def test_a_world_goes_over_the_scenario_and_under_the_command_line(files):
    write, world = files
    sc = write("scenario.toml", f'system = "system.toml"\nduration = 1.0\nworld = "{world}"\n'
                                '[set]\n"a.tau" = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n')
    plan = load(sc)
    assert _start(plan, "a", "tau")[0] == 2.0 and _start(plan, "m", "stiffness") == 9.0
    assert plan.labels["world"] == str(world)
    assert plan.scenario.set_prefix["a.tau"] == "effects.slow.set."
    plan = load(sc, ["a.tau=[0.25, 0.25, 0.25, 0.25, 0.25, 0.25]"])  # the command line has the last word
    assert _start(plan, "a", "tau")[0] == 0.25
    plan = load(sc, [f"world={world}:stiff"])  # one effect alone
    assert _start(plan, "a", "tau")[0] == 0.5 and _start(plan, "m", "stiffness") == 9.0
    plan = load(sc, ["world=ideal"])
    assert _start(plan, "a", "tau")[0] == 0.5 and plan.labels["world"] == "ideal"
    # spaces dropped, the effects in the file's order: one name for one world
    plan = load(sc, [f"world={world}: stiff , slow"])
    assert plan.labels["world"] == f"{world}:slow,stiff"


def test_a_world_file_a_scenario_names_is_found_from_its_folder_and_named_absolutely(files,
                                                                                     tmp_path):
    write, world = files
    sc = write("scenario.toml", 'system = "system.toml"\nduration = 1.0\n'
                                'world = "test_world.toml:stiff"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    import os
    cwd = os.getcwd()
    os.chdir(elsewhere)
    try:
        plan = load(sc)
    finally:
        os.chdir(cwd)
    assert plan.labels["world"] == f"{world.resolve()}:stiff"
    # the unit the system lacks is said, not silently dropped
    assert any("no unit 'vehicle'" in w and "stiff" in w for w in plan.warnings)


@pytest.mark.parametrize("world, what", [
    ("nowhere", "no world 'nowhere'"),
    ("{world}:fast", "no effect 'fast' in test_world.toml; allowed: slow, stiff (or none"),
    ("{world}:", "no effect after the colon; allowed: slow, stiff"),
    ("{world}:slow,slow", "'slow' is named twice"),
    ("ideal:slow", "the ideal world has no effects"),
])
def test_a_bad_world_or_effect_is_refused_with_what_is_allowed(files, world, what):
    write, path = files
    sc = write("scenario.toml", 'system = "system.toml"\nduration = 1.0\n')
    with pytest.raises(ConfigError) as e:
        load(sc, [f"world={world.format(world=path)}"])
    assert what in str(e.value), str(e.value)


def test_a_bad_value_in_a_world_file_names_the_file_and_key(files):
    write, _ = files
    bad = write("bad.toml", WORLD.replace('"m.stiffness" = 9.0', '"m.stiffness" = "soft"'))
    sc = write("scenario.toml", f'system = "system.toml"\nduration = 1.0\nworld = "{bad}"\n')
    with pytest.raises(ConfigError) as e:
        load(sc)
    assert "bad.toml" in str(e.value) and "effects.stiff.set.m.stiffness" in str(e.value)


def test_the_realistic_world_names_a_source_and_a_description_for_every_effect():
    p = Problems()
    w = load_world(str(WORLDS_DIR / "realistic.toml"), p)
    assert not p and len(w.effects) >= 12
    for name, e in w.effects.items():
        assert len(e.source) > 20 and len(e.description) > 20 and e.set, name
    # the built-in realistic scenarios run in it, their systems' units only
    plan = load("valve_grasp_perturbed_realistic")
    assert plan.labels["world"] == "realistic"
    assert _start(plan, "navigation", "dvl_sigma") == 0.01  # over the base's 0.0015
    assert "valve" not in plan.units  # its effects left out, no problem raised
    assert load("valve_turn_realistic").scenario.set["valve.breakaway_torque"] == 5.0


def test_the_robust_method_names_a_source_for_every_fix_and_reaches_the_units():
    """The built-in method (issue 30): every fix with its description, its source and values
    the scenario's units take; robust:-FIX leaves that fix's values at the paper's."""
    p = Problems()
    m = load_world("robust", p, kind=METHOD_KIND)
    assert not p and {"biases", "calibration", "delayed", "relock"} <= set(m.effects)
    for name, e in m.effects.items():
        assert len(e.source) > 40 and len(e.description) > 20 and e.set, name
    plan = load("valve_grasp_perturbed_realistic", ["method=robust"])
    assert plan.labels["method"] == "robust"
    assert _start(plan, "navigation", "dvl_bias_prior") == 0.0035
    assert _start(plan, "navigation", "delayed_fusion") in (True, 1)
    plan = load("valve_turn_robust")  # the README's main command: the whole task with it
    assert plan.labels["method"] == "robust" and plan.labels["world"] == "realistic"
    assert _start(plan, "vision", "hand_camera") in (True, 1)
    plan = load("valve_grasp_perturbed_realistic", ["method=robust:-biases"])
    assert _start(plan, "navigation", "dvl_bias_prior") in (None, 0.0)  # the default
    assert _start(plan, "navigation", "manoeuvre_window") > 0


def test_a_scenario_extends_another_merging_its_tables(files):
    write, _ = files
    write("base.toml", 'system = "system.toml"\nduration = 2.0\nseed = 3\n'
                       '[set]\n"a.tau[1]" = 0.5\n"m.stiffness" = 2.0\n'
                       '[[events]]\ntime = 0.5\nvariable = "a.u[1]"\naction = "override"\n'
                       'value = 1.0\n')
    sc = write("child.toml", 'extends = "base.toml"\nduration = 1.0\n[set]\n"m.stiffness" = 4.0\n'
                             '[[events]]\ntime = 0.7\nvariable = "a.u[1]"\naction = "reset"\n')
    plan = load(sc)
    assert plan.scenario.duration == 1.0 and plan.scenario.seed == 3
    assert _start(plan, "a", "tau") == 0.5 and _start(plan, "m", "stiffness") == 4.0
    assert [e.time for e in plan.scenario.events] == [0.5, 0.7]


def test_an_extends_cycle_or_a_missing_base_is_refused(files):
    write, _ = files
    write("one.toml", 'extends = "two.toml"\nsystem = "system.toml"\nduration = 1.0\n')
    two = write("two.toml", 'extends = "one.toml"\n')
    with pytest.raises(ConfigError) as e:
        load(two)
    assert "a cycle" in str(e.value)
    lost = write("lost.toml", 'extends = "nowhere_at_all"\n')
    with pytest.raises(ConfigError) as e:
        load(lost)
    assert "extends" in str(e.value) and "no scenario 'nowhere_at_all'" in str(e.value)


def test_an_extended_scenario_s_problems_are_named_in_its_own_file(files, tmp_path):
    """A base in a subfolder: found from the child's folder (not the working directory), its
    relative system from its own folder, its bad value named in its file, the child's event
    numbered in the child."""
    write, _ = files
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "base.toml").write_text('system = "../system.toml"\nduration = 2.0\n'
                                   '[set]\n"m.stiffness" = "soft"\n')
    child = write("child.toml", 'extends = "sub/base.toml"\n[[events]]\ntime = 0.5\n'
                                'variable = "a.u[1]"\naction = "explode"\n')
    with pytest.raises(ConfigError) as e:
        load(child)
    text = str(e.value)
    assert f"{sub / 'base.toml'}: set.m.stiffness" in text  # the base's own problem
    assert f"{child}: events[0].action" in text               # the child's, by its index
    (sub / "base.toml").write_text('system = "../system.toml"\nduration = 2.0\n')
    plan = load(child.with_name("ok.toml").write_text('extends = "sub/base.toml"\n') and
                child.with_name("ok.toml"))
    assert plan.scenario.duration == 2.0 and "m" in plan.units


METHOD = _preset("fixes", {
    "quick": ("a quicker filter", {"a.tau": "[0.1, 0.1, 0.1, 0.1, 0.1, 0.1]"}),
    "soft": ("a softer spring", {"m.stiffness": "3.0"})})


def test_all_but_some_effects_leave_those_out_under_one_name(files):
    """``NAME:-A`` (an ablation's or a leave-one-out budget's): every part but A, written
    ``NAME:-A`` in the file's order; named and left-out parts together are refused."""
    write, world = files
    sc = write("scenario.toml", 'system = "system.toml"\nduration = 1.0\n'
                                '[set]\n"a.tau" = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n')
    plan = load(sc, [f"world={world}:-stiff"])
    assert _start(plan, "a", "tau")[0] == 2.0 and _start(plan, "m", "stiffness") != 9.0
    assert plan.labels["world"] == f"{world}:-stiff"
    plan = load(sc, [f"world={world}: -stiff, -slow"])  # every part left out: none applied
    assert plan.labels["world"] == f"{world}:-slow,-stiff"
    assert _start(plan, "a", "tau")[0] == 0.5
    for bad, what in ((f"{world}:slow,-stiff", "mixes effects named and left out"),
                      (f"{world}:-fast", "no effect 'fast'")):
        with pytest.raises(ConfigError) as e:
            load(sc, [f"world={bad}"])
        assert what in str(e.value), str(e.value)


def test_a_method_goes_over_the_world_and_under_the_command_line(files, tmp_path):
    """A method's fixes set their values over the world's (both over the scenario's [set]),
    ``--set`` over all; every result names its method, and a results folder's scenario keeps
    it for a rerun; the paper's method (none) is the default."""
    write, world = files
    method = write("test_method.toml", METHOD.replace('"a.tau" = [0.1', '"a.tau" = [0.3'))
    sc = write("scenario.toml", f'system = "system.toml"\nduration = 1.0\nworld = "{world}"\n'
                                f'method = "{method}"\n')
    plan = load(sc)
    assert _start(plan, "a", "tau")[0] == 0.3  # the fix over the world's 2.0
    assert _start(plan, "m", "stiffness") == 3.0  # ... and over its 9.0
    assert plan.labels["method"] == str(method) and plan.labels["world"] == str(world)
    assert plan.scenario.set_prefix["m.stiffness"] == "fixes.soft.set."
    plan = load(sc, [f"method={method}:-soft"])  # the ablation: the soft fix off
    assert _start(plan, "m", "stiffness") == 9.0 and plan.labels["method"] == f"{method}:-soft"
    plan = load(sc, ["method=paper", "m.stiffness=4.0"])
    assert plan.labels["method"] == "paper" and _start(plan, "m", "stiffness") == 4.0
    assert _start(plan, "a", "tau")[0] == 2.0
    for bad, what in (("nowhere", "no method 'nowhere'"), (f"{method}:slow", "no fix 'slow'"),
                      ("paper:quick", "the paper method has no fixes")):
        with pytest.raises(ConfigError) as e:
            load(sc, [f"method={bad}"])
        assert what in str(e.value), str(e.value)
    from orchestrator.api import run
    from orchestrator.config import read_toml
    out = tmp_path / "run"
    run(sc, out, [f"method={method}:quick"])
    kept = read_toml(out / "scenario.toml", Problems())
    assert kept["method"] == f"{method.resolve()}:quick" and kept["set"]["a.tau"][0] == 0.3
    assert load(out / "scenario.toml").labels["method"] == f"{method.resolve()}:quick"
