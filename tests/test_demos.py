"""Demonstration files (models/lib/demos.py) and `valvesim learn`."""
import json
import math

import numpy as np
import pytest

from models.lib.demos import DemoError, align_rolls, check_hashes, read_demo, write_demo
from models.lib.dmp import DMP
from orchestrator.cli import main
from test_dmp import approaches


def six_d(seed=3, n=5):
    return approaches(D=6, n=n, seed=seed)


def write_all(folder, demos):
    folder.mkdir(parents=True, exist_ok=True)
    for k, (t, x) in enumerate(demos):
        write_demo(folder / f"demo_{k + 1}.csv", t, x)


def test_a_demonstration_round_trips_exactly(tmp_path):
    t, x = six_d(n=1)[0]
    write_demo(tmp_path / "d.csv", t, x, comment="synthetic")
    t2, x2 = read_demo(tmp_path / "d.csv")
    assert np.array_equal(t2, t - t[0]) and np.array_equal(x2, x)


GOOD = "# frame: valve\n# units: s, m, m, m, rad, rad, rad\nt,x,y,z,roll,pitch,yaw\n"
ROWS = "".join(f"{0.1 * k},{k},0,0,0,0,0\n" for k in range(12))


@pytest.mark.parametrize("text, what", [
    (GOOD.replace("t,x,y,z,roll,pitch,yaw", "t,x,y,z,roll,pitch") + ROWS,
     "columns t,x,y,z,roll,pitch; allowed: t,x,y,z,roll,pitch,yaw"),
    (GOOD + ROWS.replace("0.5,5,0,0,0,0,0", "0.5,nan,0,0,0,0,0"), "line 9: a value that is "
     "not finite"),
    (GOOD + ROWS[:ROWS.index("0.5")], "5 samples; allowed: at least 10"),
    (GOOD.replace("valve", "world") + ROWS, "frame 'world'; allowed: 'valve'"),
    (GOOD.replace("rad, rad, rad", "deg, deg, deg") + ROWS, "units 's, m, m, m, deg, deg, deg'"),
    (GOOD + ROWS.replace("0.30000000000000004,3", "0.1,3"), "time does not increase"),
    (GOOD + ROWS.replace("0.2,2,0,0,0,0,0", "0.2,2,0,0"), "line 6: 4 values, the header has 7"),
    (GOOD + ROWS.replace("0.2,2,", "0.2,two,"), "line 6: a value that is not a number"),
    (ROWS, "no '# frame: valve' line"),
    ("", "no '# frame: valve' line"),
])
def test_bad_demonstrations_are_refused_with_the_file_and_the_problem(tmp_path, text, what):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(DemoError) as e:
        read_demo(f)
    assert str(e.value).startswith(f"{f}: ") and what in str(e.value), str(e.value)


def test_rolls_are_aligned_modulo_pi():
    demos = six_d()
    flipped = [(t, x.copy()) for t, x in demos]
    flipped[2][1][:, 3] += math.pi
    flipped[4][1][:, 3] -= 2 * math.pi
    aligned = align_rolls(flipped)
    for (t, a), (_, b) in zip(aligned, demos):
        np.testing.assert_allclose(a, b, atol=1e-12)


def test_learn_writes_a_skill_that_reproduces_the_demonstrations(tmp_path, capsys):
    demos = six_d()
    write_all(tmp_path / "demos", demos)
    out = tmp_path / "skill.json"
    assert main(["learn", str(tmp_path / "demos"), "--states", "25", "--out", str(out)]) == 0
    assert "25 states" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert sorted(doc["demonstrations"]) == [f"demo_{k}.csv" for k in range(1, 6)]
    skill = DMP.loads(out.read_text())
    assert skill.blocks == ((0, 1, 2), (3, 4, 5))
    direct = DMP(blocks=((0, 1, 2), (3, 4, 5))).fit(
        [read_demo(tmp_path / "demos" / f"demo_{k}.csv") for k in range(1, 6)])
    assert np.array_equal(skill.mu_x_, direct.mu_x_)  # the command learns what the API does
    # again, bit for bit; and refused without --force
    again = tmp_path / "again.json"
    assert main(["learn", str(tmp_path / "demos"), "--out", str(again)]) == 0
    assert again.read_bytes() == out.read_bytes()
    assert main(["learn", str(tmp_path / "demos"), "--out", str(out)]) == 2
    assert "exists; allowed: a new file, or --force" in capsys.readouterr().err
    # a changed demonstration: the skill warns
    f = tmp_path / "demos" / "demo_2.csv"
    f.write_text(f.read_text() + "\n")
    warn = check_hashes(out, doc["demonstrations"], tmp_path / "demos")
    assert len(warn) == 1 and "demo_2.csv changed since the skill was learned" in warn[0]


def test_learn_refuses_bad_folders_and_files_in_one_line(tmp_path, capsys):
    assert main(["learn", str(tmp_path / "none"), "--out", str(tmp_path / "s.json")]) == 2
    assert "not a folder; allowed: a folder of demonstration CSVs" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["learn", str(tmp_path / "empty"), "--out", str(tmp_path / "s.json")]) == 2
    assert "holds no .csv demonstrations" in capsys.readouterr().err
    write_all(tmp_path / "d", six_d(n=2))
    (tmp_path / "d" / "demo_3.csv").write_text(GOOD + "".join(ROWS.splitlines(True)[:3]))
    assert main(["learn", str(tmp_path / "d"), "--out", str(tmp_path / "s.json")]) == 2
    err = capsys.readouterr().err
    assert "demo_3.csv: " in err and "samples; allowed: at least 10" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert main(["learn", str(tmp_path / "d"), "--out", str(tmp_path / "s.txt")]) == 2
    assert main(["learn", str(tmp_path / "d"), "--out", str(tmp_path / "s.json"),
                 "--states", "0"]) == 2
    assert not (tmp_path / "s.json").exists()
