"""Sweeps (issue 14, local pool part): the sweep file and its runs (grid, random draws,
replicates with common random numbers, content-hashed run ids), the worker pool (a killed
worker costs its run one retry), sweep.csv appended as runs finish and resumed, and
analysis.sweeps (Wilson and bootstrap intervals, the push sweep's physics)."""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from analysis.sweeps import bootstrap_mean, plot, read_sweep, summary, wilson
from orchestrator.errors import ConfigError
from orchestrator.sweep import load_sweep, replicate_seed, run_sweep, runs

TWO_MASS = '''scenario = "two_mass"
seed = 4
replicates = 2
[grid]
"mass1.stiffness" = [8.0, 10.0, 12.0]
"duration" = [{duration}]
[random]
draws = 2
"mass2.mass" = {{ uniform = [0.8, 1.2] }}
'''


def _sweep(tmp_path, duration=2.0, name="s.toml"):
    p = tmp_path / name
    p.write_text(TWO_MASS.format(duration=duration))
    return load_sweep(str(p))


def test_points_are_the_grid_times_the_draws_and_replicates_share_their_seeds(tmp_path):
    sw = _sweep(tmp_path)
    rs = runs(sw)
    assert len(rs) == 3 * 2 * 2  # grid 3 x 1, 2 draws, 2 replicates
    assert sw.varied == ["mass1.stiffness", "duration", "mass2.mass"]
    # common random numbers: replicate r has the same seed at every point, r's differ
    for r in (0, 1):
        assert {x.seed for x in rs if x.replicate == r} == {replicate_seed(4, r)}
    assert replicate_seed(4, 0) != replicate_seed(4, 1)
    draws = sorted({x.values["mass2.mass"] for x in rs})
    assert len(draws) == 2 and all(0.8 <= d <= 1.2 for d in draws)
    assert len({x.run_id for x in rs}) == len(rs)
    # the ids are the content's: the same sweep elsewhere (another folder) gives the same ids
    other = tmp_path / "elsewhere"
    other.mkdir()
    assert [x.run_id for x in runs(_sweep(other))] == [x.run_id for x in rs]
    assert [x.run_id for x in runs(_sweep(other, duration=3.0))] != [x.run_id for x in rs]


def test_a_sweep_may_vary_the_seed_itself_each_draw_its_own_noise(tmp_path):
    """The issue's "seed" varied: a grid of seeds runs each exactly (replicate 0) and derives
    its replicates from it; a Monte Carlo's { integers = [...] } seed gives each draw its own
    seed, beside the other draws; the seed is not among the --set values twice; a bad seed
    is refused."""
    p = tmp_path / "seeds.toml"
    p.write_text('scenario = "two_mass"\nreplicates = 2\n[grid]\n"seed" = [7, 11]\n')
    rs = runs(load_sweep(str(p)))
    assert [(x.values["seed"], x.replicate, x.seed) for x in rs] == [
        (7, 0, 7), (7, 1, replicate_seed(7, 1)), (11, 0, 11), (11, 1, replicate_seed(11, 1))]
    assert all(sum(t.startswith("seed=") for t in x.sets) == 1 for x in rs)
    p.write_text('scenario = "two_mass"\n[random]\ndraws = 50\n'
                 '"seed" = { integers = [0, 1000000] }\n"mass2.mass" = { uniform = [0.8, 1.2] }\n')
    rs = runs(load_sweep(str(p)))
    seeds = [x.seed for x in rs]
    assert len(set(seeds)) == 50 and all(0 <= v < 1000000 and type(v) is int for v in seeds)
    assert len({x.values["mass2.mass"] for x in rs}) == 50
    for bad in ('[grid]\n"seed" = [-1, 2]\n', '[grid]\n"seed" = [1.5]\n',
                '[random]\ndraws = 2\n"seed" = { integers = [-5, 3] }\n',
                '[random]\ndraws = 2\n"seed" = { uniform = [0, 3] }\n'):
        p.write_text('scenario = "two_mass"\n' + bad)
        with pytest.raises(ConfigError, match="seed: a seed is an integer >= 0"):
            load_sweep(str(p))
    p.write_text('scenario = "two_mass"\n[random]\ndraws = 2\n"x.y" = { integers = [3, 3] }\n')
    with pytest.raises(ConfigError, match="is not a distribution"):
        load_sweep(str(p))


