"""SSP systems imported (issue 17): a scenario's system may name an .ssp archive or an .ssd
file. A round trip (export, import, run) gives the original's trace bit for bit; an SSP
without valvesim's annotation runs on the Jacobi algorithm, as libcosim runs it; bad SSP
input is refused with one clear message per problem, every problem at once."""
from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import pytest

from orchestrator.api import load, run
from orchestrator.cli import main
from orchestrator.config import SCENARIOS_DIR, SYSTEMS_DIR
from orchestrator.errors import ConfigError
from orchestrator.ssp_export import export_ssp, plan_for


@pytest.fixture(scope="module")
def g500_ssp(tmp_path_factory) -> Path:
    """g500 exported alone (its own values, a scenario seed of 0)."""
    out = tmp_path_factory.mktemp("ssp") / "g500.ssp"
    return export_ssp(plan_for(str(SYSTEMS_DIR / "g500.toml")), out)


def _scenario_on(tmp_path: Path, name: str, system: str, extra: str = "") -> Path:
    """A built-in scenario's copy whose system is ``system``."""
    text = (SCENARIOS_DIR / f"{name}.toml").read_text()
    text = re.sub(r'(?m)^system = "\w+"', f"system = {json.dumps(system)}", text)
    sc = tmp_path / f"{name}_on_{Path(system).stem}.toml"
    sc.write_text(text + extra)
    return sc


def _same_run(a: Path, b: Path):
    assert (a / "trace.csv").read_bytes() == (b / "trace.csv").read_bytes()
    ma, mb = (json.loads((x / "metrics.json").read_text()) for x in (a, b))
    for m in (ma, mb):
        # times, and the run key: the identity of what was run (here the archive's
        # extracted FMUs beside the built-in ones), not a result
        for k in [k for k in m if "wall" in k or k in ("process_startup_s",
                                                       "real_time_factor", "run_key")]:
            del m[k]
    assert ma == mb


def test_round_trip_g500_export_import_run_is_bit_for_bit(g500_ssp, tmp_path):
    """station_keeping (seed 1, a push, the current on) on the imported archive: the same
    trace as on g500.toml. The archive's derived seeds are derived again from the
    scenario's seed (valvesim's annotation names them), the algorithm is Gauss-Seidel
    again."""
    sc = _scenario_on(tmp_path, "station_keeping", str(g500_ssp))
    assert load(str(sc)).algorithm == "gauss-seidel"
    r = run(sc, tmp_path / "imported")
    assert r.status == "completed" and r.metrics["max_deviation_m"] > 0.01
    run("station_keeping", tmp_path / "original")
    _same_run(tmp_path / "imported", tmp_path / "original")


def test_round_trip_of_the_valve_turn_system_keeps_its_labels_and_trace(tmp_path):
    """Ten units, file parameters, labels with references: the first 5 s bit for bit."""
    ssp = export_ssp(plan_for("valve_turn"), tmp_path / "turn.ssp")
    sc = _scenario_on(tmp_path, "valve_turn", str(ssp))
    a = run(sc, tmp_path / "imported", sets=["duration=5"])
    b = run("valve_turn", tmp_path / "original", sets=["duration=5"])
    assert a.status == b.status == "completed"
    assert a.metrics["navigation"] == "ekf-slam" and a.metrics["vision"] == b.metrics["vision"]
    _same_run(tmp_path / "imported", tmp_path / "original")


def test_an_unpacked_ssd_runs_as_its_archive(g500_ssp, tmp_path):
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(g500_ssp) as z:
        z.extractall(folder)
    sc = _scenario_on(tmp_path, "station_keeping", str(folder / "SystemStructure.ssd"),
                      "").read_text()
    sc_path = tmp_path / "on_ssd.toml"
    sc_path.write_text(sc.replace("duration = 30.0", "duration = 12.0"))
    run(sc_path, tmp_path / "ssd")
    run("station_keeping", tmp_path / "toml", sets=["duration=12"])
    _same_run(tmp_path / "ssd", tmp_path / "toml")


