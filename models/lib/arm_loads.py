"""The arm's loads on the vehicle (the realistic world, issue 29): each of the ARM5E's five
links (:func:`models.lib.arm5e.link_points`) as a cylinder with its mass, its buoyancy, the
water's drag on its motion and the inertia (its own and the water's it carries along) of its
acceleration, all of it passed through the joints to the vehicle as a wrench about the body
origin; the joints' static torques against their limits. The vehicle is trimmed (its foam and
ballast) for the arm in one configuration, ``trim_q``: what acts on it is the change from
there. Sources and figures: docs/model/realistic.md."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arm5e import ARM5E, chain, link_points, mount

GRAVITY = 9.81  # m/s^2
RHO = 1025.0    # kg/m^3, sea water (DESIGN 4.1)


@dataclass(frozen=True)
class Links:
    """The links' physical properties (five each: base to shoulder, upper arm, elbow, forearm,
    jaws)."""
    mass: tuple        # kg, in air
    radius: tuple      # m, the cylinders' radii (their lengths are the kinematics')
    drag_coefficient: float = 1.2   # a cylinder in cross-flow at these Reynolds numbers
    added_mass_coefficient: float = 1.0  # a cylinder in cross-flow: its displaced water


class ArmLoads:
    """The wrench the arm puts on the vehicle (world frame, about the body origin): gravity
    and buoyancy of each link at its centre, less the same at the trim configuration, plus the
    drag and the reaction of each link's motion relative to the vehicle (finite differences of
    its centre over the unit's steps)."""

    def __init__(self, p: ARM5E, links: Links, trim_q):
        self.p, self.links = p, links
        ends = link_points(p, trim_q)
        self.length = np.linalg.norm(np.diff(ends, axis=0), axis=1)
        r = np.asarray(links.radius, float)
        self.volume = math.pi * r ** 2 * self.length
        self.mass = np.asarray(links.mass, float)
        self.net = (self.mass - RHO * self.volume) * GRAVITY  # N, down, per link
        self.inertia = self.mass + links.added_mass_coefficient * RHO * self.volume
        self.area = 2.0 * r * self.length  # m^2, projected across the link
        self.trim_centres = self.centres(trim_q)
        self.prev = None  # (centres, their velocity) at the last step, body frame

    def centres(self, q) -> np.ndarray:
        ends = link_points(self.p, q)
        return 0.5 * (ends[1:] + ends[:-1])

    def wrench(self, q, R_WB, dt: float | None) -> np.ndarray:
        """(6,): force and moment on the vehicle, world frame, about its origin; ``dt`` None
        at the start (no motion yet)."""
        c = self.centres(q)
        down = np.array([0.0, 0.0, 1.0])
        F = np.zeros(3)
        M = np.zeros(3)
        v = np.zeros_like(c)
        a = np.zeros_like(c)
        if dt is not None and self.prev is not None:
            v = (c - self.prev[0]) / dt
            a = (v - self.prev[1]) / dt
        self.prev = (c, v)
        for i in range(5):
            # the foam cancels the net weight at the trim's centres (body-fixed points):
            # what is left is each weight's lever moved from there, turning with the vehicle
            w = R_WB @ (c[i] - self.trim_centres[i])
            f_g = self.net[i] * down
            # the drag of the link's motion, and the vehicle pushing its mass along
            vw, aw = R_WB @ v[i], R_WB @ a[i]
            f_m = -0.5 * RHO * self.links.drag_coefficient * self.area[i] * \
                np.linalg.norm(vw) * vw - self.inertia[i] * aw
            r = R_WB @ c[i]
            F += f_m
            M += np.cross(w, f_g) + np.cross(r, f_m)
        return np.concatenate([F, M])

    def joint_torques(self, q) -> np.ndarray:
        """The joints' static torques (4,) holding the links' net weight (a level vehicle):
        about each joint's axis, of the links beyond it."""
        frames = [np.array(T) for T in chain(self.p, [float(x) for x in q])]
        ends = link_points(self.p, q)
        c = 0.5 * (ends[1:] + ends[:-1])
        down = np.array([0.0, 0.0, 1.0])
        # joint j turns about the z axis of frame j-1 (the mount for the slew)
        from_mount = [np.array(mount(self.p))] + frames[:3]
        out = np.zeros(4)
        beyond = {0: range(0, 5), 1: range(1, 5), 2: range(2, 5), 3: range(3, 5)}
        for j in range(4):
            o, z = from_mount[j][:3, 3], from_mount[j][:3, 2]
            out[j] = sum(float(z @ np.cross(c[i] - o, self.net[i] * down)) for i in beyond[j])
        return out
