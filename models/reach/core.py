"""Core of the reach unit: the hierarchical command (models.lib.hierarchy) on a world-frame
target."""
from __future__ import annotations

import numpy as np

from ..framework.shipped import shipped  # an FMU ships the compiled solver beside this file
from ..lib import arm5e
from ..lib.gnc import Rzyx, ssa
from ..lib.hierarchy import ARM, hierarchical_command

MODE_VELOCITY, MODE_POSITION = 1, 2  # the autopilot's modes


class ReachCore:
    """Brings the grasp point to ``ee_target`` (world frame): the arm alone where it can; the
    vehicle under velocity control toward the target where it cannot, then holding station
    (the pose where the arm took over) while the arm finishes. With ``centre_gain`` > 0 the
    pose held moves on at centre_gain (target - centre), at most ``centre_speed``, in the
    vehicle's horizontal frame, so that the target drifts to the middle of the arm's joint
    ranges instead of staying where it entered the workspace, on its edge (where the smallest
    drift of the vehicle throws the command back to the vehicle branch and the arm jumps); and
    the vehicle turns toward the target's heading (at most ``centre_rate``), on either branch,
    so that the arm, centred, approaches along the target's axis."""

    def __init__(self, params):
        self.p = arm5e.ARM5E.from_params(params)
        self.gain = float(params["gain"])
        self.v_max = float(params["v_max"])
        self.margin = float(params["margin"])
        self.home = np.asarray(params["home"], dtype=float)
        self.centre = np.asarray(params["centre"], dtype=float)
        self.centre_gain = float(params["centre_gain"])
        self.centre_speed = float(params["centre_speed"])
        self.centre_rate = float(params["centre_rate"])
        self.roll_headroom = float(params["roll_headroom"])
        if self.gain <= 0 or self.v_max <= 0 or self.margin < 0:
            raise ValueError("gain and v_max must be > 0, margin >= 0")
        self.feasibility = arm5e.Feasibility(self.p, shipped_dir=shipped(__file__))

    def reset(self, start, inputs):
        self.branch = None
        self.last = None
        self.eta_d = np.zeros(4)
        return self._command(inputs)

    def _turn(self, target, heading: float) -> float:
        """The yaw rate that turns the vehicle toward the target's own heading (its yaw in the
        world), at centre_gain, at most centre_rate: with the arm centred the grasp frame has
        the vehicle's orientation, so the target's approach axis is then the vehicle's."""
        r = self.centre_gain * ssa(float(target[5]) - heading)
        return max(-self.centre_rate, min(self.centre_rate, r))

    def step(self, t, dt, inputs):
        return self._command(inputs, dt)

    def _command(self, inputs, dt: float = 0.0):
        eta = np.asarray(inputs["eta"], dtype=float)
        q = np.asarray(inputs["q"], dtype=float)
        target = np.asarray(inputs["ee_target"], dtype=float)
        R = Rzyx(eta[3], eta[4], eta[5])
        pos_b = R.T @ (target[:3] - eta[:3])
        ff = R.T @ np.asarray(inputs["ee_velocity"], dtype=float)
        R_db = R.T @ Rzyx(target[3], target[4], target[5]) @ arm5e.R_4G.T  # grasp frame to DH 4
        cmd = hierarchical_command(self.p, self.feasibility, pos_b, R_db, q,
                                   gain=self.gain, v_max=self.v_max, margin=self.margin,
                                   previous=self.last, home=self.home, feedforward=ff,
                                   roll_ref=float(inputs["roll_ref"])
                                   if bool(inputs["roll_ref_on"]) else None,
                                   roll_headroom=self.roll_headroom)
        self.last = cmd
        if cmd.branch == ARM:
            if self.branch != ARM:  # the arm takes over: hold the vehicle where it is
                self.eta_d = np.array([eta[0], eta[1], eta[2], eta[5]])
            elif self.centre_gain > 0 and dt > 0:  # ... and bring the target to the centre
                v = self.centre_gain * (pos_b - self.centre)
                speed = float(np.linalg.norm(v))
                if speed > self.centre_speed:
                    v *= self.centre_speed / speed
                self.eta_d[:3] += Rzyx(0.0, 0.0, self.eta_d[3]) @ v * dt
                self.eta_d[3] = ssa(self.eta_d[3] + self._turn(target, self.eta_d[3]) * dt)
            mode = MODE_POSITION
        else:
            mode = MODE_VELOCITY
            if self.centre_gain > 0:  # turning toward the target's heading as it goes
                cmd.nu_request[3] = self._turn(target, eta[5])
        self.branch = cmd.branch
        ee_world = eta[:3] + R @ arm5e.fk(self.p, q)[:3, 3]
        return {"q_cmd": cmd.q_cmd, "nu_d": cmd.nu_request, "eta_d": self.eta_d.copy(),
                "mode": mode, "branch": cmd.branch,
                "ee_error": float(np.linalg.norm(ee_world - target[:3])),
                "residual": cmd.residual}
