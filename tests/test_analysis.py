"""Analysis: traces read back as recorded, plots carry the recorded data."""
import numpy as np
import pytest

from analysis.traces import load_trace, plot_signals
from orchestrator.api import run


def test_plot_signals_draws_the_recorded_data(tmp_path):
    run("two_mass", out=tmp_path / "r", sets=["duration=2.0"])
    tr = load_trace(tmp_path / "r")
    fig = plot_signals(tmp_path / "r", ["mass*.x"])
    lines = [l for ax in fig.axes for l in ax.get_lines()]
    assert [l.get_label() for l in lines] == ["mass1.x", "mass2.x"]
    np.testing.assert_array_equal(lines[0].get_ydata(), tr["mass1.x"])
    fig.savefig(tmp_path / "plot.png")
    assert (tmp_path / "plot.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="no recorded signal matches"):
        plot_signals(tmp_path / "r", ["nothing.*"])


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
