"""Regression tests on stepped traces (issue 15): every built-in scenario against its golden in
orchestrator/goldens (orchestrator.regress), the goldens small and each band with its reason; a 1 %
change of one vehicle parameter fails the scenarios with a vehicle and names its signals,
while the others pass; --update rewrites a golden and says what moved."""
from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from orchestrator.config import SCENARIOS_DIR, builtin_names
from orchestrator.errors import ConfigError
from orchestrator.regress import (GOLDEN_DIR, MAX_GOLDEN_BYTES, compare, goldens, read_golden,
                                  read_golden_csv, regress, run_golden)

ALL = builtin_names(SCENARIOS_DIR)


def test_every_built_in_scenario_has_a_small_golden_with_reasons():
    have = {g.name: g for g in goldens()}
    assert sorted(have) == sorted(ALL)
    for g in have.values():
        assert g.csv.is_file() and g.csv.stat().st_size <= MAX_GOLDEN_BYTES, g.name
        assert all(t.reason.strip() for t in g.tolerances)
        cols = read_golden_csv(g)
        assert all(g.band(c) is not None for c in cols if c != "time")


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL)
def test_the_scenario_stays_in_the_bands_of_its_golden(name, tmp_path):
    g = goldens([name])[0]
    o = compare(g, run_golden(g, tmp_path / "run"), read_golden_csv(g))
    assert o.passed, "\n".join(o.problems + [d.text() for d in o.deviations])


PREFIX_S = 5.0  # the fast tier's share of every golden: a short run of each built-in system


@pytest.mark.parametrize("name", ALL)
def test_the_first_seconds_of_the_scenario_stay_in_the_bands_of_its_golden(name, tmp_path):
    """The fast tier's regression check: each golden's first PREFIX_S seconds (every signal
    at every kept row to then), the whole run in the slow tier."""
    g = goldens([name])[0]
    tr = run_golden(g, tmp_path / "run", until=PREFIX_S)
    assert tr["time"][-1] == pytest.approx(PREFIX_S, abs=0.1)
    o = compare(g, tr, read_golden_csv(g), until=PREFIX_S)
    assert o.passed, "\n".join(o.problems + [d.text() for d in o.deviations])
    assert len(o.largest) == len(read_golden_csv(g)) - 1  # every signal compared


def test_a_prefix_shorter_than_asked_and_a_bad_until_are_refused(tmp_path, capsys):
    """A run that ends before ``until`` lacks golden rows: a problem, not a pass; --until is
    a time > 0 and never rewrites a golden."""
    g = goldens(["two_mass"])[0]
    tr = run_golden(g, tmp_path / "run", until=2.0)
    o = compare(g, tr, read_golden_csv(g), until=3.0)
    assert not o.passed and o.problems[0].startswith("time: the run has"), o.problems
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="not a time > 0; allowed: seconds > 0"):
            regress(["two_mass"], until=bad)
    before = {p: p.read_bytes() for p in GOLDEN_DIR.iterdir()}
    with pytest.raises(ConfigError, match="a golden is written from its whole run"):
        regress(["two_mass"], update=True, until=1.0)
    assert {p: p.read_bytes() for p in GOLDEN_DIR.iterdir()} == before
    from orchestrator.cli import main
    assert main(["regress", "two_mass", "--until", "-1"]) == 2
    assert "--until: -1.0: not a time > 0" in capsys.readouterr().err
    said = []  # an until beyond the run: what was compared is said
    assert regress(["two_mass"], until=1e9, say=said.append)[0].passed
    g = goldens(["two_mass"])[0]
    assert len(said) == 1 and f"the first {read_golden_csv(g)['time'][-1]:g} s, " in said[0]


def test_a_set_that_no_selected_scenario_can_take_is_refused_before_anything_runs(capsys):
    """`regress station_keeping two_mass --set vehicel.mass=200` used to drop the typo's
    override everywhere and report "2 of 2 passed"; a unit none of the selected systems has,
    or an event none of their scenarios names, is refused (exit 2) and nothing runs. A set for
    one of them only (vehicle.mass: station_keeping's) is fine."""
    from orchestrator.cli import main
    said = []
    with pytest.raises(ConfigError, match=r"--set vehicel.mass=200: no selected scenario "
                       r"\(station_keeping, two_mass\) has a unit 'vehicel'; allowed: a unit "
                       r"of theirs: vehicle"):
        regress(["station_keeping", "two_mass"], extra_sets=["vehicel.mass=200"],
                say=said.append)
    assert said == []  # nothing ran
    with pytest.raises(ConfigError, match=r"--set events.psuh.time=3: no selected scenario "
                       r"\(two_mass\) has an event 'psuh'"):
        regress(["two_mass"], extra_sets=["events.psuh.time=3"])
    assert main(["regress", "two_mass", "--until", "0.5", "--set", "mass9.mass=2"]) == 2
    assert "has a unit 'mass9'; allowed: a unit of theirs: mass" in \
        capsys.readouterr().err
    from orchestrator.regress import _applicable
    from orchestrator.api import load
    plan = load("two_mass")
    assert _applicable(["vehicle.mass=1", "mass1.mass=2", "seed=3"], plan) == \
        ["mass1.mass=2", "seed=3"]


