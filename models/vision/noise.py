"""The vision unit's geometric mode and the noise model it draws from (issue 13).

The image mode renders every frame and runs the detector; a sweep of hundreds of runs wants
something cheaper that errs the same way. ``measure`` runs the image mode (the same renderer
and detector the unit uses) on seeded random views of the panel and tabulates, per bin of
range and view angle, the root-mean-square error of each component of the detection
(translation in the camera frame, rotation vector), the handles' angle error and, per bin of
range and of the panel's visible fraction, how often the panel is found. ``NoiseModel`` reads
that table back; the geometric mode then reports the true relative pose plus white Gaussian
noise of the table's size, found with the table's probability, and the table's variances as its
covariance. ``valvesim noise-model`` writes the file (models/vision/noise_model.json is the
shipped one; the command regenerates it bit for bit).

The image mode's own covariance (the detector's, for 1 px of pixel noise) is calibrated by the
same measurement: ``image_covariance_scale`` is the mean squared error over the predicted
variance, for the translation and for the rotation, so that the EKF is told the errors the
detector actually makes.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np

from ..lib import vision
from ..lib.arm5e import pose_matrix
from ..framework.shipped import shipped
from ..lib.camera import Camera, inverse

DEFAULT_NOISE_MODEL = Path(__file__).resolve().parent / "noise_model.json"
FORMAT = "valvesim-vision-noise-model-1"
RANGE_EDGES = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5)       # m, camera to panel centre
ANGLE_EDGES = (0.0, math.radians(15.0), math.radians(45.0))       # rad, view angle
FRACTION_EDGES = (0.0, 0.5, 0.9, 1.0 + 1e-9)                      # the panel's part in view
MIN_IN_BIN = 5  # detections for a bin's own figures; fewer: the nearest filled bin's
T_WP = pose_matrix([3.5, 0.0, 1.0, -math.pi / 2, 0.0, math.pi / 2])  # where the views look
CENTRES = np.array([-0.25, -0.125, 0.11, 0.0, -0.125, 0.11, 0.0, 0.125, 0.11,
                    0.25, -0.125, 0.11]).reshape(4, 3)
_GRID = np.array([(x, y, 0.0) for x in np.linspace(-0.4, 0.4, 17)
                  for y in np.linspace(-0.25, 0.25, 11)])


def visible_fraction(cam: Camera, T_CP, arm=None, arm_radius=None) -> float:
    """The fraction of the panel's face inside the image (on a 17 x 11 grid of its points),
    not hidden by the arm's links (camera-frame segments, radii) if given."""
    uv, z = cam.project(T_CP, _GRID)
    seen = cam.sees(uv, z)
    if arm is not None and seen.any():
        seen[seen] &= ~vision.occluded(cam, uv[seen], arm, arm_radius)
    return float(np.mean(seen))


def view_angle(T_CP) -> float:
    """The angle between the panel's normal and the line of sight to its centre (rad)."""
    t = T_CP[:3, 3]
    return math.acos(min(1.0, abs(float(T_CP[:3, 2] @ t)) / float(np.linalg.norm(t))))


def rotation_error(T_est, T_true) -> np.ndarray:
    """The rotation vector (camera frame) taking the true orientation to the estimate's."""
    return cv2.Rodrigues(T_est[:3, :3] @ T_true[:3, :3].T)[0].ravel()


def random_view(rng, cam: Camera, back=(0.6, 4.2), lateral=0.6, height=0.4, roll=0.05,
                pitch=0.08, yaw=0.5):
    """A seeded view: the vehicle ``back`` (m, camera to panel, uniform) in front of T_WP,
    off to the side and in height, rolled, pitched and yawed, each uniform within +- its
    span; by default the panel is whole, in part or not in view. Returns (T_CP, the world's
    up in the camera frame, back)."""
    b = rng.uniform(*back)
    eta = np.array([3.5 - b - 0.45, rng.uniform(-lateral, lateral),
                    1.0 - b * math.tan(cam.pitch) + 0.12 + rng.uniform(-height, height),
                    rng.uniform(-roll, roll), rng.uniform(-pitch, pitch),
                    rng.uniform(-yaw, yaw)])
    T_WC = pose_matrix(eta) @ cam.T_BC()
    return inverse(T_WC) @ T_WP, T_WC[:3, :3].T @ np.array([0.0, 0.0, -1.0]), b


