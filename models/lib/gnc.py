"""Marine-craft kinematics and kinetics in Fossen's notation, as pure numpy functions.

After Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control* (2nd ed., 2021), and
the function set of his PythonVehicleSimulator (lib/gnc.py); written here from the equations.
Frames: NED world, body x forward, y starboard, z down; ZYX Euler angles (roll phi, pitch
theta, yaw psi). eta = [x, y, z, phi, theta, psi], nu = [u, v, w, p, q, r].
"""
from __future__ import annotations

import math

import numpy as np


def ssa(angle):
    """Smallest signed angle: ``angle`` mapped to [-pi, pi) (Fossen 2021, eq. 13.1)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def Smtrx(a) -> np.ndarray:
    """Skew-symmetric matrix S(a) with S(a) b = a x b (Fossen 2021, eq. 2.10)."""
    return np.array([[0.0, -a[2], a[1]],
                     [a[2], 0.0, -a[0]],
                     [-a[1], a[0], 0.0]])


def Hmtrx(r) -> np.ndarray:
    """System transformation H(r) = [[I, S(r)^T], [0, I]] moving a 6-DOF quantity from the
    body origin to the point r (Fossen 2021, eq. 3.42)."""
    H = np.eye(6)
    H[:3, 3:] = Smtrx(r).T
    return H


def Rzyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation body -> NED, R = Rz(psi) Ry(theta) Rx(phi) (Fossen 2021, eq. 2.18)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array([
        [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
        [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
        [-sth, cth * sphi, cth * cphi]])


def euler_zyx(R) -> tuple[float, float, float]:
    """ZYX Euler angles (phi, theta, psi) of a rotation matrix, the inverse of :func:`Rzyx`
    (Fossen 2021, eq. 2.72 without the pitch singularity handling: theta in [-pi/2, pi/2])."""
    R = np.asarray(R)
    s = max(-1.0, min(1.0, float(-R[2, 0])))
    return (math.atan2(R[2, 1], R[2, 2]), math.asin(s), math.atan2(R[1, 0], R[0, 0]))


def Tzyx(phi: float, theta: float) -> np.ndarray:
    """Euler-angle rates from body rates, Theta_dot = T(Theta) w (Fossen 2021, eq. 2.41);
    singular at theta = +-pi/2."""
    cth = math.cos(theta)
    if abs(cth) < 1e-9:
        raise ValueError(f"Tzyx is singular at theta = {theta!r} rad (pitch +-90 deg)")
    cphi, sphi, tth = math.cos(phi), math.sin(phi), math.tan(theta)
    return np.array([[1.0, sphi * tth, cphi * tth],
                     [0.0, cphi, -sphi],
                     [0.0, sphi / cth, cphi / cth]])


def Jeta(eta) -> np.ndarray:
    """6-DOF kinematics eta_dot = J(eta) nu = diag(R, T) nu (Fossen 2021, eq. 2.53)."""
    J = np.zeros((6, 6))
    J[:3, :3] = Rzyx(eta[3], eta[4], eta[5])
    J[3:, 3:] = Tzyx(eta[3], eta[4])
    return J


def m2c(M, nu) -> np.ndarray:
    """Coriolis-centripetal matrix C(nu) of a 6x6 inertia matrix M, in the parametrisation
    that is skew-symmetric for symmetric M (Fossen 2021, eq. 3.46 with M symmetrised)."""
    M = 0.5 * (np.asarray(M) + np.asarray(M).T)
    nu1, nu2 = np.asarray(nu[:3]), np.asarray(nu[3:])
    a1 = M[:3, :3] @ nu1 + M[:3, 3:] @ nu2
    a2 = M[3:, :3] @ nu1 + M[3:, 3:] @ nu2
    C = np.zeros((6, 6))
    C[:3, 3:] = -Smtrx(a1)
    C[3:, :3] = -Smtrx(a1)
    C[3:, 3:] = -Smtrx(a2)
    return C


def gvect(W: float, B: float, theta: float, phi: float, r_bg, r_bb) -> np.ndarray:
    """Restoring forces g(eta) of weight W and buoyancy B acting at the centres of gravity
    r_bg and buoyancy r_bb, body frame (Fossen 2021, eq. 4.6)."""
    sth, cth = math.sin(theta), math.cos(theta)
    sphi, cphi = math.sin(phi), math.cos(phi)
    xg, yg, zg = r_bg
    xb, yb, zb = r_bb
    return np.array([
        (W - B) * sth,
        -(W - B) * cth * sphi,
        -(W - B) * cth * cphi,
        -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi,
        (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi,
        -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth])


def rigid_body_mass(m: float, r_g, I_g) -> np.ndarray:
    """Rigid-body inertia M_RB about the body origin, for mass m, centre of gravity r_g and
    inertia I_g about the CG (Fossen 2021, eq. 3.44): H(r_g)^T diag(m I, I_g) H(r_g)."""
    Mg = np.zeros((6, 6))
    Mg[:3, :3] = m * np.eye(3)
    Mg[3:, 3:] = np.asarray(I_g, dtype=float)
    H = Hmtrx(r_g)
    return H.T @ Mg @ H
