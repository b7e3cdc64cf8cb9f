"""``valvesim bench replay``: the replay of a large run. A run of ``valve_turn_pushed`` with
its frames (``valve_grasp_perturbed`` with --quick) is written as a Rerun recording; its
figures beside their baselines:

1. writing the recording, against the run's own loop time (no budget: for people);
2. the recording's size, against the trace's;
3. the web viewer's time from page load to the scene drawn, in a headless Chromium (software
   rasteriser), against the same for a small recording (2 s of ``station_keeping``); budget:
   at most 5 s (issue 28: "loads in the viewer in a few seconds").
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

from analysis.replay import record, time_to_scene
from models.framework.timing import Report
from orchestrator.api import run

LOAD_BUDGET_S = 5.0


def run_replay_bench(quick: bool = False, out=None) -> dict:
    scenario = "valve_grasp_perturbed" if quick else "valve_turn_pushed"
    with tempfile.TemporaryDirectory(prefix="valvesim_bench_replay_") as d:
        folder = Path(d) / scenario
        r = run(scenario, folder, sets=["record.frames=true"])
        t0 = time.perf_counter()
        replay = record(folder, Path(d) / "replay.rrd")
        write_s = time.perf_counter() - t0
        size, trace = replay.path.stat().st_size, (folder / "trace.csv").stat().st_size
        load_s = time_to_scene(replay.path)
        small = Path(d) / "small"
        run("station_keeping", small, sets=["duration=2.0"])
        small_s = time_to_scene(record(small, Path(d) / "small.rrd").path)
    ok = load_s <= LOAD_BUDGET_S
    rep = Report(f"valvesim bench replay  ({scenario} with its {replay.frames_shown} frames)",
                 out)
    rep.row("writing the recording [s]", write_s, r.metrics["loop_wall_time_s"], digits=3)
    rep.note("(baseline: the run's own loop)")
    rep.row("the recording's size [MB]", size / 1e6, trace / 1e6, digits=3)
    rep.note("(baseline: the run's trace.csv)")
    rep.row("web viewer: page load to the scene drawn [s]", load_s, small_s,
            f"<= {LOAD_BUDGET_S:g} s", ok, digits=3)
    rep.note("(baseline: 2 s of station_keeping; headless Chromium, software rasteriser, "
             "screenshots every 0.25 s until the hull is drawn)")
    return {"write_s": write_s, "size_mb": size / 1e6, "trace_mb": trace / 1e6,
            "load_s": load_s, "small_load_s": small_s, "within_budget": ok}
