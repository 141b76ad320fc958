"""rowsim's Python API: load a scenario, simulate it, run a study.

The command line (``rowsim simulate``, ``rowsim study``) is built on these
functions and prints what they return; Python users call them directly.
Every function raises a :class:`rowsim.errors.RowsimError` on bad input or a
failed run (``exit_status`` 2 or 1), never prints, and writes files only
where it is asked to (``SimulationResult.write``, a study's folder).

Scenario values are overridden by their dotted TOML key, with ``__`` for the
dots in a keyword (``crew__mass=62`` sets ``crew.mass``, ``seat__2__fx_max``
sets ``seat.2.fx_max``), or by a mapping of dotted keys:

>>> import os, rowsim
>>> sc = rowsim.load_scenario(rowsim.paths.LW1X_RACE, crew__mass=62.0)
>>> sc["crew"]["mass"], sc["technique"]["cadence"], os.path.basename(sc.path)
(62.0, 30.0, 'lw1x_race.toml')
>>> rowsim.load_scenario(rowsim.paths.LW1X_RACE, crew__mass=-1.0)  # doctest: +ELLIPSIS
Traceback (most recent call last):
    ...
rowsim.errors.ScenarioError: .../lw1x_race.toml: crew.mass: ...

A simulation runs to the periodic steady state and averages over whole
strokes (model.md section 6); its metrics are attributes, with SI units in
``units``, and its time series numpy arrays:

>>> r = rowsim.simulate(sc)
>>> round(r.mean_surge_velocity, 2), r.units["mean_surge_velocity"]
(4.48, 'm/s')
>>> t, u = r.timeseries["time"], r.timeseries["surge_velocity"]
>>> bool(t[-1] <= r.t2 and u.shape == t.shape), r.timeseries_units["surge_velocity"]
(True, 'm/s')
"""
from __future__ import annotations

import copy
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from . import drive_time, scenario as _scenario
from .errors import NUMERICAL_ERRORS, ScenarioError, UsageError, check_headway, numerical_failure

ENGINES = ("reference", "cosim")

# units of the metrics a simulation reports (README, "One boat")
METRIC_UNITS = {
    "mean_surge_velocity": "m/s", "mean_course_speed": "m/s", "energy_ratio": "1", "race_time_2000m": "s",
    "t1": "s", "t2": "s", "stop_time": "s", "step_size": "s", "steps": "1",
    "strokes": "1", "stroke_period": "s", "drive_time": "s", "orbit_residual": "m, rad, m/s, rad/s",
    "mean_blade_thrust": "N", "mean_resistance": "N", "mean_wave_resistance": "N", "mean_air_drag": "N",
    "resistance_per_speed_squared": "N s^2/m^2",
    "rms_translational_velocity": "m/s", "rms_rotational_velocity": "m/s",
    "surge_velocity_min": "m/s", "surge_velocity_max": "m/s", "surge_velocity_rms": "m/s", "boat_velocity_efficiency": "1",
    "crew_com_travel": "m", "crew_com_speed_max": "m/s", "rower_power": "W",
    "wall_time": "s", "master_wall_time": "s",
    "steering_moment": "N m", "steps_per_stroke": "1", "order": "",
    "drive": "", "drive_iterations": "1", "drive_time_law": "s",
    "blade_slip_fraction": "1", "blade_law_fraction": "1",
}


class Scenario(dict):
    """A validated scenario: the nested dict of a scenario file and its ``path``.

    Values are in SI units, angles in degrees, as in the file (README,
    "Scenario files"); ``path`` is the file named in every error message
    and the folder that relative paths in it (the coefficient file) are
    resolved against.
    """

    def __init__(self, data, path):
        super().__init__(data)
        self.path = str(path)


def _dotted(overrides, keywords):
    """{dotted key: value} from a mapping of dotted keys and ``a__b`` keywords."""
    out = dict(overrides or {})
    for k, v in keywords.items():
        out[k.replace("__", ".")] = v
    return out


