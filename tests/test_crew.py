"""Crews and line-ups (orchestrator/crew.py, orchestrator/lineups.py, the
measured drive curve of components/oars.py): identical rowers rank every
order equal, a mirrored sweep crew mirrors the steering moment, a measured
curve sampled from the polynomial gives the polynomial's V_X, lineup's best
order is the brute-force loop's, and bad crew and curve files exit 2."""
import copy
import json
import os
import shutil

import numpy as np
import pytest

import fuzzing
import rowsim
from rowsim import api, crew as crew_mod, lineups
from rowsim.cli import main
from rowsim.components import build, oars
from rowsim.paths import LW1X_RACE as LW1X, M4_RACE as M4, STUDIES

CREW = os.path.join(STUDIES, "m4_crew.toml")
STEPS = 30        # steps a stroke: a short batched run is enough to compare orders


def rower(name, mass=85.0, stature=1.93, side="both", **kw):
    text = f'[[rower]]\nname = "{name}"\nmass = {mass}\nstature = {stature}\nside = "{side}"\n'
    if "force_curve" in kw:
        text += f'force_curve = "{kw["force_curve"]}"\n'
    else:
        text += f'peak_force = {kw.get("peak_force", 1300.0)}\n'
    return text


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_identical_rowers_rank_every_order_equal(tmp_path):
    sc = rowsim.load_scenario(M4)
    c = api.load_crew(write(tmp_path, "same.toml", "".join(rower(n) for n in "ABCD")), sc)
    r = lineups.lineup(sc, c, workers=1, steps_per_stroke=STEPS)
    V = np.array([o["mean_surge_velocity"] for o in r["orders"]])
    assert r["evaluated"] == 24 and np.all(np.isfinite(V))
    assert V.max() - V.min() <= 1e-9
    assert max(abs(o["time_behind_best"]) for o in r["orders"]) <= 1e-9 * 400


def test_mirrored_sweep_crew_mirrors_the_steering_moment(tmp_path):
    sc = rowsim.load_scenario(M4)
    text = (rower("A", 80.0, peak_force=1200.0, side="port") + rower("B", 92.0, side="starboard")
            + rower("C", 86.0, peak_force=1350.0) + rower("D", 83.0, peak_force=1250.0))
    c = api.load_crew(write(tmp_path, "crew.toml", text), sc)
    mirror = copy.deepcopy(dict(sc))
    for s in mirror["seat"].values():
        s["side"] = "port" if s["side"] == "starboard" else "starboard"
    mirror = api.Scenario(mirror, sc.path)
    flipped = {"port": "starboard", "starboard": "port"}
    cm = api.load_crew(write(tmp_path, "mirror.toml", text.replace('"port"', '"X"').replace(
        '"starboard"', '"port"').replace('"X"', '"starboard"')), mirror)
    assert [flipped.get(r.side, r.side) for r in c.rowers] == [r.side for r in cm.rowers]
    order = [[1, 0, 2, 3]]       # B (starboard) at bow, A (port) in seat 2
    m = lineups.evaluate_orders(sc, c, order, steps_per_stroke=STEPS)
    mm = lineups.evaluate_orders(mirror, cm, order, steps_per_stroke=STEPS)
    M, Mm = m["steering_moment"][0], mm["steering_moment"][0]
    assert abs(M) > 1.0                                  # an unbalanced crew pulls to one side
    assert abs(M + Mm) <= 1e-6 * abs(M)
    assert abs(m["mean_surge_velocity"][0] - mm["mean_surge_velocity"][0]) <= 1e-9


def polynomial_curve_file(sc, path, samples=600):
    """The boat's polynomial drive curve sampled at the oar angles its
    kinematics give (seat 1), written in the generic layout: one oarlock's
    force (a sculler's two oarlocks share the seat's fx_max)."""
    b = api.build_boat(sc)
    d = float(b.rowers.drive_fraction)
    s = np.linspace(0.0, 1.0, samples)
    angle = b.rowers.phase_moments(s * d)["oar_angle"][:, 0] / build.DEG
    t = sc["technique"]
    force = oars.drive_force(s * b.drive_time, b.drive_time, t["fx_max"], t["peak_fraction"])
    force = force / crew_mod.oarlocks_per_rower(sc)
    force[0] = force[-1] = 0.0
    with open(path, "w") as fh:
        fh.write("angle_deg,force_N\n")
        fh.writelines(f"{float(a)!r},{float(f)!r}\n" for a, f in zip(angle, force))


