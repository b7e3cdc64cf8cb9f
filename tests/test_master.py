"""The master: coupling accuracy against an analytic solution, libcosim's event semantics,
multi-rate stepping, Gauss-Seidel and Jacobi, start-up order, faults and determinism."""
import json
import math

import numpy as np
import pytest
from scipy.linalg import expm

from orchestrator.api import load, run
from orchestrator.errors import ConfigError
from conftest import read_trace


def run_files(write, tmp_path, system: str, scenario: str, sets=(), out="out"):
    write("system.toml", system)
    sc = write("scenario.toml", scenario)
    result = run(sc, out=tmp_path / out, sets=sets)
    return result, read_trace(tmp_path / out / "trace.csv")


# ----------------------------------------------------------------------------- convergence
def two_mass_exact(t, m1=1.0, k1=10.0, m2=2.0, k2=20.0, kc=5.0, x10=0.1):
    K = np.array([[k1 + kc, -kc], [-kc, k2 + kc]])
    Minv = np.diag([1 / m1, 1 / m2])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, np.zeros((2, 2))]])
    z0 = np.array([x10, 0.0, 0.0, 0.0])
    return np.array([expm(A * ti) @ z0 for ti in t])


TWO_MASS = """
[master]
base_step = {h}
algorithm = "{alg}"

[units.mass1]
fmu = "{cfmu}"
parameters = {{ mass = 1.0, stiffness = 10.0, coupling = 5.0, substeps = 20 }}
start = {{ x = 0.1 }}

[units.mass2]
fmu = "oscillator"
parameters = {{ mass = 2.0, stiffness = 20.0, coupling = 5.0 }}

[[connections]]
from = "mass1.x"
to = "mass2.x_other"

[[connections]]
from = "mass2.x"
to = "mass1.x_other"
"""


def coupling_errors(write, tmp_path, c_fmu, algorithm, steps):
    """Largest error of the coupled two-mass run against the analytic solution, per step."""
    errors = []
    for h in steps:
        res, tr = run_files(write, tmp_path, TWO_MASS.format(h=h, alg=algorithm, cfmu=c_fmu),
                            'system = "system.toml"\nduration = 5.0\n'
                            '[record]\nsignals = ["mass1.x", "mass2.x"]\n',
                            out=f"{algorithm}-h{h}")
        assert res.status == "completed"
        exact = two_mass_exact(tr["time"])
        errors.append(max(np.abs(tr["mass1.x"] - exact[:, 0]).max(),
                          np.abs(tr["mass2.x"] - exact[:, 1]).max()))
    return errors


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_c_and_python_units_coupled_converge_at_first_order(write, tmp_path, c_fmu, algorithm):
    """Zero-order-hold coupling of two exactly (or RK4-finely) integrated subsystems has a
    global error of O(h): halving the step halves the error."""
    steps = [0.04, 0.02, 0.01, 0.005]
    errors = coupling_errors(write, tmp_path, c_fmu, algorithm, steps)
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert 0.9 < order < 1.1, (errors, order)
    # at h = 5 ms, of the 0.1 m amplitude: measured 0.68 % (Gauss-Seidel), 1.58 % (Jacobi)
    assert errors[-1] < {"gauss-seidel": 1e-3, "jacobi": 2e-3}[algorithm]


def test_gauss_seidel_couples_more_accurately_than_jacobi(write, tmp_path, c_fmu):
    """Gauss-Seidel hands the second unit the first one's new output: a smaller error
    constant at the same order."""
    steps = [0.02, 0.01]
    gs = coupling_errors(write, tmp_path, c_fmu, "gauss-seidel", steps)
    jac = coupling_errors(write, tmp_path, c_fmu, "jacobi", steps)
    assert all(g < 0.6 * j for g, j in zip(gs, jac)), (gs, jac)


# ----------------------------------------------------------------------------- events
CHAIN = """
[master]
base_step = 0.01
algorithm = "{alg}"

[units.a]
fmu = "lowpass"

[units.b]
fmu = "lowpass"

[[connections]]
from = "a.y"
to = "b.u"
"""


