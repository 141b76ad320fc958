"""A rower's drive curve from an NK EmPower Oarlock export (orchestrator/empower.py):
the curve passes through the five points of the median stroke, the strokes
are picked as documented (complete, above the threshold, of one interval),
the threshold follows the rig, the same curve in the generic layout rows the
same boat speed, and bad exports exit 2 naming the file and the line."""
import json
import os
import re

import numpy as np
import pytest

from rowsim import crew as crew_mod, empower
from test_crew import run, write
from rowsim.paths import M4_RACE as M4, STUDIES

EXAMPLE = os.path.join(STUDIES, "crews", "cal_empower.csv")

HEADER = ("Interval,Stroke Rate,Total Strokes,Power,Catch,Slip,Finish,Wash,Force Avg,Work,Force Max,"
          "Max Force Angle\n(Interval),(SPM),(Strokes),(Watts),(Degrees),(Degrees),(Degrees),(Degrees),"
          "(Newtons),(Joules),(Newtons),(Degrees)\n")


def export(strokes, header=HEADER, section="Per-Stroke Data:"):
    """An export in LiNK's layout: stroke = (interval, catch, slip, finish, wash, peak, peak angle)."""
    rows = "".join(f"{i},36,{k},500,{c},{s},{f},{w},600,900,{p},{a}\n"
                   for k, (i, c, s, f, w, p, a) in enumerate(strokes, start=1))
    return ("Session Information:,,,,Device Information:\n\nName:,test,,,Model:,SpeedCoach GPS Pro\n\n"
            + section + "\n\n" + header + rows)


def curve_at(curve, angle):
    """The curve's force (N) at oar angles (deg), through its drive-law spline."""
    from rowsim.components import splines
    knots, coef = curve.spline
    u = (np.asarray(angle) - curve.catch_angle) / (curve.finish_angle - curve.catch_angle)
    return curve.peak * splines.evaluate(coef, knots, u)


def four(tmp_path, *rowers, head=""):
    """crew.toml of a four in the M4- file: rowers A, B, ... with the given
    tables' extra lines (a curve, an interval, a fullness), the others the
    polynomial at 1300 N; ``head`` the lines above the rowers (a cadence)."""
    return write(tmp_path, "crew.toml", head + "".join(
        f'[[rower]]\nname = "{n}"\nmass = 85.0\nstature = 1.93\nside = "both"\n'
        + (rowers[i] if i < len(rowers) else "peak_force = 1300.0\n") for i, n in enumerate("ABCD")))


def sine_curve(tmp_path):
    """g.csv: a generic curve, half a sine from -60 to +40 deg, peak 1000 N."""
    return write(tmp_path, "g.csv", "angle_deg,force_N\n" + "".join(
        f"{a},{1000 * np.sin(np.pi * (a + 60) / 100):.3f}\n" for a in range(-60, 41, 5)))


def test_the_curve_passes_through_the_median_stroke_and_the_rig_sets_the_threshold(tmp_path):
    strokes = [(1, -60 + d, 5, 40 - d, 12, 1000 + 10 * d, -15) for d in (-2, -1, 0, 1, 2)]
    path = write(tmp_path, "e.csv", export(strokes))
    for rig, threshold in (("scull", 100.0), ("sweep", 200.0)):
        c = crew_mod.read_force_curve(path, rig)
        assert (c.catch_angle, c.finish_angle, c.peak) == (-60.0, 40.0, 1000.0)
        F = curve_at(c, [-60.0, -55.0, -15.0, 28.0, 40.0])
        assert np.allclose(F, [0.0, threshold, 1000.0, threshold, 0.0], atol=1e-6)
        inside = np.linspace(-60.0, 40.0, 401)
        f = curve_at(c, inside)
        assert f.max() <= 1000.0 + 1e-6 and f.min() >= -1e-6        # one rise, one fall: no overshoot
        assert np.all(np.diff(f[inside <= -15.0]) >= -1e-9) and np.all(np.diff(f[inside >= -15.0]) <= 1e-9)


