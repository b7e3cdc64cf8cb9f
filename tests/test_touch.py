"""Issue 30's touch (the robust method's ``touch`` fix): closing jaws of which one alone meets
the bar stop, the grasp target moves across the jaws to where that jaw found the bar, and they
close again. The valve's contact fixes the convention the controller reads the touch with;
off (touch_force 0), the paper's close, unchanged."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.controller import UNIT as CONTROLLER
from models.controller.core import GraspState
from models.lib import valve_task
from models.lib.valve import Valve, ValvePhysics
from models.lib.valve import half_gap as squeezed_gap
from orchestrator.api import run

from conftest import REPO

JAWS = valve_task.Jaws()
OPEN, CLOSED = 1.337696, -0.05816
QUARTER = math.pi / 2
V = np.eye(4)  # the valve's frame (at handle angle 0), the world's in these tests


def _first_touch(lateral: float):
    """Open jaws with the gripper ``lateral`` (m) off the bar across them (the valve plane's
    second axis, the gripper's z at phi = 0) close over 2 s: the jaw that first pushes the bar
    (index), and the opening at which it does (rad)."""
    ph = ValvePhysics(Valve(), JAWS, 0.0)
    opening = OPEN
    while opening > CLOSED:
        opening = max(CLOSED, opening - (OPEN - CLOSED) / 2.0 * 0.01)
        r = ph.step(0.01, (0.0, lateral), 0.0, squeezed_gap(ph.v, JAWS, opening), True)
        on = [c > 0.5 for c in r["contact"]]
        if any(on):
            return on.index(True), opening
    raise AssertionError("the jaws closed without touching the bar")


@pytest.mark.parametrize("lateral", [0.006, 0.012, -0.009, -0.018])
def test_the_jaw_on_the_bar_s_side_meets_it_first_at_its_half_gap(lateral):
    """The convention of the controller's touch: the valve's first jaw is on the gripper's +z
    side, so a gripper +z of the bar meets it with its second jaw; the jaw's half-gap at the
    touch, less the bar's radius, is the offset (to within the 0.18 mm the gap closes by in a
    10 ms step, and the jaw's give as the force builds)."""
    jaw, opening = _first_touch(lateral)
    assert jaw == (1 if lateral > 0 else 0)
    found = valve_task.half_gap(JAWS, opening) - JAWS.bar_radius
    assert found == pytest.approx(abs(lateral), abs=4e-4)


def _closing(touch: float = 8.0, **params):
    """A turn task's core in CLOSING, the grasp point measured at the valve's centre where the
    skill wants it; its default inputs with the panel known."""
    core, _ = CONTROLLER.make_core({"mode": 1, "turn_angle": QUARTER, "touch_force": touch,
                                    **params})
    inputs = dict(CONTROLLER.defaults("input"), panel_known=True)
    core.reset({}, inputs)
    core.state, core.gripper = GraspState.CLOSING, core.jaw_closed
    core.desired, core.target = np.zeros(6), np.eye(4)
    return core, inputs


@pytest.mark.parametrize("jaw, side", [(0, 1.0), (1, -1.0)])
def test_one_jaw_s_touch_stops_the_jaws_and_moves_the_target_to_where_it_found_the_bar(jaw,
                                                                                      side):
    core, inputs = _closing()
    x = np.zeros(6)
    tare = np.array([1.5, -0.7])  # the open jaws' readings: the sensor's bias
    core._feel(0.1, dict(inputs, jaw_forces=tare, jaw_opening=1.2), x, V)
    assert core.touches == 0 and core.gripper == core.jaw_closed
    f = tare.copy()
    f[jaw] += 9.0
    core._feel(0.1, dict(inputs, jaw_forces=f, jaw_opening=0.7), x, V)
    assert core.gripper == 0.7 and core.feeling  # the jaws stop where they are
    want = valve_task.half_gap(JAWS, 0.7) - JAWS.bar_radius
    assert core.touch_offset == pytest.approx(side * want, abs=1e-12)
    np.testing.assert_allclose(core._on_bar(np.eye(4))[:3, 3], [0.0, 0.0, side * want])
    core._outputs(x, np.eye(4), 1.0)
    assert core.state == GraspState.CLOSING and core.closed_at is None  # no close_time yet
    core._feel(0.1, dict(inputs, jaw_forces=tare, jaw_opening=0.7), x, V)  # off the bar
    assert core.gripper == core.jaw_closed and not core.feeling
    assert core.touches == 1


def test_the_touch_starts_from_where_the_grasp_point_is_measured():
    """A push on the touching jaw moves the grasp point off its target: the new target is the
    measured point's side plus the half-gap, not the old target's."""
    core, inputs = _closing()
    core.touch_offset = 0.004  # an earlier touch's
    x = np.array([0.0, 0.0, 0.007, 0.0, 0.0, 0.0])  # the point 3 mm past its target (+z)
    core._feel(0.1, dict(inputs, jaw_forces=np.zeros(2)), x, V)
    core._feel(0.1, dict(inputs, jaw_forces=np.array([0.0, 12.0]), jaw_opening=0.5), x, V)
    want = 0.007 - (valve_task.half_gap(JAWS, 0.5) - JAWS.bar_radius)
    assert core.touch_offset == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1.4, -0.7])
