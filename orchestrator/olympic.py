"""Every Olympic event against real races, with one law for the water (``rowsim validate``).

studies/results.toml names the 14 Olympic events, each as a boat file
(studies/boats/, a boat class rowed by its design crew) and an athlete class
(studies/athletes/, class-typical athletes: body mass, stature, the force
curve, and per boat type the race stroke rate and drive time), with the world
best time and the latest World Championship winning time, each with its
source. An event's scenario is its boat file with the athlete class laid over
it (``event_scenario``); the hull, rigging and seats stay the boat file's.

Every boat file has the same resistance law (components/hydrodynamics.py:
ITTC-1957 friction at the instantaneous speed, form factor, wave term) and
one calibration factor ``hydrodynamics.drag_scale`` shared by every event:
``run`` fits it on the events marked ``fit`` (the six men's events) so that
their speeds' mean logarithmic error against the world best speeds is zero,
then simulates the other events with it. The fit iterates on log(drag_scale)
(V_X goes nearly as drag_scale^(-1/2) under a measured drive time, whose
prescribed forces give a prescribed mean thrust; nearer drag_scale^(-1/3) under
the water's, where the power is what is prescribed), by a secant after the
first step.

What each athlete class holds (``hold``):

- "power" (the default): the class's race power per rower, ``athlete.rower_power``
  (W; the handle power relative to the boat, orchestrator/power.py). Per event
  ``solve_force`` finds the peak oarlock force fx_max (N per rower) at which the
  crew's mean rower power equals it, by a secant iteration on log(fx_max) to
  POWER_TOLERANCE; every rower of the event then pulls that force. In this
  model the power is a property of the prescribed crew motion and force curve
  alone, not of the hull's motion, so the force is found once per event, before
  the drag factor's fit, and does not change with it.
- "force": the class's ``athlete.fx_max`` in every boat (the first model).

Where each event's drive time comes from (``drive``):

- "water" (the default): the drive time at which the blades slip through the water as the
  quasi-steady blade law says they must (``solve_drive_time``): per event a
  secant on the drive time makes the kinematic slip equal the blade law's
  (``blade_law``, from the boat file's blade area and force coefficient) over
  the orbit, to DRIVE_TOLERANCE of the crew's input, with the force level
  found again at each drive time when the power is held; the arc and the rate
  stay. The speed then follows from the power, the blade law and the
  resistance, and the class's measured drive time is the check, printed
  beside the one found (``drive_time_measured``, ``drive_time``).
- "measured": the athlete class's drive time for the boat type (Kleshnev's
  BioRow line at the event's rate, studies/athletes/). The prescribed force
  and motion then fix the blades' velocity, so their slip
  (power.energy_balance ``blade``) is what the motion leaves over; each row
  carries it beside the blade law's (``blade_law_fraction``).

"water" is the default because its speeds hardly depend on the two inputs
that are least known, the arcs and the race rates (docs/validation.md
section 7): at a held power and a measured drive time the speed falls with
the arc, which the prescribed force does not use.

Times in s, speeds in m/s. World-best speed = 2000 m / world-best time;
speed_error = predicted V_X / world-best speed - 1; the ratios are each
event's speed over the M1x's, predicted and world-best.
"""
from __future__ import annotations

import math
import os
import re
import time
from concurrent.futures import ProcessPoolExecutor

from rowsim.components import build as _build

from . import drive_time, scenario as _scenario
from .errors import BadInput, RowsimError, ScenarioError, UsageError
from .metrics import race_time

RACE_DISTANCE = 2000.0                    # m
EVENTS = ("M1x", "M2x", "M2-", "M4x", "M4-", "M8+", "W1x", "W2x", "W2-", "W4x", "W4-", "W8+",
          "LM2x", "LW2x")
FIT_TOLERANCE = 2e-4                      # mean |log speed error| at which the fit stops
MAX_FIT_ROUNDS = 6
HOLDS = ("power", "force")                # what an athlete class holds in every boat
DRIVES = drive_time.DRIVES                # where each event's drive time comes from
DRIVE_TOLERANCE = drive_time.TOLERANCE    # |slip - blade law's slip|, fractions of the crew's input
MAX_DRIVE_ROUNDS = drive_time.MAX_ROUNDS
POWER_TOLERANCE = 1e-6                    # |P / P_class - 1| at which the force level's search stops
MAX_POWER_ROUNDS = 12
ATHLETE_KEYS = {"name": "str", "sex": "str", "mass": "float", "stature": "float",
                "fx_max": "float", "fx_min": "float", "fz_max": "float", "fz_min": "float",
                "peak_fraction": "float", "cox_mass": "float"}
EVENT_KEYS = {"boat": "str", "athletes": "str", "fit": "bool", "world_best": "str",
              "world_best_source": "str", "championship": "str", "championship_source": "str"}
# an event's optional [[event.NAME.winners]] entries: winning times of named regattas
WINNER_KEYS = {"regatta": "str", "time": "str", "source": "str"}
# technique values that are body lengths (m), scaled with the athletes' stature;
# the leg geometry (slide, ankle_offset_catch) is solved for each event's
# athletes from the measured posture instead (stroke_kinematics.solve_posture)
LENGTH_KEYS = ("reach_catch", "reach_finish")
# targets of issue 11: men within 3 % of the world best speed; every event's
# speed ratio to the M1x within 2 % of the world bests' ratio
SPEED_TARGET = 0.03
RATIO_TARGET = 0.02
# the events of one sex and one discipline, by crew size (``crew_size_exponent``)
DISCIPLINES = {"men's sculls": ("M1x", "M2x", "M4x"), "men's sweep": ("M2-", "M4-", "M8+"),
               "women's sculls": ("W1x", "W2x", "W4x"), "women's sweep": ("W2-", "W4-", "W8+")}
