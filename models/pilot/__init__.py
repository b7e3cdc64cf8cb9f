"""The pilot: a synthetic pilot teleoperating the end effector on the joystick (the paper's
demonstrations, section IV), deterministic given its seed.

It drives the controller unit's teleoperation inputs (``joystick``: end-effector rates in the
vehicle frame and the wrist roll; ``grip``), looking at the true grasp frame relative to the
valve it is told to grasp (it sees the scene). Its style, drawn from its seed within the ranges
below: cruise speed, a via point off the straight line, a pre-grasp point in front of the handle
on its approach axis, hesitations, and a hand tremor of stated size. It ends at rest on the
handle, the roll aligned with the bar, and closes the jaws; ``done`` once they have closed.
"""
from ..framework.ports import INT32, POSITIVE, Input, Output, Param, UnitSpec
from .core import PilotCore

_POSE = ("m",) * 3 + ("rad",) * 3

PORTS = (
    Input("eta", 6, _POSE, "the vehicle's pose (truth)"),
    Input("x_be", 6, _POSE, "the arm's grasp frame in the vehicle frame"),
    Input("valve", 1, "1", "the valve to grasp, 1 to 4 (the controller's)", type="Integer",
          default=2, min=1, max=4),
    Input("valve_pose", 24, _POSE * 4, "the four valve frames in the world (the panel's truth)"),
    Output("joystick", 4, ("m/s", "m/s", "m/s", "rad/s"), "end-effector rates, x, y, z in the "
           "vehicle frame and the wrist roll"),
    Output("grip", 1, "1", "1: close the jaws"),
    Output("leg", 1, "1", "0 to the via point, 1 to the pre-grasp point, 2 to the handle, "
           "3 closing, 4 done", type="Integer"),
    Output("done", 1, "1", "the jaws have closed on the handle", type="Boolean"),
    Param("seed", 1, "1", "the pilot's style (deterministic given it)", default=0,
          type="Integer", source="scenario seed", min=0, max=INT32[1]),
    Param("speed", 2, "m/s", "range of the cruise speed", default=(0.06, 0.11),
          source="chosen: below the reach unit's v_max (0.15 m/s)", min=POSITIVE),
    Param("pregrasp", 2, "m", "range of the pre-grasp stand-off in front of the handle",
          default=(0.25, 0.45), source="chosen", min=0.0),
    Param("detour", 1, "m", "largest offset of the via point off the straight line",
          default=0.25, source="chosen", min=0.0),
    Param("hesitations", 1, "1", "most hesitations per demonstration", default=2,
          type="Integer", source="chosen", min=0, max=100),
    Param("pause", 2, "s", "range of a hesitation's length", default=(0.5, 2.5),
          source="chosen", min=0.0),
    Param("tremor_amplitude", 1, "m", "hand tremor: displacement amplitude", default=0.002,
          source="chosen: a hand's physiological tremor, about 2 mm at 4 to 6 Hz", min=0.0),
    Param("tremor_frequency", 2, "Hz", "hand tremor: range of its frequency",
          default=(4.0, 6.0), source="chosen: with tremor_amplitude", min=0.0),
    Param("final_speed", 1, "m/s", "speed limit on the last leg, onto the handle",
          default=0.03, source="chosen", min=POSITIVE),
    Param("gain", 1, "1/s", "speed asked per metre still to go (and roll rate per radian)",
          default=0.8, source="chosen", min=POSITIVE),
    Param("roll_rate", 1, "rad/s", "largest wrist-roll rate", default=0.3, source="chosen",
          min=0.0),
    Param("switch_distance", 1, "m", "a leg ends this near its point", default=0.03,
          source="chosen", min=POSITIVE),
    Param("close_distance", 1, "m", "the jaws close this near the handle's centre ...",
          default=0.003, source="chosen", min=POSITIVE),
    Param("close_roll", 1, "rad", "... with the roll this near the bar's", default=0.02,
          source="chosen", min=POSITIVE),
    Param("close_time", 1, "s", "from closing to done", default=2.0,
          source="the ARM5E's full jaw stroke (DESIGN 4.2)", min=0.0),
)

UNIT = UnitSpec(name="pilot", description="synthetic pilot teleoperating the end effector "
                "(demonstrations), seeded", ports=PORTS, core=PilotCore, default_step=0.1)