@pytest.mark.parametrize("boat, names", [(M4, "ABCD"), (LW1X, "A")])
def test_measured_curve_sampled_from_the_polynomial_gives_its_speed(tmp_path, boat, names):
    """A crew file's forces are one oarlock's: a sculler's curve and peak force
    count twice towards the seat's fx_max, a sweep rower's once."""
    sc = rowsim.load_scenario(boat, technique__force_direction="shaft-normal")
    t = sc["technique"]
    polynomial_curve_file(sc, tmp_path / "poly.csv")
    mass, stature = sc["crew"]["mass"], sc["crew"]["stature"]
    gate = t["fx_max"] / crew_mod.oarlocks_per_rower(sc)
    measured = api.load_crew(write(tmp_path, "measured.toml", "".join(
        rower(n, mass, stature, force_curve="poly.csv") for n in names)), sc)
    plain = api.load_crew(write(tmp_path, "plain.toml", "".join(
        rower(n, mass, stature, peak_force=gate) for n in names)), sc)
    assert measured.rowers[0].curve.catch_angle == pytest.approx(t["catch_angle"], abs=1e-9)
    for c in (measured, plain):
        assert crew_mod.crew_scenario(sc, c)["seat"]["1"]["fx_max"] == pytest.approx(t["fx_max"], rel=1e-5)
    V = [lineups.evaluate_orders(sc, c, [list(range(len(names)))], steps_per_stroke=STEPS)["mean_surge_velocity"][0]
         for c in (measured, plain)]
    assert np.all(np.isfinite(V))
    assert abs(V[0] - V[1]) <= 1e-6, V


def test_lineup_best_order_is_the_brute_force_loops(capsys):
    code, out, err = run(capsys, "lineup", M4, "--crew", CREW, "--json", "--workers", "1")
    assert code == 0, err
    result = json.loads(out)
    assert set(result) == {"evaluated", "orders", "wall_time"} and result["evaluated"] == 8
    speeds = [o["mean_surge_velocity"] for o in result["orders"]]
    assert speeds == sorted(speeds, reverse=True)
    assert result["orders"][0]["time_behind_best"] == 0.0
    sc = rowsim.load_scenario(M4)
    c = api.load_crew(CREW, sc)
    loop = {}
    for o in result["orders"]:
        r = api.simulate_crew(sc, c, o["order"], engine="batch")
        loop[tuple(o["order"])] = r.mean_surge_velocity
        assert abs(r.mean_surge_velocity - o["mean_surge_velocity"]) <= 1e-9
        assert abs(r.steering_moment - o["steering_moment"]) <= 1e-9 * max(1.0, abs(r.steering_moment))
    assert max(loop, key=loop.get) == tuple(result["orders"][0]["order"])
    # and the command line's simulate --order gives the best order's numbers
    best = result["orders"][0]
    code, out, err = run(capsys, "simulate", M4, "--crew", CREW, "--order", ",".join(best["order"]),
                         "--engine", "batch")
    assert code == 0, err
    assert abs(json.loads(out)["mean_surge_velocity"] - best["mean_surge_velocity"]) <= 1e-9


def test_crew_files_in_both_curve_layouts():
    sc = rowsim.load_scenario(M4)
    c = api.load_crew(CREW, sc)
    ada, bea = c.rowers[0].curve, c.rowers[1].curve
    assert (ada.catch_angle, ada.finish_angle) == (-54.0, 33.0)
    assert (bea.catch_angle, bea.finish_angle) == (-54.0, 36.0)      # the first drive of the export
    for curve in (ada, bea):
        assert curve.values[0] == curve.values[-1] == 0.0 and curve.values.max() == 1.0
    seated = crew_mod.crew_scenario(sc, c)
    assert seated["technique"]["force_direction"] == "shaft-normal"
    b = api.build_boat(api.Scenario(seated, sc.path))
    # the kinematics put the first rower's drive on the curve's arc
    d = float(b.rowers.drive_fraction)
    a = b.rowers.phase_moments(np.array([0.0, d]))["oar_angle"][:, 0] / build.DEG
    assert np.allclose(a, [-54.0, 33.0], atol=1e-9)