def test_strokes_are_picked_complete_above_the_threshold_and_by_interval(tmp_path):
    piece = [(2, -55, 4, 33, 10, p, -12) for p in (1200, 1250, 1300, 1210, 1290, 1270)]
    text = export([(1, -40, 3, 25, 8, 450, -5)] * 7 + piece + [(2, -70, 9, 45, 20, 150, 0)] * 4)
    text = text.replace("\n2,36,8,500,-55,4,33,10,600,900,1200,-12\n", "\n2,36,8,500,-55,---,33,---,600,900,1200,-12\n")
    path = write(tmp_path, "e.csv", text)
    c = crew_mod.read_force_curve(path, "sweep", 2)
    # the stroke without slip and wash is dropped, and the four strokes below 200 N: the median of
    # 1250, 1300, 1210, 1290, 1270
    assert (c.catch_angle, c.finish_angle, c.peak) == (-55.0, 33.0, 1270.0)
    assert crew_mod.read_force_curve(path, "sweep", 1).peak == 450.0
    assert crew_mod.read_force_curve(path, "sweep").peak == 450.0          # 7 paddle strokes, 5 piece strokes
    # as a scull (100 N) the four weak strokes count too: the median of 150 x 4 and the five
    assert crew_mod.read_force_curve(path, "scull", 2).peak == 1210.0


def test_link_1_exports_and_pound_forces_read_alike(tmp_path):
    strokes = [(1, -58, 4, 36, 11, 900, -10)] * 6
    new = crew_mod.read_force_curve(write(tmp_path, "a.csv", export(strokes)), "scull")
    old_header = HEADER.replace("Max Force Angle", "Force Max Angle")
    old = crew_mod.read_force_curve(write(tmp_path, "b.csv", export(strokes, old_header, "Session Detail Data:")),
                                    "scull")
    assert (old.catch_angle, old.peak) == (new.catch_angle, new.peak) and np.allclose(old.values, new.values)
    pounds = export([(1, -58, 4, 36, 11, 900 / empower.LBF, -10)] * 6,
                    HEADER.replace("(Newtons),(Degrees)\n", "(Pounds),(Degrees)\n"))
    assert crew_mod.read_force_curve(write(tmp_path, "c.csv", pounds), "scull").peak == pytest.approx(900.0)


def test_an_empower_rower_rows_as_the_same_curve_in_the_generic_layout(tmp_path, capsys):
    c = crew_mod.read_force_curve(EXAMPLE, "sweep", 2)
    angle = c.catch_angle + c.knots * (c.finish_angle - c.catch_angle)
    generic = "angle_deg,force_N\n" + "".join(f"{float(a)!r},{float(f)!r}\n" for a, f in zip(angle, c.values * c.peak))
    write(tmp_path, "cal.csv", generic)
    runs = {}
    for name, curve in (("empower", f'force_curve = "{EXAMPLE}"\ninterval = 2\n'),
                        ("generic", 'force_curve = "cal.csv"\n')):
        text = "".join(f'[[rower]]\nname = "{n}"\nmass = 85.0\nstature = 1.93\nside = "both"\n'
                       + (curve if n == "Cal" else "peak_force = 1300.0\n") for n in ("Ann", "Bo", "Cal", "Di"))
        code, out, err = run(capsys, "simulate", M4, "--crew", write(tmp_path, f"{name}.toml", text),
                             "--engine", "batch")
        assert code == 0, err
        runs[name] = json.loads(out)["mean_surge_velocity"]
    assert 4.0 < runs["empower"] < 6.5
    assert runs["empower"] == pytest.approx(runs["generic"], abs=1e-9)


