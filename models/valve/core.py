"""Core of the valve unit: the 3-D scene (the vehicle's and the arm's truth, the panel) mapped
onto the valve's plane, stepped in :class:`models.lib.valve.ValvePhysics`, and its reaction
mapped back to a wrench on the vehicle. Plain numpy and pymunk, no FMI."""
from __future__ import annotations

import math

import numpy as np

from ..lib import valve_task
from ..lib.valve import Valve, ValvePhysics, half_gap


class ValveCore:
    """See the unit's docstring (:mod:`models.valve`)."""

    def __init__(self, params):
        self.centres = np.asarray(params["valve_centres"], dtype=float).reshape(4, 3)
        self.v = Valve.from_params(params)
        self.jaws = valve_task.Jaws.from_params(params)
        self.slip_angle = float(params["slip_angle"])
        self.turned_tol = float(params["turned_tolerance"])
        self.noise = np.asarray(params["force_sigma"], dtype=float)
        self.bias_sigma = np.asarray(params["force_bias_sigma"], dtype=float)
        self.sensing = bool(params["grip_sensing"])
        self.threshold = float(params["grip_threshold"])
        self.seed = int(params["seed"])
        self.sensors = bool(np.any(self.noise > 0) or np.any(self.bias_sigma > 0))

    def _plane(self, inputs):
        """The gripper in the valve's plane: its point (2,), the angle of its y axis, how far
        it is off the bar's plane along the stem, the tilt of its approach axis from the
        stem's, and its point in the world (3,)."""
        T_WV0 = self.T_WV0
        T_WG = valve_task.grasp_in_world(inputs["eta"], inputs["x_be"])
        T = valve_task.relative(T_WV0, T_WG)
        p = T[:3, 3]
        phi = math.atan2(float(T[2, 1]), float(T[1, 1]))
        tilt = math.acos(max(-1.0, min(1.0, float(T[0, 0]))))
        return (float(p[1]), float(p[2])), phi, float(p[0]), tilt, T_WG[:3, 3]

    def _scene(self, inputs):
        """The valve's frame and the handle's start angle from the inputs; the physics
        (re)built from them. A master need not have propagated the panel's outputs when it
        resets this unit, so they are read again at the first step."""
        self.valve = min(4, max(1, int(inputs["task_valve"])))
        self.centre = self.centres[self.valve - 1]
        self.panel_pose = np.array(inputs["panel_pose"], dtype=float)
        self.T_WV0 = valve_task.valve_transform(self.panel_pose, self.centre, 0.0)
        self.start = float(np.asarray(inputs["handle_angle_start"], float)[self.valve - 1])
        self.physics = ValvePhysics(self.v, self.jaws, self.start)

    def _in_plane(self) -> bool:
        """The grasp point within half the jaws' depth of the bar's plane, the approach axis
        within approach_tolerance of the stem's."""
        return abs(self.depth) <= self.jaws.jaw_depth / 2 and \
            self.tilt <= self.jaws.approach_tolerance

    def reset(self, start, inputs):
        self._scene(inputs)
        self.rng = np.random.default_rng([53, self.seed])
        # the force sensing's biases: the jaw force's (one per jaw) and the wrist torque's
        self.bias = self.rng.normal(0.0, 1.0, 3) * self.bias_sigma[[0, 0, 1]] \
            if self.sensors else np.zeros(3)
        self.closed = False
        self.fresh = True
        self.grip = self.slip = False
        self.slips = 0
        self.rel0 = 0.0
        self.force = self.torque_w = np.zeros(3)
        self.max_force = self.max_torque = 0.0
        p, phi, depth, tilt, _ = self._plane(inputs)
        self.depth, self.tilt = depth, tilt
        self.result = {"contact": (0.0, 0.0), "bar_torque": 0.0, "both": False}
        return self._outputs(inputs)

    def step(self, t, dt, inputs):
        if self.fresh:
            self.fresh = False
            if self.valve != int(inputs["task_valve"]) or self.start != float(
                    np.asarray(inputs["handle_angle_start"], float)[self.valve - 1]):
                self._scene(inputs)
        if not np.array_equal(inputs["panel_pose"], self.panel_pose):  # the panel moved
            self.panel_pose = np.array(inputs["panel_pose"], dtype=float)
            self.T_WV0 = valve_task.valve_transform(self.panel_pose, self.centre, 0.0)
        p, phi, depth, tilt, p_w = self._plane(inputs)
        self.depth, self.tilt = depth, tilt
        in_plane = self._in_plane()
        opening = float(inputs["gripper"])
        r = self.physics.step(dt, p, phi, half_gap(self.v, self.jaws, opening), in_plane)
        self.result = r
        self.max_force = max(self.max_force, max(r["contact"]))
        self.max_torque = max(self.max_torque, abs(r["bar_torque"]))
        R = self.T_WV0[:3, :3]
        f = R[:, 1] * r["force"][0] + R[:, 2] * r["force"][1]  # on the gripper, world
        tau = R[:, 0] * r["torque"]                             # about the grasp point
        self.force = f
        e = inputs["eta"]
        rx, ry, rz = p_w[0] - e[0], p_w[1] - e[1], p_w[2] - e[2]  # r x f, by hand (3-vectors)
        self.torque_w = np.array([ry * f[2] - rz * f[1], rz * f[0] - rx * f[2],
                                  rx * f[1] - ry * f[0]]) + tau
        closed = self.closed = opening < self.jaws.jaw_grip_angle
        grip = bool(r["both"]) and closed and in_plane
        rel = valve_task.bar_angle(phi - self.physics.angle)
        slip = False
        if grip and not self.grip:
            self.rel0 = rel
        elif grip:
            slip = abs(valve_task.bar_angle(rel - self.rel0)) > self.slip_angle
        elif self.grip and closed:  # the bar out of the closed jaws
            slip = True
        if slip and not self.slip:
            self.slips += 1
        self.grip, self.slip = grip, slip
        return self._outputs(inputs)

    def _outputs(self, inputs):
        ph, r = self.physics, self.result
        turn = np.zeros(4)
        turn[self.valve - 1] = ph.angle - self.start
        seen = float(inputs["seen_angle"])
        goal = self.v.direction * self.v.travel
        return {"seen_error_deg": math.degrees(abs(valve_task.bar_angle(seen - ph.angle))),
                "turned": abs(turn[self.valve - 1] - goal) <= self.turned_tol,
                "handle_angle": ph.angle, "handle_rate": ph.rate, "handle_turn": turn,
                "turned_deg": math.degrees(ph.angle - self.start),
                "contact_force": max(r["contact"]), "contact_torque": r["bar_torque"],
                "jaw_forces": np.array(r["contact"]), "jaws_on": ph.solid,
                "max_contact_force": self.max_force, "max_contact_torque": self.max_torque,
                "grip": self.grip, "slip": self.slip, "slips": self.slips,
                "in_plane": self._in_plane(),
                "depth": self.depth, "tilt": self.tilt,
                "reaction_force": self.force, "reaction_torque": self.torque_w,
                "wrist_slip": ph.slip,
                **self._sensed(r)}

    def _sensed(self, r) -> dict:
        """What the arm measures: the jaws' forces and the wrist's torque with their biases
        and noise, and the grip inferred from them (or the truth's, all of it off)."""
        if not self.sensors and not self.sensing:
            return {"sensed_force": max(r["contact"]), "sensed_torque": r["bar_torque"],
                    "sensed_jaws": np.array(r["contact"], dtype=float),
                    "sensed_grip": self.grip}
        n = self.rng.normal(0.0, 1.0, 3) * self.noise[[0, 0, 1]] if self.sensors \
            else np.zeros(3)
        jaws = np.asarray(r["contact"], float) + self.bias[:2] + n[:2]
        grip = bool(self.closed and np.all(jaws > self.threshold)) if self.sensing \
            else self.grip
        return {"sensed_force": float(jaws.max()), "sensed_jaws": jaws,
                "sensed_torque": float(r["bar_torque"] + self.bias[2] + n[2]),
                "sensed_grip": grip}
