"""The ARM5E arm: four joint servos (slew, shoulder, elbow, wrist roll), the gripper's jaws, and
the end-effector pose in the vehicle frame.

Notation: q = [slew, shoulder, elbow, roll] (rad); X_BE the grasp frame G in the vehicle (body)
frame, given as x_be = [x, y, z, roll, pitch, yaw] (m, ZYX Euler angles in rad): G's x axis is
the gripper's approach axis, its z axis the one the jaws close along; with the gripper pointing
straight ahead G is oriented as the vehicle and its roll is the wrist roll. The
kinematics and every parameter with its source are in :mod:`models.lib.arm5e`.
"""
from ..lib.arm5e import ARM5E
from ..framework.ports import Input, Output, UnitSpec
from .core import ArmCore

PORTS = (
    Input("q_cmd", 4, "rad", "commanded joints: slew, shoulder, elbow, roll (clamped to limits)"),
    Input("gripper_cmd", 1, "rad", "commanded jaw opening (clamped to jaw_min..jaw_max)"),
    Output("q", 4, "rad", "joint angles; the start value is the initial configuration",
           state=True),
    Output("q_dot", 4, "rad/s", "joint rates over the last step"),
    Output("gripper", 1, "rad", "jaw opening; the start value is the initial one", state=True),
    Output("x_be", 6, ("m",) * 3 + ("rad",) * 3, "grasp frame in the vehicle frame: position "
           "and ZYX Euler angles of X_BE"),
    *ARM5E.param_ports(),
)

UNIT = UnitSpec(name="arm", description="ARM5E arm: joint servos with rate limits, gripper, "
                "forward kinematics X_BE", ports=PORTS, core=ArmCore, default_step=0.01)