MCMAHON_EXPONENT = 1.0 / 9.0      # V ~ n^(1/9), geometrically similar shells (McMahon 1971)


def crew_size_exponent(crews, speeds):
    """The exponent k of speed ~ n^k: the least-squares slope of log speed on
    log crew size (dimensionless), from crew sizes n (rowers) and speeds (m/s).

    McMahon (1971, Science 173, 349-351, "Rowing: a similarity analysis")
    predicts k = 1/9 for geometrically similar shells, each rower giving the
    same power and carrying the same displaced volume, with friction drag.

    >>> round(crew_size_exponent([1, 2, 4], [5.0 * n ** (1 / 9) for n in (1, 2, 4)]), 12)
    0.111111111111
    """
    x = [math.log(n) for n in crews]
    y = [math.log(v) for v in speeds]
    mx, my = sum(x) / len(x), sum(y) / len(y)
    return (sum((a - mx) * (b - my) for a, b in zip(x, y))
            / sum((a - mx) ** 2 for a in x))


def paired_speed_ratio(times, reference_times):
    """The mean, over the regattas both give, of one event's winning speed over
    the reference event's at the same regatta (2000 m / time, so t_ref / t):
    (mean ratio, the regattas used, in ``times``' order), or (None, []) when
    they share none. ``times`` and ``reference_times`` map a regatta's name to a
    winning time (s). Pairing by regatta compares the two events on the same
    water, in that week's weather, which a ratio of separate means would not.

    >>> paired_speed_ratio({"2016": 300.0, "2020": 330.0, "2024": 310.0},
    ...                    {"2016": 360.0, "2024": 372.0, "2012": 350.0})
    (1.2, ['2016', '2024'])
    """
    shared = [r for r in times if r in reference_times]
    if not shared:
        return None, []
    return sum(reference_times[r] / times[r] for r in shared) / len(shared), shared


def default_results():
    from .paths import STUDIES
    return os.path.join(STUDIES, "results.toml")


# s: the 2000 m times a results file may give, far outside every event's
# (the eights' bests near 5:18, the lightweight single's near 7:24)
RACE_TIME = (240.0, 900.0)
# the athlete classes' ranges, far outside any class's: W per rower (the
# elite men's race power is 487 W), strokes/min, and the drive's share of the
# stroke and its least length (s; measured drives last 0.7 to 1.1 s)
ROWER_POWER_MAX = 2000.0
EVENT_CADENCE = (10.0, 70.0)
DRIVE_SHARE_MAX = 0.8
DRIVE_TIME_MIN = 0.2


def parse_time(text, path, key):
    """Seconds from "m:ss.cc" (or "ss.cc"); ScenarioError naming the key otherwise."""
    try:
        parts = text.split(":")
        if len(parts) > 2 or not all(re.fullmatch(r"\s*[0-9]+(\.[0-9]+)?\s*", p) for p in parts[-1:]) \
                or not all(re.fullmatch(r"\s*[0-9]{1,3}\s*", p) for p in parts[:-1]):
            raise ValueError
        seconds = float(parts[-1]) + (60.0 * int(parts[0]) if len(parts) == 2 else 0.0)
        if len(parts) == 2 and not 0.0 <= float(parts[-1]) < 60.0:
            raise ValueError
    except ValueError:
        raise ScenarioError(path, key, f"expected a time \"m:ss.cc\", got {_scenario.shown(text)}") from None
    if not (math.isfinite(seconds) and RACE_TIME[0] <= seconds <= RACE_TIME[1]):
        raise ScenarioError(path, key, f"must be a 2000 m time between {RACE_TIME[0] // 60:.0f} and "
                                       f"{RACE_TIME[1] // 60:.0f} minutes, got {_scenario.shown(text)}")
    return seconds


def _typed(table, keys, path, prefix):
    if not isinstance(table, dict):
        raise ScenarioError(path, prefix.rstrip("."), "expected a table")
    for k in table:
        if k not in keys:
            raise ScenarioError(path, prefix + k, "unknown key")
    out = {}
    for k, kind in keys.items():
        if k not in table:
            raise ScenarioError(path, prefix + k, "missing key")
        v = table[k]
        ok = {"str": isinstance(v, str), "bool": isinstance(v, bool),
              "float": _scenario.real_number(v) is not None}[kind]
        if not ok:
            raise ScenarioError(path, prefix + k, f"expected {'a ' + kind if kind != 'str' else 'a string'}"
                                                  f", got {_scenario.shown(v)}")
        out[k] = float(v) if kind == "float" else v
    return out


def winning_times(event):
    """{regatta: winning time (s)} of a results-file event's ``winners`` (the
    list of {"regatta", "time" (s), "source"} that ``load_results`` gives)."""
    return {w["regatta"]: w["time"] for w in event["winners"]}


