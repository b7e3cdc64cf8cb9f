"""Unit cores against their analytic solutions (no FMI)."""
import math

import numpy as np
import pytest

from models.lowpass.core import LowpassCore
from models.lib.lti import expm, zoh_discretise
from models.oscillator.core import OscillatorCore


def test_lowpass_step_response_is_exact_at_every_sample():
    tau = np.array([0.05, 0.1, 0.2, 0.5, 1.0, 2.0])
    core = LowpassCore({"tau": tau, "settle_tol": 1e-3})
    core.reset({"y": np.zeros(6)}, {"u": np.ones(6)})
    u = {"u": np.ones(6)}
    for k in range(1, 201):
        y = core.step((k - 1) * 0.01, 0.01, u)["y"]
    np.testing.assert_allclose(y, 1 - np.exp(-2.0 / tau), rtol=1e-13)
    # with a varying step too: the step is exact for a held input
    core.reset({"y": np.zeros(6)}, u)
    for dt in (0.3, 0.01, 0.69, 1.0):
        y = core.step(0.0, dt, u)["y"]
    np.testing.assert_allclose(y, 1 - np.exp(-2.0 / tau), rtol=1e-13)


def test_lowpass_refuses_non_positive_time_constants():
    with pytest.raises(ValueError, match="tau must be positive"):
        LowpassCore({"tau": np.array([1, 1, 0, 1, 1, 1.0]), "settle_tol": 1e-3})


def test_zoh_discretisation_matches_the_closed_form():
    w, dt = 3.0, 0.37
    A = np.array([[0.0, 1.0], [-w * w, 0.0]])
    B = np.array([[0.0], [1.0]])
    Ad, Bd = zoh_discretise(A, B, dt)
    c, s = math.cos(w * dt), math.sin(w * dt)
    np.testing.assert_allclose(Ad, [[c, s / w], [-w * s, c]], atol=1e-14)
    np.testing.assert_allclose(Bd[:, 0], [(1 - c) / w ** 2, s / w], atol=1e-14)


@pytest.mark.parametrize("seed", range(5))
def test_expm_agrees_with_scipy(seed):
    import scipy.linalg
    rng = np.random.default_rng(seed)
    # the units' steps have norms below 1; at norm ~100 (results ~1e29) eight squarings
    # amplify rounding, and both implementations differ by ~1e-11 relative
    for scale, rtol in ((1e-3, 1e-13), (0.3, 1e-13), (3.0, 1e-12), (40.0, 1e-9)):
        M = rng.normal(size=(4, 4)) * scale
        ref = scipy.linalg.expm(M)
        np.testing.assert_allclose(expm(M), ref, rtol=rtol, atol=rtol * np.abs(ref).max())
    # a defective matrix (critical damping: one repeated eigenvalue) is no special case
    J = np.array([[-2.0, 1.0], [0.0, -2.0]])
    np.testing.assert_allclose(expm(J * 0.7), np.exp(-1.4) * np.array([[1, 0.7], [0, 1]]),
                               rtol=1e-14)


def test_undamped_oscillator_conserves_energy_and_damped_one_loses_it():
    p = {"mass": 2.0, "stiffness": 8.0, "damping": 0.0, "coupling": 0.0}
    core = OscillatorCore(p)
    core.reset({"x": 0.5, "v": 0.0}, {"x_other": 0.0, "f_ext": 0.0})
    energies = [core.step(k * 0.05, 0.05, {"x_other": 0.0, "f_ext": 0.0})["energy"]
                for k in range(400)]
    np.testing.assert_allclose(energies, 0.5 * 8.0 * 0.25, rtol=1e-12)
    core.tune({**p, "damping": 0.4})
    e = [core.step(k * 0.05, 0.05, {"x_other": 0.0, "f_ext": 0.0})["energy"] for k in range(400)]
    assert np.all(np.diff(e) <= 1e-15) and e[-1] < 0.05 * e[0]


