"""The filter's fixes of issue 30 (models.lib.ekf's Augment, the navigation unit's delayed
fusion and relock window) on a synthetic approach: the vehicle closes from 2.6 m to 1.2 m on
the panel (a landmark seen by the camera at 4 Hz), the DVL at 5 Hz, the IMU's delta-velocity at
20 Hz, each sensor with the realistic world's slow errors drawn from its seed. Each fix is
checked against what it is for: a bias the state observes, a calibration the covariance
carries, a latency undone, a relock that does not throw the estimate off; and each off is the
paper's filter, bit for bit."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.stats import chi2

from models.lib.arm5e import pose_matrix
from models.lib.camera import Camera, inverse
from models.lib.ekf import EKFSLAM, Augment
from models.lib.gnc import Rzyx

T_BC = Camera().T_BC()
T_WP = pose_matrix([3.5, 0.0, 1.0, -math.pi / 2, 0.0, math.pi / 2])
P0 = np.array([2.0, 2.0, 0.5, 0.02, 0.02, 0.02])
CAM_COV = np.diag([4e-6, 4e-6, 2.5e-5, 1e-4, 1e-4, 1e-4])
DT = 0.05
SIG_DV, SIG_DVL = 1.9e-4, 0.01
CALIBRATION = (0.005, 0.0095, 0.005)  # the robust method's priors (= the world's sigmas)
GYRO = (4.85e-5, 1e-5)  # the robust method's gyro bias priors: 10 deg/h, and the walk


def _truth(t):
    """The vehicle's position and world velocity: 1.4 m toward the panel over 60 s, swaying."""
    s = 0.5 * (1 - math.cos(math.pi * min(t, 60.0) / 60.0))
    p = np.array([0.9 + 1.4 * s, 0.15 * math.sin(0.2 * t), 0.2 + 0.05 * math.sin(0.13 * t)])
    ds = 0.5 * math.pi / 60.0 * math.sin(math.pi * t / 60.0) if t < 60.0 else 0.0
    v = np.array([1.4 * ds, 0.03 * math.cos(0.2 * t), 0.0065 * math.cos(0.13 * t)])
    return p, v


