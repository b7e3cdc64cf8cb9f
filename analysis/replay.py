"""A results folder as a Rerun recording: the run in 3-D beside its camera and its signals, on
the simulation's timeline.

What is drawn in 3-D comes from the system's ``[replay]`` table (the system file, copied into
the results folder's ``system.toml``): one entry per thing to draw, each of a ``kind``:

- ``body``: a rigid body from a NED pose signal (x, y, z, roll, pitch, yaw), drawn as a box of
  ``size`` (m); ``ghost = true`` for a believed or desired pose beside the true one;
- ``arm5e``: the ARM5E's links and jaws on a ``body``, from its joint angles (``joints``) and
  its jaws' opening (``gripper``), by the forward kinematics of the arm unit's parameters;
- ``panel``: the panel and each valve's T-bar at its angle (``handles``), from the panel
  unit's parameters;
- ``frame``: a pose drawn as its axes, in the world or on a ``body`` (the grasp frame, the
  desired grasp pose);
- ``landmark``: a position with its standard deviations, drawn as the 2-sigma ellipsoid;
- ``arrow``: a vector signal (a push, a contact force), drawn from a ``body`` or a ``frame``
  at ``scale`` m per unit;
- ``camera``: the vision unit's camera on a ``body``: its frustum, and the frames it saved
  (the results folder's ``frames/``) in it.

An entry whose signals the scenario did not record is left out, and said. Every recorded signal
is also a time series (``signals/UNIT/VARIABLE``), whatever the system: a unit the mapping does
not name shows as its signals. Times are the simulation's (the ``sim`` timeline).
"""
from __future__ import annotations

import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import tomllib
import urllib.request
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.lib import arm5e
from models.lib.arm5e import ARM5E
from models.lib.camera import Camera
from models.lib.gnc import Rzyx, euler_zyx
from models.lib.valve_task import Jaws, panel_rotation, valve_transform
from models.lib.vision import PANEL_SIZE
from orchestrator.api import load
from orchestrator.cli.common import count_of
from orchestrator.errors import ConfigError
from orchestrator.results_reader import TRACES, TraceError, load_signals, load_trace

TIMELINE = "sim"
AXES = [(255, 0, 0), (0, 200, 0), (0, 80, 255)]  # a frame's x, y, z
KINDS = ("body", "arm5e", "panel", "frame", "landmark", "arrow", "camera")
COLOURS = {"body": (235, 200, 60, 140), "ghost": (80, 170, 255), "arm": (70, 70, 80),
           "panel": (150, 150, 150), "handle": (230, 60, 40), "landmark": (80, 220, 120),
           "arrow": (255, 80, 200)}


class ReplayError(ValueError):
    """A results folder or a mapping that cannot be replayed; the message says which and why."""


@dataclass
class Replay:
    """What a recording holds: its file, the entities drawn in 3-D (entity path -> the entry
    they came from), the signals as time series, the entries left out (and why), the frames."""
    path: Path
    entities: dict = field(default_factory=dict)
    signals: list = field(default_factory=list)
    left_out: dict = field(default_factory=dict)
    frames_shown: int = 0  # camera frames in the recording
    notes: list = field(default_factory=list)  # entries drawn without an optional signal


def quaternions(eta: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions (x, y, z, w) of the ZYX Euler angles in eta[:, 3:6]."""
    hr, hp, hy = eta[:, 3] / 2, eta[:, 4] / 2, eta[:, 5] / 2
    cr, sr, cp, sp, cy, sy = np.cos(hr), np.sin(hr), np.cos(hp), np.sin(hp), np.cos(hy), \
        np.sin(hy)
    return np.column_stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def covariance_ellipsoids(cov: np.ndarray, k: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """The k-sigma ellipsoids of covariances given as rows (xx, yy, zz, xy, xz, yz): (half
    sizes (n, 3), quaternions (n, 4) x, y, z, w of the rotation whose columns are the axes)."""
    half, quats = [], []
    for c in cov:
        P = np.array([[c[0], c[3], c[4]], [c[3], c[1], c[5]], [c[4], c[5], c[2]]])
        w, V = np.linalg.eigh(P)
        if np.linalg.det(V) < 0:  # a rotation, not a reflection
            V[:, 0] = -V[:, 0]
        half.append(k * np.sqrt(np.clip(w, 0.0, None)))
        quats.append(_quaternion_of(V))
    return np.array(half), np.array(quats)


def _quaternion_of(R: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix (Shepperd's method: the largest of the four first)."""
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i], q[j], q[k] = s / 4, (R[j, i] + R[i, j]) / s, (R[k, i] + R[i, k]) / s
    return np.array(q)


