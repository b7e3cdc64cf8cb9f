"""Dynamic Movement Primitives in Kormushev's attractor form (paper Section II, DESIGN 4.5).

Notation (movement_primitives; paper Eq. 1 to 3):
    x, xd, xdd   position, velocity, acceleration of the encoded variables    (D,)
    s            canonical (phase) variable, s = exp(-alpha t), t = -ln(s) / alpha
    h_i(t)       normalised Gaussian activations in time, K states             (K,)
    mu_x_i       attractor of state i                                          (D,)
    K_i          stiffness of state i (full D x D)                             (D, D)

Reproduction: xdd = sum_i h_i(t) [K_i (mu_x_i - x)] - kV xd (Eq. 1 with the damping outside
the sum: the activations sum to one). The paper's Eq. 2 and 3 carry sign typos; the right forms
t = -ln(s)/alpha, s_dot = -alpha s are used, and the phase is the exact solution s(t), not Euler
steps of it. The authors' two code bugs are not copied: the velocity a step starts from is a
real one (theirs was always zero: prevPos aliased currPos), and the phase is exact. Which
velocity is the caller's choice: the controller unit passes the skill's own velocity from its
last step by default, with the measured pose (the measured velocity echoed the vehicle's motion
back into the skill and made the command hunt; models.controller).

Learning (scikit-learn's split: settings as given, learned attributes end in ``_``, ``fit``
returns self): demonstrations resampled to one length over their mean duration, smoothed by a
Gaussian kernel of ``smoothing`` seconds (hand tremor of 2 mm at 5 Hz is 2 m/s^2 of acceleration
once differenced), velocities and accelerations by central differences; targets
Y = xdd/kP + xd kV/kP + x; attractors by one least-squares solve over all demonstrations
(Y = Mu_x H^T); stiffness per state from the inverse of the activation-weighted covariance of Y
around its attractor (plus ``regularisation`` I), its eigenvalues mapped into [kP_min, kP_max]
per block of dimensions (metres and radians do not share eigenvalues):

- ``"log"`` (default): the logarithms of the eigenvalues rescaled linearly over all states;
- ``"linear"``: the eigenvalues themselves (the authors' mapping; the near-zero variance at the
  goal dominates and every other state ends near kP_min, DESIGN 4.5);
- ``"constant"``: K_i = kP I, the standard DMP, consistent with the targets by construction.

One step of reproduction integrates the second-order system exactly over the tick with the
activations held, so it is stable at any tick (explicit Euler at K = 65, kV = 5 and 10 Hz
diverges): in the eigenvectors of the blended stiffness each mode is a damped oscillator solved
in closed form (about 35 us), equal to the matrix exponential of the 2D x 2D system (kept as
``step_expm``, about 90 us) to rounding; ``tabulate`` precomputes that exact step at every tick of
a fixed rate (3.5 us a step). Learning uses that the activations are the same for every
demonstration: the solves run against sums over demonstrations, and the consistent targets by
normal equations that factor by state and by block (2 ms for 5 x 500 x 6, 25 states; equal to the
plain stacked least squares to rounding, tested). Plain numpy: the controller's FMU runs it
without scipy.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields

import numpy as np

from .lti import zoh_discretise

STIFFNESS_MAPPINGS = ("log", "linear", "constant")
SKILL_FORMAT = "valvesim-skill-1"


def phase(t, alpha: float):
    """The canonical system's exact solution s(t) = exp(-alpha t) (s_dot = -alpha s, s(0) = 1)."""
    return np.exp(-alpha * np.asarray(t, dtype=float))


def phase_time(s, alpha: float):
    """The implicit time of a phase, t = -ln(s) / alpha (the paper's Eq. 2, sign corrected)."""
    return -np.log(np.asarray(s, dtype=float)) / alpha