def fly(seed, augment=None, T=80.0, dvl_gap=None, cam_until=None, accel_bias=0.01,
        dvl_bias=0.0035, calibration=(0.0, 0.0, 0.0), latency=0.0, delayed=False,
        window=0.0, glitch=None, gyro_bias=0.0):
    """One run; rows (t, vehicle-to-panel error (3), its covariance (3, 3) flattened,
    the state's bias and calibration estimates), the run's true errors and the filter.
    ``glitch`` (t, dv): the DVL's ping at t off by dv (body, m/s), as a ping 0.1 s late in a
    push is. ``gyro_bias``: the z gyro's bias's sigma (rad/s): the AHRS's heading, which the
    filter is given, drifts by b_g t from the truth."""
    rng = np.random.default_rng([7, seed])
    err = np.random.default_rng([8, seed])
    b_a = err.normal(0, accel_bias, 3) if accel_bias else np.zeros(3)
    b_d = err.normal(0, dvl_bias, 3) if dvl_bias else np.zeros(3)
    s_f = err.normal(0, calibration[0]) if calibration[0] else 0.0
    th = err.normal(0, calibration[1], 3) if calibration[1] else np.zeros(3)
    d_t = err.normal(0, calibration[2], 3) if calibration[2] else np.zeros(3)
    b_g = np.random.default_rng([9, seed]).normal(0, gyro_bias) if gyro_bias else 0.0
    E = np.eye(4)
    E[:3, :3], E[:3, 3] = cv2.Rodrigues(th)[0], d_t
    p, v = _truth(0.0)
    f = EKFSLAM(p + rng.normal(0, np.sqrt(P0[:3])), v + rng.normal(0, np.sqrt(P0[3:])), P0,
                0.005, T_BC, augment=augment)
    f.manoeuvre_window = window
    L = f.L
    A = np.zeros((3, len(f.x) + 6))
    A[:, 0:3], A[:, L:L + 3] = -np.eye(3), np.eye(3)
    rows, pending, hist, moved = [], [], [], np.zeros(3)
    for k in range(1, int(T / DT) + 1):
        t = k * DT
        p_new, v_new = _truth(t)
        psi = 0.05 * math.sin(0.1 * t)
        R_true = Rzyx(0.0, 0.0, psi)
        R_WB = Rzyx(0.0, 0.0, psi + b_g * t) if b_g else R_true  # the AHRS's
        dv_b = R_true.T @ (v_new - v) + rng.normal(0, SIG_DV, 3) + b_a * DT
        before = f.x[:3].copy()
        f.predict_with_delta_velocity(DT, R_WB @ dv_b, SIG_DV ** 2 * np.eye(3), R_WB)
        moved = moved + f.x[:3] - before
        hist.append((t, moved.copy(), R_WB))
        p, v = p_new, v_new
        if k % 4 == 0 and not (dvl_gap and dvl_gap[0] <= t < dvl_gap[1]):
            z = R_true.T @ v + b_d + rng.normal(0, SIG_DVL, 3)
            if glitch and abs(t - glitch[0]) < 1e-9:
                z = z + glitch[1]
            f.update_dvl(z, SIG_DVL, R_WB)
        if k % 5 == 0 and (cam_until is None or t < cam_until):
            T_CP = inverse(pose_matrix([*p, 0.0, 0.0, psi]) @ T_BC @ E) @ T_WP
            e = rng.multivariate_normal(np.zeros(6), CAM_COV)
            Tm = T_CP.copy()
            Tm[:3, 3] += e[:3]
            Tm[2, 3] *= 1.0 + s_f
            Tm[:3, :3] = cv2.Rodrigues(e[3:])[0] @ T_CP[:3, :3]
            pending.append((t, Tm))
        while pending and pending[0][0] + latency <= t + 1e-9:
            stamp, Tm = pending.pop(0)
            if delayed and latency > 0:
                then = [h for h in hist if h[0] <= stamp + 1e-9][-1]
                f.update_camera(Tm, CAM_COV, then[2], shift=moved - then[1])
            else:
                f.update_camera(Tm, CAM_COV, R_WB)
        if f.has_landmark:
            rel = (f.x[L:L + 3] - f.x[:3]) - (T_WP[:3, 3] - p)
            rows.append(np.concatenate([[t], rel, (A @ f.P @ A.T).ravel(), f.x[6:L]]))
    return np.array(rows), {"b_a": b_a, "b_d": b_d, "s": s_f, "th": th, "dt": d_t}, f


def _nees(rows):
    e, C = rows[:, 1:4], rows[:, 4:13].reshape(-1, 3, 3)
    return np.array([ei @ np.linalg.solve(Ci, ei) for ei, Ci in zip(e, C)])


def test_all_fixes_off_is_the_paper_s_filter_bit_for_bit():
    """An Augment of zeros, no shift, no window: the same numbers as the filter without them,
    to the last bit (the goldens rest on it)."""
    a, _, fa = fly(3, Augment(), T=30.0)
    b, _, fb = fly(3, None, T=30.0)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fa.P, fb.P)
    assert fa.L == 6 and len(fa.x) == 12


def test_the_biases_are_observed_and_a_20_s_loss_of_the_dvl_stays_within_centimetres():
    """12 seeds, the DVL lost for the last 20 s (the panel out of view for them too): with
    the biases in the state, the accelerometers' within 3 sigma of the truth at the loss, and
    the vehicle-to-panel error at its end under 10 cm, where the paper's filter drifts by
    half the bias times t^2 (decimetres). Not the centimetre the grasp needs: 60 s of a 1 cm/s
    DVL leave the bias known to about 1e-4 m/s^2, 2 to 4 cm over 20 s; the last metre needs a
    measurement of its own."""
    robust, paper = [], []
    for seed in range(12):
        r, truth, f = fly(seed, Augment(0.01, 1e-5, 0.0035), dvl_gap=(60.0, 80.0),
                          cam_until=60.0)
        i = np.searchsorted(r[:, 0], 60.0)
        ba, sig = r[i, 13:16], np.sqrt(np.diag(f.P)[6:9])  # the end's sigma, near the loss's
        assert np.all(np.abs(ba - truth["b_a"]) < 3 * sig + 1e-4), seed
        robust.append(np.linalg.norm(r[-2, 1:4]))  # the loss's last step (a ping at 80 s)
        paper.append(np.linalg.norm(fly(seed, None, dvl_gap=(60.0, 80.0),
                                        cam_until=60.0)[0][-2, 1:4]))
    print(f"after 20 s without DVL: median {1e3 * np.median(robust):.1f} mm with the biases, "
          f"{1e3 * np.median(paper):.1f} mm without")
    assert np.median(robust) < 0.1 and np.median(paper) > 0.5
    assert np.median(robust) < np.median(paper) / 5


