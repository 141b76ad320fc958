"""Build the four units (and the environment) of a boat from a validated scenario (model.md sections 2-5).

The construction itself lives in components/build.py, shared with the FMU
adapters (components/fmi/), so both engines build identical units.
"""
from __future__ import annotations

import copy
import os
from dataclasses import dataclass

import numpy as np

from rowsim.components import build as _build
from rowsim.components import hull_coefficients as hull_coefficients_file
from rowsim.components.build import hull_shape, section_radius_for, seat_values  # noqa: F401 (re-exported)
from rowsim.components.environment import Environment
from rowsim.components.hull import Hull
from rowsim.components.hydrodynamics import Hydrodynamics
from rowsim.components.oars import Oars
from rowsim.components.rowers import Rowers

from . import scenario
from .errors import NUMERICAL_ERRORS, ScenarioError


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
    environment: Environment | None = None     # air drag (model.md section 5.6); None: none


def build(sc) -> Boat:
    period, tau = _build.period_and_drive_time(sc)
    return Boat(sc, _build.build_hull(sc), _build.build_rowers(sc), _build.build_oars(sc),
                _build.build_hydrodynamics(sc, hull_coefficients(sc, period)), period, tau,
                _build.build_environment(sc))


def hull_coefficients(sc, period):
    """The boundary-element coefficients named by hydrodynamics.coefficients, checked.

    The file's path was resolved, and the file read and checked against the
    scenario, by scenario.validate; here the parse is reused (not read again)
    and checked once more, for a scenario changed after its validation; a
    stroke frequency outside its table is refused. None without the key
    (strip estimates).
    """
    hd, t = sc["hydrodynamics"], sc["technique"]
    if "coefficients" not in hd:
        return None
    file = hd["coefficients"]
    data = scenario.read_coefficients(file, file)
    boat_file = hull_coefficients_file.boat_file_of(data, file)
    coefficients = hull_coefficients_file.arrays(scenario.check_coefficients(data, sc, file, boat_file))
    if np.any(outside_table(data, period)):
        raise ScenarioError(boat_file, "technique.cadence",
                            table_refusal(data, file, f"{np.min(t['cadence']):g}..{np.max(t['cadence']):g}"))
    return coefficients


def outside_table(data, period):
    """True where a stroke of ``period`` (s; a float or a study's array) has its
    frequency 2 pi / T outside the frequencies the coefficient file ``data``
    tabulates (the radiation coefficients are interpolated, never extrapolated)."""
    f = data["frequencies"]
    w = 2.0 * np.pi / np.asarray(period, dtype=float)
    return (w < f[0]) | (w > f[-1])


def table_refusal(data, file, cadence):
    """What is said of a cadence (its text, /min) outside the table of ``file``."""
    return (f"cadence {cadence} /min outside the cadences tabulated in {os.path.basename(file)} "
            f"({min(data['cadences']):g}..{max(data['cadences']):g} /min)")


def build_checked(data, path):
    """``build`` of a validated scenario dict (a copy of it), with every
    rower's reach of the oar handle through the whole stroke checked;
    ScenarioError naming ``path`` (and ``technique`` for the reach) where the
    units cannot be built from these values."""
    try:
        b = build(copy.deepcopy(dict(data)))
    except NUMERICAL_ERRORS as exc:   # values the schema accepts but no unit can be built from
        raise ScenarioError(path, None, f"the boat's units cannot be built from these "
                                        f"values ({type(exc).__name__}: {exc})") from None
    try:
        b.rowers.check_reach()
    except ValueError as exc:
        raise ScenarioError(path, "technique", str(exc)) from None
    return b
