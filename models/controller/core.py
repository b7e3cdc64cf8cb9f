"""Core of the controller unit: teleoperation through the Fig. 6 command, and the DMP's
reproduction of the grasp approach with the grasp itself. Plain numpy, no FMI."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..lib import task
from ..lib.arm5e import pose_matrix, pose_vector
from ..lib.dmp import DMP

TELEOP, AUTONOMOUS = 0, 1
APPROACH, CLOSING, HOLDING, FAILED = 0, 1, 2, 3
DEFAULT_SKILL = Path(__file__).resolve().parent / "skill.json"
PACE_DT = 0.1  # s: the step of the open-loop path that gives the feed-forward's pace


def load_skill(path: str) -> DMP:
    """The skill file at ``path`` ("" for the default one shipped with the unit)."""
    file = Path(path) if path else DEFAULT_SKILL
    try:
        text = file.read_text()
    except OSError as e:
        raise ValueError(f"controller: cannot read the skill file {file}: "
                         f"{e.strerror or e}") from None
    try:
        dmp = DMP.loads(text)
    except (ValueError, KeyError, TypeError) as e:
        raise ValueError(f"controller: {file} is not a skill file ({e})") from None
    if dmp.dim != 6:
        raise ValueError(f"controller: {file} is a {dmp.dim}-D skill; the grasp approach is "
                         "6-D (x, y, z, roll, pitch, yaw in the valve frame)")
    return dmp


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


class ControllerCore:
    """See the unit's docstring (:mod:`models.controller`)."""

    def __init__(self, params):
        self.mode = int(params["mode"])
        self.valve = int(params["valve"])
        if self.mode not in (TELEOP, AUTONOMOUS) or not 1 <= self.valve <= 4:
            raise ValueError("controller: mode must be 0 (teleoperation) or 1 (autonomous), "
                             "valve 1 to 4")
        self.centre = np.asarray(params["valve_centres"], dtype=float).reshape(4, 3)[
            self.valve - 1]
        self.dmp = load_skill(str(params["skill"])) if self.mode == AUTONOMOUS else None
        self.phase_stop = float(params["phase_stop"])
        self.tol = float(params["grasp_tolerance"])
        self.roll_tol = float(params["grasp_roll_tolerance"])
        self.speed_tol = float(params["grasp_speed"])
        self.approach_tol = float(params["grasp_approach_tolerance"])
        self.timeout = float(params["timeout"])
        self.close_time = float(params["close_time"])
        self.leash = float(params["leash"])
        self.search_after = float(params["search_after"])
        self.search_speed, self.search_distance = (float(params["search_speed"]),
                                                   float(params["search_distance"]))
        self.velocity = "measured" if int(params["measured_velocity"]) else "skill"
        self.jaw_open, self.jaw_closed = (float(v) for v in params["jaw_command"])
        if self.dmp is not None:  # the exact step at the paper's 10 Hz, once (any other
            self.dmp.tabulate(PACE_DT, self.dmp.duration_ + self.timeout)  # tick: solved)

    # ------------------------------------------------------------------ frames
    def _valve(self, inputs) -> np.ndarray:
        angle = float(inputs["handle_angle"][self.valve - 1])
        return task.valve_transform(inputs["panel_pose"], self.centre, angle)

    def _measure(self, inputs, T_WV):
        """The grasp frame in the valve frame, its roll brought modulo pi near the bar's."""
        T_WG = task.grasp_in_world(inputs["eta"], inputs["x_be"])
        x = task.relative_pose(T_WV, T_WG)
        x[3] = task.bar_angle(x[3])
        return x, T_WG

    # ------------------------------------------------------------------ FMI-facing
    def reset(self, start, inputs):
        T_WV = self._valve(inputs)
        x, T_WG = self._measure(inputs, T_WV)
        self.started = False
        if bool(inputs["panel_known"]):
            self._start(x)
        else:
            self.t_phase, self.x_prev, self.xd = 0.0, x, np.zeros(6)
        self.state = APPROACH
        self.closed_at = None
        self.close_output = 0.0
        self.desired = x.copy()
        self.target = T_WG  # teleoperation: the target, kept in the world
        self.unknown_for = 0.0
        self.search_from = None
        self.velocity_w = np.zeros(3)
        self.gripper = self.jaw_open
        return self._outputs(x, T_WV, 0.0)

    def _start(self, x):
        """The reproduction starts from the measured pose x: the phase at 0, and the skill's
        open-loop path from here (its pace)."""
        self.started = True
        self.t_phase = 0.0
        self.x_prev = x
        self.xd = np.zeros(6)
        if self.dmp is not None:
            self.nominal_t, path = self.dmp.rollout(x, dt=PACE_DT,
                                                    duration=self.dmp.duration_ + self.timeout)
            self.nominal_v = np.gradient(path[:, :3], PACE_DT, axis=0)

    def step(self, t, dt, inputs):
        T_WV = self._valve(inputs)
        x, T_WG = self._measure(inputs, T_WV)
        if not bool(inputs["panel_known"]):  # nothing to go by yet: hold, then search
            self.unknown_for += dt
            self.target, self.velocity_w = self._search(inputs, T_WG), np.zeros(3)
            self.x_prev = x
            return self._outputs(x, T_WV, t + dt)
        if not self.started:
            self._start(x)
        if self.mode == TELEOP:
            self._teleop(dt, inputs, T_WG)
            self.desired = task.relative_pose(T_WV, self.target)
        else:
            self._reproduce(t, dt, x, T_WV)
        self.x_prev = x
        return self._outputs(x, T_WV, t + dt)

    def _search(self, inputs, T_WG) -> np.ndarray:
        """Before the panel is known: hold the grasp frame where it is for ``search_after``
        seconds, then move it ahead along the vehicle's heading (level) at ``search_speed``,
        at most ``search_distance``, so that a start too far for the detector closes in on
        the panel ahead (autonomous mode only: a pilot flies the teleoperation)."""
        if self.mode != AUTONOMOUS or self.started or self.search_distance <= 0 \
                or self.unknown_for <= self.search_after:
            self.search_from = None
            return T_WG
        if self.search_from is None:
            yaw = float(np.asarray(inputs["eta"], float)[5])
            self.search_from = (T_WG.copy(), np.array([math.cos(yaw), math.sin(yaw), 0.0]),
                                self.unknown_for)
        T0, ahead, t0 = self.search_from
        T = T0.copy()
        T[:3, 3] += ahead * min(self.search_distance,
                                self.search_speed * (self.unknown_for - t0))
        return T

    def _teleop(self, dt, inputs, T_WG):
        j = np.asarray(inputs["joystick"], dtype=float)
        R_WB = pose_matrix(inputs["eta"])[:3, :3]
        T = self.target.copy()
        self.velocity_w = R_WB @ j[:3]
        T[:3, 3] += self.velocity_w * dt
        off = T[:3, 3] - T_WG[:3, 3]
        d = float(np.linalg.norm(off))
        if d > self.leash:  # the target stays within the leash of the grasp point
            T[:3, 3] = T_WG[:3, 3] + off * (self.leash / d)
        a = float(j[3]) * dt  # wrist roll about the grasp frame's approach axis
        c, s = math.cos(a), math.sin(a)
        T[:3, :3] = T[:3, :3] @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        self.target = T
        if float(inputs["grip"]) > 0.5 and self.state == APPROACH:
            self.state, self.gripper = CLOSING, self.jaw_closed

    def _reproduce(self, t, dt, x, T_WV):
        dmp = self.dmp
        if self.velocity == "measured":
            d = x - self.x_prev
            d[3:] = _wrap(d[3:])
            xd = d / dt
        else:  # the skill's own velocity, from its last step
            xd = self.xd
        if self.state != FAILED:  # the skill goes on pulling toward its goal while closing
            rate = 1.0
            if self.phase_stop > 0:  # Ijspeert et al. 2013: the phase waits for the pose
                err = float(np.sum((x[:3] - self.desired[:3]) ** 2))
                rate = 1.0 / (1.0 + self.phase_stop * err)
            nxt, self.xd = dmp.step(self.t_phase, x, xd, dt)
            self.t_phase += rate * dt
            self.desired = nxt
            self.velocity_w = T_WV[:3, :3] @ self._pace(self.t_phase)
        else:
            self.velocity_w = np.zeros(3)
        if self.state == APPROACH:
            g = task.grasp_geometry(pose_matrix(x))
            if g["distance"] < self.tol and g["roll"] < self.roll_tol and \
                    g["approach"] < self.approach_tol and \
                    float(np.linalg.norm(self._measured_speed(x, dt))) < self.speed_tol:
                self.state, self.gripper = CLOSING, self.jaw_closed
            elif self.t_phase > dmp.duration_ + self.timeout:
                self.state = FAILED
        # the arm is underactuated: the position fixes the approach axis, the wrist only the
        # roll; so the target keeps the measured pitch, asks for the desired roll, and for the
        # desired yaw, which only the vehicle's heading can give (the reach unit turns it)
        self.target = T_WV @ pose_matrix([*self.desired[:4], x[4], self.desired[5]])

    def _measured_speed(self, x, dt: float) -> np.ndarray:
        """The grasp point's velocity (valve frame) over the last tick, by difference."""
        return (x[:3] - self.x_prev[:3]) / dt

    def _pace(self, t: float) -> np.ndarray:
        """The velocity (valve frame) of the skill's open-loop path from the start at time t:
        the pace for the reach unit's feed-forward. Not the velocity of the step from the
        measured pose: that one answers the measured pose with the stiffness (up to 65 1/s^2)
        and, fed forward to the vehicle, made the heave oscillate (4 cm, 1.4 s)."""
        return np.array([np.interp(t, self.nominal_t, self.nominal_v[:, j]) for j in range(3)])

    def _outputs(self, x, T_WV, t):
        if self.state == CLOSING:
            if self.closed_at is None:
                self.closed_at = t
                self.close_output = t
            elif t - self.closed_at >= self.close_time - 1e-9:
                self.state = HOLDING
        dur = self.dmp.duration_ if self.dmp is not None else 0.0
        # the skill's clock: it starts once the panel is known (and waits with phase stopping)
        mean = self.dmp.mean_at(self.t_phase) if self.dmp is not None and self.started \
            else None
        ref = float(np.linalg.norm(x[:3] - mean[:3])) if mean is not None else 0.0
        return {"ee_target": pose_vector(self.target), "ee_velocity": self.velocity_w,
                "gripper_cmd": self.gripper,
                "phase": math.exp(-self.dmp.alpha * self.t_phase) if self.dmp else 1.0,
                "phase_time": self.t_phase, "skill_duration": dur,
                "desired": self.desired.copy(), "measured": x.copy(),
                "grasp_state": self.state, "done": self.state in (HOLDING, FAILED),
                "valve_index": self.valve, "closed_at": self.close_output,
                "mean_demo_error": ref}
