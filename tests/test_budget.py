"""The error budget's analysis (issue 29): the failure classes the realistic world adds, the
consistency figures on data of known statistics, the budget's table."""
from __future__ import annotations

import numpy as np
import pytest

from analysis.budget import classify_turn, markdown
from analysis.consistency import consistency
from analysis.experiments import classify, lock_lost

T = np.arange(0.0, 30.0, 0.1)


def _grasp_trace(**over):
    tr = {"time": T, "navigation.landmark": np.ones_like(T),
          "navigation.since_camera": np.zeros_like(T), "vision.in_view": np.ones_like(T),
          "controller.grasp_state": np.r_[np.zeros(250), np.ones(50)],
          "panel.success": np.zeros_like(T), "reach.branch": np.zeros_like(T)}
    tr.update(over)
    return tr


def test_lost_bottom_lock_needs_nine_of_ten_pings_lost_for_two_seconds():
    pings = np.floor(T * 5.0)  # the pings so far at 5 Hz
    lost = np.where(T >= 20.0, pings - pings[200], 0.0)  # all lost from 20 s
    assert lock_lost(T, lost)
    assert not lock_lost(T, np.where(T >= 28.5, pings - pings[285], 0.0))  # 1.5 s only
    assert not lock_lost(T, np.floor(T * 5.0 * 0.5))  # half of them, all along
    assert classify(_grasp_trace(**{"navigation.dvl_lost": lost})) == "lost bottom lock"


@pytest.mark.parametrize("error_m, expected", [(0.035, "lost bottom lock"),
                                                (0.012, "grasp missed")])
def test_a_lost_lock_is_the_cause_only_where_the_navigation_ended_off(error_m, expected):
    """Every realistic run loses its lock by the panel's wall: with the filter's vehicle-to-
    panel error recorded, the loss is a failure's class only where that error ends beyond the
    jaws' 2 cm of capture (the robust method's filter keeps it near through the loss)."""
    pings = np.floor(T * 5.0)
    lost = np.where(T >= 20.0, pings - pings[200], 0.0)
    err = {f"navigation.relative_error[{i}]": np.full_like(T, v)
           for i, v in zip((1, 2, 3), (error_m * 0.6, error_m * 0.8, 0.0))}
    assert classify(_grasp_trace(**{"navigation.dvl_lost": lost}, **err)) == expected
    tr = _turn_trace(np.ones_like(T), 0.0, np.full_like(T, 3.0))
    tr.update({"navigation.dvl_lost": lost, **err})
    assert classify_turn(tr, wrist_limit=8.0) == \
        ("lost bottom lock" if expected == "lost bottom lock" else "valve not turned")


@pytest.mark.parametrize("at_closes, end_error, expected", [
    ((0.035, 0.028), 0.001, "lost bottom lock"),   # every close out of reach: the filter's
    ((0.035, 0.012), 0.05, "grasp missed")])       # one close within reach: not the filter
def test_with_the_closes_recorded_a_lost_lock_is_judged_where_the_jaws_closed(at_closes,
                                                                               end_error,
                                                                               expected):
    """The true grasp point at each close of the jaws (the controller believed it on the bar)
    says whether the filter had the bar out of reach; the vehicle-to-panel error at the end
    (the panel's origin, 0.3 m from the valve) then does not count."""
    pings = np.floor(T * 5.0)
    lost = np.where(T >= 20.0, pings - pings[200], 0.0)
    state = np.r_[np.zeros(150), np.ones(30), np.full(40, 9), np.zeros(30), np.ones(50)]
    truth = np.full_like(T, 0.3)
    truth[150], truth[250] = at_closes  # the samples at which each close began
    err = {f"navigation.relative_error[{i}]": np.full_like(T, v)
           for i, v in zip((1, 2, 3), (end_error, 0.0, 0.0))}
    tr = _grasp_trace(**{"navigation.dvl_lost": lost, "controller.grasp_state": state,
                         "panel.grasp_distance": truth}, **err)
    assert classify(tr) == expected


