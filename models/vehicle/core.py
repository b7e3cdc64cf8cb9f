"""Core of the vehicle unit: plain numpy plus the compiled step kernel, no FMI."""
from __future__ import annotations

import math
import warnings
from dataclasses import replace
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


MISMATCHED = ("added_mass", "damping_linear", "damping_quadratic", "thrust_coefficient")


def plant_draw(spread: float, rng) -> dict:
    """Factors on the plant's added mass, damping (linear, quadratic; per axis) and thrust
    coefficient, each uniform in [1 - spread, 1 + spread]."""
    return {"added_mass": rng.uniform(1 - spread, 1 + spread, 6),
            "damping_linear": rng.uniform(1 - spread, 1 + spread, 6),
            "damping_quadratic": rng.uniform(1 - spread, 1 + spread, 6),
            "thrust_coefficient": float(rng.uniform(1 - spread, 1 + spread))}


def mismatched(p: g500.G500, factors: dict) -> g500.G500:
    """The parameters ``p`` with the factors applied."""
    kw = {k: tuple(float(a * b) for a, b in zip(getattr(p, k), factors[k]))
          for k in MISMATCHED[:3]}
    kw["thrust_coefficient"] = p.thrust_coefficient * factors["thrust_coefficient"]
    return replace(p, **kw)


def thruster_response(u, reverse: float, dead_band: float) -> np.ndarray:
    """The setpoints a symmetric thruster would need for the thrust the real ones give at
    ``u``: none within the dead band, ``reverse`` of the forward thrust astern (thrust goes
    as the square of the setpoint, so the setpoint scales by its square root)."""
    u = np.clip(np.asarray(u, dtype=float), -1.0, 1.0)
    out = np.where(u < 0, math.sqrt(reverse) * u, u) if reverse != 1.0 else u.copy()
    if dead_band > 0:
        out[np.abs(u) < dead_band] = 0.0
    return out


class RandomPushes:
    """Pushes at random: a Poisson process of ``rate`` per second; each a world-frame force of
    ``force`` newtons, horizontal, in a direction uniform in azimuth, held for ``duration``
    seconds (off at rate 0). Drawn from its own generator ([54, seed])."""

    def __init__(self, rate: float, force: float, duration: float, seed: int):
        if rate < 0 or force < 0 or duration <= 0:
            raise ValueError("push_rate and push_force must be >= 0, push_duration > 0")
        self.rate, self.force, self.duration = rate, force, duration
        self.on = rate > 0 and force > 0
        self.rng = np.random.default_rng([54, seed])
        self.t = 0.0
        self.next = self.rng.exponential(1.0 / rate) if self.on else math.inf
        self.until = -1.0
        self.now = np.zeros(3)

    def at(self, t: float) -> np.ndarray:
        """The push acting over the step from t (zeros between pushes)."""
        if t >= self.next - 1e-9:
            a = self.rng.uniform(-math.pi, math.pi)
            self.now = self.force * np.array([math.cos(a), math.sin(a), 0.0])
            self.until = self.next + self.duration
            self.next += self.duration + self.rng.exponential(1.0 / self.rate)
        if t >= self.until - 1e-9:
            self.now = np.zeros(3)
        return self.now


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
        # the realistic world: the truth off the autopilot's design values by a seeded draw,
        # the thrusters weaker in reverse and dead about zero (all off: the ideal world)
        self.spread = float(params.get("plant_spread", 0.0))
        self.factors = plant_draw(self.spread, np.random.default_rng(
            [49, int(params.get("seed", 0))])) if self.spread > 0 else None
        if self.factors is not None:
            self.p = mismatched(self.p, self.factors)
        self._pushes = (float(params.get("push_rate", 0.0)), float(params.get("push_force", 0.0)),
                        float(params.get("push_duration", 1.0)), int(params.get("seed", 0)))
        self.pushes = RandomPushes(*self._pushes)  # checked here, drawn afresh at each reset
        self.reverse = float(params.get("reverse_thrust_ratio", 1.0))
        self.dead_band = float(params.get("dead_band", 0.0))
        if not 0 < self.reverse <= 1 or not 0 <= self.dead_band < 1 or not 0 <= self.spread < 1:
            raise ValueError("reverse_thrust_ratio must be in (0, 1], dead_band and "
                             "plant_spread in [0, 1)")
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
                         "current": self._vc, "energy": 0.0, "push": np.zeros(3)}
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
        self.pushes = RandomPushes(*self._pushes)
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
               "kernel": int(self.kernel is not None), "push": self.pushes.now}
        if self.kernel is not None:
            self._x0[:6] = self.eta
            self._x0[6:] = self.nu
            self._T0[:] = self.T
        return out

    def _wrench(self, inputs) -> np.ndarray:
        """The external wrench (6,, world frame, about the body origin): the scenario's
        force_ext and torque_ext plus the contact's and the arm's."""
        return np.concatenate([inputs["force_ext"] + inputs["contact_force"],
                               inputs["torque_ext"] + inputs["contact_torque"]]) \
            + inputs["arm_wrench"]

    def step(self, t, dt, inputs):
        v_c = self._water(dt)
        k = self.kernel
        if k is None:
            return self._step_reference(dt, inputs, v_c, t)
        self._vc[:] = v_c
        self._u[:] = self._command(inputs)
        w = self._w
        w[:3] = inputs["force_ext"]
        w[:3] += inputs["contact_force"]
        w[3:] = inputs["torque_ext"]
        w[3:] += inputs["contact_torque"]
        w += inputs["arm_wrench"]
        if self.pushes.on:
            w[:3] += self.pushes.at(t)
        self._dt[0] = dt
        k()
        self._x0[:] = self._x1
        self._T0[:] = self._T1
        out = self._out
        out["energy"] = self._energy.item()
        out["push"] = self.pushes.now
        return out

    def _command(self, inputs):
        u = inputs["thrust_cmd"]
        if self.reverse == 1.0 and self.dead_band == 0.0:
            return u
        return thruster_response(u, self.reverse, self.dead_band)

    def _step_reference(self, dt, inputs, v_c, t):
        w = self._wrench(inputs)
        if self.pushes.on:
            w[:3] += self.pushes.at(t)
        self.eta, self.nu, self.T, nu_dot = g500.rk4_step(
            self.p, self.eta, self.nu, self.T, self._command(inputs), v_c, w, dt, self.substeps)
        return {"eta": self.eta, "nu": self.nu, "thrust": self.T, "nu_dot": nu_dot,
                "current": v_c, "energy": g500.energy(self.p, self.eta, self.nu),
                "push": self.pushes.now}
