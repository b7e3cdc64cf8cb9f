"""Core of the vehicle unit: plain numpy plus the compiled step kernel, no FMI."""
from __future__ import annotations

import math
import warnings
from functools import partial

import numpy as np

from ..framework.shipped import shipped  # an FMU ships its kernel beside this file
from ..lib import ckernel
from ..lib import girona500 as g500
from .symbolic import step_function

DEFAULT_SUBSTEPS = 2


def kernel_name(substeps: int) -> str:
    return f"g500_step_s{substeps}"


def kernel_artifacts() -> dict:
    """The compiled step (default substeps) to ship inside the FMU; none where there is no C
    compiler (the FMU then runs the numpy reference, and says so, about 80 times slower)."""
    n = DEFAULT_SUBSTEPS
    try:
        return ckernel.artifacts(kernel_name(n), partial(step_function, substeps=n))
    except ckernel.KernelError as e:
        warnings.warn(f"vehicle: the FMU is built without its compiled step kernel ({e}); it "
                      "runs the numpy reference instead, about 80 times slower (install gcc, "
                      "or set CC, and rebuild: valvesim build vehicle --force)",
                      RuntimeWarning, stacklevel=2)
        return {}


class VehicleCore:
    """Girona500 truth model; one :meth:`step` integrates one unit step.

    Parameters: the fields of :class:`models.lib.girona500.G500` plus the current's and the
    integrator's (see the port table). ``use_kernel=False`` forces the numpy reference.
    """

    def __init__(self, params, use_kernel: bool = True):
        self.p = g500.G500.from_params(params)
        self.substeps = int(params.get("substeps", DEFAULT_SUBSTEPS))
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {self.substeps}")
        self.sigma_c = np.asarray(params.get("current_sigma", (0.0, 0.0, 0.0)), dtype=float)
        self.T_c = float(params.get("current_time_constant", 60.0))
        if np.any(self.sigma_c < 0) or self.T_c <= 0:
            raise ValueError("current_sigma must be >= 0 and current_time_constant > 0")
        self.rng = np.random.default_rng(int(params.get("seed", 0)))
        self.tune(params)
        self.kernel = None
        if use_kernel:
            n = self.substeps
            self.kernel = ckernel.load(kernel_name(n), partial(step_function, substeps=n),
                                       shipped_dir=shipped(__file__))
            if self.kernel is None:
                warnings.warn("vehicle: no compiled step kernel ("
                              + ckernel.LAST_ERROR.get(kernel_name(n), "unknown reason")
                              + "); the numpy reference runs instead, about 80 times slower",
                              RuntimeWarning, stacklevel=2)
        if self.kernel is not None:
            k = self.kernel
            self._x0, self._T0, self._u, self._vc, self._w, prm, self._dt = k.inputs
            prm[:] = g500.kernel_vector(self.p)
            x1, T1, nu_dot, energy = k.outputs
            self._x1, self._T1 = x1, T1
            self._out = {"eta": x1[:6], "nu": x1[6:], "thrust": T1, "nu_dot": nu_dot,
                         "current": self._vc, "energy": 0.0}
            self._energy = energy

    def tune(self, params):
        """Tunable parameters: the current's switch and mean."""
        self.current_on = bool(params.get("current_on", False))
        self.mean_c = np.asarray(params.get("current_mean", (0.0, 0.0, 0.0)), dtype=float)

    # -------------------------------------------------------------------------- helpers
    def _water(self, dt):
        """Advance the Gauss-Markov part exactly over dt; the water velocity (world)."""
        if not self.current_on:
            return np.zeros(3)
        if np.any(self.sigma_c > 0):
            a = math.exp(-dt / self.T_c)
            self.n_c = a * self.n_c + self.sigma_c * math.sqrt(1 - a * a) * \
                self.rng.standard_normal(3)
        return self.mean_c + self.n_c

    def reset(self, start, inputs):
        self.eta = np.array(start["eta"], dtype=float)
        self.nu = np.array(start["nu"], dtype=float)
        self.T = np.array(start["thrust"], dtype=float)
        # the fluctuation starts from its stationary distribution (seeded)
        self.n_c = self.sigma_c * self.rng.standard_normal(3)
        v_c = self.mean_c + self.n_c if self.current_on else np.zeros(3)
        tau = self.p.thruster_matrix() @ self.T + g500.body_wrench(
            self.eta, self._wrench(inputs))
        _, nu_dot = g500.derivative(self.p, self.eta, self.nu, tau, v_c)
        out = {"eta": self.eta.copy(), "nu": self.nu.copy(), "thrust": self.T.copy(),
               "nu_dot": nu_dot, "current": v_c, "energy": g500.energy(self.p, self.eta, self.nu),
               "kernel": int(self.kernel is not None)}
        if self.kernel is not None:
            self._x0[:6] = self.eta
            self._x0[6:] = self.nu
            self._T0[:] = self.T
        return out

    @staticmethod
    def _wrench(inputs) -> np.ndarray:
        """The external wrench (6,, world frame, about the body origin): the scenario's
        force_ext and torque_ext plus the contact's."""
        return np.concatenate([inputs["force_ext"] + inputs["contact_force"],
                               inputs["torque_ext"] + inputs["contact_torque"]])

    def step(self, t, dt, inputs):
        v_c = self._water(dt)
        k = self.kernel
        if k is None:
            return self._step_reference(dt, inputs, v_c)
        self._vc[:] = v_c
        self._u[:] = inputs["thrust_cmd"]
        w = self._w
        w[:3] = inputs["force_ext"]
        w[:3] += inputs["contact_force"]
        w[3:] = inputs["torque_ext"]
        w[3:] += inputs["contact_torque"]
        self._dt[0] = dt
        k()
        self._x0[:] = self._x1
        self._T0[:] = self._T1
        out = self._out
        out["energy"] = self._energy.item()
        return out

    def _step_reference(self, dt, inputs, v_c):
        w = self._wrench(inputs)
        self.eta, self.nu, self.T, nu_dot = g500.rk4_step(
            self.p, self.eta, self.nu, self.T, inputs["thrust_cmd"], v_c, w, dt, self.substeps)
        return {"eta": self.eta, "nu": self.nu, "thrust": self.T, "nu_dot": nu_dot,
                "current": v_c, "energy": g500.energy(self.p, self.eta, self.nu)}