def test_a_bar_hit_is_a_collision_and_without_the_new_signals_the_old_classes_hold():
    hit = np.r_[np.zeros(100), np.ones(200)]
    assert classify(_grasp_trace(**{"arm.bar_hit": hit})) == "collision"
    assert classify(_grasp_trace()) == "grasp missed"


def _turn_trace(grip, turned, torque):
    return {"time": T, "navigation.landmark": np.ones_like(T),
            "valve.grip": np.asarray(grip, float), "valve.turned": np.full_like(T, turned),
            "valve.contact_torque": np.asarray(torque, float),
            "controller.grasp_state": np.zeros_like(T)}


@pytest.mark.parametrize("grip, turned, torque, expected", [
    (0.0, 0.0, 0.0, "grasp missed"),
    (1.0, 0.0, 7.8, "wrist at its limit"),
    (1.0, 0.0, 3.0, "valve not turned"),
    (1.0, 1.0, 3.0, "not complete"),
])
def test_the_turn_s_failure_classes(grip, turned, torque, expected):
    tr = _turn_trace(np.full_like(T, grip), turned, np.full_like(T, torque))
    assert classify_turn(tr, wrist_limit=8.0) == expected


def test_consistency_of_a_consistent_filter_and_of_an_overconfident_one():
    rng = np.random.default_rng(0)

    def traces(scale):
        out = []
        for _ in range(20):
            s = np.full((len(T), 3), 0.01)
            e = rng.normal(0.0, 0.01 * scale, (len(T), 3))
            tr = {"time": T, "navigation.landmark": np.ones_like(T)}
            for i in range(3):
                tr[f"navigation.relative_error[{i + 1}]"] = e[:, i]
                tr[f"navigation.relative_sigma[{i + 1}]"] = s[:, i]
            out.append(tr)
        return out
    c = consistency(traces(1.0))
    np.testing.assert_allclose(c["per_axis"], 1.0, atol=0.05)
    assert c["inside"] > 0.9 and c["above"] < 0.05
    over = consistency(traces(1.5))
    np.testing.assert_allclose(over["per_axis"], 2.25, rtol=0.06)
    assert over["above"] > 0.9
    # the figure draws what was computed: the NEES over time, the bars per axis
    from analysis.consistency import plot_consistency
    fig = plot_consistency({"consistent": c, "over-confident": over})
    left, right = fig.axes[:2]
    np.testing.assert_array_equal(left.lines[0].get_ydata(), c["nees"])
    np.testing.assert_array_equal(left.lines[1].get_ydata(), over["nees"])
    assert len(c["times_s"]) == len(c["nees"]) == c["times"]
    heights = [p.get_height() for p in right.patches if p.get_width() < 1.0]
    np.testing.assert_allclose(heights, [*c["per_axis"], *over["per_axis"]])


def test_the_budget_s_table_has_a_line_per_world_with_its_interval():
    lines = [{"world": "ideal", "runs": 30, "successes": 30, "rate": 1.0,
              "interval": (0.886, 1.0), "error_m": np.array([0.005, 0.006]),
              "failures": {"lost panel": 0, "other": 0}},
             {"world": "realistic:dvl", "runs": 30, "successes": 20, "rate": 2 / 3,
              "interval": (0.488, 0.808), "error_m": np.array([0.02, 0.04]),
              "failures": {"lost panel": 10, "other": 0}}]
    text = markdown({"lines": lines})
    rows = text.splitlines()
    assert rows[0].startswith("| world | success | Wilson 95 %") and "lost panel" in rows[0]
    assert "other" not in rows[0]  # a class no run fell in is left out
    assert "| `realistic:dvl` | 20 of 30 | 49 to 81 % | 30.0 mm |" in rows[3]