def test_a_varied_seed_is_one_column_of_the_table_holding_each_run_s_seed(tmp_path):
    """A sweep that varies `seed` once wrote two columns named seed (pandas renamed one,
    csv.DictReader kept one): the table has one, and it holds the seed each run ran with
    (its replicate's, derived from the point's)."""
    import csv
    p = tmp_path / "seeds.toml"
    p.write_text('scenario = "two_mass"\nreplicates = 2\n[grid]\n"seed" = [7, 11]\n'
                 '"duration" = [0.05]\n')
    sw = load_sweep(str(p))
    assert run_sweep(sw, tmp_path / "out", workers=1)["failed"] == 0
    with open(tmp_path / "out" / "sweep.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header.count("seed") == 1 and len(header) == len(set(header)), header
    rows = read_sweep(tmp_path / "out")
    assert sorted(int(r["seed"]) for r in rows) == sorted(x.seed for x in runs(sw))
    for r in rows:
        m = json.loads((tmp_path / "out" / "runs" / r["run_id"] / "metrics.json").read_text())
        assert m["seed"] == int(r["seed"])


def test_a_bad_sweep_file_is_refused_with_every_problem_at_once(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('scenario = "two_mass"\nreplicates = 0\nextra = 1\n[grid]\n'
                 '"mass1.stiffness" = []\n[random]\n"mass2.mass" = { triangle = [0, 1] }\n')
    with pytest.raises(ConfigError) as e:
        load_sweep(str(p))
    text = str(e.value)
    for said in ("replicates: 0 is not an integer >= 1", "extra: unknown key",
                 "grid.mass1.stiffness: [] is not a non-empty array",
                 "random.draws: missing", "random.mass2.mass: {'triangle': [0, 1]} is not a "
                 "distribution"):
        assert said in text, (said, text)
    p.write_text('scenario = "two_mass"\n[grid]\n"mass1.nosuch" = [1.0, 2.0]\n')
    with pytest.raises(ConfigError, match="unit 'mass1' has no variable 'nosuch'"):
        load_sweep(str(p))
    p.write_text('scenario = "two_mass"\n[grid]\n"events.kick.value" = [1.0]\n')
    with pytest.raises(ConfigError, match="no event named 'kick'"):
        load_sweep(str(p))
    with pytest.raises(ConfigError, match="no sweep 'nosuch'; allowed: .*push_magnitude"):
        load_sweep("nosuch")


def _rows_by_id(out):
    return {r["run_id"]: {k: v for k, v in r.items() if k not in ("wall_time_s", "attempts")}
            for r in read_sweep(out)}


def test_a_sweep_interrupted_halfway_resumes_to_the_same_table(tmp_path):
    """The table of a sweep cut after half its runs (the other half's rows never written)
    and run again equals the uninterrupted one's, order and wall times aside; the second run
    only runs the missing half."""
    sw = _sweep(tmp_path)
    whole = tmp_path / "whole"
    c = run_sweep(sw, whole, workers=2)
    assert c["done"] == 12 and c["failed"] == 0
    assert all(r["status"] == "completed" for r in read_sweep(whole))
    cut = tmp_path / "cut"
    run_sweep(sw, cut, workers=2)
    lines = (cut / "sweep.csv").read_text().splitlines(keepends=True)
    (cut / "sweep.csv").write_text("".join(lines[:7]))  # the header and 6 rows survive
    c = run_sweep(sw, cut, workers=2)
    assert c["skipped"] == 6 and c["done"] == 6
    assert _rows_by_id(cut) == _rows_by_id(whole)
    assert run_sweep(sw, cut, workers=2)["done"] == 0  # all done: nothing runs
    assert (cut / "runs" / read_sweep(cut)[0]["run_id"] / "metrics.json").is_file()


def _killing(count: int, out: Path, sweep):
    """sweep() while ``count`` worker processes are SIGKILLed mid-run: each once a run of
    ``out`` is under way (its trace past its header; progress decides, not a delay after the
    worker appears, which on a loaded machine could fall while it is still starting); returns
    (its result, the pids killed)."""
    stop = threading.Event()
    killed = []
    t = threading.Thread(target=lambda: killed.extend(_kill_runners_of_growing_runs(
        out / "runs", count, stop)))
    t.start()
    try:
        return sweep(), killed
    finally:
        stop.set()
        t.join()


def test_a_worker_killed_mid_run_costs_that_run_one_retry(tmp_path):
    sw = _sweep(tmp_path, duration=20.0)
    c, killed = _killing(1, tmp_path / "out", lambda: run_sweep(sw, tmp_path / "out", workers=2))
    rows = read_sweep(tmp_path / "out")
    bad = [(r["status"], r["failure"]) for r in rows if r["status"] != "completed"]
    assert killed and c["retried"] >= 1 and c["failed"] == 0 and c["done"] == 12, bad
    assert all(r["status"] == "completed" for r in rows)
    assert max(r["attempts"] for r in rows) == 2.0


def test_wilson_at_none_and_all_holds_the_rate_between_its_bounds():
    for n in (1, 7, 50, 200, 1000):
        p, lo, hi = wilson(0, n)
        assert p == 0.0 == lo < hi
        p, lo, hi = wilson(n, n)
        assert lo < hi == p == 1.0
        for k in range(0, n + 1, max(1, n // 7)):
            p, lo, hi = wilson(k, n)
            assert 0.0 <= lo <= p <= hi <= 1.0


def test_wilson_and_bootstrap_intervals():
    p, lo, hi = wilson(5, 10)
    assert p == 0.5 and lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634,
                                                                                      abs=1e-4)
    assert wilson(0, 20)[1] == 0.0 and wilson(20, 20)[2] == 1.0
    x = np.random.default_rng(1).normal(3.0, 1.0, 400)
    m, lo, hi = bootstrap_mean(x)
    assert lo < m < hi and hi - lo == pytest.approx(2 * 1.96 / 20, rel=0.15)  # ~ 2 z sd/sqrt(n)
    assert bootstrap_mean(x) == bootstrap_mean(x)  # seeded


def test_the_push_sweep_deviation_grows_with_the_push(tmp_path):
    """push_magnitude: station keeping pushed 0 to 150 N: the peak deviation grows with the
    force, in proportion while the thrusters have room (a linear loop), faster once the sway
    thruster saturates."""
    sw = load_sweep("push_magnitude")
    out = tmp_path / "push"
    c = run_sweep(sw, out, workers=2)
    assert c["failed"] == 0
    rows = read_sweep(out)
    s = summary(rows, "events.push.value", "max_deviation_m")
    f = np.array([r["events.push.value"] for r in s])
    dev = np.array([r["max_deviation_m"] for r in s])
    print("push (N) -> peak deviation (mm): " + ", ".join(
        f"{a:.0f}: {1000 * b:.1f}" for a, b in zip(f, dev)))
    assert np.all(np.diff(dev) > 0)
    # up to 100 N the loop is linear: the deviation (beyond the current's 2 mm) in
    # proportion to the push; beyond, the sway thruster (153.8 N, some of it holding against
    # the current) saturates and the deviation outgrows the line
    lin = (f > 0) & (f <= 100)
    k = np.polyfit(f[lin], dev[lin] - dev[0], 1)
    np.testing.assert_allclose(dev[lin] - dev[0], np.polyval(k, f[lin]), rtol=0.03)
    assert np.all(dev[f > 100] > 1.2 * (dev[0] + np.polyval(k, f[f > 100])))
    # every run ended well; with no success metric here, the summary has no rate (it once
    # read 100 % for any ended run)
    from orchestrator.results import finished
    assert all(finished(r["status"]) for r in rows) and "rate" not in s[0]
    fig = plot(rows, "events.push.value", "max_deviation_m")
    fig.savefig(tmp_path / "push.png")
    import matplotlib.pyplot as plt
    plt.close(fig)
    assert (tmp_path / "push.png").stat().st_size > 1000


def test_a_run_cut_short_right_after_claiming_its_folder_is_run_again_cleanly(tmp_path):
    """A worker killed just after its run claimed runs/ID (only the claim there, not yet a
    results folder) must not make the retry fail: the sweep owns runs/ and starts it afresh."""
    sw = _sweep(tmp_path)
    out = tmp_path / "out"
    first = runs(sw)[0]
    (out / "runs" / first.run_id).mkdir(parents=True)
    (out / "runs" / first.run_id / ".valvesim-run").write_text("999999999 0\n")
    c = run_sweep(sw, out, workers=1)
    assert c["failed"] == 0 and c["done"] == 12


def test_a_run_that_kills_its_worker_twice_is_a_failed_row_and_the_sweep_ends(tmp_path):
    """One run, one worker, each worker it is given killed: after its second worker dies the
    run is recorded as failed (attempts 2) and the sweep returns."""
    p = tmp_path / "one.toml"
    p.write_text('scenario = "two_mass"\n[grid]\n"duration" = [30.0]\n')
    sw = load_sweep(str(p))
    c, killed = _killing(2, tmp_path / "out", lambda: run_sweep(sw, tmp_path / "out", workers=1))
    rows = read_sweep(tmp_path / "out")
    assert len(killed) == 2 and c["failed"] == 1 and c["retried"] == 1
    assert len(rows) == 1 and rows[0]["status"] == "failed" and rows[0]["attempts"] == 2.0
    assert "its worker died 2 times" in rows[0]["failure"]


def test_the_grasp_push_sweep_grasps_at_every_push_and_takes_longer_the_harder_it_is(tmp_path):
    """grasp_push_magnitude (grasp_oracle_pushed, 0 to 1000 N for 1 s mid-approach): the skill
    absorbs every push (success 1, within 1 cm), and the grasp comes later the harder the
    push, as the vehicle has further to come back."""
    sw = load_sweep("grasp_push_magnitude")
    out = tmp_path / "grasp"
    assert run_sweep(sw, out, workers=2)["failed"] == 0
    rows = read_sweep(out)
    s = summary(rows, "events.push.value", "time_to_grasp_s")
    assert all(r["rate"] == 1.0 and r["rate_low"] > 0.2 for r in s)  # Wilson, 1 run each
    assert all(r["final_position_error_m"] <= 0.01 for r in rows)
    t = [r["time_to_grasp_s"] for r in s]
    print("push (N) -> grasp at (s): " + ", ".join(
        f"{r['events.push.value']:.0f}: {r['time_to_grasp_s']:.1f}" for r in s))
    assert all(b >= a for a, b in zip(t, t[1:])) and t[-1] > t[0] + 10.0


@pytest.mark.slow
def test_one_worker_runs_200_runs_without_growing(tmp_path):
    """The stress test: one worker, 200 runs of a 1 s g500 scenario (surge_step cut to 1 s,
    each its own seed): no failure, and the worker's memory after 200 runs within 20 MB of
    its memory after 50 (valvesim bench sweep runs 1000)."""
    p = tmp_path / "stress.toml"
    p.write_text('scenario = "surge_step"\nreplicates = 200\n[grid]\n"duration" = [1.0]\n')
    c = run_sweep(load_sweep(str(p)), tmp_path / "out", workers=1)
    assert c["failed"] == 0 and c["done"] == 200
    pids = {pid for pid, _ in c["rss_kb"]}
    rss = [kb for _, kb in c["rss_kb"]]
    print(f"worker memory: {rss[49] / 1024:.1f} MB after 50 runs, {rss[-1] / 1024:.1f} MB "
          "after 200")
    assert len(pids) == 1 and rss[-1] - rss[49] <= 20 * 1024


def _can_hide_folders() -> bool:
    """Whether this machine lets a process see a folder of ours as empty (a mount namespace of
    its own with a tmpfs over it: root, or user namespaces)."""
    try:
        return subprocess.run(["unshare", "--mount", "--propagation", "private", "sh", "-c",
                               "mount -t tmpfs none /mnt"], capture_output=True,
                              timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


@dataclass
class Cluster:
    address: str
    worker_dirs: list  # each worker's own working and local directory
    isolated: bool     # the workers cannot see the test's folder (tmp_path)


@pytest.fixture
def dask_cluster(tmp_path, tmp_path_factory):
    """A real `dask scheduler` and two `dask worker` processes (one thread each, a nanny each,
    allowed-failures 1) on localhost. Each worker starts in a temporary folder of its own (its
    working and local directory), and where the machine allows it in a mount namespace where
    the test's folder (tmp_path, where the client writes) is an empty tmpfs: the workers share
    no folder with the client. Each process leads its own process group (a nanny and the
    worker it restarts), ended together: SIGTERM, then SIGKILL for what is left after one
    short deadline."""
    import socket
    import sys
    pytest.importorskip("distributed")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    dask = str(Path(sys.executable).with_name("dask"))
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="1")
    isolated = _can_hide_folders()

    def start(*args, cwd=None, hide=None):
        cmd = [dask, *args, "--no-dashboard"]
        if hide is not None:
            cmd = ["unshare", "--mount", "--propagation", "private", "sh", "-c",
                   'mount -t tmpfs none "$0" && exec "$@"', str(hide), *cmd]
        return subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)

    address = f"tcp://127.0.0.1:{port}"
    procs = [start("scheduler", "--host", "127.0.0.1", "--port", str(port))]
    dirs = [tmp_path_factory.mktemp("worker") for _ in range(2)]
    try:
        procs += [start("worker", address, "--nthreads", "1", "--local-directory", str(d),
                        cwd=d, hide=tmp_path if isolated else None) for d in dirs]
        from distributed import Client
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield Cluster(address, dirs, isolated)
    finally:
        _end_groups(procs, deadline=5.0)


def _end_groups(procs, deadline: float) -> None:
    """SIGTERM each process's group; SIGKILL the groups still there after ``deadline`` s."""
    for p in procs:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGTERM)
    end = time.monotonic() + deadline
    for p in procs:
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=max(0.0, end - time.monotonic()))
    for p in procs:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
        p.wait()