def in_world(body: np.ndarray, x: np.ndarray) -> np.ndarray:
    """World positions (n, 3) of the positions x[:, :3] given in the frame of the body at the
    NED poses ``body`` (n, 6), row by row."""
    return np.array([Rzyx(*b[3:6]) @ xi[:3] + b[:3] for b, xi in zip(body, x)])


def arm_points(arm: ARM5E, q) -> np.ndarray:
    """The arm's polyline in the vehicle frame (6, 3): its base, the four DH frames' origins,
    and the grasp point (the jaws' centre)."""
    frames = arm5e.chain(arm, [float(x) for x in q])
    pts = [np.array(arm5e.mount(arm))[:3, 3]] + [np.array(T)[:3, 3] for T in frames]
    pts.append(arm5e.grasp_pose(arm, q)[:3])
    return np.array(pts)


class _Scene:
    """One results folder read for drawing: its trace, its signals' descriptions, its plan
    (for parameters), its mapping."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        for names in (TRACES, ("signals.json",), ("scenario.toml",), ("system.toml",)):
            if not any((self.folder / n).is_file() for n in names):
                raise ReplayError(f"{self.folder}: not a results folder (no "
                                  f"{' or '.join(names)}); allowed: a folder that valvesim "
                                  "run wrote")
        try:
            self.trace = load_trace(self.folder)
            self.described = load_signals(self.folder)
        except (TraceError, OSError, ValueError) as e:
            raise ReplayError(str(e)) from None
        self.t = np.asarray(self.trace["time"], dtype=float)
        if len(self.t) == 0:
            raise ReplayError(f"{self.folder}: its trace has no rows to replay")
        try:
            self.plan = load(str(self.folder / "scenario.toml"))
        except ConfigError as e:
            raise ReplayError(f"{self.folder}: its scenario cannot be loaded again: "
                              f"{str(e).splitlines()[0]}") from None
        self.mapping = self._mapping()
        self.world = {}  # entry -> (n, 3) world positions of what it draws (arrows start there)
        self.frames_shown = 0
        self.notes = []  # what was drawn without an optional signal
    def _mapping(self) -> dict:
        doc = tomllib.loads((self.folder / "system.toml").read_text())
        mapping = doc.get("replay", {})
        for name, spec in mapping.items():
            kind = spec.get("kind") if isinstance(spec, dict) else None
            if kind not in KINDS:
                what = "no kind" if kind is None else f"{kind!r} is not a kind"
                raise ReplayError(f"{self.folder / 'system.toml'}: replay.{name}.kind: {what}; "
                                  f"allowed: {', '.join(KINDS)}")
        return mapping

    def signal(self, name: str) -> np.ndarray | None:
        """(n, size) of the recorded vector or scalar ``name`` (unit.variable), or None when it
        is not recorded whole (:meth:`missing` says why)."""
        if name in self.trace:
            return np.asarray(self.trace[name], dtype=float).reshape(-1, 1)
        cols = []
        while f"{name}[{len(cols) + 1}]" in self.trace:
            cols.append(np.asarray(self.trace[f"{name}[{len(cols) + 1}]"], dtype=float))
        if not cols or self._elements(name) != len(cols):
            return None
        return np.column_stack(cols)

    def _elements(self, name: str) -> int:
        return sum(1 for c in self.trace if c.startswith(name + "["))

    def missing(self, name: str) -> str:
        """Why the signal ``name`` is not drawn: not recorded, or only some of its elements."""
        some = sorted(c for c in self.trace if c.startswith(name + "["))
        if some:
            return f"only {', '.join(some)} of {name} is recorded"
        return f"{name} is not recorded"

    def vector(self, entry: str, spec: dict, key: str, size: int) -> np.ndarray | None:
        """The signal that ``spec[key]`` names, of ``size`` elements, or None when it is not
        recorded; a recorded one of another size is refused (ReplayError)."""
        x = self.signal(spec[key])
        if x is not None and x.shape[1] != size:
            raise ReplayError(f"{self.folder / 'system.toml'}: replay.{entry}.{key}: "
                              f"{spec[key]} has {x.shape[1]} elements; allowed: a signal of "
                              f"{size}")
        return x

    def body_pose(self, entry: str, spec: dict) -> np.ndarray | None:
        """The pose of the body ``spec["body"]`` names (an entry of kind body above)."""
        body = spec["body"]
        if self.mapping.get(body, {}).get("kind") != "body":
            bodies = [n for n, e in self.mapping.items() if e.get("kind") == "body"]
            raise ReplayError(f"{self.folder / 'system.toml'}: replay.{entry}.body: {body!r} is "
                              "not an entry of kind body; allowed: "
                              + (", ".join(bodies) or "none here: add a body entry"))
        return self.vector(body, self.mapping[body], "pose", 6)

    def parameters(self, unit: str) -> dict:
        """A unit's parameters and start values as the run had them: {base name: value}, a
        vector as a tuple."""
        ru = self.plan.units[unit]
        values = {v.name: v.start for v in ru.vars.scalars.values()}
        for v, x in self.plan.start_values.get(unit, []):
            values[v.name] = x
        out = {}
        for base, elems in ru.vars.vectors.items():
            if all(values.get(e) is not None for e in elems):
                out[base] = tuple(float(values[e]) for e in elems)
        for name, x in values.items():
            if "[" not in name and x is not None:
                out[name] = x
        return out


def durations(t) -> np.ndarray:
    """Times in seconds as the timeline's nanoseconds, rounded (4.1 s is 4100000000 ns, not
    the 4099999999 that truncating 4.1e9 gives)."""
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _time(scene: _Scene, rr):
    return [rr.TimeColumn(TIMELINE, duration=durations(scene.t))]


def _body(rec, rr, scene, name, spec, drawn) -> str | None:
    eta = scene.vector(name, spec, "pose", 6)
    if eta is None:
        return scene.missing(spec["pose"])
    path = f"world/{name}"
    rec.send_columns(path, indexes=_time(scene, rr), columns=rr.Transform3D.columns(
        translation=eta[:, :3], quaternion=quaternions(eta)))
    scene.world[name] = eta[:, :3]
    size = spec.get("size", (1.0, 1.0, 1.0))
    if isinstance(size, str):  # a parameter, "unit.name"
        unit, param = size.split(".", 1)
        size = scene.parameters(unit)[param]
    half = [0.5 * float(x) for x in size]
    ghost = bool(spec.get("ghost", False))
    rec.log(f"{path}/hull", rr.Boxes3D(half_sizes=[half], colors=[
        COLOURS["ghost" if ghost else "body"]], fill_mode=rr.components.FillMode.MajorWireframe
        if ghost else rr.components.FillMode.Solid), static=True)
    drawn[path] = name
    return None


def _arm(rec, rr, scene, name, spec, drawn) -> str | None:
    q = scene.vector(name, spec, "joints", 4)
    if q is None:
        return scene.missing(spec["joints"])
    body = scene.body_pose(name, spec)
    arm = ARM5E.from_params(scene.parameters(spec.get("unit", "arm")))
    pts = [arm_points(arm, qk) for qk in q]
    path = f"world/{spec['body']}/{name}"
    rec.send_columns(path, indexes=_time(scene, rr), columns=rr.LineStrips3D.columns(
        strips=pts, colors=[COLOURS["arm"]] * len(pts), radii=[0.03] * len(pts)
    ).partition([1] * len(pts)))
    grip = scene.vector(name, spec, "gripper", 1) if spec.get("gripper") else None
    if spec.get("gripper") and grip is None:
        scene.notes.append(f"{name} without {spec['gripper']} ({scene.missing(spec['gripper'])}:"
                           " the jaws drawn open)")
    jaws = Jaws.from_params(scene.parameters(spec["panel"])) if spec.get("panel") else Jaws()
    tips = []
    for k, qk in enumerate(q):  # the jaws' tips, apart along G's z as the jaws open
        G = arm5e.pose_matrix(arm5e.grasp_pose(arm, qk))
        opening = float(grip[k, 0]) if grip is not None else arm.jaw_max
        half = jaws.jaw_half_opening * min(1.0, max(0.0, opening / arm.jaw_max))
        tips += [G[:3, 3] + half * G[:3, 2], G[:3, 3] - half * G[:3, 2]]
    rec.send_columns(f"{path}/jaws", indexes=_time(scene, rr), columns=rr.Points3D.columns(
        positions=np.array(tips), radii=[0.01] * len(tips)).partition([2] * len(q)))
    x_be = np.array([arm5e.grasp_pose(arm, qk) for qk in q])  # the grasp frame G, vehicle frame
    rec.send_columns(f"{path}/grasp", indexes=_time(scene, rr), columns=rr.Transform3D.columns(
        translation=x_be[:, :3], quaternion=quaternions(x_be)))
    rec.log(f"{path}/grasp/axes", rr.Arrows3D(vectors=np.eye(3) * 0.1, colors=AXES), static=True)
    if body is not None:
        scene.world[name] = in_world(body, x_be)
    for p in (path, f"{path}/jaws", f"{path}/grasp"):
        drawn[p] = name
    return None


def _panel(rec, rr, scene, name, spec, drawn) -> str | None:
    unit = spec.get("unit", "panel")
    if unit not in scene.plan.units:
        return f"no unit {unit!r} in the system"
    p = scene.parameters(unit)
    pose = np.concatenate([p["panel_position"],
                           euler_zyx(panel_rotation(float(p["panel_heading"])))])
    path = f"world/{name}"
    rec.log(path, rr.Transform3D(translation=pose[:3], quaternion=quaternions(pose[None])[0]),
            static=True)
    scene.world[name] = np.tile(pose[:3], (len(scene.t), 1))
    rec.log(f"{path}/face", rr.Boxes3D(half_sizes=[[PANEL_SIZE[0] / 2, PANEL_SIZE[1] / 2, 0.01]],
                                        colors=[COLOURS["panel"]]), static=True)
    centres = np.asarray(p["valve_centres"], dtype=float).reshape(-1, 3)
    angles = scene.vector(name, spec, "handles", len(centres)) if spec.get("handles") else None
    if spec.get("handles") and angles is None:
        scene.notes.append(f"{name} without {spec['handles']} ({scene.missing(spec['handles'])}:"
                           " the handles drawn at their start angles)")
    if angles is None:
        angles = np.tile(np.asarray(p["handle_angle_0"], dtype=float), (len(scene.t), 1))
    half = 0.5 * Jaws.from_params(p).bar_length
    bars = []  # each T-bar along its valve frame's y axis, about the handle's centre
    for k in range(len(scene.t)):
        for j, c in enumerate(centres):
            T = valve_transform(pose, c, float(angles[k, j]))
            bars.append(np.array([T[:3, 3] - half * T[:3, 1], T[:3, 3] + half * T[:3, 1]]))
    rec.send_columns(f"world/{name}_handles", indexes=_time(scene, rr),
                     columns=rr.LineStrips3D.columns(strips=bars, colors=[COLOURS["handle"]] *
                                                     len(bars), radii=[0.0063] * len(bars)
                                                     ).partition([len(centres)] * len(scene.t)))
    drawn[path] = name
    drawn[f"world/{name}_handles"] = name
    return None


def _frame(rec, rr, scene, name, spec, drawn) -> str | None:
    x = scene.vector(name, spec, "pose", 6)
    if x is None:
        return scene.missing(spec["pose"])
    body = scene.body_pose(name, spec) if spec.get("body") else None
    path = f"world/{spec['body']}/{name}" if spec.get("body") else f"world/{name}"
    rec.send_columns(path, indexes=_time(scene, rr), columns=rr.Transform3D.columns(
        translation=x[:, :3], quaternion=quaternions(x)))
    length = float(spec.get("axes", 0.15))
    rec.log(f"{path}/axes", rr.Arrows3D(vectors=np.eye(3) * length, colors=AXES), static=True)
    if body is not None:
        scene.world[name] = in_world(body, x)
    elif not spec.get("body"):
        scene.world[name] = x[:, :3]
    drawn[path] = name
    return None


def _landmark(rec, rr, scene, name, spec, drawn) -> str | None:
    x = scene.signal(spec["pose"])
    if x is None:
        return scene.missing(spec["pose"])
    if x.shape[1] < 3:
        raise ReplayError(f"{scene.folder / 'system.toml'}: replay.{name}.pose: {spec['pose']} "
                          f"has {x.shape[1]} elements; allowed: a position or a pose (3 or more)")
    known = np.any(x != 0.0, axis=1)  # a landmark's pose is 0 until it is seen: nothing drawn
    cov = scene.vector(name, spec, "covariance", 6) if spec.get("covariance") else None
    if cov is not None:  # the ellipsoid of the covariance, its axes the eigenvectors
        half, quat = covariance_ellipsoids(cov[known])
    else:
        sigma = scene.vector(name, spec, "sigma", 3) if spec.get("sigma") else None
        if sigma is None:
            return f"neither {spec.get('covariance')} nor {spec.get('sigma')} is recorded"
        half, quat = 2.0 * sigma[known], np.tile([0.0, 0.0, 0.0, 1.0], (int(known.sum()), 1))
    path = f"world/{name}"
    rec.send_columns(path, indexes=_time(scene, rr), columns=rr.Ellipsoids3D.columns(
        centers=x[known, :3], half_sizes=half, quaternions=quat,
        colors=[COLOURS["landmark"]] * int(known.sum())).partition(known.astype(int)))
    drawn[path] = name
    return None


def _arrow(rec, rr, scene, name, spec, drawn) -> str | None:
    v = scene.vector(name, spec, "vector", 3)
    if v is None:
        return scene.missing(spec["vector"])
    at = spec["at"]
    path = f"world/{name}"
    origin = scene.world.get(at)  # an entry drawn before this one
    if origin is None:
        return f"its origin {at!r} is not drawn"
    rec.send_columns(path, indexes=_time(scene, rr), columns=rr.Arrows3D.columns(
        origins=origin, vectors=v * float(spec.get("scale", 0.005)),
        colors=[COLOURS["arrow"]] * len(v)))
    drawn[path] = name
    return None


def _camera(rec, rr, scene, name, spec, drawn) -> str | None:
    unit = spec.get("unit", "vision")
    if unit not in scene.plan.units:
        return f"no unit {unit!r} in the system"
    cam = Camera.from_params(scene.parameters(unit))
    scene.body_pose(name, spec)
    path = f"world/{spec['body']}/{name}"
    T = cam.T_BC()
    rec.log(path, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=True)
    rec.log(path, rr.Pinhole(image_from_camera=cam.K(), resolution=[cam.width, cam.height],
                             camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.3),
            static=True)
    drawn[path] = name
    folder = scene.folder / "frames"
    files = sorted(folder.glob("frame_*.jpg")) if folder.is_dir() else []
    if files:
        step = float(scene.plan.units[unit].step_mult * scene.plan.base_step)
        times = np.array([int(f.stem.split("_")[1]) * step for f in files])
        rec.send_columns(f"{path}/image", indexes=[rr.TimeColumn(TIMELINE,
                                                                 duration=durations(times))],
                         columns=rr.EncodedImage.columns(blob=[f.read_bytes() for f in files],
                                                         media_type=["image/jpeg"] * len(files)))
        drawn[f"{path}/image"] = name
        scene.frames_shown += len(files)
    return None


def blueprint(replay: Replay, units: list, look_at, extent: float):
    """The viewer's layout: the 3-D scene large, looked at from starboard and above toward
    ``look_at`` (NED, m) from about ``extent`` m, the camera's frames beside it (when there are
    any), and one plot per unit of its recorded signals."""
    import rerun.blueprint as rrb
    side = [rrb.Spatial2DView(origin=p, name="camera") for p in replay.entities
            if p.endswith("/image")]
    plots = [rrb.TimeSeriesView(origin=f"signals/{u}", name=u) for u in units]
    eye = rrb.archetypes.EyeControls3D(
        kind=rrb.components.Eye3DKind.Orbital, look_target=list(look_at), eye_up=[0.0, 0.0, -1.0],
        position=list(np.asarray(look_at) + extent * np.array([-0.3, 0.85, -0.45])))
    main = rrb.Spatial3DView(origin="world", name="3-D (world, NED)", eye_controls=eye)
    right = rrb.Vertical(*side, rrb.Tabs(*plots) if plots else rrb.TextLogView(), row_shares=(
        [1, 1] if side else None))
    return rrb.Blueprint(rrb.Horizontal(main, right, column_shares=[3, 2]),
                         rrb.TimePanel(state="expanded"), collapse_panels=True)


DRAW = {"body": _body, "arm5e": _arm, "panel": _panel, "frame": _frame,
        "landmark": _landmark, "arrow": _arrow, "camera": _camera}


def record(folder: str | Path, out: str | Path | None = None) -> Replay:
    """Write the recording of the results folder ``folder`` to ``out`` (default
    FOLDER/replay.rrd). Raises :class:`ReplayError` for a folder that is not a results folder,
    a trace cut short, or a run with nothing to draw in 3-D."""
    import rerun as rr
    scene = _Scene(Path(folder))
    out = Path(out) if out is not None else scene.folder / "replay.rrd"
    if not scene.mapping:
        raise ReplayError(f"{scene.folder / 'system.toml'}: nothing to draw in 3-D (no [replay] "
                          "table in the system); allowed: a system with a [replay] table "
                          "(docs/formats/replay.md)")
    if not out.parent.is_dir():
        raise ReplayError(f"{out}: its folder {out.parent} does not exist; allowed: a file in "
                          "an existing folder")
    tmp = out.with_name(f".{out.name}.part")
    rec = rr.RecordingStream("valvesim", recording_id=f"valvesim:{scene.folder.name}")
    try:  # whole or not at all: a refused mapping or a failure leaves no partial file
        rec.save(str(tmp))
        replay = _draw(rec, rr, scene, out)
        rec.flush()
        del rec
        tmp.replace(out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return replay


def _draw(rec, rr, scene: _Scene, out: Path) -> Replay:
    """Everything of the recording, into ``rec``: the mapping's entries, the signals, the
    layout."""
    replay = Replay(out)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
    for name, spec in scene.mapping.items():
        try:
            why = DRAW[spec["kind"]](rec, rr, scene, name, spec, replay.entities)
        except KeyError as e:
            raise ReplayError(f"{scene.folder / 'system.toml'}: replay.{name}: no key "
                              f"{e.args[0]!r}; allowed: the keys of a {spec['kind']} "
                              "(docs/formats/replay.md)") from None
        if why:
            replay.left_out[name] = why
    if not replay.entities:
        raise ReplayError(f"{scene.folder}: nothing to draw in 3-D: "
                          + "; ".join(f"{n}: {w}" for n, w in replay.left_out.items()))
    for col in scene.trace:
        if col == "time" or scene.trace[col].dtype == object:
            continue
        entity = "signals/" + col.replace(".", "/", 1).replace("[", "/").replace("]", "")
        rec.send_columns(entity, indexes=_time(scene, rr), columns=rr.Scalars.columns(
            scalars=np.asarray(scene.trace[col], dtype=float)))
        replay.signals.append(col)
    replay.frames_shown = scene.frames_shown
    replay.notes = list(scene.notes)
    units = list(dict.fromkeys(c.split(".", 1)[0] for c in replay.signals))
    ends = np.array([w[-1] for w in scene.world.values()])  # where each thing is at the end
    look_at = ends.mean(axis=0) if len(ends) else np.zeros(3)
    extent = max(5.0, 3.0 * float(np.max(np.linalg.norm(ends - look_at, axis=1))) if len(ends)
                 else 5.0)
    rec.send_blueprint(blueprint(replay, units, look_at, extent))
    return replay


def describe(replay: Replay) -> str:
    """The summary line of a recording."""
    size = replay.path.stat().st_size
    left = "; left out: " + ", ".join(f"{n} ({w})" for n, w in replay.left_out.items()) \
        if replay.left_out else ""
    left += "".join(f"; {n}" for n in replay.notes)
    return (f"{replay.path}: {count_of(len(set(replay.entities.values())), 'thing')} in 3-D, "
            f"{count_of(len(replay.signals), 'signal')}, {count_of(replay.frames_shown, 'frame')}"
            f", {size / 1e6:.3g} MB{left}")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def viewer_command() -> str:
    """The Rerun viewer's executable (shipped in the rerun-sdk wheel, beside this Python)."""
    here = Path(sys.executable).parent / "rerun"
    found = str(here) if here.is_file() else shutil.which("rerun")
    if not found:
        raise ReplayError("the Rerun viewer is not installed; allowed: pip install "
                          "'valvesim[replay]' (rerun-sdk)")
    return found