def test_events_follow_libcosim_semantics(write, tmp_path):
    scenario = """
        system = "system.toml"
        duration = 0.8
        [[events]]
        time = 0.1
        variable = "a.u[1]"
        action = "override"
        value = 1.0
        [[events]]
        time = 0.2
        variable = "a.u[1]"
        action = "bias"
        value = 0.5
        [[events]]
        time = 0.3
        variable = "a.u[1]"
        action = "reset"
        [[events]]
        time = 0.4
        variable = "b.u[1]"
        action = "bias"
        value = 2.0
        [[events]]
        time = 0.5
        variable = "a.y[2]"
        action = "override"
        value = 3.0
        duration = 0.1
        [record]
        signals = ["a.u[1]", "a.y[1]", "a.y[2]", "b.u[1]", "b.u[2]"]
    """
    res, tr = run_files(write, tmp_path, CHAIN.format(alg="gauss-seidel"), scenario)
    assert res.status == "completed"
    t = np.round(tr["time"], 9)
    # a row at time t holds the inputs applied over the step that ended at t
    u = tr["a.u[1]"]
    for t0, t1, value in [(0.0, 0.1, 0.0), (0.11, 0.2, 1.0), (0.21, 0.3, 0.5), (0.31, 0.8, 0.0)]:
        sel = (t >= t0) & (t <= t1)
        np.testing.assert_array_equal(u[sel], value)
    # bias on a connected input: added to the fresh connection value each step, not cumulative
    sel = t >= 0.41
    np.testing.assert_allclose(tr["b.u[1]"][sel] - tr["a.y[1]"][sel], 2.0, rtol=0, atol=1e-15)
    sel = (t > 0.0) & (t <= 0.4)
    np.testing.assert_array_equal(tr["b.u[1]"][sel], tr["a.y[1]"][sel])
    # override on an output: what the observer and the connection see, until its reset
    sel = (t >= 0.51) & (t <= 0.6)
    np.testing.assert_array_equal(tr["a.y[2]"][sel], 3.0)
    np.testing.assert_array_equal(tr["b.u[2]"][sel], 3.0)
    assert np.all(tr["a.y[2]"][t >= 0.61] == 0.0)
    log = (tmp_path / "out" / "log.txt").read_text()
    assert "event events[4].duration: reset a.y[2]" in log


def test_event_fires_at_first_step_start_at_or_after_its_time(write, tmp_path):
    scenario = """
        system = "system.toml"
        duration = 0.2
        [[events]]
        time = 0.1049
        variable = "a.u[1]"
        action = "override"
        value = 1.0
        [record]
        signals = ["a.u[1]"]
    """
    res, tr = run_files(write, tmp_path, CHAIN.format(alg="gauss-seidel"), scenario)
    t = np.round(tr["time"], 9)
    first = t[tr["a.u[1]"] == 1.0][0]
    assert first == pytest.approx(0.12)  # applied over [0.11, 0.12]


def test_event_on_a_tunable_parameter_changes_the_dynamics(write, tmp_path):
    system = """
        [master]
        base_step = 0.01
        [units.m]
        fmu = "oscillator"
        start = { x = 0.1 }
    """
    scenario = """
        system = "system.toml"
        duration = 4.0
        [[events]]
        time = 2.0
        variable = "m.damping"
        action = "override"
        value = 2.0
        [record]
        signals = ["m.x", "m.v"]
    """
    res, tr = run_files(write, tmp_path, system, scenario)
    t = np.round(tr["time"], 9)
    # total energy with the neighbour fixed at 0: kinetic + (k + k_c) spring
    E = 0.5 * tr["m.v"] ** 2 + 0.5 * 15.0 * tr["m.x"] ** 2
    before, after = E[t <= 2.0], E[t >= 2.0]
    np.testing.assert_allclose(before, 0.5 * 15.0 * 0.01, rtol=1e-12)  # exact steps conserve
    assert np.all(np.diff(after) <= 1e-15)  # damping only removes energy
    assert after[-1] < 0.05 * after[0]  # about exp(-c/m * 2 s) = 0.018


# ----------------------------------------------------------------------------- algorithms
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_gauss_seidel_passes_new_outputs_jacobi_the_previous_ones(write, tmp_path, algorithm):
    scenario = """
        system = "system.toml"
        duration = 0.3
        [set]
        "a.u" = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
        [record]
        signals = ["a.y[1]", "b.u[1]"]
    """
    res, tr = run_files(write, tmp_path, CHAIN.format(alg=algorithm), scenario)
    ay, bu = tr["a.y[1]"], tr["b.u[1]"]
    if algorithm == "gauss-seidel":
        np.testing.assert_array_equal(bu[1:], ay[1:])
    else:
        np.testing.assert_array_equal(bu[1:], ay[:-1])


