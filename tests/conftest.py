"""Shared fixtures: built FMUs (cached by source hash), the C test FMU, file writers."""
from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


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
