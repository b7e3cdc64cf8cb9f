"""The DMP core (models/lib/dmp.py): the canonical system, learning, stiffness, exact steps,
any dimension, feedback from the measured state, the skill file."""
import json
import math

import numpy as np
import pytest

from models.lib.dmp import DMP, phase, phase_time, smooth


def minjerk(t, T, a, b):
    u = np.clip(np.asarray(t) / T, 0.0, 1.0)
    return a + (b - a) * (10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5)


def approaches(D=3, n=5, seed=1, tremor=0.002):
    """Synthetic demonstrations: minimum-jerk approaches of about 50 s to the origin from
    starts about (-2.5, 0.3, 0.2) (extra dimensions: small angles), with a 5 Hz tremor."""
    rng = np.random.default_rng(seed)
    start = np.array([-2.5, 0.3, 0.2, 0.05, -0.03, 0.1][:D])
    demos = []
    for _ in range(n):
        T = 50.0 * (1 + 0.05 * rng.standard_normal())
        t = np.arange(0.0, T, 0.1)
        x0 = start + 0.1 * rng.standard_normal(D)
        x = np.stack([minjerk(t, T, x0[j], 0.0) for j in range(D)], axis=1)
        x += tremor * np.sin(2 * np.pi * 5 * t + rng.uniform(0, 6))[:, None]
        demos.append((t, x))
    return demos


def mean_demo(demos, n=501):
    u = np.linspace(0, 1, n)
    return np.mean([np.stack([np.interp(u, (t - t[0]) / (t[-1] - t[0]), x[:, j])
                              for j in range(x.shape[1])], axis=1) for t, x in demos], axis=0)


def rollout_rmse(d, demos):
    mean = mean_demo(demos)
    t, x = d.rollout(mean[0], dt=0.1)
    ref = np.stack([np.interp(t, np.linspace(0, d.duration_, len(mean)), mean[:, j])
                    for j in range(mean.shape[1])], axis=1)
    return math.sqrt(np.mean(np.sum((x - ref) ** 2, axis=1))), x, mean


def test_phase_is_the_exact_solution_of_the_canonical_system():
    alpha = 1.0
    t = np.linspace(0, 50, 11)
    s = phase(t, alpha)
    np.testing.assert_allclose(phase_time(s, alpha), t, atol=1e-9)
    # s_dot = -alpha s (the paper's Eq. 3 with its sign corrected), by central differences
    h = 1e-6
    np.testing.assert_allclose((phase(t + h, alpha) - phase(t - h, alpha)) / (2 * h),
                               -alpha * s, rtol=1e-6, atol=1e-12)
    # the authors' Euler phase runs 5 % fast at dt = 0.1: after 1 s of steps...
    s_euler = (1 - alpha * 0.1) ** 10
    assert phase_time(s_euler, alpha) == pytest.approx(1.0536, abs=1e-3)


def test_activations_are_normalised_gaussians_in_time():
    d = DMP(n_states=4).fit(approaches(D=2))
    h = d.activations(np.linspace(0, d.duration_, 200))
    np.testing.assert_allclose(h.sum(axis=1), 1.0, atol=1e-12)
    assert (np.argmax(h, axis=1)[[0, -1]] == [0, 3]).all()  # first state first, last last
    assert d.sigma_t_ == pytest.approx(d.duration_ / 4 * 0.8)
    np.testing.assert_allclose(d.mu_t_, np.linspace(0, d.duration_, 4))
    assert np.all(np.isfinite(d.activations(1e4)))  # far in the tail: no underflow


