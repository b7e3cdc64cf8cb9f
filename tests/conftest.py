"""Shared fixtures: built FMUs (cached by source hash), the C test FMU, file writers, and the
session's shared runs (each made once per run key and read by every test that needs it)."""
from __future__ import annotations

import copy
import fcntl
import hashlib
import os
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def pytest_configure(config):
    """Tests named by node id (tests/test_x.py::test_y) run whatever their tier: the default
    `-m 'not slow'` (pyproject.toml) only chooses among the tests of whole files and folders."""
    if config.option.markexpr == "not slow" and any("::" in a for a in config.args):
        config.option.markexpr = ""


@pytest.fixture(scope="session")
def c_fmu(tmp_path_factory) -> Path:
    """The C test FMU (fmus/c/mass.c), compiled with gcc for this session."""
    from orchestrator.cfmu import build_c_fmu
    return build_c_fmu("mass", tmp_path_factory.mktemp("cfmu"))


@pytest.fixture(scope="session")
def unit_fmus() -> dict:
    from models.framework.build import build_all
    return build_all()


@pytest.fixture
def write(tmp_path):
    """write("name.toml", text) -> path, dedented, in this test's folder."""
    def _write(name: str, text: str) -> Path:
        p = tmp_path / name
        p.write_text(textwrap.dedent(text))
        return p
    return _write


def read_trace(path: Path) -> dict:
    """trace.csv -> {column: numpy array} (the analysis package's reader)."""
    from analysis.traces import load_trace
    return load_trace(Path(path).parent)


@pytest.fixture
def unit_alone(write, tmp_path):
    """unit_alone(unit, inputs, step, duration, sets=()) -> trace: the unit's FMU alone, its
    inputs held at ``inputs`` (name -> array) from the start, every variable recorded; for
    the parity of a unit's FMU with its core."""
    def _run(unit: str, inputs: dict, step: float, duration: float, sets=()):
        import numpy as np
        from orchestrator.api import run
        write("system.toml", f'[master]\nbase_step = {step}\n[units.{unit}]\nfmu = "{unit}"\n')
        lines = [f'"{unit}.{k}" = {list(map(float, np.ravel(v)))}' for k, v in inputs.items()]
        lines += [f'"{unit}.{k}" = {v}' for k, v in sets]
        sc = write("scenario.toml", f'system = "system.toml"\nduration = {duration}\n[set]\n'
                   + "\n".join(lines) + f'\n[record]\nsignals = ["{unit}.*"]\n')
        run(sc, out=tmp_path / f"{unit}_alone")
        return read_trace(tmp_path / f"{unit}_alone" / "trace.csv")
    return _run


@pytest.fixture(autouse=True)
def _close_figures():
    """Figures a test made are closed after it (pyplot keeps them otherwise)."""
    yield
    import sys
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")


@pytest.fixture
def libcosim_worst(tmp_path):
    """libcosim_worst(plan, trace) -> {signal: largest difference}: the plan exported (its
    events as libcosim's scenario) and run in libcosim (libcosimpy), against valvesim's
    ``trace`` (its row at t = 0 aside: libcosim's samples start after the first step)."""
    pytest.importorskip("libcosimpy")
    return lambda plan, trace, events=True: _libcosim_worst(plan, trace, tmp_path, events)


def _libcosim_worst(plan, trace: dict, folder: Path, events: bool) -> dict:
    import numpy as np
    from orchestrator.ssp import export_ssp, libcosim_run, write_cosim_scenario
    scenario = write_cosim_scenario(plan, folder / "cosim.json")[0] if events else None
    archive = export_ssp(plan, folder / "exported.ssp")
    signals = [c for c in trace if c != "time"]
    got = libcosim_run(archive, plan.n_steps, signals, every=plan.scenario.record_every,
                       scenario=scenario)
    worst = {}
    for s in signals:
        a, b = trace[s][1:], got[s]
        assert len(a) == len(b), s
        worst[s] = float(np.max(np.abs(a - b)))
    return worst


# ---------------------------------------------------------------------------- shared runs
class SharedRuns:
    """Runs that several tests read, each made once per test session and run key (the
    resolved scenario, FMUs, files and master: orchestrator.results.run_key) into the
    session's ``shared_runs`` folder, one under pytest-xdist's workers too (a lock file per
    key; the first worker to ask makes it). Read-only: a test that needs to write makes its
    own run. Every file of every shared run is checked unchanged at the session's end."""

    def __init__(self, root: Path):
        self.root = root
        self.root.mkdir(parents=True, exist_ok=True)
        self.seen: dict[str, tuple] = {}  # key -> (RunResult, {file: sha256})

    def __call__(self, scenario, sets=()):
        from orchestrator.api import finished_run, load, run
        from orchestrator.results import run_key
        plan = load(scenario, list(sets))
        key = run_key(plan)
        if key not in self.seen:
            out = self.root / f"{plan.scenario.path.stem}-{key[:16]}"
            with open(self.root / f".{key[:16]}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # another worker may be making it
                r = finished_run(plan, out)
                if r is None:
                    r = run(plan, out, force=True)
                    assert r.status in ("completed", "stopped"), (scenario, sets, r.status)
            self.seen[key] = (r, _files_digest(out))
        r, _ = self.seen[key]
        return type(r)(r.status, copy.deepcopy(r.metrics), r.out, r.exit_code)

    def changed(self) -> list[str]:
        return [str(r.out) for r, digest in self.seen.values() if _files_digest(r.out) != digest]


def _files_digest(folder: Path) -> dict:
    return {str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(folder.rglob("*")) if f.is_file()}


@pytest.fixture(scope="session")
def shared_run(tmp_path_factory):
    """shared_run(scenario, sets=()) -> RunResult: a run made once per session and run key
    (see SharedRuns), its folder ``.out`` read-only."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):  # one folder for all the session's workers
        base = base.parent
    runs = SharedRuns(base / "shared_runs")
    yield runs
    changed = runs.changed()
    assert not changed, f"a test wrote into the shared runs {changed}: they are read-only"
