"""Scenario files: load, validate, override and build the four units.

A scenario is a TOML file (studies/*.toml). Every key is checked against
SCHEMA: unknown, missing, mistyped and unphysical values raise ScenarioError
naming the file and the dotted key, before anything runs.
"""
from __future__ import annotations

import copy
import math
import os
import reprlib
import tomllib
from dataclasses import dataclass

import numpy as np

from rowsim.components import environment, hull_coefficients, stroke
from rowsim.components.hydrodynamics import WAVE_RESISTANCE

from .errors import ScenarioError  # noqa: F401 (raised here, and importable from here)


@dataclass(frozen=True)
class Field:
    kind: str                  # float, int, str, list3, window, choice
    required: bool = True
    low: float | None = None   # exclusive lower bound
    high: float | None = None  # exclusive upper bound
    choices: tuple = ()
    allow_equal_low: bool = False
    allow_equal_high: bool = False
    message: str | None = None  # said of any refused value instead ("{value}": the value, shown)


F = Field
POS = dict(low=0.0)
# a rower's mass (kg; crew files take 20 to 250) and a peak oarlock force (N;
# measured peaks are below 2000 N): ceilings far above any crew's
ROWER_MASS = dict(low=20.0, high=300.0, allow_equal_low=True, allow_equal_high=True)
PEAK_FORCE = dict(low=0.0, high=20000.0, allow_equal_high=True)
# N, one oarlock's peak force at most (crew files give one oarlock's: a
# sculler's seat rows at twice it, orchestrator/crew.py)
MAX_GATE_FORCE = PEAK_FORCE["high"] / 2.0
# N, the vertical oarlock force's peak and recovery values either way (measured
# peaks are about 100 N): a ceiling as the horizontal force's
VERTICAL_FORCE = dict(low=-PEAK_FORCE["high"], high=PEAK_FORCE["high"], allow_equal_low=True,
                      allow_equal_high=True)
FRACTION = dict(low=0.0, high=1.0)

