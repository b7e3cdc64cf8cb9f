"""The vehicle unit: the compiled kernel against its numpy reference, the integrator's order,
the thrusters, energy, restoring moments, currents and the external wrench."""
import math

import numpy as np
import pytest

from models.lib import girona500 as g500
from models.vehicle import UNIT

P = g500.G500()
NEUTRAL = {"volume": P.mass / P.rho}  # B = W: no net heave force


def core(params=None, use_kernel=True, eta=None, nu=None):
    c, _ = UNIT.make_core(params, use_kernel=use_kernel)
    if eta is not None or nu is not None:
        start = UNIT.defaults("output", "local")
        if eta is not None:
            start["eta"] = np.array(eta, dtype=float)
        if nu is not None:
            start["nu"] = np.array(nu, dtype=float)
        c.reset(start, UNIT.defaults("input"))
    return c


def inputs(u=(0, 0, 0, 0, 0), force=(0, 0, 0), torque=(0, 0, 0)):
    return {"thrust_cmd": np.array(u, dtype=float), "force_ext": np.array(force, dtype=float),
            "torque_ext": np.array(torque, dtype=float), "contact_force": np.zeros(3),
            "contact_torque": np.zeros(3), "arm_wrench": np.zeros(6)}


def run(c, seconds, inp, dt=0.01, every=1, keys=("eta", "nu")):
    n = int(round(seconds / dt))
    out = {k: [] for k in keys}
    for k in range(n):
        o = c.step(k * dt, dt, inp)
        if (k + 1) % every == 0:
            for key in keys:
                out[key].append(np.array(o[key], dtype=float))
    return {k: np.array(v) for k, v in out.items()}