def test_the_dvl_s_bias_is_observed_against_the_still_landmark():
    """The DVL's bias (3.5 mm/s): with the camera on the landmark for 80 s, its estimate
    within 3 sigma of the truth in 10 of 10 seeds and its sigma under half its prior."""
    for seed in range(10):
        r, truth, f = fly(seed, Augment(0.01, 1e-5, 0.0035))
        bd, sig = r[-1, 16:19], np.sqrt(np.diag(f.P)[9:12])
        assert np.all(np.abs(bd - truth["b_d"]) < 3 * sig), seed
        assert np.all(sig[:2] < 0.5 * 0.0035), sig


def test_with_the_calibration_in_the_state_the_vehicle_to_panel_error_is_consistent():
    """20 seeds, the camera's calibration errors drawn from its priors: with them in the
    state, the run-averaged NEES (3 dof) of the vehicle-to-panel error inside its 95 % band
    at >= 90 % of the times and its mean within 0.8 to 1.2 times 3; the paper's filter is
    overconfident (the band's top exceeded most of the time)."""
    aug = Augment(0.01, 1e-5, 0.0035, CALIBRATION)
    bias = Augment(0.01, 1e-5, 0.0035)
    runs = [_nees(fly(s, aug, calibration=CALIBRATION)[0]) for s in range(20)]
    base = [_nees(fly(s, bias, calibration=CALIBRATION)[0]) for s in range(20)]
    m = min(len(r) for r in runs + base)
    lo, hi = chi2.ppf(0.025, 60) / 20, chi2.ppf(0.975, 60) / 20
    nees, nees0 = np.mean([r[:m] for r in runs], 0), np.mean([r[:m] for r in base], 0)
    inside = float(np.mean((nees >= lo) & (nees <= hi)))
    above0 = float(np.mean(nees0 > hi))
    print(f"NEES with the calibration's states: mean {nees.mean():.2f}, inside the band "
          f"{100 * inside:.0f} %; without: mean {nees0.mean():.2f}, above it {100 * above0:.0f} %")
    assert inside >= 0.9 and 0.8 * 3 <= nees.mean() <= 1.2 * 3
    assert above0 >= 0.5


def test_the_calibration_s_states_are_consider_states_beside_a_biased_dvl():
    """What the approach tells of the calibration: with the DVL's bias unknown (3.5 mm/s,
    21 cm over the 60 s approach) the range's change (1.4 m, 7 mm of a 0.5 % focal error) does
    not tell the focal length apart: its sigma stays within 5 % of its prior, and so do the
    mount's offset's; the rotation's is narrowed by the panel's orientation seen from a
    swaying vehicle, never below a third of its prior. They are in the state to carry the
    calibration's uncertainty into the vehicle-to-panel covariance (the test above), not to
    learn it."""
    aug = Augment(0.01, 1e-5, 0.0035, CALIBRATION)
    for seed in range(4):
        r, truth, f = fly(seed, aug, calibration=CALIBRATION)
        sig = np.sqrt(np.diag(f.P)[aug.cam:aug.cam + 7])
        assert sig[0] > 0.95 * CALIBRATION[0] and np.all(sig[4:] > 0.95 * CALIBRATION[2])
        assert np.all(sig[1:4] > CALIBRATION[1] / 3) and np.all(sig[1:4] <= CALIBRATION[1])