def load_results(path=None):
    """The results file, checked: {"path", "drag_scale_start", "events": {name: {...}}}
    with times in s (championship None when the file gives none; ``winners`` a
    list of {"regatta", "time" (s), "source"}) and the boat and athlete files as
    absolute paths. Every time must name its source."""
    path = str(path or default_results())
    data = _scenario.read_toml(path)
    for k in data:
        if k not in ("drag_scale_start", "event"):
            raise ScenarioError(path, k, "unknown key")
    start = data.get("drag_scale_start", 1.0)
    if not (_scenario.real_number(start) or 0.0) > 0.0:
        raise ScenarioError(path, "drag_scale_start", f"must be a positive number, got {_scenario.shown(start)}")
    table = data.get("event")
    if not isinstance(table, dict):
        raise ScenarioError(path, "event", "missing table")
    missing = [e for e in EVENTS if e not in table]
    if missing:
        raise ScenarioError(path, f"event.{missing[0]}", "missing table (every Olympic event is needed)")
    folder = os.path.dirname(os.path.abspath(path))
    events = {}
    for name, row in table.items():
        prefix = f"event.{name}."
        if name not in EVENTS:
            raise ScenarioError(path, f"event.{name}", f"not an Olympic event ({', '.join(EVENTS)})")
        if not isinstance(row, dict):
            raise ScenarioError(path, f"event.{name}", "expected a table")
        row = dict(row)
        winners = row.pop("winners", [])
        e = _typed(row, EVENT_KEYS, path, prefix)
        if not isinstance(winners, list):
            raise ScenarioError(path, prefix + "winners", "expected an array of tables [[event.NAME.winners]]")
        e["winners"] = []
        for i, w in enumerate(winners):
            where = f"{prefix}winners[{i}]."
            w = _typed(w, WINNER_KEYS, path, where)
            for k in WINNER_KEYS:
                if not w[k].strip():
                    raise ScenarioError(path, where + k, "must not be empty (every time needs its source)")
            if w["regatta"] in winning_times(e):
                raise ScenarioError(path, where + "regatta", f"{w['regatta']!r} is given twice")
            e["winners"].append({"regatta": w["regatta"], "time": parse_time(w["time"], path, where + "time"),
                                 "source": w["source"]})
        for source in ("world_best_source", "championship_source"):
            if not e[source].strip():
                raise ScenarioError(path, prefix + source, "every time needs its source (or why it is missing)")
        e["world_best"] = parse_time(e["world_best"], path, prefix + "world_best")
        e["championship"] = (parse_time(e["championship"], path, prefix + "championship")
                             if e["championship"].strip() else None)
        for k in ("boat", "athletes"):
            e[k] = os.path.normpath(os.path.join(folder, e[k]))
        events[name] = e
    if not any(e["fit"] for e in events.values()):
        raise ScenarioError(path, "event", "no event is marked fit = true")
    for name, e in events.items():       # each event's boat is of its type (a 2x is no M1x)
        try:
            raw = _scenario.read_toml(e["boat"])    # event_scenario validates it, naming its keys
        except ScenarioError as exc:
            raise ScenarioError(path, f"event.{name}.boat", str(exc)) from None
        try:
            kind = boat_type(raw)
        except (KeyError, TypeError, AttributeError):
            continue                          # a malformed boat file: its own validation says how
        if not name.endswith(kind):
            raise ScenarioError(path, f"event.{name}.boat", f"{os.path.basename(e['boat'])} is a {kind}, "
                                                            f"not the boat of the {name}")
    return {"path": path, "drag_scale_start": float(start), "events": events}


def load_athletes(path):
    """An athlete class file, checked: {"athlete": {...}, "event": {boat type: {cadence,
    drive_time (s), and optionally catch_angle (deg, in (-89, 0)) replacing the boat
    file's and finish_angle (deg, in (0, 89)): the class's arc, which
    ``event_scenario`` gives the rowers by their arms' reach at the finish}}}."""
    data = _scenario.read_toml(path)
    for k in data:
        if k not in ("athlete", "event"):
            raise ScenarioError(path, k, "unknown key")
    if "athlete" not in data:
        raise ScenarioError(path, "athlete", "missing table")
    table = data["athlete"]
    power = None
    if isinstance(table, dict) and "rower_power" in table:     # optional: needed by hold "power"
        table = dict(table)
        power = table.pop("rower_power")
        if not 0.0 < (_scenario.real_number(power) or 0.0) <= ROWER_POWER_MAX:
            raise ScenarioError(path, "athlete.rower_power",
                                f"must be a power above 0 and at most {ROWER_POWER_MAX:g} W, "
                                f"got {_scenario.shown(power)}")
    a = _typed(table, ATHLETE_KEYS, path, "athlete.")
    a["rower_power"] = None if power is None else float(power)
    if a["sex"] not in ("female", "male"):
        raise ScenarioError(path, "athlete.sex", f"must be one of female, male, got {_scenario.shown(a['sex'])}")
    # (low, high): a rower's and a cox's mass kg, a stature m, a peak force N,
    # as the scenario's ceilings (orchestrator/scenario.py)
    for k, (lo, hi) in {"mass": (20.0, 300.0), "stature": (1.0, 2.5), "fx_max": (0.0, 20000.0),
                        "cox_mass": (0.0, 300.0)}.items():
        if not lo < a[k] <= hi:
            raise ScenarioError(path, f"athlete.{k}", f"must lie in ({lo:g}, {hi:g}], got {a[k]:g}")
    events = {}
    for boat, row in (data.get("event") or {}).items():
        keys = {"cadence": "float", "drive_time": "float"}
        for k in ("catch_angle", "finish_angle"):     # optional: the class's own arc
            if isinstance(row, dict) and k in row:
                keys[k] = "float"
        e = _typed(row, keys, path, f"event.{boat}.")
        if "catch_angle" in e and not -89.0 < e["catch_angle"] < 0.0:
            raise ScenarioError(path, f"event.{boat}.catch_angle", f"must lie in (-89, 0) deg, got {e['catch_angle']}")
        if "finish_angle" in e and not 0.0 < e["finish_angle"] < 89.0:
            raise ScenarioError(path, f"event.{boat}.finish_angle", f"must lie in (0, 89) deg, got {e['finish_angle']}")
        if not EVENT_CADENCE[0] <= e["cadence"] <= EVENT_CADENCE[1]:
            raise ScenarioError(path, f"event.{boat}.cadence", f"a race rate from {EVENT_CADENCE[0]:g} to "
                                                               f"{EVENT_CADENCE[1]:g} /min, got {e['cadence']:g}")
        if not DRIVE_TIME_MIN <= e["drive_time"] <= DRIVE_SHARE_MAX * 60.0 / e["cadence"]:
            raise ScenarioError(path, f"event.{boat}.drive_time",
                                f"must be at least {DRIVE_TIME_MIN:g} s and at most {DRIVE_SHARE_MAX:g} of the "
                                f"stroke period ({60.0 / e['cadence']:.3f} s at {e['cadence']:g} /min), "
                                f"got {e['drive_time']:g}")
        events[boat] = e
    return {"athlete": a, "event": events}


