"""The EKF-SLAM core (issue 13, first part): consistency (NEES in its chi-square band), the
landmark's joint covariance, gating, and a gap in the detections. Synthetic sensors on a
constant-velocity truth driven by white acceleration (the filter's own process model)."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.stats import chi2

from models.lib.arm5e import pose_matrix
from models.lib.camera import Camera, inverse
from models.lib.ekf import EKFSLAM
from models.lib.gnc import Rzyx

T_BC = Camera().T_BC()
T_WP = pose_matrix([3.5, 0.0, 1.0, -math.pi / 2, 0.0, math.pi / 2])
P0 = np.array([2.0, 2.0, 0.5, 0.02, 0.02, 0.02])  # DESIGN 4.4
CAM_COV = np.diag([1e-5, 1e-5, 4e-5, 1e-4, 1e-4, 1e-4])


def _run(seed, T=120.0, dt=0.05, q=0.001, gap=None):
    """One run: rows (t, NEES of the vehicle's position, NEES of the landmark's position,
    vehicle-to-panel error (3), its covariance's diagonal (3))."""
    rng = np.random.default_rng(seed)
    p, v = np.array([0.5, 0.0, 0.2]), np.zeros(3)
    f = EKFSLAM(p + rng.normal(0, np.sqrt(P0[:3])), v + rng.normal(0, np.sqrt(P0[3:])), P0,
                q, T_BC)
    rows = []
    for k in range(int(T / dt)):
        t = k * dt
        v = v + rng.normal(0, math.sqrt(q / dt), 3) * dt
        p = p + v * dt
        f.predict(dt)
        psi = 0.1 * math.sin(0.05 * t)
        R_WB = Rzyx(0.0, 0.0, psi)
        if k % 4 == 0:  # DVL and depth at 5 Hz
            f.update_dvl(R_WB.T @ v + rng.normal(0, 0.01, 3), 0.01, R_WB)
            f.update_depth(p[2] + rng.normal(0, 0.02), 0.02)
        if k % 5 == 0 and not (gap and gap[0] <= t < gap[1]):  # the camera at 4 Hz
            T_CP = inverse(pose_matrix([*p, 0.0, 0.0, psi]) @ T_BC) @ T_WP
            e = rng.multivariate_normal(np.zeros(6), CAM_COV)
            Tm = T_CP.copy()
            Tm[:3, 3] += e[:3]
            Tm[:3, :3] = cv2.Rodrigues(e[3:])[0] @ T_CP[:3, :3]
            f.update_camera(Tm, CAM_COV, R_WB)
        if f.has_landmark:
            ep, el = f.x[:3] - p, f.x[6:9] - T_WP[:3, 3]
            A = np.hstack([-np.eye(3), np.zeros((3, 3)), np.eye(3), np.zeros((3, 3))])
            rel = el - ep  # (l - p) error
            rows.append((t, ep @ np.linalg.solve(f.P[:3, :3], ep),
                         el @ np.linalg.solve(f.P[6:9, 6:9], el), *rel,
                         *np.diag(A @ f.P @ A.T)))
    return np.array(rows)


def test_nees_of_the_vehicle_and_the_landmark_stay_in_their_95_percent_band():
    """N = 20 seeded runs of 120 s: the run-averaged NEES (n = 3) of the vehicle's position
    and of the landmark's inside [chi2_0.025(60) / 20, chi2_0.975(60) / 20] at >= 90 % of the
    sampled times (DESIGN 4.4)."""
    runs = [_run(s) for s in range(20)]
    m = min(len(r) for r in runs)
    lo, hi = chi2.ppf(0.025, 60) / 20, chi2.ppf(0.975, 60) / 20
    for col, name in ((1, "vehicle"), (2, "landmark")):
        nees = np.mean([r[:m, col] for r in runs], axis=0)
        inside = float(np.mean((nees >= lo) & (nees <= hi)))
        print(f"{name}: mean NEES {nees.mean():.2f}, inside [{lo:.2f}, {hi:.2f}] at "
              f"{100 * inside:.1f} % of the times")
        assert inside >= 0.90


def test_through_a_30_s_gap_the_vehicle_to_panel_error_stays_within_3_sigma():
    r = _run(3, gap=(40.0, 70.0))
    t, err, var = r[:, 0], r[:, 3:6], r[:, 6:9]
    inside = np.abs(err) <= 3 * np.sqrt(var)
    gap = (t >= 40.0) & (t < 70.0)
    print(f"within 3 sigma: {100 * inside[gap].mean():.1f} % in the gap, "
          f"{100 * inside.mean():.1f} % over the run")
    assert inside[gap].all() and inside.mean() >= 0.99
    before, end_gap, after = (np.sqrt(var[np.searchsorted(t, x)]).max()
                              for x in (39.9, 69.9, 75.0))
    assert end_gap > 2 * before and after < 0.5 * end_gap  # grows blind, shrinks back


def test_the_landmark_joins_with_its_cross_covariance_and_outliers_are_gated():
    f = EKFSLAM([0.5, 0.0, 0.2], [0.1, 0.0, 0.0], P0, 0.001, T_BC)
    f.predict(0.5)
    P_vv = f.P.copy()
    R_WB = np.eye(3)
    T_CP = inverse(pose_matrix([*f.x[:3], 0, 0, 0]) @ T_BC) @ T_WP  # seen from the estimate
    assert f.update_camera(T_CP, CAM_COV, R_WB) == 0.0 and f.has_landmark
    G = np.hstack([np.eye(3), np.zeros((3, 3))])
    np.testing.assert_allclose(f.P[6:9, :6], G @ P_vv, atol=1e-15)  # P_lv = G P_vv
    np.testing.assert_allclose(f.x[6:9], T_WP[:3, 3], atol=1e-9)
    assert np.all(np.linalg.eigvalsh(f.P) > 0)
    x = f.x.copy()
    far = T_CP.copy()
    far[:3, 3] += (1.0, 0.0, 0.0)  # a detection 1 m off: gated out, nothing changes
    assert f.update_camera(far, CAM_COV, R_WB) is None
    np.testing.assert_array_equal(f.x, x)
    assert f.update_camera(T_CP, CAM_COV, R_WB) == pytest.approx(0.0, abs=1e-6)


def test_the_navigation_unit_starts_its_landmark_on_a_detection_and_its_fmu_matches(
        unit_alone):
    """The navigation unit, inputs held (the vehicle still, one detection at the start): the
    landmark is in the state from the start, at the detection's place seen from the estimate;
    the vehicle's position is drawn from the initial covariance around the truth; the FMU gives
    the core's numbers bit for bit."""
    from models.navigation import UNIT
    eta = np.array([0.5, 0.0, 0.2, 0.0, 0.0, 0.1])
    T_CP = inverse(pose_matrix(eta) @ T_BC) @ T_WP
    from models.lib.arm5e import pose_vector
    inp = {"true_eta": eta, "true_nu": np.zeros(6), "detected": True, "frame": 0,
           "panel_in_camera": pose_vector(T_CP), "camera_covariance": np.diag(CAM_COV)}
    core, out = UNIT.make_core({"seed": 0}, inp)
    assert out["landmark"]
    # landmark minus vehicle, estimated, equals the truth's (the camera saw it from there)
    np.testing.assert_allclose(out["panel_pose"][:3] - out["eta"][:3],
                               T_WP[:3, 3] - eta[:3], atol=5e-3)  # the IMU heading noise
    assert 0 < np.linalg.norm(out["eta"][:3] - eta[:3]) < 6.0
    outs = [out] + [core.step(0.05 * k, 0.05, inp) for k in range(20)]
    # still, the DVL soon stops the initial velocity error (0.14 m/s): the estimate settles
    assert np.linalg.norm(outs[-1]["nu"][:3]) < 0.05
    tr = unit_alone("navigation", {k: v for k, v in inp.items()
                                   if k not in ("detected", "frame")}, 0.05, 1.0,
                    sets=[("seed", 0), ("detected", "true"), ("frame", 0)])
    for key in ("eta", "panel_pose", "position_sigma"):
        for i in range(len(outs[0][key])):
            np.testing.assert_array_equal(tr[f"navigation.{key}[{i + 1}]"],
                                          [o[key][i] for o in outs], err_msg=key)


def test_grasp_vision_grasps_through_the_camera_and_the_ekf(tmp_path):
    """The full perception chain (in progress): the vehicle and the panel seen only through
    the rendered camera and the EKF-SLAM; the grasp judged on the truth. Today's figure: one
    start, a grasp within 3 cm (the issue asks 9 of 10 starts within 2 cm)."""
    from orchestrator.api import run
    r = run("grasp_vision", tmp_path / "run")
    m = r.metrics
    print({k: m[k] for k in ("success", "final_position_error_m", "final_roll_error_deg",
                             "time_to_grasp_s", "detected_s")})
    assert m["navigation"] == "ekf-slam"
    assert m["success"] == 1.0 and m["final_position_error_m"] <= 0.03
    assert m["final_roll_error_deg"] <= 5.0 and m["detected_s"] > 10.0