# ------------------------------------------------------------------------- kernel vs numpy
@pytest.mark.parametrize("seed", range(5))
def test_compiled_step_agrees_with_the_numpy_reference(seed):
    rng = np.random.default_rng(seed)
    eta = np.concatenate([rng.normal(size=3), rng.uniform(-0.5, 0.5, 2), rng.uniform(-3, 3, 1)])
    nu = rng.normal(size=6) * 0.4
    T0 = rng.uniform(-150, 150, 5)
    u = rng.uniform(-1.3, 1.3, 5)
    v_c = rng.normal(size=3) * 0.2
    w = rng.normal(size=6) * 50
    c = core()
    assert c.kernel is not None, "the compiled kernel did not load (CasADi and gcc are needed)"
    k = c.kernel
    x0, T0_, u_, vc_, w_, prm, dt_ = k.inputs
    x0[:6], x0[6:], T0_[:], u_[:], vc_[:], w_[:], dt_[0] = eta, nu, T0, u, v_c, w, 0.02
    k()
    eta1, nu1, T1, nu_dot = g500.rk4_step(P, eta, nu, T0, u, v_c, w, 0.02, 2)
    x1, T1k, nd, energy = k.outputs
    np.testing.assert_allclose(x1, np.concatenate([eta1, nu1]), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(T1k, T1, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(nd, nu_dot, rtol=1e-10, atol=1e-10)
    assert energy[0] == pytest.approx(g500.energy(P, eta1, nu1), rel=1e-12)


def test_core_with_and_without_kernel_give_the_same_trajectory():
    a, b = core(eta=(0, 0, 1, 0.1, -0.1, 0.5)), core(use_kernel=False, eta=(0, 0, 1, 0.1, -0.1, 0.5))
    inp = inputs(u=(0.7, 0.2, -0.4, 0.3, 0.5), force=(10, -20, 5), torque=(1, 2, 3))
    ra, rb = run(a, 2.0, inp), run(b, 2.0, inp)
    np.testing.assert_allclose(ra["eta"], rb["eta"], atol=1e-11)
    np.testing.assert_allclose(ra["nu"], rb["nu"], atol=1e-11)


# ------------------------------------------------------------------------------ integrator
def test_rk4_is_fourth_order_and_the_default_step_is_accurate():
    """The same held inputs, unit steps of 0.16 .. 0.02 s (2 substeps each) against 0.0025 s:
    the error falls about 16-fold per halving (fitted order 4.2 here: the error's components
    do not all shrink alike); at the default 0.01 s it is below 0.1 micrometre."""
    eta0 = (0, 0, 0, math.radians(10), math.radians(-5), 0.3)
    nu0 = (0.3, -0.2, 0.1, 0.2, -0.1, 0.3)
    inp = inputs(u=(0.8, 0.3, -0.5, 0.6, 0.7))

    def final(dt):
        c = core(eta=eta0, nu=nu0)
        r = run(c, 3.2, inp, dt=dt)
        return np.concatenate([r["eta"][-1], r["nu"][-1]])

    ref = final(0.00125)
    steps = [0.16, 0.08, 0.04, 0.02]
    errs = [np.linalg.norm(final(h) - ref) for h in steps]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    fitted = np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert 3.8 < fitted < 4.5 and min(orders) > 3.6, (errs, orders, fitted)
    assert np.linalg.norm(final(0.01) - ref) < 1e-7


# ------------------------------------------------------------------------------ thrusters
def test_thrust_reaches_63_percent_at_its_time_constant():
    c = core()
    tau_T, dt = P.thruster_time_constant, 0.01
    T = run(c, 1.0, inputs(u=(0, 0, 1, 0, 0)), keys=("thrust",))["thrust"][:, 2]
    k = int(round(tau_T / dt)) - 1  # sample at t = tau_T
    assert T[k] / P.max_thrust == pytest.approx(1 - math.exp(-1), abs=1e-12)
    first = np.argmax(T >= (1 - math.exp(-1)) * P.max_thrust)
    assert abs((first + 1) * dt - tau_T) <= dt + 1e-12
    assert np.all(np.diff(T) > 0) and np.all(T <= P.max_thrust)


def test_setpoints_saturate_and_the_thrust_map_is_quadratic():
    assert P.max_thrust == pytest.approx(153.7875)
    np.testing.assert_allclose(P.thrust([2.0, -3.0, 0.5]), [P.max_thrust, -P.max_thrust,
                                                             P.max_thrust / 4])
    np.testing.assert_allclose(P.thrust(P.setpoint([-100.0, 3.0, 0.0])), [-100.0, 3.0, 0.0])
    c = core()
    T = run(c, 3.0, inputs(u=(5, -5, 0, 0, 0)), keys=("thrust",))["thrust"][-1]
    np.testing.assert_allclose(T[:2], [P.max_thrust, -P.max_thrust], rtol=1e-6)


def test_full_surge_speed_is_the_balance_of_thrust_and_damping():
    """Two surge thrusters at full setpoint: u -> sqrt(2 T_max / D_q,u) = 1.44 m/s (2 %)."""
    c = core()
    nu = run(c, 60.0, inputs(u=(1, 1, 0, 0, 0)), every=100)["nu"]
    balance = math.sqrt(2 * P.max_thrust / P.damping_quadratic[0])
    assert balance == pytest.approx(1.4417, abs=1e-3)
    assert nu[-1, 0] == pytest.approx(balance, rel=0.02)
    assert abs(nu[-1, 0] - nu[-2, 0]) < 1e-6  # steady


# ------------------------------------------------------------------- energy and restoring
@pytest.mark.parametrize("params", [{}, {"r_g": (0.0, 0.0, 0.0), **NEUTRAL}],
                         ids=["default", "no-restoring"])
def test_energy_never_increases_without_input_or_current(params):
    """Mechanical energy 1/2 nu^T M nu + U never rises (Coriolis does no work); with the
    restoring forces zeroed (CG at CB, B = W) it is the kinetic energy alone."""
    c = core(params, eta=(0, 0, 0, 0.3, -0.2, 1.0), nu=(0.8, -0.5, 0.3, 0.4, -0.3, 0.6))
    E = run(c, 30.0, inputs(), keys=("energy", "eta", "nu"))
    e = E["energy"]
    assert np.all(np.diff(e) <= 1e-9 * abs(e[0])), np.diff(e).max()
    assert e[-1] < e[0] - 10.0
    if params:
        pp = g500.G500.from_params(params)
        ke = [0.5 * n @ pp.M() @ n for n in E["nu"]]
        np.testing.assert_allclose(e, ke, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("axis", [3, 4], ids=["roll", "pitch"])
def test_roll_and_pitch_offsets_return_by_the_restoring_moment_alone(axis):
    eta0 = np.zeros(6)
    eta0[axis] = math.radians(10)
    c = core(NEUTRAL, eta=eta0)
    ang = run(c, 20.0, inputs(), every=10)["eta"][:, axis]
    assert np.abs(ang[-1]) < math.radians(0.5)
    assert ang.min() < 0  # it swings through: restoring against inertia, damped
    back = np.flatnonzero(np.abs(ang) > math.radians(0.5))
    assert (back[-1] + 1) * 0.1 < 10.0


def test_the_vehicle_floats_up_at_its_buoyancy_surplus():
    c = core()
    nu = run(c, 60.0, inputs(), every=100)["nu"]
    w_terminal = -math.sqrt((P.buoyancy - P.weight) / P.damping_quadratic[2])
    assert nu[-1, 2] == pytest.approx(w_terminal, rel=1e-3)


# ------------------------------------------------------------------------------- currents
def test_in_a_current_the_ground_velocity_converges_to_the_current():
    """No thrust, B = W, current 0.3 m/s: the relative velocity decays as quadratic drag
    dictates, (m + X_udot) u_r' = -D_q u_r |u_r|, u_r = u_r0 / (1 + k u_r0 t)."""
    c = core({**NEUTRAL, "current_on": True, "current_mean": (0.3, 0.0, 0.0),
              "current_sigma": (0.0, 0.0, 0.0)})
    r = run(c, 120.0, inputs(), every=100)
    t = np.arange(1, len(r["nu"]) + 1) * 1.0
    v_ground = np.array([g500.Rzyx(*e[3:]) @ n[:3] for e, n in zip(r["eta"], r["nu"])])
    rel = 0.3 - v_ground[:, 0]
    k = P.damping_quadratic[0] / (P.mass + P.added_mass[0])
    analytic = 0.3 / (1 + k * 0.3 * t)
    assert np.all(np.diff(rel) < 0)
    np.testing.assert_allclose(rel, analytic, atol=0.01 * 0.3)
    assert abs(rel[-1]) < 0.01
    assert np.abs(v_ground[:, 1:]).max() < 1e-3


def test_a_diagonal_current_carries_the_vehicle_along_it():
    vc = np.array([0.2, -0.2, 0.1])
    c = core({**NEUTRAL, "current_on": True, "current_mean": tuple(vc),
              "current_sigma": (0.0, 0.0, 0.0)})
    r = run(c, 200.0, inputs(), every=100)
    v = g500.Rzyx(*r["eta"][-1][3:]) @ r["nu"][-1][:3]
    np.testing.assert_allclose(v, vc, atol=0.01)


def test_gauss_markov_current_has_its_statistics_and_follows_the_seed():
    sigma, T_c = np.array([0.02, 0.01, 0.005]), 5.0
    prm = {"current_on": True, "current_mean": (0.1, 0.0, 0.0), "current_sigma": tuple(sigma),
           "current_time_constant": T_c, "seed": 3}
    c = core(prm)
    vc = run(c, 2000.0, inputs(), dt=0.1, keys=("current",))["current"]
    np.testing.assert_allclose(vc.mean(axis=0), [0.1, 0, 0], atol=3 * sigma.max() / 10)
    np.testing.assert_allclose(vc.std(axis=0), sigma, rtol=0.15)
    x = vc[:, 0] - vc[:, 0].mean()
    lag = int(T_c / 0.1)
    rho = np.dot(x[:-lag], x[lag:]) / np.dot(x, x)
    assert rho == pytest.approx(math.exp(-1), abs=0.1)
    again = run(core(prm), 10.0, inputs(), dt=0.1, keys=("current",))["current"]
    np.testing.assert_array_equal(again, vc[:100])
    other = run(core({**prm, "seed": 4}), 10.0, inputs(), dt=0.1, keys=("current",))["current"]
    assert not np.array_equal(other, vc[:100])


# ------------------------------------------------------------------------- external wrench
def test_external_force_acts_in_the_world_frame():
    """Yawed 90 deg, a world-y push moves the vehicle along world y (its body x): initial
    acceleration M^-1 R^T f."""
    c = core(NEUTRAL, eta=(0, 0, 0, 0, 0, math.pi / 2))
    o = c.step(0.0, 0.01, inputs(force=(0, 100, 0)))
    r = run(c, 2.0, inputs(force=(0, 100, 0)))
    p = r["eta"][-1]
    assert p[1] > 0.5 and abs(p[0]) < 0.01 * p[1]
    c2 = core(NEUTRAL, eta=(0, 0, 0, 0, 0, math.pi / 2))
    c2.step(0.0, 1e-4, inputs(force=(0, 100, 0)))
    nd = c2.step(1e-4, 1e-4, inputs(force=(0, 100, 0)))["nu_dot"]
    expected = np.linalg.solve(P.M(), np.array([100.0, 0, 0, 0, 0, 0]))
    np.testing.assert_allclose(nd, expected, rtol=1e-3, atol=1e-4)
    assert o["nu"][0] > 0


def test_an_external_yaw_moment_spins_the_vehicle_against_its_damping():
    c = core(NEUTRAL)
    r = run(c, 60.0, inputs(torque=(0, 0, 20.0)), every=100)["nu"]
    # steady yaw rate: 20 = 130 r + 180 r^2
    r_ss = (-130 + math.sqrt(130 ** 2 + 4 * 180 * 20)) / (2 * 180)
    assert r[-1, 5] == pytest.approx(r_ss, rel=1e-3)


# ------------------------------------------------------------------------------ parameters
def test_every_parameter_of_design_4_1_is_a_port_with_unit_and_source():
    names = {p.name: p for p in UNIT.ports_of("parameter")}
    for f in ("mass", "inertia_cg", "r_g", "r_b", "volume", "rho", "added_mass",
              "damping_linear", "damping_quadratic", "thruster_position",
              "thruster_direction", "thrust_coefficient", "thruster_time_constant",
              "current_mean", "current_sigma"):
        assert names[f].source, f
        assert all(names[f].unit), f
    assert names["inertia_cg"].default == (23.0, 26.5, 19.0)
    assert P.buoyancy / P.weight == pytest.approx(1.011, abs=1e-3)


@pytest.mark.parametrize("bad, what", [({"mass": -1.0}, "mass must be > 0"),
                                       ({"substeps": 0}, "substeps must be >= 1"),
                                       ({"thruster_direction": (2.0,) + (0.0,) * 14},
                                        "unit vectors")])
def test_unphysical_parameters_are_refused_with_the_reason(bad, what):
    with pytest.raises(ValueError, match=what):
        core(bad)


def test_without_casadi_or_compiler_the_core_warns_and_runs_the_reference(monkeypatch):
    from models.lib import ckernel
    monkeypatch.setattr(ckernel, "_MEMO", {})
    monkeypatch.setenv("CC", "no-such-compiler-here")
    monkeypatch.setenv("VALVESIM_KERNEL_DIR", "/nonexistent/valvesim-kernels")
    with pytest.warns(RuntimeWarning, match="no C compiler found"):
        c = core({"substeps": 3})
    assert c.kernel is None
    ref = core({"substeps": 3}, use_kernel=False)
    inp = inputs(u=(0.5, 0.5, 0, 0, 0))
    np.testing.assert_array_equal(run(c, 0.5, inp)["eta"], run(ref, 0.5, inp)["eta"])


def test_an_unusable_kernel_folder_falls_back_to_the_temporary_directory(monkeypatch, tmp_path):
    from models.lib import ckernel
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("VALVESIM_KERNEL_DIR", str(blocker / "kernels"))  # cannot be made
    monkeypatch.setattr(ckernel.tempfile, "gettempdir", lambda: str(tmp_path))
    d = ckernel.kernel_dir()
    assert d.parent == tmp_path and d.name.startswith("valvesim-kernels-") and d.is_dir()


def test_without_a_c_compiler_the_vehicle_scenarios_run_on_the_numpy_reference_and_say_so(
        tmp_path):
    """A machine without gcc once failed every vehicle scenario (the FMU's kernel could not be
    built). Now the FMU is built without it, the run completes on the numpy reference with a
    warning (stderr and log.txt) that says how much slower, and the trace is the kernel's to
    1e-9."""
    import os
    import subprocess
    import sys
    from pathlib import Path
    from orchestrator.results_reader import load_trace
    repo = Path(__file__).resolve().parent.parent
    env = {**os.environ, "CC": str(tmp_path / "no-such-cc"), "PATH": "/nonexistent",
           "VALVESIM_KERNEL_DIR": str(tmp_path / "kernels"),
           "VALVESIM_FMU_DIR": str(tmp_path / "fmus"), "PYTHONPATH": str(repo)}
    args = ["run", "surge_step", "--set", "duration=1.0"]
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", *args, "--out",
                           str(tmp_path / "numpy")], capture_output=True, text=True,
                          timeout=600, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "numpy reference" in proc.stderr and "80 times slower" in proc.stderr
    assert "80 times slower" in (tmp_path / "numpy" / "log.txt").read_text()
    with_kernel = subprocess.run([sys.executable, "-m", "orchestrator.cli", *args, "--out",
                                  str(tmp_path / "kernel"), "--quiet"], capture_output=True,
                                 text=True, timeout=600, cwd=repo)
    assert with_kernel.returncode == 0, with_kernel.stderr[-3000:]
    a, b = load_trace(tmp_path / "numpy"), load_trace(tmp_path / "kernel")
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-9, err_msg=k)
