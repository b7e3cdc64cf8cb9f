"""Core of the autopilot unit: LQR velocity and station-keeping control, thruster allocation.

Design (at initialisation, from the nominal vehicle parameters):

1. The reference model of :mod:`models.lib.girona500` is linearised about hover (eta = 0, nu = 0,
   the restoring force balanced) by central differences: x_dot = A x + B tau, x = [eta; nu].
2. The thruster allocation of the controlled DOFs [X, Y, Z, N] is the weighted pseudo-inverse
   B_c^+ = W^-1 B_c^T (B_c W^-1 B_c^T)^-1 of their rows of the allocation matrix; the plant
   input is then B_thr B_c^+ tau_4, which also shows the roll and pitch moments it makes.
3. Each mode's design model augments the plant with the thruster lag (one first-order lag per
   controlled DOF, time constant tau_T) and integrators of the tracked errors; python-control's
   ``lqr`` gives the gain with Bryson's weights: Q_ii = 1/tolerance^2, R_ii = 1/wrench_max^2
   (wrench_max from the thruster geometry).

Run time: tau_cmd = tau_ff - K [x - x_ref; tau_hat - tau_ff; z], with tau_ff the model's
steady wrench at the reference (restoring force plus damping at the requested velocity) and
tau_hat the wrench the thrusters are producing, estimated by running their lag on the commands.
Anti-windup by conditional integration: an integrator does not grow while the allocation
saturates (one of round-off size, ``Z_ROUNDOFF``, counts as zero and may). Saturation scales
all thrusts by one factor, which keeps the wrench's direction.
"""
from __future__ import annotations

import math

import numpy as np

from ..framework.shipped import shipped  # an FMU ships its default designs beside this file
from ..lib import designcache
from ..lib import girona500 as g500
from ..lib.gnc import ssa

MODE_OFF, MODE_VELOCITY, MODE_POSITION = 0, 1, 2
# an integrator this small (m s or rad s) is round-off, not a sign: 1 um held for 1 us
Z_ROUNDOFF = 1e-12
DOF = (0, 1, 2, 5)  # controlled DOFs in nu and tau: surge, sway, heave, yaw


def linearise(p: g500.G500, eps: float = 1e-6):
    """(A (12, 12), B (12, 6)) of x = [eta; nu] about hover, by central differences."""
    tau0 = g500.restoring(p, np.zeros(6))
    M_inv = np.linalg.inv(p.M())

    def f(x, tau):
        ed, nd = g500.derivative(p, x[:6], x[6:], tau, (0.0, 0.0, 0.0), M_inv)
        return np.concatenate([ed, nd])

    A = np.zeros((12, 12))
    for j in range(12):
        dx = np.zeros(12)
        dx[j] = eps
        A[:, j] = (f(dx, tau0) - f(-dx, tau0)) / (2 * eps)
    B = np.zeros((12, 6))
    for j in range(6):
        dt = np.zeros(6)
        dt[j] = eps
        B[:, j] = (f(np.zeros(12), tau0 + dt) - f(np.zeros(12), tau0 - dt)) / (2 * eps)
    return A, B


def allocation(p: g500.G500, weights) -> np.ndarray:
    """Weighted pseudo-inverse (5, 4) mapping [X, Y, Z, N] to thrusts (N)."""
    Bc = p.thruster_matrix()[list(DOF)]
    W_inv = np.diag(1.0 / np.asarray(weights, dtype=float))
    return W_inv @ Bc.T @ np.linalg.inv(Bc @ W_inv @ Bc.T)


def wrench_max(p: g500.G500, B_pinv) -> np.ndarray:
    """Largest wrench per controlled DOF alone that the allocation delivers unsaturated."""
    return p.max_thrust / np.abs(B_pinv).max(axis=0)


