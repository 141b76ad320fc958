"""Crews: crew files, measured force curves, and seating a crew in a boat.

A crew file (TOML, README "Crews and line-ups") names its rowers, bow to
stroke in the order the file lists them:

    name = "Example four"            # optional
    cadence = 36.0                   # optional, strokes/min: the crew's rate (else the boat file's),
                                     # or "measured": the EmPower exports' median rate (``measured_cadence``)

    [[rower]]
    name = "Ada"
    mass = 88.0                      # kg
    stature = 1.94                   # m
    side = "port"                    # port, starboard or both (sweep boats; ignored for sculls)
    force_curve = "curves/ada.csv"   # a measured gate-force curve (relative to this file) ...
    # force_curve = ["a.csv", "b.csv"]  # (a sculler: both oarlocks' curves, rowed as their mean)
    # interval = 2                   # (an EmPower export only: the interval to take the strokes from)
    # peak_force = 1300.0            # ... or a peak force, N, for the boat's polynomial curve

Every force in a crew file is one oarlock's, as gate instruments measure it:
a sculler's two oarlocks each carry it, so the seat's ``fx_max`` (the
rower's peak, which components/oars.py shares between a sculler's two
oarlocks) is twice a sculler's curve peak or ``peak_force``, and a sweep
rower's once (``oarlocks_per_rower``).

A measured curve (``read_force_curve``) is the horizontal gate force normal
to the shaft against the oar angle over one drive, in one of three layouts:

- generic: ``#`` comment lines (sources), then one header row naming the
  columns with their units, ``angle_deg,force_N`` and optionally
  ``time_s`` (any order), then one row per sample from the catch to the
  finish, the angle increasing (degrees, zero normal to the boat axis,
  negative towards the stern), the force in N;
- PowerLine: the comma-separated periodic export of Peach Innovations'
  PowerLine (two header rows, the channels' names and their units; ``NAN``
  where data is missing: peachinnovations.com/WebDataExport.htm), one
  rower's channels, over one or more strokes: a column whose name holds
  "angle" (unit deg) and one whose name holds "force" (unit N or kgf), and
  optionally "time" (s). Rows with a NAN are dropped; the first drive (the
  first minimum of the angle to the following maximum) is the curve;
- EmPower: the CSV export of NK's LiNK Logbook for an EmPower Oarlock, which
  logs five numbers a stroke rather than samples: the curve through the
  median stroke's catch, slip, peak force and its angle, wash and finish
  (orchestrator/empower.py), of every stroke or of one ``interval``.

Its catch and finish angles become the rower's (``seat.N.catch_angle``,
``seat.N.finish_angle``: the rower's slide is set so that the drive ends
at the finish angle, components/build.py), its peak force ``seat.N.fx_max``
and its shape, normalised to a peak of 1 with the straight line between
its end values taken off (so that it is zero at the catch and the finish and
the force continuous into the recovery) and the cubic spline through its
samples, the drive's force law (components/oars.py, ``measured_drive_shape``), evaluated at the oar angle
the rower's kinematics give. A time column is checked but not used: the
boat's drive-time law keeps the crew in time.

A measured curve is a gate force normal to the shaft, so a crew with one
sets ``technique.force_direction = "shaft-normal"`` for the whole crew (the
rowers given by a peak force included); a crew without one keeps the boat
file's direction. Bad files raise ScenarioError naming the file and the key
or line (exit status 2).
"""
from __future__ import annotations

import copy
import csv
import dataclasses
import io
import math
import os
from dataclasses import dataclass

import numpy as np

from rowsim.components import build as _build, splines

from . import empower
from .errors import ScenarioError, UsageError
from .scenario import MAX_GATE_FORCE, read_toml, real_number, shown

SIDES = ("port", "starboard", "both")
MIN_POINTS = 10
KGF = 9.80665          # N per kgf (the standard gravity, CGPM 1901)
MAX_ROWERS = 64        # a crew file with more rowers than any boat has seats is refused early


@dataclass(eq=False)
class ForceCurve:
    """A measured drive curve: its arc (deg), peak force (N) and normalised shape."""
    path: str
    catch_angle: float     # deg
    finish_angle: float    # deg
    peak: float            # N
    knots: np.ndarray      # arc fractions u of the samples, 0 .. 1
    values: np.ndarray     # g(u) at them, zero at both ends, peak 1
    # an EmPower export's word on the same strokes (empower.StrokeProfile.measured):
    # how many, their median stroke rate /min, boat speed m/s and work J; None for other layouts
    measured: dict | None = None
    profile: object = None          # an EmPower export's StrokeProfile (match_measured_work)
    rig: str = "sweep"

    @property
    def spline(self):
        """(knots, coefficients (4, m)): the not-a-knot cubic spline through the
        samples, the form components/oars.py evaluates (measured_drive_shape)."""
        return np.array(self.knots, dtype=float), splines.not_a_knot(self.knots, self.values)


