"""A process in which pythonfmu FMUs ran ends through the interpreter's normal teardown, exit
code 0, its heap intact (models/framework/teardown.py has the cause: pythonfmu 0.7's unload
destructor writes into its freed state at exit(); the state is now released before)."""
import os
import shutil
import subprocess
import sys
import textwrap
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

ALL_UNITS = """
[master]
base_step = 0.01
""" + "".join(f'[units.{u}]\nfmu = "{u}"\n' for u in
              ("oscillator", "lowpass", "vehicle", "autopilot", "arm", "reach"))

API_SCRIPT = """
import sys
from orchestrator.api import run
r = run(sys.argv[1], out=sys.argv[2])
assert r.status == "completed", r.status
"""

# a Python master that is not valvesim: fmpy alone, with valvesim's packages blocked, so that
# only the FMUs' own registration (models.framework.teardown) can release pythonfmu's state
FOREIGN_SCRIPT = r"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("models", "orchestrator", "analysis"):
            raise ImportError(f"valvesim's package {name} is blocked here")
sys.meta_path.insert(0, Block())
from fmpy import simulate_fmu
for fmu in sys.argv[1:]:
    simulate_fmu(fmu, stop_time=0.05, step_size=0.01)
"""


def _run(args, **kw):
    return subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=REPO, **kw)


@pytest.mark.slow
def test_a_script_that_runs_a_scenario_through_api_run_exits_0_on_its_own_50_times(tmp_path,
                                                                                  unit_fmus):
    """Every unit's FMU in one run (six pythonfmu libraries), 50 processes, two at a time."""
    (tmp_path / "system.toml").write_text(ALL_UNITS)
    sc = tmp_path / "scenario.toml"
    sc.write_text('system = "system.toml"\nduration = 0.05\n')
    script = tmp_path / "script.py"
    script.write_text(API_SCRIPT)

    def one(i):
        return _run([sys.executable, str(script), str(sc), str(tmp_path / f"r{i}")])

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(one, range(50)))
    bad = [(i, r.returncode, r.stderr[-300:]) for i, r in enumerate(results) if r.returncode]
    assert not bad, bad
    assert all("corrupted" not in r.stderr for r in results)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
@pytest.mark.parametrize("master", ["valvesim", "fmpy alone"])
def test_no_invalid_access_at_exit_under_valgrind(tmp_path, unit_fmus, master):
    """Deterministic where the crash is not: unfixed, valgrind reports an invalid read in
    finalizePythonInterpreter, called by _dl_fini, of a block freed by __run_exit_handlers."""
    if master == "valvesim":
        script = textwrap.dedent("""
            import sys
            from fmpy import read_model_description
            from orchestrator.fmi import Instance
            f = sys.argv[1]
            inst = Instance("a", f, read_model_description(f), lambda *a: None)
            inst.setup(0.0, 1.0); inst.enter_init(); inst.exit_init()
            inst.do_step(0.0, 0.01); inst.close()
        """)
    else:
        script = FOREIGN_SCRIPT
    (tmp_path / "s.py").write_text(script)
    env = dict(os.environ, PYTHONMALLOC="malloc")
    r = _run(["valgrind", "--error-limit=no", sys.executable, str(tmp_path / "s.py"),
              str(unit_fmus["lowpass"])], env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "finalizePythonInterpreter" not in r.stderr, r.stderr[-4000:]
    assert "free'd" not in r.stderr or "vs_lowpass" not in r.stderr


def test_our_fmus_end_cleanly_in_another_python_master(tmp_path, unit_fmus):
    script = tmp_path / "foreign.py"
    script.write_text(FOREIGN_SCRIPT)
    fmus = [str(unit_fmus[u]) for u in ("oscillator", "lowpass", "vehicle", "arm")]
    for _ in range(10):
        r = _run([sys.executable, str(script), *fmus])
        assert r.returncode == 0, r.stderr[-1000:]


def test_release_resets_every_loaded_pythonfmu_library_once_and_again_harmlessly(tmp_path,
                                                                                unit_fmus):
    script = tmp_path / "count.py"
    script.write_text(textwrap.dedent("""
        import sys
        from fmpy import read_model_description
        from orchestrator.fmi import Instance
        from models.framework.teardown import release_pythonfmu_state
        insts = []
        for f in sys.argv[1:]:
            i = Instance(f, f, read_model_description(f), lambda *a: None)
            i.setup(0.0, 1.0); i.enter_init(); i.exit_init(); i.do_step(0.0, 0.01)
            insts.append(i)
        for i in insts:
            i.close()
        print(release_pythonfmu_state(), release_pythonfmu_state())
    """))
    fmus = [str(unit_fmus[u]) for u in ("oscillator", "lowpass", "autopilot")]
    r = _run([sys.executable, str(script), *fmus])
    assert r.returncode == 0, r.stderr[-1000:]
    assert r.stdout.split() == ["3", "3"]
