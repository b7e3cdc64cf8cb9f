"""Regression tests on stepped traces (issue 15): every built-in scenario's trace against its
golden in ``orchestrator/goldens/`` (package data: an installed valvesim has them).

Per scenario two files:

- ``NAME.toml`` (written by hand, the reasons are a person's)::

      scenario = "grasp_vision"          # the built-in scenario
      sets = ['vision.mode="geometric"'] # --set overrides of the golden run (optional)
      why_sets = "image-mode traces move with OpenCV's version: geometric mode"
      keep_every = 10                    # keep every 10th trace row (the golden stays small)
      [[tolerance]]                      # the last entry whose glob matches a signal wins
      signals = "*"                      # glob over the trace's columns
      abs = 1e-6                         # band: |new - golden| <= abs + rel |golden|
      rel = 1e-6
      reason = "deterministic; room for another machine's floating-point order only"

- ``NAME.csv``: the golden trace (``valvesim regress NAME --update`` writes it), ``time`` and
  every recorded signal at the kept rows, 10 significant digits.

A run passes when it has every signal of its golden at the golden's times (it may have more:
they are reported, not judged) and each stays in its band; a failure names the signal, the
first time it left its band, and its largest deviation with where it was. ``--until T`` runs
and compares each golden's first T seconds only (a quick check; the tests' fast tier runs
every golden so).
"""
from __future__ import annotations

import fnmatch
import io
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.results_reader import load_trace

from .api import load, run
from .config import RECORD_SETS, SCENARIO_TOP_KEYS, SCENARIOS_DIR, builtin_names, read_toml
from .errors import ConfigError, Problem, Problems, close_matches, truncated
from .results import finished

GOLDEN_DIR = Path(__file__).resolve().parent / "goldens"
GOLDEN_SCHEMA = {"scenario", "sets", "why_sets", "keep_every", "tolerance"}
MAX_GOLDEN_BYTES = 200 * 1024


class RunFailed(RuntimeError):
    """A golden's run that did not complete: a regression, not bad input."""


@dataclass
class Tolerance:
    signals: str
    abs: float
    rel: float
    reason: str


@dataclass
class Golden:
    name: str
    path: Path
    scenario: str
    sets: list
    keep_every: int
    tolerances: list = field(default_factory=list)

    @property
    def csv(self) -> Path:
        return self.path.with_suffix(".csv")

    def band(self, signal: str) -> Tolerance:
        hit = None
        for t in self.tolerances:
            if fnmatch.fnmatchcase(signal, t.signals):
                hit = t
        return hit


@dataclass
class Deviation:
    signal: str
    first_time: float     # s: the first time it left its band
    worst: float          # the largest |new - golden|
    worst_time: float
    golden: float         # the golden's value there
    value: float          # the run's value there
    allowed: float        # the band's half-width there

    def text(self) -> str:
        return (f"{self.signal}: left its band at t = {self.first_time:g} s; largest "
                f"deviation {self.worst:.3g} at t = {self.worst_time:g} s (golden "
                f"{self.golden:.6g}, run {self.value:.6g}, allowed {self.allowed:.3g})")


@dataclass
class Outcome:
    name: str
    passed: bool
    deviations: list      # Deviation, the failing signals'
    problems: list        # texts: missing signals, other times
    extra: list           # signals the run has beyond the golden's
    largest: dict         # signal -> largest |new - golden| / band (every compared signal)


def read_golden(path: Path) -> Golden:
    """A golden's NAME.toml, checked: every problem at once, a clear ConfigError."""
    problems = Problems()
    t = read_toml(path, problems)
    if t is None:
        problems.raise_if_any()
    for k in t:
        if k not in GOLDEN_SCHEMA:
            problems.add(path, k, "unknown key", "one of " + ", ".join(sorted(GOLDEN_SCHEMA)))
    sc = t.get("scenario")
    if not isinstance(sc, str) or sc not in builtin_names(SCENARIOS_DIR):
        problems.add(path, "scenario", f"{sc!r} is not a built-in scenario",
                     ", ".join(builtin_names(SCENARIOS_DIR)))
    sets = t.get("sets", [])
    if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
        problems.add(path, "sets", "not an array of 'unit.variable=value' strings",
                     "['vision.mode=\"geometric\"', ...]")
        sets = []
    if sets and not isinstance(t.get("why_sets"), str):
        problems.add(path, "why_sets", "missing: say why the golden run differs from the "
                     "scenario", "a one-line reason")
    keep = t.get("keep_every", 1)
    if type(keep) is not int or keep < 1:
        problems.add(path, "keep_every", f"{keep!r} is not an integer >= 1", "1, 2, ...")
        keep = 1
    tols = []
    for i, e in enumerate(t.get("tolerance", [])):
        where = f"tolerance[{i}]"
        ok = isinstance(e, dict) and isinstance(e.get("signals"), str) and \
            all(isinstance(e.get(k), (int, float)) and not isinstance(e.get(k), bool)
                and e.get(k) >= 0 and math.isfinite(e.get(k)) for k in ("abs", "rel")) and \
            isinstance(e.get("reason"), str) and e["reason"].strip() and \
            set(e) <= {"signals", "abs", "rel", "reason"}
        if not ok:
            problems.add(path, where, "not a tolerance", "signals = GLOB, abs >= 0, rel >= 0, "
                         "reason = 'one line' (and nothing else)")
            continue
        tols.append(Tolerance(e["signals"], float(e["abs"]), float(e["rel"]), e["reason"]))
    if not tols:
        problems.add(path, "tolerance", "no tolerance: every signal needs a band",
                     "[[tolerance]] entries, the first with signals = \"*\"")
    problems.raise_if_any()
    return Golden(path.stem, path, sc, list(sets), keep, tols)


