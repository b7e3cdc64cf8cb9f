"""Core of the pilot unit: a synthetic pilot on the joystick, deterministic given its seed."""
from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from ..lib import valve_task
from ..lib.arm5e import pose_matrix


class Leg(IntEnum):
    """The pilot's leg: its ``leg`` output is the integer (the traces record it)."""
    TO_VIA = 0       # to the via point, at the cruise speed
    TO_PREGRASP = 1  # to the pre-grasp point in front of the handle, at the cruise speed
    TO_HANDLE = 2    # onto the handle, at most final_speed, the wrist rolling to the bar
    CLOSING = 3      # at rest on the handle, the jaws closing for close_time
    DONE = 4         # the jaws closed


FLYING = (Leg.TO_VIA, Leg.TO_PREGRASP, Leg.TO_HANDLE)  # the legs toward a point
# a leg at the cruise speed ends within switch_distance of its point: the leg after it
NEXT_LEG = {Leg.TO_VIA: Leg.TO_PREGRASP, Leg.TO_PREGRASP: Leg.TO_HANDLE}


class PilotCore:
    """Flies the grasp point through a via point and a pre-grasp point in front of the handle
    to the handle, aligns the wrist roll with the bar, and closes the jaws at rest on it.

    The style is drawn from ``seed`` at reset: cruise speed, the pre-grasp stand-off, the via
    point (part of the way to the pre-grasp point, off the straight line by up to ``detour``),
    the hesitations (when and how long the stick is let go) and the tremor's frequency and
    phase. Each tick the pilot looks at the grasp frame in the valve frame (truth: the pilot
    sees the scene), asks for a speed toward the leg's end that slows down near it (``gain``
    times the distance, at most the leg's speed), adds the tremor (a displacement of
    ``tremor_amplitude`` at the drawn frequency, along a drawn direction, given as the rate
    that moves the target by it) and sends that in the vehicle frame.
    """

    def __init__(self, params):
        self.seed = int(params["seed"])
        g = lambda k: np.asarray(params[k], dtype=float)  # noqa: E731
        self.speed, self.pregrasp, self.pause = g("speed"), g("pregrasp"), g("pause")
        self.tremor_f = g("tremor_frequency")
        self.detour = float(params["detour"])
        self.hesitations = int(params["hesitations"])
        self.tremor_a = float(params["tremor_amplitude"])
        self.final_speed = float(params["final_speed"])
        self.gain = float(params["gain"])
        self.roll_rate = float(params["roll_rate"])
        self.switch = float(params["switch_distance"])
        self.close_distance = float(params["close_distance"])
        self.close_roll = float(params["close_roll"])
        self.close_time = float(params["close_time"])

    def _pose(self, inputs):
        k = min(max(int(inputs["valve"]), 1), 4) - 1
        T_WV = pose_matrix(np.asarray(inputs["valve_pose"])[6 * k:6 * k + 6])
        T_WG = valve_task.grasp_in_world(inputs["eta"], inputs["x_be"])
        return T_WV, valve_task.relative(T_WV, T_WG)

    def reset(self, start, inputs):
        rng = np.random.default_rng([int(self.seed), 31])
        _, T_VG = self._pose(inputs)
        p0 = T_VG[:3, 3]
        self.v = rng.uniform(*self.speed)
        pre = np.array([-rng.uniform(*self.pregrasp), 0.0, 0.0])
        u = rng.uniform(0.35, 0.65)
        r, a = self.detour * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
        via = p0 + u * (pre - p0) + np.array([0.0, r * math.cos(a), r * math.sin(a)])
        self.points = {Leg.TO_VIA: via, Leg.TO_PREGRASP: pre, Leg.TO_HANDLE: np.zeros(3)}
        length = np.linalg.norm(via - p0) + np.linalg.norm(pre - via) + np.linalg.norm(pre)
        n = int(rng.integers(0, self.hesitations + 1))
        self.pauses = sorted((rng.uniform(0.1, 0.8) * length / self.v, rng.uniform(*self.pause))
                             for _ in range(n))
        self.f = rng.uniform(*self.tremor_f)
        self.phi = rng.uniform(0, 2 * math.pi)
        d = rng.normal(size=3)
        self.tremor_dir = d / np.linalg.norm(d)
        self.leg = Leg.TO_VIA
        self.closed_at = None
        self.p_prev = p0
        return {"joystick": np.zeros(4), "grip": 0.0, "leg": int(self.leg), "done": False}

    def _tremor(self, t):
        return self.tremor_a * math.sin(2 * math.pi * self.f * t + self.phi) * self.tremor_dir

    def step(self, t, dt, inputs):
        T_WV, T_VG = self._pose(inputs)
        p = T_VG[:3, 3]
        speed = float(np.linalg.norm(p - self.p_prev)) / dt
        self.p_prev = p
        roll = valve_task.bar_angle(math.atan2(T_VG[2, 1], T_VG[1, 1]))  # G's y axis about V's x
        v = np.zeros(3)
        # toward the leg's point; on the step a leg ends, at the speed of the next
        if self.leg in FLYING:
            goal = self.points[self.leg]
            e = goal - p
            dist = float(np.linalg.norm(e))
            if self.leg in NEXT_LEG and dist < self.switch:
                self.leg = NEXT_LEG[self.leg]
            elif self.leg == Leg.TO_HANDLE and dist < self.close_distance and \
                    abs(roll) < self.close_roll and speed < 0.5 * self.final_speed:
                self.leg, self.closed_at = Leg.CLOSING, t
            limit = self.v if self.leg in NEXT_LEG else self.final_speed  # cruise, or final
            if self.leg in FLYING and dist > 0:
                v = e / dist * min(limit, self.gain * dist)
        elif self.leg == Leg.CLOSING and t - self.closed_at >= self.close_time - 1e-9:
            self.leg = Leg.DONE
        if any(t0 <= t < t0 + d for t0, d in self.pauses):
            v = np.zeros(3)  # the pilot hesitates: lets go of the stick
        R_BV = pose_matrix(inputs["eta"])[:3, :3].T @ T_WV[:3, :3]
        stick = R_BV @ v
        w = -math.copysign(min(self.roll_rate, self.gain * abs(roll)), roll) \
            if self.leg in FLYING else 0.0
        if self.leg in FLYING:  # the hand trembles until it lets go at the end
            stick = stick + (self._tremor(t + dt) - self._tremor(t)) / dt
        return {"joystick": np.array([*stick, w]),
                "grip": float(self.leg in (Leg.CLOSING, Leg.DONE)),
                "leg": int(self.leg), "done": self.leg == Leg.DONE}
