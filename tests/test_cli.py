"""The rowsim command line: bad input, divergence, outputs (issue 2 items 5 and 8)."""
import json
import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

from rowsim.paths import LW1X_RACE as LW1X, M4_RACE as M4
from rowsim.cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the checkout


def run_cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path, text, name="boat.toml"):
    """The edited boat file, with the hull coefficient file it names beside it."""
    p = tmp_path / name
    p.write_text(text)
    hydro = os.path.join(os.path.dirname(LW1X), "lw1x_race.hydro.json")
    shutil.copy(hydro, tmp_path / "lw1x_race.hydro.json")
    return str(p)


def edited(tmp_path, old, new):
    text = open(LW1X).read()
    assert old in text
    return write(tmp_path, text.replace(old, new, 1))


def assert_one_line_error(code, err, *needles):
    assert code == 2
    lines = [l for l in err.strip().splitlines() if l]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])


@pytest.mark.parametrize("old,new,key", [
    ("mass = 14.0 ", "mass = -1.0 ", "hull.mass"),
    ("mass = 60.0 ", "mass = 0.0 ", "crew.mass"),
    ("cadence = 30.0 ", "cadence = 0.0 ", "technique.cadence"),
    ("cadence = 30.0 ", 'cadence = "fast" ', "technique.cadence"),
    ("inboard = 0.88 ", "inboard = 2.95 ", "rigging.inboard"),
    ("drive_time_intercept = 1.5089", "drive_time_intercept = 2.5", "technique.cadence"),
    ("stature = 1.72 ", "statue = 1.72 ", "crew.statue"),
    ("[hull.fin]", "[hull.fins]", "hull.fin"),
    ("rig = \"scull\"", "rig = \"canoe\"", "boat.rig"),
    ("legs = [0.0, 0.65, 0.30, 1.0]", "legs = [0.7, 0.65, 0.30, 1.0]", "technique.legs"),
])
def test_bad_values_name_file_and_key(tmp_path, capsys, old, new, key):
    path = edited(tmp_path, old, new)
    out_dir = tmp_path / "out"
    code, out, err = run_cli(capsys, "simulate", path, "--out", str(out_dir))
    assert_one_line_error(code, err, path, key)
    assert not out_dir.exists()          # nothing half-written
    assert out == ""


def test_missing_key(tmp_path, capsys):
    path = edited(tmp_path, "oar_length = 2.88 ", "# oar_length removed ")
    code, _, err = run_cli(capsys, "simulate", path, "--json")
    assert_one_line_error(code, err, path, "rigging.oar_length", "missing")


def test_not_toml_and_missing_file(tmp_path, capsys):
    path = write(tmp_path, "this is [not toml")
    code, _, err = run_cli(capsys, "simulate", path, "--json")
    assert_one_line_error(code, err, path, "TOML")
    code, _, err = run_cli(capsys, "simulate", str(tmp_path / "nope.toml"), "--json")
    assert_one_line_error(code, err, "nope.toml", "no such file")


def test_stray_non_utf8_byte_is_bad_input(tmp_path, capsys):
    """One byte that is not UTF-8 in a scenario or a study file: exit 2, one line."""
    with open(LW1X, "rb") as fh:
        text = fh.read()
    bad = tmp_path / "bad.toml"
    bad.write_bytes(text.replace(b"# ", b"# \xff ", 1))
    code, out, err = run_cli(capsys, "simulate", str(bad), "--json")
    assert_one_line_error(code, err, str(bad), "UTF-8")
    assert out == ""
    study = tmp_path / "study.toml"
    study.write_bytes(b'scenario = "lw1x_race.toml"\nsampler = "sobol\xe9"\n')
    code, out, err = run_cli(capsys, "study", str(study), "--out", str(tmp_path / "out"))
    assert_one_line_error(code, err, str(study), "UTF-8")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("item,key", [
    ("crew.height=1.8", "crew.height"),
    ("seats.1.mass=70", "seats.1.mass"),
    ("crew.mass.x=1", "crew.mass.x"),
    ("crew.mass", "crew.mass"),
])
def test_set_naming_no_key(capsys, item, key):
    code, _, err = run_cli(capsys, "simulate", LW1X, "--json", "--set", item)
    assert_one_line_error(code, err, LW1X, key)


