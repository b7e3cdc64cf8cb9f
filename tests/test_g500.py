"""The Girona500 system through its FMUs: the issue's closed-loop figures, the built-in
station_keeping scenario, FMU-core parity and determinism."""
import json
import math

import numpy as np
import pytest

from models.autopilot import UNIT as AUTOPILOT
from models.vehicle import UNIT as VEHICLE
from analysis.responses import position_error, step_figures
from orchestrator.api import load, run
from orchestrator.errors import ConfigError
from orchestrator.results import recovery_time
from conftest import read_trace

PUSH = """
[[events]]
time = {t}
variable = "vehicle.force_ext[2]"
action = "override"
value = 100.0
duration = 1.0
"""


def scenario(write, duration, sets=None, events="", signals=("vehicle.eta", "vehicle.nu"),
             every=1, seed=0):
    lines = [f'system = "g500"', f"duration = {duration}", f"seed = {seed}", "[set]"]
    lines += [f'"{k}" = {json.dumps(v) if not isinstance(v, bool) else str(v).lower()}'
              for k, v in (sets or {}).items()]
    lines.append(events)
    lines += ["[record]", f"signals = {json.dumps(list(signals))}", f"every = {every}"]
    return write("scenario.toml", "\n".join(lines))


def go(write, tmp_path, duration, out="out", **kw):
    res = run(scenario(write, duration, **kw), out=tmp_path / out)
    assert res.status == "completed", res.metrics
    return res, read_trace(tmp_path / out / "trace.csv")


@pytest.mark.parametrize("dof, column", [(1, 1), (2, 2), (3, 3), (4, 6)],
                         ids=["surge", "sway", "heave", "yaw-rate"])
def test_velocity_steps_settle_within_5_s_with_under_10_percent_overshoot(write, tmp_path,
                                                                         dof, column):
    """A 0.2 m/s (or rad/s) step: settles to 2 % within 5 s, overshoot under 10 % (issue 3
    asks it of surge; the other controlled DOFs meet it too)."""
    _, tr = go(write, tmp_path, 15.0, sets={"autopilot.mode": 1, f"autopilot.nu_d[{dof}]": 0.2})
    t, u = tr["time"], tr[f"vehicle.nu[{column}]"]
    f = step_figures(t, u, 0.2, band=0.02)
    assert f.overshoot < 0.10, f
    assert f.settling_time < 5.0, f
    assert abs(u[-1] - 0.2) < 1e-3


@pytest.mark.parametrize("current", [0.0, 0.2], ids=["still-water", "current-0.2"])
def test_sideways_push_of_100_n_for_1_s_is_recovered(write, tmp_path, current):
    """Back within 5 cm of the set point within 10 s of the push; steady-state error < 1 cm."""
    sets = {"vehicle.current_on": current > 0, "vehicle.current_mean[1]": current,
            "vehicle.current_mean[2]": current / 2}
    _, tr = go(write, tmp_path, 40.0, sets=sets, events=PUSH.format(t=10.0))
    t, d = tr["time"], position_error(tr)
    assert d[t >= 10.0].max() > 0.01  # the push does move it
    assert recovery_time(t, d, 0.05, since=10.0) < 10.0
    assert d[t >= 30.0].max() < 0.01
    assert d[-1] < 0.01


def test_anti_windup_keeps_a_saturating_pose_step_from_overshooting(write, tmp_path):
    common = {"autopilot.eta_d[1]": 3.0, "autopilot.eta_d[3]": 1.0}
    _, on = go(write, tmp_path, 40.0, out="on", sets=common,
               signals=("vehicle.eta", "autopilot.saturation"))
    _, off = go(write, tmp_path, 40.0, out="off", sets={**common, "autopilot.anti_windup": False},
                signals=("vehicle.eta", "autopilot.saturation"))
    assert on["autopilot.saturation"].min() < 0.1  # the step saturates the thrusters
    over_on = on["vehicle.eta[1]"].max() - 3.0
    over_off = off["vehicle.eta[1]"].max() - 3.0
    assert over_on < 0.15 and over_off > 5 * over_on, (over_on, over_off)
    assert abs(on["vehicle.eta[1]"][-1] - 3.0) < 0.01