@pytest.mark.parametrize("change, needle", [
    (lambda t: t.replace(",Force Max,", ",Force Peak,"), "no force max column"),
    (lambda t: t.replace("(Newtons),(Degrees)\n", "(Kilograms),(Degrees)\n"), "Force Max unit"),
    (lambda t: t.replace("(Degrees),(Degrees),(Degrees)", "(Radians),(Degrees),(Degrees)", 1), "expected (Degrees)"),
    (lambda t: t.replace(",-60,5,", ",-60,five,", 1), "not a number"),
    (lambda t: t.replace(",-60,5,", ",-60,nan,", 1), "must be finite"),
    (lambda t: t.replace(",-15\n", ",-59\n"), "no profile"),
    (lambda t: t.replace(",-15\n", ",35\n"), "check the export's angle convention"),
    (lambda t: t.replace(",-60,5,40,12,600,900,1000,-15\n", ",---,---,---,---,---,---,---,---\n"),
     "a session rowed without an EmPower Oarlock"),
    (lambda t: t.replace(",40,12,", ",-5,12,"), "finish above 0"),
    (lambda t: t.replace(",1000,", ",150,"), "strokes of the export"),
])
def test_bad_exports_exit_2_naming_the_file_and_the_line(tmp_path, capsys, change, needle):
    text = change(export([(1, -60, 5, 40, 12, 1000, -15)] * 5))
    write(tmp_path, "e.csv", text)
    crew = four(tmp_path, 'force_curve = "e.csv"\n')
    code, out, err = run(capsys, "simulate", M4, "--crew", crew, "--engine", "batch")
    assert code == 2 and out == "" and "Traceback" not in err
    assert err.count("\n") == 1 and "e.csv: line " in err and needle in err, err


@pytest.mark.parametrize("curve, interval, needle", [
    ("e.csv", "3", "0 strokes of interval 3"),
    ("e.csv", '"2"', "rower[1].interval: expected an interval number"),
    ("e.csv", "0", "rower[1].interval: expected an interval number"),
    ("g.csv", "1", "g.csv: an interval is picked only from an EmPower export"),
    (None, "1", "rower[1].interval: an interval is picked only from an EmPower export"),
])
def test_a_bad_interval_exits_2(tmp_path, capsys, curve, interval, needle):
    write(tmp_path, "e.csv", export([(1, -60, 5, 40, 12, 1000, -15)] * 5))
    sine_curve(tmp_path)
    first = (f'force_curve = "{curve}"\n' if curve else "peak_force = 1300.0\n") + f"interval = {interval}\n"
    crew = four(tmp_path, first)
    code, out, err = run(capsys, "simulate", M4, "--crew", crew, "--engine", "batch")
    assert code == 2 and out == "" and err.count("\n") == 1 and needle in err, err


def test_the_export_says_what_rate_and_boat_speed_its_strokes_were_rowed_at(tmp_path, capsys):
    header = HEADER.replace("Interval,Stroke Rate,", "Interval,Speed (GPS),Stroke Rate,").replace(
        "(Interval),(SPM),", "(Interval),(M/S),(SPM),")
    rows = [(1, 4.9, 34, 900), (1, "---", 35, 950), (1, 5.1, 36, 1000), (1, 5.0, 35, 1050),
            (1, 5.3, 38, 1100), (1, 9.9, 50, 150)]            # the last stroke is below 200 N: not counted
    text = export([]).replace(HEADER, header) + "".join(
        f"{i},{v},{r},{k},500,-55,4,33,10,600,900,{p},-12\n" for k, (i, v, r, p) in enumerate(rows, start=1))
    c = crew_mod.read_force_curve(write(tmp_path, "e.csv", text), "sweep", 1)
    assert c.measured == {"strokes": 5, "interval": 1, "stroke_rate": 35.0, "boat_speed": 5.05,
                          "speed_source": "GPS", "work": 900.0, "oar_length": None, "inboard": None,
                          "oarlock_side": None}
    code, out, err = run(capsys, "simulate", M4, "--crew", four(tmp_path, 'force_curve = "e.csv"\ninterval = 1\n'),
                         "--engine", "batch")
    assert code == 0, err
    said = json.loads(out)["measured"]["A"]
    assert {k: said[k] for k in c.measured} == c.measured and 0.0 < said["profile_fullness"] < 1.0
    assert crew_mod.read_force_curve(EXAMPLE, "sweep").measured["speed_source"] == "GPS"
    # a generic curve says nothing of its strokes
    assert crew_mod.read_force_curve(sine_curve(tmp_path)).measured is None


