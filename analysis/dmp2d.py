"""The paper's 2-D example (Fig. 3 and 4): demonstrations that pass between two obstacles,
encoded by a DMP of 4 Gaussians in time (models.lib.dmp, the same code as the 6-D skill), and
the weights h_i(t) of its attractors.

The demonstrations are made here, seeded: each starts somewhere on the left, takes a smooth
(minimum-jerk) path through the gap between the obstacles and ends at the goal on the right,
with its own duration and a little hand tremor. Nothing in the DMP knows of the obstacles:
that the reproductions, from the demonstrations' starts and from new ones, go through the gap
is what the encoding learned.
"""
from __future__ import annotations

import numpy as np

from models.lib.dmp import DMP

from .plotting import pyplot

GOAL = np.array([1.0, 0.0])
OBSTACLES = ((0.5, 0.22, 0.12), (0.5, -0.22, 0.12))  # (x, y, radius) m: the gap is 0.2 m wide


def _min_jerk(s):
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def demonstrations(n: int = 5, seed: int = 0, dt: float = 0.02) -> list:
    """``n`` seeded 2-D demonstrations: (t (N,), x (N, 2)) pairs, t from 0."""
    rng = np.random.default_rng([2013, seed])
    out = []
    spread = np.linspace(-0.3, 0.3, n) if n > 1 else np.zeros(1)
    for k in range(n):
        T = rng.uniform(9.0, 11.0)
        t = np.arange(0.0, T + 1e-9, dt)
        s = _min_jerk(t / T)
        y0 = spread[k] + rng.uniform(-0.04, 0.04)  # the starts spread across the left
        x = np.column_stack([s * GOAL[0] + (1 - s) * rng.uniform(-0.05, 0.05),
                             # across: the start's offset gone by the gap (x = 0.5, s = 0.5)
                             y0 * np.exp(-(s / 0.18) ** 2) + 0.03 * np.sin(np.pi * s)
                             * rng.uniform(-1, 1)])
        x += rng.normal(0.0, 0.002, x.shape)  # tremor
        out.append((t, x))
    return out


def fit(demos, n_states: int = 4) -> DMP:
    """The 2-D DMP of ``n_states`` Gaussians (the paper's example: 4)."""
    return DMP(n_states=n_states, smoothing=0.2).fit(demos)


def through_gap(x: np.ndarray) -> bool:
    """Whether a path (N, 2) keeps clear of both obstacles."""
    return all(np.min(np.hypot(x[:, 0] - ox, x[:, 1] - oy)) > r for ox, oy, r in OBSTACLES)


def plot_fig3(demos, dmp: DMP, new_starts=((0.0, 0.3), (0.0, -0.3))):
    """Fig. 3: top, the demonstrations and the obstacles; bottom, the encoding: the K
    attractors (their positions, numbered in time order) and reproductions from each
    demonstration's start and from new starts."""
    plt = pyplot()
    fig, ax = plt.subplots(2, 1, figsize=(7, 8), sharex=True)
    for a in ax:
        for ox, oy, r in OBSTACLES:
            a.add_patch(plt.Circle((ox, oy), r, color="0.5", alpha=0.6))
        a.plot(*GOAL, "g*", ms=12)
        a.set_aspect("equal")
        a.grid(True, alpha=0.3)
        a.set_ylabel("y [m]")
    for i, (_, x) in enumerate(demos):
        ax[0].plot(x[:, 0], x[:, 1], "k-", lw=1, label="demonstrations" if i == 0 else None)
    ax[0].set_title("Fig. 3 (top): demonstrations, which pass between the two obstacles",
                    fontsize=9)
    ax[0].legend(fontsize=8)
    mu = dmp.mu_x_.T
    ax[1].plot(mu[:, 0], mu[:, 1], "o", color="C3", ms=9, label=f"{len(mu)} attractors")
    for i, m in enumerate(mu):
        ax[1].annotate(str(i + 1), m, textcoords="offset points", xytext=(6, 6), color="C3")
    starts = [x[0] for _, x in demos] + [np.asarray(s, float) for s in new_starts]
    for i, x0 in enumerate(starts):
        _, x = dmp.rollout(x0, dt=0.05)
        new = i >= len(demos)
        ax[1].plot(x[:, 0], x[:, 1], "-", color="C1" if new else "C0", lw=1.2,
                   label=("from new starts" if new else "from the demonstrations' starts")
                   if i in (0, len(demos)) else None)
    ax[1].set_title(f"Fig. 3 (bottom): the encoding, a DMP of {len(mu)} Gaussians",
                    fontsize=9)
    ax[1].set_xlabel("x [m]")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_fig4(dmp: DMP):
    """Fig. 4: the weights h_i(t) of each Gaussian over the skill's time."""
    plt = pyplot()
    t = np.linspace(0.0, dmp.duration_, 400)
    H = dmp.activations(t)
    fig, a = plt.subplots(figsize=(7, 3))
    for i in range(H.shape[1]):
        a.plot(t, H[:, i], lw=1.5, label=f"h{i + 1}")
    a.set_xlabel("time [s]")
    a.set_ylabel("weight")
    a.set_title("Fig. 4: the weights of the Gaussians over time (they sum to one)",
                fontsize=9)
    a.legend(fontsize=8)
    a.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
