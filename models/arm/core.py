"""Core of the arm unit: joint servos and gripper, plain numpy, no FMI."""
from __future__ import annotations

import math

import numpy as np

from ..lib import arm5e
from ..lib.arm_loads import ArmLoads, Links
from ..lib.gnc import Rzyx


class ArmCore:
    """Each joint tracks its (clamped) command with a first-order response of time constant
    tau, its rate limited to rate_max: over a step dq = clip((q_c - q)(1 - exp(-dt/tau)),
    +-rate_max dt), exact while one of the two regimes holds for the whole step. The jaws move
    toward their command at the constant rate of a full stroke per jaw_stroke_time."""

    def __init__(self, params):
        self.p = p = arm5e.ARM5E.from_params(params)
        self.lo, self.hi = np.array(p.q_min), np.array(p.q_max)
        self.rate = np.array(p.rate_max)
        self.jaw_rate = (p.jaw_max - p.jaw_min) / p.jaw_stroke_time
        self._x_be = self._q_fk = None
        # the realistic world: the links' loads on the vehicle, the joints' torque limits
        self.loads = ArmLoads(p, Links(tuple(np.ravel(params["link_mass"])),
                                       tuple(np.ravel(params["link_radius"]))),
                              np.ravel(params["trim_q"])) if params["loads"] else None
        self.tau_max = np.asarray(params["joint_torque_max"], dtype=float)
        self._zero = np.zeros(6), np.zeros(4)

    def _outputs(self, q_dot):
        if self._x_be is None or not np.array_equal(self.q, self._q_fk):
            # forward kinematics only when the joints moved (an arm at rest costs nothing)
            self._q_fk = self.q.copy()
            self._x_be = arm5e.grasp_pose(self.p, self.q)
        return {"q": self.q.copy(), "q_dot": q_dot, "gripper": self.jaw, "x_be": self._x_be,
                "base_wrench": self._zero[0], "joint_torque": self._zero[1]}

    def _loaded(self, out, inputs, dt):
        """The outputs with the links' loads (the vehicle's true attitude from ``eta``)."""
        R = Rzyx(*np.asarray(inputs["eta"], float)[3:])
        out["base_wrench"], self.tau = self.loads.update(self.q, R, dt)
        out["joint_torque"] = self.tau
        return out

    def reset(self, start, inputs):
        self.q = np.clip(np.array(start["q"], dtype=float), self.lo, self.hi)
        self.jaw = min(max(float(start["gripper"]), self.p.jaw_min), self.p.jaw_max)
        if self.loads is None:
            return self._outputs(np.zeros(4))
        return self._loaded(self._outputs(np.zeros(4)), inputs, None)

    def step(self, t, dt, inputs):
        q_c = np.clip(inputs["q_cmd"], self.lo, self.hi)
        dq = (q_c - self.q) * -math.expm1(-dt / self.p.servo_time_constant)
        dq = np.clip(dq, -self.rate * dt, self.rate * dt)
        if self.loads is not None:  # a geared joint over its torque limit stalls
            dq[np.abs(self.tau) > self.tau_max] = 0.0
        self.q = np.clip(self.q + dq, self.lo, self.hi)
        j_c = min(max(float(inputs["gripper_cmd"]), self.p.jaw_min), self.p.jaw_max)
        self.jaw += max(-self.jaw_rate * dt, min(self.jaw_rate * dt, j_c - self.jaw))
        if self.loads is None:
            return self._outputs(dq / dt)
        return self._loaded(self._outputs(dq / dt), inputs, dt)