def test_a_late_detection_fused_at_its_stamp_loses_the_latency_s_error():
    """The camera 0.1 s late on a vehicle closing at up to 3.7 cm/s: fused on arrival, the
    vehicle-to-panel error along the motion is biased by the motion over the latency; at its
    stamp, not (12 seeds, perfect sensors otherwise)."""
    def along(delayed):
        out = []
        for seed in range(12):
            r = fly(seed, Augment(), accel_bias=0.0, dvl_bias=0.0, latency=0.1,
                    delayed=delayed)[0]
            moving = (r[:, 0] > 20.0) & (r[:, 0] < 40.0)  # the fastest 20 s
            out.append(np.mean(r[moving, 1]))
        return np.array(out)
    late, stamped = along(False), along(True)
    print(f"mean error along the approach: {1e3 * late.mean():.2f} mm on arrival, "
          f"{1e3 * stamped.mean():.2f} mm at the stamp")
    assert abs(late.mean()) > 2e-3 and abs(stamped.mean()) < 0.25 * abs(late.mean())


def test_a_relock_after_seconds_without_the_dvl_does_not_throw_the_estimate_off():
    """The DVL lost for 8 s (the panel out of view), the first ping back 0.15 m/s off (as a
    ping 0.1 s late in a 150 N push is): the gate refuses it. Taken again as a manoeuvre of
    the whole 8 s, the position's variance grows by metres squared and that ping pulls the
    vehicle-to-panel estimate decimetres off (a constant acceleration's T dv / 2); within a
    window of one ping (the robust method's) by about T dv / 2, 1.5 cm."""
    res = {}
    for window in (0.0, 0.2):
        jumps = []
        for seed in range(8):
            r, _, f = fly(seed, Augment(0.01, 1e-5, 0.0035), T=70.0, dvl_gap=(55.0, 63.0),
                          cam_until=55.0, window=window, glitch=(63.0, np.array([0.15, 0, 0])))
            t, e = r[:, 0], r[:, 1:4]
            jumps.append(np.linalg.norm(e[np.searchsorted(t, 63.0)] -
                                        e[np.searchsorted(t, 62.95)]))
        res[window] = np.array(jumps)
    print(f"the estimate's jump at the relock: {1e3 * np.median(res[0.0]):.0f} mm unbounded, "
          f"{1e3 * np.median(res[0.2]):.1f} mm within 0.2 s")
    assert np.median(res[0.0]) > 0.2 and np.median(res[0.2]) < 0.02


ROBUST = (("accel_bias_prior", 0.01), ("accel_bias_walk", 1e-5), ("dvl_bias_prior", 0.0035),
          ("camera_calibration_prior", list(CALIBRATION)), ("delayed_fusion", True),
          ("manoeuvre_window", 0.2), ("gyro_bias_prior", GYRO[0]), ("gyro_walk_prior", GYRO[1]),
          ("camera_noise_axes", [16.0, 1.5, 1.5, 3.5, 3.5, 3.5]))


def test_the_navigation_unit_with_every_fix_and_its_fmu_give_the_same_numbers(unit_alone):
    """The navigation unit with the robust method's values, a detection 0.1 s late and the
    DVL's latency (the delayed paths taken), an eye-in-hand point, the accelerometers' and
    DVL's errors on: the FMU gives the core's numbers bit for bit, and the state carries the
    fixes' estimates."""
    from models.lib.arm5e import pose_vector
    from models.navigation import UNIT
    eta = np.array([0.5, 0.0, 0.2, 0.0, 0.0, 0.1])
    T_CP = inverse(pose_matrix(eta) @ T_BC) @ T_WP
    inp = {"true_eta": eta, "true_nu": np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]),
           "detected": True, "frame": 0, "panel_in_camera": pose_vector(T_CP),
           "camera_covariance": np.diag(CAM_COV), "true_panel_pose": pose_vector(T_WP),
           "stamp": 0.0}
    inp.update(hand_detected=True, hand_frames=1, hand_mount=pose_vector(T_BC),
               hand_point=T_CP[:3, 3] + np.array([0.001, 0.0, 0.0]),
               hand_point_covariance=np.full(3, 1e-6), hand_point_on_panel=np.zeros(3))
    sets = [("seed", 3), ("stamp", 0.0), ("confirm", 1), ("camera_latency", 0.1),
            ("dvl_latency", 0.1), ("accel_bias_sigma", 0.01), ("dvl_bias_sigma", 0.0035),
            *ROBUST]
    core, out = UNIT.make_core(dict(sets), inp)
    assert not out["landmark"]  # the detection waits for its latency
    outs = [out] + [core.step(0.05 * k, 0.05, inp) for k in range(40)]
    assert outs[2]["landmark"] and outs[2]["camera_delay"] == pytest.approx(0.1)
    assert np.any(outs[-1]["sensor_bias"] != 0) and len(outs[-1]["camera_calibration"]) == 7
    assert outs[-1]["hand_updates"] == 1  # the held frame: one new one
    held = {k: v for k, v in inp.items()
            if k not in ("detected", "frame", "stamp", "hand_detected", "hand_frames")}
    tr = unit_alone("navigation", held, 0.05, 2.0,
                    sets=[(k, str(v).lower() if isinstance(v, bool) else v) for k, v in sets]
                    + [("detected", "true"), ("frame", 0), ("hand_detected", "true"),
                       ("hand_frames", 1)])
    for key in ("eta", "nu", "panel_pose", "position_sigma", "sensor_bias",
                "camera_calibration"):
        for i in range(len(outs[0][key])):
            np.testing.assert_array_equal(tr[f"navigation.{key}[{i + 1}]"],
                                          [o[key][i] for o in outs], err_msg=key)