def _rewrite(src: Path, dst: Path, ssd=None, drop=(), replace=None) -> Path:
    """A copy of an archive with its SSD passed through ``ssd`` (text -> text), members
    dropped, or members replaced ({name: bytes})."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if info.filename in drop:
                continue
            data = zin.read(info.filename)
            if replace and info.filename in replace:
                data = replace[info.filename]
            if info.filename == "SystemStructure.ssd" and ssd is not None:
                data = ssd(data.decode()).encode()
            zout.writestr(info, data)
    return dst


def test_an_ssp_without_valvesims_annotation_runs_on_jacobi_as_libcosim(g500_ssp, tmp_path):
    foreign = _rewrite(g500_ssp, tmp_path / "foreign.ssp", ssd=lambda t: re.sub(
        r'\s*<ssc:Annotation type="org.valvesim">.*?</ssc:Annotation>', "", t, flags=re.S))
    sc = _scenario_on(tmp_path, "station_keeping", str(foreign))
    plan = load(str(sc))
    assert plan.algorithm == "jacobi" and plan.base_step == 0.01
    assert [plan.units[u].step_mult for u in ("vehicle", "autopilot")] == [1, 5]
    # the seeds of its SSV are explicit now: the archive's, derived from seed 0
    explicit = {v.name: x for v, x in plan.start_values["vehicle"]}
    assert plan.seeds == {}  # none derived from station_keeping's seed 1
    assert explicit["seed"] == plan_for(str(SYSTEMS_DIR / "g500.toml")).seeds["vehicle"]


def _refused(tmp_path, archive: Path, capsys) -> str:
    sc = _scenario_on(tmp_path, "station_keeping", str(archive))
    assert main(["run", str(sc), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and not (tmp_path / "never").exists()
    print(err)
    return err


def test_malformed_xml_is_refused_naming_the_file_and_line(g500_ssp, tmp_path, capsys):
    bad = _rewrite(g500_ssp, tmp_path / "bad.ssp", ssd=lambda t: t[: len(t) // 2])
    err = _refused(tmp_path, bad, capsys)
    assert f"{bad}: SystemStructure.ssd: not well-formed XML:" in err
    assert "line" in err and "1 problem found" in err


def test_a_connection_to_a_connector_that_does_not_exist_is_refused(g500_ssp, tmp_path,
                                                                  capsys):
    bad = _rewrite(g500_ssp, tmp_path / "bad.ssp", ssd=lambda t: t.replace(
        'endElement="autopilot" endConnector="eta[3]"',
        'endElement="autopilot" endConnector="eta[9]"'))
    err = _refused(tmp_path, bad, capsys)
    assert "Connection 8 (vehicle.eta[3] -> autopilot.eta[9], line" in err
    assert "component 'autopilot' has no connector 'eta[9]'; allowed: " in err


def test_a_missing_fmu_is_refused_naming_the_component(g500_ssp, tmp_path, capsys):
    bad = _rewrite(g500_ssp, tmp_path / "bad.ssp", drop=("resources/autopilot.fmu",))
    err = _refused(tmp_path, bad, capsys)
    assert "Component 'autopilot' (line" in err
    assert "its FMU 'resources/autopilot.fmu' is not in the archive" in err
    assert "1 problem found" in err  # its connections are not said again


def test_a_unit_mismatch_is_refused_on_the_connector_and_on_the_connection(
        g500_ssp, tmp_path, capsys):
    def edit(t):
        # autopilot's eta[1] declared in rad (its FMU says m); a connection rewired from a
        # position (m) to an angle (rad)
        t = t.replace('<ssd:Connector name="eta[1]" kind="input"><ssc:Real unit="m"/>',
                      '<ssd:Connector name="eta[1]" kind="input"><ssc:Real unit="rad"/>')
        return t.replace('startElement="vehicle" startConnector="eta[2]" '
                         'endElement="autopilot" endConnector="eta[2]"',
                         'startElement="vehicle" startConnector="eta[2]" '
                         'endElement="autopilot" endConnector="eta[4]"')
    bad = _rewrite(g500_ssp, tmp_path / "bad.ssp", ssd=edit)
    err = _refused(tmp_path, bad, capsys)
    assert "2 problems found" in err
    assert re.search(r"Component 'autopilot' \(line \d+\): Connector 'eta\[1\]' \(line \d+\): "
                     r"a unit mismatch: the connector is in 'rad', the FMU's variable in 'm'; "
                     r"allowed: unit 'm'", err), err
    assert "(vehicle.eta[2] -> autopilot.eta[4], line" in err
    assert f"{bad}: SystemStructure.ssd: Connection 7 (vehicle.eta[2] -> autopilot.eta[4], " \
        "line 126): a unit mismatch: vehicle.eta[2] is in 'm', autopilot.eta[4] in 'rad'" in err


def test_every_problem_of_an_archive_is_said_at_once(g500_ssp, tmp_path, capsys):
    ssv = b'<?xml version="1.0"?><ssv:ParameterSet xmlns:ssv="' \
        b'http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" ' \
        b'name="vehicle"><ssv:Parameters><ssv:Parameter name="mass"><ssv:Real value="heavy"/>' \
        b'</ssv:Parameter><ssv:Parameter name="wings"><ssv:Real value="2"/></ssv:Parameter>' \
        b'</ssv:Parameters></ssv:ParameterSet>'

    def edit(t):
        t = re.sub(r'<osp:FixedStepAlgorithm baseStepSize="[^"]*"/>', "", t)
        return t.replace('startConnector="nu[6]"', 'startConnector="nu[7]"')
    bad = _rewrite(g500_ssp, tmp_path / "bad.ssp", ssd=edit,
                   replace={"resources/vehicle.ssv": ssv})
    err = _refused(tmp_path, bad, capsys)
    assert "4 problems found" in err
    assert "ssd:DefaultExperiment: no base step" in err
    assert "resources/vehicle.ssv: Parameter 'mass' (line 1): 'heavy' is not an ssv:Real " \
        "value" in err
    assert "resources/vehicle.ssv: Parameter 'wings' (line 1): the FMU of 'vehicle' " \
        "(resources/vehicle.fmu) has no variable 'wings'" in err
    assert "component 'vehicle' has no connector 'nu[7]'" in err


def test_a_file_that_is_no_archive_is_refused(tmp_path, capsys):
    bad = tmp_path / "bad.ssp"
    bad.write_text("not a zip")
    err = _refused(tmp_path, bad, capsys)
    assert f"{bad}: not an SSP archive (a zip file)" in err


FOREIGN_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription name="made-elsewhere" version="1.0"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">
  <ssd:System name="oscillators">
    <ssd:Elements>
      <ssd:Component name="left" source="cmass.fmu">
        <ssd:Connectors>
          <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="f_coupling" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x_other" kind="input"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="initial">
                <ssv:Parameters>
                  <ssv:Parameter name="x"><ssv:Real value="0.1"/></ssv:Parameter>
                  <ssv:Parameter name="damping"><ssv:Real value="0.2"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="right" source="cmass.fmu">
        <ssd:Connectors>
          <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="f_coupling" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x_other" kind="input"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:Annotations>
          <ssc:Annotation type="com.opensimulationplatform">
            <osp:StepSizeHint value="0.004"/>
          </ssc:Annotation>
        </ssd:Annotations>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="left" startConnector="x"
                      endElement="right" endConnector="x_other"/>
      <ssd:Connection startElement="right" startConnector="x"
                      endElement="left" endConnector="x_other"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment>
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="1e-3"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def test_an_ssp_made_elsewhere_runs_as_in_libcosim_bit_for_bit(tmp_path, c_fmu):
    """libcosim's style (its tests/data/ssp/demo): the FMUs at the archive's root, inline
    parameter values, connectors without units, no type attribute, no valvesim annotation, a
    step hint on one component (4 ms on a 1 ms base step). valvesim runs it on Jacobi."""
    pytest.importorskip("libcosimpy")
    import numpy as np
    from orchestrator.results_reader import load_trace
    from orchestrator.ssp_export import libcosim_run
    archive = tmp_path / "elsewhere.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("SystemStructure.ssd", FOREIGN_SSD)
        z.write(c_fmu, "cmass.fmu")
    sc = tmp_path / "sc.toml"
    sc.write_text(f'system = "{archive}"\nduration = 0.5\n')
    plan = load(str(sc))
    assert plan.algorithm == "jacobi"
    assert plan.units["right"].step_mult == 4
    r = run(sc, tmp_path / "valvesim")
    assert r.status == "completed"
    tr = load_trace(tmp_path / "valvesim")
    assert tr["left.x"][0] == 0.1 and tr["left.damping"][0] == 0.2
    assert tr["right.x_other"][0] == 0.1 and tr["left.f_coupling"][0] == 5.0 * -0.1
    signals = [c for c in tr if c != "time"]
    got = libcosim_run(archive, plan.n_steps, signals)
    worst = {s: float(np.max(np.abs(tr[s][1:] - got[s]))) for s in signals}
    print(f"made elsewhere: the largest difference per signal {worst}")
    assert all(w == 0.0 for w in worst.values()), worst


def test_a_loop_of_direct_dependencies_runs_on_jacobi_initialised_as_libcosim(
        write, tmp_path, libcosim_worst):
    """Two panels, each one's handle angle (its start plus the handle_turn input, a direct
    dependency) the other's handle_turn: Gauss-Seidel refuses the loop; Jacobi takes every
    input from the previous step, and initialises over the loop as libcosim does (as many
    rounds of set inputs and get outputs in initialisation mode as there are units), the
    same traces as libcosim's, bit for bit."""
    from orchestrator.results_reader import load_trace
    system = """
        [master]
        base_step = 0.01
        algorithm = "{alg}"
        [units.p]
        fmu = "panel"
        parameters = {{ handle_angle_0 = [0.1, 0.2, 0.3, 0.4] }}
        [units.q]
        fmu = "panel"
        step = 0.02
        [[connections]]
        from = "p.handle_angle"
        to = "q.handle_turn"
        [[connections]]
        from = "q.handle_angle"
        to = "p.handle_turn"
    """
    scenario = 'system = "sys.toml"\nduration = 1.0\n[record]\nsignals = ["p.handle_angle", "q.handle_angle"]\n'
    write("sys.toml", system.format(alg="gauss-seidel"))
    sc = write("sc.toml", scenario)
    with pytest.raises(ConfigError, match="algebraic loop at initialisation"):
        load(str(sc))
    write("sys.toml", system.format(alg="jacobi"))
    plan = load(str(sc))
    assert plan.init_order is None
    assert run(sc, tmp_path / "valvesim").status == "completed"
    tr = load_trace(tmp_path / "valvesim")
    worst = libcosim_worst(plan, tr, events=False)
    assert len(worst) == 8 and all(w == 0.0 for w in worst.values()), worst
    # the angles grow through the loop: each panel adds its start to the other's angle
    assert tr["p.handle_angle[1]"][-1] > tr["p.handle_angle[1]"][0] + 1.0


