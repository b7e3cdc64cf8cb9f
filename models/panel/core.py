"""Core of the panel unit: the scene's truth from its parameters, and the truth judgement of a
grasp on the nearest valve (no dynamics)."""
from __future__ import annotations

import math

import numpy as np

from ..lib import valve_task
from ..lib.arm5e import pose_vector
from ..lib.gnc import euler_zyx


class PanelCore:
    """Panel pose and the four valve frames in the world (NED), from the parameters; the grasp
    frame's pose in the nearest valve's frame, from the vehicle's true pose and the arm; and
    whether the jaws hold a bar (:func:`models.lib.valve_task.holds`, judged when the closing jaws
    pass ``jaw_grip_angle``, held while they stay closed)."""

    def __init__(self, params):
        self.jaws = valve_task.Jaws.from_params(params)
        self.tune(params)

    def tune(self, params):
        self.position = np.asarray(params["panel_position"], dtype=float)
        self.heading = float(params["panel_heading"])
        self.centres = np.asarray(params["valve_centres"], dtype=float).reshape(4, 3)
        self.angles_0 = np.asarray(params["handle_angle_0"], dtype=float)
        self.turn = np.zeros(4)
        self.panel_pose = np.concatenate([self.position,
                                          euler_zyx(valve_task.panel_rotation(self.heading))])
        self._frames()

    def _frames(self):
        self.angles = self.angles_0 + self.turn
        self.T_WV = [valve_task.valve_transform(self.panel_pose, self.centres[k], self.angles[k])
                     for k in range(4)]
        self.valve_pose = np.concatenate([pose_vector(T) for T in self.T_WV])

    def _outputs(self, inputs):
        turn = np.asarray(inputs["handle_turn"], dtype=float)
        if not np.array_equal(turn, self.turn):  # the valve unit turned a handle
            self.turn = turn.copy()
            self._frames()
        T_WG = valve_task.grasp_in_world(inputs["eta"], inputs["x_be"])
        rel = [valve_task.relative(T, T_WG) for T in self.T_WV]
        k = int(np.argmin([np.linalg.norm(r[:3, 3]) for r in rel]))
        g = valve_task.grasp_geometry(rel[k])
        jaw = float(inputs["gripper"])
        if jaw >= self.jaws.jaw_grip_angle:
            self.grasped = 0
        elif self.was_open:  # the jaws just closed: on a bar or not
            self.grasped = k + 1 if valve_task.holds(self.jaws, g) else 0
        self.was_open = jaw >= self.jaws.jaw_grip_angle
        return {"panel_pose": self.panel_pose, "valve_pose": self.valve_pose,
                "handle_angle": self.angles, "handle_angle_start": self.angles_0,
                "nearest_valve": k + 1,
                "grasp_pose": pose_vector(rel[k]), "grasp_distance": g["distance"],
                "grasp_roll_error": g["roll"], "grasp_roll_error_deg": math.degrees(g["roll"]),
                "grasped": self.grasped,
                "success": self.grasped > 0 and self.grasped == int(inputs["task_valve"]),
                "not_held": not (self.grasped > 0 and self.grasped == int(inputs["task_valve"]))}

    def reset(self, start, inputs):
        self.grasped = 0
        self.was_open = True
        return self._outputs(inputs)

    def step(self, t, dt, inputs):
        return self._outputs(inputs)
