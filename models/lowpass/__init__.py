"""Six first-order low-pass filters (sensor or actuator lags), tau y' = u - y.

Each step is exact for an input held over the step: y += (1 - exp(-dt / tau)) (u - y).
Six inputs and six outputs in one vector port each: the benchmark's Python unit, and a
lag any system can put on a signal.
"""
from .core import LowpassCore
from ..framework.ports import Input, Output, Param, UnitSpec

PORTS = (
    Input("u", 6, "1", "filter inputs"),
    Output("y", 6, "1", "filter outputs (state; start value is the initial output)"),
    Param("tau", 6, "s", "time constants", default=0.2,
          source="chosen (UWSim thruster lag, DESIGN 4.1)"),
)

UNIT = UnitSpec(name="lowpass", description="six first-order lags, exact ZOH steps",
                ports=PORTS, core=LowpassCore, default_step=0.01)
