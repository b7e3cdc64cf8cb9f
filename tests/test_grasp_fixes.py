"""Issue 30's fixes to the grasp's execution (the robust method's ``wrist`` and ``reopen``): the
wrist's roll chosen a margin inside its limits, near its last command, and closing jaws opened
again when a push moves the grasp point off; both off, the paper's, unchanged."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from models.lib import arm5e
from models.lib.hierarchy import hierarchical_command
from orchestrator.api import run
from orchestrator.results_reader import load_trace

REPO = Path(__file__).resolve().parent.parent
P = arm5e.ARM5E()
Q123 = (0.0, 1.0723, 1.5269)   # the reach unit's centre: the gripper straight ahead
LO, HI = P.q_min[3], P.q_max[3]


def _axis(q4: float) -> np.ndarray:
    """The desired x axis (vehicle frame) that the wrist meets at roll q4 (modulo pi)."""
    T3 = arm5e.chain(P, [*Q123, 0.0])[2]
    x3, y3 = np.array([T3[r][0] for r in range(3)]), np.array([T3[r][1] for r in range(3)])
    return math.cos(q4) * x3 + math.sin(q4) * y3


@pytest.mark.parametrize("exact", [LO + 0.1, LO + 0.3, HI - 0.2])
def test_with_headroom_the_wrist_meets_a_roll_by_its_limits_with_the_other_equivalent(exact):
    """An orientation whose roll is inside a limit's margin: without headroom the wrist takes
    it, by the limit (nearest to where it is); with 0.35 rad of headroom the equivalent a half
    turn away; both turn the jaws onto the same bar."""
    now = LO + 0.3 if exact < 0 else HI - 0.3
    plain = arm5e.wrist_roll(P, Q123, _axis(exact), now)
    kept = arm5e.wrist_roll(P, Q123, _axis(exact), now, headroom=0.35)
    assert plain == pytest.approx(exact, abs=1e-9)
    assert LO + 0.35 <= kept <= HI - 0.35
    assert abs(kept - plain) == pytest.approx(math.pi, abs=1e-9)
    for a in (plain, kept):  # the same grasp of the bar (the jaws' half-turn symmetry)
        assert math.cos(2 * (a - exact)) == pytest.approx(1.0, abs=1e-9)


def test_headroom_changes_nothing_where_the_roll_is_well_inside_its_limits():
    for exact in np.linspace(LO + 0.36, LO + 0.36 + math.pi - 0.01, 9):
        now = exact + 0.2
        assert arm5e.wrist_roll(P, Q123, _axis(exact), now, headroom=0.35) == \
            arm5e.wrist_roll(P, Q123, _axis(exact), now)


def _servo_loop(headroom: float, ticks: int = 40) -> np.ndarray:
    """The realistic failure in miniature: the roll the grasp asks for swings between 0.15 rad
    past the lower limit and 0.1 rad inside it on alternate 0.1 s ticks (the DMP fed back the
    measured roll, which lags), the wrist turning toward each command at its 1.5 rad/s rate
    limit. The wrist's roll at each tick."""
    target = (np.asarray(arm5e.fk(P, (*Q123, 0.0))[:3, 3]))
    q = np.array([*Q123, LO + 0.25])
    last, out = None, []
    for k in range(ticks):
        want = LO - 0.15 if k % 2 == 0 else LO + 0.1
        R = np.eye(3)
        R[:, 0] = _axis(want)
        cmd = hierarchical_command(P, arm5e.Feasibility(P), target, R, q, previous=last,
                                   roll_headroom=headroom)
        step = P.rate_max[3] * 0.1
        q[3] += max(-step, min(step, cmd.q_cmd[3] - q[3]))
        last = cmd
        out.append(q[3])
    return np.array(out)


def _off(a, want) -> float:
    """How far roll a is from roll want, modulo the bar's half turn (rad)."""
    return abs((a - want + math.pi / 2) % math.pi - math.pi / 2)


