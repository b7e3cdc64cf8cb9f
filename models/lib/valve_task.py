"""The valve task's geometry: the panel and valve frames, the grasp frame relative to a valve,
the truth judgement of a grasp, and the region the demonstrations and reproductions start in.

Frames (NED world, ZYX Euler angles, homogeneous 4 x 4 transforms T_AB = pose of B in A):
- panel frame P: origin at the panel's centre, x to the right as seen by a vehicle facing the
  panel, y up, z out of the face toward that vehicle (DESIGN 4.3's corners and valve centres);
- valve frame V: origin at a handle's centre, x along the approach (into the panel), z down,
  rolled about x by the handle angle; the T-bar lies along V's y axis;
- grasp frame G (:func:`models.lib.arm5e.grasp_frame`): x along the gripper's approach axis, z
  the axis the jaws close along. A grasp has G near V: the bar between the jaws, across them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import params as _params
from .arm5e import ARM5E, pose_matrix, pose_vector
from .gnc import euler_zyx

_ARM = ARM5E()  # the jaws' opening range

UDG = "udg_pandora udg_pandora_sim/config/visual_detector.yaml and valve meshes (DESIGN 4.3)"
_p = _params.sourced


def panel_rotation(heading: float) -> np.ndarray:
    """R_WP of a vertical panel faced from the heading ``heading`` (rad)."""
    c, s = math.cos(heading), math.sin(heading)
    right = np.array([-s, c, 0.0])      # the facing vehicle's y axis (starboard)
    up = np.array([0.0, 0.0, -1.0])     # NED: up is -z
    out = np.array([-c, -s, 0.0])       # toward the facing vehicle
    return np.column_stack([right, up, out])


# V at handle angle 0 in P: x into the panel (-z_P), y to the right (x_P), z down (-y_P)
R_PV = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])


def valve_transform(panel_pose, centre, handle_angle: float) -> np.ndarray:
    """T_WV of the valve at ``centre`` (panel frame, m) with its handle at ``handle_angle``, on
    the panel at ``panel_pose`` (6,): R_WV = R_WP R_PV Rx(angle)."""
    T_WP = pose_matrix(panel_pose)
    c, s = math.cos(handle_angle), math.sin(handle_angle)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    T = np.eye(4)
    T[:3, :3] = T_WP[:3, :3] @ R_PV @ Rx
    T[:3, 3] = T_WP[:3, :3] @ np.asarray(centre, dtype=float) + T_WP[:3, 3]
    return T


def panel_at_grasp(eta, x_be, centre) -> np.ndarray:
    """The panel pose (6,) that puts the valve at ``centre`` (panel frame), its handle at
    angle 0, exactly on the grasp frame of the vehicle at ``eta`` with the arm at ``x_be``: a
    grasp held from the start (the valve unit's tests and benchmark)."""
    T_WG = grasp_in_world(eta, x_be)
    R_WP = T_WG[:3, :3] @ R_PV.T
    return np.concatenate([T_WG[:3, 3] - R_WP @ np.asarray(centre, dtype=float),
                           euler_zyx(R_WP)])


def grasp_in_world(eta, x_be) -> np.ndarray:
    """T_WG from the vehicle pose eta (6,) and the arm's x_be (6,)."""
    return pose_matrix(eta) @ pose_matrix(x_be)


def relative(T_WA, T_WB) -> np.ndarray:
    """T_AB = T_WA^-1 T_WB, without forming the inverse (the shipped demonstrations are made
    with this arithmetic, bit for bit)."""
    R = T_WA[:3, :3]
    T = np.eye(4)
    T[:3, :3] = R.T @ T_WB[:3, :3]
    T[:3, 3] = R.T @ (T_WB[:3, 3] - T_WA[:3, 3])
    return T


def relative_pose(T_WA, T_WB) -> np.ndarray:
    """(x, y, z, roll, pitch, yaw) of B in A."""
    return pose_vector(relative(T_WA, T_WB))


def bar_angle(angle: float) -> float:
    """An angle of the symmetric T-bar, modulo pi, into [-pi/2, pi/2)."""
    return (angle + math.pi / 2) % math.pi - math.pi / 2


@dataclass(frozen=True)
class Jaws(_params.Sourced):
    """The gripper's jaws and the handle, for the truth judgement of a grasp."""

    jaw_half_opening: float = _p(0.035, "m", "half the jaws' opening, fully open, at the grasp "
                             "point", "chosen: the ARM5E's two-finger gripper opens about 7 cm")
    jaw_depth: float = _p(0.04, "m", "the jaws' depth along the approach axis",
                      "chosen: about the fingers' width")
    bar_radius: float = _p(0.0063, "m", "the T-bar's radius", UDG)
    bar_length: float = _p(0.10, "m", "the T-bar's length", UDG)
    roll_tolerance: float = _p(math.radians(10.0), "rad", "largest roll error (modulo pi) at "
                               "which the closing jaws still turn the bar into them",
                               "chosen")
    approach_tolerance: float = _p(math.radians(30.0), "rad", "largest angle between the "
                                   "gripper's approach axis and the valve's axis for a grasp "
                                   "that can turn the valve (the wrist rolls about the first)",
                                   "chosen")
    jaw_grip_angle: float = _p(0.2, "rad", "jaw opening below which the closing jaws hold the bar",
                           "chosen: about where they touch a 12.6 mm bar")


def grasp_geometry(T_VG) -> dict:
    """How the grasp frame G sits on the bar of valve frame V: ``lateral`` the offset of the
    grasp point from the bar's axis across the jaws (along G's z), ``depth`` along the approach
    (G's x), ``along_bar`` along the bar from its centre, ``roll`` the roll error modulo pi, all
    absolute, ``approach`` the angle between G's x axis and V's (the valve's axis), and
    ``distance`` from the grasp point to the valve's centre (m, rad)."""
    p = T_VG[:3, 3]
    bar = np.array([0.0, 1.0, 0.0])
    off = p - (p @ bar) * bar  # from the bar's axis to the grasp point
    roll = pose_vector(T_VG)[3]
    return {"lateral": abs(float(off @ T_VG[:3, 2])), "depth": abs(float(off @ T_VG[:3, 0])),
            "along_bar": abs(float(p @ bar)), "roll": abs(bar_angle(roll)),
            "approach": math.acos(max(-1.0, min(1.0, float(T_VG[0, 0])))),
            "distance": float(np.linalg.norm(p))}


def half_gap(jaws: Jaws, opening: float, squeeze: float = 0.0) -> float:
    """The jaws' half-gap (m: from the grasp point to each jaw's inner face) at the arm's jaw
    ``opening`` (rad), linear between three points: closed (``jaw_min``, the URDF's), the bar's
    radius less the ``squeeze`` (m); ``jaw_grip_angle``, the bar's radius; fully open
    (``jaw_max``), ``jaw_half_opening``."""
    lo, mid, hi = _ARM.jaw_min, jaws.jaw_grip_angle, _ARM.jaw_max
    r = jaws.bar_radius
    if opening <= mid:
        g0 = r - squeeze
        return g0 + (r - g0) * (max(opening, lo) - lo) / (mid - lo)
    return r + (jaws.jaw_half_opening - r) * (min(opening, hi) - mid) / (hi - mid)


def holds(jaws: Jaws, geometry: dict) -> bool:
    """Whether closing jaws at ``geometry`` (:func:`grasp_geometry`) catch the bar."""
    return (geometry["lateral"] < jaws.jaw_half_opening - jaws.bar_radius
            and geometry["depth"] <= jaws.jaw_depth / 2
            and geometry["along_bar"] <= jaws.bar_length / 2
            and geometry["roll"] <= jaws.roll_tolerance
            and geometry["approach"] <= jaws.approach_tolerance)


@dataclass(frozen=True)
class StartRegion(_params.Sourced):
    """Where demonstrations and reproductions start: the vehicle's pose relative to the valve
    to grasp, drawn uniformly. Issue 12: at least 2.5 m back, so that the camera (0.45 m ahead
    of the vehicle's origin, DESIGN 4.3) sees the whole panel at the start."""

    back: tuple = _p((3.0, 3.6), "m", "the vehicle's distance from the valve along the approach",
                     "chosen: camera 2.55 to 3.15 m from the panel (sees it whole from 2.6 m)")
    lateral: tuple = _p((-0.4, 0.4), "m", "the vehicle's offset to the right of the valve",
                        "chosen")
    above: tuple = _p((0.85, 1.05), "m", "the vehicle's height above the valve",
                      "chosen: the gripper ahead reaches 0.83 to 1.04 m below (issue 12)")
    heading: tuple = _p((-0.15, 0.15), "rad", "heading relative to facing the panel",
                        "chosen: about 9 deg either way")

    def draw(self, rng: np.random.Generator, T_WV) -> np.ndarray:
        """A vehicle pose eta (6,) for the valve at T_WV (at handle angle 0 or any: only the
        valve's position and the panel's heading are used)."""
        b, l, a, h = (rng.uniform(*r) for r in (self.back, self.lateral, self.above,
                                                self.heading))
        x_v = T_WV[:3, 0].copy()
        x_v[2] = 0.0
        x_v /= np.linalg.norm(x_v)            # horizontal approach direction
        right = np.array([-x_v[1], x_v[0], 0.0])
        pos = T_WV[:3, 3] - b * x_v + l * right + np.array([0.0, 0.0, -a])
        heading = math.atan2(x_v[1], x_v[0]) + h
        return np.array([pos[0], pos[1], pos[2], 0.0, 0.0, heading])


def start_pose(seed: int, T_WV, region: StartRegion | None = None) -> np.ndarray:
    """The start pose of seed ``seed`` (deterministic) in ``region`` (default StartRegion())."""
    return (region or StartRegion()).draw(np.random.default_rng([12, int(seed)]), T_WV)


# the arm's carrying configuration: the gripper straight ahead, 0.81 m ahead of and 1.0 m below
# the vehicle's origin (grasp frame at the vehicle's orientation, to 2 mrad)
CARRY_Q = (0.0, 1.0723, 1.5269, 0.0)
