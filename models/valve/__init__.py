"""The valve: the handle's rotation about its stem and the gripper's contact with it, in the
plane of the panel seen along the stem, on pymunk (the issue "turning the valve"; the paper's
title, its section V's future work).

The physics (the handle's inertia, its breakaway and Coulomb friction, its end stops a quarter
turn apart, the two jaws pulled to the gripper's pose by springs with a largest force and
torque, the contact) and every parameter with its source are in :mod:`models.lib.valve`.
This unit maps the 3-D scene onto that plane: the grasp frame G from the vehicle's and the
arm's truth, in the valve's frame at handle angle 0 (V0; the panel's pose and the valve's
centre); G's point and the angle of its y axis in V0's (y, z) plane place the jaws, the arm's
jaw opening their half-gap.

- Out of the plane: the force along the stem is not modelled. The jaws take part in the
  contact only while the grasp point is within half the jaws' depth (``jaw_depth``) of the
  bar's plane along the stem and the gripper's approach axis within ``approach_tolerance`` of
  the stem's (the panel's judgement's parameters); otherwise they follow the gripper off the
  plane, and a grip is lost. Jaws entering the plane on the bar stay off it until they clear
  it (the approach hit the bar: not modelled; the grasp is missed).
- The reaction: minus the jaws' spring forces and torques goes back to the vehicle as
  ``reaction_force`` (world frame) and ``reaction_torque`` (world frame, about the vehicle's
  origin: the moment of the force from the gripper's position, plus the torque the jaws
  turn with about the grasp point), into the vehicle's own ``contact_force`` and ``contact_torque`` inputs, so that a
  scenario's override of ``force_ext`` cannot erase it. The arm is taken as rigid under it
  (its servos hold their joints).
- ``handle_turn`` (the turn of each valve since the start; this unit's alone non-zero) drives
  the panel's handle angles, so that the camera sees the valve turn.

All outputs are the unit's state at the step's end (no direct feedthrough): the jaws follow
the gripper's pose as it was at the step's start, ramped over the step from the one before.
"""
from ..framework.ports import Input, Output, Param, UnitSpec
from ..lib.valve_task import Jaws
from ..lib.valve import Valve
from .core import ValveCore

_POSE = ("m",) * 3 + ("rad",) * 3
UDG = "udg_pandora udg_pandora_sim/config/visual_detector.yaml (DESIGN 4.3)"

