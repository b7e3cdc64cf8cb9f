"""Core of the oscillator unit: plain numpy, no FMI."""
from __future__ import annotations

import numpy as np

from ..lib.lti import PerStep, zoh_discretise


class OscillatorCore:
    """State (x, v); inputs (x_other, f_ext) held over each step."""

    def __init__(self, params):
        self.tune(params)

    def tune(self, params):
        m, k, c, kc = (params[n] for n in ("mass", "stiffness", "damping", "coupling"))
        if m <= 0:
            raise ValueError(f"mass must be positive, got {m}")
        self.m, self.k, self.c, self.kc = m, k, c, kc
        self.A = np.array([[0.0, 1.0], [-(k + kc) / m, -c / m]])
        self.B = np.array([[0.0, 0.0], [kc / m, 1.0 / m]])
        self._zoh = PerStep(lambda dt: zoh_discretise(self.A, self.B, dt))

    def _outputs(self, x_other):
        x, v = self.s
        return {"x": x, "v": v, "f_coupling": self.kc * (x_other - x),
                "energy": 0.5 * self.m * v * v + 0.5 * self.k * x * x}

    def reset(self, start, inputs):
        self.s = np.array([start["x"], start["v"]], dtype=float)
        return self._outputs(inputs["x_other"])

    def step(self, t, dt, inputs):
        Ad, Bd = self._zoh(dt)
        u = np.array([inputs["x_other"], inputs["f_ext"]])
        self.s = Ad @ self.s + Bd @ u
        return self._outputs(inputs["x_other"])
