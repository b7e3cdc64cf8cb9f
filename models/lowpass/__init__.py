"""Six first-order low-pass filters (sensor or actuator lags), tau y' = u - y.

Each step is exact for an input held over the step: y += (1 - exp(-dt / tau)) (u - y).
Six inputs and six outputs in one vector port each: the benchmark's Python unit, and a
lag any system can put on a signal. ``settled`` turns true once every output is within
``settle_tol`` of its input, a natural done-signal for a scenario's ``stop_when``.
"""
from .core import LowpassCore
from ..framework.ports import POSITIVE, Input, Output, Param, UnitSpec

PORTS = (
    # the unit of what it filters: none declared ("" matches any in a connection)
    Input("u", 6, "", "filter inputs"),
    Output("y", 6, "", "filter outputs (state; start value is the initial output)",
           state=True),
    Output("settled", 1, "1", "every |u - y| below settle_tol", type="Boolean",
           default=False, depends_on=("u",)),
    Param("tau", 6, "s", "time constants", default=0.2,
          source="chosen (UWSim thruster lag, DESIGN 4.1)", min=POSITIVE),
    Param("settle_tol", 1, "1", "tolerance of the settled flag", default=1e-3, source="chosen",
          min=0.0),
)

UNIT = UnitSpec(name="lowpass", description="six first-order lags, exact ZOH steps",
                ports=PORTS, core=LowpassCore, default_step=0.01)