@dataclass
class Rower:
    name: str
    mass: float            # kg
    stature: float         # m
    side: str              # port, starboard or both
    peak_force: float | None = None   # N (polynomial curve)
    curve: ForceCurve | None = None
    fullness: str = "profile"         # an EmPower curve's hump: "profile" or "work" (match_measured_work)
    # a sculler's two oarlocks' curves, where the crew file gives both
    # (``curve`` is then their mean, ``mean_of_oarlocks``); None otherwise
    oarlock_curves: tuple | None = None


@dataclass
class Crew:
    path: str
    name: str
    rowers: list
    cadence: float | None = None      # strokes/min
    # where the cadence comes from: "crew file", "measured" (the EmPower
    # exports' rate, measured_cadence) or None (the boat file's)
    cadence_source: str | None = None

    @property
    def names(self):
        return [r.name for r in self.rowers]

    @property
    def measured(self):
        return any(r.curve is not None for r in self.rowers)


# ------------------------------------------------------------ force curves
def _numbers(cells, path, line):
    out = []
    for c in cells:
        text = c.strip()
        try:
            v = float(text)
        except ValueError:
            raise ScenarioError(path, f"line {line}", f"not a number: {shown(text)}") from None
        out.append(v)
    return out


def _read_lines(path):
    try:
        with open(path, "rb") as fh:
            raw = fh.read(50_000_000)
    except FileNotFoundError:
        raise ScenarioError(path, None, "no such file") from None
    except (OSError, ValueError) as exc:
        raise ScenarioError(path, None, f"cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(path, None, f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                                        f"{exc.start}), so not a CSV file") from None
    if "\x00" in text:
        raise ScenarioError(path, None, "holds a NUL byte, so not a CSV file")
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise ScenarioError(path, None, f"not valid CSV ({exc})") from None
    # (line number, cells) of the lines that are not blank and not comments
    return [(i, r) for i, r in enumerate(rows, start=1)
            if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]


def _columns(header, path, line, wanted):
    """{role: column} from a header row; wanted: {role: (names..., required)}."""
    names = [h.strip().lower() for h in header]
    out = {}
    for role, (match, required) in wanted.items():
        hits = [i for i, n in enumerate(names) if match(n)]
        if len(hits) > 1:
            raise ScenarioError(path, f"line {line}", f"more than one {role} column "
                                                      f"({', '.join(header[i].strip() for i in hits)})")
        if hits:
            out[role] = hits[0]
        elif required:
            raise ScenarioError(path, f"line {line}", f"no {role} column in the header "
                                                      f"({shown(','.join(header))})")
    return out


def describe_force_curve(path, rig="sweep"):
    """What rowsim reads from a gate-force file (``rowsim force-curve``):
    {"file", "layout": "EmPower", "generic" or "PowerLine", "rig"}; for an
    EmPower export also "threshold" (N) and "intervals": one {"interval" (None:
    the whole session), "strokes", "stroke_rate" /min, "boat_speed" m/s,
    "speed_source", "work" J, "catch", "slip", "finish", "wash",
    "peak_angle" deg, "peak" N; and "refused", the reason, where no curve
    is made of them (then the numbers may be missing)} a row, and the
    oarlock's settings ("oar_length", "inboard" m, "oarlock_side"), and
    "intervals_left_out", how many past the first empower.MAX_INTERVALS; for the
    other layouts "catch_angle", "finish_angle" (deg), "peak" (N) and
    "samples" of the drive. ScenarioError as ``read_force_curve`` for a file
    rowsim cannot read at all."""
    path = str(path)
    lines = _read_lines(path)
    if lines and empower.is_empower(lines):
        rows = []
        described, left_out = empower.intervals(lines, path, rig)
        for i, p in described:
            if isinstance(p, str):
                rows.append({"interval": i, "refused": p})
                continue
            m = p.measured(i)
            rows.append({**{k: m[k] for k in ("interval", "strokes", "stroke_rate", "boat_speed",
                                               "speed_source", "work")},
                         "catch": p.catch, "slip": p.slip, "finish": p.finish, "wash": p.wash,
                         "peak_angle": p.peak_angle, "peak": p.peak})
            try:                           # whether the five points make a curve
                empower.profile_curve(p, rig, path)
            except ScenarioError as exc:
                rows[-1]["refused"] = exc.message
        return {"file": path, "layout": "EmPower", "rig": rig, "threshold": empower.THRESHOLD[rig],
                **empower.oarlock_settings(lines), "intervals": rows, "intervals_left_out": left_out}
    c = read_force_curve(path, rig)
    names = [h.strip().lower() for h in lines[0][1]]
    generic = "angle_deg" in names or "force_n" in names        # as read_force_curve tells them
    return {"file": path, "layout": "generic" if generic else "PowerLine", "rig": rig,
            "catch_angle": c.catch_angle, "finish_angle": c.finish_angle, "peak": c.peak,
            "samples": len(c.knots)}