def boat_type(sc):
    """"1x", "2-", "8+", ... of a scenario: seats, rig and cox."""
    n = len(sc["seat"])
    if sc["boat"]["rig"] == "scull":
        return f"{n}x"
    return f"{n}{'+' if sc.get('cox') else '-'}"


# the scenario's keys that event_scenario takes from the athlete class file,
# and the class file's own key for each ("{kind}": the event's boat type)
ATHLETE_KEY_OF = {
    "crew.mass": "athlete.mass", "crew.stature": "athlete.stature", "crew.sex": "athlete.sex",
    "cox.mass": "athlete.cox_mass", "technique.fx_max": "athlete.fx_max",
    "technique.fx_min": "athlete.fx_min", "technique.fz_max": "athlete.fz_max",
    "technique.fz_min": "athlete.fz_min", "technique.peak_fraction": "athlete.peak_fraction",
    "technique.cadence": "event.{kind}.cadence", "technique.drive_time_intercept": "event.{kind}.drive_time",
    "technique.catch_angle": "event.{kind}.catch_angle",
}


def _athletes_error(exc, athletes_file, kind, event):
    """The boat file's refusal of a value the athlete class file gave, told
    against that file and its own key; any other refusal (the boat file's own
    values, a ``--set``, the solvers' force and drive time) unchanged."""
    own = ATHLETE_KEY_OF.get(exc.key)
    overridden = {key for key, _ in event.get("overrides", ())}
    solved = {"technique.fx_max": event.get("fx_max"),
              "technique.drive_time_intercept": event.get("drive_time")}
    if own is None or exc.key in overridden or solved.get(exc.key) is not None:
        return exc
    return ScenarioError(athletes_file, own.format(kind=kind), exc.message)


def event_scenario(name, event, drag_scale=None):
    """(validated scenario dict, boat file path) of one event: its boat file with
    its athlete class laid over the crew and the force curve, the class's race
    rate and drive time for this boat type, the technique's body lengths
    (LENGTH_KEYS) scaled with the stature, and ``drag_scale`` if given. An
    ``event["fx_max"]`` (N per rower, ``solve_force``'s) replaces the class's
    peak force, and an ``event["drive_time"]`` (s, ``solve_drive_time``'s) the
    class's drive time. ``event["overrides"]`` ((dotted key, TOML text) pairs,
    ``rowsim validate --set``) are laid over the athletes' values, before the
    solvers' force and drive time and the shared drag factor. A class's ``finish_angle`` sets technique.reach_finish (m, the
    hands ahead of the shoulders at the finish) so that the drive ends there
    (components/build.reach_finish_for_arc), after the legs are solved for the
    measured posture; an arc that would put the hands behind the shoulders is
    refused, naming the key."""
    boat_file, athletes_file = event["boat"], event["athletes"]
    data = _scenario.load(boat_file)
    cls = load_athletes(athletes_file)
    kind = boat_type(data)
    if kind not in cls["event"]:
        raise ScenarioError(athletes_file, f"event.{kind}",
                            f"missing table (event {name} rows a {kind} of {os.path.basename(boat_file)})")
    a, e = cls["athlete"], cls["event"][kind]
    # the technique's arm reaches are the boat file's design crew's: scaled with
    # the stature (geometric similarity, assumed; de Leva's segment lengths are
    # fractions of stature), so a shorter crew's arms still reach the catch
    scale = a["stature"] / data["crew"]["stature"]
    for k in LENGTH_KEYS:
        data["technique"][k] = data["technique"][k] * scale
    data["boat"]["name"] = name
    data["crew"].update(mass=a["mass"], stature=a["stature"], sex=a["sex"])
    data["technique"].update(cadence=e["cadence"], drive_time_intercept=e["drive_time"],
                             drive_time_slope=0.0, drive_time_rate_slope=0.0, fx_max=a["fx_max"], fx_min=a["fx_min"],
                             fz_max=a["fz_max"], fz_min=a["fz_min"], peak_fraction=a["peak_fraction"])
    if event.get("fx_max") is not None:
        data["technique"]["fx_max"] = float(event["fx_max"])
    if event.get("drive_time") is not None:       # solve_drive_time's, replacing the class's
        data["technique"]["drive_time_intercept"] = float(event["drive_time"])
    if "catch_angle" in e:
        data["technique"]["catch_angle"] = e["catch_angle"]
    if data.get("cox"):
        data["cox"]["mass"] = a["cox_mass"]
    for key, text in event.get("overrides", ()):   # the run's --set, on every event alike
        _scenario.apply_override(data, key, text, boat_file)
    if drag_scale is not None:
        data["hydrodynamics"]["drag_scale"] = float(drag_scale)
    for seat in data["seat"].values():          # the class's values for every seat
        seat.pop("mass", None)
        seat.pop("fx_max", None)
    try:
        _scenario.validate(data, boat_file)
    except ScenarioError as exc:
        raise _athletes_error(exc, athletes_file, kind, event) from None
    # the legs of these athletes in this rigging: vertical shins at the catch and
    # straight legs at the finish, as the boat file's design crew
    # (stroke_kinematics.solve_posture; the rigging's heights do not scale)
    from .stroke_kinematics import solve_posture
    try:
        data["technique"].update(solve_posture(data))
    except ValueError as exc:
        raise ScenarioError(athletes_file, "athlete.stature", f"event {name}: {exc}") from None
    if "finish_angle" in e:
        # the class's measured arc: with the legs fixed by the posture and the
        # trunk by its angles, the arms draw the hands in as far as it asks
        t = data["technique"]
        reach = float(_build.reach_finish_for_arc(data, t["catch_angle"] * _build.DEG,
                                                  e["finish_angle"] * _build.DEG, a["stature"]))
        if not reach >= 0.0:
            raise ScenarioError(athletes_file, f"event.{kind}.finish_angle",
                                f"event {name}: an arc to {e['finish_angle']:g} deg needs the hands "
                                f"{-reach:.3f} m behind the shoulders at the finish")
        t["reach_finish"] = reach
    return data, boat_file