WORK_HEADER = HEADER.replace(",Work,", ",Work,")        # the layout's Work column, (Joules)


def test_a_work_matched_curve_does_the_measured_work_through_the_five_points(tmp_path, capsys):
    import rowsim
    from rowsim import api
    from rowsim.components import build
    sc = rowsim.load_scenario(M4)
    r_h, L = float(build.hand_radius(sc)), sc["rigging"]["oar_length"]
    lever = r_h * (L - r_h) / L
    # strokes whose Work column says 900 J (export() writes it): catch -55, finish 33 deg, peak 1000 N
    path = write(tmp_path, "e.csv", export([(1, -55, 4, 33, 10, 1000, -12)] * 5))
    crew = four(tmp_path, 'force_curve = "e.csv"\nfullness = "work"\n')
    c = api.load_crew(crew, sc).rowers[0].curve
    angle = c.catch_angle + c.knots * (c.finish_angle - c.catch_angle)
    force = c.values * c.peak
    integral = float(np.sum((force[1:] + force[:-1]) / 2.0 * np.diff(np.radians(angle))))
    assert integral * lever == pytest.approx(900.0, rel=1e-3)
    assert np.allclose(curve_at(c, [-55.0, -51.0, -12.0, 23.0, 33.0]), [0.0, 200.0, 1000.0, 200.0, 0.0], atol=1e-6)
    m = c.measured
    assert m["work"] == 900.0 and m["fullness_exponent"] >= 1.0
    assert m["work_fullness"] == pytest.approx(integral / np.radians(88.0) / 1000.0, rel=1e-3)
    # the default keeps the cubic through the points and says what the work asks for beside it
    default = write(tmp_path, "crew2.toml", open(crew).read().replace('fullness = "work"\n', ""))
    d = api.load_crew(default, sc).rowers[0].curve
    assert "fullness_exponent" not in d.measured and d.measured["work_fullness"] == pytest.approx(m["work_fullness"])
    assert d.measured["profile_fullness"] < d.measured["work_fullness"]
    del path


@pytest.mark.parametrize("rower, work, needle", [
    ('force_curve = "e.csv"\nfullness = "full"\n', 900, "rower[1].fullness: must be one of profile, work"),
    ('peak_force = 1300.0\nfullness = "work"\n', 900, "rower[1].fullness: a fullness is chosen only"),
    ('force_curve = "g.csv"\nfullness = "work"\n', 900, 'rower[1].fullness: "work" needs an EmPower export'),
    ('force_curve = "e.csv"\nfullness = "work"\n', 5000, "above the peak"),
    ('force_curve = "e.csv"\nfullness = "work"\n', 100, "less than a straight profile"),
])
def test_a_bad_fullness_exits_2(tmp_path, capsys, rower, work, needle):
    write(tmp_path, "e.csv", export([(1, -55, 4, 33, 10, 1000, -12)] * 5).replace(",600,900,", f",600,{work},"))
    sine_curve(tmp_path)
    crew = four(tmp_path, rower)
    code, out, err = run(capsys, "simulate", M4, "--crew", crew, "--engine", "batch")
    assert code == 2 and out == "" and err.count("\n") == 1 and needle in err, err