def test_the_eye_in_hand_camera_looks_through_the_grasp_point_and_sees_the_panel_to_2_mm():
    """The eye-in-hand camera's mount puts the grasp point on its optical axis; from its place
    at a grasp (0.41 m from the panel's face) and farther out to 1 m, its frames (rendered,
    moderate water) give the panel's position to 2 mm, under the lamp too, through the front
    camera's lens; to 3 mm through the robust method's wide one (320 px)."""
    from models.lib import vision
    from models.lib.appearance import Lights
    from models.lib.camera import hand_mount
    from models.vision.core import load_template
    T_GC = hand_mount((-0.30, 0.0, -0.07), math.atan2(0.07, 0.30))
    axis = T_GC[:3, 2]
    assert np.linalg.norm(np.cross(axis, -T_GC[:3, 3])) < 1e-12  # through G's origin
    from models.lib.camera import with_intrinsics
    tpl = load_template("")
    centre = np.array([0.0, -0.125, 0.11])  # valve 2
    wide = with_intrinsics(Camera(), 320.0, 320.0, 320.0, 240.0)  # the robust method's lens
    for cam, lights in ((Camera(), None), (Camera(), Lights()), (wide, Lights())):
        R, D = vision.Renderer(cam, tpl, seed=1, lights=lights), vision.Detector(cam, tpl)
        for d, off in ((0.30, (0.0, 0.0)), (0.30, (0.02, -0.015)), (0.6, (0.05, 0.03)),
                       (0.9, (-0.04, 0.02))):
            T_PG = np.eye(4)  # the grasp frame d in front of the valve, its x into the panel
            T_PG[:3, :3] = np.column_stack([[0, 0, -1], [1, 0, 0], [0, -1, 0]])
            T_PG[:3, 3] = centre + np.array([off[0], off[1], d])
            T_CP = inverse(T_PG @ T_GC)
            img = R.render(vision.Scene(T_CP, np.zeros((4, 3)) + centre, np.zeros(4), None,
                                        None), "moderate", seed=5)
            det = D.detect(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
            assert det is not None, (d, off)
            err = np.linalg.norm(det.T_CP[:3, 3] - T_CP[:3, 3])
            assert err < (0.003 if cam is wide else 0.002), (lights is not None, d, off, err)


def test_the_eye_in_hand_camera_s_points_pull_a_landmark_that_is_off_back_to_the_truth():
    """A landmark 5 cm off in the state, its covariance saying so (the front camera's
    calibration and the DVL's drift carried by the robust method's states): the eye-in-hand
    camera's sightings of valve 2's centre through its mount (the arm's pose) bring that
    valve's error, seen from the vehicle, under 5 mm; before a landmark they are not used."""
    from models.lib.camera import hand_mount
    from models.lib.gnc import Rzyx as R
    T_BG = pose_matrix([1.0, 0.0, 0.6, 0.0, 0.0, 0.0])  # the arm stretched ahead, below
    mount = T_BG @ hand_mount((-0.30, 0.0, -0.07), 0.2292)
    valve = np.array([0.0, -0.125, 0.11])
    p = np.array([2.1, -0.12, 0.3])
    T_WB = pose_matrix([*p, 0.0, 0.0, 0.0])
    z = (inverse(T_WB @ mount) @ T_WP @ np.array([*valve, 1.0]))[:3]
    f = EKFSLAM(p, np.zeros(3), P0, 0.005, T_BC, confirm=1)
    assert f.update_point(z, 1e-6 * np.eye(3), np.eye(3), mount, valve) is None
    T_off = inverse(T_WB @ T_BC) @ T_WP
    T_off[:3, 3] += (0.03, -0.04, 0.0)  # the front camera's sighting, 5 cm off, known so
    f.update_camera(T_off, np.diag([9e-4, 9e-4, 9e-4, 1e-4, 1e-4, 1e-4]), np.eye(3))

    def err():
        seen = f.x[6:9] + R(*f.x[9:12]) @ valve - f.x[:3]
        return np.linalg.norm(seen - (T_WP[:3, :3] @ valve + T_WP[:3, 3] - p))
    assert err() > 0.045
    rng = np.random.default_rng(2)
    for _ in range(20):
        assert f.update_point(z + rng.normal(0, 1e-3, 3), 4e-6 * np.eye(3), np.eye(3), mount,
                              valve) is not None
        f.predict(0.25)
    assert err() < 0.005


def test_with_the_gyro_s_bias_in_the_state_the_error_across_is_consistent():
    """The AHRS's heading drifts on a 10 deg/h bias (drawn per seed): the filter, given it as
    the truth, is over-confident across the line of sight, where a heading error e at 2 m is
    2e; with the heading's error and the gyro's bias as states, the mean normalised error
    across is about 1 (12 seeds, the last 40 s)."""
    def across(augment):
        z = []
        for seed in range(12):
            r = fly(seed, augment, accel_bias=0.0, dvl_bias=0.0, gyro_bias=GYRO[0])[0]
            late = r[:, 0] > 40.0
            z.append(r[late, 2] ** 2 / r[late, 4 + 4])  # y: the covariance's (1, 1)
        return float(np.mean(np.concatenate(z)))
    given, estimated = across(Augment()), across(Augment(gyro=GYRO[0], gyro_walk=GYRO[1]))
    print(f"mean normalised error across: {given:.1f} with the AHRS's heading as the truth, "
          f"{estimated:.2f} with the heading's error in the state")
    assert given > 4.0 and 0.4 < estimated < 1.6


def _heading_filter(calibration):
    f = EKFSLAM(np.array([0.1, 0.2, 0.3]), np.array([0.2, -0.1, 0.05]), P0, 0.005, T_BC,
                confirm=1, augment=Augment(0.01, 1e-5, 0.0035, calibration, *GYRO))
    if f.aug.cam is not None:
        f.x[f.aug.cam:f.aug.cam + 7] = [0.01, 0.01, -0.02, 0.015, 0.004, -0.003, 0.005]
    f.x[f.aug.hd:f.aug.hd + 2] = [0.03, 1e-4]
    return f


@pytest.mark.parametrize("calibration", [(0.0, 0.0, 0.0), CALIBRATION])
def test_the_heading_s_jacobians_are_the_models_derivatives(calibration):
    """Each model's column in the heading's error e (the camera's, plain and calibrated, the
    DVL's, the eye-in-hand point's, the landmark's first sighting and the prediction's) is
    the central difference of the model in e, to 1e-6."""
    R_WB, shift = Rzyx(0.02, -0.03, 0.4), np.array([0.01, -0.02, 0.005])
    T_CP = pose_matrix([0.1, 0.2, 1.6, 0.1, 0.2, 0.3])
    mount = pose_matrix([0.9, 0.1, 0.4, 0.1, 1.0, -0.2])
    calls = {"camera": lambda f: f.update_camera(T_CP, CAM_COV, R_WB, 0.0, shift),
             "dvl": lambda f: f.update_dvl(np.array([0.1, 0.0, 0.02]), SIG_DVL, R_WB),
             "point": lambda f: f.update_point(np.array([0.05, -0.02, 0.4]), np.eye(3) * 1e-6,
                                               R_WB, mount, np.array([0.1, 0.2, -0.1]), 0.0,
                                               shift)}

    def model(f, call):  # the innovation and H, the update itself left out
        got = {}
        f._update = lambda nu, H, R, dof: got.update(nu=nu.copy(), H=H.copy()) or 0.0
        call(f)
        return got["nu"], got["H"]
    f = _heading_filter(calibration)
    f.update_camera(T_CP, CAM_COV, R_WB, 0.0, shift)  # the landmark
    h, x0 = f.aug.hd, f.x.copy()
    for name, call in calls.items():
        f.x = x0.copy()
        H = model(f, call)[1]
        col = 0.0
        for sign in (1.0, -1.0):
            f.x = x0.copy()
            f.x[h] += sign * 1e-6
            col = col - sign * model(f, call)[0] / 2e-6  # H = dh/dx = -d(nu)/dx
        np.testing.assert_allclose(H[:, h], col, atol=1e-6, err_msg=name)
    # the first sighting: the landmark's cross-covariance with e is G_e P_ee
    g = _heading_filter(calibration)
    g.P[h, h] = 1e-4
    g.update_camera(T_CP, CAM_COV, R_WB, 0.0, shift)
    ls = []
    for sign in (1.0, -1.0):
        k = _heading_filter(calibration)
        k.x[h] += sign * 1e-6
        k.update_camera(T_CP, CAM_COV, R_WB, 0.0, shift)
        ls.append(k.x[k.L:k.L + 6])
    np.testing.assert_allclose(g.P[g.L:g.L + 6, h] / 1e-4, (ls[0] - ls[1]) / 2e-6, atol=1e-6)
    # the prediction: the cross-covariance it makes of P_ee is F's column in e
    dv = np.array([0.01, -0.02, 0.003])
    ps = []
    for sign in (1.0, -1.0):
        k = _heading_filter(calibration)
        k.x[h] += sign * 1e-6
        k.predict_with_delta_velocity(DT, dv, SIG_DV ** 2 * np.eye(3), R_WB)
        ps.append(k.x[:6].copy())
    k = _heading_filter(calibration)
    k.P = np.zeros_like(k.P)
    k.P[h, h] = 1.0
    k.predict_with_delta_velocity(DT, dv, np.zeros((3, 3)), R_WB)
    np.testing.assert_allclose(k.P[:6, h], (ps[0] - ps[1]) / 2e-6, atol=1e-6)


def test_a_late_frame_is_fused_with_the_attitude_it_was_taken_with():
    """The navigation unit's delayed fusion on a vehicle yawing at up to 0.24 rad/s in front of
    the panel, every frame exact and 0.1 s late, the IMU near perfect: the frame of time t
    (rendered from the inputs of the step that starts at t) is fused with the attitude of
    those inputs. One step off (0.05 s, up to 12 mrad of bearing) the vehicle-to-panel
    estimate swings by 10 mm; fused with the right one it holds to about 1 mm."""
    from models.lib.arm5e import pose_vector
    from models.navigation import UNIT

    def truth(t):
        eta = np.array([0.5, 0.0, 0.2, 0.0, 0.0, 0.4 * math.sin(0.6 * t)])
        nu = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.24 * math.cos(0.6 * t)])
        return eta, nu

    def inputs(t, k):
        eta, nu = truth(t)
        T_CP = inverse(pose_matrix(eta) @ T_BC) @ T_WP
        return {"true_eta": eta, "true_nu": nu, "detected": True, "frame": k // 5,
                "panel_in_camera": pose_vector(T_CP), "camera_covariance": np.diag(CAM_COV),
                "true_panel_pose": pose_vector(T_WP), "stamp": 0.05 * 5 * (k // 5),
                "camera_mount": pose_vector(T_BC)}
    sets = {"seed": 1, "confirm": 1, "camera_latency": 0.1, "delayed_fusion": True,
            "attitude_sigma": [1e-5, 1e-5, 1e-5], "dvl_sigma": 1e-3}
    core, out = UNIT.make_core(sets, inputs(0.0, 0))
    worst = 0.0
    for k in range(400):
        out = core.step(0.05 * k, 0.05, inputs(0.05 * k, k))
        if k * 0.05 > 10.0:
            worst = max(worst, float(np.linalg.norm(out["relative_error"][1:])))
    print(f"largest vehicle-to-panel error across and below after 10 s: {1e3 * worst:.1f} mm")
    assert out["camera_updates"] > 70 and worst < 5e-3