def goldens(names=None, folder: Path = GOLDEN_DIR) -> list[Golden]:
    """The goldens of ``names`` (scenario names; None: every one in the folder)."""
    have = {p.stem: p for p in sorted(Path(folder).glob("*.toml"))}
    if not names:
        return [read_golden(p) for p in have.values()]
    missing = [n for n in names if n not in have]
    if missing:
        known = ", ".join(have) or "(none)"
        raise ConfigError([Problem("valvesim regress", "", f"no golden for "
                                   f"{', '.join(missing)} in {folder}",
                                   f"{known} (or write NAME.toml there, then --update)")])
    return [read_golden(have[n]) for n in names]


def _takes(plan, text: str) -> bool:
    """Whether the run of ``plan`` can take the --set ``text``: a scenario key (seed, duration,
    record.frames, record.format) any run takes; events.NAME.FIELD one with an event NAME; UNIT.VAR one whose
    system has UNIT."""
    key = text.split("=", 1)[0].strip()
    if key in SCENARIO_TOP_KEYS or key in RECORD_SETS or "." not in key:
        return True  # (a key that is none of these: load() says what is wrong with it)
    if key.startswith("events."):
        return key.split(".")[1] in {e.name for e in plan.scenario.events}
    return key.split(".", 1)[0] in plan.units


def _applicable(sets: list, plan) -> list:
    """The extra --set texts the run of ``plan`` can take (the others are for other runs)."""
    return [s for s in sets if _takes(plan, s)]


def _check_sets(gs: list, plans: list, extra_sets) -> None:
    """A --set that no selected golden's run (``plans``, one a golden) can take (a unit none
    of their systems has, an event none of them names: a typo, say) is refused before
    anything runs."""
    problems = []
    for s in extra_sets:
        if any(_takes(p, s) for p in plans):
            continue
        key = s.split("=", 1)[0].strip()
        names = ", ".join(g.name for g in gs)
        if key.startswith("events."):
            have = sorted({e.name for p in plans for e in p.scenario.events if e.name})
            what, allowed = f"no selected scenario ({names}) has an event " \
                f"{key.split('.')[1]!r}", "events.NAME.FIELD with NAME one of: " + (
                    close_matches(key.split(".")[1], have) if have else "(none has a named "
                    "event)")
        else:
            units = sorted({u for p in plans for u in p.units})
            what, allowed = f"no selected scenario ({names}) has a unit " \
                f"{key.split('.', 1)[0]!r}", "a unit of theirs: " + \
                close_matches(key.split(".", 1)[0], units)
        problems.append(Problem("valvesim regress", f"--set {truncated(s, 60)}", what, allowed))
    if problems:
        raise ConfigError(problems)


def run_golden(g: Golden, out: Path, extra_sets=(), until: float | None = None,
               plan0=None) -> dict:
    """Run the golden's scenario into ``out`` (with ``until``, its first ``until`` seconds
    only); its trace, decimated as the golden is. ``plan0``: the golden's own plan, if loaded
    already."""
    plan0 = plan0 or load(g.scenario, g.sets)
    sets = list(g.sets) + _applicable(list(extra_sets), plan0)
    if until is not None and until < plan0.scenario.duration:
        sets.append(f"duration={float(until)!r}")
    r = run(g.scenario, out, sets=sets)
    if not finished(r.status):
        raise RunFailed(f"the run {r.status}")
    tr = load_trace(out)
    return {k: v[::g.keep_every] for k, v in tr.items()}


def write_golden_csv(g: Golden, tr: dict) -> int:
    cols = list(tr)
    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    data = np.column_stack([tr[c] for c in cols])
    for row in data:
        buf.write(",".join(f"{x:.10g}" for x in row) + "\n")
    text = buf.getvalue()
    g.csv.write_text(text)
    return len(text.encode())


