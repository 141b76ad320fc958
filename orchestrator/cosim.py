"""The boat as a co-simulation: its SSP system description and its run.

``boat_system`` describes the five FMUs (orchestrator/fmu_build.py), their
connections (one per signal: per rower aggregate, per oarlock hand, ...) and
the scenario's values bound to each FMU's parameters, including the hull's
initial state (the hydrostatic equilibrium at the scenario's initial speed,
as the reference engine starts). ``export_ssp`` writes it as an .ssp archive;
``simulate`` runs an .ssp with orchestrator/master.py (the rowsim CLI first
exports the scenario's .ssp and runs that file, so what it runs is what
other tools get) stroke by stroke to the periodic steady state, then
averages over the same window as the reference engine.
"""
from __future__ import annotations

import os
import shutil
import tempfile
import time

import numpy as np

from rowsim.components.fmi.adapter import AXES, flatten
from rowsim.components.hull import rotation_matrix
from . import fmu_build, metrics, periodic, reference, ssp, steady
from .boat import Boat
from .errors import UsageError
from .master import Execution, TimeSeries, ssp_type

UNITS = ("Rowers", "Oars", "Hull", "Hydrodynamics", "Environment")   # Gauss-Seidel order
PAIRS = [a + b for a in AXES for b in AXES]
HULL_STATE = ["surge", "sway", "heave", "yaw", "pitch", "roll", "surge_velocity",
              "sway_velocity", "heave_velocity", "angular_velocity_x", "angular_velocity_y",
              "angular_velocity_z"]
DEFAULT_STEP = 0.01
# s, the longest macro step taken: a tenth of a second, a tenth of a drive (the
# co-simulation's error grows as the step squared: docs/cosimulation.md)
MAX_STEP = 0.1


def check_step(step):
    """``step`` (s) unless it is not a positive macro step of at most MAX_STEP
    (UsageError, exit 2); None stays None (the default step)."""
    import math
    if step is not None and not (isinstance(step, (int, float)) and not isinstance(step, bool)
                                 and math.isfinite(step) and 0.0 < step <= MAX_STEP):
        raise UsageError(f"--step must be a macro step above 0 and at most {MAX_STEP:g} s, got {step!r}")
    return step
OBSERVED = (["Hull." + n for n in HULL_STATE]
            + [f"Hull.velocity_boat_{a}" for a in AXES]
            + [f"Hull.angular_velocity_boat_{a}" for a in AXES]
            + [f"Oars.force_{a}" for a in AXES] + ["Hydrodynamics.resistance"])


def connections(n_oarlocks):
    """(start unit, start variable, end unit, end variable) of the boat."""
    c = [("Rowers", "crew_mass", "Hull", "crew_mass")]
    for name, axes in (("s", AXES), ("s1", AXES), ("s2", AXES), ("sxx", PAIRS),
                       ("sxv", PAIRS), ("sxa", AXES)):
        c += [("Rowers", f"{name}_{a}", "Hull", f"{name}_{a}") for a in axes]
    for k in range(1, n_oarlocks + 1):
        c += [("Rowers", f"hand_{k}_{a}", "Oars", f"hand_{k}_{a}") for a in AXES]
        c += [("Rowers", f"hand_velocity_{k}_{a}", "Oars", f"hand_velocity_{k}_{a}") for a in AXES]
    c.append(("Rowers", "hand_time", "Oars", "hand_time"))
    c += [("Oars", f"force_{a}", "Hull", f"oar_force_{a}") for a in AXES]
    c += [("Oars", f"moment_{a}", "Hull", f"oar_moment_{a}") for a in AXES]
    c += [("Hull", "roll", "Oars", "roll"), ("Hull", "roll_rate", "Oars", "roll_rate")]
    for n in ("surge", "sway", "heave", "yaw", "pitch", "roll"):
        c.append(("Hull", n, "Hydrodynamics", n))
    c += [("Hull", f"velocity_boat_{a}", "Hydrodynamics", f"velocity_boat_{a}") for a in AXES]
    c += [("Hull", f"angular_velocity_boat_{a}", "Hydrodynamics", f"angular_velocity_boat_{a}")
          for a in AXES]
    c += [("Hydrodynamics", f"water_force_{a}", "Hull", f"water_force_{a}") for a in AXES]
    c += [("Hydrodynamics", f"water_moment_{a}", "Hull", f"water_moment_{a}") for a in AXES]
    for m, cols in (("added_mass", 6), ("damping", 6), ("stiffness", 3)):
        c += [("Hydrodynamics", f"{m}_{i}{j}", "Hull", f"{m}_{i}{j}")
              for i in range(1, 7) for j in range(1, cols + 1)]
    c += [("Hydrodynamics", f"point_{n}", "Hull", f"point_{n}") for n in ("heave", "pitch", "roll")]
    c += [("Hydrodynamics", f"point_{n}_{a}", "Hull", f"point_{n}_{a}")
          for n in ("velocity", "angular_velocity") for a in AXES]
    # the fifth unit, the environment (model.md section 5.6): pose and velocity
    # in, the air load out to the hull's one more input
    for n in ("surge", "sway", "heave", "yaw", "pitch", "roll",
              "surge_velocity", "sway_velocity", "heave_velocity"):
        c.append(("Hull", n, "Environment", n))
    c += [("Environment", f"air_{q}_{a}", "Hull", f"air_{q}_{a}")
          for q in ("force", "moment") for a in AXES]
    return c