def test_oscillator_static_deflection_under_a_constant_force():
    core = OscillatorCore({"mass": 1.0, "stiffness": 10.0, "damping": 3.0, "coupling": 5.0})
    core.reset({"x": 0.0, "v": 0.0}, {"x_other": 0.3, "f_ext": 1.5})
    for k in range(2000):
        out = core.step(k * 0.01, 0.01, {"x_other": 0.3, "f_ext": 1.5})
    # k x = k_c (x_other - x) + f  ->  x = (k_c x_other + f) / (k + k_c)
    assert out["x"] == pytest.approx((5.0 * 0.3 + 1.5) / 15.0, rel=1e-12)
    assert out["f_coupling"] == pytest.approx(5.0 * (0.3 - out["x"]), rel=1e-12)


# ----------------------------------------------------------------------------- any master's step
def _jitter_inputs(spec, seed: int):
    """Inputs of a unit's core: Real ones small random values, Integer ones their maximum."""
    rng = np.random.default_rng(seed)
    inputs = spec.defaults("input")
    for p in spec.ports_of("input"):
        if p.type == "Real":
            x = 0.1 * rng.standard_normal(p.size)
            inputs[p.name] = x if p.size > 1 else float(x[0])
        elif p.type == "Integer" and p.max is not None:
            inputs[p.name] = p.max[0]
    return inputs


def _footprint(obj, seen=None, depth=0) -> int:
    """Bytes of the Python containers and arrays a core holds (its attributes, their dicts,
    lists, sets, tuples, arrays and objects of valvesim's own classes, recursively): what
    grows when a core keeps something per step."""
    import sys
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 8:
        return 0
    seen.add(id(obj))
    n = sys.getsizeof(obj)
    if isinstance(obj, np.ndarray):
        return n
    if isinstance(obj, dict):
        return n + sum(_footprint(k, seen, depth + 1) + _footprint(v, seen, depth + 1)
                       for k, v in obj.items())
    if isinstance(obj, (list, tuple, set, frozenset)):
        return n + sum(_footprint(x, seen, depth + 1) for x in obj)
    if type(obj).__module__.startswith(("models.", "vsm_")):
        attrs = getattr(obj, "__dict__", {})
        slots = [getattr(obj, s) for s in getattr(type(obj), "__slots__", ())
                 if hasattr(obj, s)]
        return n + _footprint(attrs, seen, depth + 1) + _footprint(slots, seen, depth + 1)
    return n


# every unit with its defaults; the vision unit also in its geometric mode (the same step
# logic without a frame rendered and searched at each of the 3000 steps: the image mode's
# case, 3000 frames where its systems take 4 a second, is the slow tier's)
JITTER_CASES = [pytest.param(u, {}, id=u, marks=[pytest.mark.slow] if u == "vision" else [])
                for u in __import__("models.registry", fromlist=["UNITS"]).UNITS] + \
    [pytest.param("vision", {"mode": "geometric"}, id="vision-geometric")]


@pytest.mark.parametrize("unit, params", JITTER_CASES)
def test_every_unit_gives_the_same_results_with_a_jittering_step_and_bounded_memory(unit,
                                                                                    params):
    """libcosim passes each step as the difference of two double time points: the step jitters
    by an ulp. Every unit must give what it gives with the steady step, and keep no state per
    exact step size (its memory must not grow)."""
    import importlib
    spec = importlib.import_module(f"models.{unit}").UNIT
    h, n = 0.01, 400
    inputs = _jitter_inputs(spec, 3)
    steady, _ = spec.make_core(params)
    jitter, _ = spec.make_core(params)
    steps = [((k + 1) * h - k * h, k * h) for k in range(n)]
    assert len({dt for dt, _ in steps}) > 3  # the differences of doubles do jitter
    for (dt, t), k in zip(steps, range(n)):
        a = steady.step(k * h, h, inputs)
        b = jitter.step(t, dt, inputs)
    for name, x in a.items():
        np.testing.assert_allclose(np.asarray(b[name], dtype=float),
                                   np.asarray(x, dtype=float), rtol=1e-9, atol=1e-12,
                                   err_msg=f"{unit}.{name}")
    # a step a few ulps different at every step (2000 distinct sizes, all within 5e-13 of h)
    drift = [h * (1.0 + k * 2.2e-16) for k in range(2200)]
    for k in range(200):  # warm up
        jitter.step(k * h, drift[k], inputs)
    before = _footprint(jitter)
    for k in range(200, 2200):
        jitter.step(k * h, drift[k], inputs)
    growth = _footprint(jitter) - before
    assert growth < 20_000, f"{unit}: {growth} bytes more after 2000 jittering steps"