def read_force_curve(path, rig="sweep", interval=None):
    """The ForceCurve of a generic, PowerLine or EmPower gate-force file
    (module docstring). rig: the boat's, "scull" or "sweep" (an EmPower
    export's slip and wash threshold); interval: an EmPower export's interval
    to take the strokes from (None: every stroke)."""
    path = str(path)
    lines = _read_lines(path)
    if not lines:
        raise ScenarioError(path, None, "no header and no samples")
    if empower.is_empower(lines):
        profile = empower.stroke_profile(lines, path, rig, interval)
        return ForceCurve(path, *empower.profile_curve(profile, rig, path), measured=profile.measured(interval),
                          profile=profile, rig=rig)
    if interval is not None:
        raise ScenarioError(path, None, "an interval is picked only from an EmPower export; "
                                        "this file is a generic or PowerLine curve")
    line0, header = lines[0]
    names = [h.strip().lower() for h in header]
    if "angle_deg" in names or "force_n" in names:
        cols = _columns(header, path, line0, {
            "angle_deg": (lambda n: n == "angle_deg", True), "force_N": (lambda n: n == "force_n", True),
            "time_s": (lambda n: n == "time_s", False)})
        unknown = [h.strip() for h in header if h.strip().lower() not in ("angle_deg", "force_n", "time_s")]
        if unknown:
            raise ScenarioError(path, f"line {line0}", f"unknown column {shown(unknown[0])} "
                                                       "(the generic layout has angle_deg, force_N, time_s)")
        scale, body, powerline = 1.0, lines[1:], False
    else:
        if len(lines) < 2:
            raise ScenarioError(path, f"line {line0}", "neither the generic header (angle_deg,force_N) "
                                                       "nor PowerLine's two header rows")
        cols = _columns(header, path, line0, {
            "angle": (lambda n: "angle" in n, True), "force": (lambda n: "force" in n, True),
            "time": (lambda n: "time" in n, False)})
        line1, units = lines[1]
        if len(units) != len(header):
            raise ScenarioError(path, f"line {line1}", f"{len(units)} units for {len(header)} columns")
        unit = {role: units[c].strip().lower() for role, c in cols.items()}
        if unit["angle"] not in ("deg", "degrees", "°"):
            raise ScenarioError(path, f"line {line1}", f"angle unit {shown(units[cols['angle']])}: "
                                                       "expected deg")
        if unit["force"] not in ("n", "kgf"):
            raise ScenarioError(path, f"line {line1}", f"force unit {shown(units[cols['force']])}: "
                                                       "expected N or kgf")
        if "time" in unit and unit["time"] not in ("s", "sec"):
            raise ScenarioError(path, f"line {line1}", f"time unit {shown(units[cols['time']])}: "
                                                       "expected s")
        scale = KGF if unit["force"] == "kgf" else 1.0
        body, powerline = lines[2:], True
    roles = list(cols)
    samples, where = [], []
    for line, cells in body:
        if len(cells) != len(header):
            raise ScenarioError(path, f"line {line}", f"{len(cells)} values for {len(header)} columns")
        picked = [cells[cols[r]] for r in roles]
        if powerline and any(c.strip().lower() in ("nan", "") for c in picked):
            continue                       # PowerLine's missing data
        values = _numbers(picked, path, line)
        for r, v in zip(roles, values):
            if not math.isfinite(v):
                raise ScenarioError(path, f"line {line}", f"{r} must be finite, got {v}")
        samples.append(values)
        where.append(line)
    a_i, f_i = roles.index([r for r in roles if "angle" in r][0]), roles.index([r for r in roles if "force" in r][0])
    t_i = next((roles.index(r) for r in roles if r.startswith("time")), None)
    angle = np.array([s[a_i] for s in samples])
    force = np.array([s[f_i] for s in samples]) * scale
    for k, a in enumerate(angle):
        if abs(a) > 90.0:
            raise ScenarioError(path, f"line {where[k]}", f"oar angle {a:g} deg beyond +-90 deg")
    if powerline:
        angle, force, where, times = _first_drive(angle, force, where,
                                                  None if t_i is None else [s[t_i] for s in samples],
                                                  path)
    else:
        times = None if t_i is None else [s[t_i] for s in samples]
    if len(angle) < MIN_POINTS:
        raise ScenarioError(path, f"line {where[-1]}" if where else None,
                            f"{len(angle)} samples in the drive; at least {MIN_POINTS} needed")
    for k in range(1, len(angle)):
        if not angle[k] > angle[k - 1]:
            raise ScenarioError(path, f"line {where[k]}",
                                f"the oar angle goes backwards in the drive ({angle[k - 1]:g} then "
                                f"{angle[k]:g} deg): one row per sample from catch to finish")
        if times is not None and not times[k] > times[k - 1]:
            raise ScenarioError(path, f"line {where[k]}", "the time must increase")
    if not angle[0] < 0.0 < angle[-1]:
        raise ScenarioError(path, f"line {where[0]}", f"the drive must run from a catch angle below "
                                                      f"0 to a finish angle above 0 deg, got "
                                                      f"{angle[0]:g} .. {angle[-1]:g} deg")
    u = (angle - angle[0]) / (angle[-1] - angle[0])
    shape = force - (force[0] + (force[-1] - force[0]) * u)
    peak = float(shape.max())
    if not peak > 0.0:
        raise ScenarioError(path, f"line {where[int(np.argmax(force))]}",
                            "the curve has no positive peak above the line between its ends")
    if peak > MAX_GATE_FORCE:
        raise ScenarioError(path, f"line {where[int(np.argmax(shape))]}",
                            f"a peak of {peak:.6g} N; one oarlock's force is at most {MAX_GATE_FORCE:g} N")
    u[0], u[-1] = 0.0, 1.0
    return ForceCurve(path, float(angle[0]), float(angle[-1]), peak, u, shape / peak)


