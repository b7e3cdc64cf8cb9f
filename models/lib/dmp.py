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
steps of it. The authors' two code bugs are not copied: velocities are the measured ones, and
the phase is exact.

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
activations held (a linear ODE: the matrix exponential of its 2D x 2D system matrix, plus the
forcing), so it is stable at any tick (explicit Euler at K = 65, kV = 5 and 10 Hz diverges).
Plain numpy (and this package's own expm): the controller's FMU runs it without scipy.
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
    """Each column of ``x`` (N, D) smoothed by a Gaussian kernel of standard deviation
    ``sigma_s`` seconds (0: unchanged); the ends are mirrored about the end samples, so a
    trajectory that starts or ends at rest keeps its end values."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if sigma_s <= 0 or n < 3:
        return x.copy()
    half = min(int(math.ceil(3 * sigma_s / dt)), n - 1)
    k = np.exp(-0.5 * (np.arange(-half, half + 1) * dt / sigma_s) ** 2)
    k /= k.sum()
    # odd reflection about the end samples, x(-j) = 2 x(0) - x(j): a straight line stays one,
    # so the end values and a constant slope survive the smoothing
    head = 2 * x[:1] - x[half:0:-1]
    tail = 2 * x[-1:] - x[-2:-half - 2:-1]
    padded = np.concatenate([head, x, tail])
    return np.stack([np.convolve(padded[:, j], k, mode="valid") for j in range(x.shape[1])],
                    axis=1)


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
        duration = float(np.mean([t[-1] - t[0] for t, _ in demos]))
        dt = duration / (n - 1)
        tt = np.linspace(0.0, duration, n)
        Ys, X, Xd, Xdd = [], [], [], []
        raw = []
        for t, x in demos:
            u = (t - t[0]) / (t[-1] - t[0])  # each demonstration's own time, onto the mean
            xs = np.stack([np.interp(tt / duration, u, x[:, j]) for j in range(D)], axis=1)
            raw.append(xs)
            xs = smooth(xs, dt, self.smoothing)
            xd = np.gradient(xs, dt, axis=0)
            xdd = np.gradient(xd, dt, axis=0)
            Ys.append(xdd / self.kP + xd * (self.kV / self.kP) + xs)
            X.append(xs)
            Xd.append(xd)
            Xdd.append(xdd)
        Y = np.concatenate(Ys, axis=0)            # (M, D), M = demos x n
        self.duration_ = duration
        self.mean_ = np.mean(raw, axis=0)
        self.mu_t_ = np.linspace(0.0, duration, self.n_states)
        self.sigma_t_ = (duration / self.n_states) * 0.8
        H = np.tile(self.activations(tt), (len(demos), 1))  # (M, K)
        # Y = H Mu_x^T in the least-squares sense, all demonstrations at once
        self.mu_x_ = np.linalg.lstsq(H, Y, rcond=None)[0].T  # (D, K)
        W = np.empty((self.n_states, D, D))
        for i in range(self.n_states):
            r = (Y - self.mu_x_[:, i]) * H[:, i:i + 1]
            cov = np.atleast_2d(np.cov(r.T))
            W[i] = np.linalg.inv(cov + self.regularisation * np.eye(D))
        self.K_ = self._map_stiffness(W)
        if self.consistent and self.stiffness != "constant":
            X, Xd, Xdd = (np.concatenate(a, axis=0) for a in (X, Xd, Xdd))
            Kbar = np.einsum("mi,ide->mde", H, self.K_)
            f = Xdd + self.kV * Xd + np.einsum("mde,me->md", Kbar, X)
            A = np.einsum("mi,ide->mdie", H, self.K_).reshape(len(H) * D, self.n_states * D)
            self.mu_x_ = np.linalg.lstsq(A, f.reshape(-1), rcond=None)[0] \
                .reshape(self.n_states, D).T
        return self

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
            for i in range(K):
                out[i][np.ix_(b, b)] = V[i] @ np.diag(mapped[i]) @ V[i].T
        return out

    # ---------------------------------------------------------------------- reproduction
    def _system(self, t: float):
        """(Kbar, target) at time t: xdd = Kbar (target - x) - kV xd with the activations held."""
        h = self.activations(t)
        Kbar = np.einsum("i,ijk->jk", h, self.K_)
        force = np.einsum("i,ijk,ki->j", h, self.K_, self.mu_x_)
        return Kbar, np.linalg.solve(Kbar, force)

    def step(self, t: float, x, xd, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(x, xd) after ``dt`` from the measured (x, xd) at time t: the second-order system
        integrated exactly over the step with the activations of t held."""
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
        if d.get("format") != SKILL_FORMAT:
            raise ValueError(f"not a skill of format {SKILL_FORMAT}: {d.get('format')!r}")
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
        return obj

    def dumps(self, demonstrations: dict | None = None) -> str:
        return json.dumps(self.to_dict(demonstrations), indent=1)

    @classmethod
    def loads(cls, text: str) -> "DMP":
        return cls.from_dict(json.loads(text))
