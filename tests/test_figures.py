"""The notebooks and `valvesim figures` (issue 15): the notebooks are committed without outputs
and parameterised; run on short runs (--quick) every one executes and every figure file is
made; the 2-D example of Fig. 3 and 4 does what the paper says of it."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from analysis import dmp2d
from analysis.figures import NOTEBOOKS, make

REPO = Path(__file__).resolve().parent.parent
FIGURES = ("fig3_dmp_2d.png", "fig4_dmp_weights.png", "fig9_12_valve_grasp.png",
           "fig13_valve_grasp_perturbed_outside.png", "fig14_valve_grasp_perturbed.png",
           "monte_carlo.png", "success_vs_push.png", "ablations.png", "phase_stop_at_break.png",
           "valve_turn.png", "valve_turn_pushed.png")


def test_the_notebooks_are_committed_without_outputs_and_take_parameters():
    books = sorted(NOTEBOOKS.glob("*.ipynb"))
    assert len(books) == 4
    for b in books:
        nb = json.loads(b.read_text())
        code = [c for c in nb["cells"] if c["cell_type"] == "code"]
        assert all(not c.get("outputs") and c.get("execution_count") is None for c in code), b
        assert sum("parameters" in c.get("metadata", {}).get("tags", []) for c in code) == 1, b
        assert "out_dir" in "".join(code[0]["source"])


@pytest.mark.slow
def test_valvesim_figures_quick_executes_every_notebook_and_makes_every_figure(tmp_path,
                                                                               shared_run):
    """--quick into a folder that holds the session's finished runs of its four scenarios
    (as a second `valvesim figures` into the same OUT does): each is reused, not made again;
    every notebook executes and every figure is made; run again, the sweeps resume."""
    import shutil
    pytest.importorskip("papermill")
    for name in ("valve_grasp", "valve_grasp_perturbed", "valve_turn", "valve_turn_pushed"):
        shutil.copytree(shared_run(name).out, tmp_path / "runs" / name,
                        ignore=shutil.ignore_patterns(".shared-run-*"))
    said = []
    pngs = make(tmp_path, quick=True, workers=2, say=said.append)
    assert sum("(done before, reused)" in s for s in said) == 4, said
    names = {p.name for p in pngs}
    for f in FIGURES:
        assert f in names, (f, sorted(names))
        assert (tmp_path / f).stat().st_size > 10_000
    executed = sorted((tmp_path / "notebooks").glob("*.ipynb"))
    assert [p.name for p in executed] == sorted(p.name for p in NOTEBOOKS.glob("*.ipynb"))
    for p in executed:  # papermill ran every cell
        nb = json.loads(p.read_text())
        assert all(c.get("execution_count") for c in nb["cells"] if c["cell_type"] == "code")
    assert (tmp_path / "runs" / "valve_grasp_perturbed" / "frames").is_dir()
    for name in ("valve_grasp", "valve_grasp_perturbed", "valve_turn", "valve_turn_pushed"):
        assert (tmp_path / "runs" / name / "replay.rrd").stat().st_size > 100_000, name
    # the documentation rendered from these executed copies shows their figures
    site = tmp_path / "site"
    env = dict(os.environ, VALVESIM_DOCS_NOTEBOOKS=str(tmp_path / "notebooks"),
               NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f",
                           str(REPO / "mkdocs.yml"), "-d", str(site)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for p in executed:
        page = (site / "notebooks" / p.stem / "index.html").read_text(encoding="utf-8")
        assert "data:image/png;base64" in page, p.name
    # run again: the sweeps resume (nothing runs) and the figures are made again
    again = make(tmp_path, quick=True, workers=2, say=said.append)
    assert {p.name for p in again} == names
    assert any("(4 done before)" in s or "done before" in s for s in said)


def test_the_2d_example_passes_between_the_obstacles_with_four_gaussians():
    """Fig. 3 and 4: five seeded demonstrations through the gap; the DMP of 4 Gaussians (K =
    4 attractors, weights that sum to one and peak in turn) reproduces through the gap from
    every demonstration's start and from new starts, to the goal within 1 cm."""
    demos = dmp2d.demonstrations(5, seed=0)
    assert all(dmp2d.through_gap(x) for _, x in demos)
    dmp = dmp2d.fit(demos, n_states=4)
    assert dmp.mu_x_.shape == (2, 4)
    t = np.linspace(0.0, dmp.duration_, 200)
    H = dmp.activations(t)
    np.testing.assert_allclose(H.sum(axis=1), 1.0, atol=1e-12)
    assert list(np.argmax(H, axis=1)[[0, 66, 133, 199]]) == [0, 1, 2, 3]
    for x0 in [x[0] for _, x in demos] + [np.array([0.0, 0.3]), np.array([0.0, -0.3])]:
        _, x = dmp.rollout(x0, dt=0.05, duration=dmp.duration_ + 5.0)
        assert dmp2d.through_gap(x), x0
        assert np.linalg.norm(x[-1] - dmp2d.GOAL) < 0.01
    # what the encoding learned: a straight line from a new start would hit an obstacle
    line = np.linspace([0.0, 0.3], dmp2d.GOAL, 50)
    assert not dmp2d.through_gap(line)
