"""The controller: teleoperation of the end effector (the paper's demonstrations) and the DMP's
reproduction of the grasp approach with the grasp itself (paper II and IV).

Notation: V the frame of the valve to grasp (x along the approach, z down, roll the handle's
angle; :mod:`models.lib.valve_task`), G the arm's grasp frame; x = (x, y, z, roll, pitch, yaw) of G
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
- The turn task (``turn_angle`` not 0; issue 16): after the jaws close, with the valve unit's
  ``grip`` on the bar, the wrist turns the handle by ``turn_angle`` plus ``turn_overtravel``
  along a continuous roll (the reach unit picks its roll near ``roll_ref``, which during the
  approach leaves room for the turn inside ``roll_limits``); the jaws open, the vehicle backs
  off along the valve's axis to the viewing pose (``view_distance``) and looks at the handle
  for ``view_time`` (``handle_seen``, ``verified``); ``complete``, and ``done`` a step later.
  A safety watch opens the jaws when the valve unit's contact force or torque passes its limit
  (or the grip is lost in the turn), backs off ``retreat``, settles and approaches again with
  the DMP from where it is (``retries``, at most ``max_retries``).
- Frames: the skill's pose is the grasp frame in the valve's frame at handle angle 0 (the
  stem's axis, the panel's horizontal), its roll taken from the bar's: a handle at another
  angle is approached the same way, only the wrist rolls.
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
    Input("contact_force", 1, "N", "the turn task: the jaws' contact force on the bar (the "
          "valve unit's), for the safety watch"),
    Input("contact_torque", 1, "N.m", "... and their torque on it"),
    Input("gripping", 1, "1", "the turn task: the bar between the closed jaws (the valve "
          "unit's grip)", type="Boolean", default=False),
    Input("q", 4, "rad", "the arm's joints (the turn task: the wrist roll at the grasp)"),
    Input("jaw_forces", 2, "N", "the turn task's touch: each jaw's measured force on the bar "
          "(the valve unit's sensed_jaws; the first jaw's on the grasp frame's +z side)"),
    Input("jaw_opening", 1, "rad", "... and the jaws' opening (the arm's gripper)",
          default=1.337696),
    Output("grasp_state", 1, "1", "0 approach, 1 closing, 2 holding, 3 failed (no grasp by "
           "the timeout, or the turn task's retries spent); the turn task: 4 turning, "
           "5 releasing, 6 backing off, 7 viewing, 8 complete, 9 aborting (the safety watch "
           "tripped: jaws open, backing off), 10 settling (then it approaches again)",
           type="Integer"),
    Output("done", 1, "1", "holding, or failed; the turn task: failed, or complete for a "
           "step (so that handle_seen reaches the units that judge it)", type="Boolean"),
    Output("complete", 1, "1", "the turn task done: turned, released, at the viewing pose, "
           "looked", type="Boolean"),
    Output("not_complete", 1, "1", "not complete (metrics: recovery_time(controller."
           "not_complete, 0.5) is the time to complete)", type="Boolean", default=True),
    Output("roll_ref", 1, "rad", "the wrist roll near which the reach unit picks its roll "
           "(the turn task: the grasp's, then along the turn)"),
    Output("roll_ref_on", 1, "1", "roll_ref in force (the turn task)", type="Boolean"),
    Output("reopened", 1, "1", "how often closing jaws opened again (reopen_distance)"),
    Output("touches", 1, "1", "how often closing jaws stopped on one jaw's touch and the "
           "gripper centred on the bar (touch_force)", type="Integer"),
    Output("touch_offset", 1, "m", "the centring's shift of the grasp target along the grasp "
           "frame's z axis (across the jaws), this grasp"),
    Output("retries", 1, "1", "the approaches begun again after the safety watch tripped or "
           "a grasp missed", type="Integer"),
    Output("abort_at", 1, "s", "when the safety watch last opened the jaws (0: never)"),
    Output("turn_progress", 1, "rad", "the wrist's turn in this grasp (signed)"),
    Output("behind_valve", 1, "m", "the vehicle's origin behind the valve along its axis (the "
           "estimate; the viewing pose: view_distance)"),
    Output("verified", 1, "1", "at complete: the camera saw the handle within "
           "verify_tolerance of the start angle plus turn_angle", type="Boolean"),
    Output("handle_seen", 1, "rad", "the task valve's handle angle as the controller saw it "
           "at the viewing pose: the mean, modulo pi, of its handle_angle input over the "
           "view_time at rest (0 until complete)"),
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
          default=5.0, source="chosen: time for a first sighting", min=0.0),
    Param("search_speed", 1, "m/s", "... at this speed", default=0.05,
          source="chosen: the skill's own pace near its start", min=0.0),
    Param("search_distance", 1, "m", "... at most this far (0: no search)", default=1.0,
          source="chosen: from the start region's farthest (camera 3.15 m from the "
          "panel) into the detector's sure range (within 2.5 m, noise model)", min=0.0),
    Param("jaw_command", 2, "rad", "the jaws' open and closed commands",
          default=(1.337696, -0.05816), source="uwsim g500ARM5.urdf jaw limits (DESIGN 4.2)"),
    Param("dmp_period", 1, "s", "the DMP's tick; the controller's step may be shorter, the "
          "safety watch and the turn then run at it", default=0.1,
          source="the paper's 10 Hz reproduction", min=POSITIVE),
    Param("turn_angle", 1, "rad", "0: the paper's task, done when holding; else the turn "
          "task: after the grasp, turn the handle by this much (about the valve's x axis: + "
          "clockwise seen from the vehicle), release, back off, look", default=0.0,
          source="chosen (PANDORA's task: a quarter turn, +-1.5708)"),
    Param("turn_overtravel", 1, "rad", "the wrist turns this much beyond turn_angle: the "
          "jaws' wind-up at the valve's friction, and a press on the end stop",
          default=0.09, source="chosen: 5 deg (the jaws' wind-up is about 3.5 deg at the "
          "valve's breakaway torque; tests); it presses the end stop with about 2 N m",
          min=0.0),
    Param("turn_rate", 1, "rad/s", "the wrist's rate through the turn", default=0.2,
          source="chosen: the valve's Coulomb friction does not depend on the rate, so any "
          "rate turns it; a slow one keeps the stick-slip jumps and the roll's reaction "
          "small, and is well under the wrist's 1.5 rad/s (the quarter turn in 8 s)",
          min=POSITIVE),
    Param("turn_hold", 1, "s", "hold at the turn's end before opening", default=0.5,
          source="chosen", min=0.0),
    Param("back_speed", 1, "m/s", "backing off along the valve's axis", default=0.1,
          source="chosen", min=POSITIVE),
    Param("view_distance", 1, "m", "the viewing pose: the vehicle's origin this far behind "
          "the valve along its axis", default=3.0,
          source="chosen: the camera 2.55 m from the panel, where it sees it whole",
          min=0.0),
    Param("view_reach", 1, "m", "the grasp point's distance ahead of the vehicle's origin "
          "with the arm at its centre: backing off ends with the target view_distance less "
          "this behind the valve", default=0.806,
          source="the reach unit's centre (0.806, 0, 0.998) m", min=0.0),
    Param("view_time", 1, "s", "at the viewing pose, look this long at rest: handle_seen is "
          "the mean over it", default=8.0, source="chosen: 32 detections at 4 Hz (one "
          "reading's angle is good to about 5 deg at 2.55 m; tests)", min=0.0),
    Param("force_limit", 1, "N", "the safety watch: the largest contact force",
          default=80.0, source="chosen: above the turn's own peaks (the squeeze's 20 N and "
          "about 40 N of the breakaway torque on the jaws' 20 mm levers; at most 66 N from "
          "20 start poses, tests), below what pulls the bar out of the jaws (about 90 N)",
          min=0.0),
    Param("torque_limit", 1, "N.m", "... and torque on the bar", default=3.0,
          source="chosen: twice the valve's breakaway torque", min=0.0),
    Param("grip_loss_time", 1, "s", "in the turn, the grip (the gripping input) lost this "
          "long in a row trips the safety watch", default=0.1,
          source="chosen: five steps at 50 Hz", min=0.0),
    Param("release_delay", 1, "s", "the safety watch opens the jaws, then backs off after "
          "this (the jaws' squeeze off the bar first)", default=0.3,
          source="chosen: the jaws reach the bar's diameter 0.3 s after the open command "
          "(the ARM5E's 2 s stroke; they pass jaw_grip_angle at 0.37 s)", min=0.0),
    Param("retreat_speed", 1, "m/s", "the safety watch backs off at this speed",
          default=0.2, source="chosen: twice back_speed, the jaws off the bar's plane (2 cm) "
          "in 0.1 s", min=POSITIVE),
    Param("rest_timeout", 1, "s", "settling and viewing go on after this even if the vehicle "
          "never came to rest", default=30.0, source="chosen", min=0.0),
    Param("verify_tolerance", 1, "rad", "the look at the viewing pose verifies the turn when "
          "the camera's angle is within this of the start angle plus turn_angle",
          default=0.0873, source="chosen: 5 deg, the turn's acceptance tolerance",
          min=0.0),
    Param("retreat", 1, "m", "the safety watch backs off this far along the valve's axis",
          default=0.3, source="chosen", min=0.0),
    Param("settle_time", 1, "s", "then waits this long with the vehicle at rest (within "
          "rest_radius) before approaching again", default=2.0, source="chosen", min=0.0),
    Param("rest_radius", 1, "m", "at rest: the vehicle within this of where a wait began "
          "(settling, viewing)", default=0.01, source="chosen", min=POSITIVE),
    Param("stop_press", 1, "1", "the turn closed on the end stop: once the wrist has turned "
          "the whole turn_angle, a trip (the safety watch's, or the grip lost) is the handle "
          "on its stop (released, believed there), not a fault (aborted, believed as far as "
          "the wrist turned)",
          default=False, type="Boolean", source="chosen: off, the paper's open-loop turn (the "
          "robust method: on; a quarter-turn valve's stop is where the turn ends)"),
    Param("verify_retry", 1, "1", "the turn's belief closed on the camera: a look at the "
          "viewing pose that does not verify the turn approaches again (a retry, max_retries "
          "at most), and a turn aborted is believed, as the look's, where the camera sees the "
          "handle (modulo pi, nearest the wrist's turn)", default=False, type="Boolean",
          source="chosen: off, the paper's (the robust method: on)"),
    Param("align_distance", 1, "m", "the approach holds this far in front of the valve's "
          "centre (along its axis) while the gripper's roll is off the bar's by more than the "
          "jaws' roll tolerance (10 deg: models.lib.valve_task.Jaws), so that the open jaws "
          "come onto the bar aligned, not with their fingers against it (which then block "
          "the wrist); 0 never (the paper)",
          default=0.0, min=0.0,
          source="chosen: 0 (the robust method: 0.06 m, the fingers' 4 cm depth and a margin "
          "(models.lib.valve_task.Jaws.jaw_depth))"),
    Param("reopen_distance", 1, "m", "the jaws closing (before holding): the grasp point "
          "measured farther than this from the valve's centre (a push, a lurch) opens them "
          "again and the approach goes on; 0 never (the paper)", default=0.0, min=0.0,
          source="chosen: 0 (the robust method: 0.015 m, three grasp_tolerances, inside the "
          "jaws' 2 cm depth of capture (models.lib.valve_task.Jaws))"),
    Param("touch_force", 1, "N", "the turn task's touch: closing jaws of which one "
          "measures more than this on the bar (less the open jaws' reading), the other less "
          "than half of it, stop, the grasp target moves across the jaws by where that jaw's "
          "face met the bar (its half-gap at the touch, less the bar's radius), and they "
          "close again once neither measures it; 0 never (the paper)",
          default=0.0, min=0.0,
          source="chosen: 0 (the robust method: 8 N; the tare takes out the realistic jaw "
          "force's 2 N bias, its 1 N noise leaves 8 sigma, and 4 sigma for the other jaw; "
          "under the closed jaws' 20 N squeeze)"),
    Param("touch_time", 1, "s", "the longest the stopped jaws wait for the gripper to centre",
          default=1.0, min=POSITIVE, source="chosen: the arm moves the 1 to 2 cm in under 0.5 s"),
    Param("max_touches", 1, "1", "touches per grasp, at most", default=3, type="Integer",
          min=0, source="chosen: each brings the bar's offset to about a third"),
    Param("max_retries", 1, "1", "approaches begun again before the task fails", default=3,
          type="Integer", source="chosen", min=0),
    Param("roll_limits", 2, "rad", "the wrist roll's limits", default=(-3.141592653589793,
          3.141592653589793), source="uwsim g500ARM5.urdf (DESIGN 4.2)"),
    Param("roll_margin", 1, "rad", "the turn keeps this far inside them", default=0.2,
          source="chosen", min=0.0),
)

UNIT = UnitSpec(name="controller", description="teleoperation through the Fig. 6 command, "
                "the 6-D DMP's reproduction of the grasp approach with the grasp, and the "
                "valve turn with its safety watch",
                ports=PORTS, core=ControllerCore, default_step=0.1)
