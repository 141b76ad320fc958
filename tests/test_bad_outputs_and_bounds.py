"""A bad-input audit's findings, one case each: outputs that cannot be written
are refused before any work (exit 2, nothing left behind), files that hold
numbers beyond a float's range, malformed coefficient files, values no boat
has, and a boat that does not move forward get one line and the right exit
status, no traceback."""
import json
import os
import shutil

import pytest

import fuzzing
from rowsim import api, cosim, fmu_build, hull_bem, olympic
from rowsim.cli import main
from rowsim.errors import ScenarioError
from rowsim.paths import LW1X_RACE as LW1X, STUDIES


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line(code, err, *needles, status=2):
    assert code == status, err
    fuzzing.verdict(code, "", err)
    for n in needles:
        assert n in err, (n, err)


@pytest.fixture
def folder(tmp_path):
    for name in ("lw1x_race.toml", "lw1x_race.hydro.json"):
        shutil.copy(os.path.join(STUDIES, name), tmp_path / name)
    return tmp_path


@pytest.fixture
def no_work(monkeypatch):
    """Make every long job fail loudly: a refused output must be refused first."""
    def boom(*a, **k):
        raise AssertionError("the job ran before its output was checked")
    for mod, name in ((api, "simulate"), (api, "run_race"), (hull_bem, "compute"),
                      (cosim, "export_ssp"), (fmu_build, "build_all")):
        monkeypatch.setattr(mod, name, boom)


@pytest.mark.parametrize("argv, needle", [
    (["simulate", LW1X, "--out", "{file}"], "exists and is not a folder"),
    (["race", LW1X, "--out", "{file}"], "exists and is not a folder"),
    (["build-fmus", "--out", "{file}"], "exists and is not a folder"),
    (["export-ssp", LW1X, "--out", "{dir}"], "is a folder; name the file to write"),
    (["export-fmu", LW1X, "--out", "{dir}"], "is a folder; name the file to write"),
    (["hull", LW1X, "--out", "{dir}"], "is a folder; name the file to write"),
    (["export-ssp", LW1X, "--out", "{dir}/missing/x.ssp"], "no folder"),
    (["hull", LW1X, "--out", "{dir}/missing/x.json"], "no folder"),
])
def test_an_output_that_cannot_be_written_is_refused_before_the_run(tmp_path, capsys, no_work, argv, needle):
    (tmp_path / "a_file").write_text("x")
    argv = [a.format(file=str(tmp_path / "a_file"), dir=str(tmp_path)) for a in argv]
    before = sorted(os.listdir(tmp_path))
    code, out, err = run(capsys, *argv)
    one_line(code, err, "--out", needle)
    assert out == "" and sorted(os.listdir(tmp_path)) == before


@pytest.mark.skipif(os.geteuid() == 0 and not os.path.isdir("/proc/self"), reason="needs /proc")
def test_a_place_where_no_file_can_be_made_is_refused(capsys, no_work):
    # /proc takes no new files, whoever asks (os.access says yes to root)
    code, out, err = run(capsys, "simulate", LW1X, "--out", "/proc/rowsim-out")
    one_line(code, err, "--out /proc/rowsim-out", "cannot write in /proc")


@pytest.mark.parametrize("argv, needle", [
    (["--cadences=30,nan"], "every cadence must be above 0"),
    (["--cadences=30,inf"], "every cadence must be above 0"),
    (["--cadences=30,1e300"], "every cadence must be above 0"),
    (["--cadences=30,30"], "two different cadences"),
    (["--panels-length", "100000", "--panels-girth", "100000"], "at most 20000 panels"),
])
def test_bad_hull_options_exit_2_before_the_solver(capsys, no_work, argv, needle):
    code, out, err = run(capsys, "hull", LW1X, *argv)
    one_line(code, err, needle)


def test_numbers_beyond_a_float_in_crew_athlete_and_results_files(tmp_path, capsys):
    huge = "9" * 400
    crew = tmp_path / "crew.toml"
    crew.write_text(f'[[rower]]\nname = "A"\nmass = {huge}\nstature = 1.7\npeak_force = 500.0\n')
    code, out, err = run(capsys, "simulate", LW1X, "--crew", str(crew), "--engine", "batch")
    one_line(code, err, "crew.toml: rower[1].mass", "positive finite number")
    text = open(os.path.join(STUDIES, "athletes", "elite_men.toml")).read()
    for key in ("mass", "rower_power"):
        athletes = tmp_path / f"men_{key}.toml"
        lines = [f"{key} = {huge}" if line.startswith(f"{key} = ") else line for line in text.splitlines()]
        athletes.write_text("\n".join(lines) + "\n")
        with pytest.raises(ScenarioError, match=f"athlete.{key}"):
            olympic.load_athletes(str(athletes))
    for bad in ("6:3_0.74", "99999999999999999999999:30.74", "-6:30"):
        with pytest.raises(ScenarioError, match="expected a time"):
            olympic.parse_time(bad, "results.toml", "event.M1x.world_best")
    assert olympic.parse_time("6:30.74", "results.toml", "k") == pytest.approx(390.74)


