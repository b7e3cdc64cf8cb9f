"""Shared fixtures: built FMUs (cached by source hash), the C test FMU, file writers, and the
shared runs (each made once per run key and environment, read by every test that needs it)."""
from __future__ import annotations

import contextlib
import copy
import fcntl
import hashlib
import json
import os
import shutil
import sys
import textwrap
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# Python's bytecode cache for the suite's processes: these machines set PYTHONDONTWRITEBYTECODE,
# and the suite starts some 200 Python processes (sweep workers, the CLI, teardown scripts,
# Dask workers, notebook kernels), each of which then compiled the project's sources again
# (0.2 CPU-s a process, measured on the teardown test's 50)
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config):
    """The defaults of pyproject.toml (`-m 'not slow'`: the fast tier; `-n auto`: a worker
    process per core) choose among whole files and folders. Tests named by node id
    (tests/test_x.py::test_y) run whatever their tier, unless -m is given on the command line;
    those, and a run with -s (to see what tests print, which xdist's workers would keep), run
    in this process, unless -n is given on the command line."""
    typed = [str(a) for a in config.invocation_params.args]
    named = any("::" in a for a in config.args)
    if named and config.option.markexpr == "not slow" and \
            not any(a.startswith("-m") for a in typed):
        config.option.markexpr = ""  # (in xdist's workers too: they choose again)
    if hasattr(config, "workerinput"):
        return
    if (named or config.option.capture == "no") and \
            getattr(config.option, "numprocesses", None) and \
            not any(a.startswith(("-n", "--numprocesses")) for a in typed):
        config.option.numprocesses, config.option.dist, config.option.tx = 0, "no", []


@pytest.fixture(scope="session")
def c_fmu(tmp_path_factory) -> Path:
    """The C test FMU (fmus/c/mass.c), compiled with gcc for this session."""
    from orchestrator.cfmu import build_c_fmu
    return build_c_fmu("mass", tmp_path_factory.mktemp("cfmu"))


@pytest.fixture(scope="session")
def ball_fmu(tmp_path_factory) -> Path:
    """The C test FMU of FMI 2.0's other parts (fmus/c/ball.c: Enumerations, Strings, a step
    that ends the simulation), compiled with gcc for this session."""
    from orchestrator.cfmu import build_c_fmu
    return build_c_fmu("ball", tmp_path_factory.mktemp("cball"))


@pytest.fixture(scope="session")
def ball3_fmu(tmp_path_factory) -> Path:
    """The same ball as an FMI 3.0 co-simulation FMU (fmus/c/ball3.c: arrays, Enumerations,
    Strings, termination, early return), compiled with gcc for this session."""
    from orchestrator.cfmu import build_c_fmu
    return build_c_fmu("ball3", tmp_path_factory.mktemp("cball3"))