def _first_drive(angle, force, where, times, path):
    """The samples of the first drive: the first minimum of the angle (the
    catch) to the next maximum (the finish). An export that starts with the
    angle rising starts inside a drive: that drive is skipped for the next
    whole one, if the export has one (else it is taken to start at a catch)."""
    n = len(angle)

    def drive_from(i):
        while i + 1 < n and angle[i + 1] <= angle[i]:
            i += 1                      # down to the catch
        j = i
        while j + 1 < n and angle[j + 1] > angle[j]:
            j += 1                      # up to the finish
        return i, j

    i, j = drive_from(0)
    if i == 0 and j + 1 < n:
        k, m = drive_from(j)
        if m > k and m + 1 < n:         # a whole drive: it ends before the data do
            i, j = k, m
    sl = slice(i, j + 1)
    return angle[sl], force[sl], where[sl], None if times is None else times[sl]


# ------------------------------------------------------------- crew files
ROWER_KEYS = {"name", "mass", "stature", "side", "force_curve", "interval", "fullness", "peak_force"}
FULLNESS = ("profile", "work")
CREW_KEYS = {"name", "cadence", "rower"}


def _positive(v, path, key, unit, limit=1e6):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(path, key, f"expected a number ({unit}), got {shown(v)}")
    x = real_number(v)
    if x is None or not 0.0 < x <= limit:
        raise ScenarioError(path, key, f"must be a positive finite number of {unit} (at most {limit:g}), "
                                       f"got {shown(v)}")
    return x