def test_an_ablation_s_lines_are_its_methods_and_a_pair_s_both(tmp_path):
    """A sweep whose grid varies the method (each fix left out in turn) gets a line per
    method; one that varies the world too, a line per pair, named by both."""
    from analysis.budget import budget
    cols = "run_id,status,world,method,success,final_position_error_m\n"
    body = "".join(f"r{i},completed,realistic,{m},1,0.004\n"
                   for i, m in enumerate(["robust", "robust:-turn", "robust", "robust:-turn"]))
    (tmp_path / "sweep.csv").write_text(cols + body)
    b = budget(tmp_path)
    assert b["by"] == ["world", "method"]
    assert [x["world"] for x in b["lines"]] == ["realistic / robust", "realistic / robust:-turn"]
    assert all(x["successes"] == 2 and x["runs"] == 2 for x in b["lines"])
    text = markdown(b).splitlines()
    assert text[0].startswith("| world / method | success |")
    assert "| `realistic / robust:-turn` | 2 of 2 |" in text[3]


def test_the_ablation_s_drops_and_their_newcombe_intervals():
    """Newcombe's hybrid interval for p1 - p2 (his 1998 paper's example 56/70 against 48/80:
    0.0524 to 0.3339) and the ablation's table from lines M and M:-FIX of one world."""
    from analysis.budget import ablation, ablation_markdown, newcombe
    d, lo, hi = newcombe(56, 70, 48, 80)
    assert d == pytest.approx(0.2) and lo == pytest.approx(0.0524, abs=5e-4) \
        and hi == pytest.approx(0.3339, abs=5e-4)

    def ln(name, k, n=30):
        return {"world": name, "successes": k, "runs": n}
    b = {"lines": [ln("realistic / robust", 29), ln("realistic / robust:-turn", 0),
                   ln("realistic / robust:-relock", 29), ln("realistic / paper", 0),
                   ln("realistic / robust:turn,biases", 3)]}
    rows = ablation(b)
    assert [r["fix"] for r in rows] == ["turn", "relock"]
    assert rows[0]["drop"] == pytest.approx(29 / 30) and rows[0]["interval"][0] > 0.7
    assert rows[1]["drop"] == 0.0 and rows[1]["interval"][0] < 0 < rows[1]["interval"][1]
    table = ablation_markdown(rows)
    assert "`turn` | 0 of 30 | 29 of 30 | +97 points" in table


def _consistency_folder(tmp_path, lines: dict) -> None:
    """A sweep folder whose runs' traces have errors of scale s against sigma 1 cm, for each
    line (world, method): s."""
    rng = np.random.default_rng(1)
    rows = ["run_id,status,world,method"]
    for j, ((world, method), scale) in enumerate(lines.items()):
        for i in range(10):
            rid = f"r{j}_{i}"
            rows.append(f"{rid},completed,{world},{method}")
            e = rng.normal(0.0, 0.01 * scale, (len(T), 3))
            cols = ["time", "navigation.landmark"] + \
                [f"navigation.relative_error[{k}]" for k in (1, 2, 3)] + \
                [f"navigation.relative_sigma[{k}]" for k in (1, 2, 3)]
            body = [",".join([repr(float(t)), "1"] + [repr(float(v)) for v in e[n]] +
                             ["0.01"] * 3) for n, t in enumerate(T)]
            (tmp_path / "runs" / rid).mkdir(parents=True)
            (tmp_path / "runs" / rid / "trace.csv").write_text("\n".join([",".join(cols)] +
                                                                         body) + "\n")
    (tmp_path / "sweep.csv").write_text("\n".join(rows) + "\n")


def test_a_filter_s_ablation_gets_a_consistency_line_per_method(tmp_path):
    """Grouped by what the grid varies: the methods of one world (a filter's ablation), the
    worlds of one method (a consistency budget)."""
    from analysis.consistency import by_line
    _consistency_folder(tmp_path / "a", {("realistic", "robust"): 1.0,
                                         ("realistic", "robust:-noise"): 2.0})
    found = by_line(tmp_path / "a")
    assert list(found) == ["robust", "robust:-noise"]
    np.testing.assert_allclose(found["robust"]["per_axis"], 1.0, atol=0.1)
    np.testing.assert_allclose(found["robust:-noise"]["per_axis"], 4.0, rtol=0.12)
    _consistency_folder(tmp_path / "b", {("ideal", "robust"): 1.0, ("realistic", "robust"): 2.0})
    assert list(by_line(tmp_path / "b")) == ["ideal", "realistic"]