def _runs_under_way(runs_dir: Path | None, worker_dirs=()) -> list:
    """The run folders a sweep has under way: in its own runs/ (the local pool's), or in the
    Dask workers' local directories (each run in a temporary folder there, returned whole)."""
    found = sorted(runs_dir.glob("*")) if runs_dir is not None and runs_dir.is_dir() else []
    for d in worker_dirs:
        found += sorted(Path(d).glob("**/valvesim-run-*/run"))
    return found


def _kill_runners_of_growing_runs(runs_dir: Path | None, times: int, stop,
                                  worker_dirs=()) -> list:
    """SIGKILL the process running a run, ``times`` times: each time a run's trace has grown
    past its header (the run is under way: its first rows are written) while its metrics say
    it is running, the process its claim (.valvesim-run) names is killed, once per process.
    Progress decides when, not a sleep. Returns the pids killed."""
    killed = []
    deadline = time.monotonic() + 180
    while len(killed) < times and not stop.is_set() and time.monotonic() < deadline:
        for run in _runs_under_way(runs_dir, worker_dirs):
            try:
                pid = int((run / ".valvesim-run").read_text().split()[0])
                running = json.loads((run / "metrics.json").read_text())["status"] == \
                    "running"
                rows = (run / "trace.csv").read_bytes().count(b"\n")
            except (OSError, ValueError, IndexError, KeyError):
                continue
            if running and rows > 1 and pid not in killed and len(killed) < times:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
        time.sleep(0.02)
    return killed