def serve(rrd: Path, port: int = 9090, grpc_port: int | None = None):
    """Start the web viewer on localhost with ``rrd`` loaded: (its process, its URL). The
    process serves until it is ended."""
    with socket.socket() as probe:  # a port another server holds would answer for the viewer
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as e:
            raise ReplayError(f"--port {port}: 127.0.0.1:{port} is in use ({e.strerror}); "
                              "allowed: a free port (--port)") from None
    grpc_port = grpc_port or _free_port()
    # a process group of its own: the rerun script starts the viewer's binary as its child,
    # and stop() ends them both
    proc = subprocess.Popen([viewer_command(), "--serve-web", str(rrd), "--bind", "127.0.0.1",
                             "--web-viewer-port", str(port), "--port", str(grpc_port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, RERUN_ANALYTICS="false"),
                            start_new_session=True)
    url = f"http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:  # until it answers
        if proc.poll() is not None:
            raise ReplayError(f"the Rerun web viewer ended at once: {proc.stderr.read()[-500:]}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=1.0) as r:
                if r.status == 200 and proc.poll() is None:
                    return proc, url
        except OSError:
            time.sleep(0.2)
    stop(proc)
    raise ReplayError(f"the Rerun web viewer did not answer on 127.0.0.1:{port} within 30 s")


def stop(proc) -> None:
    """End a viewer that :func:`serve` started, and the processes it started."""
    for sig, patience in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        deadline = time.monotonic() + patience
        while time.monotonic() < deadline:  # the whole group, not only its leader
            try:
                proc.wait(timeout=0.05)
            except subprocess.TimeoutExpired:
                continue
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.05)


CHROMIUM_FLAGS = ("--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                  "--use-angle=swiftshader", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync")


def _chromium() -> str:
    """The system's Chromium for Playwright: $VALVESIM_CHROMIUM, else chromium on the PATH."""
    chromium = os.environ.get("VALVESIM_CHROMIUM") or shutil.which("chromium") or \
        shutil.which("chromium-browser")
    if not chromium:
        raise ReplayError("--screenshot needs a Chromium; allowed: apt-get install chromium, "
                          "or VALVESIM_CHROMIUM=/path/to/chromium")
    return chromium


@contextmanager
def viewer_page(rrd: Path, size=(1280, 800)):
    """A headless Chromium's page on the web viewer serving ``rrd`` (the viewer and the
    browser ended on leaving)."""
    try:
        from playwright.sync_api import Error as PlaywrightError, sync_playwright
    except ImportError:
        raise ReplayError("--screenshot needs Playwright; allowed: pip install playwright "
                          "(and a Chromium: apt-get install chromium)") from None
    chromium = _chromium()
    proc, url = serve(rrd, port=_free_port())
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True,
                                        args=list(CHROMIUM_FLAGS))
            try:
                page = browser.new_page(viewport={"width": size[0], "height": size[1]})
                page.goto(url)
                yield page
            finally:
                browser.close()
    except PlaywrightError as e:
        raise ReplayError(f"the headless Chromium failed: {str(e).splitlines()[0]}") from None
    finally:
        stop(proc)


