"""valvesim replay (analysis.replay): a results folder as a Rerun recording, read back with
Rerun's own reader: every entity and every signal on the sim timeline, the poses equal to the
trace's to the float, the jaws where the forward kinematics of the recorded joints puts them,
the camera's frames in its frustum; the web viewer on localhost; bad input in one line."""
from __future__ import annotations

import math
import shutil
import urllib.request

import numpy as np
import pytest

from analysis.replay import ReplayError, arm_points, quaternions, record, serve, stop
from models.lib import arm5e
from models.lib.arm5e import ARM5E
from orchestrator.cli import main
from orchestrator.results_reader import load_trace

rerun = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402



def read_back(rrd) -> dict:
    """{entity path: {column: list of values, "sim": ns}} over every chunk of the recording,
    rows in time order; static chunks under the key "static"."""
    out: dict = {}
    for chunk in RrdReader(rrd).stream().collect().stream():
        batch = chunk.to_record_batch()
        entry = out.setdefault(chunk.entity_path.lstrip("/"), {})
        for name in batch.schema.names:
            if name.startswith("rerun.controls") or name == "log_time":
                continue
            key = name if not chunk.is_static else f"static:{name}"
            col = batch.column(name)
            if name == "sim":
                col = col.cast("int64")  # the duration timeline, in nanoseconds
            entry.setdefault(key, []).extend(col.to_pylist())
    for entry in out.values():
        if "sim" in entry:
            order = np.argsort(entry["sim"], kind="stable")
            for k in list(entry):
                if not k.startswith("static:"):
                    entry[k] = [entry[k][i] for i in order]
    return out


def ns(t) -> list:
    return [int(round(x * 1e9)) for x in t]


@pytest.fixture(scope="module")
def perturbed(shared_run, tmp_path_factory):
    """(the valve_grasp_perturbed run, its recording read back, what record said)."""
    run = shared_run("valve_grasp_perturbed")
    rrd = tmp_path_factory.mktemp("replay") / "perturbed.rrd"
    replay = record(run.out, rrd)
    return run, read_back(rrd), replay


@pytest.mark.xdist_group("replay")
def test_every_entity_and_signal_is_in_the_recording_on_the_sim_timeline(perturbed):
    run, got, replay = perturbed
    tr = load_trace(run.out)
    assert not replay.left_out, replay.left_out
    assert set(replay.entities) <= set(got), sorted(set(replay.entities) - set(got))
    for thing in ("vehicle", "believed", "arm", "desired", "panel", "landmark", "camera",
                  "push"):
        assert thing in replay.entities.values(), thing
    numeric = [c for c in tr if c != "time"]
    assert sorted(replay.signals) == sorted(numeric)
    t = ns(tr["time"])
    for col in numeric:
        path = "signals/" + col.replace(".", "/", 1).replace("[", "/").replace("]", "")
        assert got[path]["sim"] == t, col
        assert got[path]["Scalars:scalars"] == [[float(x)] for x in tr[col]], col


@pytest.mark.xdist_group("replay")
def test_the_poses_are_the_traces_to_the_float(perturbed):
    run, got, _ = perturbed
    tr = load_trace(run.out)
    for entity, signal in (("world/vehicle", "vehicle.eta"), ("world/believed", "navigation.eta"),
                           ("world/desired", "controller.ee_target")):
        eta = np.column_stack([tr[f"{signal}[{i}]"] for i in range(1, 7)])
        e = got[entity]
        assert e["sim"] == ns(tr["time"])
        np.testing.assert_array_equal(np.array(e["Transform3D:translation"])[:, 0],
                                      eta[:, :3].astype(np.float32).astype(float))
        q = np.array(e["Transform3D:quaternion"])[:, 0]
        np.testing.assert_allclose(q, quaternions(eta), atol=2e-7)
        # the quaternion turns the body's x axis where Rzyx does
        k = len(eta) // 2
        np.testing.assert_allclose(_rotation(q[k]), arm5e.pose_matrix(eta[k])[:3, :3], atol=1e-6)


