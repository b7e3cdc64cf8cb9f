"""Fossen's kinematics and kinetics functions against their defining properties."""
import math

import numpy as np
import pytest

from models.lib.gnc import Hmtrx, Jeta, Rzyx, Smtrx, Tzyx, gvect, m2c, rigid_body_mass, ssa

ANGLES = np.random.default_rng(3).uniform(-1.4, 1.4, size=(50, 3))  # fixed: the same inputs
# whichever tests run, in whatever order; each test draws from its own seeded generator


def test_ssa_maps_into_the_half_open_interval():
    a = np.array([0.0, math.pi, -math.pi, 3 * math.pi, 7.0, -7.0, 1e-12])
    w = ssa(a)
    assert np.all(w >= -math.pi) and np.all(w < math.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)


def test_smtrx_is_the_cross_product():
    rng = np.random.default_rng(21)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(Smtrx(a) @ b, np.cross(a, b), atol=1e-14)
        np.testing.assert_allclose(Smtrx(a).T, -Smtrx(a), atol=0)


@pytest.mark.parametrize("phi, theta, psi", ANGLES)
def test_rzyx_is_a_rotation_equal_to_the_product_of_elementary_ones(phi, theta, psi):
    R = Rzyx(phi, theta, psi)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-14)


@pytest.mark.parametrize("phi, theta, psi", ANGLES[:20])
def test_tzyx_integrates_body_rates_into_the_same_rotation(phi, theta, psi):
    """R_dot = R S(w) and Theta_dot = T w must describe the same motion."""
    w = np.random.default_rng(abs(hash((phi, theta, psi))) % 2 ** 32).normal(size=3)
    h = 1e-6
    th = np.array([phi, theta, psi])
    R = Rzyx(*th)
    th_dot = Tzyx(phi, theta) @ w
    R_num = (Rzyx(*(th + h * th_dot)) - Rzyx(*(th - h * th_dot))) / (2 * h)
    np.testing.assert_allclose(R_num, R @ Smtrx(w), atol=1e-8)


def test_tzyx_refuses_its_singularity():
    with pytest.raises(ValueError, match="singular"):
        Tzyx(0.1, math.pi / 2)


def test_jeta_moves_body_velocity_into_ned():
    eta = np.array([1.0, 2.0, 3.0, 0.0, 0.0, math.pi / 2])
    np.testing.assert_allclose(Jeta(eta) @ np.array([1.0, 0, 0, 0, 0, 0]), [0, 1, 0, 0, 0, 0],
                               atol=1e-15)


def test_coriolis_is_skew_symmetric_and_does_no_work():
    M = rigid_body_mass(140.0, (0.0, 0.0, 0.28), np.diag([23.0, 26.5, 19.0]))
    M = M + np.diag([14.0, 142, 142, 30, 10, 10])
    rng = np.random.default_rng(63)
    for _ in range(20):
        nu = rng.normal(size=6)
        C = m2c(M, nu)
        np.testing.assert_allclose(C + C.T, 0, atol=1e-12)
        assert nu @ C @ nu == pytest.approx(0.0, abs=1e-10)


def test_rigid_body_mass_matches_the_parallel_axis_theorem():
    m, rg, Ig = 140.0, np.array([0.1, -0.05, 0.28]), np.diag([23.0, 26.5, 19.0])
    M = rigid_body_mass(m, rg, Ig)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    np.testing.assert_allclose(M[:3, :3], m * np.eye(3))
    np.testing.assert_allclose(M[:3, 3:], -m * Smtrx(rg), atol=1e-12)
    Io = Ig - m * Smtrx(rg) @ Smtrx(rg)  # inertia about the origin
    np.testing.assert_allclose(M[3:, 3:], Io, atol=1e-12)
    np.testing.assert_allclose(Hmtrx(rg)[:3, 3:], Smtrx(rg).T)


def test_restoring_moment_rights_a_vehicle_with_cg_below_cb():
    W = B = 140.0 * 9.81
    for phi in (0.1, -0.2):
        g = gvect(W, B, 0.0, phi, (0, 0, 0.28), (0, 0, 0))
        assert g[3] * phi > 0  # tau = -g: a moment that turns phi back to 0
        assert g[3] == pytest.approx(0.28 * W * math.sin(phi), rel=1e-12)
    g = gvect(W, 1.011 * W, 0.0, 0.0, (0, 0, 0.28), (0, 0, 0))
    # slightly buoyant: g[2] = B - W > 0, so the net force -g[2] points up (-z in NED)
    assert g[2] == pytest.approx(0.011 * W)


@pytest.mark.parametrize("seed", range(5))
def test_euler_zyx_inverts_rzyx(seed):
    from models.lib.gnc import euler_zyx
    rng = np.random.default_rng(seed)
    ang = (rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3))
    np.testing.assert_allclose(euler_zyx(Rzyx(*ang)), ang, atol=1e-12)