def _vehicle_mass():
    from models.registry import UNITS  # noqa: F401 (the registry knows the units)
    from models.vehicle import UNIT
    return float(UNIT.defaults("parameter")["mass"])


def test_a_1_percent_heavier_vehicle_fails_the_vehicle_scenarios_and_names_their_signals(
        capsys):
    """vehicle.mass 1 % up, over every golden's first 2 s (each vehicle scenario leaves its
    bands within the first second): each scenario whose system has the vehicle leaves its
    bands, each failure naming vehicle signals (pose, velocity) with the time they left;
    two_mass, which has no vehicle, runs as it is and passes."""
    from orchestrator.api import load
    mass = 1.01 * _vehicle_mass()
    with_vehicle = {g.name for g in goldens() if "vehicle" in load(g.scenario, g.sets).units}
    assert "two_mass" not in with_vehicle and len(with_vehicle) == len(ALL) - 1
    out = {o.name: o for o in regress(extra_sets=[f"vehicle.mass={mass!r}"], until=2.0)}
    text = capsys.readouterr().out
    assert out["two_mass"].passed and "two_mass: ok" in text
    for n in sorted(with_vehicle):
        o = out[n]
        assert not o.passed, n
        named = {d.signal for d in o.deviations}
        assert any(s.startswith(("vehicle.eta", "vehicle.nu")) for s in named), (n, named)
        assert all(d.first_time >= 0 and d.worst > d.allowed for d in o.deviations)
        assert min(d.first_time for d in o.deviations) <= 1.0, n  # it leaves in the first s
    assert "surge_step: FAILED" in text and "left its band at t =" in text


def test_update_rewrites_a_golden_and_says_what_moved(tmp_path):
    """A copy of two_mass's golden with one signal nudged: the comparison fails naming it;
    --update says it moved and rewrites the trace, after which it passes; the CLI exits 1 on
    a failure and 0 on a pass."""
    for ext in (".toml", ".csv"):
        shutil.copy(GOLDEN_DIR / f"two_mass{ext}", tmp_path / f"two_mass{ext}")
    lines = (tmp_path / "two_mass.csv").read_text().splitlines()
    head = lines[0].split(",")
    col = next(i for i, c in enumerate(head) if c != "time")
    row = lines[5].split(",")
    row[col] = repr(float(row[col]) + 0.5)
    lines[5] = ",".join(row)
    (tmp_path / "two_mass.csv").write_text("\n".join(lines) + "\n")
    cli = [sys.executable, "-m", "orchestrator.cli", "regress", "two_mass", "--goldens",
           str(tmp_path)]
    r = subprocess.run(cli, capture_output=True, text=True)
    assert r.returncode == 1 and f"{head[col]}: left its band at t =" in r.stdout, r.stdout
    said = []
    regress(["two_mass"], update=True, folder=tmp_path, say=said.append)
    assert any("moved: " + head[col] in s for s in said), said
    r = subprocess.run(cli, capture_output=True, text=True)
    assert r.returncode == 0 and "two_mass: ok" in r.stdout, r.stdout + r.stderr


def test_a_bad_golden_file_is_refused_with_every_problem_at_once(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text('scenario = "nosuch"\nkeep_every = 0\nsets = ["a=1"]\nodd = 1\n'
                 '[[tolerance]]\nsignals = "*"\nabs = -1\nrel = 0\nreason = ""\n')
    with pytest.raises(ConfigError) as e:
        read_golden(p)
    text = str(e.value)
    for said in ("scenario: 'nosuch' is not a built-in scenario", "keep_every: 0 is not",
                 "why_sets: missing", "odd: unknown key", "tolerance[0]: not a tolerance",
                 "tolerance: no tolerance"):
        assert said in text, (said, text)
    with pytest.raises(ConfigError, match="no golden for nosuch"):
        goldens(["nosuch"])