@pytest.mark.xdist_group("replay")
def test_the_jaws_are_where_the_forward_kinematics_of_the_recorded_joints_puts_them(perturbed):
    run, got, _ = perturbed
    tr = load_trace(run.out)
    q = np.column_stack([tr[f"arm.q[{i}]"] for i in range(1, 5)])
    arm = ARM5E()
    jaws = got["world/vehicle/arm/jaws"]
    assert jaws["sim"] == ns(tr["time"])
    for k in (0, len(q) // 3, len(q) - 1):
        tips = np.array(jaws["Points3D:positions"][k])
        assert tips.shape == (2, 3)
        grasp = arm5e.grasp_pose(arm, q[k])[:3]
        np.testing.assert_allclose(tips.mean(axis=0), grasp, atol=1e-6)
        strip = np.array(got["world/vehicle/arm"]["LineStrips3D:strips"][k][0])
        np.testing.assert_allclose(strip, arm_points(arm, q[k]), atol=1e-6)
        np.testing.assert_allclose(strip[-1], grasp, atol=1e-6)
    frame = got["world/vehicle/arm/grasp"]
    np.testing.assert_allclose(frame["Transform3D:translation"][-1][0],
                               arm5e.grasp_pose(arm, q[-1])[:3], atol=1e-6)


@pytest.mark.xdist_group("replay")
def test_the_camera_s_frames_are_in_its_frustum_at_their_times(perturbed):
    run, got, replay = perturbed
    files = sorted((run.out / "frames").glob("frame_*.jpg"))
    assert len(files) > 100 and replay.frames_shown == len(files)
    image = got["world/vehicle/camera/image"]
    assert image["sim"] == [int(f.stem.split("_")[1]) * 250_000_000 for f in files]
    blob = image["EncodedImage:blob"][5]
    assert bytes(np.array(blob, dtype=np.uint8).ravel()) == files[5].read_bytes()
    cam = got["world/vehicle/camera"]
    K = np.array(cam["static:Pinhole:image_from_camera"][0]).reshape(3, 3).T
    assert K[0, 0] == pytest.approx(514.68) and K[0, 2] == pytest.approx(320.0)
    assert cam["static:Pinhole:resolution"][0] == [[640.0, 480.0]]


@pytest.mark.xdist_group("replay")
def _rotation(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_the_landmark_is_drawn_once_seen_with_the_two_sigma_ellipsoid_of_its_covariance(
        perturbed):
    run, got, _ = perturbed
    tr = load_trace(run.out)
    seen = np.column_stack([tr[f"navigation.panel_pose[{i}]"] for i in range(1, 7)]).any(axis=1)
    assert 0 < seen.sum() < len(seen)
    lm = got["world/landmark"]
    sizes = [len(c) for c in lm["Ellipsoids3D:centers"]]
    assert sizes == [int(s) for s in seen]
    for k in (int(np.argmax(seen)) + 5, len(seen) - 1):
        c = [tr[f"navigation.landmark_covariance[{i}]"][k] for i in range(1, 7)]
        P = np.array([[c[0], c[3], c[4]], [c[3], c[1], c[5]], [c[4], c[5], c[2]]])
        h = np.array(lm["Ellipsoids3D:half_sizes"][k][0]) / 2.0  # 2-sigma half sizes
        R = _rotation(lm["Ellipsoids3D:quaternions"][k][0])
        # float32 in the recording: to 1e-5 of the largest variance
        np.testing.assert_allclose(R @ np.diag(h ** 2) @ R.T, P, atol=1e-5 * np.abs(P).max())
        sigma = [tr[f"navigation.landmark_sigma[{i}]"][k] for i in (1, 2, 3)]
        np.testing.assert_allclose(np.sqrt(np.diag(P)), sigma, rtol=1e-12)


def test_a_covariance_s_ellipsoid_has_its_eigen_axes():
    from analysis.replay import covariance_ellipsoids
    rng = np.random.default_rng(1)
    for _ in range(200):
        A = rng.normal(size=(3, 3))
        P = A @ A.T
        c = np.array([[P[0, 0], P[1, 1], P[2, 2], P[0, 1], P[0, 2], P[1, 2]]])
        h, q = covariance_ellipsoids(c, k=1.0)
        R = _rotation(q[0])
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(R @ np.diag(h[0] ** 2) @ R.T, P, atol=1e-9)


@pytest.mark.xdist_group("replay")
def test_a_push_is_an_arrow_at_the_vehicle_in_newtons_times_its_scale(perturbed):
    run, got, _ = perturbed
    tr = load_trace(run.out)
    f = np.column_stack([tr[f"vehicle.force_ext[{i}]"] for i in (1, 2, 3)])
    k = int(np.argmax(np.linalg.norm(f, axis=1)))
    assert np.linalg.norm(f[k]) > 100
    push = got["world/push"]
    np.testing.assert_allclose(push["Arrows3D:vectors"][k][0], 0.005 * f[k], rtol=1e-6)
    np.testing.assert_allclose(push["Arrows3D:origins"][k][0],
                               [tr[f"vehicle.eta[{i}]"][k] for i in (1, 2, 3)], rtol=1e-6)


@pytest.mark.xdist_group("replay")
def test_the_web_viewer_answers_on_localhost(perturbed, tmp_path):
    _, _, replay = perturbed
    proc, url = serve(replay.path, port=0 or _port())
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read(2000).lower()
    finally:
        stop(proc)
    assert not _alive(proc.pid)  # the viewer's binary, the script's child, ended too


def _alive(pgid: int) -> bool:
    import os
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.xdist_group("replay")
def test_a_headless_chromium_sees_the_scene_in_the_web_viewer(perturbed, request):
    """The screenshot shows the 3-D scene: the hull's yellow, not an empty canvas or a loading
    page. It is the test's artefact, kept after the session in pytest's cache
    (.pytest_cache/d/valvesim-artifacts/web_viewer.png; its path printed)."""
    pytest.importorskip("playwright")
    if not shutil.which("chromium"):
        pytest.fail("chromium is not installed (apt-get install chromium; .ci/run does)")
    import cv2
    from analysis.replay import hull_pixels, screenshot
    _, _, replay = perturbed
    png = screenshot(replay.path, request.config.cache.mkdir("valvesim-artifacts") /
                     "web_viewer.png", wait_s=25.0)
    print(f"artefact: {png}")
    assert hull_pixels(png) > 2000, hull_pixels(png)
    scene = cv2.imread(str(png))[60:580, :760]  # the 3-D view
    assert len(np.unique(scene.reshape(-1, 3), axis=0)) > 500


def test_run_with_replay_writes_the_recording_beside_the_trace(tmp_path, capsys):
    out = tmp_path / "sk"
    assert main(["run", "station_keeping", "--out", str(out), "--set", "duration=2.0",
                 "--replay"]) == 0
    said = capsys.readouterr().out
    assert f"replay: {out / 'replay.rrd'}: 1 thing in 3-D" in said
    got = read_back(out / "replay.rrd")
    assert len(got["world/vehicle"]["sim"]) == len(load_trace(out)["time"])
    # the folder is still a results folder a later run may replace
    assert main(["run", "station_keeping", "--out", str(out), "--set", "duration=1.0",
                 "--force", "--quiet"]) == 0


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, shared_run):
    assert main(["replay", str(tmp_path), "--no-open"]) == 2
    err = capsys.readouterr().err
    assert "not a results folder (no trace.csv or trace.parquet)" in err and len(err.strip().splitlines()) == 1
    run = shared_run("station_keeping")
    cut = tmp_path / "cut"
    shutil.copytree(run.out, cut, ignore=shutil.ignore_patterns(".shared-run-*"))
    text = (cut / "trace.csv").read_text()
    (cut / "trace.csv").write_text(text[: len(text) // 2])
    assert main(["replay", str(cut), "--no-open"]) == 2
    err = capsys.readouterr().err
    assert "cut short" in err and len(err.strip().splitlines()) == 1
    two = tmp_path / "two"
    assert main(["run", "two_mass", "--out", str(two), "--quiet", "--set", "duration=0.2"]) == 0
    assert main(["replay", str(two), "--no-open"]) == 2
    err = capsys.readouterr().err
    assert "nothing to draw in 3-D" in err and len(err.strip().splitlines()) == 1
    assert main(["replay", str(two), "--out", str(tmp_path / "x.txt")]) == 2
    assert "not a .rrd file name" in capsys.readouterr().err


def test_a_mapping_s_bad_kind_and_missing_key_are_named(tmp_path, shared_run):
    run = shared_run("station_keeping")
    bad = tmp_path / "bad"
    shutil.copytree(run.out, bad, ignore=shutil.ignore_patterns(".shared-run-*"))
    system = (bad / "system.toml").read_text()
    (bad / "system.toml").write_text(system + '\n[replay.ghost]\nkind = "spaceship"\n')
    with pytest.raises(ReplayError, match=r"replay\.ghost\.kind: 'spaceship' is not a kind"):
        record(bad, tmp_path / "a.rrd")
    (bad / "system.toml").write_text(system + '\n[replay.ghost]\nkind = "body"\n')
    with pytest.raises(ReplayError, match=r"replay\.ghost: no key 'pose'"):
        record(bad, tmp_path / "b.rrd")


def test_quaternions_are_unit_and_match_the_zyx_angles():
    rng = np.random.default_rng(3)
    eta = np.column_stack([np.zeros((50, 3)), rng.uniform(-math.pi, math.pi, (50, 3))])
    eta[:, 4] /= 2.5  # pitch within (-pi/2, pi/2)
    q = quaternions(eta)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    for k in range(50):
        np.testing.assert_allclose(_rotation(q[k]), arm5e.pose_matrix(eta[k])[:3, :3], atol=1e-12)


@pytest.mark.xdist_group("replay")
def test_replay_web_serves_the_viewer_on_localhost_until_ctrl_c(perturbed, tmp_path):
    """`valvesim replay RESULTS --web --port P` as a user runs it: the URL it prints answers on
    localhost; Ctrl-C ends it (exit 130) and its viewer with it."""
    import os
    import signal
    import subprocess
    import sys
    import time
    run, _, _ = perturbed
    port = _port()
    proc = subprocess.Popen([sys.executable, "-c", "from orchestrator.cli import entry; entry()",
                             "replay", str(run.out), "--out", str(tmp_path / "w.rrd"), "--web",
                             "--port", str(port)], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any("web viewer:" in ln for ln in lines):
            lines.append(proc.stdout.readline())
        url = next(ln for ln in lines if "web viewer:" in ln).split()[3]
        assert url.startswith(f"http://127.0.0.1:{port}/?url=")
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        os.kill(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=30) == 130
        with pytest.raises(OSError):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


def _copy(run, folder):
    shutil.copytree(run.out, folder, ignore=shutil.ignore_patterns(".shared-run-*"))
    return folder


def test_a_mapping_s_wrong_sizes_and_bodies_are_refused_and_leave_no_partial_file(
        tmp_path, shared_run, capsys):
    """From a new user's trial: an arrow of a 6-element vector (once dropped silently with a
    warning), a frame on a body that is no entry, an --out in a missing folder: each one line,
    exit 2, and no .replay.rrd.part left behind."""
    folder = _copy(shared_run("station_keeping"), tmp_path / "sk")
    system = (folder / "system.toml").read_text()
    cases = {'[replay.speed]\nkind = "arrow"\nat = "vehicle"\nvector = "vehicle.nu"\n':
             r"replay\.speed\.vector: vehicle\.nu has 6 elements; allowed: a signal of 3",
             '[replay.f]\nkind = "frame"\npose = "vehicle.eta"\nbody = "nosuch"\n':
             r"replay\.f\.body: 'nosuch' is not an entry of kind body; allowed: vehicle"}
    for extra, message in cases.items():
        (folder / "system.toml").write_text(system + "\n" + extra)
        with pytest.raises(ReplayError, match=message):
            record(folder, tmp_path / "x.rrd")
        assert not list(tmp_path.glob(".*.part")) and not (tmp_path / "x.rrd").exists()
    (folder / "system.toml").write_text(system)
    assert main(["replay", str(folder), "--out", str(tmp_path / "nodir" / "x.rrd"),
                 "--no-open"]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and len(err.strip().splitlines()) == 1


def test_what_is_recorded_only_in_part_or_drawn_without_an_optional_signal_is_said(
        tmp_path, shared_run):
    sk = record(shared_run("station_keeping").out, tmp_path / "sk.rrd")
    assert sk.left_out == {"push": "only vehicle.force_ext[2] of vehicle.force_ext is "
                                   "recorded"}
    folder = _copy(shared_run("grasp_oracle"), tmp_path / "go")
    trace = load_trace(folder)
    assert "panel.handle_angle[1]" not in trace
    go = record(folder, tmp_path / "go.rrd")
    assert any(n.startswith("panel without panel.handle_angle (panel.handle_angle is not "
                            "recorded: the handles drawn at their start angles)")
               for n in go.notes), go.notes


@pytest.mark.xdist_group("replay")
def test_a_port_in_use_is_refused_before_the_viewer_starts(perturbed, tmp_path, capsys):
    import socket
    _, _, replay = perturbed
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ReplayError, match=rf"--port {port}: 127\.0\.0\.1:{port} is in use"):
            serve(replay.path, port=port)
