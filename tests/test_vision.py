"""The camera, the rendered view of the panel and the panel detector (issue 13, first part):
geometry, determinism, and the detector's accuracy on seeded poses."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from models.lib.arm5e import pose_matrix
from models.lib.camera import Camera, inverse
from models.lib.vision import Detector, Renderer, Scene, make_template

CAM = Camera()
T_WP = pose_matrix([3.5, 0.0, 1.0, -math.pi / 2, 0.0, math.pi / 2])  # the default panel
CENTRES = np.array([-0.25, -0.125, 0.11, 0.0, -0.125, 0.11, 0.0, 0.125, 0.11,
                    0.25, -0.125, 0.11]).reshape(4, 3)
CORNERS = np.array([[x, y, 0.0] for x in (-0.4, 0.4) for y in (-0.25, 0.25)])


def test_the_camera_looks_ahead_pitched_10_deg_down_from_its_mount():
    T = CAM.T_BC()
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], [math.cos(CAM.pitch), 0, math.sin(CAM.pitch)],
                               atol=1e-15)  # the optical axis: forward and 10 deg down
    np.testing.assert_allclose(R[:, 0], [0, 1, 0], atol=1e-15)  # image right: starboard
    np.testing.assert_allclose(T[:3, 3], (0.45, -0.06, -0.12))
    uv, z = CAM.project(inverse(T), [T[:3, 3] + 2.0 * R[:, 2]])
    np.testing.assert_allclose(uv[0], (CAM.cx, CAM.cy), atol=1e-9)
    assert z[0] == pytest.approx(2.0)


def _facing(back, lateral=0.0, yaw=0.0):
    """T_CP with the camera ``back`` m in front of the panel's face, level with its centre."""
    eta = np.array([3.5 - back - 0.45, lateral, 1.0 - back * math.tan(CAM.pitch) + 0.12,
                    0.0, 0.0, yaw])
    return inverse(pose_matrix(eta) @ CAM.T_BC()) @ T_WP, eta


@pytest.mark.parametrize("back, width_px", [(1.0, 410), (3.0, 140)])
def test_the_panel_spans_410_to_140_px_from_1_to_3_m(back, width_px):
    T, _ = _facing(back)
    uv, z = CAM.project(T, CORNERS)
    assert np.all(CAM.sees(uv, z))
    assert abs(float(uv[:, 0].max() - uv[:, 0].min()) - width_px) < 0.05 * width_px


def test_at_the_grasp_stand_off_the_camera_no_longer_sees_the_panel_whole():
    """From the vehicle's grasp position (the gripper straight ahead on the lower middle
    handle: the vehicle's origin 0.806 + 0.11 m back from the face, 1.0 m above the handle) the
    panel leaves the view: the final approach is flown on the landmark (DESIGN 4.3)."""
    eta = np.array([3.5 - 0.11 - 0.806, 0.0, 1.125 - 0.998, 0.0, 0.0, 0.0])
    uv, z = CAM.project(inverse(pose_matrix(eta) @ CAM.T_BC()) @ T_WP, CORNERS)
    assert not np.all(CAM.sees(uv, z))


def test_template_and_frames_are_deterministic_given_their_seeds():
    a, b = make_template(3), make_template(3)
    assert np.array_equal(a, b) and not np.array_equal(a, make_template(4))
    assert a.shape == (320, 512) and a.dtype == np.uint8 and a.std() > 30
    T, _ = _facing(2.0)
    r = Renderer(CAM, a)
    sc = Scene(T, CENTRES, np.array([0.0, 0.3, -0.5, 1.0]))
    f1, f2 = r.render(sc, "moderate", seed=5), Renderer(CAM, a).render(sc, "moderate", seed=5)
    assert np.array_equal(f1, f2) and f1.shape == (480, 640, 3) and f1.dtype == np.uint8
    f3 = r.render(sc, "moderate", seed=6)
    d = f3.astype(float) - f1
    assert 1.0 < d.std() < 6.0  # only the noise differs: a few DN
    with pytest.raises(ValueError, match="preset 'murky'; allowed: clean, mild"):
        r.render(sc, "murky")


