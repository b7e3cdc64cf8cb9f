"""The autopilot: velocity control, station keeping and thruster allocation for the Girona500.

Notation: eta, nu as in the vehicle unit; eta_d = [x_d, y_d, z_d, psi_d] the pose to hold,
nu_d = [u_d, v_d, w_d, r_d] the body velocity requested; the controlled DOFs are surge, sway,
heave and yaw (roll and pitch are left to the restoring moment, paper III-A). Wrenches are
[X, Y, Z, N] (N, N, N, N m). Modes: 0 off, 1 velocity, 2 position (station keeping).

The gains come from an LQR design (python-control) on the nominal model linearised about hover,
computed at initialisation from the parameters below (the same names and sources as the
vehicle's); see :mod:`.core`.
"""
from ..framework.ports import POSITIVE, Input, Output, Param, UnitSpec
from ..lib.girona500 import G500
from .core import AutopilotCore, design_artifacts

_IN = ("mode", "eta_d", "nu_d", "eta", "nu")

PORTS = (
    Input("mode", 1, "1", "0 off (no thrust), 1 velocity control, 2 station keeping",
          type="Integer", default=0, min=0, max=2),
    Input("eta_d", 4, ("m", "m", "m", "rad"), "pose to hold: NED x, y, z and yaw"),
    Input("nu_d", 4, ("m/s", "m/s", "m/s", "rad/s"), "requested surge, sway, heave, yaw rate"),
    Input("eta", 6, ("m",) * 3 + ("rad",) * 3, "estimated pose (navigation, or the truth when "
          "a scenario says so)"),
    Input("nu", 6, ("m/s",) * 3 + ("rad/s",) * 3, "estimated body velocity"),
    Output("thrust_cmd", 5, "1", "normalised thruster setpoints: surge port, surge starboard, "
           "heave bow, heave stern, sway", depends_on=_IN),
    Output("wrench_cmd", 4, ("N", "N", "N", "N.m"), "requested wrench [X, Y, Z, N] before "
           "saturation", depends_on=_IN),
    Output("saturation", 1, "1", "allocation scale factor: 1 unsaturated, < 1 when all thrusts "
           "were scaled down together", default=1.0, depends_on=_IN),
    Output("pose_error", 4, ("m", "m", "m", "rad"), "eta - eta_d in x, y, z (world) and yaw",
           depends_on=_IN),
    Output("position_error", 1, "m", "distance from the pose to hold", depends_on=_IN),
    *G500.param_ports(),
    Param("pose_tolerance", 4, ("m", "m", "m", "rad"), "Bryson tolerance of the pose error "
          "(x, y, z, yaw) in the station-keeping LQR", default=(0.05, 0.05, 0.05, 0.05),
          source="chosen: a 100 N push recovered without saturating", min=POSITIVE),
    Param("velocity_tolerance", 6, ("m/s",) * 3 + ("rad/s",) * 3, "Bryson tolerance of the "
          "body velocity in both LQRs", default=(0.1, 0.1, 0.1, 0.5, 0.5, 0.1),
          source="chosen", min=POSITIVE),
    Param("pose_integral_tolerance", 4, ("m.s", "m.s", "m.s", "rad.s"), "Bryson tolerance of "
          "the integrated pose error", default=(0.1, 0.1, 0.1, 0.1), source="chosen",
          min=POSITIVE),
    Param("velocity_integral_tolerance", 4, ("m", "m", "m", "rad"), "Bryson tolerance of the "
          "integrated velocity error", default=(0.5, 0.5, 0.5, 0.5),
          source="chosen: overshoot under 10 % on a 0.2 m/s surge step",
          min=POSITIVE),
    Param("allocation_weights", 5, "1", "weights W of the pseudo-inverse W^-1 B^T (B W^-1 "
          "B^T)^-1; a larger weight spares that thruster", default=1.0, source="chosen",
          min=POSITIVE),
    Param("anti_windup", 1, "1", "conditional integration while the allocation saturates",
          default=True, type="Boolean", source="chosen"),
)

UNIT = UnitSpec(name="autopilot", description="Girona500 velocity and station-keeping LQR with "
                "integral action, weighted pseudo-inverse thruster allocation",
                ports=PORTS, core=AutopilotCore, default_step=0.05,
                artifacts=lambda: design_artifacts(UNIT))