SCHEMA = {
    "boat": {"name": F("str"), "rig": F("choice", choices=("scull", "sweep"))},
    "hull": {
        # ceilings of the plainly physical keys far above any boat's (an eight:
        # 96 kg, 17 m, 887 kg), so that a slip of the keyboard is refused (exit 2)
        # rather than rowed
        "mass": F("float", high=1000.0, allow_equal_high=True, **POS),
        "radii_of_gyration": F("list3", **POS),
        "length": F("float", high=40.0, allow_equal_high=True, **POS),
        "design_displacement": F("float", high=10000.0, allow_equal_high=True, **POS),   # kg
        # the sections: circles of fullness p sized to the displacement, or (beam and
        # draft, m, of a real shell at its design displacement) half-ellipses whose
        # fullness follows (components/build.py hull_shape)
        "fullness": F("float", required=False, **POS),
        "beam": F("float", required=False, **POS), "draft": F("float", required=False, **POS),
        "centre_z": F("float"), "midship_x": F("float"),
        "freeboard": F("float", **POS),
        "stations": F("int", low=9, high=2000, allow_equal_high=True),   # ceilings: memory and time
        "fin": {"area": F("float", low=0.0, high=1.0, allow_equal_low=True), "span": F("float", **POS),
                "x": F("float", high=0.0), "z": F("float"),
                "steering_stiffness": F("float", low=0.0, allow_equal_low=True),
                "steering_damping": F("float", low=0.0, allow_equal_low=True)},
    },
    # kinematic_viscosity: when left out (the boat files), the ITTC value at
    # environment.water_temperature (components/environment.py, model.md section 5.6)
    "water": {"density": F("float", high=2000.0, **POS),
              "kinematic_viscosity": F("float", required=False, high=1e-3, **POS),
              "gravity": F("float", high=100.0, **POS)},
    # the weather and the air drag (components/environment.py, model.md section
    # 5.6); every key optional (defaults environment.DEFAULTS: still air, 20 C)
    "environment": {
        "wind_speed": F("float", required=False, low=0.0, high=40.0, allow_equal_low=True),
        "wind_direction": F("float", required=False, low=-360.0, high=360.0,
                            allow_equal_low=True, allow_equal_high=True),
        "air_temperature": F("float", required=False, low=-40.0, high=60.0,
                             allow_equal_low=True, allow_equal_high=True),
        # the ITTC fresh-water table's range
        "water_temperature": F("float", required=False, low=0.0, high=40.0,
                               allow_equal_low=True, allow_equal_high=True),
        # ceilings far above any boat's (0.46 and 0.09 m^2 in the boat files)
        "crew_drag_area": F("float", required=False, low=0.0, high=5.0, allow_equal_low=True),
        # each rower behind the first, as a fraction of a lone rower's drag area
        "trailing_drag_fraction": F("float", required=False, low=0.0, high=1.0,
                                    allow_equal_low=True, allow_equal_high=True),
        "hull_drag_area": F("float", required=False, low=0.0, high=5.0, allow_equal_low=True),
        "air_centre_height": F("float", required=False, low=-5.0, high=5.0),
        # the water over the ground along the course, + towards the finish
        # (m/s; the fastest rowed rivers run at 1-2 m/s)
        "current_speed": F("float", required=False, low=-3.0, high=3.0,
                           allow_equal_low=True, allow_equal_high=True),
    },
    "hydrodynamics": {
        "form_factor": F("float", low=0.0, high=10.0, allow_equal_low=True),
        # C_F frozen at this speed's Reynolds number; absent: at the instantaneous speed
        "reference_speed": F("float", required=False, **POS),
        "shape_drag_coefficient": F("float", low=0.0, allow_equal_low=True),
        "wave_drag_coefficient": F("float", low=0.0, allow_equal_low=True),
        # the wave term: C_dw on the waterplane area (the paper's form), or
        # Michell's integral of the hull's own shape (components/wave_resistance.py)
        "wave_resistance": F("choice", required=False, choices=WAVE_RESISTANCE),
        "drag_scale": F("float", high=100.0, **POS),
        "heave_added_mass_coefficient": F("float", low=0.0, high=100.0, allow_equal_low=True),
        "sway_added_mass_coefficient": F("float", low=0.0, high=100.0, allow_equal_low=True),
        "sway_damping_coefficient": F("float", low=0.0, allow_equal_low=True),
        "coefficients": F("str", required=False),
    },
    "rigging": {
        # ceilings far above any rig's (a sweep oar: 3.8 m; a scull's span: 1.6 m)
        "oar_length": F("float", high=10.0, **POS), "inboard": F("float", high=5.0, **POS),
        "hand_offset": F("float", low=0.0, high=1.0, allow_equal_low=True),
        "span": F("float", required=False, high=5.0, **POS),
        "spread": F("float", required=False, high=5.0, **POS),
        "sweep_hand_gap": F("float", required=False, **POS),
        # the blade (optional, area and force coefficient both or neither): projected
        # area (m^2) and the drag amplitude of the quasi-steady blade law
        # (components/oars.py); with the lift amplitude too the law is Atkinson's
        # whole sine fit in the blade's own flow, without it the fit at normal flow
        "blade_area": F("float", required=False, low=0.0, high=1.0),
        "blade_force_coefficient": F("float", required=False, low=0.0, high=10.0),
        "blade_lift_coefficient": F("float", required=False, low=0.0, high=10.0,
                                    allow_equal_low=True),
        "oarlock_height": F("float"), "seat_height": F("float"), "stretcher_drop": F("float"),
    },
    "seat": {"*": {"oarlock_x": F("float"),
                   "side": F("choice", required=False, choices=("port", "starboard")),
                   "mass": F("float", required=False, **ROWER_MASS),
                   "fx_max": F("float", required=False, **PEAK_FORCE),
                   # one rower's own body and arc (orchestrator/crew.py sets them
                   # from a crew file): stature m, catch and finish oar angles deg
                   "stature": F("float", required=False, **POS),
                   "catch_angle": F("float", required=False, low=-89.0, high=0.0),
                   "finish_angle": F("float", required=False, low=0.0, high=89.0)}},
    # a cox: a passive mass seated in the stern facing the bow (optional table)
    "cox": {"mass": F("float", **POS), "x": F("float"), "z": F("float")},
    "crew": {"mass": F("float", **ROWER_MASS), "stature": F("float", high=3.0, **POS),
             "hip_height": F("float"), "sex": F("choice", choices=("female", "male")),
             "balance_stiffness": F("float", low=0.0, allow_equal_low=True),
             "balance_damping": F("float", low=0.0, allow_equal_low=True)},
    "technique": {
        "cadence": F("float", high=120.0, allow_equal_high=True, **POS),
        "fx_max": F("float", **PEAK_FORCE), "fx_min": F("float", high=0.0, allow_equal_high=True),
        "fz_max": F("float", **VERTICAL_FORCE), "fz_min": F("float", **VERTICAL_FORCE),
        "peak_fraction": F("float", low=0.35, high=0.65),
        # the prescribed horizontal force along the boat's x axis (the paper's
        # reading, the default) or normal to the oar shaft (components/oars.py)
        "force_direction": F("choice", required=False, choices=("boat-x", "shaft-normal")),
        "drive_time_intercept": F("float", low=0.0, allow_equal_low=True),
        "drive_time_slope": F("float", low=0.0, allow_equal_low=True),
        # s per stroke/min, c_rate of tau_a = c0 + c1 T + c_rate r (components/stroke.py);
        # 0 when absent (the period-linear law)
        "drive_time_rate_slope": F("float", required=False, low=-0.1, high=0.1),
        "catch_angle": F("float", low=-89.0, high=0.0), "slide": F("float", **POS),
        "trunk_angle_catch": F("float", low=-80.0, high=80.0),
        "trunk_angle_finish": F("float", low=-80.0, high=80.0),
        "reach_catch": F("float", **POS), "reach_finish": F("float", **POS),
        # the arms: "reach" (reach_catch .. reach_finish ahead of the shoulders, the
        # default) or "straight" (straight at the catch; components/rowers.py)
        "arm_law": F("choice", required=False, choices=("reach", "straight")),
        "ankle_offset_catch": F("float"),
        "legs": F("window"), "trunk": F("window"), "arms": F("window"),
    },
    "simulation": {
        "initial_speed": F("float", low=0.0, high=20.0, allow_equal_low=True),
        "steady_tolerance": F("float", high=100.0, allow_equal_high=True, **POS),   # m/s
        "max_strokes": F("int", low=2, high=10000, allow_equal_high=True),
        "averaging_strokes": F("int", low=0, high=1000, allow_equal_high=True),
        "method": F("choice", choices=("RK45", "DOP853")), "rtol": F("float", high=0.1, **POS),
        "atol": F("float", high=1.0, **POS),
        # Hz of the written time series: at least one sample a second, at most 1 kHz
        "output_rate": F("float", low=1.0, high=1000.0, allow_equal_low=True, allow_equal_high=True),
    },
}


