"""What a worker does with one chunk of a study's samples: simulate each to its
periodic steady state and return the outputs (model.md section 6).

``evaluate_chunk`` runs a chunk through the batched engine (orchestrator/batch.py),
``evaluate_chunk_fmu`` each sample through the four FMUs. Both take the
validated scenario, the dotted keys the inputs set and the inputs (n, k) in
physical units, and return (V_X in m/s, eta, failures): a sample that fails
(an unphysical input, a capsize, no steady state) has NaN outputs and its
reason in ``failures``. They are what the executors (study_executors,
dask_executor) send to their workers.
"""
from __future__ import annotations

import os

import numpy as np

from rowsim.components.stroke import stroke_period

from . import boat, scenario as scenario_mod
from .errors import NUMERICAL_ERRORS, numerical_failure
from .scenario import ScenarioError

# scenario values the batched engine takes as arrays over samples
BATCHABLE = ("technique.cadence", "technique.fx_max", "technique.fz_max", "technique.fx_min",
             "technique.fz_min", "crew.mass")


def unphysical(key, message):
    """A sample's failure: a value the scenario or a unit refuses."""
    return f"unphysical input: {key}: {message}"


def run_failure(exc):
    """A group's failure from what its run raised: a value the units refuse
    (ScenarioError) or values no boat has (errors.NUMERICAL_ERRORS)."""
    if isinstance(exc, ScenarioError):
        return unphysical(exc.key, exc.message)
    return str(numerical_failure(exc))


def _batchable(keys):
    return all(k in BATCHABLE or (k.startswith("seat.") and k.rsplit(".", 1)[1] in ("mass", "fx_max"))
               for k in keys)


def evaluate_chunk(scenario, keys, x, engine):
    """Run one chunk of samples (x: (n, len(keys)) physical inputs) in the batched engine.

    Values the engine takes as arrays run together; any other key runs each
    sample in a batch of one. Returns (V_X, eta, failures, fallback): fallback[i]
    is True where the sample's orbit search failed and it ran the plain
    transient (BatchEngine.run_orbit).
    """
    from .batch import BatchEngine
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    valid, failures = validate_samples(scenario, keys, x)
    v, eta = np.full(n, np.nan), np.full(n, np.nan)
    fallback = [False] * n
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        return v, eta, failures, fallback
    batchable = _batchable(keys)
    groups = [idx] if batchable else [np.array([i]) for i in idx]
    if engine.get("drive", "measured") == "water":
        return _evaluate_water(scenario, keys, x, engine, groups, v, eta, failures, fallback)
    for g in groups:
        try:
            sc_g, values = group_values(scenario, keys, x, g, batchable)
            r = BatchEngine(sc_g, values, steps_per_stroke=engine["steps_per_stroke"],
                            transient_strokes=engine["transient_strokes"], centre=engine.get("centre"),
                            spread=engine.get("spread")).run()
        except (ScenarioError, *NUMERICAL_ERRORS) as exc:      # these samples failed
            for gi in g:
                failures[gi] = run_failure(exc)
            continue
        v[g], eta[g] = r.mean_surge_velocity, r.energy_ratio
        for gi, f, fb in zip(g, r.failure, r.fallback):
            failures[gi], fallback[gi] = f, bool(fb)
    return v, eta, failures, fallback


def group_values(scenario, keys, x, g, batchable):
    """(scenario, {key: (n,) array}) for the samples ``g``: the keys the
    batched engine takes as arrays (BATCHABLE, a seat's mass and peak force)
    as arrays over the group; any other key (the rigging, a seat's position,
    the hull) in a group of one sample as that sample's scenario, with floats,
    as a single simulation has it."""
    if batchable:
        return scenario, {k: x[g, j] for j, k in enumerate(keys)}
    (i,) = g
    return scenario_mod.with_values(scenario, [(k, float(x[i, j])) for j, k in enumerate(keys)], "sample",
                                    check_coefficients=False), {}


def _evaluate_water(scenario, keys, x, engine, groups, v, eta, failures, fallback):
    """``evaluate_chunk`` with engine.drive "water": each group of samples at
    the drive times the water asks for (drive_time.batch_run)."""
    from . import drive_time
    batchable = _batchable(keys)
    for g in groups:
        try:
            sc_g, values = group_values(scenario, keys, x, g, batchable)
            r = drive_time.batch_run(sc_g, values, engine["steps_per_stroke"],
                                     transient_strokes=engine["transient_strokes"],
                                     centre=engine.get("centre"), spread=engine.get("spread"))
        except (ScenarioError, *NUMERICAL_ERRORS) as exc:      # these samples failed
            for gi in g:
                failures[gi] = run_failure(exc)
            continue
        v[g], eta[g] = r["mean_surge_velocity"], r["energy_ratio"]
        for gi, f in zip(g, r["failure"]):
            failures[gi] = f
    return v, eta, failures, fallback


def prepare(scenario, keys, engine):
    """Compute in this process what every chunk of ``evaluate_chunk`` shares: the
    orbit at the centre and its derivatives (BatchEngine.centre_guess, kept for
    the process). Pool workers forked afterwards inherit it instead of each
    computing it again (for the LW1x study about a third of a worker's time).
    Changes no result: a chunk that finds it computes the same thing (the
    centre depends on the scenario, the keys and the steps a stroke only). Any
    error (a sampled study file may hold anything) is left for the chunks to
    meet and record as they always have.
    """
    from . import periodic
    from .batch import BatchEngine, base_value
    if not periodic.uses_orbit(scenario["simulation"]["averaging_strokes"]):
        return
    if engine.get("drive", "measured") == "water":      # its engines vary the drive time too
        return
    centre = engine.get("centre") or {}
    try:
        values = {k: np.array([float(centre[k]) if k in centre else base_value(scenario, k)])
                  for k in keys}
        e = BatchEngine(scenario, values, steps_per_stroke=engine["steps_per_stroke"],
                        transient_strokes=engine["transient_strokes"], centre=engine.get("centre"),
                        spread=engine.get("spread"))
        e.centre_guess(periodic.StrokeCoordinates.for_boat(e.boat))
    except Exception:      # noqa: BLE001 (the chunks meet the same error and record it)
        pass


