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
    f = EKFSLAM([0.5, 0.0, 0.2], [0.1, 0.0, 0.0], P0, 0.001, T_BC, confirm=1)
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


def test_the_filter_s_structured_steps_equal_the_textbook_ones():
    """The predict by blocks and the update with the Joseph form multiplied out and a Cholesky
    solve (what valvesim bench navigation times) give the dense textbook forms' numbers."""
    import copy
    from benchmarks.navigation import filter_with_landmark, textbook_predict, textbook_update
    f, T = filter_with_landmark()
    ref = copy.deepcopy(f)
    for k in range(5):
        f.predict(0.05)
        textbook_predict(ref, 0.05)
    np.testing.assert_allclose(f.x, ref.x, rtol=0, atol=1e-14)
    np.testing.assert_allclose(f.P, ref.P, rtol=1e-12, atol=1e-15)
    dv, C = np.array([0.01, -0.02, 0.005]), np.diag([1e-8, 2e-8, 3e-8])
    F, G = np.eye(12), np.zeros((12, 3))
    F[0:3, 3:6], G[0:3], G[3:6] = 0.05 * np.eye(3), 0.025 * np.eye(3), np.eye(3)
    x, P = F @ ref.x + G @ dv, F @ ref.P @ F.T + G @ C @ G.T
    f.predict_with_delta_velocity(0.05, dv, C)
    ref.x, ref.P = x, P
    np.testing.assert_allclose(f.x, x, rtol=0, atol=1e-14)
    np.testing.assert_allclose(f.P, P, rtol=1e-12, atol=1e-15)
    nis = f.update_camera(T, CAM_COV, np.eye(3), 1e-3)
    # the same update from the model's own H, R and innovation
    ref_nis = textbook_update(ref, f._nu_camera, f._H_camera, f._R_camera)
    assert nis == pytest.approx(ref_nis, rel=1e-9)
    np.testing.assert_allclose(f.x, ref.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(f.P, 0.5 * (ref.P + ref.P.T), rtol=1e-9, atol=1e-15)


def test_the_landmark_waits_for_four_agreeing_sightings_so_one_wrong_one_cannot_seed_it():
    f = EKFSLAM([0.5, 0.0, 0.2], [0.0, 0.0, 0.0], P0, 0.001, T_BC)
    R_WB = np.eye(3)
    T_CP = inverse(pose_matrix([*f.x[:3], 0, 0, 0]) @ T_BC) @ T_WP
    wrong = T_CP.copy()
    wrong[:3, :3] = cv2.Rodrigues(np.array([0.0, 0.4, 0.0]))[0] @ T_CP[:3, :3]  # 23 deg off
    wrong[:3, 3] *= 1.3
    for k, T in enumerate([T_CP, T_CP, wrong, T_CP, T_CP, T_CP]):
        assert f.update_camera(T, CAM_COV, R_WB) == 0.0
        assert not f.has_landmark, k  # the wrong one broke the count: 1, 2, 1 (wrong), 1, 2, 3
        f.predict(0.25)
    assert f.update_camera(T_CP, CAM_COV, R_WB) == 0.0 and f.has_landmark
    np.testing.assert_allclose(f.x[6:9], T_WP[:3, 3], atol=1e-9)


def test_a_hard_acceleration_is_taken_as_a_manoeuvre_and_a_lockout_is_broken():
    """After 10 s at rest the DVL says 1 m/s (a hard acceleration the constant-velocity model
    did not expect): the gate refuses the ping, the manoeuvre's grown covariance admits it and
    the velocity follows at once. A 5 m/s jump is refused even so: after three refusals the
    velocity restarts from the DVL. Without either (a plain gate) the filter stays blind until
    its own variance has grown enough (15 pings, 3 s here; for ever under a lasting
    acceleration) and the position runs 1.5 m off."""
    def fly(step, lockout, manoeuvre=True):
        rng = np.random.default_rng(3)
        f = EKFSLAM([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], P0, 0.02, T_BC, dvl_lockout=lockout)
        for k in range(50):
            f.predict(0.2)
            f.update_dvl(rng.normal(0, 0.01, 3), 0.01, np.eye(3))
        p0, refused = f.x[0], 0
        import models.lib.ekf as ekf
        saved = ekf.MANOEUVRE
        ekf.MANOEUVRE = saved if manoeuvre else ()
        try:
            for k in range(20):
                f.predict(0.2)
                refused += f.update_dvl(np.array([step, 0, 0]) + rng.normal(0, 0.01, 3), 0.01,
                                        np.eye(3)) is None
        finally:
            ekf.MANOEUVRE = saved
        return f, refused, abs(f.x[0] - p0 - 0.2 * 20 * step)
    f, refused, err = fly(1.0, 3)
    assert refused == 0 and f.dvl_manoeuvres >= 1 and f.dvl_resets == 0
    assert abs(f.x[3] - 1.0) < 0.02 and err < 0.25
    f, refused, err = fly(5.0, 3)
    assert refused == 3 and f.dvl_resets == 1 and abs(f.x[3] - 5.0) < 0.02
    f, refused, err = fly(1.0, 10 ** 6, manoeuvre=False)
    assert refused >= 10 and f.dvl_resets == 0 and err > 1.5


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
           "panel_in_camera": pose_vector(T_CP), "camera_covariance": np.diag(CAM_COV),
           "true_panel_pose": pose_vector(T_WP)}
    core, out = UNIT.make_core({"seed": 0, "confirm": 1}, inp)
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
                    sets=[("seed", 0), ("confirm", 1), ("detected", "true"), ("frame", 0)])
    for key in ("eta", "panel_pose", "position_sigma"):
        for i in range(len(outs[0][key])):
            np.testing.assert_array_equal(tr[f"navigation.{key}[{i + 1}]"],
                                          [o[key][i] for o in outs], err_msg=key)


