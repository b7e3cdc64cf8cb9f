"""Systems as SSP archives (issue 17): every built-in system exports to an archive whose
SystemStructure.ssd validates against the SSP 1.0 schemas FMPy ships, with its FMUs and
parameter sets (floats at round-trip precision), and a scenario's events to libcosim's
scenario format; libcosim runs the exported two_mass (multi-rate, the C FMU, events) and g500
(station_keeping's push) and computes the same traces as valvesim's Jacobi master, bit for
bit."""
from __future__ import annotations

import math
import re
import zipfile

import numpy as np
import pytest
from lxml import etree

from orchestrator.results_reader import load_trace
from orchestrator.api import run
from orchestrator.config import SCENARIOS_DIR, SYSTEMS_DIR, builtin_names
from orchestrator.errors import ConfigError
from orchestrator.ssp_export import export_ssp, plan_for, unit_definition
from orchestrator.ssp_format import SSV, validate_ssd


@pytest.mark.parametrize("system", builtin_names(SYSTEMS_DIR))
def test_every_builtin_system_exports_to_a_valid_ssp_archive(system, tmp_path):
    plan = plan_for(str(SYSTEMS_DIR / f"{system}.toml"))
    out = export_ssp(plan, tmp_path / f"{system}.ssp")
    with zipfile.ZipFile(out) as z:
        names = set(z.namelist())
        ssd = z.read("SystemStructure.ssd").decode()
        assert validate_ssd(ssd) == []
        for u, ru in plan.units.items():
            assert f"resources/{u}.fmu" in names
            assert z.getinfo(f"resources/{u}.fmu").file_size == ru.fmu_path.stat().st_size
            root = etree.fromstring(z.read(f"resources/{u}.ssv"))
            written = {p.get("name"): list(p)[0] for p in root.iter(f"{{{SSV}}}Parameter")}
            for var, value in plan.start_values.get(u, []):
                x = written[var.name]
                if var.type == "Real":  # round-trip precision: the same double
                    assert float(x.get("value")) == float(value), (u, var.name)
    doc = etree.fromstring(ssd.encode())
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    assert len(doc.findall(".//ssd:Connection", ns)) == len(plan.connections)
    assert len(doc.findall(".//ssd:Component", ns)) == len(plan.units)


def test_units_get_their_si_definitions():
    assert unit_definition("m/s") == ((0, 1, -1, 0, 0, 0, 0, 0), 1.0)
    assert unit_definition("N.m") == ((1, 2, -2, 0, 0, 0, 0, 0), 1.0)
    assert unit_definition("rad/s2") == ((0, 0, -2, 0, 0, 0, 0, 1), 1.0)
    assert unit_definition("1/m2") == ((0, -2, 0, 0, 0, 0, 0, 0), 1.0)
    exps, f = unit_definition("deg")
    assert exps[7] == 1 and f == pytest.approx(math.pi / 180, rel=1e-15)
    assert unit_definition("furlong") is None


def test_an_unknown_name_is_refused_with_what_is_allowed(tmp_path):
    with pytest.raises(ConfigError, match="no scenario or system 'nope'"):
        plan_for("nope")


def _jacobi(write, system: str, duration: float, record: str, sets: str = ""):
    """A copy of a built-in system on the Jacobi algorithm, and a scenario over it."""
    text = (SYSTEMS_DIR / f"{system}.toml").read_text()
    text = text.replace('algorithm = "gauss-seidel"', 'algorithm = "jacobi"')
    write("sys.toml", text)
    return write("sc.toml", f"""
        system = "sys.toml"
        duration = {duration}
        {sets}
        [record]
        signals = {record}
        every = 1
        """)


@pytest.mark.parametrize("system, duration, record, sets", [
    ("two_mass", 5.0, '["mass*.x", "mass*.v"]', ""),
    ("g500", 5.0, '["vehicle.eta", "vehicle.nu", "autopilot.thrust_cmd"]',
     '[set]\n        "vehicle.eta" = [0.3, -0.2, 0.5, 0.0, 0.0, 0.2]'),
])
def test_libcosim_runs_the_exported_system_bit_for_bit_as_valvesims_jacobi_master(
        write, tmp_path, libcosim_worst, system, duration, record, sets):
    sc = _jacobi(write, system, duration, record, sets)
    r = run(sc, tmp_path / "valvesim")
    assert r.status == "completed"
    worst = libcosim_worst(plan_for(str(sc)), load_trace(tmp_path / "valvesim"))
    print(f"{system}: the largest difference per signal {worst}")
    assert all(w == 0.0 for w in worst.values())