def test_attenuation_darkens_the_panel_with_range_and_the_presets_in_order():
    """The panel's red contrast falls with range (moderate: c_R = 0.46 1/m), and from clean to
    severe at one range."""
    tpl = make_template(0)
    r = Renderer(CAM, tpl)

    def red_contrast(back, preset):
        T, _ = _facing(back)
        img = r.render(Scene(T, CENTRES, np.zeros(4)), preset, seed=1)
        uv, _ = CAM.project(T, CORNERS)
        x0, y0 = np.ceil(uv.min(axis=0)).astype(int) + 5
        x1, y1 = np.floor(uv.max(axis=0)).astype(int) - 5
        return float(img[y0:y1, x0:x1, 2].std())

    assert red_contrast(1.0, "moderate") > 1.5 * red_contrast(3.0, "moderate")
    c = [red_contrast(2.0, p) for p in ("clean", "mild", "moderate", "severe")]
    assert c[0] > c[1] > c[2] > c[3]


def _random_views(n, seed):
    from models.vision.noise import random_view
    rng = np.random.default_rng(seed)
    for k in range(n):  # the panel in view at 1 to 3 m
        T, up, back = random_view(rng, CAM, back=(1.0, 3.0), lateral=0.25, height=0.1,
                                  roll=0.03, pitch=0.05, yaw=0.2)
        yield k, back, T, up, rng.uniform(-1.0, 1.0, 4)


def _rotation_deg(A, B):
    dR = A[:3, :3].T @ B[:3, :3]
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(dR) - 1) / 2))))


def test_the_panel_is_found_in_50_moderate_frames_at_1_to_3_m():
    """Issue 13's figures, preset moderate: >= 95 % detected, median translation error <= 10 mm
    and rotation error <= 1.5 deg, no accepted detection beyond 100 mm or 10 deg."""
    tpl = make_template(0)
    r, det = Renderer(CAM, tpl), Detector(CAM, tpl)
    rows = []
    for k, back, T, up, angles in _random_views(50, seed=1):
        d = det.detect(r.render(Scene(T, CENTRES, angles), "moderate", seed=k), up=up)
        if d is not None:
            rows.append((back, 1000 * np.linalg.norm(d.T_CP[:3, 3] - T[:3, 3]),
                         _rotation_deg(d.T_CP, T)))
    rows = np.array(rows)
    for lo, hi in ((1.0, 1.5), (1.5, 2.0), (2.0, 2.5), (2.5, 3.0)):
        m = (rows[:, 0] >= lo) & (rows[:, 0] < hi)
        print(f"{lo}-{hi} m: {m.sum()} detections, median {np.median(rows[m, 1]):.2f} mm, "
              f"{np.median(rows[m, 2]):.2f} deg")
    print(f"moderate: {len(rows)} of 50 detected; median {np.median(rows[:, 1]):.2f} mm, "
          f"{np.median(rows[:, 2]):.2f} deg; worst {rows[:, 1].max():.1f} mm, "
          f"{rows[:, 2].max():.2f} deg")
    assert len(rows) >= 48
    assert np.median(rows[:, 1]) <= 10.0 and np.median(rows[:, 2]) <= 1.5
    assert rows[:, 1].max() <= 100.0 and rows[:, 2].max() <= 10.0


