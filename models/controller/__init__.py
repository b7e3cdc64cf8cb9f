"""The controller: teleoperation of the end effector (the paper's demonstrations) and the DMP's
reproduction of the grasp approach with the grasp itself (paper II and IV).

Notation: V the frame of the valve to grasp (x along the approach, z down, roll the handle's
angle; :mod:`models.lib.task`), G the arm's grasp frame; x = (x, y, z, roll, pitch, yaw) of G
in V is the skill's state. The valve frame comes from the panel pose and the valve's centre in
the panel (``valve_centres``, as the panel's) with the handle's angle: from the panel unit's
truth here (oracle), from the navigation's landmark later.

- Teleoperation (mode 0): ``joystick`` sends end-effector rates (x, y, z in the vehicle frame,
  and the wrist roll) that move a world-frame target, kept within ``leash`` of the grasp point,
  which goes to the reach unit's Fig. 6 command: where the arm cannot reach, the vehicle moves.
  ``grip`` above 0.5 closes the jaws.
- Autonomous (mode 1): every tick the measured pose x (vehicle pose and x_be, through V) and its
  velocity by difference feed the DMP, which gives the pose it wants one tick ahead (exact step,
  :meth:`models.lib.dmp.DMP.step`); that pose, mapped to the world, is the reach unit's target.
  The phase runs with time (the paper), or slowed while the pose lags the last desired one by
  ``phase_stop`` (Ijspeert et al. 2013: rate 1 / (1 + phase_stop e^2); 0, the default, is off).
  The jaws close when the grasp point is within ``grasp_tolerance`` of the valve's centre, the
  roll within ``grasp_roll_tolerance`` modulo pi, the approach axis within
  ``grasp_approach_tolerance`` of the valve's axis and the speed under ``grasp_speed``; ``done``
  after ``close_time`` more, or when the phase ran ``timeout`` beyond the skill without a grasp
  (grasp_state 3).
"""
from ..framework.ports import POSITIVE, Input, Output, Param, UnitSpec
from .core import ControllerCore

_POSE = ("m",) * 3 + ("rad",) * 3
UDG = "udg_pandora udg_pandora_sim/config/visual_detector.yaml (DESIGN 4.3)"