def _folder_files(folder: Path) -> dict:
    """A run folder's files and their bytes, what differs between two runs of one content left
    out: the claim (a pid and a time) and the metrics' wall-clock figures."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if not p.is_file() or p.name == ".valvesim-run":
            continue
        data = p.read_bytes()
        if p.name == "metrics.json":
            m = json.loads(data)
            data = {k: v for k, v in m.items()
                    if not k.endswith("wall_time_s") and k not in ("real_time_factor",
                                                                  "process_startup_s")}
        out[p.relative_to(folder).as_posix()] = data
    return out


def test_a_sweep_on_dask_workers_that_share_no_disk_gives_the_pool_s_table_and_folders(
        tmp_path, dask_cluster):
    """On a real scheduler and two workers that cannot see the client's folder (each in a
    temporary folder of its own, the client's hidden from them where the machine allows),
    the sweep's rows equal the local pool's (run ids, values, seeds, statuses and metrics),
    order and wall times aside, and so does every run folder, file by file, byte for byte
    (the claim and the wall-clock figures aside); run again, nothing runs."""
    cluster = dask_cluster
    sw = _sweep(tmp_path)
    c = run_sweep(sw, tmp_path / "dask", scheduler=cluster.address)
    assert c["done"] == 12 and c["failed"] == 0
    run_sweep(sw, tmp_path / "pool", workers=2)
    assert _rows_by_id(tmp_path / "dask") == _rows_by_id(tmp_path / "pool")
    for r in read_sweep(tmp_path / "pool"):
        got = _folder_files(tmp_path / "dask" / "runs" / r["run_id"])
        assert got == _folder_files(tmp_path / "pool" / "runs" / r["run_id"])
        assert {"trace.csv", "metrics.json", "log.txt", "scenario.toml"} <= set(got)
    assert not list((tmp_path / "dask" / "runs").glob(".*.part"))
    # the runs ran in the workers' own folders, not in the client's
    assert all(Path(d).is_dir() for d in cluster.worker_dirs)
    assert run_sweep(sw, tmp_path / "dask", scheduler=cluster.address)["done"] == 0
    # the same sweep again into another folder, on the same scheduler: its attempts its own
    c = run_sweep(sw, tmp_path / "again", scheduler=cluster.address)
    assert c["retried"] == 0 and all(r["attempts"] == 1 for r in read_sweep(tmp_path / "again"))


def test_a_user_s_scenario_goes_to_workers_that_cannot_see_it_as_its_folder(
        tmp_path, dask_cluster):
    """A scenario of the user's (a file extending two_mass, beside a system of its own that
    names the built-in FMUs) in a folder the workers cannot see: its folder goes to them, and
    every run folder equals the local pool's byte for byte, its log naming the user's files;
    a folder of results beside it is not sent."""
    cluster = dask_cluster
    if not cluster.isolated:
        pytest.skip("this machine cannot hide a folder from a process (no mount namespace)")
    mine = tmp_path / "mine"
    (mine / "systems").mkdir(parents=True)
    (mine / "systems" / "pair.toml").write_text(
        (Path(__file__).parents[1] / "orchestrator" / "systems" / "two_mass.toml").read_text())
    (mine / "scn.toml").write_text('extends = "two_mass"\nsystem = "systems/pair.toml"\n'
                                   'duration = 1.0\n')
    (mine / "old_results").mkdir()
    (mine / "old_results" / "metrics.json").write_text("{}")
    (mine / "s.toml").write_text('scenario = "scn.toml"\nreplicates = 3\n[grid]\n'
                                 '"mass1.stiffness" = [8.0, 12.0]\n')
    from orchestrator.sweep import scenario_bundle
    assert sorted(scenario_bundle(mine / "scn.toml")["files"]) == \
        ["s.toml", "scn.toml", "systems/pair.toml"]
    sw = load_sweep(str(mine / "s.toml"))
    c = run_sweep(sw, tmp_path / "dask", scheduler=cluster.address)
    assert c["done"] == 6 and c["failed"] == 0, read_sweep(tmp_path / "dask")
    run_sweep(sw, tmp_path / "pool", workers=2)
    assert _rows_by_id(tmp_path / "dask") == _rows_by_id(tmp_path / "pool")
    for r in read_sweep(tmp_path / "pool"):
        got = _folder_files(tmp_path / "dask" / "runs" / r["run_id"])
        assert got == _folder_files(tmp_path / "pool" / "runs" / r["run_id"])
        assert str(mine / "systems" / "pair.toml").encode() in got["log.txt"]


def test_a_user_s_scenario_naming_a_file_outside_its_folder_is_refused_before_the_cluster(
        tmp_path):
    """Its folder is what the workers get: a system named by ../ is refused before any
    cluster is met, naming the user's own path, not the temporary folder's."""
    pytest.importorskip("distributed")
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "pair.toml").write_text(
        (Path(__file__).parents[1] / "orchestrator" / "systems" / "two_mass.toml").read_text())
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "scn.toml").write_text('extends = "two_mass"\nsystem = "../shared/pair.toml"\n')
    (mine / "s.toml").write_text('scenario = "scn.toml"\n[grid]\n"duration" = [1.0]\n')
    with pytest.raises(ConfigError) as e:
        run_sweep(load_sweep(str(mine / "s.toml")), tmp_path / "out",
                  scheduler="tcp://127.0.0.1:9")
    text = str(e.value)
    assert "cannot be loaded from its folder alone" in text and str(mine / "scn.toml") in text
    assert "valvesim-bundle-" not in text


def _dask_sweep_killing(sw, out, cluster, times):
    """run_sweep on the Dask cluster while the workers running its runs are killed as above:
    (counts, pids killed)."""
    stop = threading.Event()
    killed = []
    t = threading.Thread(target=lambda: killed.extend(_kill_runners_of_growing_runs(
        None, times, stop, cluster.worker_dirs)))
    t.start()
    try:
        return run_sweep(sw, out, scheduler=cluster.address), killed
    finally:
        stop.set()
        t.join()


def test_on_dask_a_killed_worker_costs_its_run_one_retry_and_two_a_failed_row(
        tmp_path, dask_cluster):
    """On the Dask cluster: the worker running one of four runs (about 3 s each) SIGKILLed
    once that run's trace has grown, the run is run again on another worker (attempts 2)
    and every row completes; a single long run whose worker is killed each time its trace
    has grown is, after the second death, a failed row (KilledWorker, allowed-failures 1),
    and the sweep returns."""
    cluster = dask_cluster
    p = tmp_path / "four.toml"
    p.write_text('scenario = "two_mass"\nreplicates = 2\n[grid]\n'
                 '"mass1.stiffness" = [8.0, 12.0]\n"duration" = [100.0]\n')
    sw = load_sweep(str(p))
    c, killed = _dask_sweep_killing(sw, tmp_path / "out", cluster, 1)
    rows = read_sweep(tmp_path / "out")
    assert len(killed) == 1 and c["failed"] == 0 and c["done"] == 4, c
    assert all(r["status"] == "completed" for r in rows)
    assert sum(r["attempts"] == 2.0 for r in rows) == 1 and c["retried"] == 1

    p = tmp_path / "one.toml"
    p.write_text('scenario = "two_mass"\n[grid]\n"duration" = [600.0]\n')
    one = load_sweep(str(p))
    c, killed = _dask_sweep_killing(one, tmp_path / "one", cluster, 2)
    rows = read_sweep(tmp_path / "one")
    assert len(killed) == 2 and len(set(killed)) == 2, killed
    assert c["failed"] == 1 and len(rows) == 1 and rows[0]["status"] == "failed", rows
    assert "KilledWorker" in rows[0]["failure"] and rows[0]["attempts"] == 2.0


def test_ctrl_c_halfway_then_again_runs_only_the_rest_to_the_same_table(tmp_path):
    """`valvesim sweep` interrupted with Ctrl-C (SIGINT) once half its rows are written exits
    130 keeping them; started again it runs only the rest, and its table equals an
    uninterrupted sweep's, order and wall times aside."""
    import sys
    p = tmp_path / "s.toml"
    p.write_text(TWO_MASS.format(duration=6.0))
    cli = [sys.executable, "-m", "orchestrator.cli", "sweep", str(p), "--workers", "2",
           "--quiet", "--out"]
    out = tmp_path / "cut"
    proc = subprocess.Popen(cli + [str(out)])
    for _ in range(1200):
        if (out / "sweep.csv").is_file() and \
                len((out / "sweep.csv").read_text().splitlines()) >= 7:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    kept = len(read_sweep(out))
    assert 6 <= kept < 12
    again = subprocess.run(cli + [str(out)], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0
    whole = tmp_path / "whole"
    run_sweep(load_sweep(str(p)), whole, workers=2)
    assert _rows_by_id(out) == _rows_by_id(whole) and len(read_sweep(out)) == 12


@pytest.mark.parametrize("rows_before_kill", [0, 5, 10])
def test_a_sweep_killed_at_any_point_resumes_to_the_same_table(tmp_path, rows_before_kill):
    """`valvesim sweep` SIGKILLed (no handler runs) once it has written 0, 5 or 10 of its 12
    rows (at 10 the last two runs are under way on the two workers; at 11 the twelfth, started
    with the eleventh, may end before the kill lands): its workers die with it (none goes on
    writing a run), and the sweep run again runs only what has no row, to the uninterrupted
    table and a complete folder for every row."""
    import sys
    p = tmp_path / "s.toml"
    p.write_text(TWO_MASS.format(duration=3.0))
    out = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "sweep", str(p),
                             "--workers", "2", "--quiet", "--out", str(out)])
    workers = []
    for _ in range(2400):
        lines = (out / "sweep.csv").read_text().count("\n") if (out / "sweep.csv").is_file() \
            else 0
        workers = _children(proc.pid)
        if lines >= rows_before_kill + 1 and (rows_before_kill or _runs_started(out)):
            break
        time.sleep(0.025)
    proc.kill()
    proc.wait(timeout=30)
    deadline = time.monotonic() + 30
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert workers and not any(_alive(w) for w in workers), "a worker outlived its sweep"
    kept = len(read_sweep(out)) if (out / "sweep.csv").is_file() else 0
    assert rows_before_kill <= kept < 12
    c = run_sweep(load_sweep(str(p)), out, workers=2)
    assert c["skipped"] == kept and c["done"] == 12 - kept
    whole = tmp_path / "whole"
    run_sweep(load_sweep(str(p)), whole, workers=2)
    assert _rows_by_id(out) == _rows_by_id(whole) and len(read_sweep(out)) == 12
    for r in read_sweep(out):
        assert json.loads((out / "runs" / r["run_id"] / "metrics.json").read_text())[
            "status"] == "completed"