def test_set_with_unphysical_value(capsys):
    code, _, err = run_cli(capsys, "simulate", LW1X, "--json", "--set", "crew.mass=-3")
    assert_one_line_error(code, err, LW1X, "crew.mass")


def test_infeasible_technique(capsys):
    code, _, err = run_cli(capsys, "simulate", LW1X, "--json", "--set", "technique.reach_catch=0.95")
    assert_one_line_error(code, err, LW1X, "technique", "infeasible")


def test_capsize_exits_1_with_time_and_quantity(capsys):
    """No crew balance and an unbalanced crew: the four rolls over."""
    code, out, err = run_cli(capsys, "simulate", M4, "--json", "--set", "crew.balance_stiffness=0",
                             "--set", "crew.balance_damping=0", "--set", "seat.1.mass=95")
    assert code == 1
    assert "roll" in err and "t = " in err and "Traceback" not in err
    assert out == ""


def test_subprocess_exit_status_and_no_traceback(tmp_path):
    path = edited(tmp_path, "mass = 14.0 ", "mass = -1.0 ")
    p = subprocess.run([sys.executable, "-m", "rowsim.cli", "simulate", path],
                       cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "hull.mass" in p.stderr and "Traceback" not in p.stderr


def _plot_data():
    from rowsim import output
    t = np.linspace(0.0, 2.0, 201)
    names = [c for c, _ in output.COLUMNS] + ["oarlock_force_x_1", "oarlock_force_z_1"]
    data = np.column_stack([t] + [np.sin((k + 1) * t) for k in range(len(names) - 1)])
    return names, data


def test_the_plotter_child_draws_what_this_process_would(tmp_path, monkeypatch):
    """start_plotter's child (matplotlib imported while the simulation runs)
    writes the same five PNG files that drawing here writes; a child that has
    died before it is asked leaves them to this process."""
    from rowsim import output
    names, data = _plot_data()
    here = tmp_path / "here"
    here.mkdir()
    draw_here = output._draw_plots
    want = [os.path.basename(p) for p in draw_here(str(here), names, data, 0.0)]
    assert len(want) == 5
    for case in ("child", "dead child", "stuck child"):
        folder = tmp_path / case.replace(" ", "_")
        folder.mkdir()
        output.start_plotter()
        proc = output._plotter[0]
        if case == "child":         # the child has its own copy: drawing here would fail
            monkeypatch.setattr(output, "_draw_plots", lambda *a: pytest.fail("drawn here"))
        elif case == "dead child":
            monkeypatch.setattr(output, "_draw_plots", draw_here)
            proc.kill()
            proc.join()
        else:                       # a child that never answers is killed after the timeout
            monkeypatch.setattr(output, "PLOTTER_TIMEOUT", 0.5)
            os.kill(proc.pid, signal.SIGSTOP)
        paths = output.write_plots(str(folder), names, data, 0.0)
        assert output._plotter is None and not proc.is_alive()
        assert proc.exitcode == (0 if case == "child" else -9)
        assert [os.path.basename(p) for p in paths] == want
        for p in paths:
            assert os.path.dirname(p) == str(folder)
            with open(p, "rb") as fh:
                assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_summary_csv_and_plots(tmp_path, capsys):
    out_dir = tmp_path / "run"
    code, out, err = run_cli(capsys, "simulate", LW1X, "--out", str(out_dir),
                             "--set", "simulation.steady_tolerance=1e-2",
                             "--set", "simulation.averaging_strokes=2")
    assert code == 0, err
    assert "mean surge velocity" in out
    names = sorted(os.listdir(out_dir))
    assert names == ["heave.png", "oarlock_forces.png", "pitch.png", "roll.png",
                     "surge_velocity.png", "timeseries.csv"]
    with open(out_dir / "timeseries.csv") as fh:
        header = fh.readline()
        rows = fh.readlines()
    assert header.startswith("time [s],surge [m]") and "oarlock_force_x_2 [N]" in header
    assert len(rows) > 100
    for png in names[:-1]:
        assert (out_dir / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