OPTIONAL_TABLES = {"cox"}
# m, the least distance between two seats' oarlocks: a rower's slide and body
# need it (the seats of real shells are about 1.2 to 1.5 m apart)
MIN_SEAT_GAP = 0.6

_SHOW = reprlib.Repr()
_SHOW.maxlevel, _SHOW.maxstring, _SHOW.maxother, _SHOW.maxlist, _SHOW.maxdict = 2, 40, 40, 4, 3
_SHOW.maxlong = 30


def shown(value):
    """``repr(value)`` cut short for an error message: one line, at most about 60
    characters, however large or deeply nested the value is."""
    return _SHOW.repr(value)


def real_number(x):
    """``float(x)`` for a finite real number of a file (a TOML int or float, not
    a bool; TOML integers are unbounded, so one beyond a float's range counts
    as not finite); None for anything else."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    try:
        v = float(x)
    except OverflowError:
        return None
    return v if math.isfinite(v) else None


def read_toml(path):
    """The parsed TOML file; a missing, unreadable or malformed one raises ScenarioError."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(path, None, "no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, None, f"not valid TOML ({exc})") from None
    except UnicodeDecodeError as exc:       # TOML is UTF-8; tomllib decodes before it parses
        raise ScenarioError(path, None, f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} "
                                        f"at offset {exc.start}), so not a TOML file") from None
    except RecursionError:                 # tomllib parses nested arrays and tables recursively
        raise ScenarioError(path, None, "not valid TOML (arrays or tables nested too deeply)") from None
    except (OSError, ValueError) as exc:  # ValueError: a path with a NUL byte
        raise ScenarioError(path, None, f"cannot read ({getattr(exc, 'strerror', None) or exc})") from None