def test_multirate_unit_steps_every_kth_base_step(write, tmp_path):
    system = """
        [master]
        base_step = 0.01
        [units.fast]
        fmu = "lowpass"
        [units.slow]
        fmu = "lowpass"
        step = 0.03
    """
    scenario = """
        system = "system.toml"
        duration = 0.12
        [set]
        "fast.u[1]" = 1.0
        "slow.u[1]" = 1.0
        [record]
        signals = ["fast.y[1]", "slow.y[1]"]
    """
    res, tr = run_files(write, tmp_path, system, scenario)
    g1 = -math.expm1(-0.01 / 0.2)
    g3 = -math.expm1(-0.03 / 0.2)
    slow = tr["slow.y[1]"][1:]
    # the slow unit stepped at t = 0, 0.03, 0.06, 0.09 with a 0.03 s step each
    expect = np.repeat([1 - (1 - g3) ** n for n in (1, 2, 3, 4)], 3)
    np.testing.assert_allclose(slow, expect, rtol=1e-14)
    fast = tr["fast.y[1]"][1:]
    np.testing.assert_allclose(fast, [1 - (1 - g1) ** n for n in range(1, 13)], rtol=1e-13)



# two low-pass units of 0.02 s and 0.03 s steps under a 0.01 s base step, b feeding a
TWO_RATES = """
    [master]
    base_step = 0.01
    algorithm = "{algorithm}"
    [units.a]
    fmu = "lowpass"
    step = 0.02
    [units.b]
    fmu = "lowpass"
    step = 0.03
    [[connections]]
    from = "b.y[1]"
    to = "a.u[1]"
"""


