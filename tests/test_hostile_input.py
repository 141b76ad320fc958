"""What fuzzing found (issue 15, item 1), one case each, so that CI keeps them
fixed whatever cases the derandomized fuzz profile happens to draw
(tests/test_fuzz.py). Each: exit 2 (or 1), one line on stderr naming the file
and the key or element, no traceback, nothing written."""
import json
import os
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest

import fuzzing
import rowsim
from rowsim import api, cosim, fmu_build, hull_bem, olympic
from rowsim.cli import main
from rowsim.errors import ScenarioError, UsageError
from rowsim.paths import LW1X_RACE as LW1X, STUDIES

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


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
    for name in ("lw1x_race.toml", "lw1x_race.hydro.json", "lw1x_paper.toml"):
        shutil.copy(os.path.join(STUDIES, name), tmp_path / name)
    return tmp_path


def study_with(folder, old, new):
    text = (folder / "lw1x_paper.toml").read_text()
    assert old in text
    p = folder / "mutant.toml"
    p.write_text(text.replace(old, new, 1))
    return str(p)


def scenario_with(folder, old, new):
    text = (folder / "lw1x_race.toml").read_text()
    assert old in text
    p = folder / "mutant_race.toml"
    p.write_text(text.replace(old, new, 1))
    return str(p)


@pytest.mark.parametrize("old,new,needles", [
    # was AttributeError: 'int' object has no attribute 'items'
    ("seed = 2011", "seed = 2011\nengine = 3", ["engine", "expected a table"]),
    # was "seat.3.oarlock_x: missing key"
    ('key = "technique.cadence"', 'key = "seat.3.mass"', ["inputs[0].key", "no seat 3"]),
    # an order of 10**30: was a 2,000-character line of the number of terms
    ("orders = [1, 2, 3]", "orders = [1000000000000000000000000000000]", ["orders", "1 to 20"]),
    # a design matrix that cannot fit in memory
    ('samples = 256\nseed = 2011\noutputs = ["mean_surge_velocity", "energy_ratio"]\norders = [1, 2, 3]',
     'samples = 900000\nseed = 2011\noutputs = ["mean_surge_velocity"]\norders = [1, 20]',
     ["orders", "GiB design matrix"]),
    ("samples = 256", "samples = 100000000000", ["samples", "at most"]),
    # a spread lost in the mean's rounding: was LinAlgError from the fit
    ("mean = 100.0\nstd = 5.0", "mean = 1e20\nstd = 5.0", ["inputs[2].std", "too small"]),
    ('unit = "kg"', 'unit = "kg"\n[engine]\nsteps_per_stroke = 1000000', ["engine.steps_per_stroke", "at most"]),
    # a NUL byte in the scenario's path: was ValueError: embedded null byte
    ('scenario = "lw1x_race.toml"', 'scenario = "lw1x\\u0000race.toml"', ["scenario", "cannot read"]),
    # nested deeper than tomllib's recursion: was RecursionError
    ("seed = 2011", "seed = 2011\ndeep = " + "[" * 600 + "]" * 600, ["nested too deeply"]),
    # was TypeError (a date is not JSON serializable) writing summary.json
    ('unit = "kg"', "unit = 2011-01-01", ["inputs[3].unit", "expected a string"]),
    # numpy's seeds are 0 to 2**32 - 1: was ValueError from numpy.random.seed
    ("seed = 2011", "seed = -1", ["seed", "from 0 to 4294967295"]),
    ("seed = 2011", "seed = 4294967296", ["seed", "from 0 to 4294967295"]),
])
def test_study_file_findings(folder, capsys, old, new, needles):
    path = study_with(folder, old, new)
    out = folder / "out"
    code, _, err = run(capsys, "study", path, "--out", str(out), "--workers", "1")
    one_line(code, err, path, *needles)
    assert not out.exists()


