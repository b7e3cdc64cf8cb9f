"""The panel unit: the scene's frames (DESIGN 4.3, issue 12), core and FMU."""
import math

import numpy as np
import pytest

from models.lib.gnc import Rzyx
from models.panel import UNIT
from models.lib.valve_task import panel_rotation
from orchestrator.api import run
from conftest import read_trace


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.0, math.pi])
def test_the_panel_faces_the_vehicle_that_faces_it(heading):
    R = panel_rotation(heading)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)
    forward = np.array([math.cos(heading), math.sin(heading), 0.0])  # the vehicle's x axis
    np.testing.assert_allclose(R[:, 2], -forward, atol=1e-15)        # the face toward it
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-15)      # y up
    np.testing.assert_allclose(R[:, 0], Rzyx(0, 0, heading)[:, 1], atol=1e-15)  # x starboard


@pytest.mark.parametrize("heading", [0.0, 0.4, -1.3])
def test_valve_frames_point_along_the_approach_and_their_roll_is_the_handle(heading):
    angles = np.array([0.0, 0.3, math.pi / 2, -1.0])
    core, out = UNIT.make_core({"panel_heading": heading, "handle_angle_0": angles,
                                "panel_position": np.array([5.0, -1.0, 2.0])})
    P = out["panel_pose"]
    Rp = Rzyx(*P[3:])
    np.testing.assert_allclose(Rp, panel_rotation(heading), atol=1e-12)  # the pose's angles
    poses = out["valve_pose"].reshape(4, 6)
    for k in range(4):
        Rv = Rzyx(*poses[k, 3:])
        x = Rv[:, 0]
        np.testing.assert_allclose(x, [math.cos(heading), math.sin(heading), 0], atol=1e-12)
        # 0.11 m along the approach from the handle's centre is the panel's face
        assert (poses[k, :3] + 0.11 * x - P[:3]) @ Rp[:, 2] == pytest.approx(0.0, abs=1e-12)
        # the bar (the frame's y axis) tilts with the handle angle: horizontal at 0
        assert Rv[2, 1] == pytest.approx(math.sin(angles[k]), abs=1e-12)
        assert poses[k, 3] == pytest.approx(angles[k], abs=1e-12)
        assert poses[k, 5] == pytest.approx(heading, abs=1e-12)
    # DESIGN 4.3's layout: three valves in the lower row 0.25 m apart, one above the middle
    c = [Rp.T @ (poses[k, :3] - P[:3]) for k in range(4)]
    np.testing.assert_allclose(c[1] - c[0], [0.25, 0, 0], atol=1e-12)
    np.testing.assert_allclose(c[3] - c[1], [0.25, 0, 0], atol=1e-12)
    np.testing.assert_allclose(c[2] - c[1], [0, 0.25, 0], atol=1e-12)
    assert c[2][1] > c[1][1] and poses[2, 2] < poses[1, 2]  # "up" is up: smaller depth


def test_panel_fmu_gives_its_core_s_numbers_and_follows_a_turned_handle(write, tmp_path):
    write("system.toml", '[master]\nbase_step = 0.1\n[units.panel]\nfmu = "panel"\n')
    sc = write("scenario.toml", """
        system = "system.toml"
        duration = 1.0
        [set]
        "panel.panel_heading" = 0.5
        [[events]]
        time = 0.5
        variable = "panel.handle_angle_0[2]"
        action = "override"
        value = 1.2
    """)
    assert run(sc, out=tmp_path / "r").status == "completed"
    tr = read_trace(tmp_path / "r" / "trace.csv")
    core, out = UNIT.make_core({"panel_heading": 0.5})
    for i in range(24):
        assert tr[f"panel.valve_pose[{i + 1}]"][0] == out["valve_pose"][i]
    roll2 = tr["panel.valve_pose[10]"]  # valve 2's roll
    assert roll2[0] == 0.0 and roll2[-1] == 1.2
    assert tr["panel.handle_angle[2]"][-1] == 1.2