def prepare_beside(scenario, keys, engine, meanwhile):
    """``prepare`` in a forked child process while this one runs ``meanwhile()``,
    then the child's centre kept here as ``prepare`` would have kept it.

    The centre's strokes keep one core busy and the other free: a study
    imports its report's plotting modules then (study._prepare_report, 0.4 to
    0.6 s), which it otherwise did while both cores ran the chunks. The
    centre is the same arithmetic in either process (the same arrays, sent
    back through a pipe). Without fork, or when the child fails, ``prepare``
    runs here after ``meanwhile``; an error in ``meanwhile`` is ignored (what
    it prepares is done again when needed).
    """
    from . import batch
    from .parent_watch import child_result, fork_child
    child = fork_child(_prepare_in_child, scenario, keys, engine)
    try:
        meanwhile()
    except Exception:          # noqa: BLE001 (an optional head start)
        pass
    found = None
    if child is not None:
        found, _ = child_result(child)
    if found is None:
        prepare(scenario, keys, engine)
    else:
        batch._CENTRE_ORBITS.clear()
        batch._CENTRE_ORBITS.update(found)


def _prepare_in_child(pipe, scenario, keys, engine):
    from . import batch
    try:
        prepare(scenario, keys, engine)
        pipe.send(dict(batch._CENTRE_ORBITS))
    except BaseException:       # noqa: BLE001 (the parent computes it itself)
        pipe.send(None)
    finally:
        pipe.close()


def evaluate_chunk_fmu(scenario, keys, x, fmu_dir, step=None):
    """Run each sample of a chunk through the four FMUs (rowsim's master, Jacobi).

    For checking the batched engine and for studies in which another tool's
    FMU replaces a unit. Returns (V_X, eta, failures) like evaluate_chunk.
    """
    import tempfile
    from . import boat as boat_mod, cosim, reference
    from .master import StepFailed
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    valid, failures = validate_samples(scenario, keys, x)
    v, eta = np.full(n, np.nan), np.full(n, np.nan)
    for i in np.flatnonzero(valid):
        sc = scenario_mod.with_values(scenario, [(k, float(x[i, j])) for j, k in enumerate(keys)], "sample")
        with tempfile.TemporaryDirectory(prefix="rowsim-sample-") as tmp:
            path = os.path.join(tmp, "system.ssp")
            try:
                cosim.export_ssp(boat_mod.build(sc), path, fmu_dir=fmu_dir,
                                 step=step or cosim.DEFAULT_STEP)
                r = cosim.simulate(path, "jacobi", step)
                v[i], eta[i] = r["mean_surge_velocity"], r["energy_ratio"]
            except (reference.SimulationDiverged, StepFailed) as exc:
                failures[i] = str(exc)
    return v, eta, failures


def validate_samples(scenario, keys, x):
    """Per-sample scenario validation (a sample may fall outside the physical range).

    Returns (valid (n,) bool, failures: None or "unphysical input: KEY: why").

    The last check, of the hull coefficient file (scenario._check_coefficients),
    reads only the file and the hull and water values it was computed for: when
    no input sets one of those (nor the file), it has one outcome for every
    sample, so it runs on the first sample that passes the other checks and
    that outcome stands for the rest (a third of the validation's time).
    """
    failures = [None] * x.shape[0]
    valid = np.ones(x.shape[0], dtype=bool)
    shared = not any(k.split(".", 1)[0] in COEFFICIENT_TABLES for k in keys)
    outcome = None                      # the shared check: None not run yet, True passed, or its error
    for s in range(x.shape[0]):
        values = [(k, float(x[s, j])) for j, k in enumerate(keys)]
        try:
            if shared and outcome is not None:
                scenario_mod.with_values(scenario, values, "sample", check_coefficients=False)
                if outcome is not True:
                    raise outcome
            else:
                try:
                    scenario_mod.with_values(scenario, values, "sample")
                    outcome = True
                except ScenarioError as exc:
                    if exc.key == scenario_mod.COEFFICIENT_KEY:
                        outcome = exc
                    raise
        except ScenarioError as exc:
            failures[s] = unphysical(exc.key, exc.message)
            valid[s] = False
    _check_cadence_table(scenario, keys, x, valid, failures)
    return valid, failures


def _check_cadence_table(scenario, keys, x, valid, failures):
    """Samples whose cadence lies outside the hull coefficient file's table
    fail alone (boat.hull_coefficients refuses the whole batch otherwise)."""
    file = scenario["hydrodynamics"].get("coefficients")
    if not file or "technique.cadence" not in keys:
        return
    data = scenario_mod.read_coefficients(file, file)
    cadence = x[:, keys.index("technique.cadence")]
    ok = np.flatnonzero(valid)                # a valid sample's cadence is positive (the schema)
    for s in ok[boat.outside_table(data, stroke_period(cadence[ok]))]:
        valid[s] = False
        failures[s] = unphysical("technique.cadence", boat.table_refusal(data, file, f"{cadence[s]:g}"))


# the tables whose values the hull coefficient file's check reads
# (components/hull_coefficients.RECORD_KEYS) or that name the file
COEFFICIENT_TABLES = ("hull", "water", "hydrodynamics")