def simulate_event(args):
    """One event's metrics (a process pool's task): (name, event, drag_scale,
    simulate) -> dict, ``simulate(data, path)`` giving a scenario's metrics
    (rowsim.api passes its simulate; this module does not import the API).

    A rowsim error comes back as {"error": ...} (rowsim's error classes do not
    cross a process boundary) and is raised again by ``_map``."""
    name, event, drag_scale, simulate = args
    try:
        data, boat_file = event_scenario(name, event, drag_scale)
        r = simulate(data, boat_file)
    except BadInput as exc:
        return {"error": ("input", exc.file, exc.key, exc.message)}
    except RowsimError as exc:
        return {"error": ("run", name, str(exc))}
    keep = ("mean_surge_velocity", "race_time_2000m", "energy_ratio", "mean_blade_thrust",
            "mean_resistance", "mean_wave_resistance", "mean_air_drag", "resistance_per_speed_squared",
            "stroke_period", "drive_time",
            "steady_state", "orbit_residual", "surge_velocity_min", "surge_velocity_max", "wall_time",
            "rower_power", "blade_slip_fraction", "blade_law_fraction")
    return {k: r[k] for k in keep if k in r}


def solve_drive_time(args):
    """One event at the drive time the water asks for (a process pool's task):
    (name, event, drag_scale, simulate) -> the event's metrics at that drive
    time, with "drive_iterations" and "fx_max" (N per rower).

    Secant iteration on the drive time tau for f(tau) = slip(tau) -
    slip_law(tau), the blades' kinematic slip and the blade law's as
    fractions of the crew's input (``blade_slip_fraction``,
    ``blade_law_fraction``), from ``event["drive_time"]`` (a warm start) or the
    class's, the second point drive_time.FIRST_STEP times the first (the
    search of orchestrator/drive_time.secant); it stops at
    |f| <= DRIVE_TOLERANCE. A shorter drive moves the blades faster against
    the boat at the same arc, so f falls as tau grows. With
    ``event["hold_power"]`` the force level is found again at every tau
    (``solve_force``, by quadrature); otherwise ``event["fx_max"]`` or the
    class's stays."""
    name, event, drag_scale, simulate = args

    class Failed(Exception):             # a task's error dict, passed on as it is
        pass

    def checked(r):
        if "error" in r:
            raise Failed(r)
        return r
    try:
        data, _ = event_scenario(name, event)
        period = 60.0 / data["technique"]["cadence"]

        def f(t):
            e = {**event, "drive_time": t}
            if event.get("hold_power"):
                e["fx_max"] = checked(solve_force((name, e)))["fx_max"]
            r = checked(simulate_event((name, e, drag_scale, simulate)))
            if r.get("blade_law_fraction") is None:
                raise ScenarioError(event["boat"], "rigging.blade_area",
                                    "missing key (--drive water needs the boat's blade)")
            gap = r["blade_slip_fraction"] - r["blade_law_fraction"]
            return gap, {**r, "fx_max": e.get("fx_max", data["technique"]["fx_max"]), "slip_gap": gap}
        try:
            _, value, n = drive_time.secant(f, data["technique"]["drive_time_intercept"], period,
                                            DRIVE_TOLERANCE, MAX_DRIVE_ROUNDS)
        except drive_time.NoDriveTime as exc:
            raise EventFailed(f"event {name}: {exc.describe()}") from None
        return {**value, "drive_iterations": n}
    except Failed as exc:
        return exc.args[0]
    except BadInput as exc:
        return {"error": ("input", exc.file, exc.key, exc.message)}
    except RowsimError as exc:
        return {"error": ("run", name, str(exc))}


def solve_force(args):
    """One event's force level at its class's power (a process pool's task):
    (name, event) -> {"fx_max": N per rower, "rower_power": W per rower,
    "iterations", "history": [(fx_max, P)]}.

    Secant iteration on x = log(fx_max) for f(x) = log(P(x) / P_class), P the
    crew's mean rower power (power.rower_power: the prescribed crew motion and
    force curve, no simulation), from the class's fx_max, the first step
    assuming P proportional to fx_max; it stops at |P / P_class - 1| <=
    POWER_TOLERANCE. P is affine in fx_max (the recovery's fixed F_Xmin pulls
    too), so it converges in about three evaluations."""
    name, event = args
    from . import boat as boat_mod, power
    try:
        target = load_athletes(event["athletes"])["athlete"]["rower_power"]

        def f(x):
            data, _ = event_scenario(name, {**event, "fx_max": math.exp(x)})
            p = power.rower_power(boat_mod.build(data))
            if not p > 0.0:
                raise EventFailed(f"event {name}: the crew's power is {p:.1f} W at fx_max "
                                  f"{math.exp(x):.1f} N")
            return p
        data, _ = event_scenario(name, event)
        x0 = math.log(data["technique"]["fx_max"])
        p0 = f(x0)
        history = [(math.exp(x0), p0)]
        x1 = x0 + math.log(target / p0)
        for _ in range(MAX_POWER_ROUNDS):
            p1 = f(x1)
            history.append((math.exp(x1), p1))
            if abs(p1 / target - 1.0) <= POWER_TOLERANCE:
                return {"fx_max": math.exp(x1), "rower_power": p1, "rower_power_target": target,
                        "iterations": len(history), "history": history}
            g0, g1 = math.log(p0 / target), math.log(p1 / target)
            x0, p0, x1 = x1, p1, x1 - g1 * (x1 - x0) / (g1 - g0)
        raise EventFailed(f"event {name}: the force level at {target:.1f} W per rower not found "
                          f"in {MAX_POWER_ROUNDS} rounds (last {p1:.3f} W)")
    except BadInput as exc:
        return {"error": ("input", exc.file, exc.key, exc.message)}
    except RowsimError as exc:
        return {"error": ("run", name, str(exc))}