@pytest.mark.slow
def test_grasp_vision_grasps_from_ten_new_starts_within_2_cm_judged_on_the_truth(tmp_path):
    """Issue 13: grasp_vision from 10 seeded start poses of the start region (no demonstration
    used them), each with its own camera and sensor noise seeds: >= 9 grasps within 2 cm and
    5 deg of the true handle. The DVL is the scenario's (Stonefish's 0.0015 m/s); with the
    unit's default 0.01 m/s the figure is printed (the blind final approach's random walk)."""
    from models.lib import valve_task
    from valvetask.recording import valve_transform
    from orchestrator.sweep import run_batch
    T_WV = valve_transform([])
    jobs = []
    for s in range(100, 110):
        eta = valve_task.start_pose(s, T_WV)
        jobs.append(("grasp_vision", ["vehicle.eta=[" + ", ".join(repr(float(v)) for v in eta)
                                      + "]", f"navigation.seed={s}", f"vision.seed={s}"],
                     tmp_path / str(s)))
    rows = []
    for s, (status, m) in zip(range(100, 110), run_batch(jobs, workers=2)):
        assert m["navigation"] == "ekf-slam" and m["vision"] == "image", (s, status)
        rows.append((s, m["success"], m["final_position_error_m"], m["final_roll_error_deg"]))
    print("\n".join(f"seed {s}: success {ok}, {1000 * e:.1f} mm, {r:.2f} deg"
                    for s, ok, e, r in rows))
    good = [s for s, ok, e, r in rows if ok == 1.0 and e <= 0.02 and r <= 5.0]
    assert len(good) >= 9, rows


# ------------------------------------------------------------------ through the FMUs
N_RUNS = 20


def _consistency_runs(tmp_path, extra=()):
    """N_RUNS seeded runs of ekf_consistency, on the sweep pool's two workers: their traces."""
    from orchestrator.results_reader import load_trace
    from orchestrator.sweep import run_batch
    jobs = [("ekf_consistency", [f"navigation.seed={s}", f"vision.seed={s}", *extra],
             tmp_path / str(s)) for s in range(N_RUNS)]
    runs = []
    for (_, _, out), (status, m) in zip(jobs, run_batch(jobs, workers=2)):
        assert status == "completed" and m["vision"] == "geometric", (out, status)
        runs.append(load_trace(out))
    return runs