def smooth(x: np.ndarray, dt: float, sigma_s: float) -> np.ndarray:
    """Each column of ``x`` (..., N, D: time along the second last axis) smoothed by a Gaussian
    kernel of standard deviation ``sigma_s`` seconds (0: unchanged); the ends are mirrored
    about the end samples, so a trajectory that starts or ends at rest keeps its end values."""
    x = np.asarray(x, dtype=float)
    n = x.shape[-2]
    if sigma_s <= 0 or n < 3:
        return x.copy()
    half = min(int(math.ceil(3 * sigma_s / dt)), n - 1)
    k = np.exp(-0.5 * (np.arange(-half, half + 1) * dt / sigma_s) ** 2)
    k /= k.sum()
    # odd reflection about the end samples, x(-j) = 2 x(0) - x(j): a straight line stays one,
    # so the end values and a constant slope survive the smoothing
    head = 2 * x[..., :1, :] - x[..., half:0:-1, :]
    tail = 2 * x[..., -1:, :] - x[..., -2:-half - 2:-1, :]
    padded = np.concatenate([head, x, tail], axis=-2)
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1, axis=-2)
    return windows @ k[::-1]


@dataclass
class DMP:
    """A DMP skill of any dimension. Settings as given; ``fit`` sets the learned attributes.

    Parameters
    ----------
    n_states : int
        K, the number of Gaussians in time (25: paper IV).
    kP, kV : float
        Stiffness used to build the targets (60) and damping (5), 1/s^2 and 1/s (DESIGN 4.5).
    kP_min, kP_max : float
        Range of the learned stiffness eigenvalues (5..65).
    alpha : float
        Decay of the canonical system, 1/s (1.0).
    stiffness : str
        ``"log"``, ``"linear"`` (the authors') or ``"constant"`` (see the module docstring).
    blocks : tuple of tuples, optional
        Dimensions whose stiffness is mapped together (default: all in one block); the 6-D
        skill uses ((0, 1, 2), (3, 4, 5)).
    smoothing : float
        Standard deviation in s of the Gaussian kernel applied to each demonstration before
        differencing (0: none).
    regularisation : float
        Added to each state's covariance before inversion (the authors' 1e-3).
    n_samples : int, optional
        Length the demonstrations are resampled to (default: the longest one's).
    consistent : bool
        Once the stiffness is learned, solve the attractors again with each state's own
        stiffness (the targets then match what reproduction integrates: sum_i h_i K_i mu_i =
        xdd + kV xd + (sum_i h_i K_i) x, in one least-squares solve); False keeps the attractors
        of the kP targets, as the authors do.
    """

    n_states: int = 25
    kP: float = 60.0
    kV: float = 5.0
    kP_min: float = 5.0
    kP_max: float = 65.0
    alpha: float = 1.0
    stiffness: str = "log"
    blocks: tuple | None = None
    smoothing: float = 0.3
    regularisation: float = 1e-3
    n_samples: int | None = None
    consistent: bool = True
    # learned
    duration_: float | None = field(default=None, repr=False)
    mu_t_: np.ndarray | None = field(default=None, repr=False)
    sigma_t_: float | None = field(default=None, repr=False)
    mu_x_: np.ndarray | None = field(default=None, repr=False)
    K_: np.ndarray | None = field(default=None, repr=False)
    mean_: np.ndarray | None = field(default=None, repr=False)  # (n, D): the demonstrations'
    # time-aligned mean (each resampled onto its own normalised time, not smoothed)
    demonstrations_: dict = field(default_factory=dict, repr=False)  # file name -> SHA-256,
    # as a skill file records them (empty for a skill fitted here)

    # ---------------------------------------------------------------------- checks
    def _check_settings(self):
        bad = []
        if int(self.n_states) != self.n_states or self.n_states < 1:
            bad.append("n_states must be an integer >= 1")
        for name in ("kP", "kV", "kP_min", "kP_max", "alpha"):
            if not getattr(self, name) > 0:
                bad.append(f"{name} must be > 0")
        if not self.kP_min <= self.kP_max:
            bad.append("kP_min must be <= kP_max")
        if self.stiffness not in STIFFNESS_MAPPINGS:
            bad.append(f"stiffness must be one of {', '.join(STIFFNESS_MAPPINGS)}")
        if self.smoothing < 0 or self.regularisation < 0:
            bad.append("smoothing and regularisation must be >= 0")
        if bad:
            raise ValueError("DMP settings: " + "; ".join(bad))

    @property
    def dim(self) -> int:
        return self.mu_x_.shape[0]

    # ---------------------------------------------------------------------- activations
    def activations(self, t) -> np.ndarray:
        """h(t): (K,) for a scalar time, (N, K) for an array; each row sums to one. The time is
        the implicit time of the exact phase, so it is ``t`` itself."""
        t = np.asarray(t, dtype=float)
        d = t[..., None] - self.mu_t_
        logp = -0.5 * d * d / self.sigma_t_
        logp -= logp.max(axis=-1, keepdims=True)  # normalised: no underflow far in the tails
        p = np.exp(logp)
        return p / p.sum(axis=-1, keepdims=True)

    # ---------------------------------------------------------------------- learning
    def fit(self, demonstrations) -> "DMP":
        """Learn from ``demonstrations``: a list of (t (N,), x (N, D)) pairs, each starting at
        t = 0 (or shifted to). Returns self."""
        self._check_settings()
        self._table = self._cache_key = None  # a table or blend of an earlier fit is stale
        demos = [(np.asarray(t, dtype=float), np.asarray(x, dtype=float))
                 for t, x in demonstrations]
        if not demos:
            raise ValueError("DMP.fit: no demonstrations")
        dims = {x.shape[1] if x.ndim == 2 else -1 for _, x in demos}
        if len(dims) != 1 or -1 in dims:
            raise ValueError("DMP.fit: every demonstration needs the same number of columns")
        for t, x in demos:
            if len(t) != len(x) or len(t) < 10 or np.any(np.diff(t) <= 0) or \
                    not np.all(np.isfinite(x)):
                raise ValueError("DMP.fit: each demonstration needs at least 10 finite samples "
                                 "at strictly increasing times")
        D = dims.pop()
        n = int(self.n_samples or max(len(t) for t, _ in demos))
        if self.n_states > n:  # checked before the work (once 74.5 GiB asked at 100000)
            raise ValueError(f"{self.n_states} states for demonstrations of {n} samples: a "
                             "state needs samples of its own; allowed: 1 to " + str(n) +
                             " states (25, the default, for the grasp)")
        duration = float(np.mean([t[-1] - t[0] for t, _ in demos]))
        dt = duration / (n - 1)
        tt = np.linspace(0.0, duration, n)
        raw = np.empty((len(demos), n, D))
        for k, (t, x) in enumerate(demos):  # each demonstration's own time, onto the mean
            u = (t - t[0]) / (t[-1] - t[0])
            for j in range(D):
                raw[k, :, j] = np.interp(tt / duration, u, x[:, j])
        X = smooth(raw, dt, self.smoothing)       # (demos, n, D)
        Xd = np.gradient(X, dt, axis=1)
        Xdd = np.gradient(Xd, dt, axis=1)
        Y = Xdd / self.kP + Xd * (self.kV / self.kP) + X
        self.duration_ = duration
        self.mean_ = raw.mean(axis=0)
        self.mu_t_ = np.linspace(0.0, duration, self.n_states)
        self.sigma_t_ = (duration / self.n_states) * 0.8
        H = self.activations(tt)                  # (n, K): the same for every demonstration
        # Y = H Mu_x^T in the least-squares sense over all demonstrations at once; the rows of H
        # repeat for each, so that is the solve against their mean, exactly
        # (the normal equations: H^T H is K x K and well conditioned, the Gaussians 2.5 sigma
        # apart)
        self.mu_x_ = np.ascontiguousarray(np.linalg.solve(H.T @ H, H.T @ Y.mean(axis=0)).T)
        cov = self._weighted_covariances(H, Y)
        self.K_ = self._map_stiffness(np.linalg.inv(cov + self.regularisation * np.eye(D)))
        if self.consistent and self.stiffness != "constant":
            # sum_i h_i K_i mu_i = xdd + kV xd + (sum_i h_i K_i) x, least squares over all
            # demonstrations: by the normal equations, whose blocks factor as
            # (H^T H)_ij K_i K_j and K_i (H^T F)_i
            self.mu_x_ = np.ascontiguousarray(self._consistent_targets(H, X, Xd, Xdd))
        return self

    def _weighted_covariances(self, H, Y) -> np.ndarray:
        """(K, D, D): per state i the sample covariance of r = h_i (y - mu_i) over all the
        demonstrations' samples, from sums over the samples (the rows of H repeat for each
        demonstration): sum r r^T = S2 - a mu^T - mu a^T + c mu mu^T with S2 = sum h^2 y y^T,
        a = sum h^2 y, c = sum h^2; mean r = (sum h y - mu sum h) / M."""
        n_d, n, D = Y.shape
        M = n_d * n
        mu = self.mu_x_.T                                          # (K, D)
        H2 = H * H
        Yn = Y.transpose(1, 0, 2)                                  # (n, demos, D)
        YY = (Yn.transpose(0, 2, 1) @ Yn).reshape(n, D * D)        # sum over demos of y y^T
        S2 = (H2.T @ YY).reshape(-1, D, D)
        a = H2.T @ Y.sum(axis=0)                                   # (K, D)
        c = H2.sum(axis=0) * n_d                                   # (K,)
        rbar = (H.T @ Y.sum(axis=0) - mu * (H.sum(axis=0) * n_d)[:, None]) / M
        rr = S2 - a[:, :, None] * mu[:, None, :] - mu[:, :, None] * a[:, None, :] + \
            (c[:, None, None] * mu[:, :, None] * mu[:, None, :])
        return (rr - M * rbar[:, :, None] * rbar[:, None, :]) / (M - 1)

    def _consistent_targets(self, H, X, Xd, Xdd) -> np.ndarray:
        """The attractors (D, K) that make reproduction match the demonstrations with each
        state's own stiffness, from the normal equations of the stacked least-squares problem
        (A mu = f with A[(m, d), (i, e)] = h_i(t_m) K_i[d, e]), which factor by state; and
        by block of dimensions, the stiffness being block diagonal."""
        K, D = self.n_states, X[0].shape[1]
        G = H.T @ H * len(X)                                      # (K, K)
        mu = np.empty((D, K))
        blocks = self.blocks if self.blocks and sorted(i for b in self.blocks for i in b) == \
            list(range(D)) else (tuple(range(D)),)
        for block in blocks:
            bl = list(block)
            Kb = np.ascontiguousarray(self.K_[:, bl][:, :, bl])     # (K, d, d)
            d = len(bl)
            KK = Kb[:, None] @ Kb[None]                             # (K, K, d, d): K_i K_j
            A = (G[:, :, None, None] * KK).transpose(0, 2, 1, 3).reshape(K * d, K * d)
            Kbar = (H @ Kb.reshape(K, d * d)).reshape(-1, d, d)    # sum_i h_i K_i, per sample
            f = Xdd[:, :, bl].sum(axis=0) + self.kV * Xd[:, :, bl].sum(axis=0) + \
                (Kbar @ X[:, :, bl].sum(axis=0)[:, :, None])[:, :, 0]  # summed over demos
            b = (Kb @ (H.T @ f)[:, :, None])[:, :, 0]
            mu[bl] = np.linalg.solve(A, b.reshape(-1)).reshape(K, d).T
        return mu

    def _map_stiffness(self, W: np.ndarray) -> np.ndarray:
        K, D = W.shape[0], W.shape[1]
        if self.stiffness == "constant":
            return np.tile(self.kP * np.eye(D), (K, 1, 1))
        blocks = self.blocks or (tuple(range(D)),)
        out = np.zeros_like(W)
        for block in blocks:
            b = list(block)
            sub = W[:, b][:, :, b]
            sub = 0.5 * (sub + np.transpose(sub, (0, 2, 1)))  # symmetric: real eigenvalues
            lam, V = np.linalg.eigh(sub)
            lam = np.maximum(lam, 1e-300)
            z = np.log(lam) if self.stiffness == "log" else lam
            lo, hi = z.min(), z.max()
            frac = (z - lo) / (hi - lo) if hi > lo else np.full_like(z, 0.5)
            mapped = self.kP_min + (self.kP_max - self.kP_min) * frac
            out[np.ix_(range(K), b, b)] = (V * mapped[:, None, :]) @ np.transpose(V, (0, 2, 1))
        return out

    # ---------------------------------------------------------------------- reproduction
    def _system(self, t: float):
        """(Kbar, target) at time t: xdd = Kbar (target - x) - kV xd with the activations held."""
        h = self.activations(t)
        Kbar = np.einsum("i,ijk->jk", h, self.K_)
        force = np.einsum("i,ijk,ki->j", h, self.K_, self.mu_x_)
        return Kbar, np.linalg.solve(Kbar, force)

    def _tables(self):
        """K_i flattened (K, D*D) and K_i mu_i (K, D), made once per learned skill."""
        key = (id(self.K_), id(self.mu_x_))
        if getattr(self, "_cache_key", None) != key:
            self._Kflat = np.ascontiguousarray(self.K_.reshape(self.n_states, -1))
            self._Kmu = np.einsum("ide,ei->id", self.K_, self.mu_x_)
            self._inv2var = -0.5 / self.sigma_t_
            self._cache_key = key
        return self._Kflat, self._Kmu

    def _modes(self, t: float, dt: float):
        """The step over dt at time t in the eigenvectors V of Kbar (symmetric positive
        definite): each mode is a damped oscillator e'' = -lam e - kV e' about the modal target
        g; returns V, g and its transition (Phi11, Phi12, Phi21, Phi22) per mode, from the
        roots r = (-kV +- sqrt(kV^2 - 4 lam)) / 2 (the critically damped limit where they
        meet)."""
        Kflat, Kmu = self._tables()
        d = t - self.mu_t_
        p = d * d * self._inv2var
        h = np.exp(p - p.max())
        h /= h.sum()
        D = Kmu.shape[1]
        lam, V = np.linalg.eigh((h @ Kflat).reshape(D, D))
        g = (h @ Kmu) @ V / lam
        kv = self.kV
        disc = np.sqrt((kv * kv - 4.0 * lam).astype(complex))
        crit = np.abs(disc) < 1e-6 * kv
        if crit.any():
            disc = np.where(crit, 1.0, disc)
        r1, r2 = 0.5 * (disc - kv), -0.5 * (disc + kv)
        E1, E2 = np.exp(r1 * dt), np.exp(r2 * dt)
        P12 = ((E1 - E2) / disc).real
        P11 = ((r1 * E2 - r2 * E1) / disc).real
        P22 = ((r1 * E1 - r2 * E2) / disc).real
        if crit.any():
            r = -0.5 * kv
            Ec = math.exp(r * dt)
            P11 = np.where(crit, (1 - r * dt) * Ec, P11)
            P12 = np.where(crit, dt * Ec, P12)
            P22 = np.where(crit, (1 + r * dt) * Ec, P22)
        return V, g, P11, P12, -lam * P12, P22

    def tabulate(self, dt: float, duration: float | None = None) -> "DMP":
        """Precompute the exact step over ``dt`` at every tick t_k = k dt up to ``duration``
        (default the skill's): z+ = Ad_k z + c_k with z = [x; xd], from the modal solution of
        :meth:`step`, which then uses the table at those times (within 1e-9 s) and solves
        afresh elsewhere. A controller ticking at a fixed rate calls it once (about 30 us a
        tick)."""
        duration = self.duration_ if duration is None else duration
        n = int(math.floor(duration / dt + 1e-9)) + 1
        D = self.dim
        Ad = np.empty((n, 2 * D, 2 * D))
        c = np.empty((n, 2 * D))
        for k in range(n):
            V, g, P11, P12, P21, P22 = self._modes(k * dt, dt)
            VT = V.T
            for (i, j), P in zip(((0, 0), (0, 1), (1, 0), (1, 1)), (P11, P12, P21, P22)):
                Ad[k, i * D:(i + 1) * D, j * D:(j + 1) * D] = (V * P) @ VT
            c[k, :D] = V @ (g - P11 * g)
            c[k, D:] = V @ (-P21 * g)
        self._table = (float(dt), Ad, c)
        return self

    def step(self, t: float, x, xd, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(x, xd) after ``dt`` from the measured (x, xd) at time t: the second-order system
        xdd = Kbar (target - x) - kV xd integrated exactly over the step with the activations
        of t held, in the eigenvectors of Kbar (:meth:`_modes`), or from the table of
        :meth:`tabulate` at its ticks. Equal to the matrix exponential of the 2D x 2D system
        (:meth:`step_expm`) to rounding, at a fraction of its cost."""
        table = getattr(self, "_table", None)
        if table is not None and dt == table[0]:
            k = int(round(t / dt))
            if 0 <= k < len(table[2]) and abs(t - k * dt) <= 1e-9:
                z = table[1][k] @ np.concatenate([x, xd]) + table[2][k]
                D = len(z) // 2
                return z[:D], z[D:]
        V, g, P11, P12, P21, P22 = self._modes(t, dt)
        e0 = x @ V - g
        v0 = xd @ V
        return V @ (P11 * e0 + P12 * v0 + g), V @ (P21 * e0 + P22 * v0)

    def step_expm(self, t: float, x, xd, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step` by the matrix exponential of the 2D x 2D system (the reference)."""
        x, xd = np.asarray(x, dtype=float), np.asarray(xd, dtype=float)
        D = len(x)
        Kbar, target = self._system(t)
        A = np.zeros((2 * D, 2 * D))
        A[:D, D:] = np.eye(D)
        A[D:, :D] = -Kbar
        A[D:, D:] = -self.kV * np.eye(D)
        B = np.zeros((2 * D, D))
        B[D:] = Kbar
        Ad, Bd = zoh_discretise(A, B, dt)
        z = Ad @ np.concatenate([x, xd]) + Bd @ target
        return z[:D], z[D:]

    def acceleration(self, t: float, x, xd) -> np.ndarray:
        """Eq. 1: xdd at time t."""
        Kbar, target = self._system(t)
        return Kbar @ (target - np.asarray(x, dtype=float)) - self.kV * np.asarray(xd, float)

    def mean_at(self, t: float) -> np.ndarray | None:
        """The demonstrations' time-aligned mean at time t (held at its end), or None."""
        if self.mean_ is None:
            return None
        tt = np.linspace(0.0, self.duration_, len(self.mean_))
        t = min(max(float(t), 0.0), self.duration_)
        return np.array([np.interp(t, tt, self.mean_[:, j]) for j in range(self.dim)])

    def rollout(self, x0, xd0=None, dt: float = 0.1, duration: float | None = None):
        """The skill integrated alone (open loop) from x0: (t (N,), x (N, D))."""
        duration = self.duration_ if duration is None else duration
        n = int(round(duration / dt)) + 1
        t = np.arange(n) * dt
        x = np.empty((n, self.dim))
        x[0] = x0
        v = np.zeros(self.dim) if xd0 is None else np.asarray(xd0, dtype=float)
        for k in range(n - 1):
            x[k + 1], v = self.step(t[k], x[k], v, dt)
        return t, x

    # ---------------------------------------------------------------------- files
    def to_dict(self, demonstrations: dict | None = None) -> dict:
        """The skill as plain data (floats as they are, for an exact JSON round trip);
        ``demonstrations``: file name -> SHA-256, recorded with it."""
        if self.mu_x_ is None:
            raise ValueError("DMP.to_dict: the skill has not been fitted")
        settings = {f.name: getattr(self, f.name) for f in fields(self)
                    if not f.name.endswith("_")}
        if settings["blocks"] is not None:
            settings["blocks"] = [list(b) for b in settings["blocks"]]
        return {"format": SKILL_FORMAT, "settings": settings,
                "learned": {"duration_": self.duration_, "mu_t_": self.mu_t_.tolist(),
                            "sigma_t_": self.sigma_t_, "mu_x_": self.mu_x_.tolist(),
                            "K_": self.K_.tolist(), "mean_": self.mean_.tolist()},
                "demonstrations": dict(demonstrations or {})}

    @classmethod
    def from_dict(cls, d: dict) -> "DMP":
        if not isinstance(d, dict):
            raise ValueError(f"a skill is a JSON object, not a {type(d).__name__}")
        if d.get("format") != SKILL_FORMAT:
            raise ValueError(f"not a skill of format {SKILL_FORMAT}: {str(d.get('format'))[:40]!r}")
        for key, kind in (("settings", dict), ("learned", dict)):
            if not isinstance(d.get(key), kind):
                raise ValueError(f"its {key!r} is missing or not an object")
        missing = [k for k in ("duration_", "mu_t_", "sigma_t_", "mu_x_", "K_")
                   if k not in d["learned"]]
        if missing:
            raise ValueError("its 'learned' lacks " + ", ".join(missing))
        unknown = sorted(set(d["settings"]) - {f.name for f in fields(cls)
                                                if not f.name.endswith("_")})
        if unknown:
            raise ValueError("its 'settings' has unknown keys: " + ", ".join(unknown)[:200])
        s = dict(d["settings"])
        if s.get("blocks") is not None:
            s["blocks"] = tuple(tuple(b) for b in s["blocks"])
        obj = cls(**s)
        obj._check_settings()
        L = d["learned"]
        obj.duration_ = float(L["duration_"])
        obj.mu_t_ = np.array(L["mu_t_"], dtype=float)
        obj.sigma_t_ = float(L["sigma_t_"])
        obj.mu_x_ = np.array(L["mu_x_"], dtype=float)
        obj.K_ = np.array(L["K_"], dtype=float)
        obj.mean_ = np.array(L["mean_"], dtype=float) if "mean_" in L else None
        recorded = d.get("demonstrations", {})
        obj.demonstrations_ = dict(recorded) if isinstance(recorded, dict) else {}
        if not (obj.duration_ > 0 and obj.sigma_t_ > 0):  # also false for NaN
            raise ValueError(f"its duration_ ({obj.duration_!r}) and sigma_t_ "
                             f"({obj.sigma_t_!r}) must be > 0")
        K, D = obj.mu_t_.shape[0] if obj.mu_t_.ndim == 1 else -1, obj.mu_x_.shape[0]
        if K != obj.n_states or obj.mu_x_.shape != (D, K) or obj.K_.shape != (K, D, D) or \
                not all(np.all(np.isfinite(a)) for a in (obj.mu_t_, obj.mu_x_, obj.K_)):
            raise ValueError(f"its learned arrays do not fit {obj.n_states} states (mu_t_ "
                             f"{obj.mu_t_.shape}, mu_x_ {obj.mu_x_.shape}, K_ {obj.K_.shape}) "
                             "or are not finite")
        return obj

    def dumps(self, demonstrations: dict | None = None) -> str:
        return json.dumps(self.to_dict(demonstrations), indent=1)

    @classmethod
    def loads(cls, text: str) -> "DMP":
        """A skill from its JSON text; ValueError (one line) if it is not one."""
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"not JSON ({e.msg} at line {e.lineno})") from None
        try:
            return cls.from_dict(d)
        except (TypeError, KeyError) as e:
            raise ValueError(f"a malformed skill ({type(e).__name__}: {str(e)[:100]})") from None
