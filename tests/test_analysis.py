"""Analysis: traces read back as recorded, plots carry the recorded data."""
import numpy as np
import pytest

from orchestrator.results_reader import load_trace
from analysis.traces import plot_signals
from orchestrator.api import run


def _panels(fig):
    """{y label: [line labels]} of the visible panels."""
    return {ax.get_ylabel(): [ln.get_label() for ln in ax.get_lines()]
            for ax in fig.axes if ax.get_visible()}


def test_plot_signals_draws_the_recorded_data_one_panel_per_unit_and_physical_unit(tmp_path):
    run("two_mass", out=tmp_path / "r", sets=["duration=2.0"])
    tr = load_trace(tmp_path / "r")
    fig = plot_signals(tmp_path / "r", ["mass*.x", "mass1.v", "mass1.f_ext", "mass1.energy"])
    assert _panels(fig) == {"mass1\n[m]": ["x"], "mass1\n[m/s]": ["v"], "mass1\n[N]": ["f_ext"],
                            "mass1\n[J]": ["energy"], "mass2\n[m]": ["x"]}
    line = next(ax for ax in fig.axes if ax.get_ylabel() == "mass2\n[m]").get_lines()[0]
    np.testing.assert_array_equal(line.get_ydata(), tr["mass2.x"])
    for ax in fig.axes:  # legends outside the data: right of the axes
        leg = ax.get_legend()
        if leg is not None:
            fig.canvas.draw()
            assert leg.get_window_extent().x0 >= ax.get_window_extent().x1
    fig.savefig(tmp_path / "plot.png")
    assert (tmp_path / "plot.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="no recorded signal matches"):
        plot_signals(tmp_path / "r", ["nothing.*"])


def test_plot_of_several_folders_overlays_them_and_names_missing_signals(tmp_path):
    run("two_mass", out=tmp_path / "a", sets=["duration=1.0"])
    run("two_mass", out=tmp_path / "b", sets=["duration=1.0", "mass1.mass=2.0"])
    run("surge_step", out=tmp_path / "c", sets=["duration=0.5"])
    fig, notes = plot_signals([tmp_path / "a", tmp_path / "b", tmp_path / "c"],
                              ["mass1.x", "vehicle.nu[1]"], with_notes=True)
    panels = _panels(fig)
    assert list(panels) == ["mass1\n[m]", "vehicle\n[m/s]"]
    assert len(panels["mass1\n[m]"]) == 2 and panels["mass1\n[m]"][0] == "x"
    a, b = (ln.get_ydata() for ln in fig.axes[0].get_lines())
    assert not np.array_equal(a, b)  # the heavier mass moves otherwise
    assert notes == ["a has no vehicle.nu[1]", "b has no vehicle.nu[1]", "c has no mass1.x"]


def test_a_truncated_or_broken_trace_is_named_with_its_line(tmp_path):
    from orchestrator.results_reader import TraceError
    run("two_mass", out=tmp_path / "r", sets=["duration=0.1"])
    f = tmp_path / "r" / "trace.csv"
    text = f.read_text()
    f.write_text(text[: len(text) - 9])  # the last row cut short
    with pytest.raises(TraceError, match=r"trace.csv: line \d+: cut short"):
        load_trace(tmp_path / "r")
    lines = text.splitlines()
    f.write_text("\n".join(lines[:-1] + [",".join(lines[-1].split(",")[:-2])]) + "\n")
    with pytest.raises(TraceError, match=r"trace.csv: line \d+: \d+ values, the header has"):
        load_trace(tmp_path / "r")
    f.write_text("\n".join(lines[:3] + [lines[3].replace(lines[3].split(",")[1], "abc", 1)])
                 + "\n")
    with pytest.raises(TraceError, match=r"line 4: .*'abc' is not a number"):
        load_trace(tmp_path / "r")
    f.write_text("")
    with pytest.raises(TraceError, match="empty file"):
        load_trace(tmp_path / "r")


def test_step_figures_of_a_second_order_response_match_the_analytic_ones():
    import math
    from analysis.responses import step_figures
    zeta, wn = 0.5, 2.0
    t = np.linspace(0, 20, 200001)
    wd = wn * math.sqrt(1 - zeta ** 2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2)
                                      * np.sin(wd * t))
    f = step_figures(t, 3.0 * y, 3.0)
    assert f.overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)),
                                        abs=1e-6)
    # inside the 2 % band from the settling time on, outside just before it
    assert 0 < f.settling_time < 4.6 / (zeta * wn)
    assert abs(y[t >= f.settling_time] - 1).max() <= 0.02
    assert abs(y[t < f.settling_time][-1] - 1) > 0.02


def test_recovery_time_counts_from_leaving_or_from_a_given_time():
    from orchestrator.results import recovery_time
    t = np.arange(10.0)
    x = np.array([0, 0, 2, 3, 0.5, 2, 0, 0, 0, 0])
    assert recovery_time(t, x, 1.0) == 4.0           # left at t = 2, inside for good at 6
    assert recovery_time(t, x, 1.0, since=1.0) == 5.0
    assert recovery_time(t, x, 5.0) == 0.0
    assert recovery_time(t, np.r_[x[:-1], 9.0], 1.0) is None


def test_response_plots_draw_the_recorded_runs(tmp_path):
    from analysis.responses import plot_station_keeping, plot_surge_step, position_error
    run("station_keeping", out=tmp_path / "sk", sets=["duration=12.0"])
    run("surge_step", out=tmp_path / "ss", sets=["duration=3.0"])
    sk, ss = load_trace(tmp_path / "sk"), load_trace(tmp_path / "ss")
    fig = plot_station_keeping({"a": sk})
    line = fig.axes[0].get_lines()[0]
    np.testing.assert_array_equal(line.get_ydata(), 100 * position_error(sk))
    fig, f = plot_surge_step(ss)
    np.testing.assert_array_equal(fig.axes[0].get_lines()[0].get_ydata(), ss["vehicle.nu[1]"])
    assert f.overshoot < 0.1
