"""The panel: the scene's truth (paper III-C, DESIGN 4.3). A vertical 0.8 x 0.5 m panel with
four T-bar valves; the unit outputs the panel's pose and each valve's frame in the world.

Frames (NED world; ZYX Euler angles):
- panel frame P: origin at the panel's centre, x to the right as seen by a vehicle facing the
  panel, y up, z out of the face toward that vehicle; corners at (+-0.4, +-0.25, 0) and valve
  centres at (x, y, 0.11) in it (DESIGN 4.3);
- valve frame V_k: origin at handle k's centre, x along the approach (into the panel), z down:
  at handle angle 0 oriented as the vehicle facing the panel, so that the grasp pose is near
  the identity relative to it; the handle angle is the roll about x (the T-bar lies along V's
  y axis at angle 0; it is symmetric, so angles matter modulo pi).

``panel_heading`` is the heading (yaw) of a vehicle facing the panel; 0: the panel lies north
of the vehicle, its face toward the south. Handle angles are the tunable parameter
``handle_angle_0`` here, plus the ``handle_turn`` input, which the valve unit drives (the
handle it simulates turns; the camera sees it).

The panel also judges grasps on the truth (:mod:`models.lib.valve_task`): from the vehicle's true
pose and the arm's grasp frame it gives the grasp frame's pose in the nearest valve's frame,
and when the closing jaws pass ``jaw_grip_angle`` it decides whether they hold that valve's bar:
the grasp point's offset from the bar's axis across the jaws under the half-opening minus the
bar's radius, within half the jaws' depth along the approach and half the bar's length along
it, the roll within its tolerance (modulo pi).
"""
from ..framework.ports import Input, Output, Param, UnitSpec
from ..lib.valve_task import Jaws
from .core import PanelCore

_JUDGE = ("eta", "x_be", "gripper", "handle_turn")

_POSE = ("m",) * 3 + ("rad",) * 3
UDG = "udg_pandora udg_pandora_sim/config/visual_detector.yaml (DESIGN 4.3)"

PORTS = (
    Input("eta", 6, _POSE, "the vehicle's true pose"),
    Input("x_be", 6, _POSE, "the arm's grasp frame in the vehicle frame"),
    Input("gripper", 1, "rad", "the jaws' opening", default=1.337696),
    Input("task_valve", 1, "1", "the valve the task asks for (1 to 4): success is holding it",
          type="Integer", default=2, min=1, max=4),
    Input("handle_turn", 4, "rad", "each handle's turn from handle_angle_0 (the valve unit's; "
          "0 without it)"),
    Output("panel_pose", 6, _POSE, "panel frame in the world: centre (NED) and ZYX angles"),
    Output("valve_pose", 24, _POSE * 4, "the four valve frames in the world, 6 values each "
           "(centre, ZYX angles: roll = handle angle, pitch 0, yaw = panel_heading)",
           depends_on=("handle_turn",)),
    Output("handle_angle", 4, "rad", "the four handles' angles about their valve's x axis: "
           "handle_angle_0 plus handle_turn", depends_on=("handle_turn",)),
    Output("handle_angle_start", 4, "rad", "handle_angle_0, for the valve unit"),
    Output("nearest_valve", 1, "1", "the valve (1 to 4) whose centre is nearest the grasp "
           "point", type="Integer", depends_on=_JUDGE),
    Output("grasp_pose", 6, _POSE, "the grasp frame in the nearest valve's frame (truth)",
           depends_on=_JUDGE),
    Output("grasp_distance", 1, "m", "from the grasp point to the nearest valve's centre",
           depends_on=_JUDGE),
    Output("grasp_roll_error", 1, "rad", "the grasp frame's roll in the nearest valve's frame, "
           "modulo pi, absolute", depends_on=_JUDGE),
    Output("grasp_roll_error_deg", 1, "deg", "the same in degrees (for metrics.json)",
           depends_on=_JUDGE),
    Output("grasped", 1, "1", "the valve whose bar the closed jaws hold (1 to 4), 0 none",
           type="Integer", depends_on=_JUDGE),
    Output("success", 1, "1", "the jaws hold the task's valve", type="Boolean",
           depends_on=_JUDGE + ("task_valve",)),
    Output("not_held", 1, "1", "not success (metrics: recovery_time(panel.not_held, 0.5) is "
           "the time until the task's valve is held for good, null if it never is)",
           type="Boolean", default=True, depends_on=_JUDGE + ("task_valve",)),
    Param("panel_position", 3, "m", "panel centre in the world (NED)",
          default=(3.5, 0.0, 1.0),
          source="chosen: 3.5 m ahead of the origin and 1 m below it: a vehicle holding near "
          "0.1 m depth grasps with the arm stretched ahead and below, about 2.6 m from a start "
          "at the origin (start poses at least 2.5 m back)",
          tunable=True),
    Param("panel_heading", 1, "rad", "heading of a vehicle facing the panel", default=0.0,
          source="chosen", tunable=True),
    Param("valve_centres", 12, "m", "valve centres in the panel frame, (x, y, z) x 4",
          default=(-0.25, -0.125, 0.11, 0.0, -0.125, 0.11, 0.0, 0.125, 0.11,
                   0.25, -0.125, 0.11), source=UDG),
    Param("handle_angle_0", 4, "rad", "handle angles, held (0: the bar horizontal)", default=0.0,
          source="chosen", tunable=True),
    *Jaws.param_ports(),
)

UNIT = UnitSpec(name="panel", description="subsea panel with four T-bar valves: the scene's "
                "truth (panel pose, valve frames)", ports=PORTS, core=PanelCore,
                default_step=0.1)