def test_severe_water_the_figures_printed_and_no_false_detection():
    """Preset severe, the same 50 views: the figures printed per range bin; no false
    detection: every accepted one is the panel (within 100 mm and 20 deg; the worst printed),
    and 25 frames of the wall alone and 25 of another panel give none."""
    tpl = make_template(0)
    r, det, decoy = Renderer(CAM, tpl), Detector(CAM, tpl), Renderer(CAM, make_template(1))
    rows, n = [], {}
    for k, back, T, up, angles in _random_views(50, seed=1):
        b = min(int((back - 1.0) / 0.5), 3)
        n[b] = n.get(b, 0) + 1
        d = det.detect(r.render(Scene(T, CENTRES, angles), "severe", seed=k), up=up)
        if d is not None:
            rows.append((b, 1000 * np.linalg.norm(d.T_CP[:3, 3] - T[:3, 3]),
                         _rotation_deg(d.T_CP, T)))
    rows = np.array(rows).reshape(-1, 3)
    for b in range(4):
        m = rows[:, 0] == b
        med = (f"median {np.median(rows[m, 1]):.1f} mm, {np.median(rows[m, 2]):.2f} deg"
               if m.any() else "none")
        print(f"severe, {1 + 0.5 * b:.1f}-{1.5 + 0.5 * b:.1f} m: {int(m.sum())} of "
              f"{n.get(b, 0)} detected; {med}")
    print(f"severe: {len(rows)} of 50 detected; worst {rows[:, 1].max():.1f} mm, "
          f"{rows[:, 2].max():.2f} deg")
    # a false detection: one where there is no panel, or a pose that is not the panel's
    # (beyond 100 mm or 20 deg); moderate water's 10 deg bound is printed against
    assert np.all(rows[:, 1] <= 100.0) and np.all(rows[:, 2] <= 20.0)
    for k, back, T, up, angles in _random_views(25, seed=2):
        away = T.copy()
        away[:3, 3] = -away[:3, 3]
        assert det.detect(r.render(Scene(away, CENTRES, angles), "severe", seed=k)) is None
        assert det.detect(decoy.render(Scene(T, CENTRES, angles), "severe", seed=k), up=up) \
            is None


def test_no_detection_without_the_panel_even_beside_another_one():
    """25 frames of the tank wall alone (the camera turned away) and 25 of another panel (a
    template of another seed where ours would be): never a detection."""
    tpl = make_template(0)
    det = Detector(CAM, tpl)
    wall, decoy = Renderer(CAM, tpl), Renderer(CAM, make_template(1))
    for k, back, T, up, angles in _random_views(25, seed=2):
        away = T.copy()
        away[:3, 3] = -away[:3, 3]  # behind the camera
        assert det.detect(wall.render(Scene(away, CENTRES, angles), "mild", seed=k)) is None
        assert det.detect(decoy.render(Scene(T, CENTRES, angles), "clean", seed=k), up=up) \
            is None


def test_handle_angles_from_the_detected_pose_within_3_deg_at_1_to_2_m():
    """Each handle's angle from its own plane's patch (0.11 m in front of the face, through
    the detected pose), 50 moderate frames: median error at most 3 deg at 1 to 2 m (printed per
    range bin beyond), modulo 180 deg."""
    import cv2
    from models.lib.valve_task import bar_angle
    from models.lib.vision import handle_angle
    tpl = make_template(0)
    r, det = Renderer(CAM, tpl), Detector(CAM, tpl)
    errs, missing = {}, 0
    for k, back, T, up, angles in _random_views(50, seed=3):
        angles = np.random.default_rng(k).uniform(-math.pi / 2, math.pi / 2, 4)
        img = r.render(Scene(T, CENTRES, angles), "moderate", seed=k)
        d = det.detect(img, up=up)
        if d is None:
            continue
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        for c, a in zip(CENTRES, angles):
            est = handle_angle(gray, CAM, d.T_CP, c)
            if est is None:
                missing += 1
                continue
            errs.setdefault(min(int(back * 2) / 2, 2.5), []).append(
                abs(math.degrees(bar_angle(est - a))))
    for b in sorted(errs):
        print(f"{b}-{b + 0.5} m: {len(errs[b])} handles, median {np.median(errs[b]):.2f} deg, "
              f"90 % within {np.percentile(errs[b], 90):.1f} deg")
    near = errs[1.0] + errs[1.5]
    assert np.median(near) <= 3.0 and len(near) >= 40
    assert missing <= 10