def test_libcosim_runs_station_keeping_with_its_push_bit_for_bit(write, tmp_path,
                                                                 libcosim_worst):
    """The exported g500 (autopilot at 0.05 s, vehicle at 0.01 s) with station_keeping's
    push as libcosim's scenario (load_scenario), against the same scenario in valvesim's
    Jacobi master: every recorded signal, every step."""
    from orchestrator.ssp_export import cosim_scenario
    write("sys.toml", (SYSTEMS_DIR / "g500.toml").read_text().replace(
        'algorithm = "gauss-seidel"', 'algorithm = "jacobi"'))
    text = (SCENARIOS_DIR / "station_keeping.toml").read_text()
    text = text.replace('system = "g500"', 'system = "sys.toml"')
    text = text.replace('"autopilot.saturation"]', '"autopilot.saturation",\n'
                        '  "autopilot.thrust_cmd", "autopilot.eta", "autopilot.nu"]')
    text = re.sub(r"(?m)^every = 5 .*$", "every = 1", text)
    sc = tmp_path / "sc.toml"
    sc.write_text(text)
    r = run(sc, tmp_path / "valvesim")
    assert r.status == "completed"
    tr = load_trace(tmp_path / "valvesim")
    assert tr["vehicle.force_ext[2]"].max() == 100.0  # the push is in
    plan = plan_for(str(sc))
    assert cosim_scenario(plan)[1] == ["events[0]: its duration is a reset at t = 11.0 s"]
    worst = libcosim_worst(plan, tr)
    print(f"station_keeping: the largest difference per signal {worst}")
    assert len(worst) == 40 and all(w == 0.0 for w in worst.values()), worst


TWO_MASS_MULTIRATE = """
[master]
base_step = 0.001
algorithm = "jacobi"
[units.mass1]
fmu = "{cfmu}"
step = 0.002
parameters = {{ mass = 1.0, stiffness = 10.0, coupling = 5.0, substeps = 20 }}
start = {{ x = 0.1 }}
[units.mass2]
fmu = "oscillator"
step = 0.003
parameters = {{ mass = 2.0, stiffness = 20.0, coupling = 5.0 }}
[[connections]]
from = "mass1.x"
to = "mass2.x_other"
[[connections]]
from = "mass2.x"
to = "mass1.x_other"
"""


def test_libcosim_runs_multirate_two_mass_with_the_c_fmu_and_events_bit_for_bit(
        write, tmp_path, c_fmu, libcosim_worst):
    """The C FMU at 2 ms, the Python oscillator at 3 ms (libcosim's decimation factors 2 and
    3 of a 1 ms base step: a connection carries a value every 6 ms), with each kind of
    event: an override with a duration inside the slower unit's step, a bias on a connected
    input and its reset, a bias on a tunable parameter set in [set], an output override."""
    write("sys.toml", TWO_MASS_MULTIRATE.format(cfmu=c_fmu))
    sc = write("sc.toml", """
        system = "sys.toml"
        duration = 2.0
        [set]
        "mass1.damping" = 0.3
        "mass2.f_ext" = 0.5
        [[events]]
        time = 0.1005
        variable = "mass2.f_ext"
        action = "override"
        value = 2.0
        duration = 0.1
        [[events]]
        time = 0.05
        variable = "mass1.x_other"
        action = "bias"
        value = 0.01
        [[events]]
        time = 0.3
        variable = "mass1.x_other"
        action = "reset"
        [[events]]
        time = 0.2
        variable = "mass1.damping"
        action = "bias"
        value = 0.5
        [[events]]
        time = 0.35
        variable = "mass1.damping"
        action = "reset"
        [[events]]
        time = 0.6
        variable = "mass1.x"
        action = "override"
        value = 0.05
        duration = 0.1
        [record]
        signals = ["mass*.x", "mass*.v", "mass*.x_other", "mass*.f_ext", "mass*.damping"]
        """)
    r = run(sc, tmp_path / "valvesim")
    assert r.status == "completed"
    tr = load_trace(tmp_path / "valvesim")
    plan = plan_for(str(sc))
    assert [plan.units[u].step_mult for u in ("mass1", "mass2")] == [2, 3]
    worst = libcosim_worst(plan, tr)
    print(f"two_mass multi-rate: the largest difference per signal {worst}")
    assert len(worst) == 10 and all(w == 0.0 for w in worst.values()), worst
    # the events acted: the override, the parameter's bias, the output override
    assert tr["mass2.f_ext"].max() == 2.0 and tr["mass1.damping"].max() == 0.8
    assert np.count_nonzero(tr["mass1.x"] == 0.05) == 100


