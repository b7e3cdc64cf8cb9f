"""The command line: run, validate, info, list, build, bench; Ctrl-C keeps partial results."""
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator.cli import main
from conftest import read_trace


def test_run_writes_the_results_folder_and_prints_a_summary(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "two_mass", "--out", str(out), "--set", "duration=2.0"]) == 0
    text = capsys.readouterr().out
    assert "status: completed" in text and str(out) in text and "peak_x1_m = " in text
    assert re.search(r"start-up [\d.e-]+ s \([\d.]+ s from the process.s start\), loop [\d.e-]+ s",
                     text), text
    for f in ("scenario.toml", "system.toml", "trace.csv", "metrics.json", "log.txt"):
        assert (out / f).is_file()
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "completed" and m["steps"] == 2000 and m["sim_time_s"] == 2.0
    assert m["wall_time_s"] > 0 and m["peak_x1_m"] == pytest.approx(0.1, abs=0.05)
    tr = read_trace(out / "trace.csv")
    assert tr["time"][-1] == 2.0 and len(tr["time"]) == 201  # every 10 base steps
    assert main(["plot", str(out), "--signals", "mass*.x"]) == 0
    assert (out / "trace.png").stat().st_size > 10_000
    assert main(["plot", str(tmp_path)]) == 2
    capsys.readouterr()
    # --quiet: nothing on stdout or stderr
    assert main(["run", "two_mass", "--out", str(tmp_path / "q"), "--set", "duration=0.5",
                 "--quiet"]) == 0
    assert capsys.readouterr() == ("", "")
    log = (tmp_path / "q" / "log.txt").read_text().splitlines()
    assert log[-1].endswith("[master] [OK] status: completed")


def test_validate_info_list_build(capsys, c_fmu):
    assert main(["validate", "two_mass"]) == 0
    assert "ok: 2 units (mass1, mass2)" in capsys.readouterr().out
    assert main(["info", "oscillator"]) == 0
    out = capsys.readouterr().out
    assert "x_other     input      Real  m" in out and "[source: chosen (unit benchmark)]" in out
    assert main(["info", str(c_fmu)]) == 0
    assert "fault_mode" in capsys.readouterr().out
    assert main(["info", "two_mass"]) == 0
    out = capsys.readouterr().out
    assert "order mass1 -> mass2" in out and "mass1.x -> mass2.x_other" in out
    assert main(["list"]) == 0
    listed = capsys.readouterr().out
    from orchestrator.config import SCENARIOS_DIR
    files = sorted(f.stem for f in SCENARIOS_DIR.glob("*.toml"))
    assert {"station_keeping", "surge_step", "two_mass"} <= set(files)
    assert "scenarios:  " + ", ".join(files) in listed
    assert main(["build"]) == 0
    assert "up to date" in capsys.readouterr().out