def _bands(runs):
    """Per figure: the share of the sampled times (every 0.5 s once every run has its
    landmark; the camera's NIS where every run has a fresh detection) at which the
    run-averaged value lies in its 95 % chi-square band, and the mean."""
    t = np.asarray(runs[0]["time"])
    lm = np.all([np.asarray(r["navigation.landmark"]) > 0 for r in runs], axis=0)
    sel = lm & (np.arange(len(t)) % 5 == 0)
    out = {}
    for name, col, n in (("vehicle NEES", "navigation.nees[1]", 3),
                         ("landmark NEES", "navigation.nees[2]", 3),
                         ("DVL NIS", "navigation.nis[1]", 3), ("depth NIS", "navigation.nis[2]", 1),
                         ("camera NIS", "navigation.nis[3]", 6)):
        M = np.array([np.asarray(r[col]) for r in runs])[:, sel]
        if name == "camera NIS":
            M = M[:, np.array([np.asarray(r["vision.detected"]) for r in runs])[:, sel]
                  .all(axis=0)]
        A = np.nanmean(np.where(M < 0, np.nan, M), axis=0)  # -1: gated out
        lo, hi = chi2.ppf(0.025, N_RUNS * n) / N_RUNS, chi2.ppf(0.975, N_RUNS * n) / N_RUNS
        out[name] = (float(np.mean((A >= lo) & (A <= hi))), float(np.nanmean(A)), lo, hi,
                     float(np.mean(M < 0)))
    return out, t, sel


@pytest.fixture(scope="module")
def consistency_runs(tmp_path_factory):
    """The 20 seeded ekf_consistency runs with the defaults, for the tests that read them."""
    return _consistency_runs(tmp_path_factory.mktemp("consistency"))


def _relative_error_mm(runs) -> float:
    """The median over time (every run with its landmark) of the run-averaged
    vehicle-to-panel error, mm."""
    lm = np.all([np.asarray(r["navigation.landmark"]) > 0 for r in runs], axis=0)
    e = np.array([np.linalg.norm(np.column_stack(
        [r[f"navigation.relative_error[{i}]"] for i in (1, 2, 3)]), axis=1) for r in runs])
    return 1000 * float(np.median(e.mean(axis=0)[lm]))


@pytest.mark.slow
@pytest.mark.xdist_group("ekf_consistency_runs")  # one batch of runs for both
def test_the_ekf_is_consistent_over_20_runs_of_the_vehicle_moving_before_the_panel(
        consistency_runs):
    """Issue 13: 20 seeded runs of ekf_consistency (120 s, six waypoints, the vision unit in its
    geometric mode), the prediction driven by the IMU's delta-velocities (the default since
    issue 15): the run-averaged NEES of the vehicle's and the landmark's positions and the NIS
    of the DVL, depth and camera updates in their 95 % bands at >= 90 % of the sampled times.
    Through the 30 s with the panel out of view the vehicle-to-panel error stays inside 3
    sigma, the sigma grows and shrinks back once the panel is seen again."""
    runs = consistency_runs
    figs, t, sel = _bands(runs)
    for name, (share, mean, lo, hi, gated) in figs.items():
        print(f"{name}: run-averaged in [{lo:.2f}, {hi:.2f}] at {100 * share:.1f} % of the "
              f"times; mean {mean:.2f}; gated out {100 * gated:.2f} %")
    for name, fig in figs.items():
        assert fig[0] >= 0.90, (name, fig)
    gap = (t >= 60.0) & (t < 85.0)
    for r in runs:
        e = np.column_stack([r[f"navigation.relative_error[{i}]"] for i in (1, 2, 3)])
        s = np.column_stack([r[f"navigation.relative_sigma[{i}]"] for i in (1, 2, 3)])
        assert np.all(np.abs(e[gap]) <= 3 * s[gap]), "outside 3 sigma in the gap"
        assert not np.any(np.asarray(r["vision.detected"])[gap] > 0)
        i55, i85, i95 = (np.searchsorted(t, x) for x in (55.0, 84.9, 95.0))
        assert s[i85, 0] > 2 * s[i55, 0] and s[i95, 0] < 0.5 * s[i85, 0]


