"""The navigation sensors of the realistic world (issue 29): the DVL's scale factor and bias,
its bottom lock against the seabed and the panel's wall (the beams' geometry), the AHRS's
heading drifting on its gyro's bias, the depth sensor's bias, and the latencies (the DVL's and
the image processing's) visible in the outputs by their size; all of it off leaves the ideal
world's numbers as they were."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.lib.arm5e import pose_matrix, pose_vector
from models.lib.camera import inverse
from models.lib.sensors import AHRS, DVL, Delay, beam_directions, wall_hit
from models.navigation import UNIT

PANEL = np.array([3.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # the panel's face toward -x (its z axis)
T_WP = pose_matrix(np.array([3.0, 0.0, 0.0, 0.0, -math.pi / 2, 0.0]))  # normal along -x


def _still(eta, **extra):
    return {"true_eta": np.asarray(eta, float), "true_nu": np.zeros(6), "detected": False,
            "frame": 0, "true_panel_pose": pose_vector(T_WP), **extra}


def test_the_beams_are_janus_at_30_degrees_and_the_wall_is_met_before_the_seabed():
    b = beam_directions(math.radians(30.0))
    np.testing.assert_allclose(np.linalg.norm(b, axis=1), 1.0)
    np.testing.assert_allclose(np.degrees(np.arccos(b[:, 2])), 30.0)
    assert np.allclose(b[:, :2].sum(axis=0), 0.0)  # opposed pairs
    o, n = np.zeros(3), np.array([-1.0, 0.0, 0.0])
    # a forward beam reaches x = altitude tan 30 cos 45 ahead at the seabed (3 m below)
    reach = 3.0 * math.tan(math.radians(30.0)) * math.cos(math.radians(45.0))
    assert wall_hit(o, b[0], [reach - 0.01, 0, 0], n, 3.0)
    assert not wall_hit(o, b[0], [reach + 0.01, 0, 0], n, 3.0)
    assert not wall_hit(o, b[2], [reach - 0.01, 0, 0], n, 3.0)  # an aft beam: away from it


@pytest.mark.parametrize("dx, locked", [(-0.05, True), (0.05, False)])
def test_bottom_lock_is_lost_when_two_beams_meet_the_panel_s_wall(dx, locked):
    """The vehicle level 3 m above the seabed (the DVL 0.3 m below its origin), facing the
    wall: lock needs three beams, and the two forward ones meet the wall within altitude tan 30
    cos 45 of it."""
    params = {"seabed_depth": 3.3, "panel_wall": True, "dvl_position": (0.0, 0.0, 0.3)}
    dvl = DVL(params, np.random.default_rng(0))
    reach = 3.0 * math.tan(math.radians(30.0)) * math.cos(math.radians(45.0))
    p = np.array([3.0 - reach + dx, 0.0, 0.0])
    assert dvl.good_beams(np.eye(3), p, T_WP[:3, 3], T_WP[:3, 2]) == (4 if locked else 2)
    assert dvl.lock(np.eye(3), p, T_WP[:3, 3], T_WP[:3, 2]) is locked


def test_no_lock_below_the_minimum_altitude_and_random_dropouts_at_their_rate():
    dvl = DVL({"seabed_depth": 1.0, "dvl_min_altitude": 0.7}, np.random.default_rng(0))
    assert dvl.lock(np.eye(3), np.array([0, 0, 0.25]), np.zeros(3), np.array([1.0, 0, 0]))
    assert not dvl.lock(np.eye(3), np.array([0, 0, 0.35]), np.zeros(3), np.array([1.0, 0, 0]))
    dvl = DVL({"dvl_dropout": 0.1}, np.random.default_rng(1))
    lost = sum(not dvl.lock(np.eye(3), np.zeros(3), np.zeros(3), np.array([1.0, 0, 0]))
               for _ in range(20000))
    assert abs(lost / 20000 - 0.1) < 4 * math.sqrt(0.1 * 0.9 / 20000)


def test_the_dvl_s_scale_and_bias_are_drawn_once_from_the_seed_at_their_size():
    draws = [DVL({"dvl_scale_sigma": 0.0035, "dvl_bias_sigma": 0.0035},
                 np.random.default_rng([50, s])) for s in range(2000)]
    scales = np.array([d.scale for d in draws]) - 1
    bias = np.array([d.bias for d in draws])
    assert abs(scales.std() / 0.0035 - 1) < 0.05 and abs(bias.std() / 0.0035 - 1) < 0.05
    d = draws[7]
    nu = np.array([0.2, -0.1, 0.05])
    np.testing.assert_allclose(d.velocity(nu), d.scale * nu + d.bias)
    again = DVL({"dvl_scale_sigma": 0.0035, "dvl_bias_sigma": 0.0035},
                np.random.default_rng([50, 7]))
    assert again.scale == d.scale and np.array_equal(again.bias, d.bias)
    ideal = DVL({}, np.random.default_rng(0))
    assert not ideal.on and ideal.velocity(nu) is nu


def test_the_heading_drifts_by_the_integral_of_the_gyro_bias():
    a = AHRS({"gyro_bias_sigma": math.radians(10.0) / 3600}, np.random.default_rng([51, 3]))
    for _ in range(1200):  # 60 s at 20 Hz, no walk: a constant bias
        a.advance(0.05)
    np.testing.assert_allclose(a.error()[2], a.gyro * 60.0, rtol=1e-12)
    # the walk: the bias's spread grows as walk sqrt(t)
    ends = []
    for s in range(400):
        w = AHRS({"gyro_bias_walk": 1e-5}, np.random.default_rng([51, s]))
        for _ in range(400):
            w.advance(0.05)
        ends.append(w.gyro)
    assert abs(np.std(ends) / (1e-5 * math.sqrt(20.0)) - 1) < 0.12
    lean = AHRS({"accel_bias_sigma": 0.01}, np.random.default_rng(0))
    np.testing.assert_allclose(lean.error()[:2], [lean.accel[1] / 9.81, -lean.accel[0] / 9.81])


def test_a_delay_gives_the_value_of_its_latency_ago():
    d = Delay(0.1)
    seen = [float(d(0.05 * k, np.array([0.05 * k]))[0]) for k in range(10)]
    np.testing.assert_allclose(seen[2:], [0.05 * k for k in range(8)], atol=1e-12)
    assert seen[:2] == [0.0, 0.0]
    assert Delay(0.0)(1.0, 5) == 5


def _detection(eta):
    T_BC = pose_matrix(np.asarray(UNIT.defaults("input")["camera_mount"], float))
    T_CP = inverse(pose_matrix(eta) @ T_BC) @ T_WP
    return pose_vector(T_CP)


def test_the_camera_s_latency_holds_each_detection_until_its_image_is_that_old():
    """A detection each 0.25 s, stamped with its image's time: with a 0.15 s latency the
    filter takes it three navigation steps later and says so (camera_delay); without, at
    once."""
    eta = np.array([0.5, 0.0, 0.2, 0.0, 0.0, 0.0])
    cov = np.array([1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4])
    for latency in (0.0, 0.15):
        inp = _still(eta, detected=True, panel_in_camera=_detection(eta),
                     camera_covariance=cov, stamp=0.0)
        core, out = UNIT.make_core({"seed": 0, "confirm": 1, "camera_latency": latency}, inp)
        assert out["camera_updates"] == (1 if latency == 0 else 0)
        counts, delays = [], []
        for k in range(10):
            t = 0.05 * k
            frame = int((t + 1e-9) // 0.25)
            inp.update(frame=frame, stamp=0.25 * frame)
            o = core.step(t, 0.05, inp)
            counts.append(o["camera_updates"])
            delays.append(o["camera_delay"])
        if latency == 0:
            assert counts == [1, 1, 1, 1, 1, 2, 2, 2, 2, 2] and max(delays) == 0.0
        else:  # the frame of 0 at 0.15, that of 0.25 at 0.40
            assert counts == [0, 0, 1, 1, 1, 1, 1, 2, 2, 2]
            np.testing.assert_allclose(delays[2], 0.15)
            np.testing.assert_allclose(delays[7], 0.15)


def test_the_depth_bias_and_the_dvl_s_latency_show_in_the_estimate():
    """Still at z = 0.2: the estimated depth settles on the truth plus the drawn bias; a DVL
    1 s late reports a velocity step 1 s after it happened."""
    eta = np.array([0.5, 0.0, 0.2, 0.0, 0.0, 0.0])
    core, _ = UNIT.make_core({"seed": 4, "depth_bias_sigma": 0.05, "depth_sigma": 1e-3},
                             _still(eta))
    for k in range(200):
        o = core.step(0.05 * k, 0.05, _still(eta))
    assert core.depth_bias != 0.0
    assert abs(o["eta"][2] - (0.2 + core.depth_bias)) < 3e-3
    core, _ = UNIT.make_core({"seed": 4, "dvl_latency": 1.0, "dvl_sigma": 1e-4,
                              "delta_velocity": False}, _still(eta))
    v = []
    for k in range(80):
        nu = np.zeros(6)
        nu[0] = 0.3 if k >= 20 else 0.0  # the vehicle starts at 1 s; held there (no motion)
        v.append(core.step(0.05 * k, 0.05, {**_still(eta), "true_nu": nu})["nu"][0])
    v = np.array(v)
    assert np.all(np.abs(v[10:39]) < 0.05)  # still, as the late DVL says
    assert abs(v[-1] - 0.3) < 0.02


def test_all_off_is_the_ideal_world_s_sensors():
    core, _ = UNIT.make_core()
    assert not core.dvl.on and not core.ahrs.on and core.depth_bias == 0.0
    assert core.cam_latency == 0.0 and core.dvl_latency == 0.0
