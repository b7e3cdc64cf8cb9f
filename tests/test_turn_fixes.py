"""Issue 30's closed-loop turn (the robust method's ``turn`` fix) on the controller's core: the
end stop's press ends the turn where a fault would abort it, and a look that does not verify
the turn approaches again with the handle as the camera saw it; both off, the paper's turn."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.controller import UNIT as CONTROLLER
from models.controller.core import GraspState

QUARTER = math.pi / 2


def _turning(stop_press: bool, delta: float):
    core, _ = CONTROLLER.make_core({"mode": 1, "turn_angle": QUARTER, "stop_press": stop_press,
                                    "turn_overtravel": 0.35})
    core.state, core.delta = GraspState.TURNING, delta
    core.start_angle = core.a_grasp = 0.1
    inputs = dict(CONTROLLER.defaults("input"), contact_force=150.0, contact_torque=2.0)
    return core, inputs


@pytest.mark.parametrize("stop_press, delta, state, believed", [
    (True, QUARTER + 0.2, GraspState.RELEASING, 0.1 + QUARTER),   # on the stop: released
    (True, QUARTER - 0.3, GraspState.ABORTING, 0.1 + QUARTER - 0.3),  # short of it: a fault
    (False, QUARTER + 0.2, GraspState.ABORTING, 0.1 + QUARTER + 0.2)])  # the paper's
def test_past_the_quarter_turn_the_watch_s_trip_is_the_end_stop(stop_press, delta, state,
                                                                 believed):
    core, inputs = _turning(stop_press, delta)
    assert core._watch(10.0, inputs, np.eye(4))
    assert core.state == state and core.believed == pytest.approx(believed)
    assert core.gripper == core.jaw_open


@pytest.mark.parametrize("retry", [True, False])
def test_a_look_that_does_not_verify_the_turn_approaches_again_from_what_it_saw(retry):
    """The camera sees the handle at 80 deg of the 90: with verify_retry the controller settles
    and approaches again, the handle believed at 80 deg (a retry); without, complete and not
    verified. Seen within the tolerance, verified either way."""
    for seen, verified in ((math.radians(80.0), False), (math.radians(88.0), True)):
        core, _ = CONTROLLER.make_core({"mode": 1, "turn_angle": QUARTER,
                                        "verify_retry": retry})
        core.state, core.start_angle, core.believed = GraspState.VIEWING, 0.0, QUARTER
        core.timer = core.waited = 0.0
        inputs = dict(CONTROLLER.defaults("input"))
        inputs["handle_angle"] = np.full(4, seen)
        for k in range(int(core.view_time / 0.02) + 2):
            core._viewing(0.02 * k, 0.02, inputs, np.zeros(6), np.eye(4), np.eye(4))
            if core.state != GraspState.VIEWING:
                break
        assert core.verified == verified
        if verified or not retry:
            assert core.state == GraspState.COMPLETE
        else:
            assert core.state == GraspState.SETTLING
            assert core.believed == pytest.approx(seen)


def test_past_the_quarter_turn_a_lost_grip_is_the_stop_and_before_it_the_camera_is_believed():
    """The grip lost (the jaws slipping on the bar at the stop's press) past the quarter turn
    ends the turn on the stop with stop_press; lost before it, the turn aborts, believed where
    the camera sees the handle with verify_retry (the wrist's turn, after its slips, is
    ahead of the handle), as far as the wrist turned without."""
    core, inputs = _turning(True, QUARTER + 0.1)
    inputs.update(gripping=False)
    for k in range(20):
        core._turning(10.0 + 0.02 * k, 0.02, inputs, np.zeros(6), np.eye(4), np.eye(4))
        if core.state != GraspState.TURNING:
            break
    assert core.state == GraspState.RELEASING and core.believed == pytest.approx(0.1 + QUARTER)
    for retry, expected in ((True, 0.1 + 0.9), (False, 0.1 + 1.2)):
        core, _ = CONTROLLER.make_core({"mode": 1, "turn_angle": QUARTER, "stop_press": True,
                                        "verify_retry": retry})
        core.state, core.delta, core.start_angle, core.a_grasp = GraspState.TURNING, 1.2, 0.1, 0.1
        inputs = dict(CONTROLLER.defaults("input"), contact_force=150.0)
        inputs["handle_angle"] = np.full(4, 0.1 + 0.9)  # the camera: 0.9 turned of the wrist's 1.2
        assert core._watch(10.0, inputs, np.eye(4)) and core.state == GraspState.ABORTING
        assert core.believed == pytest.approx(expected)


def test_the_stop_s_press_lets_go_as_the_jaws_open_without_tripping_the_watch_again():
    """Released on the stop, the force is still over the limit for a few steps while the jaws
    open: with stop_press the watch leaves the release alone (it opens them anyway), where a
    trip would abort and approach again for a turn already done."""
    core, inputs = _turning(True, QUARTER + 0.2)
    assert core._watch(10.0, inputs, np.eye(4)) and core.state == GraspState.RELEASING
    assert not core._watch(10.02, inputs, np.eye(4)) and core.state == GraspState.RELEASING


@pytest.mark.parametrize("a_grasp, delta, state", [
    (0.1 + 1.3, 0.3, GraspState.RELEASING),   # 1.3 turned before the abort, 0.3 now: past it
    (0.1 + 1.0, 0.3, GraspState.ABORTING),    # 1.3 in all: short of the quarter, a fault
    (0.1, QUARTER + 0.01, GraspState.RELEASING)])  # the first grasp: its own turn
def test_the_end_stop_is_judged_on_the_whole_turn_not_the_last_grasp_s(a_grasp, delta, state):
    """A grasp after an abort turns from where the camera saw the handle: the stop's press
    counts what the earlier grasps turned (a_grasp - start) with this one's delta. Judged on
    this grasp's delta alone, a handle already at its stop was pressed until the watch
    aborted, again on every retry (valve_turn_realistic, seed 398368)."""
    core, inputs = _turning(True, delta)
    core.a_grasp = a_grasp
    assert core._watch(10.0, inputs, np.eye(4))
    assert core.state == state
    if state == GraspState.RELEASING:
        assert core.believed == pytest.approx(0.1 + QUARTER)


def _reproduced(align: float, roll: float) -> np.ndarray:
    """The DMP's desired pose (valve frame) one tick from a grasp point 3 cm in front of the
    valve, at the skill's end, its roll ``roll`` off the bar's."""
    core, _ = CONTROLLER.make_core({"mode": 1, "align_distance": align})
    inputs = dict(CONTROLLER.defaults("input"))
    core.reset({}, inputs)
    x = np.array([-0.03, 0.0, 0.0, roll, 0.0, 0.0])
    core.t_phase, core.x_prev, core.xd = core.dmp.duration_, x.copy(), np.zeros(6)
    core._reproduce(0.0, 0.1, x, core._valve(inputs), 0.0)
    return core.desired


@pytest.mark.parametrize("roll", [0.3, -0.5, 0.3 + math.pi])
def test_the_approach_waits_in_front_of_the_bar_until_the_roll_is_the_bar_s(roll):
    """align_distance: with the roll 17 deg or more off the bar's (modulo its half turn) the
    DMP's pull onto the bar is held 6 cm in front of it, the roll still asked for, so that the
    open jaws do not come onto the bar with their fingers against it; aligned (within the
    jaws' 10 deg), the pull goes on as the paper's."""
    paper, held = _reproduced(0.0, roll), _reproduced(0.06, roll)
    assert paper[0] > -0.03 and held[0] == pytest.approx(-0.06)
    np.testing.assert_array_equal(paper[1:], held[1:])
    aligned = 0.05 if roll < math.pi else math.pi + 0.05
    np.testing.assert_array_equal(_reproduced(0.06, aligned), _reproduced(0.0, aligned))
