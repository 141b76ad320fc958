"""Fuzzing every input kind (issue 15, item 1): scenario files, study files and
SSP archives, mutated from the shipped ones, through ``rowsim.cli.main`` in
this process.

Every case must end with exit status 0, 1 or 2, one line on stderr for 1 and
2, no traceback and nothing half-written (tests/fuzzing.py: ``verdict``).

Kept quick. The base scenario's simulation is cut to the shortest run that
still reaches a verdict (a steady-state tolerance of 10 is met after four
strokes, at most four strokes, loose tolerances), so a valid mutant
simulates in about half a second; a study's samples go through a stand-in
for the batched engine (the samples are still validated one by one, as
study_evaluation.evaluate_chunk does; the store, the fit and the report are
the real ones), except in test_fuzz_lw1x_study_real_engine, a few mutants
of an 8-sample study through the real engine; an SSP's boat is stepped with
a 0.1 s macro step.

Profiles (tests/conftest.py): ``ci``, the default, runs a few dozen
derandomized cases per kind; ``long`` thousands, with new random cases each
run (``python -m pytest tests/test_fuzz.py --hypothesis-profile long``, or
benchmarks/fuzz.py, which also counts the outcomes per kind).
"""
import faulthandler
import json
import os
import shutil
import signal
import sys
import tempfile
import time
import tomllib
import traceback

import numpy as np
import pytest
from hypothesis import example, given, note, settings

import fuzzing
from rowsim.paths import STUDIES
from rowsim import study_evaluation, study_report
from rowsim.cli import main

# A case that takes more CPU time than CASE_SECONDS (or WALL_SECONDS of wall
# time, for one stuck waiting) is a finding: a hostile input that hangs. CPU
# time, because the machine is shared: at a load of 10 on 2 cores a valid stiff
# case (hull.fin.span = 1: 8 s of CPU) took 35 s of wall time.
CASE_SECONDS = 60
WALL_SECONDS = 300

FAST = [("steady_tolerance = 1e-4", "steady_tolerance = 10.0"),
        ("max_strokes = 60", "max_strokes = 4"),
        ("rtol = 1e-7", "rtol = 1e-3"),
        ("atol = 1e-9", "atol = 1e-4")]


class Slow(Exception):
    pass


_HANG = []


def hang_file():
    """Where faulthandler writes a stuck case's tracebacks (pytest captures stderr):
    $TMPDIR/rowsim-fuzz-hang.txt."""
    if not _HANG:
        _HANG.append(open(os.path.join(tempfile.gettempdir(), "rowsim-fuzz-hang.txt"), "w"))
    return _HANG[0]


def run_main(capsys, argv, kind, case):
    """main(argv) under an alarm; (code, out, err)."""
    sys.stderr.flush()

    def alarm(signum, _):
        what = "CPU" if signum == signal.SIGPROF else "wall"
        raise Slow(f"{kind} case ran over {CASE_SECONDS if what == 'CPU' else WALL_SECONDS} s "
                   f"of {what} time: {case}")
    capsys.readouterr()                 # what an earlier, failed case left
    old = signal.signal(signal.SIGALRM, alarm), signal.signal(signal.SIGPROF, alarm)
    signal.setitimer(signal.ITIMER_PROF, CASE_SECONDS)      # this process's CPU time
    signal.alarm(WALL_SECONDS)
    # a case stuck in C code never lets the alarm's Python handler run: then
    # faulthandler prints where every thread is and ends the test process
    faulthandler.dump_traceback_later(2 * WALL_SECONDS, exit=True, file=hang_file())
    t = time.perf_counter()
    try:
        code = main(argv)
    except BaseException as exc:        # a finding: in the log too (benchmarks/fuzz.py's table)
        fuzzing.log_case(kind, f"raised {type(exc).__name__}", time.perf_counter() - t,
                         f"{type(exc).__name__}: {exc}", case)
        raise
    finally:
        faulthandler.cancel_dump_traceback_later()
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old[0])
        signal.signal(signal.SIGPROF, old[1])
    out, err = capsys.readouterr()
    fuzzing.log_case(kind, code, time.perf_counter() - t, err, case)
    return code, out, err