def test_an_imported_archive_exports_as_it_was(g500_ssp, tmp_path):
    """export(import(export(g500))) == export(g500): the same SSD, SSVs and FMUs."""
    again = export_ssp(plan_for(str(g500_ssp)), tmp_path / "again.ssp")
    with zipfile.ZipFile(g500_ssp) as a, zipfile.ZipFile(again) as b:
        assert sorted(a.namelist()) == sorted(b.namelist())
        for name in a.namelist():
            assert a.read(name) == b.read(name), name


def test_an_archive_given_as_the_scenario_is_refused_with_what_to_write(g500_ssp, capsys):
    assert main(["validate", str(g500_ssp)]) == 2
    err = capsys.readouterr().err
    assert f"{g500_ssp}: an SSP system, not a scenario; allowed: a scenario .toml that names " \
           'it: system = "g500.ssp" and a duration' in err


def _with_params(extra: str) -> dict:
    """The vehicle's SSV with ``extra`` parameters added (archive member -> bytes)."""
    head = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="http://ssp-'
            'standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="vehicle">\n'
            '<ssv:Parameters>\n')
    return {"resources/vehicle.ssv": (head + extra + "</ssv:Parameters></ssv:ParameterSet>\n")
            .encode()}


def _p(name, kind, value, unit=""):
    u = f' unit="{unit}"' if unit else ""
    return f'<ssv:Parameter name="{name}"><ssv:{kind} value="{value}"{u}/></ssv:Parameter>\n'