def design(A, Bu, tau_T, keep, track, tol_state, tol_int, r_scale):
    """LQR gain for the plant x_dot = A x + Bu tau_4 with the thruster lag and integrators.

    keep: indices of x = [eta; nu] in the design state; track: indices (into x) whose errors
    are integrated; tol_state (len(keep)), tol_int (len(track)): Bryson tolerances (inf: not
    weighted); r_scale (4): wrench_max. Returns K (4, len(keep) + 4 + len(track)) for the state
    [x_keep; tau_4; z]. The gain is looked up by the hash of (Aa, Ba, Q, R) first
    (:mod:`models.lib.designcache`): python-control is imported only for a new design.
    """
    Aa, Ba = design_model(A, Bu, tau_T, keep, track)
    q = np.concatenate([1.0 / np.asarray(tol_state, dtype=float) ** 2, np.zeros(4),
                        1.0 / np.asarray(tol_int, dtype=float) ** 2])
    R = np.diag(1.0 / np.asarray(r_scale, dtype=float) ** 2)
    Q = np.diag(q)
    return designcache.cached("lqr", (Aa, Ba, Q, R), lambda: lqr_gain(Aa, Ba, Q, R),
                              shipped_dir=shipped(__file__))


def design_model(A, Bu, tau_T, keep, track):
    """(Aa, Ba) of the design model: the plant's ``keep`` states, the thruster lag on the four
    wrench components and the integrators of the ``track`` errors; state [x_keep; tau_4; z]."""
    n, m, ni = len(keep), 4, len(track)
    N = n + m + ni
    Aa = np.zeros((N, N))
    Aa[:n, :n] = A[np.ix_(keep, keep)]
    Aa[:n, n:n + m] = Bu[keep]
    Aa[n:n + m, n:n + m] = -np.eye(m) / tau_T
    for i, j in enumerate(track):
        Aa[n + m + i, keep.index(j)] = 1.0
    Ba = np.zeros((N, m))
    Ba[n:n + m] = np.eye(m) / tau_T
    return Aa, Ba


def lqr_gain(A, B, Q, R) -> np.ndarray:
    """python-control's continuous LQR gain K of u = -K x (the design tool, uncached)."""
    import control
    K, _, _ = control.lqr(A, B, Q, R)
    return np.asarray(K, dtype=float)


def design_artifacts(unit) -> dict:
    """``designs.json`` with the default parameters' gains (of the port table ``unit``'s
    defaults), to ship inside the FMU."""
    with designcache.recording() as entries:
        unit.make_core()
    return {designcache.SHIPPED: designcache.shipped_file(entries)}


# indices into x = [eta; nu]
_POS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]       # position mode: the whole state
_POS_TRACK = [0, 1, 2, 5]                            # x, y, z, psi
_VEL = [3, 4, 6, 7, 8, 9, 10, 11]                    # velocity mode: roll, pitch and nu
_VEL_TRACK = [6, 7, 8, 11]                           # u, v, w, r


