"""A mass on a spring and damper, coupled by a second spring to a neighbour.

Two of these, each the other's neighbour, make the classic two-mass oscillator that
co-simulation papers split across two subsystems (e.g. Busch, "Continuous approximation
techniques for co-simulation methods", 2016; Schweizer et al. 2015):

    m x'' = -k x - c x' + k_c (x_other - x) + f_ext

with ``x_other`` and ``f_ext`` held over a step (zero-order hold, as a co-simulation master
delivers them). The core integrates that step exactly (matrix exponential of the augmented
system), so any error in a coupled run is the coupling's, not the integrator's.
"""
from .core import OscillatorCore
from ..framework.ports import POSITIVE, Input, Local, Output, Param, UnitSpec

PORTS = (
    Input("x_other", 1, "m", "position of the coupled neighbour"),
    Input("f_ext", 1, "N", "external force on the mass"),
    Output("x", 1, "m", "position of the mass (its start value is the initial position)",
           state=True),
    Output("v", 1, "m/s", "velocity of the mass (its start value is the initial velocity)",
           state=True),
    Output("f_coupling", 1, "N", "force of the coupling spring on the mass, k_c (x_other - x)",
           depends_on=("x_other",)),
    Local("energy", 1, "J", "kinetic plus potential energy of the mass and its wall spring"),
    Param("mass", 1, "kg", "mass", default=1.0, source="chosen (unit benchmark)",
          min=POSITIVE),
    Param("stiffness", 1, "N/m", "spring to the wall", default=10.0,
          source="chosen (unit benchmark)", min=0.0),
    Param("damping", 1, "N s/m", "damper to the wall", default=0.0,
          source="chosen (unit benchmark)", tunable=True, min=0.0),
    Param("coupling", 1, "N/m", "coupling spring to the neighbour", default=5.0,
          source="chosen (unit benchmark)", min=0.0),
)

UNIT = UnitSpec(
    name="oscillator",
    description="mass-spring-damper with a coupling spring to a neighbour, exact ZOH steps",
    ports=PORTS,
    core=OscillatorCore,
    default_step=0.01,
)