def test_the_vision_fmu_gives_its_core_s_numbers(unit_alone):
    """Inputs held: the FMU's outputs equal the core's, bit for bit (OpenCV inside the FMU)."""
    from models.vision import UNIT
    T, eta = _facing(2.0, lateral=0.1, yaw=0.05)
    inp = {"eta": eta, "panel_pose": np.array([3.5, 0.0, 1.0, -math.pi / 2, 0.0, math.pi / 2]),
           "true_handle_angle": np.array([0.0, 0.4, -0.7, 1.2]), "q": np.zeros(4)}
    # the seed set, else the master derives it from the scenario's
    tr = unit_alone("vision", inp, 0.25, 1.0, sets=[("seed", 0)])
    core, out = UNIT.make_core({}, inp)
    outs = [out] + [core.step(0.25 * k, 0.25, inp) for k in range(4)]
    for key in ("panel_in_camera", "handle_angle", "covariance"):
        for i in range(len(outs[0][key])):
            np.testing.assert_array_equal(tr[f"vision.{key}[{i + 1}]"],
                                          [o[key][i] for o in outs], err_msg=key)
    assert all(o["detected"] for o in outs) and tr["vision.detected"].all()
    err = np.linalg.norm(outs[-1]["panel_in_camera"][:3] - T[:3, 3])
    assert err < 0.01
    truth = inp["true_handle_angle"]
    from models.lib.valve_task import bar_angle
    assert max(abs(bar_angle(a - b)) for a, b in zip(outs[-1]["handle_angle"], truth)) < \
        math.radians(5)  # one frame; the median is issue 13's figure


def test_the_template_command_writes_the_shipped_template_bit_for_bit(tmp_path, capsys):
    from orchestrator.cli import main
    from models.vision.core import DEFAULT_TEMPLATE
    assert main(["template", "--seed", "0", "--out", str(tmp_path / "t.png")]) == 0
    assert (tmp_path / "t.png").read_bytes() == DEFAULT_TEMPLATE.read_bytes()
    assert main(["template", "--out", str(tmp_path / "t.png")]) == 2
    assert "exists; allowed: a new file, or --force" in capsys.readouterr().err
    assert main(["template", "--out", str(tmp_path / "t.jpg")]) == 2


def test_with_the_previous_pose_the_search_near_it_finds_the_same_panel():
    """A prior a few cm off (the previous frame's pose): the search in its predicted box gives
    a pose as good as from scratch; a prior far off (the panel elsewhere) falls back to the
    search from scratch."""
    tpl = make_template(0)
    r, det = Renderer(CAM, tpl), Detector(CAM, tpl)
    errs = []
    for k, back, T, up, angles in _random_views(20, seed=4):
        img = r.render(Scene(T, CENTRES, angles), "moderate", seed=k)
        prior = T.copy()
        prior[:3, 3] += np.random.default_rng(k).normal(0, 0.02, 3)
        near = det.detect(img, up=up, prior=prior)
        scratch = det.detect(img, up=up)
        if scratch is None:
            continue
        assert near is not None
        errs.append((np.linalg.norm(near.T_CP[:3, 3] - T[:3, 3]),
                     np.linalg.norm(scratch.T_CP[:3, 3] - T[:3, 3])))
        far = T.copy()
        far[:3, 3] += (1.5, 0.0, 0.0)  # predicts the panel out of the frame
        assert det.detect(img, up=up, prior=far) is not None
    errs = np.array(errs)
    assert len(errs) >= 18 and np.median(errs[:, 0]) <= 1.5 * np.median(errs[:, 1]) + 0.002


def test_a_run_saves_its_frames_with_the_detection_and_frames_makes_a_contact_sheet(
        tmp_path, capsys):
    import cv2
    from orchestrator.api import run
    from orchestrator.cli import main
    frames = tmp_path / "frames"
    r = run("grasp_vision", tmp_path / "run",
            sets=[f'vision.frames_dir="{frames}"', "duration=2.0"])
    assert r.status == "completed"
    files = sorted(frames.glob("frame_*.jpg"))
    assert [f.name for f in files] == [f"frame_{k:05d}.jpg" for k in range(9)]  # 4 Hz, 2 s
    im = cv2.imread(str(files[4]))
    assert im.shape == (480, 640, 3)
    yellow = (im[:, :, 0] < 80) & (im[:, :, 1] > 200) & (im[:, :, 2] > 200)
    assert yellow.sum() > 200  # the panel's outline is drawn: it was found
    assert main(["frames", str(tmp_path), "--every", "2"]) == 0
    sheet = cv2.imread(str(tmp_path / "contact_sheet.png"))
    from models.lib.vision import CAPTION_PX
    assert sheet.shape == (160 + CAPTION_PX, 5 * 213, 3)  # 5 thumbnails: one row, captioned
    ink = np.where((sheet[160:, :213] < 100).all(axis=2).any(axis=1))[0]
    assert ink.size and ink[-1] - ink[0] + 1 >= 8  # the caption (frame_00000) legible: >= 8 px
    assert main(["frames", str(tmp_path), "--every", "2"]) == 2  # it exists: --force
    assert main(["frames", str(tmp_path), "--every", "2", "--force"]) == 0
    assert main(["frames", str(tmp_path / "run")]) == 2
    assert "no frame_*.jpg there" in capsys.readouterr().err
    for args, said in ((["--columns", "0"], "--columns 0: allowed: an integer >= 1"),
                       (["--out", str(tmp_path / "s.txt")], "not a .png or .jpg file name")):
        assert main(["frames", str(tmp_path), *args]) == 2
        assert said in capsys.readouterr().err