def measure(n: int, preset: str = "moderate", seed: int = 0, cam: Camera | None = None,
            template=None, progress=None) -> list[dict]:
    """``n`` seeded views through the image mode: one row each (range, view angle, visible
    fraction, found, the errors and the detector's predicted variances when found)."""
    cam = cam or Camera()
    template = template if template is not None else vision.make_template(0)
    ren, det = vision.Renderer(cam, template, seed=seed), vision.Detector(cam, template)
    rng = np.random.default_rng([45, seed])
    rows = []
    for k in range(n):
        T, up, _ = random_view(rng, cam)
        angles = rng.uniform(-math.pi / 2, math.pi / 2, 4)
        img = ren.render(vision.Scene(T, CENTRES, angles), preset, seed=k)
        d = det.detect(img, up=up)
        row = {"range": float(np.linalg.norm(T[:3, 3])), "angle": view_angle(T),
               "fraction": visible_fraction(cam, T), "found": d is not None}
        if d is not None:
            row["error"] = [*(d.T_CP[:3, 3] - T[:3, 3]), *rotation_error(d.T_CP, T)]
            row["variance"] = list(np.diag(d.covariance))
            gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            row["handles"] = []
            for j, c in enumerate(CENTRES):
                a = vision.handle_angle(gray, cam, d.T_CP, c)
                if a is not None:
                    e = (a - angles[j] + math.pi / 2) % math.pi - math.pi / 2
                    row["handles"].append(float(e))
        rows.append(row)
        if progress is not None:
            progress(k + 1, n)
    return rows


def _bin(x, edges) -> int | None:
    i = int(np.searchsorted(edges, x, side="right")) - 1
    return i if 0 <= i < len(edges) - 1 else None


def fit(rows: list[dict], preset: str, seed: int) -> dict:
    """The noise model's table from ``measure``'s rows."""
    nr, na, nf = len(RANGE_EDGES) - 1, len(ANGLE_EDGES) - 1, len(FRACTION_EDGES) - 1
    errs = [[[] for _ in range(na)] for _ in range(nr)]
    hand = [[] for _ in range(nr)]
    seen = np.zeros((nr, nf))
    found = np.zeros((nr, nf))
    ratios = []
    for r in rows:
        i, f = _bin(r["range"], RANGE_EDGES), _bin(r["fraction"], FRACTION_EDGES)
        if i is None or f is None or r["fraction"] == 0.0:
            continue
        seen[i, f] += 1
        if not r["found"]:
            continue
        found[i, f] += 1
        a = _bin(r["angle"], ANGLE_EDGES)
        a = na - 1 if a is None else a
        e = np.asarray(r["error"])
        errs[i][a].append(e)
        hand[i] += r["handles"]
        ratios.append(e ** 2 / np.maximum(np.asarray(r["variance"]), 1e-30))
    sigma = np.full((nr, na, 6), np.nan)
    counts = np.zeros((nr, na), dtype=int)
    for i in range(nr):
        for a in range(na):
            counts[i, a] = len(errs[i][a])
            if counts[i, a] >= MIN_IN_BIN:
                sigma[i, a] = np.sqrt(np.mean(np.square(errs[i][a]), axis=0))
    for a in range(na):  # a sparse bin takes the nearest filled one's (same view angle)
        filled = [i for i in range(nr) if counts[i, a] >= MIN_IN_BIN]
        if not filled:
            raise ValueError(f"noise model: no view angle bin {a} has {MIN_IN_BIN} detections;"
                             " measure more frames")
        for i in range(nr):
            if counts[i, a] < MIN_IN_BIN:
                sigma[i, a] = sigma[min(filled, key=lambda j: abs(j - i)), a]
    hsig = []
    for i in range(nr):
        near = [j for j in range(nr) if len(hand[j]) >= MIN_IN_BIN]
        j = i if len(hand[i]) >= MIN_IN_BIN else min(near, key=lambda j: abs(j - i))
        hsig.append(float(np.sqrt(np.mean(np.square(hand[j])))))
    p = np.where(seen > 0, found / np.maximum(seen, 1), 0.0)
    for f in range(nf):  # a bin with no view takes the nearest viewed one's (same fraction),
        viewed = [i for i in range(nr) if seen[i, f] > 0]  # but never beyond the farthest
        for i in range(nr):                                  # view: the table ends there
            if seen[i, f] == 0 and viewed and i < max(viewed):
                p[i, f] = p[min(viewed, key=lambda j: abs(j - i)), f]
    R = np.array(ratios)
    scale = [float(np.mean(R[:, :3])), float(np.mean(R[:, 3:]))]
    return {"format": FORMAT, "preset": preset, "seed": seed, "frames": len(rows),
            "range_edges_m": list(RANGE_EDGES), "angle_edges_rad": list(ANGLE_EDGES),
            "fraction_edges": list(FRACTION_EDGES),
            "sigma": [[[float(v) for v in sigma[i, a]] for a in range(na)] for i in range(nr)],
            "detections": counts.tolist(), "handle_sigma_rad": hsig,
            "p_detect": p.tolist(), "views": seen.astype(int).tolist(),
            "image_covariance_scale": scale}


