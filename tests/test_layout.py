"""The code's house rules, checked: no dead code (vulture over the sources and the tests that
use them, with tests/vulture_whitelist.py naming what only a C caller, a notebook or a library
reads)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def test_no_dead_code():
    """vulture at 60 % confidence, over models, orchestrator, analysis and tests: every name it
    finds unused is used by nothing (once: UnitSpec.info_rows, EKFSLAM._camera_model,
    master.run_plan, sweep.TOP_SETTABLE among them)."""
    pytest.importorskip("vulture")
    proc = subprocess.run(
        [sys.executable, "-m", "vulture", "models", "orchestrator", "analysis", "tests",
         "tests/vulture_whitelist.py", "--min-confidence", "60"],
        capture_output=True, text=True, cwd=REPO, timeout=300)
    found = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    assert proc.returncode in (0, 3) and not found, "\n".join(found) + proc.stderr