def load(path, check_coefficients=True):
    """Read and validate a scenario file; returns the nested dict.

    check_coefficients=False skips the hull coefficient file's check (for
    ``rowsim hull``, which regenerates it)."""
    data = read_toml(path)
    env, water = data.get("environment"), data.get("water")
    if (isinstance(env, dict) and isinstance(water, dict) and "water_temperature" in env
            and "kinematic_viscosity" in water):
        raise ScenarioError(path, "water.kinematic_viscosity",
                            "give either water.kinematic_viscosity or environment.water_temperature "
                            "(the viscosity is derived from the temperature)")
    validate(data, path, check_coefficients)
    return data


def _spec_for(parts):
    """The Field (or table dict) for a dotted key's parts, or None."""
    node = SCHEMA
    for p in parts:
        if not isinstance(node, dict):
            return None
        node = node.get(p, node.get("*") if "*" in node and p.isdigit() else None)
        if node is None:
            return None
    return node


def apply_override(data, key, text, path):
    """Set dotted ``key`` to the TOML value ``text`` (a bare word is a string)."""
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        value = text
    set_value(data, key, value, path)


def set_value(data, key, value, path):
    """Set dotted ``key`` to the Python ``value`` (checked later, by ``validate``).

    Refuses a key that names no scenario value and a seat the boat has not."""
    parts = key.split(".")
    spec = _spec_for(parts)
    if not isinstance(spec, Field):
        raise ScenarioError(path, key, "--set names no scenario value")
    seats = data.get("seat")
    if parts[0] == "seat" and isinstance(seats, dict) and parts[1] not in seats:
        raise ScenarioError(path, key, f"the boat has no seat {parts[1]} (its seats: "
                                       f"{', '.join(sorted(seats, key=lambda s: (len(s), s))) or 'none'})")
    node = data
    for i, p in enumerate(parts[:-1]):
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ScenarioError(path, ".".join(parts[:i + 1]), f"expected a table, got {shown(node)}")
    node[parts[-1]] = value