def test_the_crew_rows_at_the_exports_rate_when_asked(tmp_path, capsys):
    """cadence = "measured": the crew rows at the mean of its exports' median
    rates, which the JSON's technique cadence shows; refused naming the key
    where no export gives a rate or the exports are not one piece."""
    def export_at(rate):
        rows = "".join(f"1,{rate + d},{k},500,-55,4,33,10,600,900,{1000 + 10 * k},-12\n"
                       for k, d in enumerate((-0.2, 0.0, 0.1, 0.0, 0.3), start=1))
        return export([]) + rows

    write(tmp_path, "a.csv", export_at(37.0))
    write(tmp_path, "b.csv", export_at(37.4))
    write(tmp_path, "c.csv", export_at(39.0))

    def crew(curves, cadence='"measured"'):
        return four(tmp_path, *(f'force_curve = "{c}"\n' for c in curves), head=f"cadence = {cadence}\n")

    c = crew_mod.load_crew(crew(["a.csv", "b.csv"]))
    assert c.cadence == pytest.approx(37.2, abs=1e-12)        # the medians 37.0 and 37.4
    code, out, err = run(capsys, "simulate", M4, "--crew", crew(["a.csv", "b.csv"]), "--engine", "batch")
    assert code == 0, err
    result = json.loads(out)
    assert {n: m["stroke_rate"] for n, m in result["measured"].items()} == {"A": 37.0, "B": 37.4}
    assert result["cadence_source"] == "measured" and result["cadence"] == pytest.approx(37.2, abs=1e-12)
    same = json.loads(run(capsys, "simulate", M4, "--crew", crew(["a.csv", "b.csv"], "37.2"),
                          "--engine", "batch")[1])
    assert result["mean_surge_velocity"] == same["mean_surge_velocity"] and same["cadence_source"] == "crew file"
    for curves, needle in ((["a.csv", "c.csv"], "not one piece (A 37.0 /min, B 39.0 /min)"),
                           ([], "none gives a stroke rate")):
        with pytest.raises(crew_mod.ScenarioError, match=r"cadence: .*" + re.escape(needle)):
            crew_mod.load_crew(crew(curves))
    code, out, err = run(capsys, "simulate", M4, "--crew", crew([], '"fast"'))
    assert code == 2 and 'cadence: expected a number (strokes/min) or "measured", got \'fast\'' in err, err


def test_the_exports_oarlock_settings_are_read_and_set_beside_the_boat_files(tmp_path, capsys):
    """LiNK's "Oarlock Settings" (oar and inboard in cm, the side) are reported
    in m; unset or implausible values (a LiNK 1.26 export writes 0 and
    90760488) are None; simulate --crew says where the boat file's rig differs."""
    m = crew_mod.read_force_curve(EXAMPLE, "sweep", 2).measured
    assert (m["oar_length"], m["inboard"], m["oarlock_side"]) == (3.74, 1.15, "port")
    block = ("Session Information:,,,,Device Information:,,,,Oarlock Information:,,,,Oarlock Settings:\n"
             "Type:,Just Go,,,Serial:,1,,,,,,,Port Starboard:,{side}\n"
             "System of Units:,Meters/Split500,,,Firmware Version:,2,,,,,,,Oar Length:,{oar}\n"
             "Speed Input:,GPS,,,Profile Version:,0.02,,,,,,,Inboard Length:,{inboard}\n")
    strokes = [(1, -60, 5, 40, 12, 600, -15)] * 5
    for (side, oar, inboard), said in ((("Starboard", "287", "88"), (2.87, 0.88, "starboard")),
                                       (("32", "0", "90760488"), (None, None, None)),
                                       (("---", "---", "---"), (None, None, None)),
                                       (("Port", "88", "287"), (None, None, "port"))):
        text = block.format(side=side, oar=oar, inboard=inboard) + export(strokes).split("\n", 1)[1]
        got = crew_mod.read_force_curve(write(tmp_path, "e.csv", text), "scull").measured
        assert (got["oar_length"], got["inboard"], got["oarlock_side"]) == said, (side, oar, inboard)
    crew = four(tmp_path, f'force_curve = "{EXAMPLE}"\ninterval = 2\n')
    boat = os.path.join(STUDIES, "boats", "m4-.toml")
    for extra, tail in (([], "the port oarlock, oar 3.74 m, inboard 1.15 m\n"),
                        (["--set", "rigging.oar_length=3.76"], "(rowed here on the boat file's 3.76 / 1.15 m)\n")):
        code, out, err = run(capsys, "simulate", boat, "--crew", crew, "--out", str(tmp_path / "run"), *extra)
        assert code == 0, err
        line = next(x for x in out.splitlines(keepends=True) if x.startswith("A's EmPower export"))
        assert line.endswith(tail), line


