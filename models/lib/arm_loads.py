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

from .arm5e import ARM5E, JAW_LENGTH, mount

GRAVITY = 9.81  # m/s^2
RHO = 1025.0    # kg/m^3, sea water (DESIGN 4.1)


def _cross(a, b) -> np.ndarray:
    """Row-wise cross products of (n, 3) arrays (np.cross costs several times more here)."""
    return np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])


@dataclass(frozen=True)
class Links:
    """The links' physical properties (five each: base to shoulder, upper arm, elbow, forearm,
    jaws)."""
    mass: tuple        # kg, in air
    radius: tuple      # m, the cylinders' radii (their lengths are the kinematics')
    drag_coefficient: float = 1.2   # a cylinder in cross-flow at these Reynolds numbers
    added_mass_coefficient: float = 1.0  # a cylinder in cross-flow: its displaced water


class LinkChain:
    """The arm's link points from its joints, with numpy and the DH constants taken once (the
    reference is :func:`models.lib.arm5e.link_points`, by nested lists)."""

    def __init__(self, p: ARM5E):
        self.T_B0 = np.array(mount(p))
        self.dh = [(p.dh_a[i], math.cos(p.dh_alpha[i]), math.sin(p.dh_alpha[i]), p.dh_d[i],
                    p.dh_theta[i]) for i in range(4)]

    def ends(self, q):
        """(the links' ends (6, 3) as :func:`models.lib.arm5e.link_points`, the joints' axes'
        origins and directions (4, 3) each), vehicle frame."""
        T = self.T_B0
        origins, axes, pts = [T[:3, 3]], [T[:3, 2]], [T[:3, 3]]
        for i, (a, ca, sa, d, th) in enumerate(self.dh):
            ct, st = math.cos(q[i] + th), math.sin(q[i] + th)
            T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                              [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])
            pts.append(T[:3, 3])
            if i < 3:
                origins.append(T[:3, 3])
                axes.append(T[:3, 2])
        pts.insert(4, T[:3, 3] - JAW_LENGTH * T[:3, 2])
        return np.array(pts), np.array(origins), np.array(axes)


class ArmLoads:
    """The wrench the arm puts on the vehicle (world frame, about the body origin): gravity
    and buoyancy of each link at its centre, less the same at the trim configuration, plus the
    drag and the reaction of each link's motion relative to the vehicle (finite differences of
    its centre over the unit's steps); and the joints' static torques."""

    def __init__(self, p: ARM5E, links: Links, trim_q):
        self.p, self.links = p, links
        self.chain = LinkChain(p)
        self.ends = self.chain.ends
        ends = self.ends(trim_q)[0]
        self.length = np.linalg.norm(np.diff(ends, axis=0), axis=1)
        r = np.asarray(links.radius, float)
        self.volume = math.pi * r ** 2 * self.length
        self.mass = np.asarray(links.mass, float)
        self.net = (self.mass - RHO * self.volume) * GRAVITY  # N, down, per link
        self.inertia = self.mass + links.added_mass_coefficient * RHO * self.volume
        self.drag = 0.5 * RHO * links.drag_coefficient * 2.0 * r * self.length  # per |v| v
        self.trim_centres = self.centres(trim_q)
        self.prev = None  # (centres, their velocity) at the last step, body frame

    def centres(self, q) -> np.ndarray:
        e = self.ends(q)[0]
        return 0.5 * (e[1:] + e[:-1])

    def wrench(self, q, R_WB, dt: float | None) -> np.ndarray:
        """(6,): force and moment on the vehicle, world frame, about its origin; ``dt`` None
        at the start (no motion yet)."""
        return self.update(q, R_WB, dt)[0]

    def update(self, q, R_WB, dt: float | None, kinematics=None):
        """(the wrench (6,), the joints' static torques (4,)) at ``q``, from one pass of the
        kinematics (``kinematics``: :meth:`LinkChain.ends` at q, if already taken)."""
        ends, origins, axes = kinematics if kinematics is not None else self.ends(q)
        c = 0.5 * (ends[1:] + ends[:-1])
        if dt is not None and self.prev is not None:
            v = (c - self.prev[0]) / dt
            a = (v - self.prev[1]) / dt
        else:
            v = a = np.zeros_like(c)
        self.prev = (c, v)
        f_g = self.net                                     # (5,) N, down (world z)
        # the foam cancels the net weight at the trim's centres (body-fixed points): what is
        # left is each weight's lever moved from there, turning with the vehicle; r x (0, 0,
        # f) = (r_y f, -r_x f, 0)
        w = (c - self.trim_centres) @ R_WB.T
        M = np.array([w[:, 1] @ f_g, -(w[:, 0] @ f_g), 0.0])
        F = np.zeros(3)
        if dt is not None:
            # the drag of each link's motion, and the vehicle pushing its mass along
            vw, aw = v @ R_WB.T, a @ R_WB.T
            f_m = -(self.drag * np.sqrt((vw * vw).sum(axis=1)))[:, None] * vw \
                - self.inertia[:, None] * aw
            F = f_m.sum(axis=0)
            M = M + _cross(c @ R_WB.T, f_m).sum(axis=0)
        # joint j turns about the z axis of frame j - 1 and carries the links from j on (the
        # wrist roll's: the forearm and the jaws, on its axis); level vehicle, body frame
        mom = np.column_stack([c[:, 1] * f_g, -c[:, 0] * f_g, np.zeros(5)])
        s_mom = np.cumsum(mom[::-1], axis=0)[::-1][:4]
        s_f = np.cumsum(f_g[::-1])[::-1][:4]
        lever = s_mom - np.column_stack([origins[:, 1] * s_f, -origins[:, 0] * s_f,
                                         np.zeros(4)])
        tau = (axes * lever).sum(axis=1)
        return np.concatenate([F, M]), tau

    def joint_torques(self, q) -> np.ndarray:
        """The joints' static torques (4,) holding the links' net weight (a level vehicle):
        about each joint's axis, of the links beyond it."""
        prev = self.prev
        tau = self.update(q, np.eye(3), None)[1]
        self.prev = prev
        return tau