def base_bytes(name):
    """A shipped file's bytes; a scenario's simulation cut to a short run."""
    with open(os.path.join(STUDIES, name), "rb") as fh:
        data = fh.read()
    if name.endswith("_race.toml"):
        for old, new in FAST:
            assert old.encode() in data, (name, old)
            data = data.replace(old.encode(), new.encode())
    return data


def run_forked(argv, kind, case):
    """main(argv) in a forked child, for the SSP cases: each case loads its own FMU
    libraries (pythonfmu's embedded interpreter), and a process that loaded and
    unloaded dozens of broken ones crashed in garbage collection, which one
    ``rowsim`` process (one archive) never does. A crash of the child (a signal)
    is a finding like a traceback. Returns (code, out, err)."""
    folder = tempfile.mkdtemp(prefix="fork-")
    out_path, err_path = os.path.join(folder, "out"), os.path.join(folder, "err")
    t = time.perf_counter()
    pid = os.fork()
    if pid == 0:                                         # the child: never returns
        code = 98
        try:
            with open(out_path, "w") as out, open(err_path, "w") as err:
                sys.stdout, sys.stderr = out, err
                try:
                    code = main(argv)
                except BaseException:
                    traceback.print_exc()
                    code = 99
                out.flush()
                err.flush()
        finally:
            os._exit(code)
    deadline = time.monotonic() + WALL_SECONDS
    tick = os.sysconf("SC_CLK_TCK")
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        try:            # the child's CPU time: utime + stime, fields 14 and 15 of /proc/PID/stat
            fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
            cpu = (int(fields[11]) + int(fields[12])) / tick
        except (OSError, IndexError, ValueError):
            cpu = 0.0
        if time.monotonic() > deadline or cpu > CASE_SECONDS:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            raise Slow(f"{kind} case ran over {CASE_SECONDS} s of CPU time or {WALL_SECONDS} s "
                       f"of wall time: {case}")
        time.sleep(0.01)
    code = os.waitstatus_to_exitcode(status)
    out, err = open(out_path).read(), open(err_path).read()
    shutil.rmtree(folder)
    fuzzing.log_case(kind, code, time.perf_counter() - t, err, case)
    return code, out, err


@pytest.fixture(scope="module")
def bases(tmp_path_factory):
    """The base files in one folder, with the scenarios' coefficient files."""
    d = tmp_path_factory.mktemp("fuzz-bases")
    for name in ("lw1x_race.hydro.json", "m4_race.hydro.json", "lw1x_paper.toml",
                 "lw1x_race.toml", "m4_race.toml"):
        (d / name).write_bytes(base_bytes(name))
    return d


def scratch(bases):
    """A fresh folder beside the bases (the coefficient files are found there)."""
    return tempfile.mkdtemp(dir=bases, prefix="case-")


def scratch_file(bases, name, data):
    """A fresh scratch folder holding ``data`` as the file ``name``: (folder, path)."""
    folder = scratch(bases)
    path = os.path.join(folder, name)
    with open(path, "wb") as fh:
        fh.write(data)
    return folder, path


def simulate_case(capsys, bases, base_name, mutant):
    data, what = mutant
    note(what)
    folder, path = scratch_file(bases, "mutant.toml", data)
    shutil.copy(bases / base_name.replace(".toml", ".hydro.json"), folder)
    code, out, err = run_main(capsys, ["simulate", path, "--json"], "scenario", what)
    fuzzing.verdict(code, out, err, watch=[folder], case=what)
    if code == 0:
        r = json.loads(out)
        assert np.isfinite(r["mean_surge_velocity"]), (what, r)
    else:
        assert out == "", (what, out)
    shutil.rmtree(folder)


def scenario_mutants(name):
    return fuzzing.toml_mutant(base_bytes(name))


@given(mutant=scenario_mutants("lw1x_race.toml"))
def test_fuzz_lw1x_scenario(capsys, bases, mutant):
    simulate_case(capsys, bases, "lw1x_race.toml", (mutant[0], "lw1x: " + mutant[1]))


@given(mutant=scenario_mutants("m4_race.toml"))
def test_fuzz_m4_scenario(capsys, bases, mutant):
    simulate_case(capsys, bases, "m4_race.toml", (mutant[0], "m4: " + mutant[1]))