def _pool_map(fn, tasks, workers):
    if workers <= 1 or len(tasks) == 1:
        out = [fn(t) for t in tasks]
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
            out = list(pool.map(fn, tasks))
    for r in out:
        if "error" in r:
            kind, *rest = r["error"]
            if kind == "input":
                raise ScenarioError(*rest)
            raise EventFailed(rest[1] if rest[1].startswith("event ") else f"event {rest[0]}: {rest[1]}")
    return out


class EventFailed(RowsimError):
    """An event's simulation failed (diverged, no steady state): exit status 1."""


def _map(tasks, workers, task=simulate_event):
    return _pool_map(task, tasks, workers)


def fit_drag_scale(events, fit_names, start, simulate, workers=2, report=None, task=simulate_event):
    """The shared drag factor s whose fit events' speeds have zero mean log error
    against their world best speeds: (s, {event: metrics at s}, history [(s, mean log error)]).
    ``task`` runs one event (``simulate_event``, or ``solve_drive_time``, whose
    drive times start each round from the round before's)."""
    log_s = math.log(start)
    history, previous = [], None
    events = dict(events)
    for _ in range(MAX_FIT_ROUNDS):
        s = math.exp(log_s)
        runs = dict(zip(fit_names, _map([(n, events[n], s, simulate) for n in fit_names], workers, task)))
        if task is solve_drive_time:
            events.update({n: {**events[n], "drive_time": runs[n]["drive_time"]} for n in fit_names})
        err = sum(math.log(runs[n]["mean_surge_velocity"] * events[n]["world_best"] / RACE_DISTANCE)
                  for n in fit_names) / len(fit_names)
        history.append((s, err))
        if report:
            report(f"drag_scale {s:.5f}: mean log speed error of the fit events {err:+.5f}")
        if abs(err) <= FIT_TOLERANCE:
            return s, runs, history
        if previous is None or previous[1] == err:
            step = 2.0 * err                       # V_X ~ s^(-1/2)
        else:
            step = -err * (log_s - previous[0]) / (err - previous[1])
        previous = (log_s, err)
        log_s += step
    return s, runs, history


def _override_pairs(overrides, hold, drive):
    """``--set`` items ("key=value") as (key, TOML text) pairs, refusing the
    keys the run itself sets per event (UsageError, exit status 2)."""
    owned = {"hydrodynamics.drag_scale": "the shared drag factor is fitted, or given by --drag-scale",
             "environment.current_speed": "the times compared are rowed on still water "
                                          "(rowsim simulate and race take a current)"}
    if hold == "power":
        owned["technique.fx_max"] = "the force level is found per event at the class's power (--hold power)"
    if drive == "water":
        owned["technique.drive_time_intercept"] = "the drive time is found per event (--drive water)"
    pairs = []
    for item in overrides or ():
        pair = _scenario.split_override(item)
        if pair is None:
            raise UsageError(f"--set needs key=value, got {item!r}")
        if pair[0] in owned:
            raise UsageError(f"--set {pair[0]}: {owned[pair[0]]}")
        pairs.append(pair)
    return tuple(pairs)