def _toml_literal(value):
    """A Python value as the TOML text ``scenario.apply_override`` parses."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_literal(v) for v in value) + "]"
    raise TypeError(f"cannot set a scenario value to a {type(value).__name__}")


def _override_texts(values):
    return [f"{k}={_toml_literal(v)}" for k, v in values.items()]


def load_scenario(path, overrides=None, **keyword_overrides) -> Scenario:
    """Read and validate a scenario file (TOML), with overrides applied.

    path: the scenario file; overrides: {dotted key: value}; keywords:
    ``section__key=value`` for the same. Raises ScenarioError (exit status
    2) naming the file and the key for a missing, unknown, mistyped or
    unphysical value, before anything runs.
    """
    path = str(path)
    data = _scenario.load(path)
    values = _dotted(overrides, keyword_overrides)
    if values:
        data = _scenario.with_overrides(data, _override_texts(values), path)
    return Scenario(data, path)


def _as_scenario(scenario_or_path, overrides):
    if isinstance(scenario_or_path, Scenario):
        if not overrides:
            return scenario_or_path
        return Scenario(_scenario.with_overrides(dict(scenario_or_path), _override_texts(overrides),
                                                 scenario_or_path.path), scenario_or_path.path)
    if isinstance(scenario_or_path, (str, os.PathLike)):
        return load_scenario(scenario_or_path, overrides)
    raise TypeError("simulate: give a scenario file's path or a Scenario from load_scenario")


def build_boat(scenario: Scenario):
    """The four units of a validated scenario (orchestrator.boat.Boat).

    Also checks that every rower can reach the oar handle through the whole
    stroke (ScenarioError on ``technique`` otherwise).
    """
    from . import boat as boat_mod
    return boat_mod.build_checked(scenario, scenario.path)


@dataclass
class SimulationResult:
    """One boat at its periodic steady state.

    ``metrics``: the numbers ``rowsim simulate --json`` prints (README, "One
    boat"), also readable as attributes (``result.mean_surge_velocity``)
    and by key; ``units``: their SI units. ``timeseries``: every state and
    unit output sampled at ``simulation.output_rate`` over the whole run,
    {name: (n,) numpy array}, with ``timeseries_units`` (reference engine
    only; the co-simulation records no time series and has ``None``).
    ``boat``, ``system`` and ``run`` are the units, the coupled system and
    the dense solution the numbers came from.
    """
    metrics: dict
    engine: str
    scenario: Scenario | None = None
    boat: object = None
    system: object = None
    run: object = None
    _series: tuple | None = field(default=None, repr=False)

    def __getattr__(self, name):
        metrics = self.__dict__.get("metrics", {})
        if name in metrics:
            return metrics[name]
        raise AttributeError(name)

    def __getitem__(self, key):
        return self.metrics[key]

    @property
    def units(self):
        return {k: METRIC_UNITS.get(k, "") for k in self.metrics}

    def _sampled(self):
        if self.run is None:
            return None
        if self._series is None:
            from . import output
            rate = self.boat.scenario["simulation"]["output_rate"]
            self._series = output.time_series(self.system, self.run, rate)
        return self._series

    @property
    def timeseries(self):
        s = self._sampled()
        return None if s is None else {n: s[2][:, i] for i, n in enumerate(s[0])}

    @property
    def timeseries_units(self):
        s = self._sampled()
        return None if s is None else dict(zip(s[0], s[1]))

    def to_dataframe(self):
        """The time series as a pandas DataFrame (units in ``df.attrs["units"]``).

        Needs pandas, which rowsim does not depend on.
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("SimulationResult.to_dataframe needs pandas "
                              "(pip install pandas); .timeseries has the same data as numpy arrays") from None
        s = self._sampled()
        if s is None:
            raise ValueError(f"the {self.engine} engine records no time series")
        df = pd.DataFrame(s[2], columns=s[0])
        df.attrs["units"] = dict(zip(s[0], s[1]))
        return df

    def write(self, out=None):
        """Write timeseries.csv and the PNG plots into folder ``out`` (default
        runs/NAME-TIME); written in a temporary folder and moved in whole.
        Returns the folder."""
        from . import output
        if self.run is None:
            raise ValueError(f"the {self.engine} engine records no time series to write")
        names, units, data = self._sampled()
        return output.write_outputs(out, self.boat, names, units, data,
                                    max(self.run.t2 - 5 * self.boat.period, 0.0))

    def summary(self, folder=None):
        """A few lines for a person: speed, 2000 m time, eta, window, force balance."""
        r = self.metrics
        m, s = divmod(r["race_time_2000m"], 60.0)
        course = r.get("mean_course_speed", r["mean_surge_velocity"])
        stream = (f" through the water, {course:.3f} m/s over the course (current "
                  f"{course - r['mean_surge_velocity']:+.2f} m/s)"
                  if course != r["mean_surge_velocity"] else "")
        lines = [f"{r['boat']}: mean surge velocity {r['mean_surge_velocity']:.3f} m/s{stream}, "
                 f"2000 m in {int(m)}:{s:04.1f}, energy ratio {r['energy_ratio']:.3f}",
                 (f"periodic orbit found in {r['strokes']} strokes (residual "
                  f"{r['orbit_residual']:.1e}), averaged over its stroke t = {r['t1']:.2f} .. "
                  f"{r['t2']:.2f} s" if r.get("steady_state") == "orbit" else
                  f"averaged over t = {r['t1']:.2f} .. {r['t2']:.2f} s ({r['strokes']} strokes "
                  f"simulated)")
                 + f" (stroke period {r['stroke_period']:.3f} s, drive {r['drive_time']:.3f} s)"]
        if "mean_blade_thrust" in r:
            waves = (f" (waves {r['mean_wave_resistance']:.1f} N)" if "mean_wave_resistance" in r else "")
            lines.append(f"cycle-mean blade thrust {r['mean_blade_thrust']:.1f} N, resistance "
                         f"{r['mean_resistance']:.1f} N{waves}, air drag {r.get('mean_air_drag', 0.0):.1f} N, R/u^2 "
                         f"{r['resistance_per_speed_squared']:.2f} N s^2/m^2")
        if "rower_power" in r:
            lines.append(f"handle power {r['rower_power']:.1f} W per rower (cycle mean)")
        if r.get("drive") == "water":
            lines.append(f"drive time from the water {r['drive_time']:.3f} s (the scenario's law "
                         f"{r['drive_time_law']:.3f} s; {r['drive_iterations']} simulations): the blades' "
                         f"slip takes {100 * r['blade_slip_fraction']:.1f} % of the crew's input, the "
                         f"blade law {100 * r['blade_law_fraction']:.1f} %")
        tail = f"; time series and plots in {folder}/" if folder else ""
        lines.append(f"wall time {r['wall_time']:.1f} s{tail}")
        return "\n".join(lines)


def simulate(scenario_or_path, engine="reference", *, overrides=None, master="jacobi", step=None,
             ssp=None, parameter_set=None, progress=None, drive="measured",
             **keyword_overrides) -> SimulationResult:
    """Simulate one boat to its periodic steady state (model.md section 6).

    scenario_or_path: a scenario file or a Scenario (load_scenario);
    engine: "reference" (all units in one adaptive integration, the default) or
    "cosim" (the four FMUs stepped by rowsim's master; ``master`` "jacobi"
    or "gauss-seidel", macro ``step`` in s, or a given ``ssp`` archive to
    run instead of the scenario's own, with ``parameter_set`` one of its
    named sets, default its own); overrides as for load_scenario;
    progress: called as progress(stroke, stroke_mean_surge_velocity) after
    every stroke; drive: "measured" (the drive time of the scenario's law at
    its rate, model.md section 4; the default) or "water" (the reference
    engine: the drive time at which the blades' slip over the orbit is what
    the quasi-steady blade law asks of their forces, orchestrator/drive_time.py;
    the boat file must give its blade, rigging.blade_area; the metrics add
    "drive", "drive_iterations", "drive_time_law" s, the law's, and the
    shares "blade_slip_fraction" and "blade_law_fraction" of the crew's
    input). Raises ScenarioError (2), SimulationDiverged (1) or, for the
    co-simulation, InputError (2) and StepFailed (1).
    """
    if engine not in ENGINES:
        raise UsageError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    drive_time.check_drive(drive)
    values = _dotted(overrides, keyword_overrides)
    if drive == "water":
        if engine != "reference":
            raise UsageError("--drive water runs on the reference engine (a search over whole "
                             "simulations), not " + engine)
        return _simulate_water_drive(_as_scenario(scenario_or_path, values), progress)
    if engine == "cosim":
        return _simulate_cosim(scenario_or_path, values, master, step, ssp, progress,
                               parameter_set)
    if ssp is not None or step is not None or parameter_set is not None:
        raise UsageError("--ssp, --step and --parameter-set need --engine cosim")
    from . import metrics as metrics_mod, orbit, power, reference
    from rowsim.components.environment import current_speed
    sc = _as_scenario(scenario_or_path, values)
    wall = time.perf_counter()
    b = build_boat(sc)
    system = reference.CoupledSystem(b)
    try:
        run = orbit.simulate(b, system, progress=progress)
        perf = metrics_mod.performance(run, b.hull.radii_of_gyration, b.period,
                                       current_speed=current_speed(b.scenario))
    except NUMERICAL_ERRORS as exc:      # np.linalg.LinAlgError is a ValueError
        raise numerical_failure(exc) from None
    result = {
        "boat": b.scenario["boat"]["name"],
        **{k: perf[k] for k in ("mean_surge_velocity", "mean_course_speed", "energy_ratio",
                                "race_time_2000m")},
        "t1": run.t1, "t2": run.t2, "stop_time": run.t2,
        "step_size": run.strokes * b.period / run.steps, "steps": run.steps,
        "engine": "reference", "method": b.scenario["simulation"]["method"],
        "steady_state": run.steady_state, "orbit_residual": run.orbit_residual,
        "strokes": run.strokes, "stroke_period": b.period, "drive_time": b.drive_time,
        **metrics_mod.force_balance(system, run),
        **metrics_mod.stroke_motion(b, run),
        "rower_power": power.rower_power(b),
        "rms_translational_velocity": perf["rms_translational_velocity"],
        "rms_rotational_velocity": perf["rms_rotational_velocity"],
    }
    result["wall_time"] = time.perf_counter() - wall
    return SimulationResult(check_headway(result), "reference", sc, b, system, run)


def _blade_shares(result):
    """(blade slip share, blade law share) of the crew's input over the run's
    window (power.energy_balance), or (slip, None) without the boat's blade."""
    from . import power
    e = power.energy_balance(result.system, result.run)
    crew_input = e["handle"] + e["crew"]
    return e["blade"] / crew_input, (e["blade_law"] / crew_input if "blade_law" in e else None)


def _simulate_water_drive(sc, progress=None):
    """``simulate(drive="water")``: the reference engine at the drive time the
    water asks for (drive_time.secant from the law's drive time at this rate;
    the law's slopes set to zero, its intercept the drive time)."""
    from rowsim.components.build import period_and_drive_time
    drive_time.check_blade(sc)
    wall = time.perf_counter()
    period, tau_law = period_and_drive_time(sc)         # the law's, at this rate

    def at(tau):
        # the validated scenario with the law replaced (not validated again: a
        # crew's seated scenario holds keys of its own, orchestrator/crew.py;
        # the secant keeps tau inside the stroke)
        data = copy.deepcopy(dict(sc))
        data["technique"].update(drive_time_intercept=float(tau), drive_time_slope=0.0,
                                 drive_time_rate_slope=0.0)
        r = simulate(Scenario(data, sc.path), progress=progress)
        slip, law_share = _blade_shares(r)
        return slip - law_share, (r, slip, law_share)
    try:
        tau, (r, slip, law_share), n = drive_time.secant(at, tau_law, period)
    except drive_time.NoDriveTime as exc:
        from .errors import SimulationDiverged
        raise SimulationDiverged(None, exc.describe()) from None
    r.metrics.update(drive="water", drive_iterations=n, drive_time_law=tau_law,
                     blade_slip_fraction=slip, blade_law_fraction=law_share,
                     wall_time=time.perf_counter() - wall)
    return r


def _simulate_cosim(scenario_or_path, values, master, step, ssp, progress, parameter_set=None):
    from . import cosim
    cosim.check_step(step)
    wall = time.perf_counter()
    sc = None
    tmp = tempfile.mkdtemp(prefix="rowsim-cosim-")
    try:
        if ssp is not None:
            if values:
                raise UsageError("--set does not apply to a given --ssp (bind values in the SSP)")
            path = str(ssp)
        else:
            if parameter_set is not None:
                raise UsageError("--parameter-set needs --ssp (the archive whose set it names)")
            sc = _as_scenario(scenario_or_path, values)
            b = build_boat(sc)
            path = os.path.join(tmp, "system.ssp")
            cosim.export_ssp(b, path, fmu_dir=os.environ.get("ROWSIM_FMU_DIR"),
                             step=step or cosim.DEFAULT_STEP)
        result = cosim.simulate(path, master, step, progress=progress, parameter_set=parameter_set)
        result["parameter_set"] = parameter_set or _default_set(path)
        if sc is not None:          # the crew's prescribed power (orchestrator/power.py)
            from . import power
            result["rower_power"] = power.rower_power(b)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    result["wall_time"] = time.perf_counter() - wall
    return SimulationResult(check_headway(result), "cosim", sc)


def _default_set(path):
    from . import ssp
    sets = ssp.parameter_sets(path)
    return sets[0] if sets else None


@dataclass
class StudyResult:
    """A finished sensitivity study.

    ``summary``: what summary.json holds (per output: mean, std, chosen
    order, leave-one-out error, local sensitivities in output units per
    input unit, Sobol indices, equivalences; samples, failed, wall_time);
    ``expansions``: {output: Expansion} of the chosen order for each
    output (``Expansion.predict`` evaluates it at physical inputs);
    ``folder``: the study folder (summary.json, expansions.json, report.md,
    study.sqlite).
    """
    summary: dict
    expansions: dict
    folder: str

    @property
    def failed_fraction(self):
        return self.summary["failed"] / max(self.summary["samples"], 1)


def _chosen_expansions(folder, summary):
    import json
    from .pce import Expansion
    with open(os.path.join(folder, "expansions.json")) as fh:
        saved = json.load(fh)
    out = {}
    for name, entry in summary["outputs"].items():
        fits = saved[name]
        chosen = fits[str(entry["order"])] if isinstance(fits, dict) else fits
        out[name] = Expansion.from_dict(chosen)
    return out


def run_study(path, out=None, *, workers=None, progress=False, executor="pool", scheduler=None,
              backend="batch") -> StudyResult:
    """Run (or resume) a sensitivity study file and fit its expansions.

    path: the study file (TOML); out: its folder (default runs/STUDYNAME;
    rerun with the same folder to resume); workers: local processes
    (default one per core); executor "pool" or "dask" (``scheduler`` a
    Dask address); backend "batch" (the batched engine) or "fmu";
    progress: draw a progress bar on stderr. Too many failed samples do not
    raise: check ``result.summary["failed"]`` (the CLI exits 1 above 1 %).
    """
    from . import study
    if scheduler and executor != "dask":
        raise UsageError("study: --scheduler needs --executor dask")
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise UsageError(f"study: --workers must be a whole number of processes >= 1, got {workers!r}")
    if scheduler and workers:
        raise UsageError("study: --workers sizes a local pool or LocalCluster; a cluster at "
                         "--scheduler has its own workers")
    summary, folder = study.run_study(str(path), out, workers, progress=progress,
                                      executor=executor, scheduler=scheduler, backend=backend)
    return StudyResult(summary, _chosen_expansions(folder, summary), folder)


# ------------------------------------------------------------------ crews
CREW_ENGINES = ("reference", "batch")


def load_crew(path, scenario):
    """Read a crew file (orchestrator/crew.py) for the boat of ``scenario`` (a
    Scenario or a boat file's path) and check it against the boat: one rower a
    seat, sides some seat order satisfies, and every rower able to reach the
    handle through the stroke at their own arc. Raises ScenarioError naming
    the crew (or force-curve) file and the key or line."""
    from . import crew as crew_mod
    sc = _as_scenario(scenario, {})
    return crew_mod.load_checked(path, sc, sc.path)


def _crew_args(scenario, crew):
    from . import crew as crew_mod
    sc = _as_scenario(scenario, {})
    if not isinstance(crew, crew_mod.Crew):
        crew = load_crew(crew, sc)
    return sc, crew


def _crew_order(sc, crew, order):
    """Rower indices bow first of ``order`` (names, a list or "NAME,NAME,...";
    None: the crew file's order), checked against the boat's sides."""
    from . import crew as crew_mod
    if order is None:
        idx = list(range(len(crew.rowers)))
    else:
        idx = crew_mod.parse_order(crew, order if isinstance(order, str) else ",".join(order))
    crew_mod.check_order(sc, crew, idx, given=order is not None)
    return idx


def seat_crew(scenario, crew, order=None) -> Scenario:
    """The boat (a Scenario or boat file) with ``crew`` (a crew file or
    load_crew's Crew) seated in ``order`` (rower names bow first, a list or
    "NAME,NAME,..."; default the file's order, checked against the boat's
    sides): the scenario ``simulate_crew`` rows, for any other use
    (``rowsim calibrate --crew``)."""
    from . import crew as crew_mod
    sc, crew = _crew_args(scenario, crew)
    return Scenario(crew_mod.crew_scenario(sc, crew, _crew_order(sc, crew, order)), sc.path)


def simulate_crew(scenario, crew, order=None, engine="reference", progress=None,
                  drive="measured") -> SimulationResult:
    """One seat order of a crew to its periodic steady state.

    scenario: a Scenario or boat file; crew: a crew file or load_crew's Crew;
    order: rower names bow first (a list or "NAME,NAME,..."; default the
    file's order); engine "reference" (adaptive RK45, as ``simulate``) or
    "batch" (the batched engine exactly as ``lineup`` runs that order, so the
    two agree to rounding; metrics V_X, eta, mean_course_speed, race_time_2000m
    and steering_moment only, no time series); drive: as for ``simulate``
    ("water" on the reference engine only). The metrics carry the order, the
    rate rowed, "cadence" (strokes/min), and "cadence_source" ("crew file",
    "measured": the EmPower exports' rate, or "boat file") and, for
    rowers whose curve came from an EmPower export, "measured": {name:
    {"strokes", "interval", "stroke_rate" /min, "boat_speed" m/s,
    "speed_source", "work" J; with a work also "work_fullness",
    "profile_fullness" and, for fullness "work", "fullness_exponent"}}, what
    the export says of the strokes the curve is the median of, to set beside
    the prediction (crew.match_measured_work).
    """
    from . import crew as crew_mod, lineups as lineup_mod
    if engine not in CREW_ENGINES:
        raise UsageError(f"a crew runs on engine {' or '.join(CREW_ENGINES)}, got {engine!r}")
    sc, crew = _crew_args(scenario, crew)
    idx = _crew_order(sc, crew, order)
    names = [crew.names[i] for i in idx]
    drive_time.check_drive(drive)
    if drive == "water":
        drive_time.check_blade(sc)
    measured = {r.name: r.curve.measured for r in crew.rowers
                if r.curve is not None and r.curve.measured is not None}
    # the rate rowed (strokes/min) and whose it is: the crew file's, its
    # EmPower exports' ("measured") or the boat file's
    rate = {"cadence": float(crew.cadence if crew.cadence is not None else sc["technique"]["cadence"]),
            "cadence_source": crew.cadence_source or "boat file"}
    if engine == "reference":
        r = simulate(Scenario(crew_mod.crew_scenario(sc, crew, idx), sc.path), progress=progress,
                     drive=drive)
        r.metrics["order"] = names
        r.metrics.update(rate)
        if measured:
            r.metrics["measured"] = measured
        return r
    wall = time.perf_counter()
    m = lineup_mod.evaluate_orders(sc, crew, [idx], drive=drive)
    if m["failure"][0]:
        from .errors import SimulationDiverged
        raise SimulationDiverged(None, m["failure"][0])
    from rowsim.components.environment import current_speed
    from . import metrics as metrics_mod
    metrics = {"boat": sc["boat"]["name"], "order": names, **rate,
               **{k: float(m[k][0]) for k in ("mean_surge_velocity", "energy_ratio",
                                              "race_time_2000m", "steering_moment")},
               "mean_course_speed": metrics_mod.course_speed(float(m["mean_surge_velocity"][0]),
                                                             current_speed(sc)),
               "engine": "batch", "steps_per_stroke": lineup_mod.STEPS_PER_STROKE,
               **({"drive": "water", "drive_time": float(m["drive_time"][0])} if drive == "water" else {}),
               **({"measured": measured} if measured else {}),
               "wall_time": time.perf_counter() - wall}
    return SimulationResult(check_headway(metrics), "batch", sc)


def lineup(scenario, crew, *, workers=None, progress=None, drive="measured") -> dict:
    """Every seat order the crew's sides allow, in batched runs, ranked by V_X
    (orchestrator/lineup.py): {"evaluated": n, "orders": [{"order": [names
    bow to stroke], "mean_surge_velocity" m/s, "race_time_2000m" s,
    "time_behind_best" s, "steering_moment" N m, "energy_ratio"}, ...]
    fastest first, "seat_worth": per rower of the best order, "failed",
    "wall_time" s}. workers: processes (default one per core); drive:
    "measured" (the boat's drive-time law) or "water" (each order at its own
    drive time from the water, "drive_time" s in each order's entry)."""
    from . import lineups as lineup_mod
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise UsageError(f"lineup: --workers must be a whole number of processes >= 1, got {workers!r}")
    drive_time.check_drive(drive)
    sc, crew = _crew_args(scenario, crew)
    if drive == "water":
        drive_time.check_blade(sc)
    return lineup_mod.lineup(sc, crew, workers=workers, progress=progress, drive=drive)


def validate(results=None, *, workers=None, progress=None, hold="power", drive="water",
             overrides=None, drag_scale=None) -> dict:
    """Every Olympic event against its world best and latest World Championship
    times, with one drag factor shared by every boat class (``rowsim validate``).

    results: the results file (default studies/results.toml, orchestrator/olympic.py
    describes it); workers: processes (default: up to 2); progress: called with a
    line of text after each round of the drag factor's fit. Returns the ``--json``
    dict: {"drag_scale", "fitted_on", "events": [{"event", "mean_surge_velocity"
    (m/s), "race_time_2000m" (s), "world_best_time" (s), "world_best_speed" (m/s),
    "speed_error", "championship_time" (s or None), ...}], ...}. Raises
    ScenarioError (2) for a bad results, athlete or boat file.

    hold: what every athlete class keeps in every boat, "power" (its race power
    per rower, ``athlete.rower_power`` W: each event's peak force fx_max is found
    where the crew's handle power equals it; the default) or "force" (its
    ``athlete.fx_max`` N); each event's "fx_max" (N) and "rower_power" (W per
    rower) are in its row.

    drive: where each event's drive time comes from, "water" (the drive time
    at which the blades' slip equals the quasi-steady blade law's, found per
    event: olympic.solve_drive_time; the default) or "measured" (the athlete
    class's, Kleshnev's BioRow line); each row has "drive_time" (s, simulated),
    "drive_time_measured" (s, the class's), "blade_slip_fraction" and
    "blade_law_fraction" (of the crew's input power).

    overrides: "key=value" items (TOML values, the boat files' dotted keys)
    laid over every event, e.g. ["environment.wind_speed=3",
    "environment.wind_direction=180"] for a 3 m/s tail wind; the keys the run
    sets per event (hydrodynamics.drag_scale, and technique.fx_max or
    technique.drive_time_intercept where it finds them) are refused.
    drag_scale: the shared factor to use instead of fitting it (nothing is
    fitted; "fitted_on" is empty), e.g. the still-air fit's for a what-if in
    wind.
    """
    from . import olympic
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise UsageError(f"workers must be a positive integer, got {workers!r}")
    if isinstance(overrides, str):
        raise UsageError("overrides must be a list of key=value items, not one string")
    return olympic.run(results, workers=workers, report=progress, simulate=_scenario_metrics,
                       hold=hold, drive=drive, overrides=overrides, drag_scale=drag_scale)


def _scenario_metrics(data, path):
    """The reference engine's metrics of a validated scenario dict read from ``path``
    (``rowsim validate``'s worker task, a module-level function so that it pickles),
    with ``blade_slip_fraction``: the share of the crew's input (handle plus
    crew-motion power) that the blades' slip through the water takes over the
    orbit (power.energy_balance; negative where the prescribed blade motion
    runs ahead of the water while the prescribed force pushes), and, where the
    boat file gives its blade, ``blade_law_fraction``: the share the
    quasi-steady blade law would take of the same blade forces."""
    from . import power
    r = simulate(Scenario(data, path))
    e = power.energy_balance(r.system, r.run)
    out = {**r.metrics, "blade_slip_fraction": e["blade"] / (e["handle"] + e["crew"])}
    if "blade_law" in e:        # the boat file gives its blade: the blade law's share too
        out["blade_law_fraction"] = e["blade_law"] / (e["handle"] + e["crew"])
    return out


def posture(scenario_or_path, *, overrides=None) -> dict:
    """Each rower's posture at the catch and the finish, and the legs that the
    boat files' posture would give this boat and crew.

    Returns {"seats": [{"seat": n (1 = bow), "shin_angle_catch", "knee_angle_catch",
    "knee_angle_finish", "elbow_angle_catch", "elbow_angle_finish"} (deg,
    stroke_kinematics.crew_posture)], "legs": {"ankle_offset_catch", "slide"}
    (m, stroke_kinematics.solve_posture: shins at 91.6 deg to the horizontal
    at the catch, the knee at 170 deg at the finish), "file": the same two
    values as the scenario has them (m)}. ScenarioError (exit status 2) if the
    file is bad or the posture cannot be reached in its rigging.

    >>> import rowsim
    >>> p = posture(rowsim.paths.LW1X_RACE)
    >>> round(p["seats"][0]["shin_angle_catch"], 1), round(p["legs"]["slide"], 3)
    (91.6, 0.463)
    """
    from . import stroke_kinematics
    sc = _as_scenario(scenario_or_path, overrides)
    rowers = build_boat(sc).rowers
    seats = [{"seat": n + 1, **stroke_kinematics.crew_posture(rowers, seat=n)}
             for n in range(len(rowers.seats))]
    try:
        legs = stroke_kinematics.solve_posture(copy.deepcopy(dict(sc)))
    except ValueError as exc:
        raise ScenarioError(sc.path, "technique", f"the measured posture is out of reach: {exc}") from None
    t = sc["technique"]
    return {"seats": seats, "legs": legs,
            "file": {"ankle_offset_catch": t["ankle_offset_catch"], "slide": t["slide"]}}


RACE_ENGINES = ("batch", "cosim")


def run_race(scenario_or_path, plan=None, *, engine="batch", distance=None, steps_per_stroke=None,
         step=None, overrides=None, progress=None, crew=None, order=None, drive="measured",
         **keyword_overrides):
    """Race a boat from rest over the course, stroke by stroke, following a race plan.

    scenario_or_path: a scenario file or a Scenario; plan: a race plan file
    (TOML, orchestrator/race.py), its contents as a dict (checked as the file
    is, errors naming "plan"), a race.Plan, or None for the default plan
    (published race profiles, race.default_plan) over ``distance`` m (default
    2000; a plan carries its own distance); engine: "batch" (the batched
    engine's physics for one boat, ``steps_per_stroke`` RK4 steps a stroke,
    default race.STEPS_PER_STROKE) or "cosim" (the boat's five FMUs, macro
    ``step`` s; a plan of one segment); overrides as for load_scenario;
    progress: None or a callable told the course position (m), the time (s)
    and the strokes rowed after every stroke; crew: None (the boat file's
    rowers) or a crew file or load_crew's Crew, seated in ``order`` (rower
    names bow first, a list or "NAME,NAME,..."; default the file's order) as
    ``simulate_crew`` seats it, on the batched engine; the plan's segments
    set its rate, and the default plan is about the crew file's cadence (else
    the boat file's); drive: "measured" (the law's drive time) or "water"
    (each segment at the drive time the water asks for of steady rowing at
    its cadence, forces and weather; the batched engine, the boat's blade).
    Returns a race.RaceResult (race_time s, splits s, mean_speed m/s,
    strokes, per-segment means; with a crew its name and order). Raises
    ScenarioError (2) naming the plan file and key for a bad plan, or the
    crew file and key for a bad crew, SimulationDiverged (1) for a failed race.

    >>> import rowsim
    >>> from rowsim import race as race_mod
    >>> r = rowsim.run_race(rowsim.paths.LW1X_RACE, race_mod.constant_plan(30.0, 1.0, 50.0))
    >>> sorted(r.splits), r.units["race_time"], 10.0 < r.race_time < 20.0
    (['50'], 's', True)
    >>> plan = {"distance": 50.0, "segment": [{"start": 0.0, "end": 50.0, "cadence": 30.0,
    ...                                        "force_factor": 1.0, "current_speed": 0.5}]}
    >>> rowsim.run_race(rowsim.paths.LW1X_RACE, plan).race_time < r.race_time
    True
    """
    from . import race as race_mod
    if engine not in RACE_ENGINES:
        raise UsageError(f"engine must be one of {', '.join(RACE_ENGINES)}, got {engine!r}")
    sc = _as_scenario(scenario_or_path, _dotted(overrides, keyword_overrides))
    plan_path = None
    if isinstance(plan, (str, os.PathLike)):
        plan_path = str(plan)
        plan = race_mod.load_plan(plan_path)
    elif isinstance(plan, dict):             # a plan file's contents, checked as the file is
        plan_path = "plan"
        plan = race_mod.check_plan(plan, plan_path)
    elif plan is not None and not isinstance(plan, race_mod.Plan):
        raise TypeError("race: give a plan file's path, its contents as a dict, a race.Plan or None")
    if order is not None and crew is None:
        raise UsageError("an order needs a crew")
    drive_time.check_drive(drive)
    if drive == "water" and engine != "batch":
        raise UsageError("--drive water races on the batched engine, not cosim")
    idx = None
    if crew is not None:
        if engine != "batch":
            raise UsageError("a crew races on the batched engine (engine \"batch\"), not cosim")
        sc, crew = _crew_args(sc, crew)
        idx = _crew_order(sc, crew, order)
    if plan is None:
        plan = race_mod.default_plan(sc, race_mod.DISTANCE if distance is None else float(distance),
                                     crew)
    elif distance is not None:
        raise UsageError("a given plan carries its own distance")
    try:
        if engine == "cosim":
            if steps_per_stroke is not None:
                raise UsageError("steps_per_stroke is the batched engine's; the co-simulation takes step")
            from . import cosim
            return race_mod.race_cosim(sc, plan, step=cosim.check_step(step), progress=progress)
        if step is not None:
            raise UsageError("step is the co-simulation's; the batched engine takes steps_per_stroke")
        return race_mod.race(sc, plan, steps_per_stroke=steps_per_stroke or race_mod.STEPS_PER_STROKE,
                             plan_path=plan_path, progress=progress, crew=crew, order=idx,
                             drive=drive)
    except NUMERICAL_ERRORS as exc:
        raise numerical_failure(exc) from None
