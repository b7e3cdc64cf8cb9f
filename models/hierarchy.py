"""The hierarchical end-effector command of the paper's Fig. 6 (section III-A), a pure function.

Given a desired end-effector pose in the vehicle frame and the arm's joints:

1. where the analytic position IK has a solution within the limits, command the one nearest to
   the present joints, with the wrist roll turning the gripper toward the desired orientation
   (branch ``ARM``): the arm, the more precise system, does it alone;
2. otherwise turn the wrist roll straight to the desired orientation, hold the arm at the
   nearest reachable configuration (the CasADi feasibility NLP, warm-started at the present
   joints), and request a body velocity toward the target from the residual (branch
   ``VEHICLE``): the vehicle covers what the arm cannot. The request aims ``margin`` beyond the
   boundary of the workspace, so that the target ends inside the arm's reach rather than on its
   edge, and is saturated at ``v_max``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arm5e import ARM5E, Feasibility, ik_position, nearest, wrist_roll

ARM, VEHICLE = 0, 1


@dataclass
class Command:
    """Joint commands (4,), body velocity request [u, v, w, r] (4,), the branch taken, and the
    residual target - FK(q_cmd) (3,, vehicle frame) of the position."""

    q_cmd: np.ndarray
    nu_request: np.ndarray
    branch: int
    residual: np.ndarray


def hierarchical_command(p: ARM5E, feasibility: Feasibility, position_d, R_d, q,
                         gain: float = 0.5, v_max: float = 0.15,
                         margin: float = 0.05) -> Command:
    """The command for the desired grasp-point position ``position_d`` (3,) and orientation
    ``R_d`` (3, 3), both in the vehicle frame, from the joints ``q`` (4,).

    gain (1/s), v_max (m/s) and margin (m) shape the vehicle's velocity request.
    """
    q = np.asarray(q, dtype=float)
    x_d = np.asarray(R_d, dtype=float)[:, 0]
    sol = nearest(ik_position(p, position_d), q)
    if sol is not None:
        q_cmd = np.array([*sol, wrist_roll(p, sol, x_d)])
        return Command(q_cmd, np.zeros(4), ARM, np.zeros(3))
    f = feasibility(position_d, q)
    q_cmd = f.q.copy()
    q_cmd[3] = wrist_roll(p, q_cmd[:3], x_d)
    if f.reachable:  # on the workspace's edge, within the NLP's tolerance: the arm does it
        return Command(q_cmd, np.zeros(4), ARM, f.residual)
    d = f.distance
    v = gain * (d + margin) * f.residual / d
    speed = float(np.linalg.norm(v))
    if speed > v_max:
        v *= v_max / speed
    return Command(q_cmd, np.array([v[0], v[1], v[2], 0.0]), VEHICLE, f.residual)


__all__ = ["ARM", "VEHICLE", "Command", "hierarchical_command"]