def _copy_tree(x):
    """A copy of a TOML tree (tables, arrays, and immutable scalars), as
    copy.deepcopy gives it, at a tenth of its cost: anything else goes to
    copy.deepcopy."""
    if isinstance(x, dict):
        return {k: _copy_tree(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_copy_tree(v) for v in x]
    if x is None or isinstance(x, (str, int, float, bool)):
        return x
    return copy.deepcopy(x)


def split_override(item):
    """A ``--set`` item "key=value" as (key, TOML text), stripped; None if it
    has no "=" (not a string included)."""
    if not isinstance(item, str) or "=" not in item:
        return None
    key, text = item.split("=", 1)
    return key.strip(), text.strip()


def with_overrides(data, overrides, path, check_coefficients=True):
    """A validated copy of ``data`` with ``key=value`` overrides applied."""
    def pairs():            # in order: an item without "=" is refused where it stands
        for item in overrides:
            pair = split_override(item)
            if pair is None:
                raise ScenarioError(path, item, "--set needs key=value")
            yield pair
    return _with(data, pairs(), path, check_coefficients, apply_override)


def with_values(data, values, path, check_coefficients=True):
    """A validated copy of ``data`` with ``values`` set: {dotted key: Python
    value} or (key, value) pairs. What ``with_overrides`` gives for the same
    values written as TOML, without writing and parsing them (a study's
    samples: orchestrator/study_evaluation.py)."""
    pairs = values.items() if isinstance(values, dict) else values
    return _with(data, pairs, path, check_coefficients, set_value)


def _with(data, pairs, path, check_coefficients, setter):
    data = _copy_tree(data)
    keys = set()
    for key, value in pairs:
        setter(data, key, value, path)
        keys.add(key)
    if ("environment.water_temperature" in keys and "water.kinematic_viscosity" not in keys
            and "kinematic_viscosity" in data.get("water", {})):
        raise ScenarioError(path, "environment.water_temperature",
                            "the boat file gives water.kinematic_viscosity, which the water "
                            "temperature would not change; leave it out to derive it from the temperature")
    validate(data, path, check_coefficients)
    return data


CREW_CURVES = "force_curves"   # a seated crew's measured curves (orchestrator/crew.py), no file key


def validate(data, path, check_coefficients=True):
    """Check and complete a scenario (``data``, in place; ScenarioError naming
    ``path`` and the key). A scenario with a crew seated in it
    (crew.crew_scenario) carries the crew's measured curves, CREW_CURVES, a
    list of (knots, coefficients) numpy arrays, and each seat's weight of
    curve c, ``curve_c`` in [0, 1]: checked here and set aside while the
    file's keys are (no file holds them: TOML gives no numpy arrays)."""
    extras = _crew_extras(data, path)
    try:
        return _validate(data, path, check_coefficients)
    finally:
        if extras is not None:
            curves, weights = extras
            data[CREW_CURVES] = curves
            for n, w in weights.items():
                data["seat"][n].update(w)


def _crew_extras(data, path):
    """(curves, {seat: {curve_c: weight}}) taken out of a crew-seated
    scenario, or None without CREW_CURVES."""
    if not isinstance(data, dict) or CREW_CURVES not in data:
        return None
    curves = data[CREW_CURVES]
    ok = isinstance(curves, (list, tuple)) and all(
        isinstance(c, (list, tuple)) and len(c) == 2 and all(isinstance(a, np.ndarray) for a in c)
        and c[0].ndim == 1 and c[0].size >= 2 and c[1].shape == (4, c[0].size - 1)
        and bool(np.all(np.isfinite(c[0]))) and bool(np.all(np.isfinite(c[1])))
        and bool(np.all(np.diff(c[0]) > 0.0)) for c in curves)
    if not ok:
        raise ScenarioError(path, CREW_CURVES, "not a key of scenario files: a seated crew's measured "
                                               "curves, (knots, coefficients) arrays")
    del data[CREW_CURVES]
    weights = {}
    seats = data.get("seat")
    for n, seat in (seats.items() if isinstance(seats, dict) else ()):
        if not isinstance(seat, dict):
            continue
        for c in range(len(curves)):
            k = f"curve_{c}"
            if k in seat:
                w = seat.pop(k)
                a = np.asarray(w, dtype=float)
                if not (a.size and np.all(np.isfinite(a)) and a.min() >= 0.0 and a.max() <= 1.0):
                    raise ScenarioError(path, f"seat.{n}.{k}", f"a curve's weight lies in [0, 1], got {w}")
                weights.setdefault(n, {})[k] = w
    return curves, weights


def _validate(data, path, check_coefficients=True):
    if isinstance(data, dict):
        data.setdefault("environment", {})         # an optional table: defaults below
    _check_table(data, SCHEMA, path, "")
    _fill_environment(data, path)
    data["technique"].setdefault("drive_time_rate_slope", 0.0)
    data["technique"].setdefault("arm_law", "reach")
    hd = data["hydrodynamics"]
    hd.setdefault("wave_resistance", "waterplane")
    if hd["wave_resistance"] == "michell" and hd["wave_drag_coefficient"] != 0.0:
        raise ScenarioError(path, "hydrodynamics.wave_drag_coefficient",
                            'must be 0 with hydrodynamics.wave_resistance = "michell" (Michell\'s '
                            'integral is the wave term; C_dw would count the waves twice)')
    if data["technique"]["arm_law"] == "straight" and data["boat"]["rig"] != "scull":
        # a sweep rower's two arms cannot both follow the straight-arm law: the outer
        # one straight overstretches the inner one with the oar near square
        raise ScenarioError(path, "technique.arm_law", '"straight" arms are for sculls; a sweep boat '
                                                       'takes "reach"')
    seats = data["seat"]
    names = sorted(seats, key=lambda s: int(s) if s.isdigit() else -1)
    if not names:
        raise ScenarioError(path, "seat", "no seat: a boat needs at least one ([seat.1])")
    if names != [str(i) for i in range(1, len(names) + 1)]:
        raise ScenarioError(path, "seat", "seats must be numbered 1, 2, ... from the bow")
    rig = data["boat"]["rig"]
    r = data["rigging"]
    for n in names:
        has_side = "side" in seats[n]
        if rig == "sweep" and not has_side:
            raise ScenarioError(path, f"seat.{n}.side", "missing key (a sweep seat needs its side)")
        if rig == "scull" and has_side:
            raise ScenarioError(path, f"seat.{n}.side", "unknown key for a sculling boat")
    h = data["hull"]
    if ("beam" in h) != ("draft" in h):
        raise ScenarioError(path, "hull.draft" if "beam" in h else "hull.beam",
                            "missing key (beam and draft go together)")
    if "beam" in h and "fullness" in h:
        raise ScenarioError(path, "hull.fullness", "give either fullness or beam and draft "
                                                   "(the fullness then follows from the displacement)")
    if "beam" not in h and "fullness" not in h:
        raise ScenarioError(path, "hull.fullness", "missing key (or give hull.beam and hull.draft)")
    if "beam" in h:
        from rowsim.components.build import fullness_for
        try:
            fullness_for(h["length"], h["beam"], h["draft"], h["stations"],
                         h["design_displacement"] / data["water"]["density"])
        except ValueError as exc:
            raise ScenarioError(path, "hull.design_displacement", str(exc)) from None
    need = "span" if rig == "scull" else "spread"
    if need not in r:
        raise ScenarioError(path, f"rigging.{need}", "missing key")
    if rig == "sweep" and "sweep_hand_gap" not in r:
        raise ScenarioError(path, "rigging.sweep_hand_gap", "missing key")
    if r["inboard"] >= r["oar_length"]:
        raise ScenarioError(path, "rigging.inboard",
                            f"inboard {r['inboard']} m must be shorter than the oar ({r['oar_length']} m)")
    for a, b in (("blade_area", "blade_force_coefficient"), ("blade_force_coefficient", "blade_area"),
                 ("blade_lift_coefficient", "blade_area")):
        if a in r and b not in r:
            raise ScenarioError(path, f"rigging.{b}", f"missing key (rigging.{a} is given: the blade "
                                "needs its area and force coefficient)")
    if r["hand_offset"] >= r["inboard"]:
        raise ScenarioError(path, "rigging.hand_offset", "the hand must lie between handle end and oarlock")
    half = h["length"] / 2.0
    xs = []
    for n in names:
        x = seats[n]["oarlock_x"]
        if not np.all(np.abs(np.asarray(x)) <= half):
            raise ScenarioError(path, f"seat.{n}.oarlock_x", f"{shown(x)} m lies off the hull "
                                                             f"({-half:g} .. {half:g} m from G)")
        xs.append((float(np.min(x)), float(np.max(x)), n))
    xs.sort()
    for (lo_a, hi_a, a), (lo_b, hi_b, b) in zip(xs, xs[1:]):
        if lo_b - hi_a < MIN_SEAT_GAP:
            raise ScenarioError(path, f"seat.{b}.oarlock_x", f"{lo_b - hi_a:.3g} m from seat {a}'s oarlock: "
                                                             f"two rowers need at least {MIN_SEAT_GAP:g} m")
    fin = h["fin"]
    if not np.all(np.asarray(fin["x"]) >= -half):
        raise ScenarioError(path, "hull.fin.x", f"{shown(fin['x'])} m lies off the hull (at least {-half:g} m)")
    if not np.all(np.asarray(fin["z"]) < 0.0):
        raise ScenarioError(path, "hull.fin.z", f"the fin hangs below G (z < 0), got {shown(fin['z'])}")
    t = data["technique"]
    period = float(stroke.stroke_period(t["cadence"]))
    tau = float(stroke.drive_time(period, t["drive_time_intercept"], t["drive_time_slope"],
                                  t["drive_time_rate_slope"]))
    if tau <= 0.0 or tau >= period:
        raise ScenarioError(path, "technique.cadence",
                            f"drive time {tau:.3f} s must lie between 0 and the stroke period {period:.3f} s")
    _check_coefficients(data, path, check_coefficients)     # last: the file check needs valid values


def _fill_environment(data, path):
    """The [environment] table completed with its defaults (so every engine and
    FMU sees the same keys)."""
    env = data["environment"]
    for k, v in environment.DEFAULTS.items():
        env.setdefault(k, v)


def _check_coefficients(data, path, check=True):
    """hydrodynamics.coefficients: the hull data file (``rowsim hull``), a path
    relative to the boat file. Resolved to an absolute path here (in ``data``, so
    the units' build and the FMU export find it), and refused when it was
    computed for other hull parameters than this scenario's."""
    hd = data["hydrodynamics"]
    if "coefficients" not in hd:
        return
    file = hd["coefficients"]
    if not os.path.isabs(file):
        file = os.path.join(os.path.dirname(os.path.abspath(str(path))), file)
    hd["coefficients"] = os.path.normpath(file)
    if check:
        check_coefficients(read_coefficients(file, path), data, file, path)


COEFFICIENT_KEY = "hydrodynamics.coefficients"
_COEFFICIENTS = {}      # (absolute path, mtime_ns, size) -> parsed coefficient file


def read_coefficients(file, boat_file):
    """The parsed hull coefficient file (components/hull_coefficients.py).

    Read once per version of the file: the parse is kept by (path,
    modification time, size), so validating a scenario, its overrides (a
    study validates every sample) and building its units read it once. A
    missing, unreadable or foreign file raises ScenarioError(boat_file,
    hydrodynamics.coefficients, ...).
    """
    try:
        st = os.stat(file)
        tag = (os.path.abspath(file), st.st_mtime_ns, st.st_size)
    except (OSError, ValueError):     # ValueError: a NUL byte in the name
        tag = None                    # hull_coefficients.read says what is wrong
    if tag is not None and tag in _COEFFICIENTS:
        return _COEFFICIENTS[tag]
    try:
        data = hull_coefficients.read(file, boat_file)
    except ValueError as exc:
        raise ScenarioError(boat_file, COEFFICIENT_KEY, str(exc)) from None
    if tag is not None:
        if len(_COEFFICIENTS) > 16:
            _COEFFICIENTS.clear()
        _COEFFICIENTS[tag] = data
    return data


def check_coefficients(data, sc, file, boat_file):
    """``data`` if it was computed for the hull of scenario ``sc``; ScenarioError otherwise."""
    try:
        return hull_coefficients.check(data, sc, file, boat_file)
    except ValueError as exc:
        raise ScenarioError(boat_file, COEFFICIENT_KEY, str(exc)) from None


def _check_table(table, schema, path, prefix):
    if not isinstance(table, dict):
        raise ScenarioError(path, prefix.rstrip("."), "expected a table")
    for key in table:
        if key not in schema and not ("*" in schema and key.isdigit()):
            raise ScenarioError(path, prefix + key, "unknown key")
    for key, spec in schema.items():
        if key == "*":
            for k in table:
                _check_table(table[k], spec, path, f"{prefix}{k}.")
            continue
        full = prefix + key
        if isinstance(spec, dict):
            if key not in table and prefix == "" and key in OPTIONAL_TABLES:
                continue
            if key not in table:
                raise ScenarioError(path, full, "missing table")
            _check_table(table[key], spec, path, full + ".")
            continue
        if key not in table:
            if spec.required:
                raise ScenarioError(path, full, "missing key")
            continue
        table[key] = _check_value(table[key], spec, path, full)


def _check_value(v, spec, path, key):
    """``v`` checked against Field ``spec`` (and converted: an int for a float is a
    float); a refused value raises ScenarioError(path, key, ...)."""
    if spec.message is None:
        return _checked_value(v, spec, path, key)
    try:
        return _checked_value(v, spec, path, key)
    except ScenarioError:
        raise ScenarioError(path, key, spec.message.format(value=shown(v))) from None


def _checked_value(v, spec, path, key):
    def number(x, integer=False):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or (integer and not isinstance(x, int)):
            raise ScenarioError(path, key, f"expected {'an integer' if integer else 'a number'}, got {shown(x)}")
        if isinstance(x, int) and abs(x) > 1e308:         # TOML integers are unbounded here
            raise ScenarioError(path, key, f"out of range, got {shown(x)}")
        if not math.isfinite(x):
            raise ScenarioError(path, key, f"must be finite, got {shown(x)}")
        lo_ok = spec.low is None or x > spec.low or (spec.allow_equal_low and x == spec.low)
        if not lo_ok:
            raise ScenarioError(path, key, f"must be {'>=' if spec.allow_equal_low else '>'} {spec.low}, got {shown(x)}")
        hi_ok = spec.high is None or x < spec.high or (spec.allow_equal_high and x == spec.high)
        if not hi_ok:
            raise ScenarioError(path, key, f"must be {'<=' if spec.allow_equal_high else '<'} {spec.high:g}, got {shown(x)}")
        return int(x) if integer else float(x)

    if spec.kind == "float":
        return number(v)
    if spec.kind == "int":
        return number(v, integer=True)
    if spec.kind == "str":
        if not isinstance(v, str):
            raise ScenarioError(path, key, f"expected a string, got {shown(v)}")
        return v
    if spec.kind == "choice":
        if v not in spec.choices:
            raise ScenarioError(path, key, f"must be one of {', '.join(spec.choices)}, got {shown(v)}")
        return v
    if spec.kind == "list3":
        if not isinstance(v, list) or len(v) != 3:
            raise ScenarioError(path, key, f"expected a list of 3 numbers, got {shown(v)}")
        return [number(x) for x in v]
    if spec.kind == "window":
        if not isinstance(v, list) or len(v) != 4:
            raise ScenarioError(path, key, f"expected [rise start, rise end, fall start, fall end], got {shown(v)}")
        w = [number(x) for x in v]
        if not (0.0 <= w[0] < w[1] <= 1.0 and 0.0 <= w[2] < w[3] <= 1.0):
            raise ScenarioError(path, key, "windows need 0 <= start < end <= 1")
        return w
    raise AssertionError(spec.kind)
