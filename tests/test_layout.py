"""The code's house rules, checked: no dead code (vulture over the sources and the tests that
use them, with tests/vulture_whitelist.py naming what only a C caller, a notebook or a library
reads); the layers (import-linter's contracts in pyproject.toml); imports inside functions only
for heavy third-party modules."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("models", "orchestrator", "analysis", "valvetask", "benchmarks")
# third-party modules that cost a tenth of a second or more to import (python-control 1.5 s,
# matplotlib 0.25 s, CasADi, OpenCV and SciPy about 0.15 s each on the AMD EPYC of these
# sessions; `python -X importtime`), or that are optional (Dask, papermill, libcosimpy,
# movement_primitives, pythonfmu3; the Rerun SDK, 0.4 s, and Playwright, of the replay
# extra): imported where they are needed, so that `valvesim list` or a unit's FMU does not
# pay for them
HEAVY = {"matplotlib", "casadi", "control", "dask", "distributed", "papermill", "cv2", "scipy",
         "pymunk", "libcosimpy", "movement_primitives", "pythonfmu3", "rerun", "playwright",
         "pyarrow"}


def test_no_dead_code():
    """vulture at 60 % confidence, over models, orchestrator, analysis and tests: every name it
    finds unused is used by nothing (once: UnitSpec.info_rows, EKFSLAM._camera_model,
    master.run_plan, sweep.TOP_SETTABLE among them)."""
    pytest.importorskip("vulture")
    proc = subprocess.run(
        [sys.executable, "-m", "vulture", *PACKAGES, "tests",
         "tests/vulture_whitelist.py", "--min-confidence", "60"],
        capture_output=True, text=True, cwd=REPO, timeout=300)
    found = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    assert proc.returncode in (0, 3) and not found, "\n".join(found) + proc.stderr


def imports_inside_functions(source: str) -> list[tuple[int, str]]:
    """(line, statement) of each import inside a function of ``source`` that is not of a
    heavy third-party module (:data:`HEAVY`)."""
    out = []
    for fn in ast.walk(ast.parse(source)):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, ast.Import):
                    roots = [a.name.split(".")[0] for a in node.names]
                elif isinstance(node, ast.ImportFrom):
                    roots = ["." if node.level else node.module.split(".")[0]]
                else:
                    continue
                if not all(r in HEAVY for r in roots):
                    out.append((node.lineno, ast.unparse(node)))
    return sorted(set(out))


def test_the_check_of_imports_inside_functions_finds_them():
    source = ("import os\n\ndef f():\n    import json\n    from .plan import Plan\n"
              "    import matplotlib.pyplot as plt\n    return plt\n")
    assert imports_inside_functions(source) == [(4, "import json"),
                                                 (5, "from .plan import Plan")]


def test_imports_inside_functions_only_for_heavy_third_party_modules():
    """Every module's imports at its top (a cycle is a layering to fix, not to hide), but for
    the heavy third-party modules of HEAVY."""
    found = [f"{p.relative_to(REPO)}:{line}: {stmt}" for pkg in PACKAGES
             for p in sorted((REPO / pkg).rglob("*.py"))
             for line, stmt in imports_inside_functions(p.read_text())]
    assert not found, "\n".join(found)


def test_the_layers_hold():
    """import-linter's contracts ([tool.importlinter] in pyproject.toml): the valve task and
    the benchmarks on analysis, on the orchestrator, on the models; the units on models.lib on
    models.framework, no unit importing another; the orchestrator knowing no unit; the
    orchestrator's and the plan's own modules in layers (no import circle)."""
    pytest.importorskip("importlinter")
    proc = subprocess.run([sys.executable, "-c", "from importlinter.cli import lint_imports_command;"
                           " lint_imports_command()", "--no-cache"],
                          capture_output=True, text=True, cwd=REPO, timeout=300)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "0 broken" in proc.stdout, proc.stdout[-2000:]
