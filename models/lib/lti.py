"""Linear time-invariant helpers in plain numpy (no scipy, so that units using them also run
in C masters: pythonfmu's interpreter shutdown aborts there once scipy is loaded, seen here).
"""
from __future__ import annotations

import math

import numpy as np


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a Taylor series (Moler and Van Loan
    1978, "Nineteen dubious ways", method 3). Scaled to norm <= 1/2 and summed to 20 terms:
    the truncation error, (1/2)^21 / 21!, is far below double precision.
    """
    M = np.asarray(M, dtype=float)
    norm = np.abs(M).sum(axis=1).max() if M.size else 0.0
    s = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    A = M / (2.0 ** s)
    E = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for k in range(1, 21):
        term = term @ A / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def zoh_discretise(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of x' = A x + B u over ``dt``.

    Returns (Ad, Bd) with x(t + dt) = Ad x(t) + Bd u, from the exponential of the augmented
    matrix [[A, B], [0, 0]] dt (Van Loan 1978).
    """
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]


class PerStep:
    """What a unit computes from its step size (a discretisation, a gain), kept for the last
    step size only and reused for any step within ``rtol`` of it.

    No unit may depend on an exact step: libcosim passes each step as the difference of two
    double time points, so its step jitters by an ulp. Cached per exact ``dt`` that added an
    entry (and a matrix exponential) at every step; this keeps one, and an ulp's difference in
    the step changes a discretisation far below double precision.
    """

    __slots__ = ("make", "rtol", "dt", "value")

    def __init__(self, make, rtol: float = 1e-9):
        self.make, self.rtol = make, rtol
        self.dt = None
        self.value = None

    def __call__(self, dt: float):
        last = self.dt
        if last is None or abs(dt - last) > self.rtol * last:
            self.value = self.make(dt)
            self.dt = dt
        return self.value
