"""The Girona500 vehicle: 6-DOF rigid body, five thrusters, water current, external wrench.

Notation (Fossen): eta = [x, y, z, phi, theta, psi] (NED position m, ZYX Euler angles rad),
nu = [u, v, w, p, q, r] (body velocity over ground, m/s and rad/s), T thrust per thruster (N),
u normalised thruster setpoint in [-1, 1], v_c water velocity in the world frame (m/s).
Thruster order: surge port, surge starboard, heave bow, heave stern, sway.

The equations and every parameter with its source are in :mod:`models.lib.girona500`; the step is
RK4 with ``substeps`` substeps per unit step, compiled from a CasADi expression
(:mod:`.symbolic`, :mod:`models.lib.ckernel`), with the numpy reference as fall-back.
"""
from ..framework.ports import INT32, POSITIVE, Input, Local, Output, Param, UnitSpec
from ..lib.girona500 import G500
from .core import VehicleCore, kernel_artifacts

_ETA_UNITS = ("m",) * 3 + ("rad",) * 3
_NU_UNITS = ("m/s",) * 3 + ("rad/s",) * 3

PORTS = (
    Input("thrust_cmd", 5, "1", "normalised thruster setpoints in [-1, 1] (saturated beyond): "
          "surge port, surge starboard, heave bow, heave stern, sway"),
    Input("force_ext", 3, "N", "external force at the body origin, world (NED) frame; "
          "scenario events apply perturbations here"),
    Input("torque_ext", 3, "N.m", "external moment about the body origin, world (NED) frame"),
    Input("contact_force", 3, "N", "contact force at the body origin, world frame: the "
          "valve unit's reaction (added to force_ext; a separate input, so that an override "
          "of force_ext cannot erase it)"),
    Input("contact_torque", 3, "N.m", "contact moment about the body origin, world frame "
          "(added to torque_ext)"),
    Input("arm_wrench", 6, ("N",) * 3 + ("N.m",) * 3, "the arm's load on the vehicle: force "
          "and moment about the body origin, world frame (the arm unit's base_wrench; 0 while "
          "its loads are off)"),
    Output("eta", 6, _ETA_UNITS, "pose: NED position, ZYX Euler angles (yaw in [-pi, pi)); "
           "the start value is the initial pose", state=True),
    Output("nu", 6, _NU_UNITS, "body velocity over ground; the start value is the initial one",
           state=True),
    Output("thrust", 5, "N", "actual thrust of each thruster (after lag and saturation); the start "
           "value is the initial thrust", state=True),
    Output("nu_dot", 6, ("m/s2",) * 3 + ("rad/s2",) * 3, "body acceleration at the step's end"),
    Output("current", 3, "m/s", "water velocity, world frame (mean plus Gauss-Markov part)"),
    Output("push", 3, "N", "the random push acting now, world frame (push_rate; 0 between)"),
    Output("energy", 1, "J", "mechanical energy 1/2 nu^T M nu + U(eta); with no thrust and no "
           "current it never increases"),
    *G500.param_ports(),
    Param("current_on", 1, "1", "water current on (false: still water, as the paper's tank)",
          default=False, type="Boolean", tunable=True, source="chosen"),
    Param("current_mean", 3, "m/s", "mean water velocity, world frame",
          default=(0.05, 0.0, 0.0), tunable=True, source="UWSim dynamics_g500.yaml"),
    Param("current_sigma", 3, "m/s", "stationary standard deviation of the Gauss-Markov part",
          default=(0.002, 0.001, 0.001), source="UWSim dynamics_g500.yaml", min=0.0),
    Param("current_time_constant", 1, "s", "correlation time of the Gauss-Markov part",
          default=60.0, source="chosen (slow tidal fluctuation)", min=POSITIVE),
    Param("plant_spread", 1, "1", "the truth's added mass, damping and thrust coefficient "
          "each off the design values (which the autopilot knows) by a factor uniform in "
          "[1 - spread, 1 + spread], drawn from the seed", default=0.0, min=0.0, max=0.99,
          source="chosen: 0, the ideal world (realistic: 0.2, the issue's stated spread; "
          "strip-theory added mass and tank-fitted damping are rarely better known)"),
    Param("reverse_thrust_ratio", 1, "1", "astern thrust over ahead thrust at the same "
          "setpoint", default=1.0, min=0.01, max=1.0,
          source="chosen: 1, symmetric (realistic: 0.7; a ducted thruster's propeller is "
          "pitched for ahead thrust: astern bollard thrust 60 to 80 % of ahead)"),
    Param("dead_band", 1, "1", "setpoints below this (normalised) give no thrust",
          default=0.0, min=0.0, max=0.99,
          source="chosen: 0 (realistic: 0.05, the motor controller's start-up)"),
    Param("push_rate", 1, "1/s", "pushes at random: their mean rate (a Poisson process; "
          "0: none)", default=0.0, min=0.0,
          source="chosen: 0 (realistic: 1/30, one push in a 30 s approach on average)"),
    Param("push_force", 1, "N", "each push's force, horizontal, in a random direction (the "
          "panel's too)", default=0.0, min=0.0,
          source="chosen: 0 (realistic: 150 N, the paper's pushes as valve_grasp_perturbed "
          "makes them, 150 and 240 N)"),
    Param("push_duration", 1, "s", "each push's duration", default=1.0, min=POSITIVE,
          source="chosen: 1 s, as the scenarios' pushes"),
    Param("substeps", 1, "1", "RK4 substeps per unit step", default=2, type="Integer",
          source="chosen: error below 1e-9 m at a 0.01 s unit step (tests)", min=1, max=1000),
    Param("seed", 1, "1", "seed of the current's random process", default=0, type="Integer",
          source="scenario seed", min=0, max=INT32[1]),
    Local("kernel", 1, "1", "1 if the compiled kernel runs, 0 for the numpy reference",
          default=0, type="Integer"),
)

UNIT = UnitSpec(name="vehicle", description="Girona500 AUV: 6-DOF Fossen model, five thrusters, "
                "water current, external wrench", ports=PORTS, core=VehicleCore,
                default_step=0.01, artifacts=kernel_artifacts)