@pytest.mark.parametrize("old,new,needles", [
    # a 2**70 integer: was OverflowError: int too large to convert to float
    ("mass = 60.0 ", "mass = " + "9" * 400 + " ", ["crew.mass", "out of range"]),
    # a value of 5,000 characters (or nested 200 deep) is shown cut short
    ('sex = "female"', 'sex = "' + "x" * 5000 + '"', ["crew.sex", "..."]),
    ('sex = "female"', "sex = " + "[" * 200 + "]" * 200, ["crew.sex", "..."]),
    ("stations = 80", "stations = 100000000", ["hull.stations", "2000"]),                   # hung
    # a 1e300 m fin: OverflowError from span ** 2 while building the units
    ("span = 0.08 ", "span = 1e300 ", ["cannot be built", "OverflowError"]),
    ("averaging_strokes = 1 ", "averaging_strokes = 9223372036854775807 ",
     ["simulation.averaging_strokes"]),                                                    # hung
])
def test_scenario_file_findings(folder, capsys, old, new, needles):
    path = scenario_with(folder, old, new)
    code, out, err = run(capsys, "simulate", path, "--json")
    one_line(code, err, path, *needles)
    assert len(err) < 400 and out == ""


def test_set_on_a_seat_the_boat_lacks(capsys):
    code, _, err = run(capsys, "simulate", LW1X, "--json", "--set", "seat.3.mass=70")
    one_line(code, err, LW1X, "seat.3.mass", "no seat 3")


