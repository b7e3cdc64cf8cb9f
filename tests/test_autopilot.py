"""The autopilot's pieces: linearisation, allocation, saturation, gains from the parameters."""
import math

import numpy as np
import pytest

from models.lib import girona500 as g500
from models.autopilot import UNIT
from models.autopilot.core import DOF, Z_ROUNDOFF, allocation, linearise, wrench_max

P = g500.G500()


def core(params=None):
    return UNIT.make_core(params)[0]


def test_linearisation_about_hover_matches_the_analytic_jacobian():
    A, B = linearise(P)
    M_inv = np.linalg.inv(P.M())
    np.testing.assert_allclose(A[:6, 6:], np.eye(6), atol=1e-8)  # J(0) = I
    # quadratic damping adds D_q eps to a central difference of D_q |u| u: up to 6e-6 here
    np.testing.assert_allclose(A[6:, 6:], -M_inv @ np.diag(P.damping_linear), atol=1e-5)
    G = np.zeros((6, 6))  # dg/deta at hover: roll and pitch restoring, (W - B) couplings
    zgW = P.r_g[2] * P.weight - P.r_b[2] * P.buoyancy
    G[3, 3] = G[4, 4] = zgW
    G[0, 4] = P.weight - P.buoyancy
    G[1, 3] = -(P.weight - P.buoyancy)
    np.testing.assert_allclose(A[6:, :6], -M_inv @ G, atol=1e-6)
    np.testing.assert_allclose(B[6:], M_inv, atol=1e-8)
    np.testing.assert_allclose(B[:6], 0.0, atol=1e-12)


def test_allocation_is_exact_on_the_controlled_dofs_and_weighted_minimum_norm():
    Bc = P.thruster_matrix()[list(DOF)]
    for w in (np.ones(5), np.array([1.0, 1.0, 4.0, 1.0, 0.5])):
        Bp = allocation(P, w)
        np.testing.assert_allclose(Bc @ Bp, np.eye(4), atol=1e-12)
        # optimality: the weighted thrust vector is orthogonal to the null space of B_c
        null = np.linalg.svd(Bc)[2][4:].T
        rng = np.random.default_rng(0)
        for _ in range(5):
            T = Bp @ rng.normal(size=4) * 50
            np.testing.assert_allclose(null.T @ (w * T), 0.0, atol=1e-9)
    # a larger weight spares a thruster: heave bow carries less of a pure heave request
    T1 = allocation(P, np.ones(5)) @ [0, 0, 100.0, 0]
    T2 = allocation(P, [1, 1, 4, 1, 1]) @ [0, 0, 100.0, 0]
    assert abs(T2[2]) < abs(T1[2]) and T2[2] + T2[3] == pytest.approx(100.0)


def test_saturation_scales_all_thrusts_and_keeps_the_wrench_direction():
    ap = core()
    Bc = P.thruster_matrix()[list(DOF)]
    request = np.array([900.0, 250.0, -300.0, 60.0])
    T, s = ap.allocate(request)
    assert s < 1 and np.abs(T).max() == pytest.approx(P.max_thrust)
    got = Bc @ T
    cos = got @ request / np.linalg.norm(got) / np.linalg.norm(request)
    assert cos == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(got, s * request, rtol=1e-12)
    T, s = ap.allocate(request * 0.01)
    assert s == 1.0
    np.testing.assert_allclose(Bc @ T, request * 0.01, rtol=1e-12)


def test_wrench_limits_follow_from_the_thruster_geometry():
    wm = wrench_max(P, allocation(P, np.ones(5)))
    assert wm[0] == pytest.approx(2 * P.max_thrust)              # two surge thrusters
    assert wm[1] < P.max_thrust * 1.01                          # one sway thruster
    assert wm[3] == pytest.approx(2 * 0.2587 * P.max_thrust, rel=0.05)  # yaw by the surge pair


@pytest.mark.parametrize("mode", ["K_pos", "K_vel"])
def test_gains_come_from_the_parameters_and_stabilise_the_design_model(mode):
    a, heavy = core(), core({"mass": 200.0, "inertia_cg": (40.0, 45.0, 30.0)})
    Ka, Kh = getattr(a, mode), getattr(heavy, mode)
    assert Ka.shape == Kh.shape and not np.allclose(Ka, Kh, rtol=1e-3)
    for ap in (a, heavy):  # each gain stabilises its own design model, with a margin
        eig = np.linalg.eigvals(design_closed_loop(ap, mode))
        assert eig.real.max() < -0.02, (mode, eig.real.max())
        assert np.abs(eig).max() * UNIT.default_step < 1.0


def design_closed_loop(ap, mode):
    """A - B K of the mode's design model (plant, thruster lag, integrators)."""
    from models.autopilot.core import _POS, _POS_TRACK, _VEL, _VEL_TRACK, design_model
    keep, track = (_POS, _POS_TRACK) if mode == "K_pos" else (_VEL, _VEL_TRACK)
    Aa, Ba = design_model(ap.A, ap.Bu, ap.p.thruster_time_constant, keep, track)
    return Aa - Ba @ getattr(ap, mode)