@pytest.mark.parametrize("change, needle", [
    (lambda d: d.update(boat_file=1), "boat_file: expected the boat file's name"),
    (lambda d: d.pop("frequencies"), "frequencies: missing key"),
    (lambda d: d.update(frequencies=1.0), "frequencies: expected an array of shape (n)"),
    (lambda d: d.update(frequencies=[]), "at least two frequencies"),
    (lambda d: d.update(frequencies=d["frequencies"][::-1]), "positive and ascending"),
    (lambda d: d["added_mass"][3][1].__setitem__(1, float("nan")), "added_mass: every value must be finite"),
    (lambda d: d["radiation_damping"][0].__setitem__(0, []), "radiation_damping: expected an array"),
])
def test_a_malformed_coefficient_file_is_named_with_its_key(folder, capsys, change, needle):
    path = folder / "lw1x_race.hydro.json"
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    code, out, err = run(capsys, "posture", str(folder / "lw1x_race.toml"))
    one_line(code, err, "lw1x_race.toml: hydrodynamics.coefficients: lw1x_race.hydro.json", needle)


def test_a_coefficient_file_that_is_no_file_is_refused_unread(capsys):
    code, out, err = run(capsys, "posture", LW1X, "--set", "hydrodynamics.coefficients=/dev/zero")
    one_line(code, err, "hydrodynamics.coefficients", "/dev/zero is not a file")


@pytest.mark.parametrize("setting, needle", [
    ("rigging.oar_length=1e300", "rigging.oar_length: must be < 10"),
    ("crew.mass=1e-300", "crew.mass: must be >= 20"),
    ("hull.mass=1e300", "hull.mass: must be <= 1000"),
    ("simulation.output_rate=1e6", "simulation.output_rate: must be <= 1000"),
    ("simulation.rtol=1e300", "simulation.rtol: must be < 0.1"),
    ("technique.fx_max=1e9", "technique.fx_max: must be <= 20000"),
])
def test_values_no_boat_has_are_refused(capsys, setting, needle):
    code, out, err = run(capsys, "simulate", LW1X, "--json", "--set", setting)
    one_line(code, err, LW1X, needle)


def test_a_boat_with_no_seat_names_the_seat_table(folder, capsys):
    path = folder / "lw1x_race.toml"
    text = path.read_text()
    start = text.index("[seat.1]")
    end = text.index("\n[", start + 1)
    path.write_text(text[:start] + "[seat]\n" + text[end + 1:])     # an empty seat table
    code, out, err = run(capsys, "posture", str(path))
    one_line(code, err, "lw1x_race.toml: seat: no seat")


def test_a_boat_that_does_not_move_forward_has_no_race_time(capsys):
    code, out, err = run(capsys, "simulate", LW1X, "--json", "--set", "technique.fx_max=1e-3")
    one_line(code, err, "does not move forward", status=1)
    assert out == ""


def test_a_crew_curve_beyond_any_oarlock_is_refused(tmp_path, capsys):
    (tmp_path / "curve.csv").write_text("angle_deg,force_N\n" + "".join(
        f"{a},{1e9 * (1 - (a / 45.0) ** 2):.6g}\n" for a in range(-45, 46, 5)))
    (tmp_path / "crew.toml").write_text('[[rower]]\nname = "A"\nmass = 60.0\nstature = 1.72\n'
                                        'force_curve = "curve.csv"\n')
    code, out, err = run(capsys, "simulate", LW1X, "--crew", str(tmp_path / "crew.toml"), "--engine", "batch")
    one_line(code, err, "curve.csv: line", "at most 10000 N")


def test_fmu_folders_and_steps_are_checked(tmp_path, capsys, no_work):
    code, out, err = run(capsys, "export-ssp", LW1X, "--out", str(tmp_path / "x.ssp"), "--step", "1e300")
    one_line(code, err, "--step must be a macro step above 0 and at most 0.1 s")
    assert not os.listdir(tmp_path)


def test_a_missing_or_garbage_fmu_folder_is_refused(tmp_path, capsys):
    from rowsim import api as rapi
    b = rapi.build_boat(rapi.load_scenario(LW1X))
    with pytest.raises(Exception, match="no such folder"):
        cosim.export_ssp(b, str(tmp_path / "a.ssp"), fmu_dir=str(tmp_path / "nowhere"))
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    for unit in cosim.UNITS:
        (garbage / fmu_build.fmu_file_name(unit)).write_bytes(os.urandom(256))
    code, out, err = run(capsys, "export-ssp", LW1X, "--out", str(tmp_path / "b.ssp"), "--fmus", str(garbage))
    one_line(code, err, "--fmus", "is not an FMU")
    assert sorted(os.listdir(tmp_path)) == ["garbage"]


@pytest.mark.dask
def test_an_unreachable_scheduler_leaves_no_study_folder(tmp_path, capsys):
    study = tmp_path / "mini.toml"
    text = open(os.path.join(STUDIES, "lw1x_paper.toml")).read()
    study.write_text(text.replace('scenario = "lw1x_race.toml"', f'scenario = "{LW1X}"')
                     .replace("samples = 256", "samples = 8").replace("orders = [1, 2, 3]", "orders = [1]"))
    out = tmp_path / "st"
    code, stdout, err = run(capsys, "study", str(study), "--executor", "dask", "--scheduler",
                            "tcp://127.0.0.1:1", "--out", str(out))
    one_line(code, err, "cannot reach the Dask scheduler")
    assert not out.exists()
