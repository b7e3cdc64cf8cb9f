"""The valve turn seen in its signals: the handle's true angle beside the wrist's turn, the
jaws' contact force and torque beside the controller's safety limits, the task's states, and
the vehicle's roll (the reaction about the stem rolls it). ``python -m analysis.valve FOLDER
[--out PNG]`` draws one results folder of ``valve_turn`` or ``valve_turn_pushed`` (default
``FOLDER/valve_turn.png``)."""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

import numpy as np

from models.controller import UNIT as CONTROLLER
from models.valve import UNIT as VALVE
from orchestrator.errors import overwrite_problem
from orchestrator.results_reader import load_trace

from .plotting import pyplot

STATES = ("approach", "closing", "holding", "failed", "turning", "releasing", "backing off",
          "viewing", "complete", "aborting", "settling")
NEEDED = ("valve.handle_angle", "valve.contact_force", "valve.contact_torque",
          "controller.grasp_state", "controller.turn_progress", "vehicle.eta[4]")


def _limits(folder: Path) -> tuple[float, float, float]:
    """The controller's force and torque limits and the valve's breakaway torque as the run
    resolved them (the units' defaults, then the system's parameters, then the scenario's
    [set])."""
    c, v = CONTROLLER.defaults("parameter"), VALVE.defaults("parameter")
    for name, values in (("controller", c), ("valve", v)):
        sysdoc = tomllib.loads((folder / "system.toml").read_text()) \
            if (folder / "system.toml").is_file() else {}
        values.update(sysdoc.get("units", {}).get(name, {}).get("parameters", {}))
        scen = tomllib.loads((folder / "scenario.toml").read_text()) \
            if (folder / "scenario.toml").is_file() else {}
        values.update({k.split(".", 1)[1]: x for k, x in scen.get("set", {}).items()
                       if k.startswith(name + ".")})
    return float(c["force_limit"]), float(c["torque_limit"]), float(v["breakaway_torque"])


def plot_turn(folder, title: str | None = None):
    """The figure of one run (a results folder recording NEEDED)."""
    folder = Path(folder)
    tr = load_trace(folder)
    missing = [s for s in NEEDED if s not in tr]
    if missing:
        raise ValueError(f"{folder}: the trace lacks {', '.join(missing)}; allowed: a run of "
                         "valve_turn or valve_turn_pushed (their [record] keeps them)")
    f_lim, t_lim, breakaway = _limits(folder)
    plt = pyplot()
    t = tr["time"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    ax[0].plot(t, np.degrees(tr["valve.handle_angle"]), label="handle angle (truth)")
    ax[0].plot(t, np.degrees(tr["controller.turn_progress"]), "--",
               label="the wrist's turn in this grasp")
    ax[0].set_ylabel("deg")
    ax[0].legend(loc="upper left")
    ax[1].plot(t, tr["valve.contact_force"], label="contact force (the larger jaw's)")
    ax[1].axhline(f_lim, color="r", ls=":", label=f"safety limit {f_lim:g} N")
    ax[1].set_ylabel("N")
    ax[1].legend(loc="upper left")
    ax[2].plot(t, tr["valve.contact_torque"], label="the jaws' torque on the handle")
    ax[2].axhline(t_lim, color="r", ls=":", label=f"safety limit {t_lim:g} N m")
    ax[2].axhline(breakaway, color="g", ls=":", label=f"breakaway {breakaway:g} N m")
    ax[2].set_ylabel("N m")
    ax[2].legend(loc="upper left")
    state = tr["controller.grasp_state"]
    ax[3].step(t, state, where="post", color="k")
    shown = sorted({int(s) for s in state})
    ax[3].set_yticks(shown)
    ax[3].set_yticklabels([STATES[s] for s in shown])
    roll = ax[3].twinx()
    roll.plot(t, np.degrees(tr["vehicle.eta[4]"]), color="tab:orange", alpha=0.8)
    roll.set_ylabel("vehicle roll [deg]", color="tab:orange")
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title or f"{folder.name}: the valve turn")
    fig.tight_layout()
    return fig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.valve",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("folder", help="a results folder of valve_turn or valve_turn_pushed")
    ap.add_argument("--out", help="the PNG (default FOLDER/valve_turn.png)")
    ap.add_argument("--title", help="the figure's title (default: the folder's name)")
    ap.add_argument("--force", action="store_true", help="replace a figure that exists")
    a = ap.parse_args(argv)
    folder = Path(a.folder)
    out = Path(a.out) if a.out else folder / "valve_turn.png"
    if overwrite_problem(out, a.force):
        print(f"analysis.valve: {overwrite_problem(out, a.force)}", file=sys.stderr)
        return 2
    try:
        fig = plot_turn(folder, a.title)
    except (ValueError, OSError) as e:
        print(f"analysis.valve: {e}", file=sys.stderr)
        return 2
    fig.savefig(out, dpi=110)
    print(f"figure: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
