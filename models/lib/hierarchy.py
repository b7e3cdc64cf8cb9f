"""The hierarchical end-effector command of the paper's Fig. 6 (section III-A), a pure function.

Given a desired end-effector pose in the vehicle frame and the arm's joints:

1. where the analytic position IK has a solution within the limits, command the one nearest to
   the present joints, with the wrist roll turning the gripper toward the desired orientation
   (branch ``ARM``): the arm, the more precise system, does it alone;
2. otherwise turn the wrist roll straight to the desired orientation, hold the arm at the
   nearest reachable configuration (the CasADi feasibility NLP from five spread starts, see
   :class:`models.lib.arm5e.Feasibility`), and request a body velocity toward the target from
   the residual (branch ``VEHICLE``): the vehicle covers what the arm cannot. The request,
   ``gain`` (d + margin) along the residual, saturated at ``v_max``, does not vanish at the
   workspace's edge.

With a ``home`` (a point deep inside the workspace; the reach unit's parameter), the vehicle
moves so that the target travels toward it rather than along the residual, whose direction
flips where the edge is concave or thin (to the side of and behind the arm), and the request's
speed follows what is left to travel: the residual, or the way to home's reachable ball.

Hysteresis: once on the vehicle branch, the command hands back to the arm only when the target
lies ``margin`` inside the workspace along the way the vehicle was moving (the IK also solves
the point ``margin`` beyond the target); until then the arm already tracks the target and the
vehicle creeps on at ``gain * margin``. Without it the target would end on the edge of the
workspace, where the smallest drift of the vehicle throws the command back and forth.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arm5e import ARM5E, Feasibility, ik_position, nearest, wrist_roll, wrist_rolls

ARM, VEHICLE = 0, 1


@dataclass
class Command:
    """Joint commands (4,), body velocity request [u, v, w, r] (4,), the branch taken, the
    residual target - FK(q_cmd) of the position (3,, vehicle frame) and, on the vehicle
    branch, the unit direction of the vehicle's motion (3,; zero on the arm branch)."""

    q_cmd: np.ndarray
    nu_request: np.ndarray
    branch: int
    residual: np.ndarray
    direction: np.ndarray


def _velocity(distance: float, direction, gain: float, v_max: float, margin: float,
              feedforward=None):
    v = gain * (distance + margin) * np.asarray(direction)
    if feedforward is not None:
        v = v + feedforward
    speed = float(np.linalg.norm(v))
    if speed > v_max:
        v = v * (v_max / speed)
    return np.array([v[0], v[1], v[2], 0.0])


def hierarchical_command(p: ARM5E, feasibility: Feasibility, position_d, R_d, q,
                         gain: float = 0.5, v_max: float = 0.15, margin: float = 0.05,
                         previous: Command | None = None, home=None,
                         feedforward=None, roll_ref: float | None = None,
                         roll_headroom: float = 0.0) -> Command:
    """The command for the desired grasp-point position ``position_d`` (3,) and orientation
    ``R_d`` (3, 3), both in the vehicle frame, from the joints ``q`` (4,); ``previous`` is the
    last command (for the hysteresis), or None.

    gain (1/s), v_max (m/s) and margin (m) shape the vehicle's velocity request. ``home``
    (3,, vehicle frame), if given, is a point deep inside the workspace: the vehicle then
    moves so that the target travels toward it (along position_d - home) rather than along
    the residual, whose direction flips where the workspace's edge is concave or thin (to the
    side of and behind the arm: the target would stall millimetres short).

    ``feedforward`` (3,, vehicle frame, m/s), if given and not zero, is the velocity the target
    moves at (the pilot's joystick, the DMP's own velocity): on the vehicle branch the request
    is then that velocity plus ``gain`` (residual + margin) along the direction, so that the
    vehicle keeps the target's pace rather than rushing at v_max toward home and handing over
    ahead of it. It must not be measured from the vehicle's motion (it would echo it).

    ``roll_ref`` (rad), if given, is the wrist roll near which the roll is chosen among the
    equivalents (modulo pi) of the desired orientation, instead of the present roll: a turn
    of the valve follows it continuously, and a grasp can start where the turn will fit in the
    roll's limits.

    ``roll_headroom`` (rad), if > 0, makes the roll's choice hold on to the last command's.
    Without a ``roll_ref`` it keeps the choice that far inside the limits
    (:func:`wrist_roll`), near the last command's roll rather than the present one: a wrist
    whose target lies just past a limit turns the half turn to the other equivalent once, where
    choosing near the present roll, which lags the command, alternates between the two on every
    step and leaves the wrist oscillating short of the limit. With a ``roll_ref`` the last
    command's equivalent is kept unless the other is nearer the reference by more than the
    headroom: a bar turned a quarter from the reference has its two equivalents a quarter turn
    either side of it, and its estimate's jitter would otherwise flip the wrist between them.
    """
    last = None if previous is None or roll_headroom <= 0 else float(previous.q_cmd[3])

    def roll(q123) -> float:
        if roll_ref is None:  # near the last command (with headroom), else the present roll
            return wrist_roll(p, q123, x_d, q[3] if last is None else last,
                              headroom=roll_headroom)
        nearest_to = wrist_rolls(p, q123, x_d)
        near_ref = nearest_to(float(roll_ref))
        if last is not None:  # the last command's equivalent, unless the other is nearer the
            kept = nearest_to(last)  # reference by more than the headroom
            if abs(kept - roll_ref) <= abs(near_ref - roll_ref) + roll_headroom:
                return kept
        return near_ref

    if feedforward is not None and not np.any(feedforward):
        feedforward = None
    q = np.asarray(q, dtype=float)
    position_d = np.asarray(position_d, dtype=float)
    x_d = np.asarray(R_d, dtype=float)[:, 0]
    zero3 = np.zeros(3)
    sol = nearest(ik_position(p, position_d), q)
    if sol is not None:
        q_cmd = np.array([*sol, roll(sol)])
        if previous is not None and previous.branch == VEHICLE and margin > 0:
            u = previous.direction
            if not ik_position(p, position_d + margin * u):  # on the edge: creep on
                go = 0.0 if feedforward is not None else _to_go(position_d, home, 0.0)
                return Command(q_cmd, _velocity(go, u, gain, v_max, margin, feedforward),
                               VEHICLE, zero3, u.copy())
        return Command(q_cmd, np.zeros(4), ARM, zero3, zero3)
    f = feasibility(position_d, q)
    q_cmd = f.q.copy()
    q_cmd[3] = roll(q_cmd[:3])
    if f.reachable:  # on the workspace's edge, within the NLP's tolerance: the arm does it
        return Command(q_cmd, np.zeros(4), ARM, f.residual, zero3)
    if home is not None:
        away = position_d - np.asarray(home, dtype=float)
        u = away / np.linalg.norm(away)
    else:
        u = f.residual / f.distance
    go = f.distance if feedforward is not None else _to_go(position_d, home, f.distance)
    return Command(q_cmd, _velocity(go, u, gain, v_max, margin, feedforward), VEHICLE,
                   f.residual, u)


# the reachable ball around the default home (the reach unit's ``home``): inside it the arm is
# sure to take over, so the vehicle slows down only as the target nears it
HOME_RADIUS = 0.2


def _to_go(position_d, home, residual: float) -> float:
    """How far the target still has to travel, for the speed of the request: the residual, or
    with a home its distance from the home's reachable ball, whichever is larger."""
    if home is None:
        return residual
    return max(residual, float(np.linalg.norm(np.asarray(position_d) - home)) - HOME_RADIUS)