def test_on_a_turned_handle_the_touch_moves_the_target_across_the_turned_bar(angle):
    """The valve frame the controller measures in is the handle's at angle 0; a retry on a
    handle turned 80 deg has its bar, and the jaws rolled onto it, turned in that frame: the
    touch's shift is along the jaws' axis as they are, not as on an unturned bar."""
    core, inputs = _closing()
    c, s = math.cos(angle), math.sin(angle)
    core.target = np.eye(4)
    core.target[:3, :3] = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]  # rolled with the bar
    core._feel(0.1, dict(inputs, jaw_forces=np.zeros(2)), np.zeros(6), V)
    core._feel(0.1, dict(inputs, jaw_forces=np.array([12.0, 0.0]), jaw_opening=0.6),
               np.zeros(6), V)
    want = valve_task.half_gap(JAWS, 0.6) - JAWS.bar_radius
    np.testing.assert_allclose(core._on_bar(core.target)[:3, 3], [0.0, -s * want, c * want],
                               atol=1e-12)
    x = np.array([0.0, -s * want, c * want, 0.0, 0.0, 0.0])  # the grasp point moved there
    assert core._off_bar(x, V) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("forces", [(9.0, 9.0), (30.0, 25.0), (7.9, 0.0), (9.5, 5.3),
                                    (4.0, 12.0)])
def test_both_jaws_on_the_bar_or_none_past_the_threshold_is_no_touch(forces):
    core, inputs = _closing()
    core._feel(0.1, dict(inputs, jaw_forces=np.zeros(2)), np.zeros(6), V)
    core._feel(0.1, dict(inputs, jaw_forces=np.array(forces), jaw_opening=0.4), np.zeros(6), V)
    assert core.touches == 0 and core.touch_offset == 0.0 and core.gripper == core.jaw_closed


def test_a_bias_on_the_open_jaws_is_tared_and_touches_are_counted_per_grasp():
    core, inputs = _closing(max_touches=2)
    biased = np.array([9.0, 0.0])  # more than touch_force before anything touches
    core._feel(0.1, dict(inputs, jaw_forces=biased), np.zeros(6), V)
    core._feel(0.1, dict(inputs, jaw_forces=biased, jaw_opening=0.9), np.zeros(6), V)
    assert core.touches == 0
    for k in range(4):  # touch, let go, touch: two per grasp at most
        core._feel(0.1, dict(inputs, jaw_forces=biased + [0.0, 20.0], jaw_opening=0.6),
                   np.zeros(6), V)
        core._feel(0.1, dict(inputs, jaw_forces=biased, jaw_opening=0.6), np.zeros(6), V)
    assert core.touches == 2 and core.felt == 2
    core._abort(1.0, np.eye(4), dict(inputs))  # the jaws open: the next grasp feels anew
    assert core.felt == 0 and core.touch_offset == 0.0 and core.tare is None
    assert core.touches == 2


def test_the_stopped_jaws_close_again_after_touch_time_whatever_they_feel():
    core, inputs = _closing(touch_time=0.3)
    core._feel(0.1, dict(inputs, jaw_forces=np.zeros(2)), np.zeros(6), V)
    stuck = dict(inputs, jaw_forces=np.array([20.0, 0.0]), jaw_opening=0.6)
    core._feel(0.1, stuck, np.zeros(6), V)
    for _ in range(2):
        core._feel(0.1, stuck, np.zeros(6), V)
        assert core.feeling
    core._feel(0.1, stuck, np.zeros(6), V)
    assert not core.feeling and core.gripper == core.jaw_closed


@pytest.mark.parametrize("offset", [0.018, -0.025])
def test_the_reopen_distance_is_measured_from_the_path_to_the_centre_the_touch_found(offset):
    """A point on its way from the valve's centre to where the touch found the bar is not off
    (a first touch 1.8 cm off reopened the jaws at once, touch after touch, when measured from
    the touched centre alone); a push off that path is."""
    core, _ = _closing()
    core.touch_offset = offset
    for f in (0.0, 0.3, 1.0):
        x = np.array([0.0, 0.0, f * offset, 0.0, 0.0, 0.0])
        assert core._off_bar(x, V) == pytest.approx(0.0, abs=1e-12)
    pushed = np.array([0.02, 0.0, 0.5 * offset, 0.0, 0.0, 0.0])  # 2 cm along the approach
    assert core._off_bar(pushed, V) == pytest.approx(0.02)
    beyond = np.array([0.0, 0.0, 2.0 * offset, 0.0, 0.0, 0.0])
    assert core._off_bar(beyond, V) == pytest.approx(abs(offset))
    core.touch_offset = 0.0
    assert core._off_bar(pushed, V) == pytest.approx(math.hypot(0.02, 0.5 * offset))


def test_off_the_close_never_feels():
    core, inputs = _closing(touch=0.0)
    inputs.update(jaw_forces=np.array([0.0, 40.0]), jaw_opening=0.5)
    for _ in range(5):
        core.step(0.0, 0.1, inputs)
    assert core.touches == 0 and core.touch_offset == 0.0


@pytest.mark.slow
def test_a_realistic_grasp_off_the_bar_turns_with_the_touch_and_not_without(tmp_path):
    """robust_turn_monte_carlo's run 39be5fc4 (seed 803924): the estimate 1.5 cm off the bar
    across the jaws, one jaw met it with the gripper half open and the closed jaws held it at
    45 N against 22 N; the turn unloaded the weaker one under the grip's 10 N and every retry
    was aborted. With the touch the first grasp turns it."""
    sc = REPO / "orchestrator" / "scenarios" / "valve_turn_realistic.toml"
    pose = ["seed=803924", "vehicle.eta[1]=0.07317147315132747",
            "vehicle.eta[2]=-0.24144313175261534", "vehicle.eta[3]=0.2123481971099922",
            "vehicle.eta[6]=-0.09183514681363969"]
    touched = run(sc, tmp_path / "touch", sets=[*pose, 'method="robust"']).metrics
    assert touched["complete"] == 1.0 and touched["retries"] == 0.0
    untouched = run(sc, tmp_path / "none", sets=[*pose, 'method="robust:-touch"']).metrics
    assert untouched["complete"] == 0.0 and untouched["retries"] == 3.0
