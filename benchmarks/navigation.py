"""``valvesim bench navigation``: the EKF-SLAM's predict (20 Hz) and camera update (4 Hz) with
the panel landmark in the state (12 states), each beside the same step written the textbook
way (dense F, F P F^T + Q; dense H, an explicit inverse, the Joseph form (I - KH) P (I - KH)^T +
K R K^T), measured in the same run. Budget (issue 13): predict plus a camera update at most
50 us. Figures are medians of interleaved repeats.
"""
from __future__ import annotations

import copy
import math
import statistics

import numpy as np

from models.framework.timing import Report
from models.framework.timing import per_call as _timed
from models.lib.arm5e import pose_matrix
from models.lib.camera import Camera, inverse
from models.lib.ekf import EKFSLAM

BUDGET_US = 50.0
T_WP = pose_matrix([3.5, 0.0, 1.0, -math.pi / 2, 0.0, math.pi / 2])
CAM_COV = np.diag([0.006, 0.003, 0.02, 0.03, 0.03, 0.01]) ** 2


def textbook_predict(f: EKFSLAM, dt: float):
    """The reference predict: dense F and Q."""
    n = len(f.x)
    F = np.eye(n)
    F[0:3, 3:6] = dt * np.eye(3)
    Q = np.zeros((n, n))
    Q[0:3, 0:3] = f.q * dt ** 3 / 3 * np.eye(3)
    Q[0:3, 3:6] = Q[3:6, 0:3] = f.q * dt ** 2 / 2 * np.eye(3)
    Q[3:6, 3:6] = f.q * dt * np.eye(3)
    f.x = F @ f.x
    f.P = F @ f.P @ F.T + Q


def textbook_update(f: EKFSLAM, nu, H, R):
    """The reference update: explicit inverse, the Joseph form as a product."""
    S = H @ f.P @ H.T + R
    Si = np.linalg.inv(S)
    K = f.P @ H.T @ Si
    f.x = f.x + K @ nu
    IKH = np.eye(len(f.x)) - K @ H
    f.P = IKH @ f.P @ IKH.T + K @ R @ K.T
    return float(nu @ Si @ nu)


def filter_with_landmark(seed: int = 0) -> tuple[EKFSLAM, np.ndarray]:
    """A filter with the landmark in its state, and a detection of it (T_CP)."""
    cam = Camera()
    rng = np.random.default_rng(seed)
    f = EKFSLAM([0.5, 0.0, 0.2], [0.05, 0.0, 0.0], [2, 2, 0.5, 0.02, 0.02, 0.02], 0.005,
                cam.T_BC(), confirm=1)
    T = inverse(pose_matrix([0.5, 0.0, 0.2, 0.0, 0.0, 0.0]) @ cam.T_BC()) @ T_WP
    f.update_camera(T, CAM_COV, np.eye(3))
    T = T.copy()
    T[:3, 3] += rng.normal(0.0, 0.003, 3)
    return f, T


def run_navigation_bench(quick: bool = False, out=None) -> dict:
    repeats, n = (5, 1000) if quick else (9, 4000)
    r = Report(f"valvesim bench navigation  (EKF-SLAM, 12 states; median of {repeats} "
               "interleaved repeats)", out)
    f, T = filter_with_landmark()
    R_WB = np.eye(3)
    ref = copy.deepcopy(f)
    nu0 = np.zeros(6)
    H0 = np.zeros((6, 12))
    H0[0:3, 0:3], H0[0:3, 6:9], H0[3:6, 9:12] = -np.eye(3), np.eye(3), np.eye(3)
    R0 = np.diag(np.diag(CAM_COV))
    rows = {k: [] for k in ("predict", "camera", "ref_predict", "ref_camera")}
    for _ in range(repeats):
        rows["predict"].append(_timed(lambda: f.predict(0.05), n))
        rows["camera"].append(_timed(lambda: f.update_camera(T, CAM_COV, R_WB, 1e-3), n))
        rows["ref_predict"].append(_timed(lambda: textbook_predict(ref, 0.05), n))
        rows["ref_camera"].append(_timed(lambda: textbook_update(ref, nu0, H0, R0), n))
    us = {k: 1e6 * statistics.median(v) for k, v in rows.items()}
    r.row("predict [us]", us["predict"], us["ref_predict"])
    r.note("baseline: the textbook predict, dense F P F^T + Q")
    r.row("camera update (model, noise, Joseph form) [us]", us["camera"], us["ref_camera"])
    r.note("baseline: the textbook update alone (H, R given; inverse; Joseph as a product)")
    total, ref_total = us["predict"] + us["camera"], us["ref_predict"] + us["ref_camera"]
    r.row("predict plus a camera update [us]", total, ref_total, f"<= {BUDGET_US:g} us",
          total <= BUDGET_US, ratio_digits=2)
    return us