@pytest.mark.slow
def test_with_the_constant_velocity_model_all_but_the_dvl_nis_are_in_band(tmp_path):
    """The same 20 runs with the constant-velocity model (navigation.delta_velocity false, the
    default before issue 15): the NEES and the depth and camera NIS still in band at >= 90 %
    of the times; the DVL's NIS is printed, not asserted: one white acceleration cannot match
    both the autopilot's bursts and its calm (the README's "Perception")."""
    runs = _consistency_runs(tmp_path, extra=["navigation.delta_velocity=false"])
    figs, t, sel = _bands(runs)
    for name, (share, mean, lo, hi, gated) in figs.items():
        print(f"constant velocity: {name}: run-averaged in [{lo:.2f}, {hi:.2f}] at "
              f"{100 * share:.1f} % of the times; mean {mean:.2f}; gated out {100 * gated:.2f} %")
    for name in ("vehicle NEES", "landmark NEES", "depth NIS", "camera NIS"):
        assert figs[name][0] >= 0.90, (name, figs[name])


@pytest.mark.slow
@pytest.mark.xdist_group("ekf_consistency_runs")  # one batch of runs for both
def test_an_unknown_heading_bias_turns_the_panel_about_the_vehicle_by_the_bias(
        tmp_path, consistency_runs):
    """The same 20 runs with the IMU's heading 0.5 deg off (DESIGN 4.4: bias on for the
    figures; the filter does not know it). The camera measures the panel in the vehicle's
    frame, which the filter turns into the world by the biased heading: the vehicle-to-panel
    estimate is turned by the bias, so its error is the bias times the range (2.5 to 3.6 m
    from the vehicle's origin to the panel here), against a few mm without the bias; the
    consistency figures are printed beside those of the unbiased runs."""
    from models.panel import UNIT as PANEL
    bias = math.radians(0.5)
    runs = _consistency_runs(tmp_path, extra=[f"navigation.heading_bias={bias!r}"])
    figs, t, sel = _bands(runs)
    for name, (share, mean, lo, hi, gated) in figs.items():
        print(f"heading bias 0.5 deg: {name}: run-averaged in [{lo:.2f}, {hi:.2f}] at "
              f"{100 * share:.1f} % of the times; mean {mean:.2f}; gated out {100 * gated:.2f} %")
    panel = np.asarray(PANEL.defaults("parameter")["panel_position"], float)
    lm = np.all([np.asarray(r["navigation.landmark"]) > 0 for r in runs], axis=0)
    ranges = np.array([np.linalg.norm(np.column_stack(
        [r[f"vehicle.eta[{i}]"] for i in (1, 2, 3)]) - panel, axis=1)[lm] for r in runs])
    expected = 1000 * bias * float(np.median(ranges))
    biased, free = _relative_error_mm(runs), _relative_error_mm(consistency_runs)
    print(f"heading bias 0.5 deg: vehicle-to-panel error, run-averaged median {biased:.1f} mm "
          f"(the bias times the median range: {expected:.1f} mm); without the bias "
          f"{free:.1f} mm")
    assert len(runs) == N_RUNS and all(r["navigation.landmark"][-1] > 0 for r in runs)
    assert abs(biased - expected) <= 0.25 * expected
    assert biased >= 2.0 * free