def test_consistent_targets_reproduce_the_mean_demonstration_and_the_authors_mapping_lags():
    demos = approaches()
    ours = DMP().fit(demos)
    authors = DMP(stiffness="linear", consistent=False).fit(demos)
    r_ours, x, mean = rollout_rmse(ours, demos)
    r_auth, _, _ = rollout_rmse(authors, demos)
    assert r_ours < 0.01, r_ours                    # measured 3 mm
    assert r_auth > 3 * r_ours, (r_auth, r_ours)    # measured 3.5 cm: the lag of DESIGN 4.5
    assert np.linalg.norm(x[-1] - mean[-1]) < 0.005
    # both map the eigenvalues onto the whole range [kP_min, kP_max]
    for d in (ours, authors):
        lam = np.array([np.linalg.eigvalsh(K) for K in d.K_])
        assert lam.min() == pytest.approx(d.kP_min) and lam.max() == pytest.approx(d.kP_max)


def test_one_code_for_any_dimension_with_stiffness_blocks():
    for D, blocks in ((1, None), (2, None), (6, ((0, 1, 2), (3, 4, 5)))):
        demos = approaches(D=D, seed=D)
        d = DMP(blocks=blocks).fit(demos)
        assert d.mu_x_.shape == (D, 25) and d.K_.shape == (25, D, D)
        r, _, _ = rollout_rmse(d, demos)
        assert r < 0.01, (D, r)
        if blocks:  # metres and radians share no stiffness
            assert np.abs(d.K_[:, :3, 3:]).max() == 0.0


def test_each_step_is_exact_and_stable_where_explicit_euler_diverges():
    d = DMP(stiffness="constant", kP=65.0, kV=5.0).fit(approaches(D=1))
    x, v = np.array([1.0]), np.array([0.0])
    # exact: the step equals the analytic damped oscillator toward the held target
    Kbar, target = d._system(10.0)
    w2, c = float(Kbar[0, 0]), d.kV
    x1, v1 = d.step(10.0, x, v, 0.1)
    from scipy.linalg import expm
    A = np.array([[0, 1], [-w2, -c]])
    z = expm(A * 0.1) @ np.array([1.0 - target[0], 0.0])
    assert x1[0] - target[0] == pytest.approx(z[0], abs=1e-12)
    assert v1[0] == pytest.approx(z[1], abs=1e-12)
    # explicit Euler at K = 65, kV = 5, 10 Hz: spectral radius above one
    M = np.eye(2) + 0.1 * A
    assert max(abs(np.linalg.eigvals(M))) > 1.0
    xs = [x]
    for k in range(500):
        x, v = d.step(0.1 * k, x, v, 0.1)
        xs.append(x)
    assert np.all(np.isfinite(xs)) and abs(xs[-1][0]) < 0.05


def test_the_acceleration_is_eq_1_and_what_the_exact_step_integrates():
    """DMP.acceleration, the paper's Eq. 1 (xdd = Kbar (target - x) - kV xd): by hand at a
    state, and the derivative of the exact step over a short step (second order: the error of
    the one-sided difference falls 10 times for a step 10 times shorter)."""
    d = DMP().fit(approaches(D=3))
    x, xd = np.array([0.3, -0.1, 0.2]), np.array([0.05, 0.0, -0.02])
    Kbar, target = d._system(12.0)
    np.testing.assert_allclose(d.acceleration(12.0, x, xd), Kbar @ (target - x) - d.kV * xd,
                               rtol=0, atol=1e-12)
    errors = []
    for h in (1e-3, 1e-4):
        _, v1 = d.step(12.0, x, xd, h)
        errors.append(np.abs((v1 - xd) / h - d.acceleration(12.0, x, xd)).max())
    assert errors[1] < errors[0] / 5 and errors[1] < 1e-3 * np.abs(d.acceleration(12.0, x, xd)).max()


def test_feedback_from_the_measured_state_carries_on_along_the_skill_after_a_push():
    demos = approaches(D=3)
    d = DMP().fit(demos)
    mean = mean_demo(demos)
    x, v = mean[0].copy(), np.zeros(3)
    for k in range(500):
        if k == 200:
            x = x + np.array([0.0, 0.3, 0.0])  # pushed 30 cm sideways
        x, v = d.step(0.1 * k, x, v, 0.1)
    assert np.linalg.norm(x - mean[-1]) < 0.01  # still ends at the goal


