"""Installed, not only checked out: a wheel of the project (`pip wheel`, as `pip install .`
makes) holds every data file the commands read, and its commands work from a folder outside
the checkout: the goldens for `regress`, the scenarios, systems and sweeps, the shipped skill,
demonstrations, template and noise model, the notebooks of `figures`, and the plugins' entry
points; what needs a checkout (the C test FMUs' sources) is refused in one paragraph."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("models", "orchestrator", "analysis", "valvetask", "benchmarks")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the wheel, the folder it is installed in without dependencies)."""
    tmp = tmp_path_factory.mktemp("installed")
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO,
                           capture_output=True, text=True)
    if files.returncode != 0:
        pytest.skip("not a git checkout")
    src = tmp / "src"  # the checkout's files as a clean clone has them (no build/, no FMUs)
    for f in files.stdout.splitlines():
        if (REPO / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / f, src / f)
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w",
                        str(tmp / "wheel"), str(src)], capture_output=True, text=True,
                       timeout=600)
    if r.returncode != 0:
        pytest.skip(f"pip wheel cannot build here: {r.stderr[-500:]}")
    (wheel,) = (tmp / "wheel").glob("valvesim-*.whl")
    site = tmp / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(site), str(wheel)], check=True, capture_output=True, timeout=600)
    return wheel, site


def _valvesim(site: Path, cwd: Path, *args):
    env = dict(os.environ, PYTHONPATH=str(site), VALVESIM_FMU_DIR=str(cwd / "fmus"))
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_the_wheel_holds_every_data_file_of_the_packages(installed):
    wheel, _ = installed
    r = subprocess.run(["git", "ls-files", *PACKAGES], cwd=REPO, capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.skip("not a git checkout")
    data = [f for f in r.stdout.split() if not f.endswith(".py")
            and not f.startswith("analysis/figures/")]  # the committed figures: outputs
    assert len(data) > 60, data
    names = set(zipfile.ZipFile(wheel).namelist())
    assert not [f for f in data if f not in names]
    points = zipfile.ZipFile(wheel).read("valvesim-0.1.0.dist-info/entry_points.txt").decode() \
        if "valvesim-0.1.0.dist-info/entry_points.txt" in names else ""
    for group in ("valvesim.commands", "valvesim.after_run"):
        assert f"[{group}]" in points


def test_the_installed_commands_work_outside_the_checkout(installed, tmp_path):
    _, site = installed
    r = _valvesim(site, tmp_path, "list")
    assert r.returncode == 0 and "benchmarks: " in r.stdout, r.stderr
    r = _valvesim(site, tmp_path, "regress", "two_mass", "--until", "1")
    assert r.returncode == 0 and "1 of 1 passed" in r.stdout, r.stdout + r.stderr
    r = _valvesim(site, tmp_path, "validate", "valve_turn")
    assert r.returncode == 0 and ": ok: 10 units" in r.stdout, r.stderr
    assert str(site) in r.stdout  # the installed scenario, not the checkout's
    r = _valvesim(site, tmp_path, "skill", str(site / "models" / "controller" / "skill.json"),
                  "--demos", str(site / "models" / "controller" / "demos"))
    assert r.returncode == 0 and "match the skill's SHA-256" in r.stdout, r.stdout + r.stderr
    r = _valvesim(site, tmp_path, "figures", "--help")
    assert r.returncode == 0


def test_what_needs_a_checkout_is_refused_in_one_paragraph(installed, tmp_path):
    _, site = installed
    r = _valvesim(site, tmp_path, "bench", "master", "--quick")
    assert r.returncode == 2, r.stdout + r.stderr
    assert "come with a source checkout" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
