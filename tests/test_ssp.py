"""Systems as SSP archives (issue 17, in progress): every built-in system exports to an
archive whose SystemStructure.ssd validates against the SSP 1.0 schemas FMPy ships, with its
FMUs and parameter sets (floats at round-trip precision); libcosim runs the exported two_mass
and g500 and computes the same traces as valvesim's Jacobi master, bit for bit."""
from __future__ import annotations

import math
import re
import zipfile

import numpy as np
import pytest
from lxml import etree

from analysis.traces import load_trace
from orchestrator.api import run
from orchestrator.config import SYSTEMS_DIR, builtin_names
from orchestrator.errors import ConfigError
from orchestrator.ssp import (SSV, export_ssp, libcosim_run, plan_for, system_structure,
                              unit_definition, validate_ssd)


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
        write, tmp_path, system, duration, record, sets):
    pytest.importorskip("libcosimpy")
    sc = _jacobi(write, system, duration, record, sets)
    r = run(sc, tmp_path / "valvesim")
    assert r.status == "completed"
    tr = load_trace(tmp_path / "valvesim")
    plan = plan_for(str(sc))
    archive = export_ssp(plan, tmp_path / "exported.ssp")
    signals = [c for c in tr if c != "time"]
    got = libcosim_run(archive, plan.n_steps, signals)
    worst = {}
    for s in signals:
        a, b = tr[s][1:], got[s]  # valvesim's trace starts at t = 0, libcosim's after a step
        assert len(a) == len(b)
        worst[s] = float(np.max(np.abs(a - b)))
    print(f"{system}: the largest difference per signal {worst}")
    assert all(w == 0.0 for w in worst.values())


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