def test_smoothing_removes_tremor_and_keeps_the_ends():
    t = np.arange(0, 50, 0.1)
    x = np.stack([minjerk(t, 50, 1.0, 0.0)], axis=1)
    noisy = x + 0.002 * np.sin(2 * np.pi * 2 * t + 0.3)[:, None]  # 2 mm of tremor at 2 Hz
    s = smooth(noisy, 0.1, 0.3)
    inner = slice(10, -10)
    assert np.abs(noisy - x)[inner].max() > 0.0015
    assert np.abs(s - x)[inner].max() < 0.0002
    line = np.linspace(0, 1, 50)[:, None]
    np.testing.assert_allclose(smooth(line, 0.1, 0.5), line, atol=1e-12)  # ends kept
    assert np.array_equal(smooth(noisy, 0.1, 0.0), noisy)


def test_the_skill_file_round_trips_exactly():
    d = DMP(blocks=((0, 1, 2), (3, 4, 5))).fit(approaches(D=6))
    text = d.dumps({"demo_1.csv": "ab" * 32})
    back = DMP.loads(text)
    assert back.dumps({"demo_1.csv": "ab" * 32}) == text
    for name in ("mu_t_", "mu_x_", "K_"):
        assert np.array_equal(getattr(back, name), getattr(d, name))
    assert back.duration_ == d.duration_ and back.blocks == d.blocks
    x0 = np.full(6, 0.1)
    assert np.array_equal(back.rollout(x0)[1], d.rollout(x0)[1])
    assert json.loads(text)["demonstrations"] == {"demo_1.csv": "ab" * 32}


@pytest.mark.parametrize("bad, what", [
    ([], "no demonstrations"),
    ([(np.arange(5.0), np.zeros((5, 2)))], "at least 10"),
    ([(np.arange(20.0)[::-1], np.zeros((20, 2)))], "increasing"),
    ([(np.arange(20.0), np.full((20, 2), np.nan))], "finite"),
    ([(np.arange(20.0), np.zeros((20, 2))), (np.arange(20.0), np.zeros((20, 3)))],
     "same number of columns"),
])
def test_bad_demonstrations_are_refused(bad, what):
    with pytest.raises(ValueError, match=what):
        DMP().fit(bad)


def test_bad_settings_are_refused():
    for kw in ({"n_states": 0}, {"kV": 0.0}, {"kP_min": 70.0}, {"stiffness": "cubic"},
               {"smoothing": -1.0}):
        with pytest.raises(ValueError, match="DMP settings"):
            DMP(**kw).fit(approaches(D=1))


