"""FMU builds: fmpy validation, units and descriptions, dependencies, caching, isolation of
builds in one process, and self-containment (other masters run them without valvesim)."""
import json
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from models.framework.build import (BuildError, build_fmu, build_record, builtin_units,
                                    built_hash, is_fresh, source_hash, unit_sources, validate,
                                    MODELS_ROOT)
from orchestrator.fmi import Instance


@pytest.mark.parametrize("unit", builtin_units())
def test_every_unit_builds_to_a_valid_fmu_with_units_and_descriptions(unit, unit_fmus):
    fmu = unit_fmus[unit]
    assert validate(fmu) == []
    md = read_model_description(str(fmu))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    from importlib import import_module
    spec = import_module(f"models.{unit}").UNIT
    generic = {s.name for s in spec.scalars() if s.unit == ""}  # the lowpass's u and y
    for v in md.modelVariables:
        assert v.description, f"{v.name} has no description"
        if v.type == "Real":
            assert bool(v.unit) == (v.name not in generic), f"{v.name}: unit {v.unit!r}"
    assert unit != "lowpass" or len(generic) == 12
    # outputs depend only on what the port table declares
    declared = {s.name: s.port.depends_on for s in spec.scalars() if s.port.causality == "output"}
    for u in md.outputs:
        deps = {d.name.split("[")[0] for d in u.dependencies}
        assert u.dependencies is not None
        assert deps == set(declared[u.variable.name])


def test_dependencies_are_written_as_declared(unit_fmus):
    md = read_model_description(str(unit_fmus["oscillator"]))
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps == {"x": [], "v": [], "f_coupling": ["x_other"]}
    assert [u.variable.name for u in md.initialUnknowns] == ["f_coupling"]


