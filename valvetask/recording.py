"""Recording demonstrations: the `demonstrate` scenario run once per demonstration, each with
its own pilot seed and start pose (models.lib.valve_task.StartRegion), written as demonstration CSVs
(models.lib.demos) of the grasp frame in the valve frame at the trace's rate."""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from models.lib import demos, valve_task
from models.lib.arm5e import pose_matrix
from models.panel import UNIT
from orchestrator.api import run
from orchestrator.config import parse_set_option
from orchestrator.errors import Problems
from orchestrator.results_reader import load_trace

SCENARIO = "demonstrate"
COLUMNS = [f"controller.measured[{i}]" for i in range(1, 7)]
RATE = 0.1  # s: the demonstrations' sampling (the scenario records at it)


class RecordError(RuntimeError):
    """A demonstration run that did not end on the handle; ``str()`` says which and why."""


def valve_transform(sets) -> np.ndarray:
    """T_WV of the valve the pilot grasps, from the panel's defaults and any ``panel.*`` and
    ``controller.valve`` values in ``sets`` ("unit.variable=value" strings, as ``--set``)."""
    sets = [kv for kv in (parse_set_option(t, Problems()) for t in sets) if kv is not None]
    params = {k.split(".", 1)[1]: np.asarray(v) for k, v in sets if k.startswith("panel.")}
    valve = int(dict(sets).get("controller.valve", 2))
    _, out = UNIT.make_core(params)
    return pose_matrix(np.asarray(out["valve_pose"])[6 * (valve - 1):][:6])


def demo_seed(seed: int, i: int) -> int:
    """The pilot's seed, and the start pose's, of demonstration i (0-based) of a batch."""
    return int(seed) * 1000 + i


def record(count: int, seed: int, out: Path, sets=(), progress=None,
           keep_failed: Path | None = None) -> list[Path]:
    """Run ``count`` demonstrations into ``out`` (demo_01.csv, ...); returns the files.
    ``progress(i, count, metrics)`` is called after each. Raises RecordError when a pilot did
    not end holding the handle (the files written before it stay; the failed run's results
    folder is kept in ``keep_failed``, default ``out``, as failed_run_NN)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    T_WV = valve_transform(sets)
    files = []
    with tempfile.TemporaryDirectory(prefix="valvesim_demos_") as tmp:
        for i in range(count):
            s = demo_seed(seed, i)
            eta = valve_task.start_pose(s, T_WV)
            run_sets = [f"pilot.seed={s}",
                        "vehicle.eta=[" + ", ".join(repr(float(v)) for v in eta) + "]", *sets]
            folder = Path(tmp) / f"run_{i + 1:02d}"
            result = run(SCENARIO, folder, sets=run_sets)
            m = result.metrics
            if result.status != "stopped" or not m.get("success"):
                keep = Path(keep_failed or out) / f"failed_run_{i + 1:02d}"
                shutil.rmtree(keep, ignore_errors=True)
                shutil.copytree(folder, keep)
                if result.status == "stopped":
                    why = ("the pilot closed the jaws, but not on the task valve's bar "
                           f"({1000 * m.get('final_position_error_m', 0):.1f} mm from the "
                           "nearest handle's centre)")
                elif result.status == "completed":
                    why = (f"the pilot was not done after {m.get('sim_time_s', 0):.1f} s (the "
                           "scenario's duration)")
                else:
                    why = f"the run ended {result.status}"
                raise RecordError(f"demonstration {i + 1} (pilot seed {s}): {why}; its "
                                  f"results are kept in {keep}")
            tr = load_trace(folder)
            t = tr["time"]
            keep = np.abs(t - np.round(t / RATE) * RATE) < 1e-9  # the 10 Hz samples only (the
            pose = np.column_stack([tr[c][keep] for c in COLUMNS])  # run's last row is extra)
            f = out / f"demo_{i + 1:02d}.csv"
            start = ", ".join(f"{v:.4f}" for v in eta)
            demos.write_demo(f, t[keep], pose,
                             comment=f"pilot seed {s}, vehicle start eta = ({start})")
            files.append(f)
            if progress is not None:
                progress(i, count, m)
    return files