def test_a_sweep_s_workers_die_with_it_mid_run(tmp_path):
    """The sweep SIGKILLed while its worker is in the middle of a long run (about 20 s): the
    worker is gone within 2 s (Linux: PR_SET_PDEATHSIG), not at its run's end, where it would
    write the folder that the sweep, started again, is writing afresh."""
    import sys
    p = tmp_path / "long.toml"
    p.write_text('scenario = "two_mass"\n[grid]\n"duration" = [600.0]\n')
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "sweep", str(p),
                             "--workers", "1", "--quiet", "--out", str(out)])
    try:
        for _ in range(2400):
            if any(f.stat().st_size > 2000 for f in (out / "runs").glob("*/trace.csv")) \
                    if (out / "runs").is_dir() else False:
                break
            time.sleep(0.025)
        workers = _children(proc.pid)
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert workers
    deadline = time.monotonic() + 2.0
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.02)
    alive = [w for w in workers if _alive(w)]
    for w in alive:
        with contextlib.suppress(ProcessLookupError):
            os.kill(w, signal.SIGKILL)
    assert not alive, "a worker outlived its sweep"


def _children(pid: int) -> list:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def _runs_started(out: Path) -> bool:
    return any((out / "runs").glob("*/trace.csv")) if (out / "runs").is_dir() else False