# ------------------------------------------------- crew files and force curves
# A crew file (orchestrator/crew.py) for the single scull, one rower with a
# measured curve in the generic layout (the boat's own polynomial sampled at
# its oar angles, 40 samples), mutated; and the curve file mutated under a
# fixed crew file. Each case runs `rowsim simulate lw1x --crew ... --engine
# batch` (a valid mutant simulates in about a second: fewer cases than the
# other kinds, a sixth of the profile's).
CREW_EXAMPLES = max(5, settings().max_examples // 6)
LW1X_CREW = (b'name = "fuzz"\ncadence = 30.0\n\n[[rower]]\nname = "Ann"\nmass = 60.0\n'
             b'stature = 1.72\nside = "both"\nforce_curve = "curve.csv"\n')


def lw1x_curve_bytes():
    """The LW1x's polynomial drive sampled at its oar angles, generic layout."""
    import rowsim
    from rowsim import api
    from rowsim.components import build, oars
    sc = rowsim.load_scenario(os.path.join(STUDIES, "lw1x_race.toml"))
    b = api.build_boat(sc)
    s = np.linspace(0.0, 1.0, 40)
    angle = b.rowers.phase_moments(s * float(b.rowers.drive_fraction))["oar_angle"][:, 0] / build.DEG
    t = sc["technique"]
    force = oars.drive_force(s * b.drive_time, b.drive_time, t["fx_max"] / 2.0, t["peak_fraction"])
    return ("# the LW1x's polynomial curve at its own oar angles, one oarlock's (tests/test_fuzz.py)\n"
            "angle_deg,force_N\n"
            + "".join(f"{a:.4f},{f:.3f}\n" for a, f in zip(angle, force))).encode()


CURVE = lw1x_curve_bytes()

# the same rower's drive as an NK EmPower export (orchestrator/empower.py): the
# LW1x's arc, eight strokes of LiNK's per-stroke table
EMPOWER = ("Session Information:,,,,Device Information:\n\nName:,fuzz,,,Model:,SpeedCoach GPS Pro\n\n"
           "Per-Stroke Data:\n\nInterval,Stroke Rate,Power,Catch,Slip,Finish,Wash,Force Avg,Force Max,"
           "Max Force Angle\n(Interval),(SPM),(Watts),(Degrees),(Degrees),(Degrees),(Degrees),(Newtons),"
           "(Newtons),(Degrees)\n" + "".join(f"1,30,300,{-62 + d},{4 + d % 2},{26 - d},{8 + d},290,{550 + 10 * d},"
                                               f"{-20 + d}\n" for d in (-2, 1, 0, -1, 2, 0, 1, -1))).encode()


def crew_case(capsys, bases, crew, curve, what):
    note(what)
    folder = scratch(bases)
    with open(os.path.join(folder, "crew.toml"), "wb") as fh:
        fh.write(crew)
    with open(os.path.join(folder, "curve.csv"), "wb") as fh:
        fh.write(curve)
    code, out, err = run_main(capsys, ["simulate", str(bases / "lw1x_race.toml"), "--crew",
                                       os.path.join(folder, "crew.toml"), "--engine", "batch"],
                              "crew", what)
    fuzzing.verdict(code, out, err, watch=[folder], case=what)
    if code == 0:
        assert np.isfinite(json.loads(out)["mean_surge_velocity"]), (what, out)
    else:
        assert out == "", (what, out)
    shutil.rmtree(folder)


# ------------------------------------------------------------- race plans

# the base race plan: a 30 m race (issue 13), so that a valid mutant races in a
# few seconds; a mutant that leaves the boat without thrust stops after 30 strokes
RACE_PLAN = b"""# a short race plan (orchestrator/race.py)
distance = 30.0
[[segment]]
start = 0.0
end = 10.0
cadence = 36.0
force_factor = 1.1
name = "start"
[[segment]]
start = 10.0
end = 30.0
cadence = 30.0
force_factor = 1.0
"""


@given(mutant=fuzzing.toml_mutant(RACE_PLAN))
def test_fuzz_race_plan(capsys, bases, mutant):
    data, what = mutant
    note(what)
    folder, path = scratch_file(bases, "plan.toml", data)
    out_dir = os.path.join(folder, "out")
    code, out, err = run_main(capsys, ["race", str(bases / "lw1x_race.toml"), "--plan", path,
                                       "--out", out_dir], "race plan", what)
    fuzzing.verdict(code, out, err, out_dir=out_dir, watch=[folder], case=what)
    if code == 0:
        assert sorted(os.listdir(out_dir)) == ["race.csv", "race.png"], what
    else:
        assert out == "", (what, out)
    shutil.rmtree(folder)


@settings(max_examples=CREW_EXAMPLES)
@given(mutant=fuzzing.toml_mutant(LW1X_CREW))
def test_fuzz_crew_file(capsys, bases, mutant):
    crew_case(capsys, bases, mutant[0], CURVE, "crew: " + mutant[1])


@settings(max_examples=CREW_EXAMPLES)
@given(mutant=fuzzing.csv_mutant(CURVE))
def test_fuzz_force_curve(capsys, bases, mutant):
    crew_case(capsys, bases, LW1X_CREW, mutant[0], "force curve: " + mutant[1])


@settings(max_examples=CREW_EXAMPLES)
@given(mutant=fuzzing.csv_mutant(EMPOWER))
def test_fuzz_empower_export(capsys, bases, mutant):
    crew_case(capsys, bases, LW1X_CREW, mutant[0], "EmPower export: " + mutant[1])


# ------------------------------------------------------------------ studies

def stand_in_chunk(scenario, keys, x, engine):
    """The batched engine's contract without its cost: samples validated one by one,
    smooth outputs for the valid ones."""
    x = np.asarray(x, dtype=float)
    valid, failures = study_evaluation.validate_samples(scenario, keys, x)
    z = np.tanh((x - x.mean(axis=0)) / (np.abs(x).mean(axis=0) + 1.0)).sum(axis=1)
    v = np.where(valid, 4.5 + 0.05 * z, np.nan)
    eta = np.where(valid, 4.3 - 0.02 * z + 0.01 * z ** 2, np.nan)
    return v, eta, failures


def stand_in_report(folder, st, summary, expansions, samples, wall_time):
    """report.md without the figures (drawing them costs seconds a study);
    ROWSIM_FUZZ_REPORT=1 keeps the real report (benchmarks/fuzz.py --report)."""
    path = os.path.join(folder, "report.md")
    with open(path, "w") as fh:
        fh.write(json.dumps(summary, indent=2))
    return path


@pytest.fixture
def quick_studies(monkeypatch):
    monkeypatch.setattr(study_evaluation, "evaluate_chunk", stand_in_chunk)
    if not os.environ.get("ROWSIM_FUZZ_REPORT"):
        monkeypatch.setattr(study_report, "write_report", stand_in_report)


def run_study_mutant(capsys, bases, mutant, kind):
    """A mutant study file beside the LW1x scenario it names, run through
    ``rowsim study --json`` and judged by fuzzing.verdict: (folder, out_dir,
    code, stdout, stderr); the caller removes the folder."""
    data, what = mutant
    note(what)
    folder, path = scratch_file(bases, "mutant.toml", data)
    for name in ("lw1x_race.toml", "lw1x_race.hydro.json"):
        shutil.copy(bases / name, folder)
    out_dir = os.path.join(folder, "out")
    code, out, err = run_main(capsys, ["study", path, "--out", out_dir, "--workers", "1", "--json"],
                              kind, what)
    fuzzing.verdict(code, out, err, out_dir=out_dir, watch=[folder], case=what)
    return folder, out_dir, code, out, err


@given(mutant=fuzzing.toml_mutant(base_bytes("lw1x_paper.toml")))
def test_fuzz_lw1x_study(capsys, bases, quick_studies, mutant):
    folder, out_dir, code, out, _ = run_study_mutant(capsys, bases, mutant, "study")
    if code in (0, 1) and os.path.exists(os.path.join(out_dir, "summary.json")):
        with open(os.path.join(out_dir, "summary.json")) as fh:
            json.load(fh)
    if code == 0:
        assert json.loads(out)["samples"] > 0
    shutil.rmtree(folder)


# ------------------------------------------- studies through the real batched engine

REAL_SAMPLES = 8          # the base study's samples: order 1 in 4 inputs has 5 terms
REAL_MAX_SAMPLES = 64     # a mutant asking for more is left out (minutes a case)
# a few cases under "ci" (a few seconds each), a thirtieth of the kind's count under "long"
REAL_EXAMPLES = max(3, settings().max_examples // 30) if settings().max_examples > 30 else 3


def real_study_base():
    data = base_bytes("lw1x_paper.toml")
    for old, new in (("samples = 256", f"samples = {REAL_SAMPLES}"), ("orders = [1, 2, 3]", "orders = [1]")):
        assert old.encode() in data, old
        data = data.replace(old.encode(), new.encode())
    return data


def small_enough(mutant):
    """False for a parseable mutant asking for more than REAL_MAX_SAMPLES samples."""
    try:
        n = tomllib.loads(mutant[0].decode()).get("samples")
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, AttributeError, RecursionError):
        return True           # refused before the engine (RecursionError: deep nesting)
    return not (isinstance(n, (int, float)) and not isinstance(n, bool) and n > REAL_MAX_SAMPLES)


@pytest.fixture
def no_figures(monkeypatch):
    if not os.environ.get("ROWSIM_FUZZ_REPORT"):
        monkeypatch.setattr(study_report, "write_report", stand_in_report)


def real_study_variant(old, new, what):
    data = real_study_base()
    assert old.encode() in data, old
    return fuzzing.Case((data.replace(old.encode(), new.encode(), 1), what))


@settings(max_examples=REAL_EXAMPLES)
@given(mutant=fuzzing.toml_mutant(real_study_base()).filter(small_enough))
# generated mutants are mostly refused before the engine: these reach it
@example(mutant=fuzzing.Case((real_study_base(), "the base study")))
@example(mutant=real_study_variant("std = 1.5", "std = 12.0",
                                   "cadence std 12 /min: some samples without a stroke"))
def test_fuzz_lw1x_study_real_engine(capsys, bases, no_figures, mutant):
    """Mutants of a small study (8 samples, order 1) through the real batched engine
    (the stand-in above skips it), the short LW1x run as its scenario: a crash
    in the engine's path is a finding like one in the file's checks."""
    what = mutant[1]
    folder, _, code, out, _ = run_study_mutant(capsys, bases, mutant, "study-real")
    if code == 0:
        r = json.loads(out)
        assert r["samples"] > 0
        assert all(np.isfinite(o["mean"]) for o in r["outputs"].values()), (what, r)
    shutil.rmtree(folder)


# ------------------------------------------------------------------ SSP archives

@pytest.fixture(scope="module")
def base_ssp(fmu_dir, bases, tmp_path_factory):
    """`rowsim export-ssp` of the short LW1x run with a 0.1 s macro step (about a second)."""
    out = str(tmp_path_factory.mktemp("fuzz-ssp") / "lw1x.ssp")
    # two averaging strokes: the master has no orbit search, and averaging_strokes = 1
    # would mean the plain transient's 15 strokes, which capsize at a 0.1 s step
    assert main(["export-ssp", str(bases / "lw1x_race.toml"), "--out", out, "--fmus", fmu_dir,
                 "--step", "0.1", "--set", "simulation.averaging_strokes=2"]) == 0
    with open(out, "rb") as fh:
        return fh.read()


def test_fuzz_ssp(bases, base_ssp, monkeypatch):
    """Built inside the test: the strategy needs the exported archive."""
    private = tempfile.mkdtemp(dir=bases, prefix="tmp-")
    monkeypatch.setattr(tempfile, "tempdir", private)     # where the runs unpack FMUs

    @given(mutant=fuzzing.ssp_mutant(base_ssp))
    def case(mutant):
        data, what = mutant
        note(what)
        folder, path = scratch_file(bases, "mutant.ssp", data)
        code, out, err = run_forked(["simulate", "unused.toml", "--engine", "cosim", "--ssp", path],
                                    "ssp", what)
        fuzzing.verdict(code, out, err, watch=[folder], case=what)
        if code == 0:
            assert np.isfinite(json.loads(out)["mean_surge_velocity"]), what
        else:
            assert out == "", (what, out)
        assert not os.listdir(private), (what, os.listdir(private))     # nothing left unpacked
        shutil.rmtree(folder)

    case()
