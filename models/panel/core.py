"""Core of the panel unit: the scene's truth, from its parameters (no dynamics)."""
from __future__ import annotations

import math

import numpy as np

from ..lib.gnc import Rzyx, euler_zyx


def panel_rotation(heading: float) -> np.ndarray:
    """R_WP of a vertical panel faced from the heading ``heading`` (rad): the panel frame's x
    axis to the right as seen by a vehicle facing it, y up, z out of the face toward it."""
    c, s = math.cos(heading), math.sin(heading)
    right = np.array([-s, c, 0.0])      # the facing vehicle's y axis (starboard)
    up = np.array([0.0, 0.0, -1.0])     # NED: up is -z
    out = np.array([-c, -s, 0.0])       # toward the facing vehicle
    return np.column_stack([right, up, out])


class PanelCore:
    """Panel pose and the four valve frames in the world (NED), from the parameters.

    A valve frame has its origin at the handle's centre, its x axis along the approach (into
    the panel), its z axis down: at handle angle 0 it is oriented as a vehicle facing the panel,
    so that a grasp is near the identity relative to it; the handle angle is its roll (the
    T-bar along the frame's y axis at angle 0). Its pose is (x, y, z, roll, pitch, yaw) =
    (centre, handle angle, 0, heading).
    """

    def __init__(self, params):
        self.tune(params)

    def tune(self, params):
        self.position = np.asarray(params["panel_position"], dtype=float)
        self.heading = float(params["panel_heading"])
        self.centres = np.asarray(params["valve_centres"], dtype=float).reshape(4, 3)
        self.angles = np.asarray(params["handle_angle_0"], dtype=float)
        R = panel_rotation(self.heading)
        self.R = R
        self.panel_pose = np.concatenate([self.position, euler_zyx(R)])
        pose = np.empty((4, 6))
        for k in range(4):
            pose[k, :3] = self.position + R @ self.centres[k]
            pose[k, 3:] = (self.angles[k], 0.0, self.heading)
        self.valve_pose = pose.ravel()

    def _outputs(self):
        return {"panel_pose": self.panel_pose, "valve_pose": self.valve_pose,
                "handle_angle": self.angles}

    def reset(self, start, inputs):
        return self._outputs()

    def step(self, t, dt, inputs):
        return self._outputs()


def valve_rotation(pose) -> np.ndarray:
    """R_WV of a valve pose (6,)."""
    return Rzyx(pose[3], pose[4], pose[5])
