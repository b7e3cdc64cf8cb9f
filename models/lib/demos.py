"""Demonstration files and skills learned from them (paper Section II, issue 12).

A demonstration is the grasp point's pose relative to the valve, in the valve frame (x along
the approach, into the panel; see :mod:`models.panel`), sampled in time::

    # valvesim demonstration
    # frame: valve
    # units: s, m, m, m, rad, rad, rad
    t,x,y,z,roll,pitch,yaw
    0.0,-2.61,0.02,0.31,0.01,0.0,0.02
    ...

Lines starting with ``#`` before the column header are comments, of which ``frame:`` and
``units:`` are required and checked; then one row per sample, times strictly increasing. Any
CSV in this shape works (a user's own demonstrations). Bad files raise :class:`DemoError`, which
names the file, the line and the problem.

The T-bar is symmetric: a demonstration's roll matters modulo pi, and :func:`align_rolls` turns
each demonstration's roll by a multiple of pi so that its end lies nearest the first one's.
"""
from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from .dmp import DMP

COLUMNS = ("t", "x", "y", "z", "roll", "pitch", "yaw")
UNITS = ("s", "m", "m", "m", "rad", "rad", "rad")
FRAME = "valve"
MIN_SAMPLES = 10
BLOCKS = ((0, 1, 2), (3, 4, 5))  # position and orientation: separate stiffness


class DemoError(ValueError):
    """A demonstration or skill file that cannot be used; ``str()`` is one line naming it."""

    def __init__(self, path, what: str, line: int | None = None):
        self.path, self.what, self.line = str(path), what, line
        super().__init__(f"{path}: " + (f"line {line}: " if line else "") + what)


def write_demo(path: Path, t, pose, comment: str = "") -> None:
    """Write one demonstration: times (N,) and poses (N, 6) in the valve frame."""
    t = np.asarray(t, dtype=float)
    pose = np.asarray(pose, dtype=float)
    lines = ["# valvesim demonstration" + (f": {comment}" if comment else ""),
             f"# frame: {FRAME}", "# units: " + ", ".join(UNITS), ",".join(COLUMNS)]
    lines += [",".join(repr(float(v)) for v in (ti, *p)) for ti, p in zip(t, pose)]
    Path(path).write_text("\n".join(lines) + "\n")