def test_bad_executor_is_a_usage_error_before_anything_is_written(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(UsageError, match="executor"):
        rowsim.run_study(os.path.join(STUDIES, "lw1x_paper.toml"), out, executor="threads")
    with pytest.raises(UsageError, match="fmu backend"):
        rowsim.run_study(os.path.join(STUDIES, "lw1x_paper.toml"), out, executor="dask", backend="fmu")
    with pytest.raises(UsageError, match="--workers"):
        rowsim.run_study(os.path.join(STUDIES, "lw1x_paper.toml"), out, workers=0)
    assert not out.exists()


def test_closed_stdout_is_one_line_not_a_traceback(tmp_path):
    """`rowsim ... --json | head -1`: the reader goes away mid-print (was BrokenPipeError)."""
    code = ("import sys, rowsim.cli, rowsim.study\n"
            "rowsim.study.report_only = lambda d: ('x', {'k': list(range(200000))})\n"
            "sys.exit(rowsim.cli.main(['study', '--report-only', 'x', '--json']))\n")
    p = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.read(10)
    p.stdout.close()
    err = p.stderr.read().decode()
    p.wait(timeout=60)
    assert p.returncode == 1, err
    fuzzing.verdict(p.returncode, "", err)
    assert "output" in err


# ------------------------------------------------------------------ SSP archives

@pytest.fixture(scope="module")
def ssp_bytes(lw1x_ssp):
    with open(lw1x_ssp, "rb") as fh:
        return fh.read()


def rowers_fmu_without(data, drop=None, replace=None):
    members = fuzzing.archive_members(data)
    for k, (name, body) in enumerate(members):
        if name.endswith("RowsimRowers.fmu"):
            inner = [(n, (replace[1] if replace and n == replace[0] else b))
                     for n, b in fuzzing.archive_members(body) if n != drop]
            members[k] = (name, fuzzing.build_archive(inner))
    return fuzzing.build_archive(members)


def simulate_ssp(path):
    """In a subprocess: the first of these crashed the process (SIGSEGV)."""
    p = subprocess.run([sys.executable, "-m", "rowsim.cli", "simulate", "x", "--engine", "cosim",
                        "--ssp", str(path)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    return p.returncode, p.stdout, p.stderr


@pytest.mark.parametrize("edit,needles", [
    # pythonfmu's fmi2Instantiate segfaulted on an FMU without its slave module
    (dict(drop="resources/rowsim_rowers_fmu.py"), ["Rowers", "slave module"]),
    # without resources/slavemodule.txt (the long fuzzing run): SIGSEGV as well
    (dict(drop="resources/slavemodule.txt"), ["Rowers", "slavemodule.txt", "missing"]),
    # one whose slave module fails to import: was a bare Exception traceback
    (dict(replace=("resources/rowsim_rowers_fmu.py", b"def (:\n")), ["Rowers", "instantiate"]),
])
def test_broken_python_fmu_is_bad_input(ssp_bytes, tmp_path, edit, needles):
    path = tmp_path / "broken.ssp"
    path.write_bytes(rowers_fmu_without(ssp_bytes, **edit))
    code, out, err = simulate_ssp(path)
    one_line(code, err, str(path), *needles)
    assert out == ""


def test_damaged_archive_and_settings(ssp_bytes, tmp_path, capsys):
    bad = tmp_path / "header.ssp"            # local header destroyed, central directory intact
    bad.write_bytes(b"JUNKJUNK" + ssp_bytes[8:])
    code, _, err = run(capsys, "simulate", "x", "--engine", "cosim", "--ssp", str(bad))
    one_line(code, err, str(bad), "damaged SSP archive")      # was zipfile.BadZipFile
    members = fuzzing.archive_members(ssp_bytes)
    for value, needle in (("0.0", "stroke_period"), ("nan", "stroke_period"), ("x", "stroke_period")):
        ssd = [(n, b.replace(b'name="stroke_period" value="', b'name="stroke_period" value="' +
                             value.encode() + b'" old="') if n == "SystemStructure.ssd" else b)
               for n, b in members]
        p = tmp_path / f"period-{value}.ssp"
        p.write_bytes(fuzzing.build_archive(ssd))
        code, _, err = run(capsys, "simulate", "x", "--engine", "cosim", "--ssp", str(p))
        one_line(code, err, str(p), "annotation " + needle)   # was ZeroDivisionError, ValueError
    ssd = [(n, b.replace(b'startTime="0.0"', b'startTime="soon"') if n == "SystemStructure.ssd" else b)
           for n, b in members]
    p = tmp_path / "start.ssp"
    p.write_bytes(fuzzing.build_archive(ssd))
    code, _, err = run(capsys, "simulate", "x", "--engine", "cosim", "--ssp", str(p))
    one_line(code, err, str(p), "startTime")                  # was ValueError
    assert zipfile.is_zipfile(p)


def test_parameter_a_unit_refuses_is_bad_input(ssp_bytes, tmp_path, capsys):
    """boat.rig = "nan" in the archive's parameter set: the Rowers FMU fails with
    fmi2Fatal while initialising (was fmpy's FMICallException traceback)."""
    members = [(n, b.replace(b'<ssv:String value="scull" />', b'<ssv:String value="nan" />')
                if n == "resources/default.ssv" else b) for n, b in fuzzing.archive_members(ssp_bytes)]
    p = tmp_path / "rig.ssp"
    p.write_bytes(fuzzing.build_archive(members))
    code, out, err = run(capsys, "simulate", "x", "--engine", "cosim", "--ssp", str(p))
    one_line(code, err, str(p), "Rowers", "initialisation")
    assert out == ""


def test_stiff_scenario_stops_in_bounded_time(folder, capsys, monkeypatch):
    """hull.fin.span = 1e20 (the long fuzzing run's case): solve_ivp crawled for
    hours; now SimulationDiverged (exit 1) after an evaluation budget a stroke
    (made small here to keep the test quick), and no RuntimeWarning escapes."""
    import warnings
    from rowsim import reference
    monkeypatch.setattr(reference, "MAX_EVALUATIONS_PER_STROKE", 2000)
    path = scenario_with(folder, "span = 0.08 ", "span = 1e20 ")
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        code, out, err = run(capsys, "simulate", path, "--json", "--set", "simulation.rtol=1e-3",
                             "--set", "simulation.atol=1e-4")
    one_line(code, err, "evaluations in the stroke from t = 0.000 s", status=1)
    assert not [w for w in seen if issubclass(w.category, RuntimeWarning)], seen


def test_no_finite_derivative_stops_at_the_first_state(folder, capsys):
    """A roll radius of gyration of 1e300 m: the hull's inertia overflows and
    every derivative is NaN. The integrator shrank its steps at t = 0 until
    its evaluation budget ran out (30,000 evaluations, reported at "t = nan
    s"); now the first state's non-finite derivative stops the run there."""
    path = scenario_with(folder, "radii_of_gyration = [0.12, 2.0, 2.0]", "radii_of_gyration = [1e300, 2.0, 2.0]")
    code, out, err = run(capsys, "simulate", path, "--json")
    one_line(code, err, "diverged at t = 0.000 s", "no finite derivative", status=1)
    assert "evaluations" not in err and out == ""


@pytest.mark.parametrize("old,new,needle", [
    # a radius of gyration of 1e300 made NaN times: ValueError from int(NaN)
    ("radii_of_gyration = [0.12, 2.0, 2.0]", "radii_of_gyration = [1e300, 2.0, 2.0]", "numerical failure"),
])
def test_values_no_boat_has_fail_the_run_not_the_program(folder, capsys, old, new, needle):
    path = scenario_with(folder, old, new)
    code, out, err = run(capsys, "simulate", path, "--json", "--set", "simulation.rtol=1e-3",
                         "--set", "simulation.atol=1e-4", "--set", "simulation.max_strokes=4",
                         "--set", "simulation.steady_tolerance=10")
    assert code in (1, 2), err
    fuzzing.verdict(code, out, err)


def test_file_name_with_a_newline_is_still_one_line(folder, capsys):
    """hydrodynamics.coefficients = "x\n": the message quoted the name whole, on two lines."""
    path = scenario_with(folder, 'coefficients = "lw1x_race.hydro.json"', 'coefficients = "x\\n\\u0000"')
    code, out, err = run(capsys, "simulate", path, "--json")
    one_line(code, err, path, "hydrodynamics.coefficients", "\\n")


# ------------------------------------------------------------------------------
# A bad-input audit's findings (about 4,000 mutants and 90 hand cases): outputs
# that cannot be written are refused before any work (exit 2, nothing left
# behind); numbers beyond a float's range in crew, athlete and results files;
# malformed coefficient files; values no boat has; a boat that does not move
# forward.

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
    (lambda d: d.update(added_mass=[[[-1e3 * v for v in row] for row in m] for m in d["added_mass"]]),
     "added_mass: a diagonal entry below zero"),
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
    b = api.build_boat(api.load_scenario(LW1X))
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
    assert err.count("\n") == 1 and "samples" not in err, err      # no progress line before it
    assert not out.exists()


# ------------------------------------------------------------------------------
# The second audit (study, validate, coefficient and EmPower files)

def small_study(folder, inputs, extra=""):
    text = open(os.path.join(STUDIES, "lw1x_paper.toml")).read()
    head = text[:text.index("[[inputs]]")].replace("samples = 256", "samples = 8").replace(
        "orders = [1, 2, 3]", "orders = [1]")
    path = folder / "study.toml"
    path.write_text(head + extra + "".join(
        f'[[inputs]]\nname = "{n}"\nkey = "{k}"\ndistribution = "normal"\nmean = {m!r}\nstd = {s!r}\nunit = "-"\n\n'
        for n, k, m, s in inputs))
    return str(path)


def test_a_study_varies_the_rigging_and_an_output_no_input_moves(folder, capsys):
    path = small_study(folder, [("oar", "rigging.oar_length", 2.88, 0.02),
                                ("wind", "environment.wind_direction", 10.0, 2.0)])
    code, out, err = run(capsys, "study", path, "--out", str(folder / "st"), "--workers", "1", "--json")
    assert code == 0, err
    summary = json.loads(out)                     # strict JSON: no NaN or Infinity anywhere
    json.loads((folder / "st" / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    v = summary["outputs"]["mean_surge_velocity"]["sensitivities"]
    assert v["oar"] < 0.0 and abs(v["wind"]) < 1e-4           # a longer oar is heavier gearing; still air (the fit's noise)


@pytest.mark.parametrize("inputs, extra, needle", [
    ([("a", "technique.cadence", 30.0, 1.0), ("b", "technique.cadence", 31.0, 1.0)], "",
     "inputs[1].key: technique.cadence is inputs[0]'s key too"),
    ([("a", "hull.length", 7.0, 0.1)], "", "inputs[0].key: the scenario's hull coefficient file"),
    ([("a", "technique.cadence", 60.0, 1.0)], "", "inputs[0].mean: cadence 60.0 /min outside the cadences"),
    ([("a", "technique.cadence", 30.0, 1.0)], "[point]\na = -30.0\n", "point.a: must be > 0"),
])
def test_bad_study_inputs_exit_2_before_the_folder(folder, capsys, inputs, extra, needle):
    path = small_study(folder, inputs, extra)
    code, out, err = run(capsys, "study", path, "--out", str(folder / "st"), "--workers", "1")
    one_line(code, err, "study.toml: " + needle.split(":")[0], needle)
    assert not (folder / "st").exists()


def test_a_study_whose_inputs_are_not_tables_with_the_water_drive(folder, capsys):
    path = folder / "s.toml"
    path.write_text(f'scenario = "{os.path.join(STUDIES, "boats", "m1x.toml")}"\nsampler = "monte-carlo"\n'
                    'samples = 8\nseed = 1\noutputs = ["mean_surge_velocity"]\norders = [1]\ninputs = [1, 2]\n'
                    '[engine]\ndrive = "water"\n')
    code, out, err = run(capsys, "study", str(path), "--out", str(folder / "st"))
    one_line(code, err, "s.toml: inputs[0]", "expected a table")


def test_samples_outside_the_coefficient_table_fail_alone(folder):
    from rowsim import study_evaluation
    sc = rowsim.load_scenario(LW1X)
    x = np.array([[30.0], [8.0], [31.0]])
    valid, failures = study_evaluation.validate_samples(sc, ["technique.cadence"], x)
    assert valid.tolist() == [True, False, True] and "outside the cadences tabulated" in failures[1]


@pytest.mark.parametrize("name, text, needle", [
    ("summary.json", "{bad", "summary.json: cannot rebuild the report"),
    ("summary.json", "[1]", "expected a JSON object"),
    ("study.sqlite", "not a database at all, but long enough to look like one..........", "study.sqlite"),
])
def test_report_only_on_a_damaged_folder(folder, capsys, name, text, needle):
    path = small_study(folder, [("a", "technique.cadence", 30.0, 1.0)])
    out = folder / "st"
    assert main(["study", path, "--out", str(out), "--workers", "1"]) == 0
    capsys.readouterr()
    (out / name).write_text(text)
    code, stdout, err = run(capsys, "study", "--report-only", str(out))
    one_line(code, err, needle)


def test_batched_keys_that_were_one_value_for_all_now_vary():
    """The fin's area, the rudder's stiffness and the water's viscosity as
    arrays over samples: each sample rows as it does alone (floats)."""
    from rowsim import batch
    sc = rowsim.load_scenario(os.path.join(STUDIES, "m4_race.toml"))
    for key, values in (("hull.fin.area", [0.01, 0.02]), ("hull.fin.steering_stiffness", [0.0, 50.0]),
                        ("water.kinematic_viscosity", [1.0e-6, 1.3e-6])):
        both = batch.BatchEngine(sc, {key: np.array(values)}, steps_per_stroke=30).run().mean_surge_velocity
        alone = [batch.BatchEngine(rowsim.load_scenario(os.path.join(STUDIES, "m4_race.toml"), {key: v}), {},
                                   steps_per_stroke=30).run().mean_surge_velocity[0] for v in values]
        assert np.allclose(both, alone, rtol=0, atol=1e-6), (key, both, alone)    # the orbit search's tolerance


@pytest.mark.parametrize("key, value, needle", [
    ("rower_power", "1e308", "athlete.rower_power: must be a power above 0 and at most 2000 W"),
    ("cox_mass", "1e300", "athlete.cox_mass: must lie in"),
])
def test_athlete_values_beyond_any_class(tmp_path, key, value, needle):
    text = open(os.path.join(STUDIES, "athletes", "elite_men.toml")).read()
    lines = [f"{key} = {value}" if line.startswith(f"{key} = ") else line for line in text.splitlines()]
    path = tmp_path / "men.toml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ScenarioError, match=needle.replace("(", r"\(")):
        olympic.load_athletes(str(path))


@pytest.mark.parametrize("key, value, needle", [
    ("peak_fraction", "1.5", "athlete.peak_fraction: must be < 0.65"),
    ("fx_min", "5000.0", "athlete.fx_min: must be <= 0"),
    ("fz_max", "1e9", "athlete.fz_max: must be <= 20000"),
])
def test_a_class_value_the_boat_refuses_names_the_athlete_file(tmp_path, key, value, needle):
    """A value laid from the athlete class over the boat file and refused by
    the boat file's checks is told against the athlete file and its own key;
    the same value given by ``--set`` stays the boat file's."""
    text = open(os.path.join(STUDIES, "athletes", "elite_men.toml")).read()
    lines = [f"{key} = {value}" if line.startswith(f"{key} = ") else line for line in text.splitlines()]
    path = tmp_path / "men.toml"
    path.write_text("\n".join(lines) + "\n")
    boat = os.path.join(STUDIES, "boats", "m1x.toml")
    with pytest.raises(ScenarioError, match=needle) as info:
        olympic.event_scenario("M1x", {"boat": boat, "athletes": str(path)})
    assert info.value.file == str(path)
    men = os.path.join(STUDIES, "athletes", "elite_men.toml")
    with pytest.raises(ScenarioError, match=f"technique.{key}") as info:
        olympic.event_scenario("M1x", {"boat": boat, "athletes": men,
                                       "overrides": [(f"technique.{key}", value)]})
    assert info.value.file == boat


@pytest.mark.parametrize("old, new, needle", [
    ('cadence = 34.0', 'cadence = 5.0', "cadence: a race rate from 10 to 70"),
    ('drive_time = 0.97', 'drive_time = 1.7', "drive_time: must be at least 0.2 s and at most 0.8"),
])
def test_event_rates_and_drive_times_beyond_any_race(tmp_path, old, new, needle):
    text = open(os.path.join(STUDIES, "athletes", "elite_men.toml")).read()
    i = text.index('[event."1x"]')
    j = text.index("\n[", i + 1)
    block = text[i:j]
    import re as _re
    block = _re.sub(r"cadence = [0-9.]+", new if new.startswith("cadence") else r"\g<0>", block)
    block = _re.sub(r"drive_time = [0-9.]+", new if new.startswith("drive_time") else r"\g<0>", block)
    path = tmp_path / "men.toml"
    path.write_text(text[:i] + block + text[j:])
    with pytest.raises(ScenarioError, match=_re.escape(needle)):
        olympic.load_athletes(str(path))


def test_results_times_and_boats_are_checked(tmp_path):
    for bad in ("0.0001", "\u0666:\u0663\u0660.\u0667\u0664", "20:00.0"):
        with pytest.raises(ScenarioError, match="2000 m time|expected a time"):
            olympic.parse_time(bad, "results.toml", "event.M1x.world_best")
    copy = tmp_path / "studies"
    shutil.copytree(STUDIES, copy, ignore=shutil.ignore_patterns("__pycache__"))
    text = (copy / "results.toml").read_text()
    i = text.index("[event.M1x]")
    j = text.index("\n[", i + 1)
    (copy / "results.toml").write_text(text[:i] + text[i:j].replace("boats/m1x.toml", "boats/m2x.toml") + text[j:])
    with pytest.raises(ScenarioError, match="event.M1x.boat: m2x.toml is a 2x, not the boat of the M1x"):
        olympic.load_results(str(copy / "results.toml"))


def test_a_coefficient_file_nested_too_deep(folder, capsys):
    (folder / "lw1x_race.hydro.json").write_text("[" * 100000)
    code, out, err = run(capsys, "posture", str(folder / "lw1x_race.toml"))
    one_line(code, err, "hydrodynamics.coefficients", "nested too deep")


@pytest.mark.parametrize("setting, needle", [
    ("seat.2.oarlock_x=1.9", "seat.1.oarlock_x: 0.13 m from seat 2"),    # M4-: seats 1.4 m apart
    ("seat.1.oarlock_x=-9.0", "seat.1.oarlock_x: -9.0 m lies off the hull"),
    ("hull.fin.x=-40.0", "hull.fin.x: -40.0 m lies off the hull"),
    ("hull.fin.z=3.0", "hull.fin.z: the fin hangs below G"),
])
def test_a_layout_no_shell_has(capsys, setting, needle):
    m4 = os.path.join(STUDIES, "m4_race.toml")
    code, out, err = run(capsys, "posture", m4, "--set", setting)
    one_line(code, err, "m4_race.toml", needle.split(":")[0])


@pytest.mark.parametrize("old, new, needle", [
    ('outputs = ["mean_surge_velocity", "energy_ratio"]', 'outputs = ["energy_ratio", "energy_ratio"]',
     "outputs: expected a list drawn from"),
    ('orders = [1]', 'orders = [1]\n[engine]\nsteps_per_stroke = 2', "engine.steps_per_stroke: at least 10"),
])
def test_study_settings_that_cannot_work(folder, capsys, old, new, needle):
    path = small_study(folder, [("a", "technique.cadence", 30.0, 1.0)])
    text = open(path).read()
    assert old in text
    open(path, "w").write(text.replace(old, new))
    code, out, err = run(capsys, "study", path, "--out", str(folder / "st"))
    one_line(code, err, needle)


def test_an_input_name_must_be_printable(folder, capsys):
    path = small_study(folder, [("x\\ny", "technique.cadence", 30.0, 1.0)])
    code, out, err = run(capsys, "study", path, "--out", str(folder / "st"))
    one_line(code, err, "inputs[0].name", "printable")
