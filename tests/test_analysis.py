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