def test_bench_master_prints_figures_beside_their_baselines(capsys):
    assert main(["bench", "master", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "master overhead per unit-step" in out and "fmpy FMU2Slave" in out
    assert "extra over calling its core directly" in out
    assert main(["bench", "nothing"]) == 2


@pytest.mark.parametrize("name, figures", [
    ("vehicle", ["vehicle core step, compiled kernel", "the same step by the numpy reference"]),
    ("arm", ["forward kinematics, closed form", "the generic DH chain", "analytic position IK",
             "reachable targets (analytic IK)", "targets beyond reach (NLP)"]),
    ("navigation", ["predict [us]", "camera update", "predict plus a camera update [us]"])])
def test_unit_benchmarks_print_their_figures_and_ratios(capsys, name, figures):
    """Speed is not asserted here (benchmarks measure it): each figure is printed with a
    baseline from the same run, a ratio and its budget."""
    import re
    assert main(["bench", name, "--quick"]) == 0
    out = capsys.readouterr().out
    for f in figures:
        assert f in out
    rows = [ln for ln in out.splitlines() if "budget" not in ln and re.search(r"<= [\d.]+", ln)]
    assert rows and all(re.search(r"\s[\d.]+\s+[\d.]+\s+[\d.]+\s+<=", r) for r in rows)


def test_ctrl_c_flushes_the_partial_results(tmp_path):
    out = tmp_path / "r"
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator.cli", "run", "two_mass", "--out", str(out),
         "--set", "duration=100000.0", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        cwd=Path(__file__).resolve().parent.parent)
    trace = out / "trace.csv"
    deadline = time.time() + 60
    while time.time() < deadline:  # wait until rows have been flushed
        if trace.is_file() and trace.stat().st_size > 2000:
            break
        time.sleep(0.1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"].startswith("interrupted at t = ")
    tr = read_trace(trace)
    assert len(tr["time"]) > 10 and tr["time"][-1] == pytest.approx(m["sim_time_s"], abs=0.01)
    lines = trace.read_text().splitlines()
    assert all(len(line.split(",")) == len(lines[0].split(",")) for line in lines)


def test_runs_longer_than_a_second_show_a_progress_bar(tmp_path, capsys):
    assert main(["run", "two_mass", "--out", str(tmp_path / "r"), "--set", "duration=80.0"]) == 0
    err = capsys.readouterr().err
    assert "step/s" in err and "80000" in err  # tqdm's bar: rate and total
    assert main(["run", "two_mass", "--out", str(tmp_path / "q"), "--set", "duration=1.0"]) == 0
    assert "step/s" not in capsys.readouterr().err  # short runs print no bar


def test_a_closed_pipe_ends_the_command_quietly(monkeypatch, capsys):
    class ClosedPipe:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            pass

    monkeypatch.setattr("sys.stdout", ClosedPipe())
    assert main(["info", "g500_arm"]) == 141  # as `valvesim info g500_arm | head -1`
    assert capsys.readouterr().err == ""


def test_version_list_a_bom_and_metrics_printed_for_people(capsys, tmp_path):
    """--version; `list` names the sweeps and the benchmarks too; a TOML file that starts with
    a byte-order mark is told so (not "Invalid statement"); printed metrics read as numbers
    people write (90, not 90.00000000000101), true/false for a Boolean's, none for a missing
    one."""
    from orchestrator.cli.running import value_text
    from orchestrator.sweep import SWEEPS_DIR
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and re.fullmatch(r"valvesim \d+\.\d+\.\d+.*\n",
                                              capsys.readouterr().out)
    assert main(["list"]) == 0
    listed = capsys.readouterr().out
    sweeps = sorted(p.stem for p in SWEEPS_DIR.glob("*.toml"))
    assert "sweeps:     " + ", ".join(sweeps) in listed
    assert re.search(r"benchmarks: .*master.*vehicle", listed)
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b'\xef\xbb\xbfsystem = "two_mass"\nduration = 1.0\n')
    assert main(["validate", str(bom)]) == 2
    assert f"{bom}: starts with a UTF-8 byte-order mark" in capsys.readouterr().err
    assert value_text(90.00000000000101) == "90" and value_text(0.1 + 0.2) == "0.3"
    assert value_text(None) == "none" and value_text(True) == "true"
    assert value_text(1.0, boolean=True) == "true" and value_text(0.0, boolean=True) == "false"
    assert value_text({"unit": "a", "time_s": 1.0000000000000002}) == "unit a, time_s 1"
    sc = tmp_path / "sc.toml"
    sc.write_text('system = "two_mass"\nduration = 0.5\n[metrics]\nx_final = "final(mass1.x)"\n'
                  'peak = "max(mass1.x)"\n')
    assert main(["run", str(sc), "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    shown = re.search(r"  x_final = (\S+)\n", out)[1]
    assert len(shown.lstrip("-").replace(".", "").lstrip("0")) <= 10, shown  # 10 digits
    assert "  peak = 0.1\n" in out


def test_a_benchmark_over_its_budget_says_so_and_exits_3_with_strict(capsys, monkeypatch):
    import benchmarks as bench
    verdicts = {"fine": True, "slow": False, "free": None}
    monkeypatch.setattr(bench, "BENCHMARKS", {n: f"fake:{n}" for n in verdicts})
    monkeypatch.setattr(bench, "load", lambda name: (
        lambda quick=False, out=None, v=verdicts[name]: {"within_budget": v}))
    assert main(["bench", "slow"]) == 0
    assert "slow: OVER BUDGET: a figure above is outside its budget (exit 0; --strict exits 3)" \
        in capsys.readouterr().out
    assert main(["bench", "slow", "--strict"]) == 3
    assert main(["bench", "fine", "--strict"]) == 0
    assert "fine: every figure within its budget" in capsys.readouterr().out
    assert main(["bench", "free", "--strict"]) == 0
    assert "free: no budget to hold its figures to" in capsys.readouterr().out


def test_info_on_a_system_lists_every_problem_validate_lists(tmp_path, capsys):
    """info once stopped at the system file's first kind of problem (one of five)."""
    (tmp_path / "sys.toml").write_text(
        '[master]\nbase_step = 0.01\ncolour = "red"\n[units.a]\nfmu = "oscillator"\n'
        'parameters = { mass = -1.0, stiffnes = 3.0 }\n[units.b]\nfmu = "oscilator"\n'
        '[[connections]]\nfrom = "a.x"\nto = "a.nothing"\n')
    (tmp_path / "sc.toml").write_text('system = "sys.toml"\nduration = 1.0\n')
    assert main(["info", str(tmp_path / "sys.toml")]) == 2
    info = capsys.readouterr().err
    assert main(["validate", str(tmp_path / "sc.toml")]) == 2
    validate = capsys.readouterr().err
    assert info.startswith("valvesim: 5 problems found before the run:"), info
    assert sorted(info.splitlines()[1:]) == sorted(validate.splitlines()[1:])


def test_a_package_above_adds_its_commands_and_after_run_hooks_by_entry_points(
        tmp_path, monkeypatch, capsys):
    """orchestrator.plugins: a user's module named by a ``valvesim.commands`` entry point adds
    its subcommand (listed in --help, run by main) and its ``listing`` row; one named by
    ``valvesim.after_run`` is called after every run, its line in the run's summary. The
    built-in plugins (the valve task's, plot, bench) stay."""
    from importlib.metadata import EntryPoint
    from orchestrator import plugins
    (tmp_path / "my_plugin.py").write_text(
        "def add_commands(sub):\n"
        "    p = sub.add_parser('hello', help='say hello')\n"
        "    p.add_argument('--name', default='world')\n"
        "    p.set_defaults(func=lambda args: print(f'hello {args.name}') or 0)\n"
        "def listing():\n"
        "    return [('greetings', ['hello'])]\n"
        "def after(plan, out, options):\n"
        "    return f'after-run: {plan.system.path.stem} into {out.name}'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    real = plugins.entry_points

    def with_mine(group):
        mine = {plugins.COMMANDS: [EntryPoint("zz_mine", "my_plugin", group)],
                plugins.AFTER_RUN: [EntryPoint("zz_mine", "my_plugin:after", group)]}
        return list(real(group=group)) + mine.get(group, [])
    monkeypatch.setattr(plugins, "entry_points", with_mine)
    assert main(["hello", "--name", "diver"]) == 0
    assert capsys.readouterr().out == "hello diver\n"
    with pytest.raises(SystemExit):
        main(["--help"])
    shown = capsys.readouterr().out
    assert "say hello" in shown and "learn" in shown and "bench" in shown and "plot" in shown
    assert main(["list"]) == 0
    assert "greetings:  hello\n" in capsys.readouterr().out
    assert main(["run", "two_mass", "--out", str(tmp_path / "r"), "--set", "duration=0.1"]) == 0
    assert "after-run: two_mass into r\n" in capsys.readouterr().out


def test_a_broken_plugin_is_left_out_with_a_warning_naming_it(tmp_path, monkeypatch, capsys):
    """A plugin that cannot be imported, one whose command name is taken (``run``) and an
    after-run hook that raises: each is one warning line naming its entry point; every other
    command still works, and the run's results are written."""
    from importlib.metadata import EntryPoint
    from orchestrator import plugins
    (tmp_path / "clashing_plugin.py").write_text(
        "def add_commands(sub):\n    sub.add_parser('run')\n"
        "def hook(plan, out, options):\n    raise RuntimeError('no disk')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    real = plugins.entry_points

    def with_broken(group):
        mine = {plugins.COMMANDS: [EntryPoint("zz_missing", "no_such_module_x", group),
                                   EntryPoint("zz_clash", "clashing_plugin", group)],
                plugins.AFTER_RUN: [EntryPoint("zz_hook", "clashing_plugin:hook", group)]}
        return list(real(group=group)) + mine.get(group, [])
    monkeypatch.setattr(plugins, "entry_points", with_broken)
    assert main(["list"]) == 0
    out, err = capsys.readouterr()
    assert "benchmarks: " in out and "Traceback" not in err
    lines = sorted(err.strip().splitlines())
    assert len(lines) == 2, lines
    assert lines[0].startswith("valvesim: warning: the plugin zz_clash = 'clashing_plugin' "
                               "(entry point group valvesim.commands) cannot add its commands")
    assert "zz_missing = 'no_such_module_x'" in lines[1] and "cannot be loaded" in lines[1]
    assert all(ln.endswith("left out") for ln in lines)
    assert main(["run", "two_mass", "--out", str(tmp_path / "r"), "--set", "duration=0.1"]) == 0
    err = capsys.readouterr().err
    assert "the plugin zz_hook = 'clashing_plugin:hook' (entry point group valvesim.after_run) " \
        f"failed after the run into {tmp_path / 'r'}: RuntimeError: no disk; left out" in err
    assert (tmp_path / "r" / "metrics.json").is_file()


def test_every_registered_benchmark_names_a_function_and_bench_list_shows_it(capsys):
    import benchmarks as bench
    found = bench.find()
    assert sorted(found) == sorted(bench.BENCHMARKS) and len(found) == 12
    assert all(callable(f) and f.__module__.startswith("benchmarks.") for f in found.values())
    assert main(["bench", "--list"]) == 0
    assert "dmp        benchmarks.controller:run_dmp_bench\n" in capsys.readouterr().out
