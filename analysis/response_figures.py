"""The step and perturbation responses' figures, made from runs.

``python -m analysis.response_figures OUT`` runs the built-in ``surge_step``, ``station_keeping``
(also in still water), ``reach_beyond``, ``grasp_oracle`` and ``grasp_oracle_pushed`` scenarios
into ``OUT/runs`` (a finished run there with the same run key is reused) and draws their
figures (:mod:`analysis.responses`, :mod:`analysis.grasp`) into ``OUT``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from orchestrator.api import run_or_reuse
from orchestrator.errors import ConfigError
from orchestrator.results_reader import load_trace

from .grasp import default_demonstrations, plot_reproduction
from .responses import plot_reach, plot_station_keeping, plot_surge_step


def main(argv=None) -> int:
    """Regenerate the figures into OUT; their runs go to OUT/runs (this command's own results
    folders): a run there that finished with the same run key is reused, any other replaced."""
    ap = argparse.ArgumentParser(prog="python -m analysis.response_figures",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("out", help="the folder for the figures (their runs in OUT/runs)")
    out = Path(ap.parse_args(argv).out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        make_response_figures(out)
    except ConfigError as e:
        print(f"analysis.response_figures: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"analysis.response_figures: OUT {out}: {e.strerror or e}"
              + (f": {e.filename}" if e.filename else ""), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("analysis.response_figures: interrupted", file=sys.stderr)
        return 130
    return 0


def make_response_figures(out: Path):
    runs = out / "runs"

    def run_into(name, folder, sets=(), stopped=False):  # a finished run there is reused
        r, _ = run_or_reuse(name, folder, sets)
        if r.status != ("stopped" if stopped else "completed"):
            raise RuntimeError(f"{name} did not complete: {r.status}")
        return load_trace(folder)

    fig, f = plot_surge_step(run_into("surge_step", runs / "surge_step"))
    fig.savefig(out / "surge_step.png", dpi=90)
    print(f"{out / 'surge_step.png'}: overshoot {100 * f.overshoot:.2f} %, settling "
          f"{f.settling_time:.2f} s")
    sk = {}
    for label, sets in (("current 0.2 m/s", []), ("still water", ["vehicle.current_on=false"])):
        sk[label] = run_into("station_keeping", runs / ("station_keeping_" + label.split()[0]),
                             sets)
    plot_station_keeping(sk).savefig(out / "station_keeping.png", dpi=90)
    print(out / "station_keeping.png")
    plot_reach(run_into("reach_beyond", runs / "reach_beyond")).savefig(
        out / "reach_beyond.png", dpi=90)
    print(out / "reach_beyond.png")
    shown = default_demonstrations()
    for name, push in (("grasp_oracle", None), ("grasp_oracle_pushed", (20.0, 21.0))):
        tr = run_into(name, runs / name, stopped=True)
        e = 1000 * float(np.linalg.norm([tr[f"controller.measured[{i}]"][-1]
                                         for i in (1, 2, 3)]))
        title = (f"{name}: default skill, a start no demonstration used"
                 + (", pushed 250 N for 1 s at 20 s" if push else "")
                 + f"; ends {e:.1f} mm from the handle (oracle)")
        plot_reproduction(shown, tr, title, push).savefig(out / f"{name}.png", dpi=80)
        print(out / f"{name}.png")


if __name__ == "__main__":
    sys.exit(main())
