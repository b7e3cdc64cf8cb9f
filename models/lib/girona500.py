"""The Girona500 AUV: one parameter set with sources, and the numpy reference of its dynamics.

Both the ``vehicle`` unit (the truth) and the ``autopilot`` unit (its nominal model, for the
controller design and the thruster allocation) take their parameters from :class:`G500`, so a
number is declared once, with its unit and source (DESIGN section 4.1).

Model (Fossen 2021, eqs. 6.2-6.4 and 10.x; frames NED world and body x forward, y starboard,
z down; body origin at the centre of buoyancy)::

    eta_dot = J(eta) nu
    M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta) + M_A nu_c_dot
    M = M_RB + M_A,  nu_r = nu - nu_c,  nu_c = [R^T v_c; 0],  nu_c_dot = [-S(omega) R^T v_c; 0]

with v_c the water velocity in the world frame, held constant over an integration step (an
irrotational current; Fossen 2021, section 10.3). Integrating nu (over ground) rather than nu_r
keeps the ground velocity continuous when the current changes. D(nu_r) = diag(D_l) +
diag(D_q |nu_r|). tau sums the thrusters' wrench B_thr T and any external wrench.

Inertia. UWSim's dynamics_g500.yaml gives an isotropic 8 kg m^2, which is m r^2 of a 98 kg sphere
of radius 0.286 m: the file is a copy of the ODIN model. A 1.5 x 1 x 1 m frame of three hulls
has 11 to 38 kg m^2 depending on where its mass sits, and different values per axis; with 8
kg m^2 the thrusters' yaw moment and the arm's reactions would spin the vehicle several times too
fast. The inertia here, diag(23, 26.5, 19) kg m^2 about the CG, is derived from Stonefish's
internal hull masses (DESIGN 4.1).

Thrusters (order everywhere: surge port, surge starboard, heave bow, heave stern, sway): thrust
T = k_t n |n| with n = n_max u for a normalised setpoint u in [-1, 1] (UWSim), a first-order lag
tau_T T_dot = T_cmd - T on the thrust (so a step reaches 63 % at tau_T), and saturation of u.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import params as _params
from .gnc import Rzyx, Smtrx, Tzyx, gvect, m2c, rigid_body_mass
from .integrators import rk4

UWSIM = "UWSim dynamics_g500.yaml (uji-ros-pkg/underwater_simulation)"
STONEFISH = "stonefish_ros data/scenarios/girona500_eca.scn"


_p = _params.sourced
_p_pos = _params.POSITIVE


@dataclass(frozen=True)
class G500(_params.Sourced):
    """Girona500 parameters (DESIGN 4.1). Vectors are tuples; see the module docstring."""

    mass: float = _p(140.0, "kg", "rigid-body mass (dry, basic configuration)",
                     "Ribas et al. 2012 (IEEE/ASME T-Mech 17(1))", min=_p_pos)
    size: tuple = _p((1.5, 1.0, 1.0), "m", "hull envelope (length, width, height); "
                     "inertia_cg assumes the frame's mass spread over it",
                     "Ribas et al. 2012; cola2 vehicle_info (length 1.5, width 1)", min=_p_pos)
    inertia_cg: tuple = _p((23.0, 26.5, 19.0), "kg.m2", "principal inertia about the CG",
                           "derived: Stonefish hull masses (" + STONEFISH + ") plus 30 kg of "
                           "frame over the 1.5 x 1 x 1 m envelope; UWSim's 8 kg m^2 is a sphere's",
                           min=_p_pos)
    r_g: tuple = _p((0.0, 0.0, 0.28), "m", "centre of gravity in the body frame",
                    "derived from the Stonefish hull layout (" + STONEFISH + ")")
    r_b: tuple = _p((0.0, 0.0, 0.0), "m", "centre of buoyancy in the body frame",
                    "chosen: body origin at the CB")
    volume: float = _p(0.13804, "m3", "displaced volume (B = 1.011 W)",
                       "derived from Stonefish's buoyant hulls (" + STONEFISH + ")", min=_p_pos)
    rho: float = _p(1025.0, "kg/m3", "water density", "sea water", min=_p_pos)
    gravity: float = _p(9.81, "m/s2", "gravitational acceleration", "standard", min=_p_pos)
    added_mass: tuple = _p((14.0, 142.0, 142.0, 30.0, 10.0, 10.0), "kg,kg,kg,kg.m2,kg.m2,kg.m2",
                           "diagonal added mass M_A",
                           "derived by strip theory on the three hulls (r = 0.13 m; lengths "
                           "0.6, 1.0, 1.0 m), surge about 10 % of the displaced mass", min=0.0)
    damping_linear: tuple = _p((0.0, 0.0, 0.0, 130.0, 130.0, 130.0),
                               "N.s/m,N.s/m,N.s/m,N.m.s/rad,N.m.s/rad,N.m.s/rad",
                               "linear damping D_l", UWSIM, min=0.0)
    damping_quadratic: tuple = _p((148.0, 148.0, 148.0, 180.0, 180.0, 180.0),
                                  "kg/m,kg/m,kg/m,kg.m2,kg.m2,kg.m2",
                                  "quadratic damping D_q", UWSIM, min=0.0)
    thruster_position: tuple = _p((-0.3297, -0.2587, -0.021, -0.3297, 0.2587, -0.021,
                                   0.5347, 0.0, -0.3137, -0.5827, 0.0, -0.3137,
                                   -0.0627, 0.0307, -0.021), "m",
                                  "thruster positions (x, y, z) x 5: surge port, surge "
                                  "starboard, heave bow, heave stern, sway", STONEFISH)
    thruster_direction: tuple = _p((1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
                                    0.0, 0.0, 1.0, 0.0, 1.0, 0.0), "1",
                                   "thrust directions (unit vectors) x 5, same order", STONEFISH,
                                   min=-1.0, max=1.0)
    thrust_coefficient: float = _p(6.835e-5, "N", "k_t of T = k_t n |n| (n = n_max u)", UWSIM,
                                   min=_p_pos)
    n_max: float = _p(1500.0, "1", "n at full setpoint u = 1 (so T_max = 153.8 N)", UWSIM,
                      min=_p_pos)
    thruster_time_constant: float = _p(0.2, "s", "first-order lag of the thrust",
                                       "UWSim (Stonefish's newer model: 0.5 s)", min=_p_pos)

    # ------------------------------------------------------------------ derived
    @property
    def weight(self) -> float:
        return self.mass * self.gravity

    @property
    def buoyancy(self) -> float:
        return self.rho * self.gravity * self.volume

    @property
    def max_thrust(self) -> float:
        return self.thrust_coefficient * self.n_max ** 2

    def M_RB(self) -> np.ndarray:
        """Rigid-body inertia about the body origin (6, 6)."""
        return rigid_body_mass(self.mass, self.r_g, np.diag(self.inertia_cg))

    def M_A(self) -> np.ndarray:
        """Added mass (6, 6)."""
        return np.diag(self.added_mass)

    def M(self) -> np.ndarray:
        """Total inertia M_RB + M_A (6, 6)."""
        return self.M_RB() + self.M_A()

    def thruster_matrix(self) -> np.ndarray:
        """B_thr (6, 5): body wrench [F; r x F] per newton of each thruster."""
        r = np.reshape(self.thruster_position, (5, 3))
        d = np.reshape(self.thruster_direction, (5, 3))
        B = np.zeros((6, 5))
        for i in range(5):
            B[:3, i] = d[i]
            B[3:, i] = np.cross(r[i], d[i])
        return B

    def thrust(self, u) -> np.ndarray:
        """Steady thrust (N) of normalised setpoints u, saturated to [-1, 1]."""
        n = self.n_max * np.clip(u, -1.0, 1.0)
        return self.thrust_coefficient * n * np.abs(n)

    def setpoint(self, T) -> np.ndarray:
        """Normalised setpoint u giving steady thrust T (inverse of :meth:`thrust`)."""
        T = np.asarray(T, dtype=float)
        return np.sign(T) * np.sqrt(np.abs(T) / self.thrust_coefficient) / self.n_max

    def check(self) -> None:
        """Raise ValueError with the field and the reason if a value is not physical."""
        bad = []
        if self.mass <= 0:
            bad.append("mass must be > 0")
        if min(self.inertia_cg) <= 0:
            bad.append("inertia_cg entries must be > 0")
        if self.volume <= 0 or self.rho <= 0 or self.gravity <= 0:
            bad.append("volume, rho and gravity must be > 0")
        if min(self.added_mass) < 0 or min(self.damping_linear) < 0 \
                or min(self.damping_quadratic) < 0:
            bad.append("added mass and damping must be >= 0")
        if self.thrust_coefficient <= 0 or self.n_max <= 0 or self.thruster_time_constant <= 0:
            bad.append("thrust_coefficient, n_max and thruster_time_constant must be > 0")
        d = np.reshape(self.thruster_direction, (5, 3))
        if np.any(np.abs(np.linalg.norm(d, axis=1) - 1.0) > 1e-6):
            bad.append("thruster_direction rows must be unit vectors")
        if bad:
            raise ValueError("Girona500 parameters: " + "; ".join(bad))


# ---------------------------------------------------------------------- reference model
def restoring(p: G500, eta) -> np.ndarray:
    """g(eta), body frame (6,)."""
    return gvect(p.weight, p.buoyancy, eta[4], eta[3], p.r_g, p.r_b)


def derivative(p: G500, eta, nu, tau, v_c=(0.0, 0.0, 0.0), M_inv=None):
    """(eta_dot, nu_dot) of the rigid body under the body wrench ``tau`` (6,) in a current
    ``v_c`` (world frame, m/s). The readable reference of the compiled kernel."""
    eta = np.asarray(eta, dtype=float)
    nu = np.asarray(nu, dtype=float)
    R = Rzyx(eta[3], eta[4], eta[5])
    vc_b = R.T @ np.asarray(v_c, dtype=float)
    nu_r = nu.copy()
    nu_r[:3] -= vc_b
    nu_c_dot = np.zeros(6)
    nu_c_dot[:3] = -Smtrx(nu[3:]) @ vc_b
    D = np.asarray(p.damping_linear) + np.asarray(p.damping_quadratic) * np.abs(nu_r)
    M_A = p.M_A()
    rhs = (np.asarray(tau, dtype=float) - m2c(p.M_RB(), nu) @ nu - m2c(M_A, nu_r) @ nu_r
           - D * nu_r - restoring(p, eta) + M_A @ nu_c_dot)
    if M_inv is None:
        nu_dot = np.linalg.solve(p.M(), rhs)
    else:
        nu_dot = M_inv @ rhs
    eta_dot = np.concatenate([R @ nu[:3], Tzyx(eta[3], eta[4]) @ nu[3:]])
    return eta_dot, nu_dot


def potential_energy(p: G500, eta) -> float:
    """U(eta) of weight at r_g and buoyancy at r_b (J), zero at the origin level and upright."""
    R = Rzyx(eta[3], eta[4], eta[5])
    z_g = eta[2] + R[2] @ np.asarray(p.r_g)
    z_b = eta[2] + R[2] @ np.asarray(p.r_b)
    return -p.weight * z_g + p.buoyancy * z_b


def energy(p: G500, eta, nu) -> float:
    """Mechanical energy 1/2 nu^T M nu + U(eta) (J). Without thrust and current, dE/dt =
    -nu^T D(nu) nu <= 0: Coriolis terms do no work."""
    nu = np.asarray(nu, dtype=float)
    return 0.5 * float(nu @ p.M() @ nu) + potential_energy(p, eta)


def thrust_after(T0, T_cmd, tau_T: float, s: float):
    """Thrust s seconds after T0 under a held command T_cmd: the lag's exact solution."""
    return T_cmd + (T0 - T_cmd) * math.exp(-s / tau_T)


