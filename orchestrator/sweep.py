"""Parameter sweeps: a sweep file, its runs, and a pool of persistent worker processes.

A sweep file (TOML)::

    scenario = "station_keeping"      # built-in name, or a path relative to this file
    description = "..."
    seed = 0                          # the sweep's seed (default 0)
    replicates = 3                    # seeds per point (default 1)
    [grid]                            # every combination of these values
    "events.push.value" = [0.0, 50.0, 100.0]
    [random]                          # optional: draws points of their own
    draws = 10
    "vehicle.current_mean[1]" = { uniform = [0.0, 0.3] }   # or normal = [mean, sd],
                                         # integers = [low, high) or choice = [a, b, ...]

Anything a scenario sets can vary: ``unit.variable``, ``duration``, ``seed`` and a named
event's ``time``, ``value`` or ``duration`` (``events.NAME.FIELD``).

The points are the grid's combinations times the random draws; each point runs
``replicates`` times. Seeds: replicate r of every point gets the same scenario seed, derived
from the sweep's seed and r (common random numbers: points differ only in what the sweep
varies); the random draws have a stream of their own (the sweep's seed and the draw's index).
A point that sets ``seed`` itself (a Monte Carlo: ``"seed" = { integers = [0, 1000000] }``, each
draw its own noise) runs replicate 0 with that seed and replicate r with one derived from it.
A run's id is a hash of its resolved content (the scenario's and its system's file contents
and the overrides, never paths or times); its results folder is ``OUT/runs/ID/``.

``OUT/sweep.csv`` gets one row per run as runs finish (so a crash loses at most the runs in
flight); running the same sweep into the same folder again skips the runs it has rows for.
"""
from __future__ import annotations

import contextlib
import csv
import ctypes
import hashlib
import itertools
import json
import math
import multiprocessing as mp
import os
import re
import shutil
import signal
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .api import load
from .api import run as run_scenario
from .config import KINDS, SCENARIOS_DIR, check_table, find_scenario, find_system, read_toml
from .errors import ConfigError, Problem, Problems, truncated
from .results import finished

SWEEPS_DIR = Path(__file__).resolve().parent / "sweeps"
SCHEDULER_ADDRESS = re.compile(  # [tcp://]HOST:PORT, HOST a name, an IPv4 or an [IPv6]
    r"(?:(?:tcp|tls|ws|wss)://)?(?:\[[0-9a-fA-F:]+\]|[^:/\s\[\]]+):\d{1,5}")
SWEEP_SCHEMA = {"scenario": "str", "description": "str", "seed": "seed",
                "replicates": "int>=1", "grid": "table", "random": "table"}
DISTRIBUTIONS = ("uniform", "normal", "integers", "choice")
FIXED_COLUMNS = ("run_id", "point", "replicate", "seed", "status", "failure", "wall_time_s",
                 "attempts")
SCHEDULER_TIMEOUT_S = 10.0  # how long a --scheduler address is tried before it is refused


@dataclass
class Sweep:
    path: Path
    scenario: Path
    description: str = ""
    seed: int = 0
    replicates: int = 1
    grid: dict = field(default_factory=dict)    # key -> [values]
    draws: int = 0
    random: dict = field(default_factory=dict)  # key -> (distribution, args)

    @property
    def varied(self) -> list[str]:
        return list(self.grid) + [k for k in self.random if k not in self.grid]


@dataclass
class Run:
    run_id: str
    point: int
    replicate: int
    seed: int
    values: dict          # varied key -> value
    sets: list            # --set texts, the seed's included