def summary(model: dict) -> str:
    """A table of the model: per range bin, the detections, the found fraction (whole panel in
    view), the RMS translation (mm) and rotation (deg) errors at the smaller view angles and the
    handles' angle error (deg)."""
    lines = ["found: the share of views with the panel whole in view that found it; the errors"
             " at view angles under 15 deg",
             "range (m)   found  detections  translation rms (mm)  rotation rms (deg)  handle"]
    e = model["range_edges_m"]
    for i in range(len(e) - 1):
        s = np.asarray(model["sigma"][i][0])
        n = model["detections"][i][0]
        lines.append(f"{e[i]:.1f}-{e[i + 1]:.1f}   {model['p_detect'][i][-1]:5.2f}  "
                     f"{sum(model['detections'][i]):10d}  "
                     f"{' '.join(f'{1000 * v:5.1f}' for v in s[:3])}        "
                     f"{' '.join(f'{math.degrees(v):5.2f}' for v in s[3:])}  "
                     f"{math.degrees(model['handle_sigma_rad'][i]):6.2f}"
                     + ("" if n >= MIN_IN_BIN else "  (errors: too few here, a nearer bin's)"))
    sc = model["image_covariance_scale"]
    lines.append(f"image mode covariance calibration: translation x {sc[0]:.2f}, rotation x "
                 f"{sc[1]:.2f} (mean squared error over the detector's variance)")
    return "\n".join(lines)


def write(model: dict, path: Path) -> None:
    Path(path).write_text(json.dumps(model, indent=1, sort_keys=True) + "\n")


class NoiseModel:
    """The table of a noise-model file, looked up by range, view angle and visible fraction."""

    def __init__(self, data: dict, path: str = "noise model"):
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ValueError(f"{path}: not a vision noise model (format {FORMAT!r}); "
                             "write one with valvesim noise-model")
        nr, na = len(RANGE_EDGES) - 1, len(ANGLE_EDGES) - 1
        shapes = {"range_edges_m": (nr + 1,), "angle_edges_rad": (na + 1,),
                  "fraction_edges": (len(FRACTION_EDGES),), "sigma": (nr, na, 6),
                  "handle_sigma_rad": (nr,), "p_detect": (nr, len(FRACTION_EDGES) - 1),
                  "image_covariance_scale": (2,)}
        for key, shape in shapes.items():
            try:
                ok = np.asarray(data[key], dtype=float).shape == shape
            except (KeyError, TypeError, ValueError):
                ok = False
            if not ok or not np.all(np.isfinite(np.asarray(data[key], dtype=float))):
                raise ValueError(f"{path}: {key}: missing or not {len(shape)}-D numbers of "
                                 f"shape {shape}; write the file with valvesim noise-model")
        self.data = data
        self.range_edges = np.asarray(data["range_edges_m"])
        self.angle_edges = np.asarray(data["angle_edges_rad"])
        self.fraction_edges = np.asarray(data["fraction_edges"])
        self.sigma = np.asarray(data["sigma"])
        self.handle_sigma = np.asarray(data["handle_sigma_rad"])
        self.p = np.asarray(data["p_detect"])
        self.image_scale = np.repeat(np.asarray(data["image_covariance_scale"]), 3)

    @classmethod
    def load(cls, path: str = "") -> "NoiseModel":
        file = Path(path) if path else shipped(__file__, DEFAULT_NOISE_MODEL.name)
        try:
            data = json.loads(file.read_text())
        except (OSError, ValueError) as e:
            raise ValueError(f"{file}: cannot read a vision noise model: {e}") from None
        return cls(data, str(file))

    def _range_bin(self, r: float) -> int | None:
        return _bin(r, self.range_edges)

    def p_detect(self, r: float, fraction: float) -> float:
        i, f = self._range_bin(r), _bin(fraction, self.fraction_edges)
        if i is None or f is None or fraction <= 0.0:
            return 0.0
        return float(self.p[i, f])

    def sigmas(self, r: float, angle: float) -> np.ndarray:
        """The six standard deviations (m, m, m, rad, rad, rad) at range ``r`` and view angle,
        linear in range between bin centres."""
        c = 0.5 * (self.range_edges[:-1] + self.range_edges[1:])
        a = _bin(angle, self.angle_edges)
        a = len(self.angle_edges) - 2 if a is None else a
        return np.array([np.interp(r, c, self.sigma[:, a, k]) for k in range(6)])

    def handle(self, r: float) -> float:
        c = 0.5 * (self.range_edges[:-1] + self.range_edges[1:])
        return float(np.interp(r, c, self.handle_sigma))

    def detect(self, rng, cam: Camera, T_CP, arm=None, arm_radius=None):
        """The geometric mode's detection of the panel at the true T_CP (the arm, if given,
        hiding part of it): None (not found), or (the measured T_CP, its covariance (6, 6))."""
        fraction = visible_fraction(cam, T_CP, arm, arm_radius)
        r = float(np.linalg.norm(T_CP[:3, 3]))
        if T_CP[2, 3] <= 0 or rng.uniform() >= self.p_detect(r, fraction):
            return None
        s = self.sigmas(r, view_angle(T_CP))
        e = rng.normal(0.0, 1.0, 6) * s
        T = T_CP.copy()
        T[:3, 3] += e[:3]
        T[:3, :3] = cv2.Rodrigues(e[3:])[0] @ T_CP[:3, :3]
        return T, np.diag(s ** 2)