def wrap_angle(a: float) -> float:
    """a mapped to [-pi, pi), the same formula as the compiled kernel's."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


def body_wrench(eta, wrench_world) -> np.ndarray:
    """A world-frame force and moment (6,) about the body origin, in the body frame."""
    Rt = Rzyx(eta[3], eta[4], eta[5]).T
    w = np.asarray(wrench_world, dtype=float)
    return np.concatenate([Rt @ w[:3], Rt @ w[3:]])


def rk4_step(p: G500, eta, nu, T0, u_cmd, v_c, wrench_world, dt: float, substeps: int):
    """One unit step of ``substeps`` RK4 substeps (the numpy reference of the kernel).

    The setpoints ``u_cmd`` (5,), the current ``v_c`` (3,, world) and the external wrench
    ``wrench_world`` (6,, world-fixed force and moment about the body origin) are held over the
    step; the thrust follows its lag exactly (:func:`thrust_after`) from ``T0``.
    Returns (eta, nu, T, nu_dot) at t + dt, yaw wrapped to [-pi, pi).
    """
    M_inv = np.linalg.inv(p.M())
    B_thr = p.thruster_matrix()
    tau_T = p.thruster_time_constant
    T_cmd = p.thrust(u_cmd)
    T0 = np.asarray(T0, dtype=float)

    def f(s, x):
        tau = B_thr @ thrust_after(T0, T_cmd, tau_T, s) + body_wrench(x[:6], wrench_world)
        ed, nd = derivative(p, x[:6], x[6:], tau, v_c, M_inv)
        return np.concatenate([ed, nd])

    x = rk4(f, np.concatenate([eta, nu]).astype(float), dt, substeps)
    nu_dot = f(dt, x)[6:]
    x[5] = wrap_angle(x[5])
    return x[:6], x[6:], thrust_after(T0, T_cmd, tau_T, dt), nu_dot


# Layout of the flat parameter vector the compiled kernel takes (name, size); matrices row-major.
KERNEL_LAYOUT = (("M_RB", 36), ("M_A", 36), ("M_inv", 36), ("D_l", 6), ("D_q", 6),
                 ("W", 1), ("B", 1), ("r_g", 3), ("r_b", 3), ("B_thr", 30), ("tau_T", 1),
                 ("k_t", 1), ("n_max", 1))


def kernel_vector(p: G500) -> np.ndarray:
    """The parameters as the kernel's flat vector (see :data:`KERNEL_LAYOUT`)."""
    sym = lambda M: 0.5 * (M + M.T)  # noqa: E731  m2c's parametrisation needs symmetric M
    parts = {"M_RB": sym(p.M_RB()), "M_A": sym(p.M_A()), "M_inv": np.linalg.inv(p.M()),
             "D_l": p.damping_linear, "D_q": p.damping_quadratic, "W": p.weight,
             "B": p.buoyancy, "r_g": p.r_g, "r_b": p.r_b, "B_thr": p.thruster_matrix(),
             "tau_T": p.thruster_time_constant, "k_t": p.thrust_coefficient, "n_max": p.n_max}
    out = np.concatenate([np.ravel(parts[n]).astype(float) for n, _ in KERNEL_LAYOUT])
    return out


__all__ = ["G500", "restoring", "derivative", "energy", "potential_energy",
           "rk4_step", "thrust_after", "wrap_angle", "body_wrench", "KERNEL_LAYOUT",
           "kernel_vector"]