def read_demo(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t (N,), pose (N, 6)) of a demonstration file, checked; raises DemoError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark is no problem
    except UnicodeDecodeError:
        raise DemoError(path, "not UTF-8 text") from None
    except OSError as e:
        raise DemoError(path, f"cannot be read: {e.strerror or e}") from None
    lines = text.splitlines()
    meta, i = {}, 0
    while i < len(lines) and (lines[i].startswith("#") or not lines[i].strip()):
        key, sep, value = lines[i][1:].partition(":")
        if sep:
            meta[key.strip().lower()] = value.strip()
        i += 1
    if meta.get("frame") is None:
        raise DemoError(path, f"no '# frame: {FRAME}' line before the columns")
    if meta["frame"] != FRAME:
        raise DemoError(path, f"frame {meta['frame'][:40]!r}; allowed: {FRAME!r} (the grasp "
                        "point relative to the valve)")
    if meta.get("units") is None:
        raise DemoError(path, f"no '# units: {', '.join(UNITS)}' line before the columns")
    units = tuple(u.strip() for u in meta["units"].split(","))
    if units != UNITS:
        raise DemoError(path, f"units {', '.join(units)[:80]!r}; allowed: {', '.join(UNITS)}")
    if i >= len(lines):
        raise DemoError(path, "no column header")
    header = tuple(c.strip() for c in lines[i].split(","))
    if header != COLUMNS:
        raise DemoError(path, f"columns {','.join(header)[:80]}; allowed: {','.join(COLUMNS)}",
                        i + 1)
    rows = []
    for n, line in enumerate(lines[i + 1:], start=i + 2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != len(COLUMNS):
            raise DemoError(path, f"{len(cells)} values, the header has {len(COLUMNS)}", n)
        try:
            row = [float(c) for c in cells]
        except ValueError:
            raise DemoError(path, "a value that is not a number", n) from None
        if not all(math.isfinite(v) for v in row):
            raise DemoError(path, "a value that is not finite (NaN or inf)", n)
        rows.append((n, row))
    if len(rows) < MIN_SAMPLES:
        raise DemoError(path, f"{len(rows)} samples; allowed: at least {MIN_SAMPLES}")
    data = np.array([r for _, r in rows])
    steps = np.diff(data[:, 0])
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise DemoError(path, "time does not increase (strictly)", rows[k][0])
    return data[:, 0] - data[0, 0], data[:, 1:]


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def align_rolls(demos) -> list:
    """The demonstrations with each roll turned by a multiple of pi (the bar's symmetry) so
    that its final roll lies nearest the first demonstration's."""
    ref = demos[0][1][-1, 3]
    out = []
    for t, pose in demos:
        pose = pose.copy()
        pose[:, 3] -= math.pi * round((pose[-1, 3] - ref) / math.pi)
        out.append((t, pose))
    return out


def demo_files(folder: Path) -> list[Path]:
    """The demonstrations of a folder: its ``*.csv`` files, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DemoError(folder, "not a folder; allowed: a folder of demonstration CSVs (as "
                        "valvesim demos record --out writes)")
    files = sorted(folder.glob("*.csv"))
    if not files:
        raise DemoError(folder, "holds no .csv demonstrations")
    return files


class DemoErrors(DemoError):
    """Several refused demonstrations: ``str()`` has one line for each."""

    def __init__(self, errors: list):
        self.errors = errors
        ValueError.__init__(self, f"{len(errors)} demonstrations refused:\n" +
                            "\n".join(f"  {e}" for e in errors))


def read_all(files) -> list:
    """Every file read (:func:`read_demo`); DemoErrors naming every bad one."""
    demos, errors = [], []
    for f in files:
        try:
            demos.append(read_demo(f))
        except DemoError as e:
            errors.append(e)
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise DemoErrors(errors)
    return demos


def oddities(files, demos) -> list[str]:
    """Warnings for demonstrations that read well but look wrong for a grasp approach: angles
    beyond 2 pi (degrees under a rad header?), an end far from the handle."""
    out = []
    for f, (_, pose) in zip(files, demos):
        if np.abs(pose[:, 3:]).max() > 2 * math.pi:
            out.append(f"{f}: angles up to {np.abs(pose[:, 3:]).max():.3g}, beyond 2 pi: are "
                       "they degrees? The header says rad")
        end = float(np.linalg.norm(pose[-1, :3]))
        if end > END_WARNING:
            out.append(f"{f}: it ends {100 * end:.1f} cm from the handle's centre (the valve "
                       "frame's origin); a grasp approach ends on it")
    return out


END_WARNING = 0.05  # m: a demonstration ending farther from the handle than this is odd


def learn(folder: Path, n_states: int = 25, **settings):
    """A 6-D skill (:class:`models.lib.dmp.DMP`) learned from every demonstration of
    ``folder``; returns (skill, {file name: SHA-256})."""
    files = demo_files(folder)
    return learn_from(files, read_all(files), n_states, **settings)


def learn_from(files, demos, n_states: int = 25, **settings):
    """:func:`learn` on demonstrations already read (``demos``, from ``files``)."""
    demos = align_rolls(demos)
    settings.setdefault("blocks", BLOCKS)
    skill = DMP(n_states=n_states, **settings).fit(demos)
    return skill, {f.name: sha256(f) for f in files}


def check_hashes(skill_file: Path, recorded: dict, folder: Path) -> list[str]:
    """Warnings for demonstrations of ``folder`` that differ from those a skill recorded, are
    missing, or were not among them (``learn`` would take them); DemoError if ``folder`` is
    not a folder."""
    warnings = []
    folder = Path(folder)
    if not folder.is_dir():
        raise DemoError(folder, "not a folder of demonstrations")
    for f in sorted(folder.glob("*.csv")):
        if f.name not in recorded:
            warnings.append(f"{skill_file}: {f} is not one of the demonstrations it was "
                            "learned from")
    for name, digest in sorted(recorded.items()):
        f = folder / name
        if not f.is_file():
            warnings.append(f"{skill_file}: demonstration {name} is not in {folder}")
        elif sha256(f) != digest:
            warnings.append(f"{skill_file}: demonstration {f} changed since the skill was "
                            "learned (its SHA-256 differs)")
    return warnings


def time_aligned(demos, n: int) -> np.ndarray:
    """The demonstrations (list of (t, pose)) each resampled onto n samples of its own
    normalised time, as the DMP's learning does: (len(demos), n, 6)."""
    u = np.linspace(0.0, 1.0, n)
    out = []
    for t, x in demos:
        s = (t - t[0]) / (t[-1] - t[0])
        out.append(np.stack([np.interp(u, s, x[:, j]) for j in range(x.shape[1])], axis=1))
    return np.array(out)


def rollout_figures(skill, demos, dt: float = 0.1) -> dict:
    """How the skill's open-loop rollout (the DMP integrated alone from the mean start, at
    ``dt``) compares with the demonstrations (rolls aligned): the fraction of its duration
    inside their envelope (per dimension and time, widened by 1 cm or 1 deg), its RMSE to the
    time-aligned mean demonstration (position in m, each angle in deg) and the distance of its
    end from the mean final position (m)."""
    demos = align_rolls(demos)
    t, x = skill.rollout(np.mean([d[1][0] for d in demos], axis=0), dt=dt)
    D = time_aligned(demos, len(t))
    mean = D.mean(axis=0)
    widen = np.array([0.01] * 3 + [np.radians(1.0)] * 3)
    inside = np.all((x >= D.min(axis=0) - widen) & (x <= D.max(axis=0) + widen), axis=1)
    err = x - mean
    return {"inside_envelope": float(inside.mean()),
            "rmse_position_m": float(np.sqrt(np.mean(np.sum(err[:, :3] ** 2, axis=1)))),
            "rmse_angles_deg": [float(np.degrees(np.sqrt(np.mean(err[:, k] ** 2))))
                                for k in (3, 4, 5)],
            "end_error_m": float(np.linalg.norm(x[-1, :3] - mean[-1, :3])),
            "t": t, "rollout": x, "mean": mean}