GOOD = "angle_deg,force_N\n" + "".join(f"{-50 + 9 * i},{100 * i * (11 - i)}\n" for i in range(12))


@pytest.mark.parametrize("curve, needle", [
    (GOOD.replace("-23,2400", "-23,abc"), "line 5: not a number"),
    (GOOD.replace("-50,0", "-95,0"), "line 2: oar angle -95 deg beyond +-90"),
    (GOOD.replace("-41,", "-60,"), "line 3: the oar angle goes backwards"),
    ("angle_deg,force_N\n-50,0\n0,900\n40,0\n", "at least 10 needed"),
    ("angle_deg,force_N\n", "at least 10 needed"),
    (b"\xff\xfe".decode("latin-1"), "not UTF-8"),
])
def test_bad_force_curves_exit_2(tmp_path, capsys, curve, needle):
    shutil.copy(M4, tmp_path / "m4_race.toml")
    shutil.copy(os.path.join(STUDIES, "m4_race.hydro.json"), tmp_path / "m4_race.hydro.json")
    (tmp_path / "bad.csv").write_bytes(curve.encode("latin-1"))
    crew = write(tmp_path, "crew.toml", rower("A", force_curve="bad.csv") + "".join(rower(n) for n in "BCD"))
    code, out, err = run(capsys, "lineup", str(tmp_path / "m4_race.toml"), "--crew", crew)
    assert code == 2, err
    fuzzing.verdict(code, out, err)
    assert "bad.csv" in err and needle in err, err


@pytest.mark.parametrize("text, needle", [
    ("".join(rower(n) for n in "ABC"), "rower: 3 rowers for the 4 seats"),
    ("".join(rower(n) for n in "ABCDE"), "rower: 5 rowers for the 4 seats"),
    ("".join(rower(n) for n in "ABCA"), "rower[4].name: duplicate name 'A'"),
    (rower("A", side="port") + rower("B", side="port") + rower("C", side="port") + rower("D"),
     "3 rowers row only port but the boat has 2 port seats"),
    (rower("A") + rower("B") + rower("C") + rower("D").replace("peak_force", "peak"),
     "rower[4].peak: unknown key"),
    (rower("A", mass=-3.0) + "".join(rower(n) for n in "BCD"), "rower[1].mass"),
    ("[[rower]\n", "not valid TOML"),
])
def test_bad_crew_files_exit_2_and_write_nothing(tmp_path, capsys, text, needle):
    crew = write(tmp_path, "crew.toml", text)
    out_dir = tmp_path / "out"
    code, out, err = run(capsys, "simulate", M4, "--crew", crew, "--out", str(out_dir))
    assert code == 2, err
    fuzzing.verdict(code, out, err)
    assert "crew.toml" in err and needle in err, err
    assert not out_dir.exists()
    code, out, err = run(capsys, "lineup", M4, "--crew", crew, "--json")
    assert code == 2 and needle in err and out == "", err


def test_bad_orders_exit_2(tmp_path, capsys):
    for order, needle in (("Ada,Bea,Cal", "name every rower"), ("Ada,Bea,Cal,Zed", "no rower 'Zed'"),
                          ("Ada,Bea,Cal,Dan", "Ada rows port only, seat 1 is starboard")):
        code, out, err = run(capsys, "simulate", M4, "--crew", CREW, "--order", order, "--engine", "batch")
        assert code == 2 and needle in err, (order, err)
    code, out, err = run(capsys, "simulate", M4, "--crew", CREW, "--engine", "batch")
    assert code == 2 and "the file's order (bow first): Ada rows port only" in err, err