def _reference_fit(d: DMP, demos):
    """The learning written plainly (the code before issue 12's speed-up): every demonstration
    stacked, one least-squares solve, one np.cov per state, and the consistent targets by a
    stacked least-squares solve over all samples and dimensions."""
    from models.lib.dmp import smooth as _smooth
    D = demos[0][1].shape[1]
    n = max(len(t) for t, _ in demos)
    duration = float(np.mean([t[-1] - t[0] for t, _ in demos]))
    dt = duration / (n - 1)
    tt = np.linspace(0.0, duration, n)
    Ys, X, Xd, Xdd = [], [], [], []
    for t, x in demos:
        u = (t - t[0]) / (t[-1] - t[0])
        xs = np.stack([np.interp(tt / duration, u, x[:, j]) for j in range(D)], axis=1)
        xs = _smooth(xs, dt, d.smoothing)
        xd = np.gradient(xs, dt, axis=0)
        xdd = np.gradient(xd, dt, axis=0)
        Ys.append(xdd / d.kP + xd * (d.kV / d.kP) + xs)
        X.append(xs), Xd.append(xd), Xdd.append(xdd)
    Y = np.concatenate(Ys)
    ref = DMP(**{k: getattr(d, k) for k in ("n_states", "kP", "kV", "kP_min", "kP_max",
                                            "alpha", "stiffness", "blocks", "smoothing",
                                            "regularisation")})
    ref.mu_t_ = np.linspace(0.0, duration, d.n_states)
    ref.sigma_t_ = duration / d.n_states * 0.8
    H = np.tile(ref.activations(tt), (len(demos), 1))
    mu = np.linalg.lstsq(H, Y, rcond=None)[0].T
    W = np.empty((d.n_states, D, D))
    for i in range(d.n_states):
        r = (Y - mu[:, i]) * H[:, i:i + 1]
        W[i] = np.linalg.inv(np.atleast_2d(np.cov(r.T)) + d.regularisation * np.eye(D))
    K = ref._map_stiffness(W)
    if d.consistent and d.stiffness != "constant":
        X, Xd, Xdd = (np.concatenate(a) for a in (X, Xd, Xdd))
        Kbar = np.einsum("mi,ide->mde", H, K)
        f = Xdd + d.kV * Xd + np.einsum("mde,me->md", Kbar, X)
        A = np.einsum("mi,ide->mdie", H, K).reshape(len(H) * D, d.n_states * D)
        mu = np.linalg.lstsq(A, f.reshape(-1), rcond=None)[0].reshape(d.n_states, D).T
    return mu, K


@pytest.mark.parametrize("settings", [
    {"blocks": ((0, 1, 2), (3, 4, 5))}, {"blocks": ((0, 1, 2), (3, 4, 5)), "consistent": False},
    {}, {"stiffness": "linear", "consistent": False}, {"stiffness": "constant"}])
def test_the_fast_learning_equals_the_plain_stacked_solves(settings):
    """fit() uses that the activations repeat for every demonstration (solves against their
    mean, covariances and normal equations from sums over samples, one block at a time): the
    same numbers as the plain stacked least squares, to rounding."""
    demos = approaches(D=6, n=4, seed=3)
    d = DMP(n_states=12, **settings).fit(demos)
    mu, K = _reference_fit(d, demos)
    assert np.abs(d.mu_x_ - mu).max() < 1e-9
    assert np.abs(d.K_ - K).max() < 1e-9 * d.kP_max


def test_the_modal_step_equals_the_matrix_exponential_also_critically_damped():
    """The step in Kbar's eigenvectors, closed form per mode, against the 12 x 12 matrix
    exponential: under- and overdamped modes (stiffness 5 to 65, kV = 5), the critically damped
    limit (K = kV^2 / 4 = 6.25 exactly), and from the table of tabulate() at its ticks."""
    demos = approaches(D=6, n=4, seed=3)
    rng = np.random.default_rng(5)
    for d in (DMP(blocks=((0, 1, 2), (3, 4, 5))).fit(demos),
              DMP(stiffness="constant", kP=6.25).fit(demos)):
        for k in range(60):
            t = rng.uniform(0, d.duration_ + 5)
            x, v = rng.normal(size=6), rng.normal(size=6)
            for a, b in zip(d.step(t, x, v, 0.1), d.step_expm(t, x, v, 0.1)):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-11)
        d.tabulate(0.1)
        for k in range(60):
            t = int(rng.integers(0, int(d.duration_ / 0.1))) * 0.1
            x, v = rng.normal(size=6), rng.normal(size=6)
            for a, b in zip(d.step(t, x, v, 0.1), d.step_expm(t, x, v, 0.1)):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-11)


def test_a_refit_drops_the_table_of_the_earlier_skill():
    d = DMP(blocks=((0, 1, 2), (3, 4, 5))).fit(approaches(D=6, n=4, seed=3)).tabulate(0.1)
    d.fit(approaches(D=6, n=4, seed=8))
    x, v = np.full(6, 0.2), np.zeros(6)
    for a, b in zip(d.step(1.0, x, v, 0.1), d.step_expm(1.0, x, v, 0.1)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-11)