@pytest.fixture(scope="session")
def tank3_fmu(tmp_path_factory) -> Path:
    """An FMI 3.0 FMU written in Python (fmus/python3/tank.py), built with pythonfmu3."""
    pytest.importorskip("pythonfmu3")
    from pythonfmu3.builder import FmuBuilder
    return FmuBuilder.build_FMU(REPO / "fmus" / "python3" / "tank.py",
                                dest=tmp_path_factory.mktemp("tank3"))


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
    from orchestrator.results_reader import load_trace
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
    from orchestrator.ssp_export import export_ssp, libcosim_run, write_cosim_scenario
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
    """Runs that several tests read, each made once per run key (the resolved scenario, FMUs,
    files and master: orchestrator.results.run_key) and environment (see environment(): the
    interpreter, the numerical packages, the CPU) into one folder, by the first test (or
    pytest-xdist worker) to ask: a lock file per key. The folder is pytest's cache (kept
    between sessions, so the slow tier reads what the fast tier made, and a session after a
    change to a test makes nothing again), else the session's temporary folder. Read-only: a
    test that writes makes its own run. Each run's files are recorded when it is made; a
    run whose files changed is made again, and a session whose tests changed one fails."""

    DIGEST = ".shared-run-digest.json"
    KEEP_DAYS = 7  # a run no session has used for this long is removed

    def __init__(self, root: Path):
        self.root = root
        self.root.mkdir(parents=True, exist_ok=True)
        self.seen: dict[str, tuple] = {}  # key -> (RunResult, {file: sha256})
        self.environment = hashlib.sha256(environment().encode()).hexdigest()

    def __call__(self, scenario, sets=()):
        from orchestrator.api import finished_run, load, run
        from orchestrator.results import run_key
        plan = load(scenario, list(sets))
        key = hashlib.sha256(f"{run_key(plan)} {self.environment}".encode()).hexdigest()[:16]
        if key not in self.seen:
            out = self.root / f"{plan.scenario.path.stem}-{key}"
            with self._locked(key):  # another worker may be making it
                r = finished_run(plan, out)
                if r is not None and _read_digest(out / self.DIGEST) != _files_digest(out):
                    r = None  # its files changed after it was made: made again
                if r is None:
                    shutil.rmtree(out, ignore_errors=True)
                    r = run(plan, out)
                    assert r.status in ("completed", "stopped"), (scenario, sets, r.status)
                    (out / self.DIGEST).write_text(json.dumps(_files_digest(out)))
                os.utime(out)  # used: kept another KEEP_DAYS
            self.seen[key] = (r, _files_digest(out))
        r, _ = self.seen[key]
        return type(r)(r.status, copy.deepcopy(r.metrics), r.out, r.exit_code)

    @contextlib.contextmanager
    def _locked(self, key: str):
        with open(self.root / f".{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            yield

    def changed(self) -> list[str]:
        return [str(r.out) for r, digest in self.seen.values() if _files_digest(r.out) != digest]

    def prune(self) -> None:
        """Remove the runs no session has used for KEEP_DAYS."""
        old = time.time() - self.KEEP_DAYS * 86400
        for d in self.root.iterdir():
            if d.is_dir() and d.stat().st_mtime < old:
                with self._locked(d.name.rsplit("-", 1)[-1]):
                    if d.stat().st_mtime < old:
                        shutil.rmtree(d, ignore_errors=True)


def environment() -> str:
    """What a run's numbers depend on besides its run key: the interpreter, the packages
    that compute (their versions) and the CPU (floating-point order differs between kinds)."""
    import platform
    from importlib.metadata import PackageNotFoundError, version
    parts = [sys.version, platform.machine()]
    for d in ("numpy", "scipy", "opencv-python-headless", "pymunk", "casadi", "fmpy",
              "pythonfmu", "control"):
        try:
            parts.append(f"{d} {version(d)}")
        except PackageNotFoundError:
            parts.append(f"{d} -")
    try:
        cpu = [ln for ln in Path("/proc/cpuinfo").read_text().splitlines()
               if ln.startswith(("model name", "flags"))][:2]
    except OSError:
        cpu = [platform.processor()]
    return "\n".join(parts + cpu)


def _files_digest(folder: Path) -> dict:
    return {str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(folder.rglob("*"))
            if f.is_file() and f.name != SharedRuns.DIGEST} if folder.is_dir() else {}


def _read_digest(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


@pytest.fixture(scope="session")
def shared_run(request, tmp_path_factory):
    """shared_run(scenario, sets=()) -> RunResult: a run made once per run key and
    environment (see SharedRuns), its folder ``.out`` read-only."""
    cache = getattr(request.config, "cache", None)
    if cache is not None:
        root = cache.mkdir("valvesim-shared-runs")
    else:  # -p no:cacheprovider: the session's own folder (one for all its xdist workers)
        root = tmp_path_factory.getbasetemp()
        root = (root.parent if os.environ.get("PYTEST_XDIST_WORKER") else root) / "shared_runs"
    runs = SharedRuns(root)
    if os.environ.get("PYTEST_XDIST_WORKER", "gw0") == "gw0":
        runs.prune()
    yield runs
    changed = runs.changed()
    assert not changed, f"a test wrote into the shared runs {changed}: they are read-only"
