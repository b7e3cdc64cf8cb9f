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
