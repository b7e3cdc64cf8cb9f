"""The paper's experiments (issue 15): valve_grasp and valve_grasp_perturbed with the full
perception chain and images in the loop, their metrics, the pushes' size, the controller's
search for a panel too far to detect, the Monte Carlo sweep's start region, and the failure
classes analysis.experiments gives real failed runs."""
from __future__ import annotations

import numpy as np
import pytest

from analysis.experiments import CLASSES, classify, monte_carlo, report
from orchestrator.results_reader import load_trace
from models.lib import valve_task
from orchestrator.api import run
from valvetask.recording import valve_transform
from orchestrator.sweep import load_sweep

# beyond the start region, the camera 4.2 m from the panel, where the noise model (measured
# from the image mode, moderate water) finds it in no frame: the panel in view, never found
FAR = "vehicle.eta=[-1.15, 0.0, 0.167, 0.0, 0.0, 0.0]"


def _position(tr):
    return np.column_stack([tr[f"vehicle.eta[{i}]"] for i in (1, 2, 3)])


@pytest.fixture(scope="module")
def both(shared_run):
    return shared_run("valve_grasp"), shared_run("valve_grasp_perturbed")


def test_both_experiments_grasp_with_images_in_the_loop_and_report_their_metrics(both):
    quiet, pushed = both
    for r in (quiet, pushed):
        m = r.metrics
        assert r.status == "stopped" and m["vision"] == "image" and m["navigation"] == "ekf-slam"
        assert m["success"] == 1.0 and m["final_position_error_m"] <= 0.02
        assert m["final_roll_error_deg"] <= 5.0
        # the navigation's error against the truth, the panel out of view near the end, the
        # detections the filter took
        assert 0.0 < m["navigation_final_error_m"] <= m["navigation_max_error_m"] <= 0.05
        assert 10.0 <= m["out_of_view_s"] <= 30.0 and m["detected_s"] >= 20.0
        assert m["accepted_detections"] >= 80 and m["gated_detections"] <= 5
        assert m["longest_without_camera_s"] >= m["out_of_view_s"] - 5.0
        assert m["time_to_grasp_s"] is not None and m["rmse_to_mean_demo_m"] <= 0.1


def test_each_push_moves_the_vehicle_10_to_20_cm_the_way_it_pushes(both):
    """push_y (world y, mid-approach) and push_x (world -x, at the final position): the true
    vehicle's largest departure from the unpushed run within 6 s of each is 10 to 20 cm, along
    the push."""
    a, b = (load_trace(r.out) for r in both)
    n = min(len(a["time"]), len(b["time"]))
    t, d = a["time"][:n], _position(b)[:n] - _position(a)[:n]
    for t0, axis, sign in ((22.0, 1, 1.0), (42.0, 0, -1.0)):
        m = (t >= t0) & (t <= t0 + 6.0)
        k = int(np.argmax(np.linalg.norm(d[m], axis=1)))
        dev = d[m][k]
        print(f"push at {t0} s: {100 * np.linalg.norm(dev):.1f} cm, {np.round(dev, 3)}")
        assert 0.10 <= np.linalg.norm(dev) <= 0.20
        assert sign * dev[axis] >= 0.9 * np.linalg.norm(dev)


def test_a_start_too_far_for_the_detector_is_searched_out(tmp_path):
    """From FAR the detector never finds the panel: without the search (search_distance 0) no
    landmark in 40 s and the vehicle holds; with it (the default) the vehicle moves ahead
    after 5 s, the landmark comes, and the grasp succeeds."""
    held = run("valve_grasp", tmp_path / "held",
               sets=[FAR, "controller.search_distance=0.0", "duration=40.0"])
    tr = load_trace(tmp_path / "held")
    assert not np.any(tr["navigation.landmark"] > 0)
    assert np.ptp(tr["vehicle.eta[1]"]) < 0.1  # held (in the current)
    assert classify(tr) == "lost panel"
    found = run("valve_grasp", tmp_path / "found", sets=[FAR])
    tr = load_trace(tmp_path / "found")
    first = tr["time"][np.argmax(tr["navigation.landmark"] > 0)]
    print(f"searched: landmark at {first:.1f} s, grasp {found.metrics['final_position_error_m']}")
    assert held.metrics["success"] == 0.0 and found.metrics["success"] == 1.0
    assert 5.0 < first < 40.0