def run(results=None, workers=None, report=None, simulate=None, hold="power", drive="water",
        overrides=None, drag_scale=None):
    """Fit the shared drag factor on the fit events, simulate every event with it,
    and compare with the world best and championship times: the ``--json`` dict.

    simulate(data, path): a validated scenario's metrics (rowsim.api.validate
    passes the reference engine's); hold: "power" (each event's force level
    found at its athlete class's power per rower, ``solve_force``) or "force"
    (the class's fx_max in every boat); drive: "water" (each event's drive time
    found by ``solve_drive_time``, the default) or "measured" (the class's drive
    time). overrides: "key=value" items laid over every event's boat file and
    athletes (``rowsim validate --set``, e.g. environment.wind_speed=3), the
    keys the run sets per event refused; drag_scale: the shared factor to use
    instead of fitting it (a what-if at the still-air factor, for instance)."""
    wall = time.perf_counter()
    if hold not in HOLDS:
        raise UsageError(f"hold must be one of {', '.join(HOLDS)}, got {hold!r}")
    drive_time.check_drive(drive)
    if drag_scale is not None and not (_scenario.real_number(drag_scale) or 0.0) > 0.0:
        raise UsageError(f"drag_scale (--drag-scale) must be a positive number, got {drag_scale!r}")
    pairs = _override_pairs(overrides, hold, drive)
    res = load_results(results)
    events = {n: {**e, "overrides": pairs} for n, e in res["events"].items()}
    from . import boat as boat_mod
    measured = {}                           # the classes' drive times (s)
    for name, e in events.items():          # every event's files and crew, checked before anything runs
        data, boat_file = event_scenario(name, e)
        measured[name] = data["technique"]["drive_time_intercept"]
        if hold == "power" and load_athletes(e["athletes"])["athlete"]["rower_power"] is None:
            raise ScenarioError(e["athletes"], "athlete.rower_power",
                                f"missing key (event {name}: --hold power needs the class's race "
                                "power per rower, W)")
        try:
            boat_mod.build(data).rowers.check_reach()
        except ValueError as exc:
            raise ScenarioError(e["athletes"], f"event.{boat_type(data)}",
                                f"event {name}: {exc}") from None
        if drive == "water" and "blade_area" not in data["rigging"]:
            raise ScenarioError(e["boat"], "rigging.blade_area",
                                f"missing key (event {name}: --drive water needs the boat's blade)")
    workers = workers or min(2, os.cpu_count() or 1)
    forces = {}
    if hold == "power":
        names = [n for n in EVENTS]
        forces = dict(zip(names, _pool_map(solve_force, [(n, events[n]) for n in names], workers)))
        events = {n: {**e, "fx_max": forces[n]["fx_max"], "hold_power": True} for n, e in events.items()}
        if report:
            report("force level at the class's power per rower: " + ", ".join(
                f"{n} {forces[n]['fx_max']:.0f} N" for n in names))
    fit_names = [n for n in EVENTS if events[n]["fit"]]
    task = solve_drive_time if drive == "water" else simulate_event
    if drag_scale is None:
        s, runs, history = fit_drag_scale(events, fit_names, res["drag_scale_start"], simulate,
                                          workers, report, task)
    else:                                   # given: nothing is fitted
        s, runs, history, fit_names = float(drag_scale), {}, [], []
    others = [n for n in EVENTS if n not in runs]
    runs.update(zip(others, _map([(n, events[n], s, simulate) for n in others], workers, task)))
    if drive == "water":            # the force levels at the drive times found
        events = {n: {**e, "fx_max": runs[n]["fx_max"]} for n, e in events.items()}
        if report:
            report("drive time the water asks for: " + ", ".join(
                f"{n} {runs[n]['drive_time']:.3f} s" for n in EVENTS))
    rows = []
    ref = runs["M1x"]["mean_surge_velocity"]
    ref_wb = RACE_DISTANCE / events["M1x"]["world_best"]
    for n in EVENTS:
        e, r = events[n], runs[n]
        v = r["mean_surge_velocity"]
        v_wb = RACE_DISTANCE / e["world_best"]
        ch = e["championship"]
        ratio, ratio_wb = v / ref, v_wb / ref_wb
        rows.append({
            "event": n, "boat_file": os.path.relpath(e["boat"], os.path.dirname(res["path"])),
            "athletes": os.path.splitext(os.path.basename(e["athletes"]))[0],
            "fitted": e["fit"],
            "mean_surge_velocity": v, "race_time_2000m": race_time(v),
            "world_best_time": e["world_best"], "world_best_speed": v_wb,
            "speed_error": v / v_wb - 1.0,
            "world_best_source": e["world_best_source"],
            "championship_time": ch, "championship_speed": RACE_DISTANCE / ch if ch else None,
            "championship_speed_error": v / (RACE_DISTANCE / ch) - 1.0 if ch else None,
            "championship_source": e["championship_source"],
            "fx_max": e["fx_max"] if e.get("fx_max") is not None else _class_force(e),
            "rower_power": r.get("rower_power"),
            "blade_slip_fraction": r.get("blade_slip_fraction"),
            "blade_law_fraction": r.get("blade_law_fraction"),
            "drive_time_measured": measured[n],
            "drive_iterations": r.get("drive_iterations"),
            "rower_power_target": forces[n]["rower_power_target"] if forces else None,
            "force_iterations": forces[n]["iterations"] if forces else None,
            "speed_ratio_to_M1x": ratio, "world_best_speed_ratio_to_M1x": ratio_wb,
            "ratio_error": ratio / ratio_wb - 1.0,
            "speed_within_target": (abs(v / v_wb - 1.0) <= SPEED_TARGET) if n.startswith("M") else None,
            "ratio_within_target": abs(ratio / ratio_wb - 1.0) <= RATIO_TARGET,
            **{k: r.get(k) for k in ("energy_ratio", "mean_blade_thrust", "mean_resistance",
                                     "mean_wave_resistance", "mean_air_drag",
                                     "resistance_per_speed_squared", "drive_time", "stroke_period",
                                     "steady_state", "wall_time")},
        })
    ref_winners = winning_times(events["M1x"])
    for r in rows:
        wins = winning_times(events[r["event"]])
        paired, used = paired_speed_ratio(wins, ref_winners)
        r.update({
            "winners": list(events[r["event"]]["winners"]),
            "winners_mean_speed": (sum(RACE_DISTANCE / t for t in wins.values()) / len(wins)
                                   if wins else None),
            "winners_speed_ratio_to_M1x": paired, "winners_ratio_regattas": used,
            "winners_ratio_error": (r["speed_ratio_to_M1x"] / paired - 1.0) if paired else None})
    by_event = {r["event"]: r for r in rows}
    exponents = {}
    for group, names in DISCIPLINES.items():
        crews = [int(n[1]) for n in names]
        exponents[group] = {
            "events": list(names),
            "predicted": crew_size_exponent(crews, [by_event[n]["mean_surge_velocity"] for n in names]),
            "world_best": crew_size_exponent(crews, [by_event[n]["world_best_speed"] for n in names]),
            # from the listed winners' mean speeds, where every event of the group has some
            "winners": (crew_size_exponent(crews, [by_event[n]["winners_mean_speed"] for n in names])
                        if all(by_event[n]["winners_mean_speed"] for n in names) else None)}
    return {"hold": hold, "power_tolerance": POWER_TOLERANCE if hold == "power" else None,
            "drive": drive, "drive_tolerance": DRIVE_TOLERANCE if drive == "water" else None,
            "drag_scale": s, "fitted_on": fit_names, "overrides": [f"{k}={v}" for k, v in pairs],
            "fit_history": [{"drag_scale": a, "mean_log_speed_error": b} for a, b in history],
            "targets": {"men_speed_error": SPEED_TARGET, "ratio_error": RATIO_TARGET},
            "results_file": res["path"], "events": rows,
            "crew_size_exponents": exponents, "mcmahon_exponent": MCMAHON_EXPONENT,
            "wall_time": time.perf_counter() - wall}