PORTS = (
    Input("eta", 6, _POSE, "the vehicle's true pose"),
    Input("x_be", 6, _POSE, "the arm's grasp frame in the vehicle frame"),
    Input("gripper", 1, "rad", "the arm's jaw opening", default=1.337696),
    Input("panel_pose", 6, _POSE, "the panel's true pose (read at the start)"),
    Input("handle_angle_start", 4, "rad", "the handles' angles at the start (the panel's "
          "handle_angle_0; read at the start)"),
    Input("task_valve", 1, "1", "the valve simulated, 1 to 4 (DESIGN 4.3's order): the "
          "task's (the controller's valve_index; read at the start)", type="Integer",
          default=2, min=1, max=4),
    Input("seen_angle", 1, "rad", "this handle's angle as the task saw it (the controller's "
          "handle_seen, from the camera), judged against the truth in seen_error_deg"),
    Output("handle_angle", 1, "rad", "the handle's angle about the valve frame's x axis"),
    Output("handle_rate", 1, "rad/s", "its rate"),
    Output("handle_turn", 4, "rad", "each valve's turn since the start (this valve's alone "
           "non-zero), for the panel"),
    Output("turned_deg", 1, "deg", "this valve's turn since the start, in degrees (metrics)"),
    Output("contact_force", 1, "N", "the larger of the two jaws' contact forces on the bar, "
           "averaged over the step"),
    Output("contact_torque", 1, "N.m", "the jaws' torque on the bar about the stem, averaged "
           "over the step"),
    Output("jaw_forces", 2, "N", "each jaw's contact force on the bar, averaged over the step"),
    Output("jaws_on", 1, "1", "the jaws take part in the contact (in the bar's plane, and "
           "clear of the bar when they entered it)", type="Boolean"),
    Output("max_contact_force", 1, "N", "the largest contact_force so far"),
    Output("max_contact_torque", 1, "N.m", "the largest |contact_torque| so far"),
    Output("grip", 1, "1", "the bar between the closed jaws, both touching it, in its plane",
           type="Boolean"),
    Output("slip", 1, "1", "gripping, the bar turned in the jaws by more than slip_angle "
           "since the grip began; or the bar out of the closed jaws", type="Boolean"),
    Output("slips", 1, "1", "the number of slips so far", type="Integer"),
    Output("in_plane", 1, "1", "the grasp point within the jaws' half-depth of the bar's "
           "plane and the approach axis within approach_tolerance", type="Boolean"),
    Output("depth", 1, "m", "the grasp point's offset from the bar's plane along the stem"),
    Output("tilt", 1, "rad", "the angle between the approach axis and the stem"),
    Output("seen_error_deg", 1, "deg", "seen_angle against the truth, modulo pi (the T-bar's "
           "symmetry), absolute"),
    Output("turned", 1, "1", "the handle turned to within turned_tolerance of travel in its "
           "direction (the quarter turn)", type="Boolean"),
    Output("reaction_force", 3, "N", "the contact's reaction on the gripper, world frame, "
           "for the vehicle's contact_force"),
    Output("reaction_torque", 3, "N.m", "its moment about the vehicle's origin, world frame, "
           "for the vehicle's contact_torque"),
    Param("valve_centres", 12, "m", "valve centres in the panel frame, (x, y, z) x 4",
          default=(-0.25, -0.125, 0.11, 0.0, -0.125, 0.11, 0.0, 0.125, 0.11,
                   0.25, -0.125, 0.11), source=UDG),
    Param("slip_angle", 1, "rad", "the bar's turn in the gripping jaws that counts as a slip",
          default=0.1745, source="chosen: 10 deg", min=0.0),
    Param("turned_tolerance", 1, "rad", "the turn counts as done within this of the travel",
          default=0.0873, source="chosen: 5 deg, the turn's acceptance tolerance", min=0.0),
    Output("wrist_slip", 1, "rad", "how far the jaws lag the arm's roll because the wrist "
           "gave way at wrist_max_torque (0 below it)"),
    Output("sensed_force", 1, "N", "contact_force as the gripper measures it (its jaws' "
           "motor current): with the sensor's bias and noise; the truth with them off"),
    Output("sensed_torque", 1, "N.m", "contact_torque as the wrist's force-torque sensor "
           "measures it: with its bias and noise"),
    Output("sensed_jaws", 2, "N", "each jaw's contact force (jaw_forces) as the gripper "
           "measures it: with the sensor's bias and noise; the truth with them off (the "
           "controller's touch: which jaw met the bar first)"),
    Output("sensed_grip", 1, "1", "the grip as the arm infers it (grip_sensing on): the jaws "
           "commanded closed and both jaws' measured forces above grip_threshold; off: grip "
           "(the truth)", type="Boolean"),
    *Valve.param_ports(),
    *Jaws.param_ports(exclude=("roll_tolerance",)),
    # the realistic world's sensing (issue 29; docs/model/realistic.md); off: the truth
    Param("force_sigma", 2, ("N", "N.m"), "the measured jaw force's and the wrist torque's "
          "white noise per sample", default=(0.0, 0.0), min=0.0,
          source="chosen: 0 (realistic: 1 N from the jaw motor's current, 0.05 N m of a "
          "compact strain-gauge force-torque sensor at 100 Hz)"),
    Param("force_bias_sigma", 2, ("N", "N.m"), "their biases, drawn once per run",
          default=(0.0, 0.0), min=0.0,
          source="chosen: 0 (realistic: 2 N, 0.2 N m: an underwater sensor's zero drifts "
          "with depth and temperature, about 1 % of a 20 N m range)"),
    Param("grip_sensing", 1, "1", "infer the grip from the measured jaw forces (no "
          "perfect grip bit)", default=False, type="Boolean",
          source="chosen: off, the ideal world's grip bit"),
    Param("grip_threshold", 1, "N", "each jaw's measured force above which it holds the bar",
          default=10.0, min=0.0, source="chosen: half the closed jaws' 20 N squeeze"),
    Param("seed", 1, "1", "the sensors' noise and biases", default=0, type="Integer",
          source="scenario seed", min=0, max=2147483646),
)

UNIT = UnitSpec(name="valve", description="a T-bar valve turned by the gripper's jaws: handle "
                "inertia, breakaway and Coulomb friction, end stops, spring-driven jaws, "
                "contact (pymunk)", ports=PORTS, core=ValveCore, default_step=0.01)
