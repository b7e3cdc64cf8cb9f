"""A third-party-style FMI 3.0 co-simulation FMU written in Python, built with pythonfmu3 for
valvesim's tests (``pythonfmu3 build -f fmus/python3/tank.py``): a tank draining through an
outlet at its bottom (Torricelli), fed by an inflow; it ends the simulation when it is empty.

    A dh/dt = q_in - k sqrt(h)

With no inflow the level is exact: sqrt(h(t)) = sqrt(h0) - k t / (2 A), empty at
t = 2 A sqrt(h0) / k. With an inflow each step takes 20 RK4 substeps.
"""
import math

from pythonfmu3 import Fmi3Causality, Fmi3Initial, Fmi3Slave, Fmi3StepResult, Fmi3Variability
from pythonfmu3 import Boolean, Float64, Int32, String
from pythonfmu3.unit import Unit


class Tank(Fmi3Slave):

    author = "valvesim"
    description = "a tank draining through its outlet (Torricelli); empty, it ends the run"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.level = 1.0
        self.inflow = 0.0
        self.area = 1.0
        self.outlet = 0.1
        self.empty = False
        self.steps = 0
        self.label = "tank"
        self.state = "tank: filled"
        self.register_units([Unit("m", m=1), Unit("m2", m=2), Unit("m3/s", m=3, s=-1)])
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("level", causality=Fmi3Causality.output, start=1.0,
                                       initial=Fmi3Initial.exact,
                                       variability=Fmi3Variability.continuous, unit="m",
                                       description="the water's height in the tank"))
        self.register_variable(Float64("inflow", causality=Fmi3Causality.input, start=0.0,
                                       variability=Fmi3Variability.continuous, unit="m3/s",
                                       description="what flows in"))
        self.register_variable(Float64("area", causality=Fmi3Causality.parameter, start=1.0,
                                       variability=Fmi3Variability.fixed, unit="m2",
                                       description="the tank's cross-section"))
        self.register_variable(Float64("outlet", causality=Fmi3Causality.parameter,
                                       start=0.1, variability=Fmi3Variability.fixed,
                                       description="the outlet's coefficient k [m2.5/s]"))
        self.register_variable(Boolean("empty", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.discrete,
                                       description="the tank ran dry"))
        self.register_variable(Int32("steps", causality=Fmi3Causality.output,
                                     variability=Fmi3Variability.discrete,
                                     description="steps taken"))
        self.register_variable(String("label", causality=Fmi3Causality.parameter,
                                      variability=Fmi3Variability.fixed, start="tank",
                                      description="the tank's name"))
        self.register_variable(String("state", causality=Fmi3Causality.output,
                                      variability=Fmi3Variability.discrete,
                                      description="LABEL: filled, draining or empty"))

    def exit_initialization_mode(self):
        self.state = f"{self.label}: filled"

    def _rate(self, h: float) -> float:
        return (self.inflow - self.outlet * math.sqrt(max(h, 0.0))) / self.area

    def do_step(self, current_time, step_size):
        self.steps += 1
        if self.inflow == 0.0:  # exact
            root = math.sqrt(max(self.level, 0.0)) - self.outlet * step_size / (2 * self.area)
            self.level = root * root if root > 0.0 else 0.0
        else:
            dt = step_size / 20
            for _ in range(20):
                h = self.level
                k1 = self._rate(h)
                k2 = self._rate(h + 0.5 * dt * k1)
                k3 = self._rate(h + 0.5 * dt * k2)
                k4 = self._rate(h + dt * k3)
                self.level = max(0.0, h + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
        self.empty = self.level <= 0.0
        self.state = f"{self.label}: " + ("empty" if self.empty else "draining")
        return Fmi3StepResult(terminateSimulation=self.empty)