def _class_force(event):
    """The athlete class's own fx_max (N per rower) of an event."""
    return load_athletes(event["athletes"])["athlete"]["fx_max"]


def _winners_cell(row):
    e = row.get("winners_ratio_error")
    return "-" if e is None else f"{100 * e:+.1f} % ({len(row['winners_ratio_regattas'])})"


def table(result):
    """The human-readable table of ``run``'s result."""
    def t(x):
        return "-" if x is None else f"{int(x // 60)}:{x % 60:05.2f}"

    def pc(x):
        return "-" if x is None else f"{100 * x:+.1f} %"
    def w(x, f):
        return "-" if x is None else format(x, f)
    held = result.get("hold", "force")
    water = result.get("drive") == "water"
    law = any(r.get("blade_law_fraction") is not None for r in result["events"])
    winners = any(r.get("winners_ratio_regattas") for r in result["events"])
    fit = (f"fitted on {', '.join(result['fitted_on'])} (mean log speed error "
           f"{result['fit_history'][-1]['mean_log_speed_error']:+.5f})" if result["fitted_on"] else "given")
    lines = [f"each athlete class holds its {'power' if held == 'power' else 'force'} per rower; "
             + ("drive times where the blades slip as the blade law says; " if water else "")
             + f"shared drag_scale {result['drag_scale']:.4f}, {fit}"
             + "".join(f"; --set {o}" for o in result.get("overrides", ())), "",
             f"{'event':6} {'boat file':16} {'athletes':18} {'fx_max N':>8} {'P W':>6} {'V_X m/s':>8} "
             f"{'2000 m':>8} {'WBT':>8} {'err WBT':>8} {'WCh 2025':>8} {'err WCh':>8} {'ratio err':>9} "
             + (f"{'winners':>13} " if winners else "")
             + f"{'slip':>7}" + (f" {'law':>7}" if law else "")
             + (f" {'drive s':>7} {'BioRow':>7}" if water else "")]
    for r in result["events"]:
        lines.append(f"{r['event']:6} {r['boat_file']:16} {r['athletes']:18} {w(r.get('fx_max'), '8.1f'):>8} "
                     f"{w(r.get('rower_power'), '6.1f'):>6} {r['mean_surge_velocity']:8.3f} "
                     f"{t(r['race_time_2000m']):>8} {t(r['world_best_time']):>8} {pc(r['speed_error']):>8} "
                     f"{t(r['championship_time']):>8} {pc(r['championship_speed_error']):>8} "
                     f"{pc(r['ratio_error']):>9} "
                     + (f"{_winners_cell(r):>13} " if winners else "")
                     + f"{pc(r.get('blade_slip_fraction')):>7}"
                     + (f" {pc(r.get('blade_law_fraction')):>7}" if law else "")
                     + (f" {w(r.get('drive_time'), '7.3f'):>7} "
                        f"{w(r.get('drive_time_measured'), '7.3f'):>7}" if water else ""))
    men = [r for r in result["events"] if r["speed_within_target"] is not None]
    others = [r for r in result["events"] if r["event"] != "M1x"]
    lines += ["", f"men within {100 * SPEED_TARGET:.0f} % of world best speed: "
                  f"{sum(r['speed_within_target'] for r in men)} of {len(men)}; speed ratio to M1x within "
                  f"{100 * RATIO_TARGET:.0f} % of the world bests': "
                  f"{sum(r['ratio_within_target'] for r in others)} of the {len(others)} other events"]
    if winners:
        paired = [r for r in others if r.get("winners_ratio_error") is not None]
        lines.append(f"speed ratio to M1x within {100 * RATIO_TARGET:.0f} % of the listed winners' (each "
                     f"event paired with the M1x at the same regatta, averaged over the regattas both have; "
                     f"winners: the ratio error and their number): "
                     f"{sum(abs(r['winners_ratio_error']) <= RATIO_TARGET for r in paired)} of {len(paired)}")
    if result.get("crew_size_exponents"):
        lines.append("speed ~ n^k with the crew size n, predicted / world bests / listed winners' means "
                     f"(McMahon 1971: k = 1/9 = {MCMAHON_EXPONENT:.3f}): " + ", ".join(
                         f"{g} {e['predicted']:.3f} / {e['world_best']:.3f} / "
                         + ("-" if e.get("winners") is None else f"{e['winners']:.3f}")
                         for g, e in result["crew_size_exponents"].items()))
    if water:
        gaps = [r["drive_time"] / r["drive_time_measured"] - 1.0 for r in result["events"]]
        lines.append(f"drive times the water asks for against the classes' measured ones: "
                     f"{pc(min(gaps))} to {pc(max(gaps))}")
    lines += [
              "slip: the share of the crew's input (handle and crew-motion power) that the blades' slip "
              "through the water takes; below zero the prescribed motion has the blades move forward "
              "while they push, which no real blade does"
              + ("; law: the share the quasi-steady blade law takes of the same blade forces"
                 if law else "")
              + ("; drive s: the drive time at which the two agree, BioRow: the class's measured "
                 "drive time" if water else ""),
              f"wall time {result['wall_time']:.0f} s"]
    return "\n".join(lines)