def load_crew(path, rig="sweep"):
    """Read and check a crew file (module docstring); returns a Crew.

    rig: the boat's ("scull" or "sweep"): sides are needed for sweep boats.
    """
    path = str(path)
    data = read_toml(path)
    for k in data:
        if k not in CREW_KEYS:
            raise ScenarioError(path, k, "unknown key (a crew file has name, cadence and [[rower]] tables)")
    name = data.get("name", os.path.splitext(os.path.basename(path))[0])
    if not isinstance(name, str):
        raise ScenarioError(path, "name", f"expected a string, got {shown(name)}")
    cadence = data.get("cadence")
    if cadence is not None and cadence != MEASURED:
        if isinstance(cadence, str):
            raise ScenarioError(path, "cadence", f'expected a number (strokes/min) or "{MEASURED}", '
                                                 f"got {shown(cadence)}")
        cadence = _positive(cadence, path, "cadence", "strokes/min")
        if cadence > 120.0:
            raise ScenarioError(path, "cadence", f"must be at most 120 strokes/min, got {cadence:g}")
    rows = data.get("rower")
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise ScenarioError(path, "rower", "expected [[rower]] tables, one a rower")
    if len(rows) > MAX_ROWERS:
        raise ScenarioError(path, "rower", f"{len(rows)} rowers; no boat has more than {MAX_ROWERS} seats")
    folder = os.path.dirname(os.path.abspath(path))
    rowers, seen = [], {}
    for i, r in enumerate(rows, start=1):
        key = f"rower[{i}]"
        for k in r:
            if k not in ROWER_KEYS:
                raise ScenarioError(path, f"{key}.{k}", "unknown key")
        for k in ("name", "mass", "stature"):
            if k not in r:
                raise ScenarioError(path, f"{key}.{k}", "missing key")
        nm = r["name"]
        if not isinstance(nm, str) or not nm.strip() or "," in nm or nm != nm.strip():
            raise ScenarioError(path, f"{key}.name", "expected a name (a string without commas or spaces "
                                                     f"around it, as --order gives it), got {shown(nm)}")
        if nm in seen:
            raise ScenarioError(path, f"{key}.name", f"duplicate name {shown(nm)} (also rower[{seen[nm]}])")
        seen[nm] = i
        mass = _positive(r["mass"], path, f"{key}.mass", "kg")
        stature = _positive(r["stature"], path, f"{key}.stature", "m")
        if not 20.0 <= mass <= 250.0:
            raise ScenarioError(path, f"{key}.mass", f"{mass:g} kg is no rower's mass (20 .. 250 kg)")
        if not 1.0 <= stature <= 2.5:
            raise ScenarioError(path, f"{key}.stature", f"{stature:g} m is no rower's stature (1 .. 2.5 m)")
        side = r.get("side", "both" if rig == "scull" else None)
        if side is None:
            raise ScenarioError(path, f"{key}.side", "missing key (a sweep rower rows port, starboard or both)")
        if side not in SIDES:
            raise ScenarioError(path, f"{key}.side", f"must be one of {', '.join(SIDES)}, got {shown(side)}")
        if ("force_curve" in r) == ("peak_force" in r):
            raise ScenarioError(path, key, "give either force_curve (a file) or peak_force (N)")
        curve = peak = pair = None
        if "force_curve" in r:
            f = r["force_curve"]
            files = f if isinstance(f, list) else [f]
            if isinstance(f, list) and (rig != "scull" or len(f) != 2):
                raise ScenarioError(path, f"{key}.force_curve", "a list of files is a sculler's two "
                                                                "oarlocks, [one, other]" + (
                                        "" if rig == "scull" else "; a sweep rower has one oarlock"))
            if not all(isinstance(x, str) and x for x in files):
                raise ScenarioError(path, f"{key}.force_curve", f"expected a file name"
                                    f"{' or two' if rig == 'scull' else ''}, got {shown(f)}")
            interval = r.get("interval")
            if interval is not None and (isinstance(interval, bool) or not isinstance(interval, int)
                                         or not 1 <= interval <= empower.MAX_INTERVAL):
                raise ScenarioError(path, f"{key}.interval", f"expected an interval number (1, 2, ...) "
                                                             f"of the EmPower export, got {shown(interval)}")
            read = [read_force_curve(os.path.join(folder, x), rig, interval) for x in files]
            fullness = r.get("fullness", "profile")
            if fullness not in FULLNESS:
                raise ScenarioError(path, f"{key}.fullness", f"must be one of {', '.join(FULLNESS)}, "
                                                             f"got {shown(fullness)}")
            if fullness == "work" and any(c.profile is None or c.profile.work is None for c in read):
                raise ScenarioError(path, f"{key}.fullness", '"work" needs an EmPower export whose strokes '
                                                             "give their Work (J) for force_curve")
            if len(read) == 2:
                pair = tuple(read)
                curve = mean_of_oarlocks(pair)
            else:
                curve = read[0]
        else:
            fullness = "profile"
            if "fullness" in r:
                raise ScenarioError(path, f"{key}.fullness", "a fullness is chosen only for an EmPower "
                                                             "export (force_curve)")
            if "interval" in r:
                raise ScenarioError(path, f"{key}.interval", "an interval is picked only from an "
                                                             "EmPower export (force_curve)")
            peak = _positive(r["peak_force"], path, f"{key}.peak_force", "N", MAX_GATE_FORCE)
        rowers.append(Rower(nm, mass, stature, side, peak, curve, fullness, pair))
    source = None if cadence is None else MEASURED if cadence == MEASURED else "crew file"
    if cadence == MEASURED:
        cadence = measured_cadence(rowers, path)
    return Crew(path, name, rowers, cadence, source)


MEASURED = "measured"      # a crew file's cadence taken from its EmPower exports
# strokes/min: how far apart the exports' median rates may be and still be
# one piece (the same strokes logged at each oarlock agree to a few tenths)
RATE_SPREAD = 1.0


def measured_cadence(rowers, path):
    """The crew's cadence (strokes/min) for ``cadence = "measured"``: the mean
    of the median stroke rates of the rowers' EmPower exports (the strokes the
    curve was taken from, empower.StrokeProfile), so that the prediction rows
    at the rate of the piece whose speed the export measured. ScenarioError
    naming ``cadence`` if no export gives a rate, or if the exports' rates
    differ by more than RATE_SPREAD (then they are not one piece)."""
    rates = _exports_say(rowers, "stroke_rate")
    if not rates:
        raise ScenarioError(path, "cadence", "\"measured\" takes the rate from the rowers' EmPower exports, "
                                             "and none gives a stroke rate; give the cadence in strokes/min")
    lo, hi = min(rates, key=rates.get), max(rates, key=rates.get)
    if rates[hi] - rates[lo] > RATE_SPREAD:
        raise ScenarioError(path, "cadence", f'"measured": the exports are not one piece ({lo} '
                                             f"{rates[lo]:.1f} /min, {hi} {rates[hi]:.1f} /min); "
                                             "give the cadence in strokes/min")
    return float(np.mean(list(rates.values())))