def test_the_last_command_s_roll_ends_the_wrist_s_swing_by_its_limit():
    """Without headroom (the paper's) the wrist swings back and forth by the limit for as long
    as it runs, 0.25 rad and more off the roll one tick in two asks for; with it, it turns the
    half turn once and follows the asks from the middle of its range, within its rate limit's
    step of each."""
    plain, kept = _servo_loop(0.0), _servo_loop(0.35)
    wants = [LO - 0.15 if k % 2 == 0 else LO + 0.1 for k in range(len(plain))]
    assert np.all(np.abs(np.diff(plain[-10:])) > 0.1) and plain[-10:].max() < LO + 0.5
    assert max(_off(a, w) for a, w in zip(plain[-10:], wants[-10:])) >= 0.25
    assert np.all(np.abs(kept[-10:]) < 0.3)                       # a half turn from the limit
    assert max(_off(a, w) for a, w in zip(kept[-10:], wants[-10:])) <= 0.1 + 1e-9


def test_with_a_roll_reference_the_last_command_s_equivalent_is_kept_within_the_headroom():
    """A bar turned a quarter from the roll reference (the turn task's grasp after a turn):
    its two equivalents lie a quarter turn either side of the reference, and 0.05 rad of
    jitter in the estimate picks the one, then the other, a half turn apart, on alternate
    steps (the paper's choice); with the headroom the first one is kept."""
    target = np.asarray(arm5e.fk(P, (*Q123, 0.0))[:3, 3])
    q = np.array([*Q123, 0.0])
    for headroom, flips in ((0.0, True), (0.35, False)):
        last, rolls = None, []
        for k in range(8):
            R = np.eye(3)
            R[:, 0] = _axis(math.pi / 2 + (0.05 if k % 2 else -0.05))
            last = hierarchical_command(P, arm5e.Feasibility(P), target, R, q, previous=last,
                                        roll_ref=0.0, roll_headroom=headroom)
            rolls.append(last.q_cmd[3])
        jumps = np.abs(np.diff(rolls))
        assert (jumps.min() > 3.0) if flips else (jumps.max() < 0.11), (headroom, rolls)


def _late_push(tmp_path: Path) -> Path:
    """grasp_oracle_pushed with its push moved to 0.2 s after the jaws' close command (45.1 s)
    and turned along the valve's axis, away from the panel: 150 N for 1 s, the realistic
    world's random push."""
    text = (REPO / "orchestrator" / "scenarios" / "grasp_oracle_pushed.toml").read_text()
    subs = [(r"(?m)^time = [0-9.]+", "time = 45.3"),
            (r'(?m)^variable = "vehicle.force_ext\[2\]"', 'variable = "vehicle.force_ext[1]"'),
            (r"(?m)^value = [0-9.]+", "value = -150.0"),
            (r'(?m)^signals = \[', 'signals = ["controller.reopened", ')]
    for pattern, new in subs:
        text, n = re.subn(pattern, new, text)
        assert n == 1, pattern
    sc = tmp_path / "late.toml"
    sc.write_text(text)
    return sc


def test_a_push_while_the_jaws_close_opens_them_again_and_the_grasp_holds(tmp_path):
    """The paper's controller closes the jaws on the bar's place 4 cm behind it: the grasp is
    lost. With reopen_distance (1.5 cm) the jaws open again once the grasp point is off, the
    skill brings it back, and they close on the bar (ideal world, oracle navigation)."""
    sc = _late_push(tmp_path)
    paper = run(sc, tmp_path / "paper").metrics
    assert paper["success"] == 0.0 and paper["final_position_error_m"] > 0.02
    res = run(sc, tmp_path / "robust", sets=["controller.reopen_distance=0.015"])
    m = res.metrics
    assert m["success"] == 1.0 and m["final_position_error_m"] < 0.005
    tr = load_trace(tmp_path / "robust")
    assert tr["controller.reopened"][-1] >= 1
    assert m["time_to_grasp_s"] > 47.0   # a second close, after the push
    untouched = run(REPO / "orchestrator" / "scenarios" / "grasp_oracle_pushed.toml",
                    tmp_path / "still", sets=["controller.reopen_distance=0.015"])
    assert untouched.metrics["final_position_error_m"] == pytest.approx(
        run(REPO / "orchestrator" / "scenarios" / "grasp_oracle_pushed.toml",
            tmp_path / "still_paper").metrics["final_position_error_m"], abs=0.0)