def test_a_scenario_event_libcosim_would_fire_elsewhere_is_refused_by_name(write, tmp_path,
                                                                          c_fmu):
    from orchestrator.ssp_export import cosim_scenario
    write("sys.toml", TWO_MASS_MULTIRATE.format(cfmu=c_fmu))
    sc = write("sc.toml", """
        system = "sys.toml"
        duration = 1.0
        [[events]]
        name = "kick"
        time = 0.101
        variable = "mass1.x"
        action = "override"
        value = 0.05
        """)
    with pytest.raises(ConfigError) as e:
        cosim_scenario(plan_for(str(sc)))
    text = str(e.value)
    assert "events[0]: an event on the output mass1.x at t = 0.101 s, inside a step of " \
           "'mass1' (0.002 s)" in text and "a multiple of 0.002 s" in text


def test_a_step_a_few_ulps_off_its_nominal_size_is_snapped_to_it():
    from models.framework.slave import snap_step
    for t0 in (0.06, 1234.56, 9999.99):  # libcosim's step: the difference of two time points
        h = (t0 + 0.01) - t0
        assert h != 0.01 and snap_step(h) == 0.01
    assert snap_step(0.05) == 0.05 and snap_step(5 * 0.01) == 5 * 0.01
    assert snap_step(0.0123456789) == 0.0123456789  # a step meant as it is
    assert snap_step(1.0 / 3.0) == 1.0 / 3.0        # not near a 12-digit value


def test_the_export_command_writes_a_checked_archive_and_refuses_a_bad_name(tmp_path,
                                                                             capsys):
    from orchestrator.cli import main
    out = tmp_path / "g500.ssp"
    assert main(["export", "station_keeping", "--ssp", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"{out}: 2 components, 17 connections, base step 0.01 s" in text
    assert "valid against the SSP 1.0 schemas" in text and out.is_file()
    with zipfile.ZipFile(out) as z:  # the scenario's values: the current switched on
        ssv = z.read("resources/vehicle.ssv").decode()
    assert '<ssv:Parameter name="current_on"><ssv:Boolean value="true"/>' in ssv
    assert main(["export", "nope", "--ssp", str(tmp_path / "x.ssp")]) == 2
    assert "no scenario or system 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x.ssp").exists()
    js = tmp_path / "push.json"
    assert main(["export", "station_keeping", "--cosim-scenario", str(js),
                 "--set", "events.push.value=50"]) == 0
    text = capsys.readouterr().out
    assert f"{js}: 2 events in libcosim's scenario format, end 30.0 s" in text
    assert "its duration is a reset at t = 11.0 s" in text and "gauss-seidel" in text
    import json
    doc = json.loads(js.read_text())
    assert doc["end"] == 30.0 and doc["events"] == [
        {"time": 10.0, "model": "vehicle", "variable": "force_ext[2]", "action": "override",
         "value": 50.0},
        {"time": 11.0, "model": "vehicle", "variable": "force_ext[2]", "action": "reset"}]
    assert main(["export", "station_keeping"]) == 2
    assert "give --ssp OUT.ssp, --cosim-scenario OUT.json, or both" in capsys.readouterr().err


@pytest.mark.parametrize("scenario", builtin_names(SCENARIOS_DIR))
def test_every_builtin_scenario_exports_its_events_one_per_element(scenario):
    from orchestrator.ssp_export import cosim_scenario
    plan = plan_for(scenario)
    doc, notes = cosim_scenario(plan)
    assert doc["end"] == plan.n_steps * plan.base_step
    assert len(doc["events"]) == sum(len(e.elements) for e in plan.events)
    for e, (ev, v) in zip(doc["events"], [(ev, v) for ev in plan.events for v in ev.elements]):
        assert e["time"] == ev.step * plan.base_step and e["model"] == ev.unit
        assert e["variable"] == v.name and e["action"] == ev.action
    assert sum("duration is a reset" in n for n in notes) == \
        sum(e.duration is not None for e in plan.scenario.events)