# per-seat keys a seated crew sets for every seat (rower_values), and the boat
# file's keys they replace, whose value then moves nothing: {key: what sets it now}
SEAT_KEYS = ("mass", "fx_max", "stature", "catch_angle", "finish_angle")
REPLACED = {"crew.mass": "seat.N.mass", "crew.stature": "the crew file's statures",
            "technique.fx_max": "seat.N.fx_max"}


def load_checked(path, scenario, scenario_path):
    """``load_crew`` for the boat of ``scenario`` (a validated scenario dict
    from ``scenario_path``), checked against it as rowsim.load_crew promises:
    one rower a seat, sides some seat order satisfies, every rower able to
    reach the handle through the stroke at their own arc, and the crew's
    cadence one the boat can row; the exports' work matched on its oar
    (``match_measured_work``). ScenarioError naming the crew (or curve) file
    and the key: ``rower[i]``, or ``cadence`` where the rower builds at the
    boat file's rate."""
    from . import boat as boat_mod
    sc = scenario
    c = match_measured_work(load_crew(path, sc["boat"]["rig"]), sc)
    check_fits(sc, c, scenario_path)
    seats = len(sc["seat"])

    def builds(crew, i):
        boat_mod.build_checked(crew_scenario(sc, crew, [i] * seats), scenario_path)

    for i, r in enumerate(c.rowers):
        try:
            builds(c, i)
        except ScenarioError as exc:
            key, what = f"rower[{i + 1}]", r.name
            if c.cadence is not None:        # the crew's rate rather than the rower, if the boat's suits
                try:
                    builds(dataclasses.replace(c, cadence=None), i)
                    key, what = "cadence", f"{c.cadence:g} /min"
                except ScenarioError:
                    pass
            raise ScenarioError(c.path, key, f"{what} in {os.path.basename(scenario_path)}: "
                                             f"{exc.message}") from None
    return c


def check_overrides(overrides, crew):
    """UsageError for a ``--set KEY=VALUE`` (texts) that the seated ``crew``
    would silently undo: a seat's mass, peak force, stature or arc, the boat
    file's crew.mass, crew.stature or technique.fx_max, and technique.cadence
    where the crew file gives its cadence. The crew file is where those are
    set."""
    for text in overrides or ():
        key = text.split("=", 1)[0].strip()
        parts = key.split(".")
        seat = len(parts) == 3 and parts[0] == "seat" and parts[2] in SEAT_KEYS
        cadence = key == "technique.cadence" and crew.cadence is not None
        if seat or key in REPLACED or cadence:
            raise UsageError(f"--set {key}: the crew file {crew.path} sets it for every seat"
                             + (" (its cadence)" if cadence else "") + "; change it there")


def _exports_say(rowers, key):
    """{rower name: value} of ``key`` in the rowers' EmPower exports' word on
    their strokes (ForceCurve.measured), for every export that gives it: a
    sculler's two oarlocks each ("NAME (file)")."""
    said = {}
    for r in rowers:
        for c in r.oarlock_curves or (r.curve,):
            if c is not None and c.measured is not None and c.measured.get(key) is not None:
                said[f"{r.name} ({os.path.basename(c.path)})" if r.oarlock_curves else r.name] = c.measured[key]
    return said


def mean_of_oarlocks(curves):
    """The one curve a sculler rows from their two oarlocks' ``curves``
    (ForceCurves): components/oars.py gives a sculler's two oarlocks one
    force law, so the curve is the symmetric part of the two: catch and
    finish angles the means of theirs, the force at each fraction u of the
    arc the mean of the two forces at that fraction of their own arcs (on
    the union of their samples, through each one's spline), its peak that
    mean's largest sample. What one side pulls more than the other (it yaws
    a real single) is left out. ``measured``, where the exports say: the
    mean of the two (the fewer strokes; the oar length and inboard only where
    the two oarlocks' settings agree), with "oarlocks", each one's."""
    a, b = curves
    u = np.union1d(np.asarray(a.knots, float), np.asarray(b.knots, float))
    force = 0.5 * sum(c.peak * splines.evaluate(c.spline[1], c.spline[0], u) for c in curves)
    force[0] = force[-1] = 0.0
    peak = float(np.max(force))
    measured = None
    said = [c.measured for c in curves if c.measured is not None]     # the EmPower exports among them
    if said:
        def mean(k):
            xs = [m[k] for m in said if m.get(k) is not None]
            return float(np.mean(xs)) if xs else None
        def same(k):              # a setting both oarlocks give alike (to 5 mm), else None
            xs = [m.get(k) for m in said]
            return xs[0] if None not in xs and max(xs) - min(xs) <= 0.005 else None
        numbers = ("stroke_rate", "boat_speed", "work", "work_fullness", "profile_fullness")
        measured = {"strokes": min(m["strokes"] for m in said), "interval": said[0]["interval"],
                    **{k: mean(k) for k in numbers if any(k in m for m in said)},
                    "oar_length": same("oar_length"), "inboard": same("inboard"),
                    "speed_source": next((m["speed_source"] for m in said if m["speed_source"]), None),
                    "oarlock_side": None,
                    "oarlocks": [{**(c.measured or {}), "file": c.path, "peak": c.peak} for c in curves]}
    return ForceCurve(f"{a.path} + {b.path}", 0.5 * (a.catch_angle + b.catch_angle),
                      0.5 * (a.finish_angle + b.finish_angle), peak, u, force / peak,
                      measured=measured, rig=a.rig)