AP = '<ssd:Component name="autopilot" source="resources/autopilot.fmu" ' \
    'type="application/x-fmu-sharedlibrary">'


@pytest.mark.parametrize("case, edit, replace, said", [
    ("duplicate component", lambda t: t.replace(
        "</ssd:Elements>", t[t.index(AP):t.index("</ssd:Component>", t.index(AP)) + 16] +
        "\n    </ssd:Elements>"), None,
     "a second component named 'autopilot'; allowed: a name of its own for each component"),
    ("value in another unit", None, _with_params(_p("current_mean[1]", "Real", 20, "cm/s")),
     "resources/vehicle.ssv: Parameter 'current_mean[1]' (line 4): a unit mismatch: the value "
     "is in 'cm/s', current_mean[1] in 'm/s'"),
    ("a Real for an Integer", None, _with_params(_p("seed", "Real", 2.5)),
     "Parameter 'seed' (line 4): an ssv:Real for seed, which is Integer; allowed: ssv:Integer"),
    ("out of range, said by the plan", None, _with_params(_p("mass", "Real", -1.0)),
     "resources/vehicle.ssv: Parameter 'mass' (line 4): "),
    ("the SSD redefines m", lambda t: t.replace('<ssc:Unit name="m"><ssc:BaseUnit m="1"/>',
                                                '<ssc:Unit name="m"><ssc:BaseUnit kg="1"/>'),
     None, "a unit mismatch: the connector is in 'm', the FMU's variable in 'm'"),  # 13
    ("a step hint in another namespace", lambda t: t.replace(
        '<osp:StepSizeHint value="0.05"/>',
        '<x:StepSizeHint xmlns:x="urn:elsewhere" value="0.05"/>'), None,
     "<StepSizeHint> in the namespace 'urn:elsewhere'; allowed: the namespace "
     "http://opensimulationplatform.com/SSP/OSPAnnotations"),
    ("a connector of kind inout", lambda t: t.replace(
        '<ssd:Connector name="mode" kind="input">', '<ssd:Connector name="mode" kind="inout">'),
     None, "Connector 'mode' (line 72): kind 'inout'; allowed: input, output, parameter"),
    ("model exchange", lambda t: t.replace(AP, AP[:-1] + ' implementation="ModelExchange">'),
     None, "implementation 'ModelExchange'; allowed: CoSimulation or Any"),
    ("parameters of the system itself", lambda t: t.replace(
        "    <ssd:Elements>", '    <ssd:ParameterBindings><ssd:ParameterBinding source="resour'
        'ces/vehicle.ssv"/></ssd:ParameterBindings>\n    <ssd:Elements>', 1), None,
     "ssd:System/ssd:ParameterBindings (line 4): parameter bindings of the system itself"),
])
def test_more_bad_archives_are_refused_by_element(g500_ssp, tmp_path, capsys, case, edit,
                                                  replace, said):
    bad = _rewrite(g500_ssp, tmp_path / "bad.ssp", ssd=edit, replace=replace)
    err = _refused(tmp_path, bad, capsys)
    assert said in err, (case, err)
    # one problem, or one per element it touches (each connector in the redefined m)
    assert ("13 problems" if "redefines" in case else "1 problem found") in err, (case, err)


