"""Fixed-step integrators of x_dot = f(s, x), s the time since the step's start.

Written with + and * only, so that one function integrates numpy arrays (the readable
references) and CasADi symbols (the compiled kernels) alike.
"""
from __future__ import annotations


def rk4(f, x, dt, substeps: int):
    """``substeps`` classical Runge-Kutta steps of dt / substeps from x at s = 0 to s = dt."""
    h = dt / substeps
    for i in range(substeps):
        s = i * h
        k1 = f(s, x)
        k2 = f(s + h / 2, x + h / 2 * k1)
        k3 = f(s + h / 2, x + h / 2 * k2)
        k4 = f(s + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x