# the relative spread of the exports' boat speeds that is still one piece
# (one boat's GPS logged by each oarlock's SpeedCoach)
SPEED_SPREAD = 0.02


def measured_speed(crew, path=None):
    """The boat speed (m/s) the crew's EmPower exports measured: the mean of
    their median speeds (GPS, else the impeller's; over the ground). A
    ScenarioError naming the crew file if none gives one, or if they differ
    by more than SPEED_SPREAD of their mean (then they are not one piece)."""
    path = path or crew.path
    speeds = _exports_say(crew.rowers, "boat_speed")
    if not speeds:
        raise ScenarioError(path, "rower", "no rower's EmPower export (force_curve) gives a boat speed "
                                           "to calibrate to")
    mean = float(np.mean(list(speeds.values())))
    lo, hi = min(speeds, key=speeds.get), max(speeds, key=speeds.get)
    if speeds[hi] - speeds[lo] > SPEED_SPREAD * mean:
        raise ScenarioError(path, "rower", f"the exports are not one piece: boat speeds {lo} "
                                           f"{speeds[lo]:.2f} m/s, {hi} {speeds[hi]:.2f} m/s")
    return mean


def match_measured_work(crew, scenario):
    """Set every EmPower curve with a measured work a stroke beside what that
    work says of it, on ``scenario``'s oar (the lever r_h (L - r_h) / L of
    components/build.hand_radius and rigging.oar_length), in place.

    ``measured`` gains "work_fullness", the mean gate force over the arc that
    the work asks for on this lever, over the peak, and "profile_fullness",
    the same of the monotone cubic through the five points. A rower with
    ``fullness = "work"`` rows empower.work_curve instead, whose hump does the
    measured work ("fullness_exponent" q); the default keeps the cubic. Why
    not by default: how NK turns gate force into work (its levers) is not
    stated in what was read, and on the public LiNK 2.x export the two
    fullnesses are 0.82 and 0.56 (docs/model-choices.md, "EmPower exports")."""
    r_h = float(_build.hand_radius(scenario))
    L = float(scenario["rigging"]["oar_length"])
    lever = r_h * (L - r_h) / L
    for r in crew.rowers:
        for c in r.oarlock_curves or (r.curve,):      # a sculler's two oarlocks each
            if c is None or c.profile is None or c.profile.work is None:
                continue
            arc = c.finish_angle - c.catch_angle
            profile_fill = float(np.sum((c.values[1:] + c.values[:-1]) / 2.0 * np.diff(c.knots)))
            work_fill = c.profile.work / lever * 180.0 / np.pi / (c.peak * arc)
            c.measured = {**c.measured, "work_fullness": work_fill, "profile_fullness": profile_fill}
            if r.fullness == "work":
                (c.catch_angle, c.finish_angle, c.peak, c.knots, c.values), q = empower.work_curve(
                    c.profile, c.rig, c.path, lever)
                c.measured["fullness_exponent"] = q
        if r.oarlock_curves:
            r.curve = mean_of_oarlocks(r.oarlock_curves)
    return crew


# ----------------------------------------------------------------- seating
def seat_sides_of(scenario):
    """The side of each seat, bow first: "port", "starboard", or None (sculls)."""
    if scenario["boat"]["rig"] == "scull":
        return [None] * len(scenario["seat"])
    return [scenario["seat"][str(n)]["side"] for n in range(1, len(scenario["seat"]) + 1)]


def allowed(rower, seat_side):
    return seat_side is None or rower.side in ("both", seat_side)


def check_fits(scenario, crew, boat_path):
    """ScenarioError unless the crew has one rower a seat and some seat order
    satisfies every rower's side."""
    seats = len(scenario["seat"])
    if len(crew.rowers) != seats:
        raise ScenarioError(crew.path, "rower", f"{len(crew.rowers)} rowers for the {seats} seats of "
                                                f"{boat_path} ({scenario['boat']['name']})")
    sides = seat_sides_of(scenario)
    for s in ("port", "starboard"):
        need = sum(r.side == s for r in crew.rowers)
        have = sum(x == s for x in sides)
        if need > have:
            raise ScenarioError(crew.path, "rower", f"{need} rowers row only {s} but the boat has "
                                                    f"{have} {s} seat{'s' * (have != 1)}: no seat order fits")