def parameter_values(boat: Boat, fmu_paths: dict) -> dict:
    """The boat's value of every parameter one of the FMUs declares, {name: (type, value)}.

    One set for the whole system: the FMUs name their parameters by the
    scenario's dotted keys, so a key several units share (technique.cadence)
    has one value. The hull's initial state (``initial.*``) is the hydrostatic
    equilibrium at the scenario's initial speed, as the reference engine starts.
    """
    from fmpy import read_model_description
    from rowsim.components.fmi import optional_parameters
    sc = boat.scenario
    given = flatten(sc)
    # elliptic sections and a cox: a boat file without them binds the values
    # that mean "absent" (components/fmi/optional_parameters.py), so every set is complete
    flat = optional_parameters.with_absent(given)
    if flat.get("hydrodynamics.coefficients"):
        # the file travels inside the SSP's Hydrodynamics FMU (export_ssp)
        flat["hydrodynamics.coefficients"] = os.path.basename(flat["hydrodynamics.coefficients"])
    y0 = reference.initial_state(boat, sc["simulation"]["initial_speed"])
    flat.update({f"initial.{n}": float(v) for n, v in zip(HULL_STATE, y0)})
    out = {}
    for unit in UNITS:
        md = read_model_description(fmu_paths[unit], validate=False)
        for v in md.modelVariables:
            if v.causality == "parameter" and v.name in flat:
                out.setdefault(v.name, (ssp_type(v), flat[v.name]))
    # a hull or cox value of the boat file that no FMU has (FMUs built before
    # they had it, e.g. in ROWSIM_FMU_DIR) would be dropped, and the FMUs would
    # run another boat
    missing = sorted(k for k in given if k.split(".")[0] in ("hull", "cox") and k not in out
                     and not (k == "hull.fullness" and "beam" in sc["hull"]))
    if missing:
        from .errors import ScenarioError
        where = getattr(sc, "path", None) or sc.get("boat", {}).get("name", "scenario")
        raise ScenarioError(where, missing[0],
                            "the co-simulation's FMUs have no such parameter (FMUs built by "
                            "an older rowsim: rebuild them with rowsim build-fmus)")
    return out


def boat_system(boat: Boat, fmu_paths: dict, step=DEFAULT_STEP,
                parameter_set=ssp.DEFAULT_SET) -> ssp.System:
    """The SSP System of a built boat whose FMUs are ``fmu_paths`` {unit: file}.

    Every component binds the boat's values as one SSP parameter set,
    resources/PARAMETER_SET.ssv (``parameter_values``); each unit takes the
    parameters it has.
    """
    from fmpy import read_model_description
    sc = boat.scenario
    values = parameter_values(boat, fmu_paths)
    n_oar = boat.oars.oarlock_position.shape[0]
    conns = connections(n_oar)
    comps = []
    for unit in UNITS:
        md = read_model_description(fmu_paths[unit], validate=False)
        var = {v.name: v for v in md.modelVariables}
        used = sorted({(n, "output") for su, n, _, _ in conns if su == unit}
                      | {(n, "input") for _, _, eu, n in conns if eu == unit})
        connectors = [ssp.Connector(n, kind, ssp_type(var[n]), var[n].unit) for n, kind in used]
        binding = ssp.ParameterBinding(f"resources/{parameter_set}.ssv", values, parameter_set)
        comps.append(ssp.Component(unit, f"resources/{os.path.basename(fmu_paths[unit])}",
                                   connectors, bindings=[binding]))
    s = sc["simulation"]
    period = boat.period
    system = ssp.System(
        sc["boat"]["name"], comps, [ssp.Connection(*k) for k in conns], 0.0,
        (s["max_strokes"] + periodic.plain_window(s["averaging_strokes"])) * period,
        annotations={"step_size": step_for(period, step), "stroke_period": period,
                     "drive_time": boat.drive_time,
                     "averaging_strokes": s["averaging_strokes"],
                     "steady_tolerance": s["steady_tolerance"], "max_strokes": s["max_strokes"],
                     "radii_of_gyration": " ".join(map(repr, sc["hull"]["radii_of_gyration"])),
                     "parameter_set": parameter_set})
    return system