PORTS = (
    Input("joystick", 4, ("m/s", "m/s", "m/s", "rad/s"), "teleoperation: end-effector rates, "
          "x, y, z in the vehicle frame and the wrist roll"),
    Input("grip", 1, "1", "teleoperation: above 0.5 closes the jaws"),
    Input("eta", 6, _POSE, "vehicle pose (navigation estimate, or truth)"),
    Input("x_be", 6, _POSE, "the arm's grasp frame in the vehicle frame"),
    Input("panel_pose", 6, _POSE, "panel pose in the world (estimate, or truth)"),
    Input("handle_angle", 4, "rad", "the handles' angles (estimate, or truth)"),
    Input("panel_known", 1, "1", "the panel pose is known (the navigation's landmark exists); "
          "until it is, the controller holds the grasp point where it is", type="Boolean",
          default=True),
    Output("ee_target", 6, _POSE, "the grasp frame's desired pose in the world, for the reach "
           "unit"),
    Output("ee_velocity", 3, "m/s", "the velocity the target moves at (the joystick's, or the "
           "skill's own), world frame, for the reach unit"),
    Output("gripper_cmd", 1, "rad", "the jaws' commanded opening", default=1.337696),
    Output("phase", 1, "1", "the canonical system's phase s = exp(-alpha t)", default=1.0),
    Output("phase_time", 1, "s", "the phase's time t = -ln(s) / alpha"),
    Output("skill_duration", 1, "s", "the skill's duration (0 in teleoperation)"),
    Output("desired", 6, _POSE, "the pose the DMP wants one tick ahead (teleoperation: the "
           "target), valve frame"),
    Output("measured", 6, _POSE, "the grasp frame's measured pose in the valve frame"),
    Output("grasp_state", 1, "1", "0 approach, 1 closing, 2 holding, 3 failed (no grasp by "
           "the timeout)", type="Integer"),
    Output("done", 1, "1", "holding, or failed", type="Boolean"),
    Output("closed_at", 1, "s", "when the jaws were told to close (0 until then)"),
    Output("mean_demo_error", 1, "m", "distance from the grasp point to the demonstrations' "
           "time-aligned mean at the skill's time (the phase's; held at its end; 0 before the "
           "skill starts and in teleoperation)"),
    Output("valve_index", 1, "1", "the valve it grasps (its parameter), for the pilot and the "
           "panel's judgement", type="Integer", default=2),
    Param("mode", 1, "1", "0 teleoperation, 1 autonomous (the DMP)", default=1, type="Integer",
          source="chosen", min=0, max=1),
    Param("valve", 1, "1", "the valve to grasp, 1 to 4 (DESIGN 4.3's order)", default=2,
          type="Integer", source="chosen: the lower middle one", min=1, max=4),
    Param("valve_centres", 12, "m", "valve centres in the panel frame, (x, y, z) x 4",
          default=(-0.25, -0.125, 0.11, 0.0, -0.125, 0.11, 0.0, 0.125, 0.11,
                   0.25, -0.125, 0.11), source=UDG),
    Param("skill", 1, "", "the skill file (JSON, valvesim learn); empty: the default skill "
          "shipped with the unit, learned from the five default demonstrations",
          default="", type="String", source="chosen", file=True),
    Param("measured_velocity", 1, "1", "feed the DMP the measured velocity (by difference) "
          "as well as the measured pose; false: the skill's own velocity from its last step",
          default=False, type="Boolean", source="chosen"),
    Param("phase_stop", 1, "1/m2", "phase stopping gain; 0 off (the paper)", default=0.0,
          source="Ijspeert et al., Neural Computation 2013 (off by default)", min=0.0),
    Param("grasp_tolerance", 1, "m", "the jaws close within this distance of the valve's "
          "centre", default=0.005, source="chosen: a seventh of the jaws' free play", min=0.0),
    Param("grasp_roll_tolerance", 1, "rad", "... and within this roll (modulo pi)",
          default=0.035, source="chosen: 2 deg", min=0.0),
    Param("grasp_speed", 1, "m/s", "... and slower than this", default=0.01, source="chosen",
          min=0.0),
    Param("grasp_approach_tolerance", 1, "rad", "... and the gripper's approach axis this "
          "near the valve's axis (the vehicle turns it there)", default=0.1,
          source="chosen: a third of the panel's judgement (30 deg)", min=0.0),
    Param("timeout", 1, "s", "no grasp this long after the skill's end: failed", default=30.0,
          source="chosen", min=0.0),
    Param("close_time", 1, "s", "from the jaws' close command to holding", default=2.0,
          source="the ARM5E's full jaw stroke (DESIGN 4.2)", min=0.0),
    Param("leash", 1, "m", "teleoperation: the largest distance of the target from the grasp "
          "point", default=0.1, source="chosen", min=POSITIVE),
    Param("search_after", 1, "s", "autonomous, the panel not yet known: hold this long, then "
          "move the grasp point ahead along the heading (a start too far for the detector)",
          default=5.0, source="chosen (issue 15)", min=0.0),
    Param("search_speed", 1, "m/s", "... at this speed", default=0.05,
          source="chosen (issue 15): the skill's own pace near its start", min=0.0),
    Param("search_distance", 1, "m", "... at most this far (0: no search)", default=1.0,
          source="chosen (issue 15): from the start region's farthest (camera 3.15 m from the "
          "panel) into the detector's sure range (within 2.5 m, noise model)", min=0.0),
    Param("jaw_command", 2, "rad", "the jaws' open and closed commands",
          default=(1.337696, -0.05816), source="uwsim g500ARM5.urdf jaw limits (DESIGN 4.2)"),
)

UNIT = UnitSpec(name="controller", description="teleoperation through the Fig. 6 command, "
                "and the 6-D DMP's reproduction of the grasp approach with the grasp",
                ports=PORTS, core=ControllerCore, default_step=0.1)
