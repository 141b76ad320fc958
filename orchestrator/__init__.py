"""rowsim: multi-physics simulation of rowing boats and what changes make a crew faster.

The public API (rowsim.api; the ``rowsim`` command line is built on it):

- :func:`load_scenario` reads and validates a scenario file, with overrides;
- :func:`simulate` runs one boat to its periodic steady state and returns a
  :class:`SimulationResult` (metrics with SI units, time series as numpy
  arrays, a pandas DataFrame if pandas is installed);
- :func:`run_race` races a boat from rest over 2000 m following a race plan
  and returns a race.RaceResult (race time, splits, per-segment means);
- :func:`run_study` runs a polynomial-chaos sensitivity study and returns a
  :class:`StudyResult` (the summary and the fitted :class:`Expansion` per
  output);
- :func:`describe_force_curve` says what rowsim reads from a gate-force file
  (an EmPower export's intervals, a curve's arc and peak), before a crew
  file names it;
- :class:`RowsimError` is the base of every error rowsim raises on purpose,
  each carrying its ``exit_status`` (rowsim.errors);
- ``rowsim.paths`` knows where the shipped boat and study files are.

Names are imported on first use, so ``import rowsim.components`` (what an FMU
does) loads no solver, sampler or FMU library.

>>> import rowsim
>>> sorted(rowsim.__all__)[:4]
['Expansion', 'RowsimError', 'Scenario', 'SimulationResult']
"""
from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "load_scenario": "api", "simulate": "api", "run_study": "api", "run_race": "api",
    "validate": "api", "posture": "api",
    "Scenario": "api", "SimulationResult": "api", "StudyResult": "api",
    "load_crew": "api", "simulate_crew": "api", "seat_crew": "api", "lineup": "api",
    "describe_force_curve": "crew",
    "Expansion": "pce", "RowsimError": "errors",
}
__all__ = sorted(_EXPORTS) + ["paths"]


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    if name == "paths":
        return importlib.import_module(".paths", __name__)
    raise AttributeError(f"module 'rowsim' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