def find_sweep(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists() or "/" in name_or_path:
        return p
    return SWEEPS_DIR / f"{name_or_path}.toml"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def load_sweep(name_or_path: str) -> Sweep:
    """The sweep file, checked: its keys, every varied key and value against the scenario
    (each grid value and a draw of each distribution, through the scenario's own checks).
    Raises ConfigError listing every problem."""
    problems = Problems()
    path = find_sweep(str(name_or_path))
    if not path.is_file() and path.parent == SWEEPS_DIR:
        names = sorted(p.stem for p in SWEEPS_DIR.glob("*.toml"))
        problems.add(path, "", f"no sweep {truncated(str(name_or_path), 80)!r}",
                     "a path to a sweep .toml file, or a built-in sweep: " + ", ".join(names))
        problems.raise_if_any()
    top = read_toml(path, problems)
    problems.raise_if_any()
    t = check_table(problems, path, "", top, SWEEP_SCHEMA, required=("scenario",))
    sw = Sweep(path=path, scenario=Path(), description=t.get("description", ""),
               seed=t.get("seed", 0), replicates=t.get("replicates", 1))
    if "scenario" in t:
        s = t["scenario"]
        sc = find_scenario(s)
        if not sc.is_absolute() and (path.parent / s).exists():
            sc = path.parent / s
        # absolute and without ..: each run's log names it so, whichever folder the sweep
        # was started from, on the local pool and on a cluster's workers alike
        sw.scenario = sc.resolve() if sc.exists() else sc
        if not sc.is_file():
            problems.add(path, "scenario", f"{truncated(s, 80)!r} is not a scenario file or a "
                         "built-in scenario", "a built-in scenario name (valvesim list) or a "
                         "path relative to the sweep file")
    for key, values in t.get("grid", {}).items():
        if not isinstance(values, list) or not values:
            problems.add(path, f"grid.{key}", f"{truncated(repr(values), 60)} is not a non-empty "
                         "array of values", "[value, value, ...]")
            continue
        sw.grid[key] = values
    rnd = dict(t.get("random", {}))
    if rnd:
        draws = rnd.pop("draws", None)
        test, text = KINDS["int>=1"]
        if draws is None or not test(draws):
            problems.add(path, "random.draws", "missing or not an integer >= 1",
                         "the number of random points, an integer >= 1")
        else:
            sw.draws = draws
        for key, spec in rnd.items():
            ok = isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in DISTRIBUTIONS
            if ok:
                dist, args = next(iter(spec.items()))
                ok = isinstance(args, list) and (
                    (dist in ("uniform", "normal") and len(args) == 2
                     and all(isinstance(a, (int, float)) and not isinstance(a, bool)
                             and math.isfinite(a) for a in args)
                     and (args[0] <= args[1] if dist == "uniform" else args[1] >= 0))
                    or (dist == "choice" and len(args) >= 1)
                    or (dist == "integers" and len(args) == 2
                        and all(type(a) is int for a in args) and args[0] < args[1]))
            if not ok:
                problems.add(path, f"random.{key}", f"{truncated(repr(spec), 60)} is not a "
                             "distribution", "{ uniform = [low, high] }, { normal = [mean, "
                             "sd >= 0] }, { integers = [low, high] } (high excluded) or "
                             "{ choice = [value, ...] }")
                continue
            if key in sw.grid:
                problems.add(path, f"random.{key}", "is in [grid] too", "one of the two")
                continue
            sw.random[key] = (dist, list(args))
    seeds = sw.grid.get("seed", [])
    if "seed" in sw.random:
        d, a = sw.random["seed"]
        seeds = a if d == "choice" else [a[0], a[1] - 1] if d == "integers" else [-1]
    if any(type(v) is not int or v < 0 for v in seeds):
        problems.add(path, "grid.seed" if "seed" in sw.grid else "random.seed",
                     "a seed is an integer >= 0", "[0, 1, ...], { integers = [low >= 0, high] }"
                     " or { choice = [...] } of integers >= 0")
    problems.raise_if_any()
    _check_against_scenario(sw, load, problems)
    problems.raise_if_any()
    return sw


def _check_against_scenario(sw: Sweep, load, problems: Problems) -> None:
    """Every grid value, and one draw of each random key, through the scenario's checks."""
    first = {k: v[0] for k, v in sw.grid.items()}
    rng = np.random.default_rng([sw.seed, 0x5EED, 0])
    draw = {k: _draw(rng, *spec) for k, spec in sorted(sw.random.items())}
    trials = [dict(first, **draw)]
    for key, values in sw.grid.items():
        trials += [dict(trials[0], **{key: v}) for v in values[1:]]
    seen = set()
    for values in trials:
        sets = tuple(f"{k}={_toml_value(v)}" for k, v in values.items())
        if sets in seen:
            continue
        seen.add(sets)
        try:
            load(sw.scenario, list(sets))
        except ConfigError as e:
            where = ", ".join(f"{k} = {_toml_value(v)}" for k, v in values.items())
            for line in str(e).splitlines()[1:]:
                problems.add(sw.path, "grid/random", f"with {truncated(where, 120)}: "
                             f"{line.strip()}", "values the scenario accepts")
            return


def _draw(rng, dist, args):
    if dist == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if dist == "normal":
        return float(rng.normal(args[0], args[1]))
    if dist == "integers":
        return int(rng.integers(args[0], args[1]))
    return args[int(rng.integers(len(args)))]


def replicate_seed(sweep_seed: int, r: int) -> int:
    """The scenario seed of replicate r, the same at every point."""
    return int(np.random.SeedSequence([sweep_seed, r]).generate_state(2, np.uint64)[0]
               % (2 ** 63))


def _content(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def runs(sw: Sweep) -> list[Run]:
    """Every run of the sweep, in order: point by point, replicates within."""
    scen_hash = _content(sw.scenario)
    top = read_toml(sw.scenario, Problems()) or {}
    system = find_system(str(top.get("system", "")), sw.scenario)
    sys_hash = _content(system) if system.is_file() else ""
    grid_points = [dict(zip(sw.grid, combo)) for combo in itertools.product(*sw.grid.values())]
    points = []
    for g in grid_points:
        if sw.random:
            for d in range(sw.draws):
                rng = np.random.default_rng([sw.seed, 0x5EED, d])
                points.append(dict(g, **{k: _draw(rng, *spec)
                                         for k, spec in sorted(sw.random.items())}))
        else:
            points.append(g)
    out = []
    for i, values in enumerate(points):
        for r in range(sw.replicates):
            if "seed" in values:  # the point's own seed; its replicates' derived from it
                seed = values["seed"] if r == 0 else replicate_seed(values["seed"], r)
            else:
                seed = replicate_seed(sw.seed, r)
            sets = [f"{k}={_toml_value(v)}" for k, v in values.items() if k != "seed"] + \
                [f"seed={seed}"]
            key = json.dumps({"scenario": scen_hash, "system": sys_hash, "sets": sorted(sets)},
                             sort_keys=True)
            rid = hashlib.sha256(key.encode()).hexdigest()[:16]
            out.append(Run(rid, i, r, seed, values, sets))
    return out


# ------------------------------------------------------------------ the table
def columns(sw: Sweep, metric_names: list[str]) -> list[str]:
    # a varied seed is the seed column itself (each replicate's own seed in it), not a second
    return [FIXED_COLUMNS[0], *[k for k in sw.varied if k != "seed"], *FIXED_COLUMNS[1:],
            *metric_names]


def read_rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


SWEEP_FILES = ("sweep.csv", "runs")  # what a sweep writes into its folder


def _check_sweep_folder(out: Path) -> None:
    """A sweep writes into a new or empty folder, or into a sweep's folder (to resume it):
    never into one that holds anything else (a results folder, a home directory)."""
    if out.exists() and not out.is_dir():
        raise ConfigError([Problem(out, "", "exists and is not a folder", "a new or empty "
                                   "folder, or a sweep's folder to resume it")])
    if not out.is_dir():
        return
    foreign = sorted(e for e in os.listdir(out) if e not in SWEEP_FILES)
    if foreign:
        shown = ", ".join(repr(e) for e in foreign[:3]) + (" and more" if len(foreign) > 3
                                                            else "")
        raise ConfigError([Problem(out, "", f"is not a sweep's folder: it holds {shown}, "
                                   "which no sweep writes", "a new or empty folder, or a "
                                   "sweep's folder (sweep.csv, runs/) to resume it")])


def _cut_partial_row(path: Path) -> None:
    """A table whose last line was cut short (the sweep killed as it wrote a row, a full disk)
    loses that line: its run has no row, so it runs again."""
    if not path.is_file():
        return
    with open(path, "rb+") as f:
        size = f.seek(0, os.SEEK_END)
        if size == 0:
            return
        f.seek(max(0, size - 65536))
        tail = f.read()
        if tail.endswith(b"\n"):
            return
        cut = tail.rfind(b"\n")
        f.truncate(size - len(tail) + cut + 1 if cut >= 0 else 0)


class Table:
    """sweep.csv, appended a row at a time (flushed and synced: a crash keeps every row)."""

    def __init__(self, path: Path, header: list[str]):
        self.path, self.header = path, header
        _cut_partial_row(path)
        old = read_rows(path)
        if path.is_file() and path.stat().st_size > 0:
            with open(path, newline="") as f:
                have = next(csv.reader(f), [])
            if have != header:
                raise ConfigError([Problem(path, "", "its columns are another sweep's ("
                                           f"{truncated(','.join(have), 120)})", "the same sweep's "
                                           "folder to resume it, or a new --out")])
        else:
            with open(path, "w", newline="") as f:
                csv.writer(f).writerow(header)
        self.done = {r["run_id"] for r in old}

    def append(self, row: dict) -> None:
        with open(self.path, "a", newline="") as f:
            csv.writer(f).writerow([_cell(row.get(c)) for c in self.header])
            f.flush()
            os.fsync(f.fileno())
        self.done.add(row["run_id"])


# ------------------------------------------------------------------ workers
def _worker(conn) -> None:
    """A worker process: runs one scenario at a time, for as long as the master sends them.
    Ctrl-C is the master's to handle: the worker ignores it and is stopped by the master."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    conn.send("ready")  # started: the module that spawned it imported again without harm
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        rid, scenario, sets, out = task
        conn.send((rid, *run_one(scenario, sets, out)))


def _die_with_parent() -> None:
    """On Linux, this worker is SIGKILLed when the process that started it dies (a sweep killed
    whole, SIGKILL included): no worker goes on writing a run that the sweep, started again,
    runs afresh. Elsewhere the pipe's end stops it after its run."""
    with contextlib.suppress(OSError, AttributeError):
        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() == 1:  # the parent died before prctl: go now
            os._exit(1)


def run_one(scenario: str, sets: list, out: str) -> tuple:
    """One run of a sweep, in the process it is given to (a pool worker, a Dask worker):
    (status, metrics, wall time, this process's memory in kB, whether an earlier attempt's
    folder was found: on Dask, where the scheduler retries a run whose worker died, that is how
    the retry is known)."""
    t0 = time.perf_counter()
    earlier = Path(out).is_dir()
    try:
        if earlier:  # an earlier attempt's, cut short: the sweep owns runs/
            shutil.rmtree(out)
        r = run_scenario(scenario, Path(out), sets=sets)
        status, metrics = r.status, dict(r.metrics)
    except ConfigError as e:
        status, metrics = "invalid", {"failure": str(e).splitlines()[-1].strip()}
    except Exception as e:  # the run's own failures are results; this is the rest
        status, metrics = "failed", {"failure": f"{type(e).__name__}: {e}"}
    return status, metrics, time.perf_counter() - t0, _rss_kb(), earlier


BUNDLE_SUFFIXES = (".toml", ".json", ".csv", ".fmu", ".ssp", ".txt", ".npz", ".npy")
BUNDLE_LIMIT = 64 * 2 ** 20  # bytes: a scenario's folder shipped to workers elsewhere
BUNDLE_SKIP = ("sweep.csv", "metrics.json")  # a folder holding one is results, not inputs


def scenario_ref(path: Path):
    """How a worker that shares no disk with the client gets the sweep's scenario: a built-in's
    name (each install has its own copy, wherever it is), else the scenario's folder as a
    bundle (:func:`scenario_bundle`)."""
    p = Path(path).resolve()
    if p.parent == SCENARIOS_DIR.resolve() and p.suffix == ".toml":
        return p.stem
    return scenario_bundle(p)


def scenario_bundle(path: Path) -> dict:
    """A scenario of the user's and the folder it lies in, for workers elsewhere: every file
    under that folder with a suffix of BUNDLE_SUFFIXES (its systems, extended scenarios, FMUs,
    skills, worlds), hidden folders and folders of results or sweeps (a metrics.json or a
    sweep.csv in them) left out; at most BUNDLE_LIMIT bytes, else ConfigError. {"root": the
    folder, "scenario": its path in it, "files": {relative path: bytes}}."""
    root = Path(path).resolve().parent
    files, total = {}, 0
    for here, dirs, names in os.walk(root):
        if Path(here) != root and (set(names) & set(BUNDLE_SKIP)):
            dirs[:] = []
            continue
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for n in sorted(names):
            f = Path(here) / n
            if n.startswith(".") or f.suffix.lower() not in BUNDLE_SUFFIXES or not f.is_file():
                continue
            total += f.stat().st_size
            if total > BUNDLE_LIMIT:
                raise ConfigError([Problem(path, "", f"its folder {truncated(str(root), 200)} "
                                           f"holds more than {BUNDLE_LIMIT >> 20} MB of inputs "
                                           "to send to a cluster's workers", "a scenario in a "
                                           "folder of its own (its system, FMUs and files), "
                                           "or no --scheduler (this machine's pool)")])
            files[f.relative_to(root).as_posix()] = f.read_bytes()
    return {"root": str(root), "scenario": Path(path).resolve().relative_to(root).as_posix(),
            "files": files}


def _unpacked(ref, where: Path) -> tuple[str, str | None, str | None]:
    """(the scenario to run, the folder it was unpacked in, the client's folder it stands for)
    of a scenario reference (:func:`scenario_ref`)."""
    if not isinstance(ref, dict):
        return ref, None, None
    root = where / "bundle"
    for rel, data in ref["files"].items():
        target = root / rel
        if root not in target.parents:
            raise ValueError(f"a scenario bundle's file outside its folder: {rel!r}")
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    return str(root / ref["scenario"]), str(root), ref["root"]


def check_bundle(ref: dict, sets: list) -> None:
    """A bundle (:func:`scenario_bundle`) loads on its own, as a worker elsewhere will load it:
    a file its scenario names outside its folder is refused here, before anything runs,
    naming the user's own path (ConfigError), not by every worker in every run."""
    with tempfile.TemporaryDirectory(prefix="valvesim-bundle-") as tmp:
        path, unpacked, root = _unpacked(ref, Path(tmp))
        try:
            load(path, sets)
        except ConfigError as e:
            said = " ".join(str(e).splitlines()[1:]).strip().replace(unpacked, root)
            raise ConfigError([Problem(Path(root) / ref["scenario"], "", "it cannot be loaded "
                                       "from its folder alone, which is what a cluster's "
                                       f"workers get: {truncated(said, 600)}", "a scenario "
                                       "whose system, FMUs and files lie in its folder (no "
                                       "absolute path, no ..), or no --scheduler (this "
                                       "machine's pool)")]) from None


REMAPPED = ("log.txt", "scenario.toml", "system.toml")  # the run folder's texts naming paths


def run_returned(scenario, sets: list, topic: str | None = None) -> tuple:
    """One run of a sweep on a worker that shares no disk with the client: ``scenario`` a
    built-in's name or a bundle of the user's scenario folder (:func:`scenario_ref`), unpacked
    and run in a temporary folder of this process's own (the Dask worker's local directory,
    if any), and returned whole: (status, metrics, wall time, memory in kB, the run folder's
    files as {relative path: bytes}). In the texts that name paths (REMAPPED) the unpacked
    folder's path is written as the client's, so that the folder is the one the client's
    own pool would have written. The client writes them (:func:`write_run_folder`). Each
    attempt says it started as an event of ``topic`` on the Dask scheduler, if any."""
    where = None
    with contextlib.suppress(ImportError, ValueError):
        from distributed import get_worker
        worker = get_worker()
        where = worker.local_directory
        if topic is not None:
            worker.log_event(topic, "started")  # how a run's retries are known
    with tempfile.TemporaryDirectory(prefix="valvesim-run-", dir=where) as tmp:
        path, unpacked, client_root = _unpacked(scenario, Path(tmp))
        out = Path(tmp) / "run"
        status, metrics, wall, rss, _ = run_one(path, sets, str(out))
        files = {}
        for p in sorted(out.rglob("*")) if out.is_dir() else []:
            if p.is_file():
                data = p.read_bytes()
                if unpacked and p.name in REMAPPED and p.parent == out:
                    data = data.replace(unpacked.encode(), client_root.encode())
                files[p.relative_to(out).as_posix()] = data
    return status, metrics, wall, rss, files


def write_run_folder(folder: Path, files: dict) -> None:
    """A run folder from a worker's files (:func:`run_returned`), whole or not at all: written
    beside it and renamed into place, replacing what an earlier attempt left."""
    part = folder.with_name(f".{folder.name}.part")
    if part.exists():
        shutil.rmtree(part)
    for rel, data in files.items():
        target = part / rel
        if part not in target.parents:  # a worker's names stay inside the folder
            raise ValueError(f"a worker returned a file outside its run folder: {rel!r}")
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    part.mkdir(parents=True, exist_ok=True)
    if folder.exists():
        shutil.rmtree(folder)
    os.replace(part, folder)


def _rss_kb() -> int:
    """This process's resident memory (kB; Linux's /proc, else 0)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMEXPR_NUM_THREADS")


@contextlib.contextmanager
def one_blas_thread():
    """BLAS and OpenMP at one thread (BLAS_THREADS) for the processes started inside: they
    read it from the environment as they start; this process's is restored after."""
    saved = {k: os.environ.get(k) for k in BLAS_THREADS}
    os.environ.update({k: "1" for k in BLAS_THREADS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class WorkerStartError(RuntimeError):
    """A worker process died before it could run anything."""


@dataclass
class Worker:
    """One of the pool's worker processes: the process, the master's end of its pipe, and the
    task it holds (None when idle: a run's (id, scenario, sets, folder))."""
    proc: mp.process.BaseProcess
    conn: Connection
    task: tuple | None = None


class Pool:
    """Persistent worker processes (spawned, BLAS threads 1), one run each at a time, so that
    the master knows which run a dead worker held. Each worker says it is ready first: one
    that dies while starting raises WorkerStartError (a run that kills its worker is a
    run's failure; a worker that cannot start is the caller's)."""

    def __init__(self, n: int):
        self.ctx = mp.get_context("spawn")
        self.workers = [self._spawn() for _ in range(n)]
        for w in self.workers:
            self._ready(w)

    def _spawn(self) -> Worker:
        with one_blas_thread():
            here, there = self.ctx.Pipe()
            p = self.ctx.Process(target=_worker, args=(there,), daemon=True)
            p.start()
        there.close()
        return Worker(p, here)

    def _start(self):
        return self._ready(self._spawn())

    def _ready(self, w) -> dict:
        wait([w.conn, w.proc.sentinel])
        try:
            if w.conn.poll() and w.conn.recv() == "ready":
                return w
        except (EOFError, OSError):
            pass
        w.proc.join()
        self.close()
        raise WorkerStartError(
            f"a sweep worker process exited with code {w.proc.exitcode} while starting, "
            "before it ran anything (its error is above, on stderr). The workers import the "
            "module that started them again (Python's spawn start method): a script that "
            "calls run_sweep or run_batch must call it under `if __name__ == \"__main__\":`.")

    def replace(self, w) -> dict:
        i = self.workers.index(w)
        try:
            w.conn.close()
        except OSError:
            pass
        self.workers[i] = self._start()
        return self.workers[i]

    def close(self) -> None:
        for w in self.workers:
            try:
                w.conn.send(None)
            except (OSError, BrokenPipeError):
                pass
        for w in self.workers:
            w.proc.join(timeout=10)
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join()


def run_sweep(sw: Sweep, out: Path, workers: int | None = None, progress: bool = False,
              max_attempts: int = 2, scheduler: str | None = None, on_row=None) -> dict:
    """Run every run of the sweep not yet in OUT/sweep.csv on ``workers`` processes (default:
    one per core). A run whose worker dies is given to another worker; one that killed
    ``max_attempts`` workers is a failed row. ``on_row(counts)``, if given, is called after
    each row is written. Returns counts."""
    if scheduler is not None and scheduler != "local" and not SCHEDULER_ADDRESS.fullmatch(
            scheduler):  # "foo", "Local", an http:// URL: said before anything is made
        raise ConfigError([Problem(f"--scheduler {truncated(scheduler, 100)}", "",
                                   "not a Dask scheduler's address", "tcp://HOST:PORT of a "
                                   "running scheduler (tls://, ws://, wss:// too), or local")])
    all_runs = runs(sw)
    first = load(sw.scenario, all_runs[0].sets)
    metric_names = ["sim_time_s", *first.metrics]
    _check_sweep_folder(Path(out))
    out.mkdir(parents=True, exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    table = Table(out / "sweep.csv", columns(sw, metric_names))
    todo = [r for r in all_runs if r.run_id not in table.done]
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    counts = {"runs": len(all_runs), "skipped": len(all_runs) - len(todo), "done": 0,
              "failed": 0, "retried": 0, "rss_kb": []}  # rss_kb: (worker pid, kB) per run
    if not todo:
        return counts
    bar = None
    if progress:
        bar = tqdm(total=len(todo), unit="run", dynamic_ncols=True, delay=0.5)
    attempts = {r.run_id: 0 for r in todo}

    def record(run, status, metrics, wall):
        row = {"run_id": run.run_id, "point": run.point, "replicate": run.replicate,
               "seed": run.seed, "status": status, "failure": metrics.get("failure"),
               "wall_time_s": wall,
               "attempts": attempts[run.run_id],
               **{k: v for k, v in run.values.items() if k != "seed"}}
        row.update({k: metrics.get(k) for k in metric_names})
        table.append(row)
        counts["done"] += 1
        if not finished(status):
            counts["failed"] += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(failed=counts["failed"])
        if on_row is not None:
            on_row(counts)

    if scheduler is not None:
        try:
            _run_dask(sw, out, todo, scheduler, workers, record, attempts, counts)
        finally:
            if bar is not None:
                bar.close()
        return counts
    try:
        _on_pool([(run, str(sw.scenario), run.sets, str(out / "runs" / run.run_id))
                  for run in todo], n_workers, max_attempts, record, attempts, counts,
                 key=lambda run: run.run_id)
    finally:
        if bar is not None:
            bar.close()
    return counts


def _on_pool(tasks: list, n_workers: int, max_attempts: int, record, attempts: dict,
             counts: dict, key=lambda task: task) -> None:
    """Run ``tasks`` (each (task, scenario, sets, out)) on a pool of ``n_workers`` processes,
    one run a worker at a time: ``record(task, status, metrics, wall)`` as each finishes. A
    run whose worker dies is given to another; one that killed ``max_attempts`` workers is
    recorded as failed. ``attempts`` (key(task) -> count) and ``counts`` ("retried",
    "rss_kb") are updated."""
    queue = list(tasks)
    pool = Pool(n_workers)
    try:
        while queue or any(w.task for w in pool.workers):
            for w in pool.workers:
                if w.task is None and queue:
                    task = queue.pop(0)
                    attempts[key(task[0])] += 1
                    w.task = task
                    w.conn.send((key(task[0]), *task[1:]))
            busy = [w for w in pool.workers if w.task is not None]
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy])
            for w in busy:
                task = w.task
                if w.conn in ready:
                    try:
                        rid, status, metrics, wall, rss, _ = w.conn.recv()
                    except (EOFError, OSError):
                        rid = None
                    if rid is not None:
                        w.task = None
                        counts["rss_kb"].append((w.proc.pid, rss))
                        record(task[0], status, metrics, wall)
                        continue
                if w.proc.sentinel in ready or not w.proc.is_alive():
                    w.proc.join()
                    pool.replace(w)
                    w.task = None
                    n = attempts[key(task[0])]
                    if n >= max_attempts:
                        record(task[0], "failed", {"failure": f"its worker died {n} times"},
                               float("nan"))
                    else:
                        counts["retried"] += 1
                        queue.insert(0, task)
    finally:
        pool.close()


def run_batch(jobs: list, workers: int | None = None, max_attempts: int = 2) -> list:
    """Runs of any scenarios on the sweep's pool: ``jobs`` a list of (scenario, sets, out),
    each a built-in name or path, its ``--set`` texts and a results folder of its own, new or
    empty (anything else is refused, before anything runs: ConfigError); on ``workers``
    processes (default: one per core), a run whose worker dies given to another as in a
    sweep. Returns (status, metrics) per job, in the jobs' order."""
    if not jobs:
        return []
    problems, seen = Problems(), set()
    for i, (_, _, out) in enumerate(jobs):
        o = Path(out).absolute()
        if o in seen:
            problems.add(f"run_batch jobs[{i}]", "out", f"{truncated(str(out), 200)} is another "
                         "job's folder too", "a folder of its own for each run")
        elif o.exists() and (not o.is_dir() or any(o.iterdir())):
            problems.add(f"run_batch jobs[{i}]", "out", f"{truncated(str(out), 200)} exists and is "
                         "not an empty folder: a batch never overwrites", "a new or empty "
                         "folder for each run")
        seen.add(o)
    problems.raise_if_any()
    done: dict = {}
    attempts = {i: 0 for i in range(len(jobs))}
    counts = {"retried": 0, "rss_kb": []}
    n = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    _on_pool([(i, str(sc), list(sets), str(out)) for i, (sc, sets, out) in enumerate(jobs)],
             n, max_attempts, lambda i, status, metrics, wall: done.__setitem__(
                 i, (status, metrics)), attempts, counts)
    return [done[i] for i in range(len(jobs))]


def _starts(client, topic: str) -> int:
    """How many times a run was started on the cluster (its ``topic``'s events on the
    scheduler; 1 if it cannot say)."""
    with contextlib.suppress(Exception):
        return max(1, len(client.get_events(topic)))
    return 1


def _run_dask(sw, out, todo, scheduler, workers, record, attempts, counts) -> None:
    """The runs on a Dask distributed cluster: ``scheduler`` its address (tcp://HOST:PORT;
    start its workers with one thread each: pythonfmu FMUs cannot share a process in
    parallel, and with the scheduler's allowed-failures at 1, so that a run that kills its
    worker is retried once), or "local" for a LocalCluster on this machine (one single-thread
    worker process per core, allowed-failures 1). The workers need no disk of the client's:
    each run comes back whole (:func:`run_returned`) and the client writes its folder."""
    try:
        import dask
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError([Problem("--scheduler", "", "Dask is not installed",
                                   "pip install 'dask[distributed]', or no --scheduler (this "
                                   "machine's pool)")]) from None
    ref = scenario_ref(sw.scenario)  # and a bundle checked, before any cluster is met
    if isinstance(ref, dict):
        check_bundle(ref, todo[0].sets)
    cluster = None
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        if scheduler == "local":
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                   threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
            except (OSError, TimeoutError) as e:
                raise ConfigError([Problem(f"--scheduler {truncated(scheduler, 100)}", "",
                                           f"no Dask scheduler answers there ({e})",
                                           "tcp://HOST:PORT of a running scheduler, or "
                                           "local")]) from None
    try:
        futures = {}
        shipped = ref if isinstance(ref, str) else client.scatter(ref, broadcast=True)
        session = uuid.uuid4().hex  # this sweep's attempts, apart from any other's on the cluster
        topics = {}
        for run in todo:
            attempts[run.run_id] = 1
            topics[run.run_id] = f"valvesim-started-{session}-{run.run_id}"
            f = client.submit(run_returned, shipped, run.sets, topics[run.run_id],
                              key=f"valvesim-{run.run_id}-{session}", pure=False)
            futures[f] = run
        for f in as_completed(futures):
            run = futures[f]
            try:
                status, metrics, wall, rss, files = f.result()
                counts["rss_kb"].append((None, rss))
                n = _starts(client, topics[run.run_id])
                if n > 1:  # the scheduler ran it again after its worker died
                    attempts[run.run_id] = n
                    counts["retried"] += n - 1
            except Exception as e:  # KilledWorker: it killed its workers; or worse
                status, metrics, wall, files = "failed", \
                    {"failure": f"{type(e).__name__}: {e}"}, float("nan"), None
                if type(e).__name__ == "KilledWorker":
                    attempts[run.run_id] = 2
                    counts["retried"] += 1
            if files is not None:  # the client's disk: a failure here ends the sweep, and
                write_run_folder(out / "runs" / run.run_id, files)  # the run is run again
            record(run, status, metrics, wall)
            del futures[f]  # its results written: the cluster may forget them
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