def step_for(period, step):
    """The macro step nearest ``step`` that divides the stroke period evenly."""
    return period / max(int(round(period / step)), 1)


def fmi_versions(fmi=2):
    """{unit: FMI version} from ``fmi``: 2 or 3 for every unit, or {unit: version}
    (units it does not name are FMI 2.0)."""
    versions = dict(fmi) if isinstance(fmi, dict) else {u: fmi for u in UNITS}
    for u, v in versions.items():
        if u not in UNITS:
            raise ValueError(f"no unit named {u!r} (units: {', '.join(UNITS)})")
        fmu_build.unit_table(v)
    return {u: versions.get(u, 2) for u in UNITS}


def _is_fmu(path):
    """Whether ``path`` is a zip archive holding a modelDescription.xml."""
    import zipfile
    try:
        with zipfile.ZipFile(path) as z:
            return "modelDescription.xml" in z.namelist()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError):
        return False


def unit_fmus(boat: Boat, fmu_dir, tmp, fmi=2):
    """{unit: FMU file} of the boat's five units, each of its FMI version
    (``fmi``: see ``fmi_versions``): ``fmu_dir``'s if it has every unit of that
    version, else built into ``tmp``; the scenario's boundary-element coefficient
    file, if it names one, put into a copy of the Hydrodynamics FMU in ``tmp``."""
    versions = fmi_versions(fmi)
    paths = {}
    if fmu_dir is not None and not os.path.isdir(fmu_dir):
        raise UsageError(f"--fmus {fmu_dir}: no such folder (rowsim build-fmus --out {fmu_dir} writes one)")
    for v in sorted(set(versions.values())):
        units = [u for u in UNITS if versions[u] == v]
        if fmu_dir is None:
            paths.update(fmu_build.build_all(os.path.join(tmp, f"fmi{v}"), units, fmi=v))
            continue
        for u in units:
            p = os.path.join(fmu_dir, fmu_build.fmu_file_name(u, v))
            if not os.path.isfile(p):
                raise UsageError(f"--fmus {fmu_dir}: no {os.path.basename(p)} (rowsim build-fmus "
                                 f"{'--fmi 3 ' if v == 3 else ''}--out {fmu_dir} writes it)")
            if not _is_fmu(p):
                raise UsageError(f"--fmus {fmu_dir}: {os.path.basename(p)} is not an FMU (a zip archive "
                                 "with a modelDescription.xml)")
            paths[u] = p
    paths = {u: paths[u] for u in UNITS}
    coefficients = boat.scenario["hydrodynamics"].get("coefficients")
    if coefficients:
        os.makedirs(os.path.join(tmp, "bundled"), exist_ok=True)
        paths["Hydrodynamics"] = fmu_build.add_resource(
            paths["Hydrodynamics"], coefficients,
            os.path.join(tmp, "bundled", os.path.basename(paths["Hydrodynamics"])))
    return paths


def export_ssp(boat: Boat, out, fmu_dir=None, step=DEFAULT_STEP, variants=None, fmi=2):
    """Write the boat's .ssp archive (FMUs built afresh unless ``fmu_dir`` has them).

    ``fmi``: the units' FMI version, 2 (the default) or 3, or {unit: version}
    for a system that mixes them (e.g. ``{"Hull": 3}``).

    The scenario's values are the parameter set resources/default.ssv, bound
    by SystemStructure.ssd. ``variants`` {name: Boat} adds a named set per
    boat: resources/NAME.ssv and the variant NAME.ssd that binds it (same
    units and connections; its own stroke period and initial state).

    The scenario's boundary-element coefficient file, if it names one, goes
    into the archive's copy of the Hydrodynamics FMU (its resources folder),
    and the parameter binds its base name, so the .ssp is self-contained.
    """
    from .errors import UsageError
    variants = dict(variants or {})
    coefficients = boat.scenario["hydrodynamics"].get("coefficients")
    for name, v in variants.items():
        if name == ssp.DEFAULT_SET or not name or name + ".ssd" == ssp.SSD or "/" in name:
            raise UsageError(f"--variant: {name!r} cannot name a parameter set")
        if v.scenario["hydrodynamics"].get("coefficients") != coefficients:
            raise UsageError(f"--variant {name}: hydrodynamics.coefficients differs from the "
                             f"scenario's (the archive's Hydrodynamics FMU carries one file)")
    tmp = tempfile.mkdtemp(prefix="rowsim-fmus-")
    try:
        paths = unit_fmus(boat, fmu_dir, tmp, fmi)
        system = boat_system(boat, paths, step)
        others = {name: boat_system(v, paths, step, name) for name, v in variants.items()}
        ssp.write(out, system, {c.source: paths[c.name] for c in system.components}, others)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


