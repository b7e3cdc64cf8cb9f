"""Figures of the grasp approach in the valve frame (the paper's Fig. 9 to 12 and 14): the five
demonstrations dashed, the reproduction solid, the goal and the final point marked."""
from __future__ import annotations

import numpy as np

from models.controller.core import DEFAULT_SKILL
from models.lib import demos as _demos

from .plotting import pyplot

MEASURED = [f"controller.measured[{i}]" for i in range(1, 7)]
DESIRED = [f"controller.desired[{i}]" for i in range(1, 7)]
TRUE = [f"panel.grasp_pose[{i}]" for i in range(1, 7)]  # the truth, judged by the panel


def default_demonstrations() -> list:
    """The default skill's five demonstrations, (t, pose (N, 6)) in the valve frame, their
    rolls brought to the bar's (models.lib.demos.align_rolls)."""
    return _demos.align_rolls([_demos.read_demo(f) for f in
                               _demos.demo_files(DEFAULT_SKILL.parent / "demos")])


def _pose(tr: dict, cols) -> np.ndarray:
    return np.column_stack([tr[c] for c in cols])


def plot_reproduction(demos: list, tr: dict, title: str, push=None):
    """``demos``: (t, pose (N, 6)) pairs in the valve frame; ``tr``: a grasp run's trace.
    Top: the grasp point's path seen from above (x, y) and from the side (x, z), Fig. 9 (and
    Fig. 14 with ``push`` = (t0, t1), or a list of them, the pushed parts drawn red);
    bottom: roll, pitch and yaw against time, Fig. 10 to 12. The controller's path is what it
    believes (``controller.measured``: the navigation's estimate with perception); where the
    trace has the truth (``panel.grasp_pose``) it is drawn beside, and the distance to the
    handle is given both ways."""
    plt = pyplot()
    pushes = [] if push is None else [push] if np.isscalar(push[0]) else list(push)
    if "navigation.landmark" in tr:  # with perception: from when the panel is known
        tr = {k: v[np.asarray(tr["navigation.landmark"]) > 0] for k, v in tr.items()}
    t = tr["time"]
    x = _pose(tr, MEASURED)
    d = _pose(tr, DESIRED)
    truth = _pose(tr, TRUE) if all(c in tr for c in TRUE) else None
    fig = plt.figure(figsize=(11, 8))
    views = ((1, "y [m] (right)"), (2, "z [m] (down)"))
    for k, (j, label) in enumerate(views):
        a = fig.add_subplot(2, 2, k + 1)
        for n, (_, p) in enumerate(demos):
            a.plot(p[:, 0], p[:, j], "k--", lw=0.8, alpha=0.7,
                   label="demonstrations" if n == 0 else None)
        a.plot(x[:, 0], x[:, j], "b-", lw=1.5, label="reproduction, as believed "
               "(controller.measured)")
        if truth is not None:
            a.plot(truth[:, 0], truth[:, j], "-", color="m", lw=1.2, alpha=0.85,
                   label="reproduction, true (panel.grasp_pose)")
        a.plot(d[:, 0], d[:, j], "c:", lw=1.0, label="desired (DMP, one tick ahead)")
        for n, (t0, t1) in enumerate(pushes):
            m = (t >= t0) & (t <= t1 + 3.0)
            a.plot(x[m, 0], x[m, j], "r-", lw=2.0,
                   label="pushes and the 3 s after" if n == 0 else None)
            a.plot([x[m, 0][0]], [x[m, j][0]], "r>", ms=7)
        a.plot([0], [0], "go", ms=8, label="goal (the handle)")
        a.plot([x[-1, 0]], [x[-1, j]], "rx", ms=9, mew=2, label="final, believed")
        if truth is not None:
            a.plot([truth[-1, 0]], [truth[-1, j]], "mx", ms=9, mew=2, label="final, true")
        a.set_xlabel("x [m] (along the approach)")
        a.set_ylabel(label)
        if j == 2:
            a.invert_yaxis()
        a.grid(True, alpha=0.3)
        if k == 0:
            a.legend(fontsize=7)
    a = fig.add_subplot(2, 2, 3)
    for k, name in enumerate(("roll", "pitch", "yaw")):
        for n, (td, p) in enumerate(demos):
            a.plot(td, np.degrees(p[:, 3 + k]), "--", color=f"C{k}", lw=0.7, alpha=0.6)
        a.plot(t, np.degrees(x[:, 3 + k]), "-", color=f"C{k}", lw=1.5, label=f"{name}, believed")
        if truth is not None:
            a.plot(t, np.degrees(truth[:, 3 + k]), ":", color=f"C{k}", lw=1.5,
                   label=f"{name}, true")
    a.set_xlabel("time [s]")
    a.set_ylabel("angle in the valve frame [deg]")
    a.set_title("Fig. 10 to 12: roll, pitch, yaw (dashed: demonstrations)", fontsize=9)
    a.legend(fontsize=7, ncol=2)
    a.grid(True, alpha=0.3)
    a = fig.add_subplot(2, 2, 4)
    dist = np.linalg.norm(x[:, :3], axis=1)
    a.semilogy(t, np.maximum(dist, 1e-4), "b-", label="grasp point to the handle's centre, "
               "as believed")
    if truth is not None:
        a.semilogy(t, np.maximum(np.linalg.norm(truth[:, :3], axis=1), 1e-4), "m-",
                   label="the same, true")
    if "controller.mean_demo_error" in tr:
        a.semilogy(t, np.maximum(tr["controller.mean_demo_error"], 1e-4), "k-", lw=0.8,
                   label="to the mean demonstration at the same time")
    a.axhline(0.01, color="g", ls=":", lw=0.8, label="1 cm")
    for n, (t0, t1) in enumerate(pushes):
        a.axvspan(t0, t1, color="orange", alpha=0.3, label="pushes" if n == 0 else None)
    a.set_xlabel("time [s]")
    a.set_ylabel("distance [m]")
    a.legend(fontsize=7)
    a.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