def test_measured_curve_is_the_same_law_on_floats_and_arrays():
    sc = rowsim.load_scenario(M4)
    c = api.load_crew(CREW, sc)
    b = api.build_boat(api.Scenario(crew_mod.crew_scenario(sc, c), sc.path))
    t = np.linspace(0.0, b.period, 37, endpoint=False)
    crew = b.rowers.moments(t, exact=True)
    batch = b.oars.loads(t, crew["hands"])["oarlock_force"]
    for k, tk in enumerate(t):
        one = b.oars.loads(float(tk), crew["hands"][k])["oarlock_force"]
        assert np.allclose(one, batch[k], rtol=1e-12, atol=1e-9)
    # the measured rowers (Ada seat 1, Bea seat 2) pull a drive of their curves'
    # peak, zero at the catch
    drive = t < b.drive_time
    F = np.hypot(batch[..., 0], batch[..., 1])
    assert np.allclose(F[0], 0.0, atol=1e-9)
    assert F[drive, 0].max() <= c.rowers[0].curve.peak + 1e-6
    assert F[drive, 0].max() > 0.9 * c.rowers[0].curve.peak


def test_powerline_export_starting_inside_a_drive_takes_the_next_whole_one(tmp_path):
    t = np.arange(0.0, 3.0, 0.02)
    angle = -10.0 + 40.0 * np.sin(2.0 * np.pi * t / 1.6)          # starts rising, mid-drive
    force = np.maximum(0.0, np.cos(2.0 * np.pi * t / 1.6)) * 1000.0 + 5.0
    text = "Time,Gate Angle,Gate Force X\ns,deg,N\n" + "".join(
        f"{a:.3f},{b:.3f},{c:.3f}\n" for a, b, c in zip(t, angle, force))
    c = crew_mod.read_force_curve(write(tmp_path, "export.csv", text))
    assert (c.catch_angle, c.finish_angle) == (pytest.approx(-50.0, abs=0.05), pytest.approx(30.0, abs=0.05))
    assert len(c.knots) == 41                 # one row every 0.02 s over half of the 1.6 s cycle


CREW_STUDY = f'''scenario = "{M4}"
crew = "{CREW}"
order = ["Dan", "Cal", "Bea", "Ada"]
sampler = "latin-hypercube"
samples = 8
seed = 3
outputs = ["mean_surge_velocity"]
orders = [1]

[[inputs]]
name = "cadence"
key = "technique.cadence"
distribution = "normal"
mean = 36.0
std = 1.0
unit = "strokes/min"

[[inputs]]
name = "stroke_mass"
key = "seat.4.mass"
distribution = "normal"
mean = 88.0
std = 2.0
unit = "kg"
'''


def test_a_crews_study_rows_each_sample_as_the_crew_seated_alone(tmp_path):
    """A study file's crew is seated as simulate --crew seats it; each sample
    of a chunk equals the seated crew rowing that sample alone (the orbit
    search's tolerance), curves and per-seat values included."""
    from rowsim import study_definition, study_evaluation
    from rowsim.batch import BatchEngine
    st = study_definition.load_study(write(tmp_path, "s.toml", CREW_STUDY))
    seated = dict(api.seat_crew(M4, CREW, "Dan,Cal,Bea,Ada"))
    assert st["crew_order"] == ["Dan", "Cal", "Bea", "Ada"]
    assert st["scenario_data"]["seat"]["4"] == seated["seat"]["4"]
    assert len(st["scenario_data"]["force_curves"]) == 2
    keys = ["technique.cadence", "seat.4.mass"]
    x = np.array([[35.0, 86.0], [37.0, 90.5], [36.2, 88.0]])
    engine = dict(st["engine"], centre={"technique.cadence": 36.0, "seat.4.mass": 88.0},
                  spread={"technique.cadence": 1.0, "seat.4.mass": 2.0})
    v, eta, failures, _ = study_evaluation.evaluate_chunk(st["scenario_data"], keys, x, engine)
    assert failures == [None, None, None]
    for (c, m), vi in zip(x, v):
        alone = BatchEngine(seated, {"technique.cadence": np.array([c]), "seat.4.mass": np.array([m])},
                            steps_per_stroke=st["engine"]["steps_per_stroke"]).run().mean_surge_velocity[0]
        assert abs(vi - alone) <= 1e-6, (c, m, vi, alone)
    # the crew rows at its own 36 /min at the centre: the lineup's order, batched
    best = crew_mod.load_crew(CREW, "sweep")
    ranked = lineups.evaluate_orders(api.load_scenario(M4), best, [[3, 2, 1, 0]])
    assert abs(v[2] - ranked["mean_surge_velocity"][0]) < 5e-3      # 36.2 /min against 36


