"""Build the four units of a boat from a validated scenario (model.md sections 2-5).

The construction itself lives in components/build.py, shared with the FMU
adapters (components/fmi/), so both engines build identical units.
"""
from __future__ import annotations

from dataclasses import dataclass

from components import build as _build
from components.build import hull_shape, section_radius_for, seat_values  # noqa: F401 (re-exported)
from components.hull import Hull
from components.hydrodynamics import Hydrodynamics
from components.oars import Oars
from components.rowers import Rowers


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


def build(sc) -> Boat:
    period, tau = _build.period_and_drive_time(sc)
    return Boat(sc, _build.build_hull(sc), _build.build_rowers(sc), _build.build_oars(sc),
                _build.build_hydrodynamics(sc), period, tau)
