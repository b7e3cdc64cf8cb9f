"""The vehicle's step as a CasADi expression, for the compiled kernel (``models.lib.ckernel``).

The same equations as the numpy reference :func:`models.lib.girona500.rk4_step`, written once more
with CasADi's SX symbols; the tests hold the two to agree to rounding. CasADi is imported only
when the kernel is generated (at FMU build time, or the first time a core is made here).
"""
from __future__ import annotations

from ..lib.girona500 import KERNEL_LAYOUT
from ..lib.integrators import rk4


def _unpack(ca, prm):
    out, i = {}, 0
    for name, n in KERNEL_LAYOUT:
        out[name] = prm[i:i + n]
        i += n
    for name, shape in (("M_RB", (6, 6)), ("M_A", (6, 6)), ("M_inv", (6, 6)), ("B_thr", (6, 5))):
        # row-major flat -> matrix: CasADi reshapes column-major, so reshape then transpose
        out[name] = ca.reshape(out[name], shape[1], shape[0]).T
    return out


def _rotation(ca, phi, theta, psi):
    cphi, sphi, cth, sth = ca.cos(phi), ca.sin(phi), ca.cos(theta), ca.sin(theta)
    cpsi, spsi = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth),
        ca.horzcat(spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi),
        ca.horzcat(-sth, cth * sphi, cth * cphi))


def _coriolis_times(ca, M, nu):
    """C(nu) nu for m2c's parametrisation of a symmetric M (Fossen 2021, eq. 3.46)."""
    nu1, nu2 = nu[:3], nu[3:]
    a1 = ca.mtimes(M[:3, :3], nu1) + ca.mtimes(M[:3, 3:], nu2)
    a2 = ca.mtimes(M[3:, :3], nu1) + ca.mtimes(M[3:, 3:], nu2)
    return ca.vertcat(-ca.cross(a1, nu2), -ca.cross(a1, nu1) - ca.cross(a2, nu2))


def _restoring(ca, P, phi, theta):
    W, B = P["W"], P["B"]
    xg, yg, zg = P["r_g"][0], P["r_g"][1], P["r_g"][2]
    xb, yb, zb = P["r_b"][0], P["r_b"][1], P["r_b"][2]
    sth, cth, sphi, cphi = ca.sin(theta), ca.cos(theta), ca.sin(phi), ca.cos(phi)
    return ca.vertcat(
        (W - B) * sth,
        -(W - B) * cth * sphi,
        -(W - B) * cth * cphi,
        -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi,
        (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi,
        -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth)


def _derivative(ca, P, x, tau, v_c):
    eta, nu = x[:6], x[6:]
    phi, theta, psi = eta[3], eta[4], eta[5]
    R = _rotation(ca, phi, theta, psi)
    vc_b = ca.mtimes(R.T, v_c)
    nu_r = ca.vertcat(nu[:3] - vc_b, nu[3:])
    nu_c_dot = ca.vertcat(-ca.cross(nu[3:], vc_b), 0, 0, 0)
    D = P["D_l"] + P["D_q"] * ca.fabs(nu_r)
    rhs = (tau - _coriolis_times(ca, P["M_RB"], nu) - _coriolis_times(ca, P["M_A"], nu_r)
           - D * nu_r - _restoring(ca, P, phi, theta) + ca.mtimes(P["M_A"], nu_c_dot))
    nu_dot = ca.mtimes(P["M_inv"], rhs)
    cth, sphi, cphi, tth = ca.cos(theta), ca.sin(phi), ca.cos(phi), ca.tan(theta)
    p, q, r = nu[3], nu[4], nu[5]
    euler_dot = ca.vertcat(p + sphi * tth * q + cphi * tth * r,
                           cphi * q - sphi * r,
                           sphi / cth * q + cphi / cth * r)
    return ca.vertcat(ca.mtimes(R, nu[:3]), euler_dot, nu_dot)


def step_function(fname: str, substeps: int):
    """casadi.Function ``fname(x0[12], T0[5], u[5], v_c[3], w_ext[6], p[n], dt)
    -> (x1[12], T1[5], nu_dot[6], energy)``: one unit step of ``substeps`` RK4 substeps."""
    import casadi as ca
    n_p = sum(n for _, n in KERNEL_LAYOUT)
    x0 = ca.SX.sym("x0", 12)
    T0 = ca.SX.sym("T0", 5)
    u = ca.SX.sym("u", 5)
    v_c = ca.SX.sym("v_c", 3)
    w_ext = ca.SX.sym("w_ext", 6)
    prm = ca.SX.sym("p", n_p)
    dt = ca.SX.sym("dt")
    P = _unpack(ca, prm)
    n = P["n_max"] * ca.fmin(ca.fmax(u, -1), 1)
    T_cmd = P["k_t"] * n * ca.fabs(n)
    tau_T = P["tau_T"]

    def f(s, x):
        T = T_cmd + (T0 - T_cmd) * ca.exp(-s / tau_T)
        Rt = _rotation(ca, x[3], x[4], x[5]).T
        tau = ca.mtimes(P["B_thr"], T) + ca.vertcat(ca.mtimes(Rt, w_ext[:3]),
                                                    ca.mtimes(Rt, w_ext[3:]))
        return _derivative(ca, P, x, tau, v_c)

    x = rk4(f, x0, dt, substeps)
    nu_dot = f(dt, x)[6:]
    two_pi = 2 * ca.pi
    psi = x[5] - two_pi * ca.floor((x[5] + ca.pi) / two_pi)
    x1 = ca.vertcat(x[:5], psi, x[6:])
    # mechanical energy 1/2 nu^T M nu + U(eta) at the end of the step
    M = P["M_RB"] + P["M_A"]
    nu1 = x1[6:]
    R1 = _rotation(ca, x1[3], x1[4], x1[5])
    z_g = x1[2] + ca.mtimes(R1[2, :], P["r_g"])
    z_b = x1[2] + ca.mtimes(R1[2, :], P["r_b"])
    energy = 0.5 * ca.mtimes(nu1.T, ca.mtimes(M, nu1)) - P["W"] * z_g + P["B"] * z_b
    T1 = T_cmd + (T0 - T_cmd) * ca.exp(-dt / tau_T)
    return ca.Function(fname, [x0, T0, u, v_c, w_ext, prm, dt], [ca.densify(v) for v in (x1, T1, nu_dot, energy)],
                       ["x0", "T0", "u", "v_c", "w_ext", "p", "dt"],
                       ["x1", "T1", "nu_dot", "energy"])
