"""Reach: the paper's hierarchical end-effector command (Fig. 6) on a world-frame target.

Notation: ee_target = [x, y, z, roll, pitch, yaw] the grasp point's desired pose in the world
(NED, ZYX Euler angles); eta the vehicle's pose, q the arm's joints. Each step the target is
brought into the vehicle frame and :func:`models.lib.hierarchy.hierarchical_command` decides: the
arm alone (branch 0; the autopilot holds station where the arm took over, mode 2) or the wrist
to the orientation, the arm at its nearest reachable configuration and the vehicle moving
toward the target (branch 1; the autopilot under velocity control, mode 1). The later
controller unit uses the same function.
"""
from ..lib.arm5e import ARM5E, feasibility_artifacts
from ..framework.ports import POSITIVE, Input, Output, Param, UnitSpec
from .core import ReachCore

_IN = ("ee_target", "ee_velocity", "eta", "q", "roll_ref", "roll_ref_on")

PORTS = (
    Input("ee_target", 6, ("m",) * 3 + ("rad",) * 3, "desired grasp-point pose, world frame "
          "(position, ZYX Euler angles)"),
    Input("ee_velocity", 3, "m/s", "the velocity the target moves at, world frame (0: a still "
          "target); on the vehicle branch the vehicle keeps its pace"),
    Input("eta", 6, ("m",) * 3 + ("rad",) * 3, "vehicle pose (navigation estimate, or truth)"),
    Input("q", 4, "rad", "arm joints"),
    Input("roll_ref", 1, "rad", "with roll_ref_on: the wrist roll near which the roll is "
          "chosen among the target's equivalents modulo pi (a valve turn, a grasp roll that "
          "leaves room for it), instead of the present roll"),
    Input("roll_ref_on", 1, "1", "use roll_ref", type="Boolean", default=False),
    Output("q_cmd", 4, "rad", "joint commands for the arm", depends_on=_IN),
    Output("nu_d", 4, ("m/s", "m/s", "m/s", "rad/s"), "velocity request for the autopilot "
           "(branch 1), else zero", depends_on=_IN),
    Output("eta_d", 4, ("m", "m", "m", "rad"), "pose for the autopilot to hold (branch 0): where "
           "the arm took over", depends_on=_IN),
    Output("mode", 1, "1", "autopilot mode: 1 velocity (branch 1), 2 station keeping (branch 0)",
           type="Integer", default=2, depends_on=_IN),
    Output("branch", 1, "1", "0: the arm's IK reaches the target; 1: vehicle fallback",
           type="Integer", depends_on=_IN),
    Output("ee_error", 1, "m", "distance from the grasp point to the target", depends_on=_IN),
    Output("residual", 3, "m", "target minus the nearest reachable point, vehicle frame (zero "
           "in branch 0)", depends_on=_IN),
    Param("gain", 1, "1/s", "velocity request per metre of residual (plus margin)", default=0.5,
          source="chosen", min=0.0),
    Param("v_max", 1, "m/s", "largest velocity request", default=0.15, source="chosen",
          min=POSITIVE),
    Param("margin", 1, "m", "how far inside the workspace the vehicle brings the target",
          default=0.05, source="chosen", min=0.0),
    Param("home", 3, "m", "a point deep inside the arm's workspace (vehicle frame): on the "
          "vehicle branch the vehicle brings the target toward it", default=(0.342, 0.145, 1.198),
          source="derived: the ARM5E's reachable point with the largest reachable ball around it "
          "(0.2 m; q = (-0.607, 0.433, 1.174), searched on a 12^3 joint grid)"),
    Param("centre", 3, "m", "where the arm works best (vehicle frame): the grasp point with "
          "the gripper straight ahead and the shoulder and elbow mid-range",
          default=(0.806, 0.0, 0.998),
          source="derived: FK of q = (0, 1.0723, 1.5269, 0) (shoulder 68 % and elbow 71 % of "
          "their ranges)"),
    Param("centre_gain", 1, "1/s", "on the arm branch, the held pose moves so that the target "
          "drifts toward the centre at this rate; 0 holds it still (the paper)", default=0.0,
          source="chosen", min=0.0),
    Param("centre_speed", 1, "m/s", "largest speed of that drift", default=0.05,
          source="chosen", min=0.0),
    Param("centre_rate", 1, "rad/s", "with centre_gain > 0 the vehicle also turns toward the "
          "target's heading, at centre_gain per radian, at most this", default=0.05,
          source="chosen", min=0.0),
    Param("roll_headroom", 1, "rad", "the wrist's roll held on to its last command: without "
          "a roll_ref chosen this far inside its limits, near the last command's (a target "
          "just past a limit met by the equivalent a half turn away); with one, the last "
          "command's equivalent kept unless the other is nearer roll_ref by more than this; "
          "0 chooses near the present roll, or roll_ref (the paper)", default=0.0, min=0.0,
          max=1.5707963267948966,
          source="chosen: 0 (robust: 0.35 rad, docs/model/methods.md)"),
    *ARM5E.param_ports(),
)

UNIT = UnitSpec(name="reach", description="hierarchical end-effector command (paper Fig. 6): "
                "arm IK first, vehicle fallback", ports=PORTS, core=ReachCore, default_step=0.05,
                artifacts=feasibility_artifacts)