def test_an_ssp_naming_its_files_by_url_and_dot_paths_imports(g500_ssp, tmp_path):
    ok = _rewrite(g500_ssp, tmp_path / "dots.ssp", ssd=lambda t: t.replace(
        'source="resources/vehicle.ssv"', 'source="file:./resources/../resources/vehicle.ssv"')
        .replace('source="resources/autopilot.fmu"', 'source="./resources/autopilot%2Efmu"'))
    plan = load(str(_scenario_on(tmp_path, "station_keeping", str(ok))))
    assert {v.name for v, _ in plan.start_values["vehicle"]} >= {"seed", "current_on"}


def test_a_corrupt_archive_is_refused_naming_the_member(g500_ssp, tmp_path, capsys):
    """One byte of a stored FMU flipped: its CRC fails when it is read."""
    stored = tmp_path / "stored.ssp"
    with zipfile.ZipFile(g500_ssp) as zin, zipfile.ZipFile(stored, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info.filename, zin.read(info.filename), zipfile.ZIP_STORED)
    data = bytearray(stored.read_bytes())
    with zipfile.ZipFile(stored) as z:
        info = z.getinfo("resources/autopilot.fmu")
    at = info.header_offset + 30 + len(info.filename) + 1000  # inside its data
    data[at] ^= 0xFF
    stored.write_bytes(bytes(data))
    err = _refused(tmp_path, stored, capsys)
    assert "Component 'autopilot' (line 70): its FMU 'resources/autopilot.fmu' cannot be " \
           "read: BadZipFile: Bad CRC-32" in err


