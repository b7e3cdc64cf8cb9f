"""Core of the arm unit: joint servos and gripper; in the realistic world its links' loads on the
vehicle and its contacts with the panel. Plain numpy, no FMI."""
from __future__ import annotations

import math

import numpy as np

from ..lib import arm5e, valve_task
from ..lib.arm_loads import ArmLoads, LinkChain, Links
from ..lib.contact import Contact, PanelContacts, robot_capsules, wrench_about
from ..lib.gnc import Rzyx


OPEN_MARGIN = 0.05  # rad: the jaws this near fully open are open (not yet closing)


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
        # the realistic world's collisions with the panel (models.lib.contact)
        self.jaws = valve_task.Jaws.from_params(params)
        self.contacts = PanelContacts(
            Contact(float(params["contact_stiffness"]), float(params["contact_damping"])),
            params["valve_centres"], self.jaws.bar_length, self.jaws.bar_radius) \
            if params["collisions"] else None
        self.radii = np.asarray(params["link_radius"], dtype=float)
        self.chain = LinkChain(p)
        self._ends = self._panel = self._closing = None  # kept while q, the panel, x_be stay
        self.task_bar = bool(params["task_bar_contact"])
        self.hit_force = float(params["bar_hit_force"])

    def _outputs(self, q_dot):
        if self._x_be is None or not np.array_equal(self.q, self._q_fk):
            # forward kinematics only when the joints moved (an arm at rest costs nothing)
            self._q_fk = self.q.copy()
            self._x_be = arm5e.grasp_pose(self.p, self.q)
        return {"q": self.q.copy(), "q_dot": q_dot, "gripper": self.jaw, "x_be": self._x_be,
                "base_wrench": self._zero[0], "joint_torque": self._zero[1],
                "contact_force": 0.0, "in_contact": False, "bar_hit": False}

    def _touching(self, out, inputs, eta, R, dt):
        """The outputs with the panel's contacts on the arm (their wrench into base_wrench):
        the links, the palm and the fingers as capsules in the world at the vehicle's true
        pose (``eta``, its rotation ``R``), against the face, the stems and the bars."""
        pts = eta[:3] + self._points() @ R.T
        pose = np.asarray(inputs["panel_pose"], float)
        if self._panel is None or not np.array_equal(self._panel[0], pose):
            self._panel = (pose.copy(), arm5e.pose_matrix(pose))
        T_WP = self._panel[1]
        if not self.contacts.near(pts, T_WP):
            out["bar_hit"] = self.hit
            return out
        if self._closing is None or self._closing[0] is not self._x_be:
            self._closing = (self._x_be, arm5e.pose_matrix(self._x_be)[:3, 2])
        closing = R @ self._closing[1]  # G's z: the jaws close along it
        caps = robot_capsules(pts, valve_task.half_gap(self.jaws, self.jaw), closing,
                              self.radii)
        skip = () if self.task_bar else (int(inputs["task_valve"]),)
        found = self.contacts.forces(caps, T_WP, np.asarray(inputs["handle_angle"], float),
                                     dt or 0.0, skip)
        out["base_wrench"] = out["base_wrench"] + wrench_about(eta[:3], found)
        forces = [float(np.linalg.norm(f)) for _, _, f, _ in found]
        out["contact_force"] = max(forces, default=0.0)
        out["in_contact"] = bool(found)
        if self.jaw >= self.p.jaw_max - OPEN_MARGIN and any(
                what.startswith("bar") and fn >= self.hit_force
                for (_, _, _, what), fn in zip(found, forces)):
            self.hit = True  # onto the bar with the jaws open: a failed grasp of its own
        out["bar_hit"] = self.hit
        return out

    def _points(self):
        """The arm's link points in the vehicle frame (6, 3) at q, with its joints' axes: once
        a step for the loads and the contacts."""
        if self._ends is None or not np.array_equal(self._ends[0], self.q):
            self._ends = (self.q.copy(), self.chain.ends(self.q))
        return self._ends[1][0]

    def _loaded(self, out, R, dt):
        """The outputs with the links' loads (``R``: the vehicle's true attitude)."""
        self._points()
        out["base_wrench"], self.tau = self.loads.update(self.q, R, dt, self._ends[1])
        out["joint_torque"] = self.tau
        return out

    def reset(self, start, inputs):
        self.q = np.clip(np.array(start["q"], dtype=float), self.lo, self.hi)
        self.jaw = min(max(float(start["gripper"]), self.p.jaw_min), self.p.jaw_max)
        self.hit = False
        return self._loads_and_contacts(np.zeros(4), inputs, None)

    def _loads_and_contacts(self, q_dot, inputs, dt):
        out = self._outputs(q_dot)
        if self.loads is None and self.contacts is None:
            return out
        eta = np.asarray(inputs["eta"], float)
        R = Rzyx(*eta[3:])  # the vehicle's true attitude, once for both
        if self.loads is not None:
            out = self._loaded(out, R, dt)
        if self.contacts is not None:
            out = self._touching(out, inputs, eta, R, dt)
        return out

    def step(self, t, dt, inputs):
        q_c = np.clip(inputs["q_cmd"], self.lo, self.hi)
        dq = (q_c - self.q) * -math.expm1(-dt / self.p.servo_time_constant)
        dq = np.clip(dq, -self.rate * dt, self.rate * dt)
        if self.loads is not None:  # a geared joint over its torque limit stalls
            dq[np.abs(self.tau) > self.tau_max] = 0.0
        self.q = np.clip(self.q + dq, self.lo, self.hi)
        j_c = min(max(float(inputs["gripper_cmd"]), self.p.jaw_min), self.p.jaw_max)
        self.jaw += max(-self.jaw_rate * dt, min(self.jaw_rate * dt, j_c - self.jaw))
        return self._loads_and_contacts(dq / dt, inputs, dt)
