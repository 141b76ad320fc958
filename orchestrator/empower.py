"""A rower's drive curve from an NK EmPower Oarlock export (LiNK Logbook CSV).

The EmPower Oarlock (Nielsen-Kellerman with BioRow) logs no force samples
but five numbers a stroke, and NK draws the stroke from them as its "Stroke
Profile" (nksports.com, knowledge base, "Tell me about stroke profile"):

- ``Catch`` and ``Finish``: the oar angle at the catch and at the finish
  (deg, zero normal to the boat, negative towards the stern: rowsim's
  convention);
- ``Slip``: the angle from the catch until the gate force first reaches a
  threshold, and ``Wash``: the angle from where it last falls below it to
  the finish (deg). The threshold is 100 N for sculling and 200 N for sweep
  oars (NK knowledge base, "You have defined wash and slip by a specific
  force on the blade (100N for sculling; 200N for sweep)", after Kleshnev's
  BioRow practice);
- ``Force Max`` (N) and ``Max Force Angle`` (deg; ``Force Max Angle`` in
  LiNK 1.x exports): the peak gate force and the oar angle where it occurs.

LiNK Logbook writes a session as a CSV file of sections (session, device and
oarlock information, summaries, then the per-stroke table, "Per-Stroke
Data:" in LiNK 2.x and "Session Detail Data:" in LiNK 1.x), each table a
header row of names and a row of units in parentheses, ``---`` where a
stroke has no value. Its "Oarlock Settings" block gives the oar length and
inboard the oarlock was set up with (cm) and its side (``oarlock_settings``),
reported with the strokes, not rowed: the boat file's rigging is.
``stroke_profile`` finds the per-stroke table by its
header, keeps the strokes with all five values whose peak force exceeds the
threshold (of one ``Interval`` of the session if asked: pick the piece at
race pace), and takes the median of each value over them: the typical
stroke, as NK's and rowsandall.com's profile charts draw it. The curve is
the monotone cubic (PCHIP, scipy) through the profile's five points

    (catch, 0), (catch + slip, T), (peak angle, F_max), (finish - wash, T), (finish, 0),

which rises and falls once, peaks at the measured angle with the measured
force and is zero at both ends. Between the points it is an interpolation,
not a measurement: five numbers do not fix a curve's fullness (NK's
``Force Avg`` would, but its averaging, over the drive's time or its angle,
is not stated in what was read, so it is not used).

>>> rows = [["Interval", "Catch", "Slip", "Finish", "Wash", "Force Max", "Max Force Angle"],
...         ["(Interval)", "(Degrees)", "(Degrees)", "(Degrees)", "(Degrees)", "(Newtons)", "(Degrees)"]]
>>> rows += [["1", "-60", "5", "40", "12", "600", "-15"]] * 5
>>> lines = list(enumerate(rows, start=1))
>>> catch, finish, peak, u, g = profile_curve(stroke_profile(lines, "x.csv", "scull"), "scull", "x.csv")
>>> catch, finish, peak, float(g.max())
(-60.0, 40.0, 600.0, 1.0)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ScenarioError
from .scenario import MAX_GATE_FORCE, shown

# N: the gate force that starts the slip and ends the wash (NK knowledge base,
# nksports.com/faqs/question/view/id/243)
THRESHOLD = {"scull": 100.0, "sweep": 200.0}
LBF = 4.4482216152605      # N per pound-force (NIST SP 811)
MIN_STROKES = 5
SAMPLES = 81               # points of the interpolated curve handed to the drive law (and the five)

# role: (the header names that carry it, needed)
COLUMNS = {
    "interval": (("interval",), False),
    "catch": (("catch",), True),
    "slip": (("slip",), True),
    "finish": (("finish",), True),
    "wash": (("wash",), True),
    "peak": (("force max",), True),
    "peak_angle": (("max force angle", "force max angle"), True),
}
ANGLES = ("catch", "slip", "finish", "wash", "peak_angle")
# the largest value of each that a rowing boat gives (strokes/min, m/s, J a
# stroke at one oarlock): far above any crew's (eights race at 40-44 /min and
# 6.3 m/s; an oarlock's work is about 500-1100 J), so that a corrupt number is
# taken as not measured
# what else a stroke's row may tell, read where it is a number and never needed:
# role: (header names, the unit LiNK writes)
MEASURED = {
    "stroke_rate": (("stroke rate",), "spm"),
    "speed_gps": (("speed (gps)",), "m/s"),
    "speed_impeller": (("speed (imp)", "imp speed"), "m/s"),
    "work": (("work",), "joules"),
}
MEASURED_CEILING = {"stroke_rate": 120.0, "speed_gps": 15.0, "speed_impeller": 15.0, "work": 1e5}


@dataclass
class StrokeProfile:
    """The median stroke of an export: angles in deg, peak force in N."""
    catch: float
    slip: float
    finish: float
    wash: float
    peak: float
    peak_angle: float
    strokes: int           # how many strokes the medians are over
    line: int              # the header's line, for messages
    stroke_rate: float | None = None      # strokes/min, the same strokes' median (if the export has it)
    boat_speed: float | None = None       # m/s, their median boat speed (GPS, else the impeller's)
    speed_source: str | None = None       # "GPS" or "impeller"
    work: float | None = None             # J, their median handle work a stroke (one oarlock)
    # the oarlock's settings as LiNK wrote them (``oarlock_settings``): oar
    # length and inboard (m) and the side ("port" or "starboard"), None where absent
    oar_length: float | None = None
    inboard: float | None = None
    oarlock_side: str | None = None

    def measured(self, interval=None):
        """What the export says of its strokes beside the curve: {"strokes",
        "interval", "stroke_rate" /min, "boat_speed" m/s, "speed_source",
        "work" J a stroke at one oarlock, "oar_length" and "inboard" m and
        "oarlock_side", the oarlock's settings}."""
        return {"strokes": self.strokes, "interval": interval, "stroke_rate": self.stroke_rate,
                "boat_speed": self.boat_speed, "speed_source": self.speed_source, "work": self.work,
                "oar_length": self.oar_length, "inboard": self.inboard, "oarlock_side": self.oarlock_side}


# cm: the oar lengths and inboards an oarlock's settings may hold (sculls are
# about 285-290 cm long with 86-89 cm inboard, sweep oars 370-376 with
# 113-117: Concept2's rigging chart); a value outside is taken as unset (a
# LiNK 1.26 export seen writes 0 and 90760488)
OAR_LENGTH_CM = (150.0, 450.0)
INBOARD_CM = (50.0, 150.0)


def oarlock_settings(lines):
    """{"oar_length" m, "inboard" m, "oarlock_side"} from LiNK's "Oarlock
    Settings" block (cells "Oar Length:", "Inboard Length:" (cm) and "Port
    Starboard:", each followed by its value; "---" where unset), None for each
    that is absent, unset or out of range."""
    found = {}
    for _, cells in lines:
        for k, c in enumerate(cells[:-1]):
            label = c.strip().lower()
            if label in ("oar length:", "inboard length:", "port starboard:"):
                found.setdefault(label, cells[k + 1].strip())

    def length(label, bounds):
        try:
            x = float(found.get(label, ""))
        except ValueError:
            return None
        return x / 100.0 if bounds[0] <= x <= bounds[1] else None

    oar, inboard = length("oar length:", OAR_LENGTH_CM), length("inboard length:", INBOARD_CM)
    if oar is not None and inboard is not None and not inboard < oar:
        oar = inboard = None
    side = found.get("port starboard:", "").lower()
    return {"oar_length": oar, "inboard": inboard,
            "oarlock_side": side if side in ("port", "starboard") else None}


SECTIONS = ("per-stroke data:", "session detail data:")   # LiNK 2.x, LiNK 1.x


def is_empower(lines):
    """Whether the parsed CSV lines ((number, cells), as crew._read_lines gives
    them) are an EmPower export: LiNK's first section, a per-stroke section,
    or a per-stroke header."""
    first = lines[0][1][0].strip().lower() if lines else ""
    return (first == "session information:" or _section(lines) is not None
            or _header(lines) is not None)


def _section(lines):
    for k, (line, cells) in enumerate(lines):
        if cells[0].strip().lower() in SECTIONS:
            return k
    return None


def _header(lines):
    """The index of the per-stroke header: the row after LiNK's per-stroke
    section title, or (a table cut out of an export) the first row naming
    Catch, Slip, Finish and Wash."""
    k = _section(lines)
    if k is not None:
        return k + 1 if k + 1 < len(lines) else None
    for k, (line, cells) in enumerate(lines):
        if {"catch", "slip", "finish", "wash"} <= {c.strip().lower() for c in cells}:
            return k
    return None


def stroke_profile(lines, path, rig, interval=None):
    """The median StrokeProfile of the export's per-stroke table (module
    docstring); ``interval``: keep only that interval's strokes."""
    k = _header(lines)
    if k is None:
        raise ScenarioError(path, None, "an EmPower export without its per-stroke table "
                                        "('Per-Stroke Data:' and a header with Catch, Slip, Finish, Wash)")
    line0, header = lines[k]
    names = [h.strip().lower() for h in header]
    cols = {}
    for role, (accepted, needed) in COLUMNS.items():
        hits = [i for i, n in enumerate(names) if n in accepted]
        if len(hits) > 1:
            raise ScenarioError(path, f"line {line0}", f"more than one {header[hits[0]].strip()} column")
        if hits:
            cols[role] = hits[0]
        elif needed:
            raise ScenarioError(path, f"line {line0}", f"no {' or '.join(accepted)} column in the "
                                                       "EmPower per-stroke header")
    if interval is not None and "interval" not in cols:
        raise ScenarioError(path, f"line {line0}", "no Interval column, so no interval can be picked")
    if k + 1 >= len(lines):
        raise ScenarioError(path, f"line {line0}", "the per-stroke header has no units row after it")
    line1, units = lines[k + 1]
    scale = 1.0
    for role, c in cols.items():
        unit = units[c].strip().strip("()").lower() if c < len(units) else ""
        if role in ANGLES and unit not in ("degrees", "deg"):
            raise ScenarioError(path, f"line {line1}", f"{header[c].strip()} unit {shown(unit)}: "
                                                       "expected (Degrees)")
        if role == "peak":
            if unit in ("newtons", "n"):
                scale = 1.0
            elif unit in ("pounds", "lbs", "lb", "lbf"):
                scale = LBF
            else:
                raise ScenarioError(path, f"line {line1}", f"Force Max unit {shown(unit)}: "
                                                           "expected (Newtons) or (Pounds)")
    extra = {}
    for role, (accepted, unit) in MEASURED.items():
        hits = [i for i, n in enumerate(names) if n in accepted]
        if len(hits) == 1 and hits[0] < len(units) and units[hits[0]].strip().strip("()").lower() == unit:
            extra[role] = hits[0]
    threshold = THRESHOLD[rig]
    width = max(cols.values()) + 1
    kept, logged = [], 0
    for line, cells in lines[k + 2:]:
        if len(cells) < width or not any(cells[c].strip() for c in cols.values()):
            break                          # the table has ended (a new section or blank row)
        text = {role: cells[c].strip() for role, c in cols.items()}
        if any(t not in ("---", "") for role, t in text.items() if role != "interval"):
            logged += 1                    # the oarlock logged something of this stroke
        if any(t in ("---", "") for t in text.values()):
            continue                       # a stroke the oarlock left without a value
        v = {}
        for role, t in text.items():
            try:
                v[role] = float(t)
            except ValueError:
                raise ScenarioError(path, f"line {line}", f"{header[cols[role]].strip()}: "
                                                          f"not a number: {shown(t)}") from None
            if not math.isfinite(v[role]):
                raise ScenarioError(path, f"line {line}", f"{header[cols[role]].strip()} must be "
                                                          f"finite, got {shown(t)}")
        if interval is not None and v["interval"] != interval:
            continue
        if v["peak"] * scale <= threshold:
            continue                       # no drive above the threshold: paddling or a pause
        for role, c in extra.items():
            try:
                x = float(cells[c]) if c < len(cells) else math.nan
            except ValueError:
                x = math.nan
            # "---", 0 without an impeller, or no value a boat gives: not measured
            v[role] = x if math.isfinite(x) and 0.0 < x <= MEASURED_CEILING[role] else None
        kept.append(v)
    where = f"interval {interval:g}" if interval is not None else "the export"
    if not logged:
        raise ScenarioError(path, f"line {line0}", "no stroke has an oarlock value (Catch, Slip, Finish, "
                                                   "Wash, Force Max all ---): a session rowed without an "
                                                   "EmPower Oarlock")
    if len(kept) < MIN_STROKES:
        raise ScenarioError(path, f"line {line0}", f"{len(kept)} strokes of {where} with every value "
                                                   f"and a peak above {threshold:g} N; at least "
                                                   f"{MIN_STROKES} needed")
    med = {role: float(np.median([s[role] for s in kept])) for role in COLUMNS if role in cols}
    if med["peak"] * scale > MAX_GATE_FORCE:
        raise ScenarioError(path, f"line {line0}", f"a median peak force of {med['peak'] * scale:.6g} N; "
                                                   f"one oarlock's force is at most {MAX_GATE_FORCE:g} N")

    def median_of(role):
        xs = [s[role] for s in kept if s.get(role) is not None]
        return float(np.median(xs)) if xs else None

    rate, gps, impeller, work = (median_of(r) for r in MEASURED)
    speed, source = (gps, "GPS") if gps is not None else (impeller, "impeller") if impeller is not None \
        else (None, None)
    return StrokeProfile(med["catch"], med["slip"], med["finish"], med["wash"], med["peak"] * scale,
                         med["peak_angle"], len(kept), line0, rate, speed, source, work,
                         **oarlock_settings(lines[:k]))


MAX_INTERVALS = 100        # the intervals ``intervals`` describes (a session of pieces has a few dozen)
MAX_INTERVAL = 100_000     # the largest interval number a crew file's ``interval`` takes


def intervals(lines, path, rig):
    """The export's intervals, in the order the per-stroke table first lists
    them: ([(interval, StrokeProfile or the reason it has none (str))], then
    (None, ...) for the whole session; [(None, ...)] alone without an Interval
    column; the number of intervals left out past the first MAX_INTERVALS).
    What ``interval = N`` of a crew file would take from each: a coach picks
    the piece at race pace from it (``rowsim force-curve``)."""
    k = _header(lines)
    whole = [(None, _profile_or_reason(lines, path, rig, None))]
    if k is None:
        return whole, 0
    names = [h.strip().lower() for h in lines[k][1]]
    if "interval" not in names:
        return whole, 0
    c = names.index("interval")
    rows, odd = {}, set()        # the rows of each interval a crew file can pick; other values
    for row in lines[k + 2:]:
        cells = row[1]
        if len(cells) <= c or not any(x.strip() for x in cells):
            break                          # the table has ended
        text = cells[c].strip()
        if text.isdigit() and 1 <= int(text) <= MAX_INTERVAL:
            rows.setdefault(int(text), []).append(row)
        elif text not in ("", "---"):
            odd.add(text)
    head = lines[:k + 2]
    described = [(i, _profile_or_reason(head + rs, path, rig, i)) for i, rs in list(rows.items())[:MAX_INTERVALS]]
    if odd:
        described.append((None, f"{len(odd)} other Interval values ({', '.join(sorted(odd)[:3])}"
                                f"{', ...' if len(odd) > 3 else ''}): a crew file's interval is 1, 2, ... "
                                f"{MAX_INTERVAL}"))
    return described + whole, max(0, len(rows) - MAX_INTERVALS)


def _profile_or_reason(lines, path, rig, interval):
    try:
        return stroke_profile(lines, path, rig, interval)
    except ScenarioError as exc:
        return exc.message


def profile_points(profile, rig):
    """The profile's five (angle deg, force N) points, catch to finish."""
    p, T = profile, THRESHOLD[rig]
    return (np.array([p.catch, p.catch + p.slip, p.peak_angle, p.finish - p.wash, p.finish]),
            np.array([0.0, T, p.peak, T, 0.0]))


def profile_curve(profile, rig, path):
    """The drive curve of a StrokeProfile, as crew.ForceCurve takes it: (catch
    deg, finish deg, peak N, arc fractions u, shape g(u)), the PCHIP through
    the five points sampled at SAMPLES angles and at the points, peak 1."""
    from scipy.interpolate import PchipInterpolator

    angle, force = profile_points(profile, rig)
    where = f"line {profile.line}"
    if any(abs(a) > 90.0 for a in (profile.catch, profile.finish)):
        raise ScenarioError(path, where, f"median catch {profile.catch:g} / finish {profile.finish:g} "
                                         "deg beyond +-90 deg")
    if not profile.catch < 0.0 < profile.finish:
        raise ScenarioError(path, where, f"the median drive must run from a catch below 0 to a finish "
                                         f"above 0 deg, got {profile.catch:g} .. {profile.finish:g} deg")
    if not np.all(np.diff(angle) > 0.0):
        inside = angle[1] < profile.peak_angle < angle[3]
        raise ScenarioError(path, where, "the median stroke is no profile: catch + slip, peak force "
                                         "angle and finish - wash must increase ("
                                         + ", ".join(f"{a:g}" for a in angle) + " deg)"
                                         + ("" if inside or angle[1] >= angle[3] else
                                            f"; the peak force angle {profile.peak_angle:g} deg lies outside "
                                            "the drive's force, which a LiNK 1.x export seen writes as a "
                                            "positive angle whatever the catch: check the export's "
                                            "angle convention"))
    theta = _angles(angle)
    return _curve(theta, PchipInterpolator(angle, force)(theta), profile.peak)


def _angles(angle):
    """The angles (deg) a curve through the five points is sampled at: SAMPLES
    from catch to finish, and the points themselves."""
    return np.union1d(np.linspace(angle[0], angle[-1], SAMPLES), angle)


def _curve(theta, f, peak):
    """(catch, finish, peak, arc fractions u, shape g(u)) of forces ``f`` (N)
    at the angles ``theta`` (deg), zero at both ends."""
    f = np.array(f, dtype=float)
    f[0] = f[-1] = 0.0
    u = (theta - theta[0]) / (theta[-1] - theta[0])
    return float(theta[0]), float(theta[-1]), float(peak), u, f / peak


def work_curve(profile, rig, path, lever):
    """The drive curve through the profile's five points that does the
    export's measured work a stroke (``profile.work``, J) on a lever of
    ``lever`` m (the gate force's moment arm at the handle, r_h (L - r_h) / L,
    as components/oars.py and power.handle_power have it), in the form
    profile_curve returns, and the fullness exponent q.

    Between catch + slip and the peak the force rises as F - (F - T)(1 - s)^q,
    and falls from it to finish - wash as F - (F - T) s^q (s the fraction of
    the segment); from the catch to the slip point and from the wash point to
    the finish it is straight. q = 1 is straight throughout; a larger q a
    fuller hump with a round top. The work fixes q: the handle work is the
    lever times the force's integral over the arc,

        W = lever (T (slip + wash) / 2 + (finish - wash - catch - slip) (F - (F - T) / (q + 1))) pi / 180.

    A work that no q >= 1 gives through the points (less than the straight
    profile's, or a mean force above the peak) raises ScenarioError.
    """
    angle, force = profile_points(profile, rig)
    T, F = force[1], force[2]
    arc_in = angle[3] - angle[1]
    ends = T * (profile.slip + profile.wash) / 2.0
    target = profile.work / lever * 180.0 / np.pi          # N deg
    mean_in = (target - ends) / arc_in if arc_in > 0.0 else np.nan
    where = f"line {profile.line}"
    if not (mean_in < F):
        raise ScenarioError(path, where, f"a median work of {profile.work:.6g} J a stroke needs a mean force "
                                         f"of {mean_in:.4g} N between catch + slip and finish - wash, above "
                                         f"the peak of {F:.0f} N, on this boat's lever ({lever:.3f} m)")
    q = (F - T) / (F - mean_in) - 1.0
    if not q >= 1.0:
        raise ScenarioError(path, where, f"a median work of {profile.work:.6g} J a stroke is less than a straight "
                                         f"profile through the five points does on this boat's lever "
                                         f"({lever:.3f} m)")
    theta = _angles(angle)
    f = np.interp(theta, angle[[0, 1]], force[[0, 1]], right=np.nan)
    rise = (theta >= angle[1]) & (theta <= angle[2])
    fall = (theta > angle[2]) & (theta <= angle[3])
    tail = theta > angle[3]
    f[rise] = F - (F - T) * (1.0 - (theta[rise] - angle[1]) / (angle[2] - angle[1])) ** q
    f[fall] = F - (F - T) * ((theta[fall] - angle[2]) / (angle[3] - angle[2])) ** q
    f[tail] = T * (angle[4] - theta[tail]) / (angle[4] - angle[3])
    return _curve(theta, f, F), float(q)