def test_jacobi_hands_a_slower_units_outputs_on_when_its_step_ends(write, tmp_path):
    """libcosim's fixed-step rule: a unit's step from t to t + H gives its outputs at t + H
    (read, recorded and handed on then), and a connection carries a value every lcm of its
    two ends' steps. Steps 0.02 s and 0.03 s: the slow unit's first step ends at 0.03 s, and
    what it hands the 0.02 s unit arrives at the steps at 0.06 s, 0.12 s (not 0.04 s)."""
    system = TWO_RATES.format(algorithm="jacobi")
    scenario = """
        system = "system.toml"
        duration = 0.12
        [set]
        "b.u[1]" = 1.0
        "a.u[2]" = 1.0
        [record]
        signals = ["a.y[1]", "a.y[2]", "a.u[1]", "b.y[1]", "b.u[1]"]
    """
    res, tr = run_files(write, tmp_path, system, scenario)
    g2, g3 = -math.expm1(-0.02 / 0.2), -math.expm1(-0.03 / 0.2)
    b = [1 - (1 - g3) ** n for n in (1, 2, 3, 4)]
    k = np.arange(1, 13)  # rows at 0.01 k s: each unit's outputs change at its step ends
    np.testing.assert_allclose(tr["b.y[1]"][1:], [([0.0] + b)[n] for n in k // 3], rtol=1e-14)
    np.testing.assert_allclose(tr["a.y[2]"][1:], 1 - (1 - g2) ** (k // 2), rtol=1e-14)
    # a's input: b's output as of 0.06 s from a's step at 0.06 s (recorded at that step's
    # end, 0.08 s), nothing before: the 0.04 s step still had the start value
    u = tr["a.u[1]"][1:]
    np.testing.assert_array_equal(u[:7], 0.0)
    np.testing.assert_allclose(u[7:], b[1], rtol=1e-15)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_schedule_too_long_for_a_table_steps_the_same_units(write, tmp_path, monkeypatch,
                                                                algorithm):
    """Units of 0.02 s and 0.03 s steps under a 0.01 s base step: their schedule repeats every
    6 base steps and is kept as a table; with tables allowed no longer than 1 step (as for
    co-prime steps whose period passes MAX_PERIOD) the master finds the due units at each step,
    and the trace is the same to the bit."""
    from orchestrator import master
    system = TWO_RATES.format(algorithm=algorithm)
    scenario = """
        system = "system.toml"
        duration = 0.3
        [set]
        "b.u[1]" = 1.0
        "a.u[2]" = 1.0
        [record]
        signals = ["a.y[1]", "a.y[2]", "b.y[1]"]
    """
    assert master._schedule([type("U", (), {"mult": m})() for m in (101, 103)], 0)[0] is None
    _, table = run_files(write, tmp_path, system, scenario, out="table")
    monkeypatch.setattr(master, "MAX_PERIOD", 1)
    _, stepwise = run_files(write, tmp_path, system, scenario, out="stepwise")
    assert table.keys() == stepwise.keys()
    for name in table:
        np.testing.assert_array_equal(table[name], stepwise[name])
    assert len(set(table["b.y[1]"])) > 5  # the units stepped


def test_derived_order_respects_feedthrough_and_initial_outputs_are_consistent(write, tmp_path):
    system = """
        [master]
        base_step = 0.01
        [units.second]
        fmu = "oscillator"
        [units.first]
        fmu = "oscillator"
        start = { x = 0.2 }
        [[connections]]
        from = "first.x"
        to = "second.x_other"
        [[connections]]
        from = "second.f_coupling"
        to = "first.f_ext"
    """
    write("system.toml", system)
    sc = write("scenario.toml", 'system = "system.toml"\nduration = 0.05\n')
    plan = load(sc)
    assert plan.order == ["first", "second"]  # second's f_coupling needs first's x
    assert run(plan, out=tmp_path / "out").status == "completed"
    tr = read_trace(tmp_path / "out" / "trace.csv")
    # start-up in that order: second's feedthrough output sees first's initial position
    assert tr["second.f_coupling"][0] == pytest.approx(5.0 * 0.2)
    # first (no feedthrough from f_ext) was initialised before it; its first step uses it
    assert tr["first.f_ext"][0] == 0.0 and tr["first.f_ext"][1] == tr["second.f_coupling"][0]


def test_stop_when_ends_the_run_when_a_boolean_output_turns_true(write, tmp_path):
    system = """
        [master]
        base_step = 0.01
        [units.f]
        fmu = "lowpass"
    """
    scenario = """
        system = "system.toml"
        duration = 10.0
        stop_when = "f.settled"
        [set]
        "f.u" = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
        [record]
        signals = ["f.y[1]", "f.settled"]
        every = 7
    """
    res, tr = run_files(write, tmp_path, system, scenario)
    # settled once exp(-t / 0.2) < 1e-3, that is t > 0.2 ln 1000 = 1.3816 s
    assert res.status == "stopped"
    assert res.metrics["stop_time_s"] == pytest.approx(1.39)
    assert res.metrics["steps"] == 139
    assert tr["time"][-1] == pytest.approx(1.39) and tr["f.settled"][-1] == 1
    assert 1.0 - tr["f.y[1]"][-1] < 1e-3 <= 1.0 - tr["f.y[1]"][-2]


# ----------------------------------------------------------------------------- parity
def test_fmu_and_core_give_the_same_numbers_bit_for_bit(write, tmp_path):
    from models.oscillator.core import OscillatorCore
    system = """
        [master]
        base_step = 0.01
        [units.m]
        fmu = "oscillator"
        parameters = { mass = 1.5, damping = 0.3 }
        start = { x = 0.1, v = -0.2 }
    """
    scenario = """
        system = "system.toml"
        duration = 2.0
        [[events]]
        time = 0.5
        variable = "m.f_ext"
        action = "override"
        value = 1.0
        [set]
        "m.x_other" = 0.05
        [record]
        signals = ["m.x", "m.v", "m.energy"]
    """
    res, tr = run_files(write, tmp_path, system, scenario)
    core = OscillatorCore({"mass": 1.5, "stiffness": 10.0, "damping": 0.3, "coupling": 5.0})
    out = core.reset({"x": 0.1, "v": -0.2, "f_coupling": 0.0, "energy": 0.0},
                     {"x_other": 0.05, "f_ext": 0.0})
    xs, vs = [out["x"]], [out["v"]]
    for k in range(200):
        out = core.step(k * 0.01, 0.01, {"x_other": 0.05, "f_ext": 1.0 if k >= 50 else 0.0})
        xs.append(out["x"])
        vs.append(out["v"])
    np.testing.assert_array_equal(tr["m.x"], xs)
    np.testing.assert_array_equal(tr["m.v"], vs)


# ----------------------------------------------------------------------------- faults
C_ONE = """
[master]
base_step = 0.01
[units.m1]
fmu = "{cfmu}"
parameters = {{ fault_mode = {mode}, fault_time = 0.5 }}
start = {{ x = 0.1 }}
[units.m2]
fmu = "oscillator"
[[connections]]
from = "m1.x"
to = "m2.x_other"
"""


def test_fmi_error_mid_run_stops_with_unit_time_and_status_and_keeps_the_trace(
        write, tmp_path, c_fmu):
    res, tr = run_files(write, tmp_path, C_ONE.format(cfmu=c_fmu, mode=1),
                        'system = "system.toml"\nduration = 2.0\n')
    assert res.exit_code == 1
    # the status ends with the last error the FMU logged
    assert res.status == ("failed: unit 'm1' returned fmi2Error from fmi2DoStep at t = 0.5 s: "
                          "injected fault at t = 0.5 s")
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["status"] == res.status
    assert m["failure"]["unit"] == "m1" and m["failure"]["time_s"] == 0.5
    assert m["failure"]["fmi_status"] == "fmi2Error"
    assert tr["time"][-1] == pytest.approx(0.5) and len(tr["time"]) == 51
    # the message is the C unit's, though a Python unit was instantiated after it
    assert "[m1] [ERROR] logStatusError: injected fault at t = 0.5 s" in \
        (tmp_path / "out" / "log.txt").read_text()
    assert (tmp_path / "out" / "scenario.toml").is_file()


def test_nan_output_stops_the_run_naming_unit_variable_and_time(write, tmp_path, c_fmu):
    res, tr = run_files(write, tmp_path, C_ONE.format(cfmu=c_fmu, mode=2),
                        'system = "system.toml"\nduration = 2.0\n')
    assert res.exit_code == 1
    assert "unit 'm1'" in res.status and "non-finite output" in res.status
    assert "t = 0.51 s" in res.status and "x, v, f_coupling" in res.status
    assert np.all(np.isfinite(tr["m1.x"]))


def test_python_core_exception_is_an_fmi_error_with_its_message_in_the_log(write, tmp_path):
    write("system.toml", """
        [master]
        base_step = 0.01
        [units.f]
        fmu = "lowpass"
    """)
    sc = write("scenario.toml", 'system = "system.toml"\nduration = 1.0\n')
    with pytest.raises(ConfigError, match=r"-0\.1 is out of the range of tau\[3\].*allowed: > 0"):
        load(sc, ["f.tau=[0.1, 0.1, -0.1, 0.1, 0.1, 0.1]"])
    # past the master's range check (as from a master without one), the core refuses it
    plan = load(sc)
    tau3 = plan.units["f"].vars.scalars["tau[3]"]
    plan.start_values["f"].append((tau3, -0.1))
    res = run(plan, out=tmp_path / "out")
    assert res.exit_code == 1
    # pythonfmu 0.7 turns every Python exception into fmi2Fatal
    assert res.status == ("failed: unit 'f' returned fmi2Fatal from "
                          "fmi2ExitInitializationMode at t = 0.0 s: ValueError: tau must be "
                          "positive, got [ 0.2  0.2 -0.1  0.2  0.2  0.2]")
    assert len(read_trace(tmp_path / "out" / "trace.csv")["time"]) == 0
    assert "tau must be positive" in (tmp_path / "out" / "log.txt").read_text()


# ----------------------------------------------------------------------------- determinism
def test_same_scenario_and_seed_give_the_same_trace_bit_for_bit(tmp_path):
    a = run("two_mass", out=tmp_path / "a", sets=["duration=5.0"])
    b = run("two_mass", out=tmp_path / "b", sets=["duration=5.0"])
    assert a.status == b.status == "completed"
    assert (tmp_path / "a" / "trace.csv").read_bytes() == (tmp_path / "b" / "trace.csv").read_bytes()


def test_resolved_scenario_reruns_exactly(tmp_path):
    assert run("two_mass", out=tmp_path / "a",
               sets=["duration=3.0", "mass1.mass=1.5"]).status == "completed"
    text = (tmp_path / "a" / "scenario.toml").read_text()
    assert '"mass1.mass" = 1.5' in text and "duration = 3.0" in text
    assert run(tmp_path / "a" / "scenario.toml", out=tmp_path / "b").status == "completed"
    assert (tmp_path / "a" / "trace.csv").read_bytes() == (tmp_path / "b" / "trace.csv").read_bytes()
    # and the override mattered: without it the trace differs
    assert run("two_mass", out=tmp_path / "c", sets=["duration=3.0"]).status == "completed"
    assert (tmp_path / "c" / "trace.csv").read_bytes() != (tmp_path / "a" / "trace.csv").read_bytes()


def test_the_run_key_names_what_decides_the_results_and_a_finished_run_is_reused(
        tmp_path, write, c_fmu, monkeypatch):
    """metrics.json's run_key: the same for a rerun of the resolved scenario; another for
    another value, another FMU's bytes, another content of a file a parameter names, or
    another master. api.run_or_reuse takes a finished run with the plan's key and runs again
    over one that differs or did not finish."""
    import shutil
    import zipfile
    from orchestrator import results
    from orchestrator.api import finished_run, run_or_reuse
    from orchestrator.results import run_key
    a = run("two_mass", out=tmp_path / "a", sets=["duration=2.0"])
    again = run(tmp_path / "a" / "scenario.toml", out=tmp_path / "b")
    assert a.metrics["run_key"] == again.metrics["run_key"] == run_key(load("two_mass",
                                                                            ["duration=2.0"]))
    assert run_key(load("two_mass", ["duration=2.0", "mass1.mass=1.5"])) != a.metrics["run_key"]
    assert run_key(load("two_mass", ["duration=2.0", 'description="words"'])) == \
        a.metrics["run_key"]  # descriptions decide nothing
    stamp = (tmp_path / "a" / "trace.csv").stat().st_mtime_ns
    r, reused = run_or_reuse("two_mass", tmp_path / "a", ["duration=2.0"])
    assert reused and r.metrics == a.metrics
    assert (tmp_path / "a" / "trace.csv").stat().st_mtime_ns == stamp
    r, reused = run_or_reuse("two_mass", tmp_path / "a", ["duration=1.0"])
    assert not reused and r.status == "completed" and r.metrics["sim_time_s"] == 1.0
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    (tmp_path / "a" / "metrics.json").write_text(json.dumps(dict(m, status="running")))
    assert finished_run(load("two_mass", ["duration=1.0"]), tmp_path / "a") is None
    # a third-party FMU by its bytes: the same FMU with another zip comment is another key
    fmu = tmp_path / "m.fmu"
    shutil.copy(c_fmu, fmu)
    write("system.toml", '[master]\nbase_step = 0.01\n[units.m]\nfmu = "m.fmu"\n')
    sc = write("scenario.toml", 'system = "system.toml"\nduration = 0.1\n')
    k = run_key(load(sc))
    with zipfile.ZipFile(fmu, "a") as z:
        z.comment = b"rebuilt"
    assert run_key(load(sc)) != k
    # a file a parameter names, by its content; and the master's own code
    skill = tmp_path / "skill.json"
    shutil.copy(REPO_SKILL, skill)
    write("ctl.toml", '[master]\nbase_step = 0.1\n[units.controller]\nfmu = "controller"\n'
          'parameters = { skill = "skill.json" }\n')
    ctl = write("ctl_scenario.toml", 'system = "ctl.toml"\nduration = 0.1\n')
    k = run_key(load(ctl))
    skill.write_text(json.dumps(json.loads(skill.read_text())) + "\n")
    k2 = run_key(load(ctl))
    assert k2 != k
    engine = tmp_path / "engine"
    shutil.copytree(results.ENGINE, engine, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(results, "ENGINE", engine)
    assert run_key(load(ctl)) == k2
    (engine / "master.py").write_text((engine / "master.py").read_text() + "\n# changed\n")
    assert run_key(load(ctl)) != k2


REPO_SKILL = __import__("pathlib").Path(__file__).resolve().parent.parent / "models" / \
    "controller" / "skill.json"


def test_the_suite_s_shared_runs_are_made_once_kept_between_sessions_and_read_only(tmp_path):
    """conftest.SharedRuns: a run is made once per run key and environment; a new session
    (a new SharedRuns on the same folder) reads it without running; another value is another
    run; a file changed in a shared run is reported, and the next session makes it again."""
    from conftest import SharedRuns
    first = SharedRuns(tmp_path / "cache")
    a = first("two_mass", ["duration=0.5"])
    trace = a.out / "trace.csv"
    stamp = trace.stat().st_mtime_ns
    assert first("two_mass", ["duration=0.5"]).out == a.out and first.changed() == []
    second = SharedRuns(tmp_path / "cache")
    b = second("two_mass", ["duration=0.5"])
    assert b.out == a.out and b.metrics == a.metrics and trace.stat().st_mtime_ns == stamp
    c = second("two_mass", ["duration=0.6"])
    assert c.out != a.out and c.metrics["sim_time_s"] == pytest.approx(0.6)
    trace.write_text(trace.read_text() + "1,2\n")  # a test writing where it must not
    assert second.changed() == [str(a.out)]
    third = SharedRuns(tmp_path / "cache")
    d = third("two_mass", ["duration=0.5"])
    assert d.out == a.out and trace.stat().st_mtime_ns != stamp
    assert not trace.read_text().endswith("1,2\n") and third.changed() == []
