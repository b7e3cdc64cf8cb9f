"""Step and perturbation responses: their figures of merit and plots (the runs behind them:
:mod:`analysis.response_figures`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orchestrator.results import recovery_time

from .plotting import pyplot


@dataclass(frozen=True)
class StepFigures:
    overshoot: float        # (peak - target) / (target - initial), >= 0
    settling_time: float    # s after t0 until the response stays within the band
    rise_time: float        # s from 10 % to 90 % of the step


def step_figures(t, y, target: float, t0: float = 0.0, band: float = 0.02) -> StepFigures:
    """Figures of merit of a step response ``y(t)`` toward ``target`` applied at ``t0``; the
    settling band is ``band`` times the step size."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    sel = t >= t0
    t, y = t[sel], y[sel]
    y0 = y[0]
    step = target - y0
    if step == 0:
        raise ValueError("the step has zero size")
    rel = (y - y0) / step
    outside = np.flatnonzero(np.abs(rel - 1.0) > band)
    settle = 0.0 if outside.size == 0 else (
        np.inf if outside[-1] == len(t) - 1 else t[outside[-1] + 1] - t0)
    r10, r90 = np.argmax(rel >= 0.1), np.argmax(rel >= 0.9)
    rise = t[r90] - t[r10] if rel.max() >= 0.9 else np.inf
    return StepFigures(overshoot=max(0.0, rel.max() - 1.0), settling_time=float(settle),
                       rise_time=float(rise))


def position_error(tr: dict) -> np.ndarray:
    """Distance of the vehicle from the origin (the station-keeping set point), m."""
    return np.sqrt(sum(tr[f"vehicle.eta[{i}]"] ** 2 for i in (1, 2, 3)))


def plot_surge_step(tr: dict, target: float = 0.2):
    plt = pyplot()
    f = step_figures(tr["time"], tr["vehicle.nu[1]"], target)
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
    t = tr["time"]
    a1.plot(t, tr["vehicle.nu[1]"], label="surge u")
    a1.axhline(target, color="k", lw=0.8)
    a1.axhspan(target * 0.98, target * 1.02, color="g", alpha=0.15, label="2 % band")
    a1.axhline(target * 1.1, color="r", ls=":", lw=0.8, label="10 % overshoot")
    a1.axvline(5.0, color="r", ls=":", lw=0.8)
    a1.set_ylabel("m/s")
    a1.set_title(f"surge step 0.2 m/s: overshoot {100 * f.overshoot:.1f} %, settles (2 %) in "
                 f"{f.settling_time:.2f} s, rise {f.rise_time:.2f} s")
    a1.legend(fontsize=8)
    for i, name in enumerate(("surge port", "surge stbd", "heave bow", "heave stern", "sway")):
        a2.plot(t, tr[f"vehicle.thrust[{i + 1}]"], label=name)
    a2.set_ylabel("thrust [N]")
    a2.set_xlabel("time [s]")
    a2.legend(fontsize=8, ncol=5)
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig, f


def plot_station_keeping(runs: dict, t_push: float = 10.0):
    """``runs``: label -> trace of a station-keeping run pushed at ``t_push``."""
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
    for label, tr in runs.items():
        t, d = tr["time"], position_error(tr)
        back = recovery_time(t, d, 0.01, since=t_push)
        back = "never" if back is None else f"{back:.2f} s"
        a1.plot(t, 100 * d, label=f"{label}: peak {100 * d.max():.1f} cm, back within 1 cm "
                f"for good {back} after the push, final {1000 * d[-1]:.3f} mm")
        a2.plot(t, tr["vehicle.eta[2]"] * 100, label=f"{label}: y")
    a1.axhline(5.0, color="r", ls=":", lw=0.8, label="5 cm")
    a1.axhline(1.0, color="g", ls=":", lw=0.8, label="1 cm")
    a1.axvspan(t_push, t_push + 1.0, color="orange", alpha=0.2, label="100 N push")
    a1.set_ylabel("distance from set point [cm]")
    a1.set_title("station keeping, sideways push of 100 N for 1 s")
    a1.legend(fontsize=7)
    a2.axvspan(t_push, t_push + 1.0, color="orange", alpha=0.2)
    a2.set_ylabel("y [cm]")
    a2.set_xlabel("time [s]")
    a2.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def plot_reach(tr: dict):
    """The end-effector's distance to its target, the branch of the hierarchical command, the
    vehicle's advance and the arm's joints, from a run of the ``g500_arm`` system."""
    plt = pyplot()
    t = tr["time"]
    fig, (a1, a2, a3) = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    e = tr["reach.ee_error"]
    back = recovery_time(t, e, 0.01)
    a1.semilogy(t, np.maximum(e, 1e-6), label="grasp point to target")
    a1.axhline(0.01, color="g", ls=":", lw=0.8, label="1 cm")
    a1.set_ylabel("distance [m]")
    a1.set_title("reach a target 20 cm beyond the arm: within 1 cm after "
                 + ("never" if back is None else f"{back:.2f} s"))
    b = tr["reach.branch"]
    a1.fill_between(t, 1e-6, 1, where=b > 0.5, color="orange", alpha=0.2, step="post",
                    label="branch 1: vehicle fallback")
    a1.legend(fontsize=8)
    a2.plot(t, tr["vehicle.eta[1]"], label="vehicle x [m]")
    a2.plot(t, tr["vehicle.nu[1]"], label="vehicle u [m/s]")
    a2.legend(fontsize=8)
    for i, name in enumerate(("slew", "shoulder", "elbow", "roll")):
        a3.plot(t, tr[f"arm.q[{i + 1}]"], label=name)
    a3.set_ylabel("joints [rad]")
    a3.set_xlabel("time [s]")
    a3.legend(fontsize=8, ncol=4)
    for a in (a1, a2, a3):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