def screenshot(rrd: Path, png: Path, wait_s: float = 25.0, size=(1280, 800)) -> Path:
    """A PNG of the web viewer showing ``rrd``, taken by a headless Chromium (Playwright on
    the system's Chromium: $VALVESIM_CHROMIUM, else chromium on the PATH) after ``wait_s``
    seconds for the viewer to load and draw."""
    with viewer_page(rrd, size) as page:
        page.wait_for_timeout(1000 * wait_s)
        page.screenshot(path=str(png))
    return Path(png)


def hull_pixels(png: Path) -> int:
    """Pixels of the lit hull's yellow in the 3-D view of a viewer screenshot (1280 x 800,
    the layout of :func:`blueprint`): how much of the scene is drawn."""
    import cv2  # only here: this module is loaded by every valvesim command (its plugin)
    im = cv2.imread(str(png))[60:580, :760].astype(int)  # BGR
    b, g, r = im[..., 0], im[..., 1], im[..., 2]
    return int(((r > 140) & (g > 110) & (r - b > 60) & (g - b > 40) & (r > g)).sum())


def time_to_scene(rrd: Path, timeout_s: float = 30.0, step_s: float = 0.25) -> float:
    """Seconds from the web viewer's page load to its 3-D view showing the recording's scene
    (the hull drawn: :func:`hull_pixels` over 2000), in a headless Chromium; raises
    ReplayError when it does not within ``timeout_s``."""
    shot = Path(rrd).with_name(f".{Path(rrd).stem}.probe.png")
    with viewer_page(rrd) as page:
        t0 = time.perf_counter()
        try:
            while time.perf_counter() - t0 < timeout_s:
                page.screenshot(path=str(shot))
                if hull_pixels(shot) > 2000:
                    return time.perf_counter() - t0
                page.wait_for_timeout(1000 * step_s)
        finally:
            shot.unlink(missing_ok=True)
    raise ReplayError(f"{rrd}: the web viewer showed no scene within {timeout_s:g} s")