def test_builds_are_reused_while_sources_are_unchanged(tmp_path):
    root = tmp_path / "models"
    shutil.copytree(MODELS_ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    a = build_fmu("lowpass", tmp_path / "out", root=root)
    stamp = a.stat().st_mtime_ns
    assert build_fmu("lowpass", tmp_path / "out", root=root).stat().st_mtime_ns == stamp
    core = root / "lowpass" / "core.py"
    core.write_text(core.read_text() + "\n# changed\n")
    assert built_hash(a) != source_hash("lowpass", root)
    b = build_fmu("lowpass", tmp_path / "out", root=root)
    assert built_hash(b) == source_hash("lowpass", root)
    # only the unit's own import closure counts: the oscillator's sources do not move lowpass
    h = source_hash("lowpass", root)
    osc = root / "oscillator" / "core.py"
    osc.write_text(osc.read_text() + "\n# changed\n")
    assert source_hash("lowpass", root) == h


def test_a_build_is_known_fresh_from_its_record_and_stale_after_any_change(tmp_path):
    """The build record lists the files an FMU was built from; a load hashes them again (no
    parse) and takes the build while they are byte for byte the same. Any change makes it
    stale: a file of the closure edited (even keeping its size and mtime), a module or a data
    file added to the unit's folder, a recorded file removed; and a build without the list
    (an older format) is not trusted."""
    import os
    root = tmp_path / "models"
    shutil.copytree(MODELS_ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    fmu = build_fmu("lowpass", tmp_path / "out", root=root)
    rec = build_record(fmu)
    assert rec["sources"] == [f.relative_to(root).as_posix()
                              for f in unit_sources("lowpass", root)]
    assert is_fresh(fmu, "lowpass", root) and rec["hash"] == source_hash("lowpass", root)
    assert not is_fresh(fmu, "oscillator", root)  # another unit's name
    # one byte changed, the size and the timestamps kept: content decides, not the stat
    ports = root / "framework" / "ports.py"
    st, text = ports.stat(), ports.read_text()
    i = text.index("Input")
    ports.write_text(text[:i] + "input" + text[i + 5:])
    os.utime(ports, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert ports.stat().st_size == st.st_size and ports.stat().st_mtime_ns == st.st_mtime_ns
    assert not is_fresh(fmu, "lowpass", root)
    assert source_hash("lowpass", root) != rec["hash"]
    ports.write_text(text)
    assert is_fresh(fmu, "lowpass", root)
    for extra in ("helper.py", "table.json"):  # each joins the closure: the build is stale
        (root / "lowpass" / extra).write_text("x = 1\n" if extra.endswith(".py") else "{}\n")
        assert not is_fresh(fmu, "lowpass", root), extra
        assert root / "lowpass" / extra in unit_sources("lowpass", root)
        (root / "lowpass" / extra).unlink()
    assert is_fresh(fmu, "lowpass", root)
    core = root / "lowpass" / "core.py"
    saved = core.read_bytes()
    core.unlink()
    assert not is_fresh(fmu, "lowpass", root)
    core.write_bytes(saved)
    # an older build record (no list of sources) is rebuilt, not trusted
    old = tmp_path / "old.fmu"
    with zipfile.ZipFile(fmu) as z, zipfile.ZipFile(old, "w") as w:
        for n in z.namelist():
            data = z.read(n)
            if n == "resources/valvesim_build.json":
                r = json.loads(data)
                del r["sources"]
                data = json.dumps(r).encode()
            w.writestr(n, data)
    assert built_hash(old) == rec["hash"] and not is_fresh(old, "lowpass", root)


def test_the_import_closure_is_parsed_once_per_content():
    """A load hashes each unit's closure; each file's imports are parsed once per content and
    process (models.framework.build._IMPORTS), and the closure found is the same."""
    from models.framework import build
    build._IMPORTS.clear()
    first = {u: unit_sources(u) for u in builtin_units()}
    parsed = len(build._IMPORTS)
    files = {f for fs in first.values() for f in fs if f.suffix == ".py"}
    assert parsed == len({f.read_bytes() for f in files})  # one parse per distinct file
    assert {u: unit_sources(u) for u in builtin_units()} == first
    assert len(build._IMPORTS) == parsed


def test_absolute_imports_of_the_package_are_refused(tmp_path):
    root = tmp_path / "models"
    shutil.copytree(MODELS_ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    core = root / "lowpass" / "core.py"
    core.write_text("from models.framework.ports import Input\n" + core.read_text())
    with pytest.raises(BuildError, match="absolute import"):
        build_fmu("lowpass", tmp_path / "out", root=root)


def _step_once(fmu: Path, name: str, f_ext: float):
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inst = Instance(name, fmu, md, lambda *a: None)
    inst.setup(0.0, None)
    inst.set_values("Real", [vr["x"]], [0.0])
    inst.enter_init()
    inst.exit_init()
    inst.set_values("Real", [vr["f_ext"]], [f_ext])
    inst.do_step(0.0, 0.1)
    return inst, inst.get_values("Real", [vr["x"]])[0]


def test_two_builds_of_one_unit_run_their_own_code_in_one_process(tmp_path, unit_fmus):
    """pythonfmu FMUs share sys.modules: each build must load its own copy of the code."""
    root = tmp_path / "models"
    shutil.copytree(MODELS_ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    core = root / "oscillator" / "core.py"
    src = core.read_text()
    assert 'inputs["f_ext"]]' in src
    core.write_text(src.replace('inputs["f_ext"]]', '2.0 * inputs["f_ext"]]'))
    other = build_fmu("oscillator", tmp_path / "out", root=root)
    a, xa = _step_once(unit_fmus["oscillator"], "a", 1.0)
    b, xb = _step_once(other, "b", 1.0)
    a2, xa2 = _step_once(unit_fmus["oscillator"], "a2", 1.0)
    # x(h) from rest under a constant force F: F/K (1 - cos(w h)), K = k + k_c, w^2 = K/m
    K, w = 15.0, np.sqrt(15.0)
    expect = (1 - np.cos(w * 0.1)) / K
    assert xa == pytest.approx(expect, rel=1e-12)
    assert xb == pytest.approx(2 * expect, rel=1e-12)
    assert xa2 == xa
    for i in (a, b, a2):
        i.close()


def test_many_instances_of_one_fmu_in_one_process(unit_fmus):
    """pythonfmu 0.7 drops a reference to the entry module's globals at every instantiation;
    the generated entry module compensates (see build.py), so 40 instances must work."""
    fmu = unit_fmus["lowpass"]
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    insts = [Instance(f"i{k}", fmu, md, lambda *a: None) for k in range(40)]
    u1, y1, tau1 = vr["u[1]"], vr["y[1]"], vr["tau[1]"]
    for k, inst in enumerate(insts):  # each its own time constant, all alive at once
        inst.setup(0.0, None)
        inst.set_values("Real", [tau1], [0.1 + 0.01 * k])
        inst.enter_init()
        inst.exit_init()
    for k, inst in enumerate(insts):
        inst.set_values("Real", [u1], [1.0])
        inst.do_step(0.0, 0.01)
    for k, inst in enumerate(insts):
        y = inst.get_values("Real", [y1])[0]
        assert y == pytest.approx(-math.expm1(-0.01 / (0.1 + 0.01 * k)), rel=1e-14), k
        inst.close()
    assert all(inst.freed for inst in insts)


BLOCKED_RUN = r'''
import json, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("models", "orchestrator", "analysis"):
            raise ImportError(f"valvesim's package {name} is blocked here")
sys.meta_path.insert(0, Block())
fmu = sys.argv[1]
from fmpy import simulate_fmu, read_model_description
r = simulate_fmu(fmu, start_values={"x": 0.1}, stop_time=1.0, step_size=0.01,
                 output_interval=0.01)
vr = {v.name: v.valueReference for v in read_model_description(fmu).modelVariables}
out = {"fmpy_t": [float(t) for t in r["time"]], "fmpy_x": [float(x) for x in r["x"]]}
if sys.argv[2] == "libcosim":
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy.CosimObserver import CosimObserver
    ex = CosimExecution.from_step_size(step_size=int(1e7))
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="osc"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    ex.real_initial_value(idx, vr["x"], 0.1)
    ex.simulate_until(int(1e9))
    out["libcosim_x_end"] = obs.last_real_values(idx, [vr["x"]])[0]
print("RESULT " + json.dumps(out))
'''


def test_fmu_runs_in_other_masters_without_valvesim(tmp_path, unit_fmus):
    """fmpy's simulate_fmu (and libcosim, where installed) run the FMU in a process where
    valvesim's packages cannot be imported: the FMU carries its own code."""
    import importlib.util
    which = "libcosim" if importlib.util.find_spec("libcosimpy") else "fmpy"
    fmu = tmp_path / "osc.fmu"
    shutil.copy(unit_fmus["oscillator"], fmu)  # not where valvesim keeps it
    script = tmp_path / "blocked.py"
    script.write_text(BLOCKED_RUN)
    r = subprocess.run([sys.executable, str(script), str(fmu), which], capture_output=True,
                       text=True, cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    line = [x for x in r.stdout.splitlines() if x.startswith("RESULT ")][-1]
    out = json.loads(line[7:])
    t = np.array(out["fmpy_t"])
    # free oscillation against k + k_c with the neighbour held at 0: x0 cos(w t)
    np.testing.assert_allclose(out["fmpy_x"], 0.1 * np.cos(np.sqrt(15.0) * t), atol=1e-13)
    if which == "libcosim":
        assert out["libcosim_x_end"] == pytest.approx(0.1 * np.cos(np.sqrt(15.0)), abs=1e-13)


def test_fmu_carries_its_code_and_build_record(unit_fmus):
    with zipfile.ZipFile(unit_fmus["oscillator"]) as z:
        names = z.namelist()
        rec = json.loads(z.read("resources/valvesim_build.json"))
    pkg = rec["package"]
    assert f"resources/{pkg}/oscillator/core.py" in names
    assert f"resources/{pkg}/framework/slave.py" in names
    assert "resources/pythonfmu/fmi2slave.py" in names
    assert not any("lowpass" in n for n in names)  # only the unit's own import closure
    assert rec["hash"] == source_hash("oscillator")


def test_fmu_runs_in_a_c_master_with_libpython_preloaded(tmp_path, unit_fmus):
    """A C master (tests/cmaster.c) loads the FMU's library with dlopen: with libpython
    preloaded and the packages on PYTHONPATH, as the README says, it runs and exits cleanly."""
    import os
    import sysconfig
    from orchestrator.cfmu import fmi_headers
    exe = tmp_path / "cmaster"
    src = Path(__file__).parent / "cmaster.c"
    subprocess.run(["gcc", "-O1", f"-I{fmi_headers()}", str(src), "-o", str(exe), "-ldl"],
                   check=True)
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    if not libpython.is_file():
        pytest.skip(f"this Python has no shared libpython ({libpython})")
    unz = tmp_path / "osc"
    with zipfile.ZipFile(unit_fmus["oscillator"]) as z:
        z.extractall(unz)
    md = read_model_description(str(unit_fmus["oscillator"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    env = dict(os.environ, LD_PRELOAD=str(libpython),
               PYTHONPATH=os.pathsep.join(sysconfig.get_paths()[k] for k in ("purelib", "platlib")))
    lib = unz / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    r = subprocess.run([str(exe), str(lib), md.guid, (unz / "resources").as_uri(),
                        str(vr["x"]), "100"], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert float(r.stdout.strip()) == pytest.approx(0.1 * np.cos(np.sqrt(15.0)), abs=1e-13)
