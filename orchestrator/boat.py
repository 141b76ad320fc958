"""Build the four units of a boat from a validated scenario (model.md sections 2-5)."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from components import stroke
from components.anthropometry import DE_LEVA
from components.hull import Hull
from components.hull_shape import HullShape
from components.hydrodynamics import Hydrodynamics
from components.oars import Oars
from components.rowers import Rowers, Seat, Technique


@dataclass
class Boat:
    """The four units of one scenario, plus the values the solver needs."""
    scenario: dict
    hull: Hull
    rowers: Rowers
    oars: Oars
    hydrodynamics: Hydrodynamics
    period: float
    drive_time: float


def section_radius_for(length, fullness, stations, volume):
    """a0 whose strip-sum semicircle volume equals ``volume`` (m^3)."""
    unit = HullShape(length, 1.0, fullness, 0.0, 0.0, 1.0, stations)
    x, dx = unit.station_x()
    return float(np.sqrt(volume / np.sum(0.5 * np.pi * unit.station_radius(x) ** 2 * dx)))


def hull_shape(sc) -> HullShape:
    h, w = sc["hull"], sc["water"]
    a0 = section_radius_for(h["length"], h["fullness"], h["stations"],
                            h["design_displacement"] / w["density"])
    return HullShape(h["length"], a0, h["fullness"], h["centre_z"], h["midship_x"],
                     h["freeboard"], h["stations"])


def seat_values(sc, key):
    """Per-seat value of crew/technique ``key``, with [seat.N] overrides."""
    table = "crew" if key == "mass" else "technique"
    return [sc["seat"][str(n)].get(key, sc[table][key]) for n in range(1, len(sc["seat"]) + 1)]


def build(sc) -> Boat:
    deg = np.pi / 180.0
    rig, r, c, t = sc["boat"]["rig"], sc["rigging"], sc["crew"], sc["technique"]
    law = (t["drive_time_intercept"], t["drive_time_slope"])
    period = float(stroke.stroke_period(t["cadence"]))
    tau = float(stroke.drive_time(period, *law))
    r_h = r["inboard"] - r["hand_offset"]
    half_span = 0.5 * r["span"] if rig == "scull" else r["spread"]
    masses = seat_values(sc, "mass")
    fx = seat_values(sc, "fx_max")
    seats, positions, owner, share = [], [], [], []
    for n, m in enumerate(masses, start=1):
        s = sc["seat"][str(n)]
        sides = (1.0, -1.0) if rig == "scull" else ((1.0,) if s["side"] == "port" else (-1.0,))
        z_pin = r["seat_height"] + r["oarlock_height"]
        seats.append(Seat(mass=m, stature=c["stature"], oarlock_x=s["oarlock_x"], sides=sides,
                          oarlock_y=half_span, oarlock_z=z_pin, seat_z=r["seat_height"],
                          hip_height=c["hip_height"], stretcher_drop=r["stretcher_drop"],
                          hand_radius=r_h, sweep_hand_gap=r.get("sweep_hand_gap", 0.0)))
        for side in sides:
            positions.append((s["oarlock_x"], side * half_span, z_pin))
            owner.append(n - 1)
            share.append(1.0 / len(sides))
    technique = Technique(
        catch_angle=t["catch_angle"] * deg, slide=t["slide"],
        trunk_angle_catch=t["trunk_angle_catch"] * deg, trunk_angle_finish=t["trunk_angle_finish"] * deg,
        reach_catch=t["reach_catch"], reach_finish=t["reach_finish"],
        ankle_offset_catch=t["ankle_offset_catch"],
        legs=_window(t["legs"]), trunk=_window(t["trunk"]), arms=_window(t["arms"]))
    rowers = Rowers(seats, technique, DE_LEVA[c["sex"]], t["cadence"], law)
    n_oar = len(positions)
    oars = Oars(positions, [r["oar_length"]] * n_oar, [r_h] * n_oar, share, owner,
                fx, [t["fx_min"]] * len(masses), [t["fz_max"]] * len(masses),
                [t["fz_min"]] * len(masses), t["peak_fraction"], t["cadence"], law,
                balance=(c["balance_stiffness"], c["balance_damping"]))
    hd, w, fin = sc["hydrodynamics"], sc["water"], sc["hull"]["fin"]
    coefficients = None
    if "coefficients" in hd:         # resolved and checked against the hull by scenario.validate
        from . import hull_bem
        from .scenario import ScenarioError
        file = hd["coefficients"]
        data = hull_bem.read(file, file)
        boat_file = hull_bem.boat_file_of(data, file)
        coefficients = hull_bem.arrays(hull_bem.check(data, sc, file, boat_file))
        if not coefficients[0][0] <= 2.0 * np.pi / period <= coefficients[0][-1]:
            raise ScenarioError(boat_file, "technique.cadence",
                                f"cadence {t['cadence']:g} /min outside the cadences tabulated in "
                                f"{os.path.basename(file)} ({min(data['cadences']):g}.."
                                f"{max(data['cadences']):g} /min)")
    hydro = Hydrodynamics(
        hull_shape(sc), w["density"], w["gravity"], w["kinematic_viscosity"],
        hd["form_factor"], hd["reference_speed"], hd["shape_drag_coefficient"],
        hd["wave_drag_coefficient"], hd["drag_scale"], hd["heave_added_mass_coefficient"],
        hd["sway_added_mass_coefficient"], hd["sway_damping_coefficient"],
        frequency=2.0 * np.pi / period,
        fin=(fin["area"], fin["span"], fin["x"], fin["z"]), coefficients=coefficients)
    hull = Hull(sc["hull"]["mass"], sc["hull"]["radii_of_gyration"], w["gravity"])
    return Boat(sc, hull, rowers, oars, hydro, period, tau)


def _window(w):
    return ((w[0], w[1]), (w[2], w[3]))