def test_a_crews_study_end_to_end_and_its_refusals(tmp_path, capsys):
    path = write(tmp_path, "s.toml", CREW_STUDY)
    code, out, err = run(capsys, "study", path, "--out", str(tmp_path / "st"), "--json", "--workers", "1")
    assert code == 0, err
    assert json.loads(out)["crew"] == {"file": CREW, "order": ["Dan", "Cal", "Bea", "Ada"]}
    assert "seated bow to stroke: Dan, Cal, Bea, Ada" in (tmp_path / "st" / "report.md").read_text()
    from rowsim import study_definition
    before = study_definition.fingerprint(study_definition.load_study(path))
    copy_ = tmp_path / "crew.toml"
    shutil.copy(CREW, copy_)
    for f in ("ada_gate_force.csv", "bea_powerline.csv"):
        (tmp_path / "crews").mkdir(exist_ok=True)
        shutil.copy(os.path.join(STUDIES, "crews", f), tmp_path / "crews" / f)
    moved = write(tmp_path, "s2.toml", CREW_STUDY.replace(CREW, str(copy_)))
    same = study_definition.fingerprint(study_definition.load_study(moved))
    (tmp_path / "crews" / "ada_gate_force.csv").write_text(
        (tmp_path / "crews" / "ada_gate_force.csv").read_text() + "# an edit\n")
    edited = study_definition.fingerprint(study_definition.load_study(moved))
    assert before != same != edited         # the study file, then a curve file, differ
    for old, new, needle in (
            ('key = "seat.4.mass"', 'key = "crew.mass"', "inputs[1].key: the crew file sets crew.mass seat by seat"),
            ('order = ["Dan", "Cal", "Bea", "Ada"]', 'order = ["Dan", "Cal", "Bea", "Zoe"]', "order: no rower 'Zoe'"),
            ('order = ["Dan", "Cal", "Bea", "Ada"]', 'order = ["Ada", "Cal", "Bea", "Dan"]', "order: Ada rows port only, seat 1 is starboard"),
            (f'crew = "{CREW}"\n', "", "order: an order seats a crew")):
        bad = write(tmp_path, "bad.toml", CREW_STUDY.replace(old, new))
        code, out, err = run(capsys, "study", bad, "--out", str(tmp_path / "no"))
        assert code == 2 and needle in err and not (tmp_path / "no").exists(), err
    code, out, err = run(capsys, "study", path, "--out", str(tmp_path / "no"), "--backend", "fmu")
    assert code == 2 and "crew: a crew's study runs on the batched engine" in err, err


def test_the_shipped_crew_study_seats_the_example_crew_at_its_own_values():
    """studies/m4_crew_study.toml: each input's mean is the seated crew's own value."""
    from rowsim import study_definition
    st = study_definition.load_study(os.path.join(STUDIES, "m4_crew_study.toml"))
    seated = st["scenario_data"]
    own = {"technique.cadence": seated["technique"]["cadence"], "seat.4.mass": seated["seat"]["4"]["mass"],
           "seat.1.fx_max": seated["seat"]["1"]["fx_max"]}
    assert {i["key"]: i["mean"] for i in st["inputs"]} == own
    assert st["crew_order"] == ["Dan", "Cal", "Bea", "Ada"]


def test_a_crews_study_checks_the_crew_as_simulate_does(tmp_path, capsys):
    """A crew study refuses, before its folder, a rower who cannot reach in
    this boat and an order entry with a comma (which would name two rowers)."""
    short = tmp_path / "crew.toml"
    short.write_text(open(CREW).read().replace("stature = 1.90 ", "stature = 1.70 ")
                     .replace('"crews/', f'"{os.path.join(STUDIES, "crews")}/'))
    for study, needle in ((CREW_STUDY.replace(CREW, str(short)), "crew.toml: rower[4]: Dan in m4_race.toml"),
                          (CREW_STUDY.replace('["Dan", "Cal", "Bea", "Ada"]', '["Dan,Cal", "Bea", "Ada"]'),
                           "order: expected the rowers' names")):
        code, out, err = run(capsys, "study", write(tmp_path, "s.toml", study), "--out", str(tmp_path / "no"))
        assert code == 2 and needle in err and not (tmp_path / "no").exists(), err