def test_force_curve_lists_an_exports_intervals_as_a_crew_file_would_read_them(tmp_path, capsys):
    """`rowsim force-curve`: each interval's medians are what ``interval = N``
    takes (the same StrokeProfile), the whole session last; an interval whose
    five points make no curve says why; other layouts give their arc and peak."""
    code, out, err = run(capsys, "force-curve", EXAMPLE, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert (d["layout"], d["threshold"], d["oar_length"], d["oarlock_side"]) == ("EmPower", 200.0, 3.74, "port")
    assert [r["interval"] for r in d["intervals"]] == [1, 2, None]
    assert [r["strokes"] for r in d["intervals"]] == [20, 58, 78]
    for row in d["intervals"]:
        m = crew_mod.read_force_curve(EXAMPLE, "sweep", row["interval"]).measured
        assert {k: row[k] for k in m if k in row} == {k: m[k] for k in m if k in row}
        assert "refused" not in row
    bad = export([(1, -60, 5, 40, 12, 600, -15)] * 5 + [(2, -62, 4, 38, 19, 300, 32)] * 5)
    code, out, err = run(capsys, "force-curve", write(tmp_path, "e.csv", bad), "--rig", "scull")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[2].split()[:2] == ["1", "5"] and lines[3].split()[:2] == ["2", "5"]
    assert lines[4].startswith("       2  no curve: the median stroke is no profile")
    code, out, err = run(capsys, "force-curve", os.path.join(STUDIES, "crews", "ada_gate_force.csv"))
    assert code == 0 and out.startswith(os.path.join(STUDIES, "crews", "ada_gate_force.csv") + ": generic curve")
    code, out, err = run(capsys, "force-curve", write(tmp_path, "x.csv", "angle_deg,force_N\n1,nope\n"))
    assert code == 2 and out == "" and "x.csv: line 2" in err, err


def test_a_scullers_two_oarlocks_row_as_their_mean(tmp_path, capsys):
    """force_curve = [one, other] for a sculler: the curve rowed is the mean
    of the two at each fraction of their arcs (mean catch and finish), the
    same whichever is named first; two copies of one export row exactly as
    that export alone; the mean is the forces' mean where the two share
    samples; a list is refused for sweep rowers and for other than two files."""
    one = export([(1, -62, 5, 40, 12, 600, -15)] * 5)
    other = export([(1, -58, 7, 44, 10, 500, -10)] * 5)
    write(tmp_path, "a.csv", one)
    write(tmp_path, "b.csv", other)
    m1x = os.path.join(STUDIES, "boats", "m1x.toml")

    def crew(files, extra=""):
        return write(tmp_path, "crew.toml", f'[[rower]]\nname = "S"\nmass = 80.0\nstature = 1.85\n'
                                            f"force_curve = {json.dumps(files)}\n{extra}")

    c = crew_mod.load_crew(crew(["a.csv", "b.csv"]), "scull")
    mean = c.rowers[0].curve
    a, b = c.rowers[0].oarlock_curves
    assert (mean.catch_angle, mean.finish_angle) == (-60.0, 42.0)
    u = np.asarray(mean.knots)
    want = 0.5 * (curve_at(a, a.catch_angle + u * (a.finish_angle - a.catch_angle))
                  + curve_at(b, b.catch_angle + u * (b.finish_angle - b.catch_angle)))
    assert np.allclose(mean.peak * np.asarray(mean.values), want, rtol=0, atol=1e-9)
    assert mean.measured["oarlocks"][0]["peak"] == 600.0 and mean.measured["oarlocks"][1]["peak"] == 500.0

    def speed(files):
        code, out, err = run(capsys, "simulate", m1x, "--crew", crew(files), "--engine", "batch")
        assert code == 0, err
        return json.loads(out)["mean_surge_velocity"]

    assert speed(["a.csv", "b.csv"]) == speed(["b.csv", "a.csv"])
    assert speed(["a.csv", "a.csv"]) == speed("a.csv")
    for files, rig, needle in ((["a.csv", "b.csv"], "sweep", "a sweep rower has one oarlock"),
                               (["a.csv", "b.csv", "a.csv"], "scull", "a sculler's two oarlocks"),
                               (["a.csv", 3], "scull", "expected a file name or two")):
        with pytest.raises(crew_mod.ScenarioError, match=re.escape(needle)):
            crew_mod.load_crew(crew(files, 'side = "port"\n'), rig)


def test_a_scullers_two_work_matched_oarlocks_each_do_their_work(tmp_path):
    """fullness = "work" with two oarlocks: each oarlock's hump is solved for
    its own export's work, and the curve rowed is the mean of the two solved."""
    write(tmp_path, "a.csv", export([(1, -62, 5, 40, 12, 1300, -15)] * 5))      # 900 J a stroke each
    write(tmp_path, "b.csv", export([(1, -58, 7, 44, 10, 1200, -10)] * 5))
    path = write(tmp_path, "crew.toml", '[[rower]]\nname = "S"\nmass = 80.0\nstature = 1.85\n'
                                        'force_curve = ["a.csv", "b.csv"]\nfullness = "work"\n')
    import rowsim
    sc = rowsim.load_scenario(os.path.join(STUDIES, "boats", "m1x.toml"))
    r = crew_mod.match_measured_work(crew_mod.load_crew(path, "scull"), sc).rowers[0]
    a, b = r.oarlock_curves
    assert "fullness_exponent" in a.measured and "fullness_exponent" in b.measured
    again = crew_mod.mean_of_oarlocks((a, b))
    assert np.array_equal(r.curve.values, again.values) and r.curve.peak == again.peak
    assert r.curve.measured["work_fullness"] == pytest.approx(
        0.5 * (a.measured["work_fullness"] + b.measured["work_fullness"]))


def test_calibrate_fits_the_boats_drag_to_the_speed_the_exports_measured(tmp_path, capsys):
    """calibrate --crew --target measured: the drag factor at which the crew,
    at its exports' rate, rows the boat speed its exports logged; that factor
    given back to simulate --crew rows that speed; refusals name what is missing."""
    header = HEADER.replace("Interval,Stroke Rate,", "Interval,Speed (GPS),Stroke Rate,").replace(
        "(Interval),(SPM),", "(Interval),(M/S),(SPM),")
    rows = "".join(f"1,{v},30,{k},500,-62,5,40,12,600,900,{p},-15\n"
                   for k, (v, p) in enumerate([(4.3, 590), (4.4, 600), (4.5, 610), (4.4, 600), (4.4, 605)],
                                              start=1))
    write(tmp_path, "e.csv", export([]).replace(HEADER, header) + rows)
    crew = write(tmp_path, "crew.toml", 'cadence = "measured"\n[[rower]]\nname = "S"\nmass = 80.0\n'
                                        'stature = 1.85\nforce_curve = "e.csv"\n')
    m1x = os.path.join(STUDIES, "boats", "m1x.toml")
    code, out, err = run(capsys, "calibrate", m1x, "--crew", crew, "--target", "measured")
    assert code == 0, err
    fit = json.loads(out)
    assert (fit["target"], fit["target_source"], fit["cadence"], fit["cadence_source"]) == (4.4, "measured", 30.0,
                                                                                          "measured")
    code, out, err = run(capsys, "simulate", m1x, "--crew", crew, "--json", "--out", str(tmp_path / "r"),
                         "--set", f"hydrodynamics.drag_scale={fit['drag_scale']!r}")
    assert code == 0, err
    assert json.loads(out)["mean_surge_velocity"] == pytest.approx(4.4, rel=1e-4)
    for argv, needle in ((["--target", "measured"], "--target measured takes the boat speed of a --crew"),
                         (["--target", "4.4", "--order", "S"], "--order seats a --crew"),
                         (["--target", "quick"], "--target must be a speed in m/s or 'measured'")):
        code, out, err = run(capsys, "calibrate", m1x, *argv)
        assert code == 2 and needle in err, err
    plain = write(tmp_path, "plain.toml", '[[rower]]\nname = "S"\nmass = 80.0\nstature = 1.85\n'
                                          'peak_force = 550.0\n')
    code, out, err = run(capsys, "calibrate", m1x, "--crew", plain, "--target", "measured")
    assert code == 2 and "plain.toml: rower: no rower's EmPower export (force_curve) gives a boat speed" in err, err


def test_the_crew_features_refusals_name_the_key_that_is_wrong(tmp_path, capsys):
    """The second audit's cases: a sculler's two exports of two pieces, a crew
    cadence the boat cannot row, a --set the seated crew would undo, a name
    --order cannot give, implausible export values, odd interval numbers, two
    oarlocks set up differently, and a measured speed no boat rows."""
    def export_at(rate, speed="4.4", oar="374", extra=""):
        header = HEADER.replace("Interval,Stroke Rate,", "Interval,Speed (GPS),Stroke Rate,").replace(
            "(Interval),(SPM),", "(Interval),(M/S),(SPM),")
        head = export([]).replace(HEADER, header).replace(
            "Name:,test", f"Name:,test,,,,,,,Oar Length:,{oar}\nType:,x,,,,,,,Inboard Length:,88\n")
        return head + "".join(f"{extra or 1},{speed},{rate},{k},500,-62,5,40,12,600,900,{p},-15\n"
                              for k, p in enumerate((590, 600, 610, 600, 605), start=1))

    def sculler(files, cadence='"measured"', name="S"):
        return write(tmp_path, "crew.toml", f'cadence = {cadence}\n[[rower]]\nname = "{name}"\nmass = 80.0\n'
                                            f"stature = 1.85\nforce_curve = {json.dumps(files)}\n")

    m1x = os.path.join(STUDIES, "boats", "m1x.toml")
    write(tmp_path, "a.csv", export_at(30))
    write(tmp_path, "b.csv", export_at(32.5))
    with pytest.raises(crew_mod.ScenarioError, match=r"cadence: .*not one piece \(S \(a\.csv\) 30\.0 /min, "
                                                     r"S \(b\.csv\) 32\.5 /min\)"):
        crew_mod.load_crew(sculler(["a.csv", "b.csv"]), "scull")
    code, out, err = run(capsys, "simulate", m1x, "--crew", sculler("a.csv", "120.0"), "--json")
    assert code == 2 and "crew.toml: cadence: 120 /min in m1x.toml" in err, err
    code, out, err = run(capsys, "simulate", m1x, "--crew", sculler("a.csv"), "--json", "--set", "seat.1.mass=70")
    assert code == 2 and "--set seat.1.mass: the crew file" in err, err
    with pytest.raises(crew_mod.ScenarioError, match=r"rower\[1\]\.name: expected a name"):
        crew_mod.load_crew(sculler("a.csv", name="S "), "scull")
    write(tmp_path, "c.csv", export_at(500, speed="1e300"))
    m = crew_mod.read_force_curve(str(tmp_path / "c.csv"), "scull").measured
    assert m["stroke_rate"] is None and m["boat_speed"] is None          # no boat's values: not measured
    write(tmp_path, "d.csv", export_at(30, oar="288"))
    pair = crew_mod.load_crew(sculler(["a.csv", "d.csv"]), "scull").rowers[0].curve.measured
    assert pair["oar_length"] is None and [o["oar_length"] for o in pair["oarlocks"]] == [3.74, 2.88]
    write(tmp_path, "odd.csv", export_at(30, extra="2.5") + export_at(30).split("(Degrees)\n", 1)[1]
          .split("\n", 1)[1])
    d = crew_mod.describe_force_curve(str(tmp_path / "odd.csv"), "scull")
    assert [r["interval"] for r in d["intervals"]][-2:] == [None, None]
    assert "1 other Interval values (2.5): a crew file's interval is 1, 2, ..." in d["intervals"][-2]["refused"]
    write(tmp_path, "slow.csv", export_at(30, speed="0.5"))
    code, out, err = run(capsys, "calibrate", m1x, "--crew", sculler("slow.csv"), "--target", "measured")
    assert code == 2 and "crew.toml: rower: the exports' boat speed, 0.5 m/s, is no speed" in err, err