def parse_order(crew, text):
    """Rower indices, bow first, from NAME,NAME,... (UsageError if it is not the crew)."""
    names = [t.strip() for t in text.split(",")]
    index = {n: i for i, n in enumerate(crew.names)}
    bad = [n for n in names if n not in index]
    if bad:
        raise UsageError(f"--order: no rower {bad[0]!r} in {crew.path} (rowers: {', '.join(crew.names)})")
    if sorted(names) != sorted(crew.names):
        raise UsageError(f"--order: name every rower of {crew.path} once ({', '.join(crew.names)})")
    return [index[n] for n in names]


def check_order(scenario, crew, order, given=True):
    """UsageError if ``order`` puts a rower on a side they do not row (given:
    the order came from --order, else it is the crew file's own)."""
    sides = seat_sides_of(scenario)
    for seat, (i, s) in enumerate(zip(order, sides), start=1):
        if not allowed(crew.rowers[i], s):
            what = "--order" if given else f"{crew.path}: the file's order (bow first)"
            raise UsageError(f"{what}: {crew.rowers[i].name} rows {crew.rowers[i].side} only, "
                             f"seat {seat} is {s}" + ("" if given else "; give --order"))


def oarlocks_per_rower(scenario):
    """2 for a sculling boat, 1 for a sweep boat: a crew file's forces are one
    oarlock's (as gate instruments measure them), the seat's fx_max the
    rower's, shared by a sculler's two oarlocks (components/oars.py)."""
    return 2.0 if scenario["boat"]["rig"] == "scull" else 1.0


def rower_values(scenario, rower, curves):
    """The per-seat scenario values of one rower: mass kg, peak force N, stature m,
    catch and finish angles deg, and curve_c, the weight of the crew's curve c
    (components/oars.py: 1 for the rower's own, 0 for the others)."""
    weights = {f"curve_{c}": float(rower.curve is curve) for c, curve in enumerate(curves)}
    gates = oarlocks_per_rower(scenario)
    if rower.curve is not None:
        c = rower.curve
        return {"mass": rower.mass, "fx_max": gates * c.peak, "stature": rower.stature,
                "catch_angle": c.catch_angle, "finish_angle": c.finish_angle, **weights}
    catch = scenario["technique"]["catch_angle"]
    return {"mass": rower.mass, "fx_max": gates * rower.peak_force, "stature": rower.stature,
            "catch_angle": catch,
            "finish_angle": float(_build.default_finish_angle(scenario, catch, rower.stature)),
            **weights}


def seat_keys(curves):
    """The per-seat keys a crew sets (``rower_values``)."""
    return ("mass", "fx_max", "stature", "catch_angle", "finish_angle",
            *(f"curve_{c}" for c in range(len(curves))))


def crew_scenario(scenario, crew, order=None):
    """The scenario with ``crew`` seated in ``order`` (rower indices bow first;
    default the file's order): per-seat values, the crew's cadence, its curves
    and, with a measured curve, force_direction "shaft-normal". Sides are not
    checked here (check_order)."""
    sc = copy.deepcopy(dict(scenario))
    order = list(range(len(crew.rowers))) if order is None else order
    curves = [r.curve for r in crew.rowers if r.curve is not None]
    if crew.cadence is not None:
        sc["technique"]["cadence"] = crew.cadence
    if curves:
        sc["technique"]["force_direction"] = "shaft-normal"
        sc["force_curves"] = [c.spline for c in curves]
    for seat, i in enumerate(order, start=1):
        sc["seat"][str(seat)].update(rower_values(scenario, crew.rowers[i], curves))
    return sc


def order_values(scenario, crew, orders):
    """{seat.N.KEY: (n_orders,) array} for the batched engine, ``orders`` (n, seats)."""
    curves = [r.curve for r in crew.rowers if r.curve is not None]
    per = [rower_values(scenario, r, curves) for r in crew.rowers]
    orders = np.asarray(orders, dtype=int)
    keys = seat_keys(curves)
    out = {}
    for seat in range(orders.shape[1]):
        for k in keys:
            table = np.array([p[k] for p in per])
            out[f"seat.{seat + 1}.{k}"] = table[orders[:, seat]]
    return out


def centre(scenario, crew):
    """The values the batched engine's first guesses expand about: each key's
    mean over the crew, the same at every seat (so not the seat order's)."""
    curves = [r.curve for r in crew.rowers if r.curve is not None]
    per = [rower_values(scenario, r, curves) for r in crew.rowers]
    keys = seat_keys(curves)
    mean = {k: float(np.mean([p[k] for p in per])) for k in keys}
    return {f"seat.{s}.{k}": mean[k] for s in range(1, len(scenario["seat"]) + 1) for k in keys}