MAX_STEPS_PER_STROKE = 100_000
# rowsim's settings in an SSP (org.rowsim.cosimulation): kind, lower bound
# (exclusive), upper bound (inclusive), as the scenario file bounds them
SETTINGS = {"stroke_period": (float, 0.0, 600.0), "averaging_strokes": (int, 0, 1000),
            "steady_tolerance": (float, 0.0, 1e6), "max_strokes": (int, 1, 10000),
            "step_size": (float, 0.0, 600.0), "drive_time": (float, 0.0, 600.0)}


def settings(annotations, ssp_path):
    """rowsim's settings of an SSP system, parsed and checked: InputError naming
    the archive and the annotation for one that is missing, not a number or out
    of range."""
    out = dict(annotations)
    for key, (kind, low, high) in SETTINGS.items():
        if key not in out:
            if key in ("step_size", "drive_time"):
                continue
            raise ssp.InputError(ssp_path, f"annotation {key}",
                                 "missing: not a rowsim boat system (run it with the generic master)")
        text = out[key]
        try:
            v = kind(text)
        except (TypeError, ValueError, OverflowError):
            raise ssp.InputError(ssp_path, f"annotation {key}",
                                 f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if not (np.isfinite(v) and low < v <= high):
            raise ssp.InputError(ssp_path, f"annotation {key}",
                                 f"must lie in ({low:g}, {high:g}], got {text!r}")
        out[key] = v
    try:
        radii = [float(x) for x in out.get("radii_of_gyration", "0 0 0").split()]
    except (AttributeError, ValueError):
        radii = []
    if len(radii) != 3 or not all(np.isfinite(radii)):
        raise ssp.InputError(ssp_path, "annotation radii_of_gyration",
                             f"expected three numbers, got {out.get('radii_of_gyration')!r}")
    out["radii_of_gyration"] = radii
    return out


def simulate(ssp_path, master="jacobi", step=None, strokes=None, progress=None, overrides=None,
             interpolation=None, parameter_set=None):
    """Run an .ssp stroke by stroke to the periodic steady state; returns the result dict.

    ``strokes`` forces a number of strokes (window: the last averaging_strokes,
    or all but the first when fewer). ``parameter_set``: a named set of the
    archive (its variant .ssd); None for SystemStructure.ssd.
    """
    system, folder = ssp.read(ssp_path, parameter_set)
    try:
        a = settings(system.annotations, ssp_path)
        T = a["stroke_period"]
        h = step_for(T, float(step if step is not None else a.get("step_size", DEFAULT_STEP)))
        per = int(round(T / h))
        if per > MAX_STEPS_PER_STROKE:
            raise ssp.InputError(ssp_path, "annotation step_size", f"{per} macro steps a stroke of "
                                 f"{T:g} s (at most {MAX_STEPS_PER_STROKE})")
        # the master cannot restart the FMUs from a given state (no orbit search):
        # the plain transient, with the paper's 15-stroke window for averaging_strokes = 1
        n_avg, tol = periodic.plain_window(a["averaging_strokes"]), a["steady_tolerance"]
        wall = time.perf_counter()
        overrides = dict(overrides or {})
        # crew and oar inputs across a step: 0 hold, 1 extrapolate (Jacobi),
        # 2 interpolate (Gauss-Seidel); see rowsim_hull_fmu.py
        if interpolation is not None:
            overrides.setdefault("Hull", {})["input_interpolation"] = interpolation
        # an archive with the Environment unit (rowsim's since model.md 5.6) also reports its drag
        observed = OBSERVED + (["Environment.air_force_x"]
                               if any(c.name == "Environment" for c in system.components) else [])
        # and rowsim's Hydrodynamics unit (since session 12) its resistance's wave
        # term, where the archive's unit declares it
        ex = Execution(system, folder, master, origin=ssp_path, overrides=overrides,
                       observed=observed, optional_observed=["Hydrodynamics.wave_resistance"])
        try:
            obs = TimeSeries(ex.observed)
            ex.observers.append(obs)
            ex.initialize()
            speeds, k, steady_at = [], 0, None
            limit = strokes if strokes is not None else a["max_strokes"] + n_avg
            while k < limit:
                x0 = ex.value("Hull.surge")
                for _ in range(per):
                    ex.step(h)
                speeds.append((ex.value("Hull.surge") - x0) / T)
                k += 1
                if progress:
                    progress(k, speeds[-1])
                if strokes is None and steady_at is None and steady.is_steady(speeds, tol):
                    steady_at = k
                    limit = k + n_avg
            if strokes is None and steady_at is None:
                raise reference.SimulationDiverged(k * T, f"no periodic steady state within "
                                                          f"{a['max_strokes']} strokes")
            order, substeps = ex.slaves["Hull"].get_values(["integrator_order", "substeps"])
            current = unit_current(ex)
            unit_times = ex.unit_times()
            physics = ex.read_local("physics_time")
            master_time = ex.master_time
            steps = ex.steps
        finally:
            ex.free()
        n_win = max(1, min(n_avg, k - 1)) if strokes is not None else n_avg
        radii = a["radii_of_gyration"]
        perf = sampled_performance(obs, k * per - n_win * per, k * per, h, radii, current)
        return {"boat": system.name, **perf, "t1": (k - n_win) * T, "t2": k * T,
                "stop_time": k * T, "step_size": h, "steps": steps, "engine": "cosim",
                "method": f"Runge-Kutta of order {order} in the hull FMU, {substeps} "
                          f"substep{'s' if substeps > 1 else ''} a macro step",
                "master": master, "strokes": k, "stroke_period": T,
                "drive_time": a.get("drive_time"),
                "unit_wall_time": unit_times, "unit_physics_time": physics,
                "master_wall_time": master_time,
                "wall_time": time.perf_counter() - wall}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def unit_current(ex):
    """The water's speed over the ground along the course (m/s) that the
    Environment unit of an initialised Execution was given, 0 when the
    archive has no such unit or its unit has no ``environment.current_speed``
    (a unit from before it, or another tool's)."""
    env = ex.slaves.get("Environment")
    if env is None or "environment.current_speed" not in env.variables:
        return 0.0
    return float(env.get_values(["environment.current_speed"])[0])


def sampled_performance(obs, i1, i2, h, radii, current_speed=0.0):
    """V_X, eta and the force balance from the communication points i1..i2 (model.md 6).

    V_X from the surge positions at t1 and t2 (exact mean, as the reference;
    through the water, the course speed adding ``current_speed``, m/s);
    eta from the samples of whole strokes [t1, t2), one per macro step.
    """
    d = obs.array()
    col = {n: i for i, n in enumerate(obs.names)}
    c = lambda n: d[i1:i2, col[n]]
    V_X = (d[i2, col["Hull.surge"]] - d[i1, col["Hull.surge"]]) / ((i2 - i1) * h)
    Gd = np.stack([c("Hull.surge_velocity"), c("Hull.sway_velocity"), c("Hull.heave_velocity")], 1)
    wb = np.stack([c(f"Hull.angular_velocity_boat_{a}") for a in AXES], 1)
    trans = np.sqrt(np.mean((Gd - Gd.mean(axis=0)) ** 2, axis=0))
    rot = np.sqrt(np.mean((np.asarray(radii) * wb) ** 2, axis=0))
    R = rotation_matrix(c("Hull.yaw"), c("Hull.pitch"), c("Hull.roll"))
    F = np.stack([c(f"Oars.force_{a}") for a in AXES], 1)
    thrust = np.einsum("nj,nj->n", R[:, 0, :], F)
    res = c("Hydrodynamics.resistance")
    waves = ({"mean_wave_resistance": float(np.mean(c("Hydrodynamics.wave_resistance") * R[:, 0, 0]))}
             if "Hydrodynamics.wave_resistance" in col else {})
    air = -c("Environment.air_force_x") if "Environment.air_force_x" in col else 0.0 * res
    u = c("Hull.velocity_boat_x")
    return {"mean_surge_velocity": float(V_X),
            "mean_course_speed": float(metrics.course_speed(V_X, current_speed)),
            "energy_ratio": float(V_X / (trans.sum() + rot.sum())),
            "race_time_2000m": float(metrics.race_time(V_X, current_speed)),
            "mean_blade_thrust": float(thrust.mean()),
            "mean_resistance": float(np.mean(res * R[:, 0, 0])),
            "mean_air_drag": float(np.mean(air)),
            **waves,
            "resistance_per_speed_squared": float(np.mean(res / u ** 2)),
            "rms_translational_velocity": trans.tolist(),
            "rms_rotational_velocity": rot.tolist()}