def test_grasp_vision_pushed_is_thrown_off_the_path_and_still_grasps(shared_run):
    """grasp_vision_pushed: 250 N sideways for 1 s at 20 s, the panel in view: the true grasp
    point is thrown over 10 cm off the path of the same start unpushed, the navigation follows
    (no DVL lockout reset needed), and the grasp, judged on the truth, ends within 2 cm and
    5 deg."""
    from orchestrator.results_reader import load_trace
    free_run, pushed_run = shared_run("grasp_vision"), shared_run("grasp_vision_pushed")
    free, pushed = free_run.metrics, pushed_run.metrics
    assert free["success"] == 1.0 and pushed["success"] == 1.0
    assert pushed["final_position_error_m"] <= 0.02 and pushed["final_roll_error_deg"] <= 5.0
    assert pushed["dvl_resets"] == 0.0
    a, b = load_trace(free_run.out), load_trace(pushed_run.out)
    assert b["vehicle.force_ext[2]"].max() == 250.0
    A = np.column_stack([a[f"panel.grasp_pose[{i}]"] for i in (1, 2, 3)])
    B = np.column_stack([b[f"panel.grasp_pose[{i}]"] for i in (1, 2, 3)])
    off = np.linalg.norm(B[:, None, :] - A[None, :, :], axis=2).min(axis=1)
    k0 = int(np.searchsorted(b["time"], 20.0))
    print(f"pushed: off the path by {100 * off.max():.1f} cm; grasp "
          f"{1000 * pushed['final_position_error_m']:.1f} mm, "
          f"{pushed['final_roll_error_deg']:.2f} deg")
    assert off[:k0].max() < 1e-9 and off.max() >= 0.10


def test_grasp_vision_occluded_the_arm_hides_the_handle_and_the_landmark_carries_it(tmp_path):
    """grasp_vision_occluded: the camera pitched 55 deg, the arm in the image from below; its
    jaws hide the handle they go for in the last seconds (vision.handles_occluded), whose
    angle the vision unit then no longer takes (the arm's edges are not the bar's); the grasp
    ends within 2 cm, 5 deg; the frames and their contact sheet are kept."""
    from orchestrator.results_reader import load_trace
    from orchestrator.api import run
    m = run("grasp_vision_occluded", tmp_path / "run").metrics
    tr = load_trace(tmp_path / "run")
    t = np.asarray(tr["time"])
    hidden, seen = np.asarray(tr["vision.handles_occluded"]), np.asarray(tr["vision.detected"])
    print(f"occluded: handle hidden from {t[hidden > 0].min():.1f} s, last detection "
          f"{t[seen > 0].max():.1f} s, grasp {1000 * m['final_position_error_m']:.1f} mm, "
          f"{m['final_roll_error_deg']:.2f} deg")
    assert m["success"] == 1.0 and m["final_position_error_m"] <= 0.02
    assert m["final_roll_error_deg"] <= 5.0
    assert hidden[-1] >= 1 and m["handles_occluded_s"] > 1.0
    assert len(list((tmp_path / "run" / "frames").glob("frame_*.jpg"))) > 150
    assert (tmp_path / "run" / "contact_sheet.png").is_file()


def test_the_navigation_unit_takes_its_camera_mount_from_the_vision_unit():
    """One mount for both units: the navigation's T_BC is its camera_mount input, which the
    vision systems feed from vision.camera_mount (a steeper vision.pitch reaches the EKF)."""
    from models.lib.arm5e import pose_vector
    from models.navigation import UNIT
    from orchestrator.api import load
    steep = Camera(pitch=math.radians(55.0)).T_BC()
    core, _ = UNIT.make_core({}, {"camera_mount": pose_vector(steep), "true_eta": np.zeros(6)})
    np.testing.assert_allclose(core.ekf.T_BC, steep, atol=1e-12)
    for name in ("grasp_vision", "ekf_consistency"):
        plan = load(name)
        assert any(su == "vision" and s.name.startswith("camera_mount") and du == "navigation"
                   and d.name.startswith("camera_mount") for su, s, du, d in plan.connections)
