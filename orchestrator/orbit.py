"""The reference engine's periodic steady state (model.md section 6): the orbit
search, or the plain transient (reference.simulate), as the scenario asks.

``simulate`` is what rowsim simulate and calibrate call: with
``simulation.averaging_strokes`` = 1 (the boat files' default) the periodic
orbit of the reference's stroke map (``reference_orbit``), guessed and
preconditioned by the batched engine (orchestrator/batch.py), otherwise the
plain method. It lives apart from reference.py because it needs both
engines, and the batched engine is built on the reference's coupling.
"""
from __future__ import annotations

import time as _time

import numpy as np

from . import periodic, reference
from .batch import BatchEngine
from .boat import Boat
from .reference import CoupledSystem


def simulate(boat: Boat, system: CoupledSystem | None = None, strokes=None, progress=None):
    """The periodic steady state: ``reference_orbit`` when the scenario's
    averaging_strokes is 1, otherwise (or for a fixed number of ``strokes``)
    the plain transient (reference.simulate). Returns a reference.Run; raises
    SimulationDiverged."""
    if strokes is None and periodic.uses_orbit(boat.scenario["simulation"]["averaging_strokes"]):
        return reference_orbit(boat, system, progress=progress)
    return reference.simulate(boat, system, strokes=strokes, progress=progress)


# the batched engine's steps a stroke for the reference's first guess and Jacobian
GUESS_STEPS_PER_STROKE = 30
# the batched orbit's Newton iteration stops once its map's residual is within
# this (m, rad, m/s, rad/s): the batched map at GUESS_STEPS_PER_STROKE differs
# from the reference's by 6e-5 (LW1x race case) and 1.3e-4 (M4-) at the
# batched orbit, so a guess within 1e-6 of the batched orbit starts the search
# as well as one within 1e-12 (the same reference strokes for both race
# cases), one batched Newton iteration (d + 1 strokes at once) sooner
GUESS_TOLERANCE = 1e-6


def reference_orbit(boat: Boat, system: CoupledSystem | None = None, progress=None):
    """The periodic orbit of the reference's stroke map, V_X and eta over one stroke.

    The map is one stroke of the adaptive integrator (pieces between the kinks, as in the
    plain method) from the catch state periodic.StrokeCoordinates.expand(z)
    at t = 0. First guess and Jacobian come from the batched engine
    (orchestrator/batch.py, GUESS_STEPS_PER_STROKE fixed steps): its own orbit
    by Newton's method (``BatchEngine.orbit_newton``), whose Jacobian J
    preconditions the search (periodic.anderson with P = (I - J)^-1): the
    batched map differs from this one by its step error only, so each
    reference stroke gains several digits. No stable batched orbit
    (periodic.stable: a crew without balance rolls over), no search.
    Converged (residual within periodic.TOLERANCE, no turn): a Run of the
    converged stroke, [t1, t2] = [0, T]. Otherwise (a capsize or a failed step inside the search, no
    convergence within periodic.MAX_EVALUATIONS strokes) the plain transient
    with the paper's 15-stroke window; its SimulationDiverged if that fails too.
    """
    sim = boat.scenario["simulation"]
    system = system or CoupledSystem(boat)
    start = _time.perf_counter()
    T = boat.period
    cuts = reference._stroke_cuts(boat)
    coords = periodic.StrokeCoordinates.for_boat(boat)
    engine = BatchEngine(boat.scenario, {}, steps_per_stroke=GUESS_STEPS_PER_STROKE)
    z0, J, residual = engine.orbit_newton(coords.reduce(engine.initial_state()), coords,
                                          tol=GUESS_TOLERANCE)
    count = [0]
    if not (residual[0] <= GUESS_TOLERANCE and np.all(np.isfinite(J)) and periodic.stable(J[0])):
        return _plain_fallback(boat, system, progress, count[0], None, start)
    P = np.linalg.inv(np.eye(coords.dimension) - J)
    last = {"segments": None, "steps": 0}

    def stroke_map(z, idx):
        y0 = coords.expand(z)[0]
        count[0] += 1
        try:
            segments, y1, steps = reference._integrate_stroke(system, y0, 0.0, cuts, sim)
        except reference.SimulationDiverged:
            last["segments"] = None
            return np.full((1, coords.dimension), np.nan), {"surge": np.array([np.nan]),
                                                           "turn": np.array([np.nan])}
        last["segments"] = segments
        last["steps"] += steps
        if progress:
            progress(count[0], (y1[0] - y0[0]) / T)
        return coords.reduce(y1[None]), {"surge": np.array([y1[0]]),
                                         "turn": coords.turn(y0[None], y1[None])}

    fp = periodic.anderson(stroke_map, z0, periodic.SCALE, periodic.TOLERANCE,
                           periodic.MAX_EVALUATIONS, periodic.MEMORY, precondition=P)
    ok = bool(fp.converged[0]) and abs(fp.info["turn"][0]) <= periodic.TOLERANCE * periodic.SCALE
    if not ok:
        return _plain_fallback(boat, system, progress, count[0], float(fp.residual[0]), start)
    run = reference.Run(stroke_speeds=[float(fp.info["surge"][0]) / T], segments=last["segments"],
                        t1=0.0, t2=T, steps=last["steps"], strokes=count[0], steady_state="orbit",
                        orbit_residual=float(fp.residual[0]))
    run.wall_time = _time.perf_counter() - start
    run.evaluations = system.evaluations
    return run


def _plain_fallback(boat, system, progress, strokes, residual, start):
    """The plain transient with the paper's window after a failed orbit search."""
    run = reference.simulate(boat, system, progress=progress,
                             averaging_strokes=periodic.PLAIN_AVERAGING_STROKES)
    run.strokes += strokes
    run.orbit_residual = residual if residual is not None and np.isfinite(residual) else None
    run.wall_time = _time.perf_counter() - start
    return run
