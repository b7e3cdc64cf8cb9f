"""One FMU, loaded twice in one process: fmpy extracts each simulation anew and deletes the
folder after it, while the FMU's Python code stays imported from the first. Every data file a
unit reads (skill, template, noise model, designs, the vehicle's kernel) must come from the
instance's own resources (models.framework.shipped), never from where its package was first
imported. Each built FMU, run twice by fmpy and then once by libcosim in one process, gives
what it gives in a fresh process."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = r'''
import json, sys
from fmpy import read_model_description, simulate_fmu

mode, out, fmus = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
STEP, STEPS = 0.05, 4

def outputs(path):
    return [v.name for v in read_model_description(path).modelVariables
            if v.causality == "output" and v.type in ("Real", "Integer", "Boolean")]

def with_fmpy(path):
    r = simulate_fmu(path, stop_time=STEP * STEPS, output_interval=STEP, output=outputs(path))
    return {n: [float(x) for x in r[n]][-1] for n in r.dtype.names if n != "time"}

def with_libcosim(path, name):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(step_size=int(STEP * 1e9))
    i = ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name=name))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    get = {0: obs.last_real_values, 1: obs.last_integer_values, 3: obs.last_boolean_values}
    refs = {(v.name.decode() if isinstance(v.name, bytes) else v.name): v
            for v in ex.slave_variables(i)}
    ex.step(STEPS)
    return {n: float(get[int(refs[n].type)](i, [refs[n].reference])[0]) for n in outputs(path)}

results = {}
for name, path in fmus.items():
    if mode == "fmpy":  # each FMU once, each the first of its kind in this process
        results[name] = [with_fmpy(path)]
    elif mode == "libcosim":
        results[name] = [with_libcosim(path, name)]
    else:  # "again": twice in fmpy, then in libcosim, in this one process
        results[name] = [with_fmpy(path), with_fmpy(path), with_libcosim(path, name)]
with open(out, "w") as f:
    json.dump(results, f)
'''


def _same(a: dict, b: dict) -> list:
    """The outputs whose values differ (NaN equals NaN)."""
    return [k for k in a if not (a[k] == b.get(k) or (math.isnan(a[k]) and
                                                      math.isnan(b.get(k, 0.0))))]


def test_every_built_fmu_runs_twice_in_fmpy_then_in_libcosim_in_one_process_as_in_a_fresh_one(
        unit_fmus, tmp_path):
    pytest.importorskip("libcosimpy")
    fmus = json.dumps({name: str(path) for name, path in sorted(unit_fmus.items())})
    script = tmp_path / "twice.py"
    script.write_text(SCRIPT)
    got = {}
    for mode in ("fmpy", "libcosim", "again"):
        out = tmp_path / f"{mode}.json"
        proc = subprocess.run([sys.executable, str(script), mode, str(out), fmus],
                              capture_output=True, text=True, timeout=600, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-3000:]
        got[mode] = json.loads(out.read_text())
    assert sorted(got["again"]) == sorted(unit_fmus)
    for name, (first, second, libcosim) in got["again"].items():
        fresh, fresh_cosim = got["fmpy"][name][0], got["libcosim"][name][0]
        assert first, name  # it has outputs
        assert _same(fresh, first) == [], (name, "the first fmpy run")
        assert _same(fresh, second) == [], (name, "the second fmpy run, in the same process")
        assert _same(fresh_cosim, libcosim) == [], (name, "libcosim after fmpy, in the same "
                                                    "process")