def test_small_systems_export_valid_and_import(write, tmp_path):
    """One unit and no connections; two lowpass units whose ports declare no unit: the SSD
    has no empty Connections or Units (the schemas refuse them) and imports again."""
    write("one.toml", '[master]\nbase_step = 0.01\n[units.m]\nfmu = "oscillator"\n')
    write("two.toml", '[master]\nbase_step = 0.01\n[units.a]\nfmu = "lowpass"\n'
          '[units.b]\nfmu = "lowpass"\n[[connections]]\nfrom = "a.y"\nto = "b.u"\n')
    for name in ("one", "two"):
        archive = export_ssp(plan_for(str(tmp_path / f"{name}.toml")), tmp_path / f"{name}.ssp")
        with zipfile.ZipFile(archive) as z:
            from orchestrator.ssp_format import validate_ssd
            assert validate_ssd(z.read("SystemStructure.ssd").decode()) == []
        sc = write(f"{name}_sc.toml", f'system = "{name}.ssp"\nduration = 0.1\n')
        assert run(sc, tmp_path / f"{name}_run").status == "completed"


def test_an_export_onto_a_folder_is_refused_and_leaves_nothing(tmp_path, capsys):
    (tmp_path / "out.ssp").mkdir()
    assert main(["export", "g500", "--ssp", str(tmp_path / "out.ssp")]) == 2
    err = capsys.readouterr().err
    assert f"--ssp {tmp_path / 'out.ssp'}: is a folder; allowed: a file to write" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.ssp"]


def test_a_folder_named_as_an_archive_is_said_to_be_a_folder(tmp_path, capsys):
    (tmp_path / "dir.ssp").mkdir()
    err = _refused(tmp_path, tmp_path / "dir.ssp", capsys)
    assert "is a folder, not a file" in err