def test_a_row_cut_short_is_dropped_and_its_run_run_again(tmp_path):
    """A table whose last line was cut mid-row (a kill as the row was written, a full disk):
    the sweep run again drops that line and runs its run, to the whole table."""
    sw = _sweep(tmp_path)
    whole = tmp_path / "whole"
    run_sweep(sw, whole, workers=2)
    cut = tmp_path / "cut"
    run_sweep(sw, cut, workers=2)
    text = (cut / "sweep.csv").read_text()
    last = text.rstrip("\n").rsplit("\n", 1)[1]
    (cut / "sweep.csv").write_text(text[:len(text) - len(last) - 1] + last[:len(last) // 2])
    c = run_sweep(sw, cut, workers=2)
    assert c["skipped"] == 11 and c["done"] == 1
    assert _rows_by_id(cut) == _rows_by_id(whole)
    assert (cut / "sweep.csv").read_text().endswith("\n")


def test_a_folder_of_another_sweep_and_a_scheduler_that_is_not_there_are_clear_errors(
        tmp_path, monkeypatch):
    """A folder whose sweep.csv has another sweep's columns is refused, naming the file; a
    --scheduler address where no Dask scheduler answers is refused naming it (after trying
    it for SCHEDULER_TIMEOUT_S, 1 s here); neither runs."""
    from orchestrator import sweep
    monkeypatch.setattr(sweep, "SCHEDULER_TIMEOUT_S", 1.0)
    out = tmp_path / "out"
    out.mkdir()
    (out / "sweep.csv").write_text("run_id,other,status\n")
    with pytest.raises(ConfigError) as e:
        run_sweep(_sweep(tmp_path), out, workers=1)
    text = str(e.value)
    assert text.startswith("1 problem found") and "sweep.csv: its columns are another " \
        "sweep's (run_id,other,status); allowed: the same sweep's folder" in text, text
    pytest.importorskip("distributed")
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ConfigError) as e:
        run_sweep(_sweep(tmp_path), tmp_path / "d", scheduler=f"tcp://127.0.0.1:{port}")
    assert f"--scheduler tcp://127.0.0.1:{port}: no Dask scheduler answers there" in \
        str(e.value) and "allowed: tcp://HOST:PORT" in str(e.value)
    assert not (tmp_path / "d" / "runs").exists() or not any((tmp_path / "d" / "runs").iterdir())
    for bad in ("foo", "Local", "http://127.0.0.1:8786"):  # not an address: said so, no trace
        with pytest.raises(ConfigError) as e:
            run_sweep(_sweep(tmp_path), tmp_path / "d", scheduler=bad)
        assert f"--scheduler {bad}: not a Dask scheduler's address" in str(e.value)


def test_run_batch_runs_any_list_of_runs_on_the_pool_and_answers_in_their_order(tmp_path):
    """orchestrator.sweep.run_batch: runs of different scenarios and overrides on two workers,
    each answered in the list's order with its status and metrics; a bad override is that
    run's "invalid" status (the others run); the results folders are where the jobs say."""
    from orchestrator.sweep import run_batch
    jobs = [("two_mass", ["duration=0.7"], tmp_path / "a"),
            ("surge_step", ["duration=0.3"], tmp_path / "b"),
            ("two_mass", ["mass1.nosuch=1.0"], tmp_path / "c"),
            ("two_mass", ["duration=0.2", "seed=3"], tmp_path / "d")]
    out = run_batch(jobs, workers=2)
    assert [s for s, _ in out] == ["completed", "completed", "invalid", "completed"]
    assert [m.get("sim_time_s") for _, m in out] == [pytest.approx(0.7), pytest.approx(0.3),
                                                     None, pytest.approx(0.2)]
    assert "nosuch" in out[2][1]["failure"] and out[3][1]["seed"] == 3
    assert all((j[2] / "trace.csv").is_file() for j in (jobs[0], jobs[1], jobs[3]))
    assert run_batch([]) == []


def test_run_batch_refuses_folders_in_use_and_a_script_without_its_main_guard(tmp_path):
    """run_batch never overwrites: a job's folder that holds anything, or two jobs sharing a
    folder, are refused before anything runs (the file stays). A script calling it at import
    time (no `if __name__ == "__main__":`) gets one clear WorkerStartError, not failed runs."""
    import sys
    from orchestrator.sweep import run_batch
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.txt").write_text("keep me")
    with pytest.raises(ConfigError) as e:
        run_batch([("two_mass", [], tmp_path / "mine"), ("two_mass", [], tmp_path / "x"),
                   ("two_mass", [], tmp_path / "x")])
    text = str(e.value)
    assert "jobs[0]: out:" in text and "exists and is not an empty folder" in text, text
    assert "jobs[2]: out:" in text and "is another job's folder too" in text, text
    assert (tmp_path / "mine" / "thesis.txt").read_text() == "keep me"
    assert not (tmp_path / "x").exists()
    script = tmp_path / "unguarded.py"
    script.write_text("from orchestrator.sweep import run_batch\n"
                      f"run_batch([('two_mass', ['duration=0.1'], {str(tmp_path / 'r')!r})])\n")
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       timeout=120, cwd=Path(__file__).resolve().parent.parent)
    assert r.returncode == 1 and "WorkerStartError: a sweep worker process exited" in r.stderr
    assert 'if __name__ == "__main__":' in r.stderr.splitlines()[-1]