class AutopilotCore:
    """Velocity control (mode 1) and station keeping (mode 2); mode 0 commands no thrust."""

    def __init__(self, params):
        self.p = p = g500.G500.from_params(params)
        self.B_thr = p.thruster_matrix()
        w = np.asarray(params["allocation_weights"], dtype=float)
        if np.any(w <= 0):
            raise ValueError(f"allocation_weights must be > 0, got {w}")
        self.B_pinv = allocation(p, w)
        self.Bc = self.B_thr[list(DOF)]
        self.wrench_max = wrench_max(p, self.B_pinv)
        self.anti_windup = bool(params["anti_windup"])
        self.D_l = np.array(p.damping_linear)
        self.D_q = np.array(p.damping_quadratic)
        for name in ("pose_tolerance", "velocity_tolerance", "pose_integral_tolerance",
                     "velocity_integral_tolerance"):
            if np.any(np.asarray(params[name], dtype=float) <= 0):
                raise ValueError(f"{name} must be > 0 (Bryson tolerances), got {params[name]}")
        A, B6 = linearise(p)
        Bu = B6 @ self.B_thr @ self.B_pinv
        tau_T = p.thruster_time_constant
        tol_p = np.concatenate([params["pose_tolerance"][:3], [math.inf, math.inf],
                                params["pose_tolerance"][3:], params["velocity_tolerance"]])
        self.K_pos = design(A, Bu, tau_T, _POS, _POS_TRACK, tol_p,
                            params["pose_integral_tolerance"], self.wrench_max)
        tol_v = np.concatenate([[math.inf, math.inf], params["velocity_tolerance"]])
        self.K_vel = design(A, Bu, tau_T, _VEL, _VEL_TRACK, tol_v,
                            params["velocity_integral_tolerance"], self.wrench_max)
        self.A, self.Bu = A, Bu
        self.mode = MODE_OFF

    # ---------------------------------------------------------------------------- pieces
    def allocate(self, tau4):
        """Thrusts (5,) for the wrench tau4 = [X, Y, Z, N], all scaled by one factor s <= 1 if
        any would exceed T_max (the direction of the wrench is kept); returns (T, s)."""
        T = self.B_pinv @ tau4
        peak = np.abs(T).max()
        s = 1.0 if peak <= self.p.max_thrust else self.p.max_thrust / peak
        return T * s, s

    def feedforward(self, eta, nu_ref):
        """Steady wrench [X, Y, Z, N] at the reference velocity: damping plus restoring."""
        D = self.D_l + self.D_q * np.abs(nu_ref)
        tau = D * nu_ref + g500.restoring(self.p, eta)
        return tau[list(DOF)]

    def reset(self, start, inputs):
        self.T_hat = np.zeros(5)
        self.z = np.zeros(4)
        self.mode = MODE_OFF
        return self._control(0.0, inputs, integrate=False)

    def step(self, t, dt, inputs):
        # the thrust produced over the last step, from the commands sent (the thrusters' lag)
        a = -math.expm1(-dt / self.p.thruster_time_constant)
        self.T_hat += a * (self.T_cmd - self.T_hat)
        return self._control(dt, inputs, integrate=True)

    def _control(self, dt, inputs, integrate):
        mode = int(inputs["mode"])
        if mode not in (MODE_OFF, MODE_VELOCITY, MODE_POSITION):
            raise ValueError(f"mode must be 0 (off), 1 (velocity) or 2 (position), got {mode}")
        if mode != self.mode:
            self.z[:] = 0.0  # a new mode starts its integrators from zero
            self.mode = mode
        eta = np.asarray(inputs["eta"], dtype=float)
        nu = np.asarray(inputs["nu"], dtype=float)
        eta_d = np.asarray(inputs["eta_d"], dtype=float)
        psi = eta[5]
        c, s = math.cos(psi), math.sin(psi)
        e_world = np.array([eta[0] - eta_d[0], eta[1] - eta_d[1], eta[2] - eta_d[2],
                            float(ssa(psi - eta_d[3]))])
        tau_hat = self.Bc @ self.T_hat
        if mode == MODE_OFF:
            tau = np.zeros(4)
        else:
            if mode == MODE_POSITION:
                nu_ref = np.zeros(6)
                e = e_world
                e_b = np.array([c * e[0] + s * e[1], -s * e[0] + c * e[1], e[2], e[3]])
                z_b = np.array([c * self.z[0] + s * self.z[1], -s * self.z[0] + c * self.z[1],
                                self.z[2], self.z[3]])
                tau_ff = self.feedforward(eta, nu_ref)
                x = np.concatenate([e_b[:3], eta[3:5], e_b[3:], nu])
                K = self.K_pos
            else:
                nu_d = np.asarray(inputs["nu_d"], dtype=float)
                nu_ref = np.array([nu_d[0], nu_d[1], nu_d[2], 0.0, 0.0, nu_d[3]])
                e = (nu - nu_ref)[list(DOF)]
                z_b = self.z
                tau_ff = self.feedforward(eta, nu_ref)
                x = np.concatenate([eta[3:5], nu - nu_ref])
                K = self.K_vel
            tau = tau_ff - K @ np.concatenate([x, tau_hat - tau_ff, z_b])
        T, scale = self.allocate(tau)
        if integrate and mode != MODE_OFF:
            de = e * dt
            if self.anti_windup and scale < 1.0:
                # conditional integration: while saturated, an integrator may only shrink. An
                # integrator of round-off size (|z| <= Z_ROUNDOFF: 1e-32 after holding station
                # at rest) has no sign: with sign(z) of the round-off, the same run flipped one
                # saturated second of integration between two CPUs (ekf_consistency, 1e-3 m)
                z_sign = np.where(np.abs(self.z) > Z_ROUNDOFF, np.sign(self.z), 0.0)
                de = np.where(np.sign(de) == z_sign, 0.0, de)
            self.z += de
        self.T_cmd = T
        return {"thrust_cmd": self.p.setpoint(T), "wrench_cmd": tau, "saturation": scale,
                "pose_error": e_world, "position_error": float(np.linalg.norm(e_world[:3]))}