def test_station_keeping_scenario_reports_its_metrics(tmp_path):
    res = run("station_keeping", out=tmp_path / "sk")
    m = json.loads((tmp_path / "sk" / "metrics.json").read_text())
    assert res.status == "completed"
    assert 0.01 < m["max_deviation_m"] < 0.05
    assert 0.0 < m["recovery_time_s"] < 10.0
    assert m["final_position_error_m"] < 0.01
    tr = read_trace(tmp_path / "sk" / "trace.csv")
    assert tr["vehicle.force_ext[2]"].max() == 100.0


def test_vehicle_and_autopilot_fmus_match_their_cores_bit_for_bit(write, tmp_path):
    """The master's schedule replayed on the cores. Gauss-Seidel order from the declared
    feedthrough: the vehicle (state outputs only) first, then the autopilot (every 5 base
    steps) on the newest state; the traces agree exactly."""
    _, tr = go(write, tmp_path, 3.0, events=PUSH.format(t=0.5),
               sets={"autopilot.eta_d[1]": 0.3}, signals=("vehicle.eta", "vehicle.nu"))
    v, vo = VEHICLE.make_core()
    a, _ = AUTOPILOT.make_core()
    ain = AUTOPILOT.defaults("input")
    ain.update(mode=2, eta_d=np.array([0.3, 0, 0, 0]), eta=vo["eta"].copy(), nu=vo["nu"].copy())
    ao = a.reset({}, ain)
    vin = VEHICLE.defaults("input")
    etas = [vo["eta"].copy()]
    for k in range(300):
        t = k * 0.01
        vin["thrust_cmd"] = ao["thrust_cmd"].copy()
        vin["force_ext"] = np.array([0.0, 100.0 if 0.5 - 1e-9 <= t < 1.5 - 1e-9 else 0.0, 0.0])
        vo = v.step(t, 0.01, vin)
        etas.append(vo["eta"].copy())
        if k % 5 == 0:
            ain["eta"], ain["nu"] = vo["eta"].copy(), vo["nu"].copy()
            ao = a.step(t, 0.05, ain)
    etas = np.array(etas)
    for i in range(6):
        np.testing.assert_array_equal(tr[f"vehicle.eta[{i + 1}]"], etas[:, i])


def test_same_seed_same_trace_with_a_random_current(write, tmp_path):
    sets = {"vehicle.current_on": True, "vehicle.current_sigma": [0.05, 0.05, 0.02],
            "vehicle.current_time_constant": 2.0}
    go(write, tmp_path, 5.0, out="a", sets=sets, seed=11)
    go(write, tmp_path, 5.0, out="b", sets=sets, seed=11)
    go(write, tmp_path, 5.0, out="c", sets=sets, seed=12)
    a, b, c = ((tmp_path / x / "trace.csv").read_bytes() for x in "abc")
    assert a == b and a != c


BLOCKED_VEHICLE = r'''
import json, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("models", "orchestrator", "analysis", "casadi"):
            raise ImportError(f"{name} is blocked here")
sys.meta_path.insert(0, Block())
from fmpy import simulate_fmu
r = simulate_fmu(sys.argv[1], start_values={"thrust_cmd[1]": 1.0, "thrust_cmd[2]": 0.5},
                 stop_time=2.0, step_size=0.01, output_interval=0.01,
                 output=["eta[1]", "eta[6]", "kernel"])
print("RESULT " + json.dumps({"x": [float(v) for v in r["eta[1]"]],
                              "psi": [float(v) for v in r["eta[6]"]],
                              "kernel": [int(v) for v in r["kernel"]]}))
'''


