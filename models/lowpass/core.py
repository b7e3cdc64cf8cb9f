"""Core of the lowpass unit: plain numpy, no FMI."""
from __future__ import annotations

import numpy as np

from ..lib.lti import PerStep


class LowpassCore:
    """y(t + dt) = y + (1 - exp(-dt/tau)) (u - y), u held over the step."""

    def __init__(self, params):
        tau = np.asarray(params["tau"], dtype=float)
        if np.any(tau <= 0):
            raise ValueError(f"tau must be positive, got {tau}")
        self.tau = tau
        self.tol = float(params["settle_tol"])
        self._gain = PerStep(lambda dt: -np.expm1(-dt / self.tau))

    def _settled(self, u):
        return bool(np.max(np.abs(u - self.y)) < self.tol)

    def reset(self, start, inputs):
        self.y = np.array(start["y"], dtype=float)
        return {"y": self.y, "settled": self._settled(inputs["u"])}

    def step(self, t, dt, inputs):
        g = self._gain(dt)
        y = self.y
        u = inputs["u"]
        y += g * (u - y)
        return {"y": y, "settled": self._settled(u)}
