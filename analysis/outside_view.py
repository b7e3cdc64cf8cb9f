"""The perturbed experiment seen from outside (the paper's Fig. 8 and 13 are external views):
a 3-D sketch of the vehicle, the arm and the panel at chosen moments of a run, beside the
onboard camera's frame at the same moment (the run's ``frames/``, [record] frames = true).

Everything is drawn from the truth: the vehicle's pose (``vehicle.eta``), the arm's joints
(``arm.q``, the ARM5E's chain from models.lib.arm5e) and the panel's pose (the panel unit's
parameters, as the run's system.toml resolved them).
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from models.lib import arm5e
from models.lib.gnc import Rzyx
from models.panel import UNIT

from .plotting import pyplot

# the Girona500's three hulls as a box (m): length, width, height (models.lib.girona500 size)
HULL = (1.5, 1.0, 1.0)
PANEL_SIZE = (0.8, 0.5)  # m: the panel's face (models.lib.vision's outline)


def _panel(folder: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The panel's centre, rotation and valve centres (world) as the run resolved them."""
    params = {}
    keep = ("panel_position", "panel_heading", "valve_centres")
    system, scenario = Path(folder) / "system.toml", Path(folder) / "scenario.toml"
    if system.is_file():
        doc = tomllib.loads(system.read_text())
        params = {k: np.asarray(v) for k, v in doc.get("units", {}).get("panel", {})
                  .get("parameters", {}).items() if k in keep}
    if scenario.is_file():  # the scenario's [set] wins over the system's
        doc = tomllib.loads(scenario.read_text())
        params.update({k.split(".", 1)[1]: np.asarray(v) for k, v in doc.get("set", {}).items()
                       if k.startswith("panel.") and k.split(".", 1)[1] in keep})
    _, out = UNIT.make_core(params)
    pose = np.asarray(out["panel_pose"], float)
    R = Rzyx(*pose[3:])
    valves = np.asarray(out["valve_pose"], float).reshape(4, 6)[:, :3]
    return pose[:3], R, valves


def _box(center, R, size):
    """The 12 edges of a box (world), each (2, 3)."""
    h = np.array(size) / 2
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    w = center + c @ R.T
    edges = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(c[i] != c[j]) == 1:
                edges.append(w[[i, j]])
    return edges


def arm_points(eta, q) -> np.ndarray:
    """The arm's joints in the world: the mount, then each frame of the chain (N, 3)."""
    arm = arm5e.ARM5E()
    frames = arm5e.chain(arm, [float(x) for x in q])
    pts = [np.array(arm5e.mount(arm))[:3, 3]] + [np.array(T)[:3, 3] for T in frames]
    R = Rzyx(*eta[3:])
    return eta[:3] + np.array(pts) @ R.T


def _frame_file(folder: Path, t: float) -> Path | None:
    """The vision unit's frame at time t (its step from the run's system.toml)."""
    frames = Path(folder) / "frames"
    period = 0.25
    system = Path(folder) / "system.toml"
    if system.is_file():
        period = float(tomllib.loads(system.read_text()).get("units", {}).get("vision", {})
                       .get("step", period))
    k = int(round(t / period))
    for kk in (k, k - 1, k + 1):
        f = frames / f"frame_{kk:05d}.jpg"
        if f.is_file():
            return f
    return None


def plot_moments(folder, tr: dict, moments, labels=None, title: str = ""):
    """One row per moment: the 3-D sketch (left), the onboard frame (right, if saved)."""
    import cv2
    plt = pyplot()
    folder = Path(folder)
    centre, R_P, valves = _panel(folder)
    t = np.asarray(tr["time"])
    eta_all = np.column_stack([tr[f"vehicle.eta[{i}]"] for i in range(1, 7)])
    q_all = np.column_stack([tr[f"arm.q[{i}]"] for i in range(1, 5)])
    n = len(moments)
    fig = plt.figure(figsize=(11, 3.6 * n))
    for row, tm in enumerate(moments):
        i = int(np.clip(np.searchsorted(t, tm), 0, len(t) - 1))
        eta, q = eta_all[i], q_all[i]
        a = fig.add_subplot(n, 2, 2 * row + 1, projection="3d")
        for e in _box(eta[:3], Rzyx(*eta[3:]), HULL):
            a.plot(*e.T, color="C0", lw=1)
        p = arm_points(eta, q)
        a.plot(*p.T, "-o", color="C1", lw=2.5, ms=3)
        for e in _box(centre, R_P, (0.02, PANEL_SIZE[0], PANEL_SIZE[1])):
            a.plot(*e.T, color="0.3", lw=1)
        a.scatter(*valves.T, color="C3", s=12)
        a.plot(*eta_all[: i + 1, :3].T, color="C0", lw=0.8, alpha=0.5)
        a.set_xlim(centre[0] - 3.8, centre[0] + 0.4)
        a.set_ylim(centre[1] - 1.2, centre[1] + 1.2)
        a.set_zlim(centre[2] + 0.8, centre[2] - 2.2)  # NED: down is positive, drawn down
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
        a.set_zlabel("z [m] (down)")
        a.view_init(elev=18, azim=-60)
        lab = labels[row] if labels else ""
        a.set_title(f"t = {t[i]:.1f} s {lab}: outside (truth)", fontsize=9)
        b = fig.add_subplot(n, 2, 2 * row + 2)
        f = _frame_file(folder, t[i])
        if f is not None:
            b.imshow(cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB))
            b.set_title(f"onboard camera, {f.name}", fontsize=9)
        else:
            b.text(0.5, 0.5, "no frame saved\n([record] frames = true)", ha="center",
                   va="center")
        b.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def events(folder) -> list:
    """The run's events as (name, time, duration) from its resolved scenario.toml."""
    doc = tomllib.loads((Path(folder) / "scenario.toml").read_text())
    return [(e.get("name", ""), float(e["time"]), float(e.get("duration", 0.0)))
            for e in doc.get("events", [])]