def test_vehicle_fmu_ships_its_compiled_kernel_and_runs_without_casadi(tmp_path, unit_fmus):
    """In a process without valvesim, without CasADi and with an empty kernel cache, fmpy runs
    the vehicle FMU on the library it carries, with the numbers of the core."""
    import os
    import subprocess
    import sys
    import zipfile
    with zipfile.ZipFile(unit_fmus["vehicle"]) as z:
        names = z.namelist()
    assert any(n.endswith("/vehicle/g500_step_s2.so") for n in names)
    assert any(n.endswith("/vehicle/g500_step_s2.c") for n in names)
    script = tmp_path / "blocked.py"
    script.write_text(BLOCKED_VEHICLE)
    env = dict(os.environ, VALVESIM_KERNEL_DIR=str(tmp_path / "empty"))
    r = subprocess.run([sys.executable, str(script), str(unit_fmus["vehicle"])],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads([x for x in r.stdout.splitlines() if x.startswith("RESULT ")][-1][7:])
    assert set(out["kernel"]) == {1}
    assert not (tmp_path / "empty").exists()
    v, _ = VEHICLE.make_core()
    vin = VEHICLE.defaults("input")
    vin["thrust_cmd"] = np.array([1.0, 0.5, 0, 0, 0])
    xs, psis = [0.0], [0.0]
    for k in range(200):
        o = v.step(k * 0.01, 0.01, vin)
        xs.append(float(o["eta"][0]))
        psis.append(float(o["eta"][5]))
    # to rounding: fmpy's simulate_fmu makes its own step sizes (t_next - t, not 0.01 exactly)
    np.testing.assert_allclose(out["x"], xs, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out["psi"], psis, rtol=1e-12, atol=1e-15)
    assert psis[-1] > 0.05  # the stronger port thruster turns it to starboard (yaw > 0)


def _with_start_value(plan, unit, name, value):
    """The plan with one start value replaced after the checks (what a master without range
    checks would send): the unit's own check is the second line of defence."""
    plan.start_values[unit] = [(v, value if v.name == name else x)
                               for v, x in plan.start_values[unit]]
    if name not in {v.name for v, _ in plan.start_values[unit]}:
        var = plan.units[unit].vars.scalars[name]
        plan.start_values[unit].append((var, value))
    return plan


def test_an_unphysical_parameter_is_refused_before_the_run_and_by_the_unit_itself(tmp_path):
    with pytest.raises(ConfigError) as e:
        load("station_keeping", ["vehicle.mass=-1.0"])
    assert "--set vehicle.mass: -1.0 is out of the range of mass" in str(e.value)
    assert "allowed: > 0" in str(e.value)
    plan = _with_start_value(load("station_keeping"), "vehicle", "mass", -1.0)
    res = run(plan, out=tmp_path / "bad")
    assert res.exit_code == 1
    assert res.status.startswith("failed: unit 'vehicle'")
    assert res.status.endswith("ValueError: Girona500 parameters: mass must be > 0")
    m = json.loads((tmp_path / "bad" / "metrics.json").read_text())
    assert m["failure"]["function"] == "fmi2ExitInitializationMode"


def test_two_vehicles_in_one_run_share_the_kernel_library_but_not_its_state(write, tmp_path):
    write("system.toml", """
        [master]
        base_step = 0.01
        [units.a]
        fmu = "vehicle"
        [units.b]
        fmu = "vehicle"
        start = { "eta[6]" = 1.0 }
    """)
    sc = write("scenario.toml", """
        system = "system.toml"
        duration = 2.0
        [set]
        "a.thrust_cmd" = [1.0, 0.2, 0.0, 0.0, 0.0]
        "b.thrust_cmd" = [0.0, 0.0, -0.5, 0.5, 0.8]
        [record]
        signals = ["a.eta", "b.eta"]
    """)
    run(sc, out=tmp_path / "out")
    tr = read_trace(tmp_path / "out" / "trace.csv")
    for name, u, psi0 in (("a", [1.0, 0.2, 0, 0, 0], 0.0), ("b", [0, 0, -0.5, 0.5, 0.8], 1.0)):
        v, _ = VEHICLE.make_core()
        start = VEHICLE.defaults("output", "local")
        start["eta"][5] = psi0
        vin = VEHICLE.defaults("input")
        vin["thrust_cmd"] = np.array(u)
        etas = [v.reset(start, vin)["eta"].copy()]
        etas += [v.step(k * 0.01, 0.01, vin)["eta"].copy() for k in range(200)]
        for i in range(6):
            np.testing.assert_array_equal(tr[f"{name}.eta[{i + 1}]"], np.array(etas)[:, i])