# ------------------------------------------------------------------ the geometric mode
@pytest.mark.slow
def test_the_shipped_noise_model_regenerates(tmp_path, capsys):
    """valvesim noise-model (1500 seeded views through the image mode) makes the shipped
    model again, and prints its table. Not bit for bit across machines: ORB's keypoints and
    RANSAC's inliers move with the floating-point results, so some views detect or err
    differently. Between the machine that made it and an AMD EPYC (Zen 5) here: detections
    per bin within 11 (of 104), p_detect within 0.056, each sigma within a factor 0.75 to
    1.45 where a bin has 20 detections or more, the calibration within 2 %. The bands below
    admit that and no more than twice it; on one machine the model is bit for bit (the next
    test)."""
    import json
    from orchestrator.cli import main
    from models.vision.noise import DEFAULT_NOISE_MODEL
    out = tmp_path / "noise.json"
    assert main(["noise-model", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2.5-3.0" in printed and "calibration" in printed
    made, ship = (json.loads(f.read_text()) for f in (out, DEFAULT_NOISE_MODEL))
    for k in ("format", "preset", "seed", "frames", "range_edges_m", "angle_edges_rad",
              "fraction_edges", "views"):
        assert made[k] == ship[k], k
    n0, n1 = np.array(ship["detections"]), np.array(made["detections"])
    assert np.all(np.abs(n1 - n0) <= 3 + 0.2 * np.maximum(n0, n1)), (n0, n1)
    np.testing.assert_allclose(made["p_detect"], ship["p_detect"], atol=0.12)
    s0, s1 = np.array(ship["sigma"]), np.array(made["sigma"])  # (range, fraction, 6)
    dense = np.minimum(n0, n1) >= 20
    ratio = s1[dense] / s0[dense]
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    h0, h1 = np.array(ship["handle_sigma_rad"]), np.array(made["handle_sigma_rad"])
    d = dense.any(axis=1)
    assert np.all((h1[d] / h0[d] > 0.5) & (h1[d] / h0[d] < 2.0)), (h0, h1)
    np.testing.assert_allclose(made["image_covariance_scale"], ship["image_covariance_scale"],
                               rtol=0.1)


@pytest.mark.slow
def test_the_noise_model_is_bit_for_bit_on_one_machine(tmp_path):
    from orchestrator.cli import main
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for out in (a, b):
        assert main(["noise-model", "--frames", "200", "--out", str(out)]) == 0
    assert a.read_bytes() == b.read_bytes()


def test_the_noise_model_grows_with_range_and_finds_the_panel_only_in_view():
    from models.vision.noise import NoiseModel
    m = NoiseModel.load()
    near, far = m.sigmas(1.2, 0.1), m.sigmas(2.8, 0.1)
    assert np.all(far[[0, 2, 3, 4]] > near[[0, 2, 3, 4]])  # x, depth, two tilts: worse far
    assert far[2] > far[0] and near[2] > near[0]  # depth is the worst translation
    assert m.p_detect(1.5, 1.0) == 1.0 and m.p_detect(4.3, 1.0) == 0.0
    assert m.p_detect(2.0, 0.0) == 0.0
    # both of the image mode's calibration factors are of order one
    assert np.all((0.5 < m.image_scale) & (m.image_scale < 4.0))


def test_the_geometric_mode_errs_as_the_model_says_and_names_itself(tmp_path):
    """The vision unit in the geometric mode: over 400 frames at 2 m, each component's RMS
    error within 15 % of the model's sigma (and the covariance its square); the panel out of
    view (turned away): never found; metrics.json names the mode."""
    from models.vision import UNIT
    from models.lib.arm5e import pose_vector
    from models.vision.noise import NoiseModel, rotation_error, view_angle
    T, eta = _facing(2.0, lateral=0.1, yaw=0.05)
    inp = {"eta": eta, "panel_pose": pose_vector(T_WP), "true_handle_angle": np.zeros(4),
           "q": np.zeros(4)}
    core, out = UNIT.make_core({"mode": "geometric", "seed": 3}, inp)
    errs = []
    for k in range(400):
        o = core.step(0.25 * k, 0.25, inp)
        assert o["detected"]
        Tm = pose_matrix(o["panel_in_camera"])
        errs.append([*(Tm[:3, 3] - T[:3, 3]), *rotation_error(Tm, T)])
    s = NoiseModel.load().sigmas(float(np.linalg.norm(T[:3, 3])), view_angle(T))
    rms = np.sqrt(np.mean(np.square(errs), axis=0))
    np.testing.assert_allclose(rms, s, rtol=0.15)
    np.testing.assert_allclose(o["covariance"], s ** 2, rtol=1e-9)
    away = dict(inp, eta=eta + np.array([0, 0, 0, 0, 0, 1.6]))
    assert not any(core.step(0.0, 0.25, away)["detected"] for _ in range(50))
    from orchestrator.api import run  # (grasp_vision's test checks "image")
    assert run("ekf_consistency", tmp_path / "run").metrics["vision"] == "geometric"


def test_a_bad_vision_mode_or_noise_model_is_refused_by_name(tmp_path):
    from models.vision import UNIT
    from models.lib.arm5e import pose_vector
    inp = {"eta": np.zeros(6), "panel_pose": pose_vector(T_WP), "true_handle_angle": np.zeros(4)}
    with pytest.raises(ValueError, match="mode 'stereo'; allowed: image, geometric"):
        UNIT.make_core({"mode": "stereo"}, inp)
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(ValueError, match="not a vision noise model"):
        UNIT.make_core({"noise_model": str(bad)}, inp)


def test_bad_vision_settings_are_refused_before_the_run_naming_where_they_were_set(
        tmp_path, write):
    """The vision unit's own check, run by the plan: a mode or preset not among the choices,
    a noise model that is not one (another format, a list, a key missing, not JSON), frames
    in the geometric mode; each refused before anything runs, where it was set."""
    import json
    from orchestrator.api import load
    from orchestrator.errors import ConfigError
    from models.vision.noise import DEFAULT_NOISE_MODEL
    good = json.loads(DEFAULT_NOISE_MODEL.read_text())
    files = {"list": [1, 2], "format": {**good, "format": "x"},
             "missing": {k: v for k, v in good.items() if k != "handle_sigma_rad"}}
    for name, data in files.items():
        (tmp_path / f"{name}.json").write_text(json.dumps(data))
    (tmp_path / "text.json").write_text("{not json")
    cases = [('vision.mode="stereo"', "--set vision.mode: 'stereo' is not a mode; allowed: "
              "image, geometric"),
             ('vision.preset="murky"', "'murky' is not a preset; allowed: clean, mild"),
             (f'vision.noise_model="{tmp_path / "list.json"}"', "not a vision noise model"),
             (f'vision.noise_model="{tmp_path / "format.json"}"', "not a vision noise model"),
             (f'vision.noise_model="{tmp_path / "missing.json"}"',
              "handle_sigma_rad: missing or not 1-D numbers"),
             (f'vision.noise_model="{tmp_path / "text.json"}"', "cannot read a vision noise"),
             ('vision.mode="geometric"', None)]
    for setting, said in cases:
        if said is None:
            load("grasp_vision", [setting])  # fine: no frames asked for
            continue
        with pytest.raises(ConfigError, match=re.escape(said)):
            load("grasp_vision", [setting])
    sc = write("s.toml", 'system = "valve_task_vision"\nduration = 1.0\n[set]\n'
               '"vision.mode" = "geometric"\n[record]\nframes = true\n')
    with pytest.raises(ConfigError, match=r"record\.frames: the geometric mode renders no "
                       "frames to save"):
        load(sc)


def test_a_handle_s_angle_is_the_mean_of_its_last_readings_until_it_turns():
    from models.vision import UNIT
    from models.lib.arm5e import pose_vector
    inp = {"eta": np.zeros(6), "panel_pose": pose_vector(T_WP), "true_handle_angle": np.zeros(4),
           "q": np.zeros(4)}
    core, _ = UNIT.make_core({}, inp)
    for a in (math.pi / 2 - 0.01, -math.pi / 2 + 0.03, math.pi / 2 - 0.01):  # across +-pi/2
        core._reading(0, a)
    from models.lib.valve_task import bar_angle
    assert bar_angle(core.angles[0] - (math.pi / 2 + 0.01 / 3)) == pytest.approx(0.0, abs=1e-4)
    for k in range(12):
        core._reading(0, 0.1)
    assert core.angles[0] == pytest.approx(0.1, abs=1e-12)  # the last 8 alone
    core._reading(0, 0.6)  # turned 29 deg: starts afresh
    assert core.angles[0] == pytest.approx(0.6, abs=1e-12)


def test_record_frames_saves_every_frame_and_a_contact_sheet_in_the_run(tmp_path, write):
    """[record] frames = true: the vision unit's frames in OUT/frames (one per 0.25 s), the
    contact sheet beside them; --force replaces them; a system without such a unit refuses."""
    from orchestrator.api import run
    from orchestrator.errors import ConfigError
    sc = write("s.toml", 'system = "valve_task_vision"\nduration = 3.0\n[set]\n'
               '"controller.mode" = 1\n[record]\nsignals = ["vision.detected"]\n'
               'frames = true\n')
    out = tmp_path / "run"
    run(sc, out)
    assert len(list((out / "frames").glob("frame_*.jpg"))) == 13  # 0 to 3 s at 4 Hz
    assert (out / "contact_sheet.png").is_file()
    run(sc, out, force=True)
    assert len(list((out / "frames").glob("frame_*.jpg"))) == 13
    bad = write("b.toml", sc.read_text().replace("valve_task_vision", "valve_task")
                .replace('"vision.detected"', '"panel.success"'))
    with pytest.raises(ConfigError, match="record.frames: no unit of the system saves frames"):
        run(bad, tmp_path / "bad")


# ------------------------------------------------------------------ the arm in the image
def test_the_arm_is_drawn_only_where_it_is_in_front_of_a_steep_camera():
    """The ARM5E in valve_task's carrying pose (jaws ahead): seen by a camera pitched 55 deg
    down, its jaws are in the image (projected inside it) and change the pixels they cover,
    redder than the wall behind (0.5 m of water instead of 8); with PANDORA's 10 deg nothing
    of it is in the image (DESIGN 4.3)."""
    from models.lib.arm5e import pose_vector
    from models.lib.vision import clipped_links
    from models.vision import UNIT
    q = np.array([0.0, 1.0723, 1.5269, 0.0])
    for pitch, seen in ((math.radians(55.0), True), (math.radians(10.0), False)):
        inp = {"eta": np.array([1.5, -0.05, -0.3, 0.0, 0.0, 0.02]),
               "panel_pose": pose_vector(T_WP), "true_handle_angle": np.zeros(4), "q": q}
        imgs = {}
        for draw in (True, False):
            core, _ = UNIT.make_core({"pitch": pitch, "draw_arm": draw}, inp)
            imgs[draw] = core.frame(inp)[0].astype(int)
            if draw:
                links, radii = core.arm_links(inp), core.arm_radius
        cam = Camera(pitch=pitch)
        jaws = clipped_links(cam, links, radii)[-1][0]  # the grasp point's end
        assert bool(cam.sees(jaws[1:], np.ones(1))[0]) == seen, pitch
        changed = np.abs(imgs[True] - imgs[False]).sum(axis=2) > 30
        assert changed.any() == seen, pitch
        if seen:  # near, the arm keeps the red that the water takes from the far wall
            red = imgs[True][..., 2][changed].mean(), imgs[False][..., 2][changed].mean()
            assert red[0] > red[1] + 10