def test_closed_loop_of_the_linearised_plant_is_stable_with_the_position_gain():
    ap = core()
    A, Bu, tau_T = ap.A, ap.Bu, P.thruster_time_constant
    n = 12
    N = n + 4 + 4
    Aa = np.zeros((N, N))
    Aa[:n, :n] = A
    Aa[:n, n:n + 4] = Bu
    Aa[n:n + 4, n:n + 4] = -np.eye(4) / tau_T
    for i, j in enumerate((0, 1, 2, 5)):
        Aa[n + 4 + i, j] = 1.0
    Ba = np.zeros((N, 4))
    Ba[n:n + 4] = np.eye(4) / tau_T
    eig = np.linalg.eigvals(Aa - Ba @ ap.K_pos)
    assert eig.real.max() < -0.05
    # fast enough to be discretised at the autopilot's 20 Hz: |lambda| dt well below 1
    assert np.abs(eig).max() * UNIT.default_step < 1.0


def test_mode_off_commands_no_thrust_and_bad_modes_are_refused():
    ap = core()
    inp = UNIT.defaults("input")
    inp["eta"] = np.array([1.0, 2.0, 3.0, 0.1, 0.1, 0.5])
    out = ap.step(0.0, 0.05, inp)
    np.testing.assert_array_equal(out["thrust_cmd"], np.zeros(5))
    inp["mode"] = 7
    with pytest.raises(ValueError, match="mode must be 0"):
        ap.step(0.05, 0.05, inp)


def test_station_keeping_holds_the_restoring_surplus_with_feedforward():
    """At the set point and at rest the command is the model's hover wrench: Z balances
    B - W, so that the integrators have nothing left to do."""
    ap = core()
    inp = UNIT.defaults("input")
    inp["mode"] = 2
    for k in range(200):  # the estimated thrust settles on what is commanded
        out = ap.step(k * 0.05, 0.05, inp)
    assert out["wrench_cmd"][2] == pytest.approx(P.buoyancy - P.weight, rel=1e-9)
    np.testing.assert_allclose(out["wrench_cmd"][[0, 1, 3]], 0.0, atol=1e-9)
    assert math.isclose(out["position_error"], 0.0, abs_tol=1e-15)


def _saturated_step_response(z0, anti_windup=True, steps=40):
    """The autopilot's commands, saturation factors and final integrators over a saturating
    pose step (0.6 m, 0.3 m, 0.1 m, -0.1 rad), its integrators started at z0."""
    ap = core({"anti_windup": anti_windup})
    inp = UNIT.defaults("input")
    inp["mode"] = 2
    ap.step(0.0, 0.05, inp)
    ap.z[:] = z0
    inp["eta_d"] = np.array([0.6, 0.3, 0.1, -0.1])
    cmds, sats = [], []
    for k in range(steps):
        out = ap.step(0.05 * (k + 1), 0.05, inp)
        cmds.append(out["thrust_cmd"].copy())
        sats.append(out["saturation"])
    return np.array(cmds), np.array(sats), ap.z.copy()


def test_conditional_integration_takes_no_sign_from_round_off():
    """While saturated an integrator does not grow; one of round-off size (after holding
    station at rest ekf_consistency has z_y = -2.9e-17 m s and z_psi = +4.3e-32 rad s) has no
    sign to keep: round-off of either sign, or none, gives the same run. With sign(z) of the
    round-off that run flipped a saturated second of integration between two CPUs."""
    tiny = [np.array([-2.9e-17, 4.3e-32, 0.0, -1e-30]), np.array([2.9e-17, -4.3e-32, 1e-30, 0.0]),
            np.zeros(4), np.full(4, -Z_ROUNDOFF)]
    runs = [_saturated_step_response(z0) for z0 in tiny]
    assert runs[0][1].min() < 0.2  # the step saturates the allocation
    for cmds, _, z in runs[1:]:
        np.testing.assert_allclose(cmds, runs[0][0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(z, runs[0][2], rtol=0, atol=1e-11)
    # an integrator of a real size does not grow while saturated: it holds against its error
    z0 = np.array([-0.02, -0.02, -0.02, 0.02])  # the errors are -0.6 m, -0.3 m, -0.1 m, +0.1 rad
    _, sats, z = _saturated_step_response(z0, steps=1)
    assert sats[0] < 1.0
    np.testing.assert_array_equal(z, z0)
    # without anti-windup the integrators take the whole error, e dt
    _, _, de = _saturated_step_response(np.zeros(4), anti_windup=False, steps=1)
    np.testing.assert_allclose(de, [-0.03, -0.015, -0.005, 0.005], rtol=0.01)
    # and so does one whose error is of the other sign: it shrinks
    _, _, z = _saturated_step_response(-z0, steps=1)
    np.testing.assert_allclose(z, -z0 + de, rtol=0, atol=1e-15)


@pytest.mark.parametrize("bad, what", [({"pose_tolerance": (0.05, 0.0, 0.05, 0.05)},
                                        "pose_tolerance must be > 0"),
                                       ({"allocation_weights": (1, 1, 0, 1, 1)},
                                        "allocation_weights must be > 0")])
def test_unusable_design_parameters_are_refused_with_the_reason(bad, what):
    with pytest.raises(ValueError, match=what):
        core(bad)