def compare(g: Golden, tr: dict, gold: dict, until: float | None = None) -> Outcome:
    """The run's decimated trace against the golden's (with ``until``, the golden's rows to
    that time only: the run must reach them all)."""
    problems, devs, largest = [], [], {}
    if until is not None:
        keep = gold["time"] <= until + 1e-9
        gold = {k: v[keep] for k, v in gold.items()}
    gt, rt = gold["time"], tr["time"]
    n = min(len(gt), len(rt))
    if len(gt) != len(rt) or not np.allclose(gt[:n], rt[:n], rtol=0, atol=1e-9):
        problems.append(f"time: the run has {len(rt)} kept rows to {rt[-1]:g} s, the golden "
                        f"{len(gt)} to {gt[-1]:g} s (compared over the first {n})")
    missing = [c for c in gold if c not in tr]
    if missing:
        problems.append("missing signals: " + ", ".join(missing[:8]) +
                        (f" and {len(missing) - 8} more" if len(missing) > 8 else ""))
    extra = [c for c in tr if c not in gold]
    for c in gold:
        if c == "time" or c in missing:
            continue
        tol = g.band(c)
        if tol is None:
            problems.append(f"{c}: no tolerance matches it in {g.path.name}")
            continue
        a, b = gold[c][:n], tr[c][:n]
        allowed = tol.abs + tol.rel * np.abs(a)
        d = np.abs(b - a)
        d = np.where(np.isnan(a) & np.isnan(b), 0.0, d)
        d = np.where(np.isnan(d), np.inf, d)
        ratio = np.where(allowed > 0, d / np.where(allowed > 0, allowed, 1.0),
                         np.where(d > 0, np.inf, 0.0))
        largest[c] = float(ratio.max()) if n else 0.0
        out = np.flatnonzero(d > allowed)
        if out.size:
            k = int(np.argmax(d))
            devs.append(Deviation(c, float(gt[out[0]]), float(d[k]), float(gt[k]),
                                  float(a[k]), float(b[k]), float(allowed[k])))
    devs.sort(key=lambda x: x.first_time)
    return Outcome(g.name, not devs and not problems, devs, problems, extra, largest)


def read_golden_csv(g: Golden) -> dict:
    if not g.csv.is_file():
        raise ConfigError([Problem(g.csv, "", "no golden trace",
                                   f"write it with valvesim regress {g.name} --update")])
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "trace.csv").write_bytes(g.csv.read_bytes())
        return load_trace(tmp)


def regress(names=None, update: bool = False, extra_sets=(), folder: Path = GOLDEN_DIR,
            say=print, until: float | None = None) -> list[Outcome]:
    """Run each golden's scenario and compare (or, with ``update``, rewrite the golden and
    say what moved). With ``until`` (seconds; not with ``update``) only each run's first
    ``until`` seconds are run and compared: a quick check of every scenario's start."""
    if until is not None and update:
        raise ConfigError([Problem("valvesim regress", "--until", f"{until!r} with --update: "
                                   "a golden is written from its whole run, not a prefix",
                                   "--until to check, or --update alone to rewrite")])
    if until is not None and not (until > 0 and math.isfinite(until)):
        raise ConfigError([Problem("valvesim regress", "--until", f"{until!r}: not a time > 0",
                                   "seconds > 0 (a finite number)")])
    outcomes = []
    selected = goldens(names, folder)
    plans = {}
    if extra_sets:  # loaded once: to check the sets, then to run
        plans = {g.name: load(g.scenario, g.sets) for g in selected}
        _check_sets(selected, list(plans.values()), extra_sets)
    for g in selected:
        with tempfile.TemporaryDirectory(prefix=f"valvesim_regress_{g.name}_") as tmp:
            try:
                tr = run_golden(g, Path(tmp) / "run", extra_sets, until, plans.get(g.name))
            except RunFailed as e:
                say(f"{g.name}: FAILED\n  {e}")
                outcomes.append(Outcome(g.name, False, [], [str(e)], [], {}))
                continue
        old = read_golden_csv(g) if g.csv.is_file() else None
        if update:
            if old is not None:
                o = compare(g, tr, old)
                moved = sorted(((r, c) for c, r in o.largest.items() if r > 0), reverse=True)
                say(f"{g.name}: " + ("unchanged" if not moved and not o.problems else
                    "moved: " + ", ".join(f"{c} ({r:.3g} x its band)" for r, c in moved[:6]) +
                    (f" and {len(moved) - 6} more" if len(moved) > 6 else "") +
                    ("; " + "; ".join(o.problems) if o.problems else "")))
            size = write_golden_csv(g, tr)
            say(f"{g.name}: golden written, {g.csv} ({size / 1024:.0f} KiB)")
            if size > MAX_GOLDEN_BYTES:
                say(f"{g.name}: warning: over {MAX_GOLDEN_BYTES // 1024} KiB: raise keep_every")
            outcomes.append(Outcome(g.name, True, [], [], [], {}))
            continue
        o = compare(g, tr, read_golden_csv(g), until)
        if o.passed:
            worst = max(o.largest.values(), default=0.0)
            rows = len(tr["time"])
            span = f"the first {float(tr['time'][-1]):g} s, {rows} row{'s' * (rows != 1)}, " \
                if until is not None else ""
            say(f"{g.name}: ok ({span}{len(o.largest)} signals; the closest to its band at "
                f"{worst:.2g} of it)")
        else:
            say(f"{g.name}: FAILED")
            for p in o.problems:
                say(f"  {p}")
            for d in o.deviations:
                say(f"  {d.text()}")
        outcomes.append(o)
    return outcomes
