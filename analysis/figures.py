"""``valvesim figures OUT [--quick]``: run what the figures need and write every figure as PNG.

1. the foundation's figures (analysis.responses: surge_step, station_keeping, reach_beyond,
   grasp_oracle, grasp_oracle_pushed);
2. the paper's two experiments, ``valve_grasp`` and ``valve_grasp_perturbed`` (images in
   the loop, the second with its frames), into ``OUT/runs/``;
3. the sweeps: ``valve_grasp_monte_carlo`` (200 runs, images), ``valve_grasp_push_magnitude``
   (11 magnitudes x 50 runs, geometric vision), ``valve_grasp_ablations`` (200 runs, images),
   ``valve_grasp_oracle_monte_carlo`` (50 runs), ``valve_grasp_phase_stop`` (300 runs,
   geometric), into ``OUT/sweeps/NAME`` (resumed when run again: only the missing runs run);
4. the notebooks in ``analysis/notebooks/`` executed by papermill with those folders as
   parameters, each executed copy in ``OUT/notebooks/``, their PNGs in ``OUT``;
5. the valve turn: ``valve_turn`` and ``valve_turn_pushed`` into ``OUT/runs/``, each drawn by
   analysis.valve (``OUT/valve_turn.png``, ``OUT/valve_turn_pushed.png``);
6. each of these four runs as a Rerun recording, ``OUT/runs/NAME/replay.rrd`` (analysis.replay:
   ``valvesim replay OUT/runs/NAME`` opens it).

A run already in ``OUT/runs/NAME`` that finished with the same run key (the same resolved
scenario, FMUs, files and master: ``orchestrator.results.run_key``) is reused, not made again;
the sweeps resume, so running the command again only executes the notebooks and draws.

``--quick`` skips step 1 and runs every sweep with one draw, each axis of its grid cut to its
first and last values (the ablations' presets to clean and severe): the same figures from 16
runs (12 in the sweeps), in a minute or so (the tests use it).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from orchestrator.api import run_or_reuse
from orchestrator.errors import ConfigError
from orchestrator.results import finished
from orchestrator.sweep import load_sweep, run_sweep

from .replay import describe, record
from .response_figures import make_response_figures
from .valve import plot_turn

NOTEBOOKS = Path(__file__).resolve().parent / "notebooks"
SWEEPS = ("valve_grasp_monte_carlo", "valve_grasp_push_magnitude", "valve_grasp_ablations",
          "valve_grasp_oracle_monte_carlo", "valve_grasp_phase_stop")


def _sweep(name: str, out: Path, quick: bool, workers, say) -> Path:
    sw = load_sweep(name)
    if quick:
        sw.draws = 1
        for k, v in sw.grid.items():
            if len(v) > 2:
                sw.grid[k] = [v[0], v[-1]]
    folder = out / "sweeps" / name
    c = run_sweep(sw, folder, workers=workers, progress=not quick)
    say(f"{folder}: {c['runs']} runs ({c['skipped']} done before), {c['failed']} failed")
    return folder


# the paper's experiments and the valve turn, each replayed (OUT/runs/NAME/replay.rrd)
EXPERIMENTS = ("valve_grasp", "valve_grasp_perturbed", "valve_turn", "valve_turn_pushed")

def _run(name: str, folder: Path, say) -> Path:
    """The run of ``name`` in ``folder``: the one there if it finished with the same run key
    (the same resolved scenario, FMUs, files and master), else made again."""
    r, again = run_or_reuse(name, folder)
    if not finished(r.status):
        raise RuntimeError(f"{name}: {r.status} (results in {folder})")
    m = r.metrics
    done = f"success {m.get('success')}" if "success" in m else \
        f"turned {m.get('turned')}, complete {m.get('complete')}"
    say(f"{folder}: {name} {r.status}, {done}" + (" (done before, reused)" if again else ""))
    return folder


def notebook_parameters(out: Path, runs: dict, sweeps: dict) -> dict:
    """Each notebook's papermill parameters."""
    o = str(out)
    return {
        "fig3_4_dmp_2d.ipynb": {"out_dir": o},
        "fig9_12_valve_grasp.ipynb": {"run_dir": str(runs["valve_grasp"]), "out_dir": o},
        "fig13_14_valve_grasp_perturbed.ipynb": {"run_dir": str(runs["valve_grasp_perturbed"]),
                                                 "out_dir": o},
        "sweeps.ipynb": {"monte_carlo_dir": str(sweeps["valve_grasp_monte_carlo"]),
                         "magnitude_dir": str(sweeps["valve_grasp_push_magnitude"]),
                         "ablation_dir": str(sweeps["valve_grasp_ablations"]),
                         "oracle_dir": str(sweeps["valve_grasp_oracle_monte_carlo"]),
                         "phase_stop_dir": str(sweeps["valve_grasp_phase_stop"]),
                         "out_dir": o},
    }


def execute_notebooks(params: dict, out: Path, say=print) -> list:
    """Run each notebook with its parameters (papermill); the executed copies in
    OUT/notebooks. Returns the executed copies' paths."""
    import papermill as pm
    done = []
    (out / "notebooks").mkdir(parents=True, exist_ok=True)
    for name, p in params.items():
        dest = out / "notebooks" / name
        pm.execute_notebook(str(NOTEBOOKS / name), str(dest), parameters=p,
                            kernel_name="python3", cwd=str(Path.cwd()), progress_bar=False)
        say(f"{dest}: executed")
        done.append(dest)
    return done


def make(out: Path, quick: bool = False, workers=None, say=print) -> list:
    """Everything above into ``out``; returns the PNGs written."""
    out.mkdir(parents=True, exist_ok=True)
    if not quick:
        make_response_figures(out)
    runs = {n: _run(n, out / "runs" / n, say) for n in ("valve_grasp", "valve_grasp_perturbed")}
    sweeps = {n: _sweep(n, out, quick, workers, say) for n in SWEEPS}
    execute_notebooks(notebook_parameters(out, runs, sweeps), out, say)
    for name in ("valve_turn", "valve_turn_pushed"):
        fig = plot_turn(_run(name, out / "runs" / name, say), title=f"{name}: the valve turn")
        fig.savefig(out / f"{name}.png", dpi=110)
    for name in EXPERIMENTS:  # each experiment's run as a Rerun recording (valvesim replay)
        say("replay: " + describe(record(out / "runs" / name)))
    pngs = sorted(out.glob("*.png"))
    for p in pngs:
        say(f"figure: {p}")
    return pngs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="valvesim figures", description=__doc__.splitlines()[0])
    ap.add_argument("out", help="the folder for the figures, runs and sweeps")
    ap.add_argument("--quick", action="store_true", help="a few runs per sweep")
    ap.add_argument("--workers", type=int, help="sweep workers (default: one per core)")
    a = ap.parse_args(argv)
    if a.workers is not None and a.workers < 1:  # before any work (0 once meant the default)
        print(f"valvesim figures: --workers {a.workers}: allowed: an integer >= 1 (or none: "
              "one per core)", file=sys.stderr)
        return 2
    try:
        make(Path(a.out), a.quick, a.workers)
    except ConfigError as e:
        print(f"valvesim figures: {e}", file=sys.stderr)
        return 2
    except ImportError as e:
        print(f"valvesim figures: {e.name or e}: not installed; allowed: pip install -e "
              "'.[test]' (papermill and ipykernel run the notebooks)", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