def test_failures_are_classified_by_their_rules_on_real_runs(tmp_path):
    """A run cut at 30 s is a timeout (the duration before the grasp); jaws told to close 30
    cm from the handle (every grasp tolerance opened wide) miss the bar (a lost panel is the
    search test's)."""
    r = run("valve_grasp", tmp_path / "short", sets=["duration=30.0"])
    assert r.metrics["success"] == 0.0 and classify(load_trace(tmp_path / "short")) == "timeout"
    r = run("valve_grasp", tmp_path / "early", sets=["controller.grasp_tolerance=0.3",
                                                    "controller.grasp_approach_tolerance=3.0",
                                                    "controller.grasp_roll_tolerance=3.0",
                                                    "controller.grasp_speed=1.0"])
    assert r.metrics["success"] == 0.0
    assert classify(load_trace(tmp_path / "early")) == "grasp missed"
    assert set(CLASSES) == {"lost panel", "lost bottom lock", "collision", "grasp missed",
                            "IK dead end", "timeout", "other"}


def test_the_monte_carlo_start_box_is_the_start_region_and_its_runs_differ(tmp_path):
    """valve_grasp_monte_carlo's uniform draws span exactly models.lib.valve_task.StartRegion for
    valve 2 (the panel faces the world's -x: the region is a box of world coordinates), each
    of its 200 runs has a start and a seed of its own."""
    sw = load_sweep("valve_grasp_monte_carlo")
    T = valve_transform([])
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    reg = valve_task.StartRegion()
    c = T[:3, 3]
    box = {"vehicle.eta[1]": (c[0] - reg.back[1], c[0] - reg.back[0]),
           "vehicle.eta[2]": reg.lateral,
           "vehicle.eta[3]": (c[2] - reg.above[1], c[2] - reg.above[0]),
           "vehicle.eta[6]": reg.heading}
    for k, (lo, hi) in box.items():
        dist, args = sw.random[k]
        assert dist == "uniform" and np.allclose(args, [lo, hi], atol=1e-9), (k, args, lo, hi)
    from orchestrator.sweep import runs
    rs = runs(sw)
    assert len(rs) == 200 and len({x.seed for x in rs}) == 200
    assert len({x.values["vehicle.eta[1]"] for x in rs}) == 200


def test_monte_carlo_reads_a_sweep_and_classifies_its_failures(tmp_path):
    """analysis.experiments over a small real sweep: two starts, one cut at 30 s (a timeout),
    one whole; the count, the Wilson interval and the class are right."""
    from orchestrator.sweep import run_sweep
    p = tmp_path / "mc.toml"
    p.write_text('scenario = "valve_grasp"\n[grid]\n"duration" = [30.0, 150.0]\n')
    run_sweep(load_sweep(str(p)), tmp_path / "out", workers=2, progress=False)
    mc = monte_carlo(tmp_path / "out")
    assert mc["runs"] == 2 and mc["successes"] == 1
    assert mc["by_class"]["timeout"] == 1 and sum(mc["by_class"].values()) == 1
    lo, hi = mc["interval"]
    assert 0.0 < lo < 0.5 < hi < 1.0
    text = report(mc)
    assert "success: 1 of 2" in text and "timeout 1" in text


def test_the_profile_splits_the_loop_time_by_unit_and_the_cores_sit_inside_their_steps(
        tmp_path, monkeypatch):
    """The master's profile mode (bench task's): each unit's FMI calls and the recording add up
    to at most the loop time, and most of it; with VALVESIM_PROFILE each slave writes its core's
    time at fmi2Terminate, never more than the doStep calls that hold it."""
    import json
    from orchestrator.api import load
    from orchestrator.master import Master
    prof = tmp_path / "profile.jsonl"
    monkeypatch.setenv("VALVESIM_PROFILE", str(prof))
    plan = load("station_keeping", ["duration=5.0"])
    r = Master(plan, tmp_path / "run", progress=False, profile=True).run()
    parts = r.metrics["profile"]
    assert set(plan.units) | {"(master: recording)"} == set(parts)
    total = sum(sum(v.values()) for v in parts.values())
    assert 0.5 * r.metrics["loop_wall_time_s"] < total <= r.metrics["loop_wall_time_s"]
    cores = {d["unit"]: d for d in map(json.loads, prof.read_text().splitlines())}
    assert set(cores) == set(plan.units)
    for u, d in cores.items():
        assert 0.0 < d["core_s"] <= parts[u]["do_step_s"] and d["steps"] > 0