def _table(path, header, rows):
    path.mkdir(parents=True, exist_ok=True)
    (path / "sweep.csv").write_text(",".join(header) + "\n" + "".join(
        ",".join(str(x) for x in r) + "\n" for r in rows))
    return path


def test_success_comes_from_the_metrics_the_scenario_defines_or_the_tool_refuses(
        tmp_path, capsys):
    """A valve_turn sweep has no `success` column: its success is turned and complete (once
    every ended run read as a success there); a table with neither is refused, by the API
    and by `python -m analysis.sweeps` (on stderr), never a rate of 100 %."""
    from analysis.sweeps import SweepError, main, success_metrics, success_of
    turn = read_sweep(_table(tmp_path / "turn", ["run_id", "x", "status", "turned", "complete"],
                             [("a", 1, "stopped", 1.0, 1.0), ("b", 1, "stopped", 1.0, 0.0),
                              ("c", 2, "stopped", 0.0, 0.0), ("d", 2, "failed: x", "", "")]))
    assert success_metrics(turn) == ("turned", "complete")
    s = summary(turn, "x")
    assert [(r["x"], r["successes"], r["runs"]) for r in s] == [(1, 1, 2), (2, 0, 2)]
    plain = read_sweep(_table(tmp_path / "plain", ["run_id", "x", "status", "peak"],
                              [("a", 1, "completed", 0.5), ("b", 2, "completed", 0.7)]))
    with pytest.raises(SweepError, match="the table has no success metric"):
        summary(plain, "x")
    with pytest.raises(SweepError, match="no column 'success'"):
        success_of(plain[0])
    assert [r["peak"] for r in summary(plain, "x", "peak")] == [0.5, 0.7]  # a mean needs none
    assert "successes" not in summary(plain, "x", "peak")[0]
    out = tmp_path / "f.png"
    assert main([str(tmp_path / "plain"), "--by", "x", "--out", str(out)]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "no success metric" in cap.err and not out.exists()
    assert main([str(tmp_path / "plain"), "--by", "x", "--success", "peak",
                 "--out", str(out)]) == 0 and out.is_file()
    assert main([str(tmp_path / "nowhere"), "--by", "x", "--out", str(tmp_path / "g.png")]) \
        == 2
    assert "cannot read its sweep.csv" in capsys.readouterr().err


def test_the_monte_carlo_report_refuses_a_sweep_that_is_not_a_grasp_sweep(tmp_path, capsys):
    from analysis.experiments import main, monte_carlo
    from analysis.sweeps import SweepError
    folder = _table(tmp_path / "two_mass_sweep", ["run_id", "x", "status", "peak"],
                    [("a", 1, "completed", 0.5)])
    with pytest.raises(SweepError, match="not a grasp sweep: its table has no success, "
                       "final_position_error_m, final_roll_error_deg"):
        monte_carlo(folder)
    assert main([str(folder)]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "not a grasp sweep" in cap.err
    grasp = _table(tmp_path / "my_grasps", ["run_id", "status", "success",
                                             "final_position_error_m", "final_roll_error_deg"],
                   [("a", "stopped", 1.0, 0.002, 0.3), ("b", "stopped", 1.0, 0.004, 0.5)])
    assert main([str(grasp)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("my_grasps:") and "success: 2 of 2" in text
    assert "valve_grasp_perturbed" not in text
    from analysis.experiments import plot_monte_carlo
    fig = plot_monte_carlo(monte_carlo(grasp))  # no failures: the counts' axis from 0, said
    assert fig.axes[2].get_xlim()[0] == 0 and fig.axes[2].get_xlim()[1] >= 1
    assert any(t.get_text() == "no failures" for t in fig.axes[2].texts)
    assert fig._suptitle.get_text().startswith("my_grasps, new start poses: 2 of 2 succeed")


def test_a_sweep_figure_names_its_world_and_claims_no_interval_over_one_run(tmp_path):
    """A geometric-mode sweep's figure says so in its title (success_vs_push once did not);
    one run a point has no bootstrap interval (grasp_push_magnitude once claimed one)."""
    from analysis.sweeps import world_note
    folder = _table(tmp_path / "sw", ["run_id", "x", "status", "success", "t"],
                    [("a", 1, "stopped", 1.0, 3.0), ("b", 2, "stopped", 1.0, 4.0)])
    for rid in ("a", "b"):
        (folder / "runs" / rid).mkdir(parents=True)
        (folder / "runs" / rid / "metrics.json").write_text(
            json.dumps({"status": "stopped", "navigation": "ekf-slam", "vision": "geometric"}))
    note = world_note(folder)
    assert note == "navigation ekf-slam, vision geometric (no images: the image mode's noise " \
        "model)"
    rows = read_sweep(folder)
    assert bootstrap_mean([3.0]) [0] == 3.0 and all(np.isnan(bootstrap_mean([3.0])[1:]))
    fig = plot(rows, "x", "t", note=note)
    title = fig.axes[0].get_title()
    assert "1 run a point; one value a point: no interval" in title and "vision geometric" in title
    fig = plot(rows, "x")
    assert "95 % intervals (Wilson)" in fig.axes[0].get_title()
