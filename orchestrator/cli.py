"""The ``rowsim`` command line.

    rowsim simulate SCENARIO [--json] [--out DIR] [--set key=value ...]
                    [--engine reference|cosim|batch] [--master jacobi|gauss-seidel]
                    [--step H] [--ssp FILE [--parameter-set NAME]]
                    [--crew CREW.toml [--order NAME,NAME,...]] [--drive measured|water]
    rowsim lineup SCENARIO --crew CREW.toml [--json] [--top N] [--workers N] [--set key=value ...]
                  [--drive measured|water]
    rowsim race SCENARIO [--plan PLAN.toml] [--json] [--out DIR] [--set key=value ...]
                [--engine batch|cosim] [--step H] [--crew CREW.toml [--order NAME,NAME,...]]
                [--drive measured|water]
    rowsim calibrate SCENARIO --target V_X|measured [--crew CREW.toml [--order NAME,...]]
                     [--set key=value ...] [--drive measured|water]
    rowsim force-curve FILE [--rig scull|sweep] [--json]
    rowsim build-fmus [--out DIR] [--fmi 2|3]
    rowsim export-ssp SCENARIO --out FILE.ssp [--step H] [--set key=value ...]
                      [--variant NAME:KEY=VALUE[,KEY=VALUE...] ...]
                      [--fmi 2|3|UNIT=VERSION[,UNIT=VERSION...]]
    rowsim export-fmu SCENARIO --out BOAT.fmu [--step H] [--set key=value ...]
    rowsim study STUDY [--out DIR] [--json] [--workers N]
                       [--executor pool|dask] [--scheduler tcp://HOST:PORT]
    rowsim study --report-only DIR
    rowsim hull SCENARIO [--json] [--panels-length N] [--panels-girth N] [--cadences LIST] [--out FILE]
    rowsim validate [--json] [--results FILE] [--workers N] [--hold power|force] [--drive water|measured]
                    [--set key=value ...] [--drag-scale S]

Bad input (scenario, SSP, FMU): one line on stderr naming the file and the
key or element, exit status 2. A diverging simulation, or an FMU whose
doStep fails: exit status 1 with when and which quantity or unit. Every
such error is a rowsim.errors.RowsimError carrying its exit status; main()
has one handler for them.
"""
from __future__ import annotations

import argparse
import contextlib
import gc
import io
import math
import os
import re
import sys
import warnings
import time

import numpy as np

from . import drive_time, output, scenario
from .errors import RowsimError, ScenarioError, UsageError


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill PID``), raised in the main thread so that it unwinds as
    Ctrl-C does: finished work is kept, temporary files are removed, workers end."""


def _terminate(signum, frame):
    import signal
    signal.signal(signal.SIGTERM, signal.SIG_IGN)     # one orderly unwinding; kill -9 still ends it
    raise Terminated()


def _interrupted(exc):
    """Exit status for Ctrl-C (130 = 128 + SIGINT) or SIGTERM (143 = 128 + SIGTERM,
    what a shell reports for a process ended by kill, so a caller can tell them apart)."""
    return 143 if isinstance(exc, Terminated) else 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def _fmi_version(text):
    """2 or 3 from ``2``, ``3``, ``2.0`` or ``3.0``."""
    if text in ("2", "2.0", "3", "3.0"):
        return int(text[0])
    raise argparse.ArgumentTypeError(f"{text!r}: FMI version 2 or 3")


def _drive_argument(p, water):
    """--drive measured|water (README, "One boat"): ``water`` says what it does here."""
    p.add_argument("--drive", choices=list(drive_time.DRIVES), default="measured",
                   help="measured: the scenario's drive-time law at each stroke's rate (default); "
                        f"water: {water} (needs rigging.blade_area)")


def _crew_arguments(p, what):
    """--crew CREW.toml and --order NAME,NAME,...; ``what`` the crew file does here."""
    p.add_argument("--crew", help=f"crew file (TOML): {what}")
    p.add_argument("--order", metavar="NAME,NAME,...",
                   help="with --crew: the rowers bow first (default: the crew file's order)")


def _parser():
    p = _Parser(prog="rowsim", description="Rowing boat simulation (see README.md).")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="simulate a scenario to its periodic steady state")
    s.add_argument("scenario", help="scenario file (TOML), e.g. studies/lw1x_race.toml")
    s.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    s.add_argument("--out", help="folder for the CSV time series and PNG plots "
                                 "(default: a new folder under runs/)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value by its dotted key; may repeat")
    s.add_argument("--engine", choices=["reference", "cosim", "batch"], default="reference",
                   help="reference: the coupled system, adaptive RK45 or DOP853; cosim: the four FMUs stepped by "
                        "the master algorithm; batch (with --crew): the batched engine as "
                        "rowsim lineup runs the order (default: reference)")
    _drive_argument(s, "the drive time at which the blades slip as the blade law asks of their "
                       "forces (reference engine, or batch with --crew)")
    _crew_arguments(s, "seat its rowers in the boat (README, Crews and line-ups)")
    s.add_argument("--master", choices=["jacobi", "gauss-seidel"], default="jacobi",
                   help="co-simulation master algorithm (default: jacobi)")
    s.add_argument("--step", type=float, default=None,
                   help="co-simulation macro step, s (default 0.01; rounded to divide the stroke period)")
    s.add_argument("--ssp", help="run this SSP archive instead of the scenario's own "
                                 "(e.g. one where another tool's FMU replaces a unit)")
    s.add_argument("--parameter-set", metavar="NAME",
                   help="with --ssp: run the archive's named parameter set NAME (its variant "
                        "NAME.ssd; default: the set SystemStructure.ssd binds, the scenario's own)")
    lu = sub.add_parser("lineup", help="rank every seat order a crew's sides allow by mean speed")
    lu.add_argument("scenario", help="boat file (TOML), e.g. studies/m4_race.toml")
    lu.add_argument("--crew", required=True, help="crew file (TOML)")
    _drive_argument(lu, "each order at its own drive time from the water")
    lu.add_argument("--json", action="store_true", help="print every order as one JSON object")
    lu.add_argument("--top", type=int, default=10, help="orders to print (default 10)")
    lu.add_argument("--workers", type=int, help="processes (default: one per core)")
    lu.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a boat value by its dotted key; may repeat")
    rc = sub.add_parser("race", help="race the boat from rest over 2000 m following a race plan")
    rc.add_argument("scenario", help="scenario file (TOML), e.g. studies/lw1x_race.toml")
    rc.add_argument("--plan", help="race plan file (TOML: [[segment]] start, end, cadence, "
                                   "force_factor; default: the published-profile plan)")
    rc.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    rc.add_argument("--out", help="folder for race.csv and race.png (default: a new folder under runs/)")
    rc.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a scenario value by its dotted key; may repeat")
    rc.add_argument("--engine", choices=["batch", "cosim"], default="batch",
                    help="batch: the batched engine stroke by stroke (default); cosim: the five "
                         "FMUs (a plan of one segment)")
    rc.add_argument("--step", type=float, default=None,
                    help="co-simulation macro step, s (default 0.01)")
    _drive_argument(rc, "each segment's the drive time the water asks for of steady rowing at its "
                        "cadence, forces and weather")
    _crew_arguments(rc, "race its rowers instead of the boat file's (README, Crews and line-ups; "
                        "the batched engine)")
    bf = sub.add_parser("build-fmus", help="write the four units' FMUs (FMI 2.0 or 3.0 co-simulation)")
    bf.add_argument("--out", default="fmus", help="folder (default: fmus/)")
    bf.add_argument("--fmi", type=_fmi_version, default=2, metavar="2|3",
                    help="FMI version: 2 (2.0, the default; libcosim reads only 2.0) or 3 (3.0, "
                         "built with pythonfmu3: RowsimHullFmi3.fmu ..., names of their own, so "
                         "both versions can share a folder)")
    ex = sub.add_parser("export-ssp", help="write the scenario's SSP archive (FMUs, connections, values)")
    ex.add_argument("scenario")
    ex.add_argument("--out", required=True, help="the .ssp file to write")
    ex.add_argument("--step", type=float, default=None, help="macro step recorded in the SSP, s")
    ex.add_argument("--fmus", default=None, help="use the FMUs in this folder instead of building them")
    ex.add_argument("--fmi", default="2", metavar="2|3|UNIT=VERSION[,...]",
                    help="the units' FMI version: 2 (2.0, the default; libcosim reads only 2.0), "
                         "3 (3.0), or per unit, e.g. Hull=3 (units not named: 2.0); rowsim's "
                         "master runs any mix (simulate --engine cosim --ssp FILE)")
    ex.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a scenario value (all parameter sets); may repeat")
    ex.add_argument("--variant", action="append", default=[], metavar="NAME:KEY=VALUE[,KEY=VALUE...]",
                    help="add the named parameter set NAME: the scenario with these values "
                         "(dotted keys, SI units as in the scenario file), written as "
                         "resources/NAME.ssv with the variant NAME.ssd; may repeat")
    _drive_argument(ex, "the drive time the water asks for, found by rowsim simulate --drive water "
                        "for each parameter set and written into it (the law's intercept, its "
                        "slopes zero)")
    ef = sub.add_parser("export-fmu", help="write the boat as one FMI 2.0 co-simulation FMU "
                                           "(the four units and their connections)")
    ef.add_argument("scenario")
    ef.add_argument("--out", required=True, help="the .fmu file to write")
    ef.add_argument("--step", type=float, default=None,
                    help="the FMU's fixed internal step, s (default 0.01; an importer's "
                         "communication step must be a whole multiple of it)")
    ef.add_argument("--fmus", default=None, help="use the unit FMUs in this folder instead of building them")
    _drive_argument(ef, "the drive time the water asks for (rowsim simulate --drive water), written "
                        "into the FMU's start values (the law's intercept, its slopes zero)")
    ef.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a scenario value by its dotted key; may repeat")
    fc = sub.add_parser("force-curve", help="what rowsim reads from a gate-force file: an EmPower "
                                            "export's intervals, or a curve's arc and peak")
    fc.add_argument("file", help="a generic, PowerLine or EmPower (LiNK Logbook CSV) gate-force file")
    fc.add_argument("--rig", choices=("scull", "sweep"), default="sweep",
                    help="the boat's rig: an EmPower export's slip and wash threshold (100 N scull, "
                         "200 N sweep; default sweep)")
    fc.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    po = sub.add_parser("posture", help="each rower's joint angles at the catch and the finish, "
                                        "and the legs of the measured posture")
    po.add_argument("scenario", help="scenario file (TOML), e.g. studies/lw1x_race.toml")
    po.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    po.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a scenario value by its dotted key; may repeat")
    c = sub.add_parser("calibrate", help="fit hydrodynamics.drag_scale to a target mean speed")
    c.add_argument("scenario")
    c.add_argument("--target", required=True,
                   help="target V_X, m/s through the water (a race on a stream: its course speed "
                        "less environment.current_speed), or 'measured': the boat speed the --crew "
                        "file's EmPower exports logged")
    c.add_argument("--crew", help="a crew file (README, 'Crews and line-ups') to seat in the boat")
    c.add_argument("--order", help="with --crew: the rowers bow first, NAME,NAME,...")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    _drive_argument(c, "each run at the drive time the water asks for (rowsim simulate --drive water)")
    st = sub.add_parser("study", help="sample, simulate, fit polynomial chaos and report")
    st.add_argument("study", nargs="?", help="study file (TOML), e.g. studies/lw1x_paper.toml")
    st.add_argument("--out", help="study folder (default runs/STUDYNAME); rerun to resume")
    st.add_argument("--json", action="store_true", help="print summary.json on stdout")
    st.add_argument("--workers", type=int, help="processes of the local pool or LocalCluster "
                                                "(default: one per core)")
    st.add_argument("--executor", choices=["pool", "dask"], default="pool",
                    help="where samples run: a local process pool (default) or a Dask cluster")
    st.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                    help="with --executor dask: a running Dask scheduler (default: start a "
                         "LocalCluster on 127.0.0.1)")
    st.add_argument("--report-only", metavar="DIR", help="rebuild the report of a finished study")
    st.add_argument("--backend", choices=["batch", "fmu"], default="batch",
                    help="batch: the batched engine (default); fmu: every sample through the FMUs, "
                         "one process per core")
    from rowsim.components import hull_mesh
    h = sub.add_parser("hull", help="compute the hull's radiation and hydrostatic coefficients "
                                    "with Capytaine and write them beside the boat file")
    h.add_argument("scenario")
    h.add_argument("--json", action="store_true",
                   help="print the coefficients at the stroke frequency as one JSON object")
    h.add_argument("--panels-length", type=int, default=hull_mesh.PANELS_LENGTH,
                   help=f"panels along the hull (default {hull_mesh.PANELS_LENGTH})")
    h.add_argument("--panels-girth", type=int, default=hull_mesh.PANELS_GIRTH,
                   help=f"panels round the immersed section, even (default {hull_mesh.PANELS_GIRTH})")
    h.add_argument("--cadences", help="comma-separated cadences (strokes/min) to tabulate "
                                      "(default 20,21,...,48)")
    h.add_argument("--out", help="data file to write (default: the boat file's "
                                 "hydrodynamics.coefficients, else STEM.hydro.json beside it)")
    h.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    v = sub.add_parser("validate", help="simulate every Olympic event with one shared drag factor "
                                        "and compare with world best and championship times")
    v.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    v.add_argument("--results", help="results file (default: studies/results.toml)")
    v.add_argument("--workers", type=int, help="processes (default: up to 2)")
    v.add_argument("--hold", choices=("power", "force"), default="power",
                   help="what each athlete class keeps in every boat: its race power per rower "
                        "(default; the force level is found per event) or its peak force")
    v.add_argument("--drive", choices=("water", "measured"), default="water",
                   help="each event's drive time: the one at which the blades slip through the water "
                        "as the blade law says (default), or the athlete class's measured one")
    v.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a boat-file value for every event, e.g. environment.wind_speed=3 "
                        "(m/s) with environment.wind_direction=180 (deg, a tail wind)")
    v.add_argument("--drag-scale", type=float, metavar="S",
                   help="the shared drag factor to use instead of fitting it on the men's events")
    return p


def cmd_validate(args):
    from . import api, olympic
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    progress = None if args.json else (lambda line: print(line, file=sys.stderr, flush=True))
    result = api.validate(args.results, workers=args.workers, progress=progress, hold=args.hold,
                          drive=args.drive, overrides=args.set, drag_scale=args.drag_scale)
    print(output.dumps(result) if args.json else olympic.table(result))
    return 0


def cmd_study(args):
    from . import api, study
    if args.report_only:
        path, summary = study.report_only(args.report_only)
        print(output.dumps(summary) if args.json else f"report rebuilt: {path}")
        return 0
    if not args.study:
        raise UsageError("study: give a study file or --report-only DIR")
    if args.executor == "dask":
        from .dask_executor import quiet_distributed_logs
        quiet_distributed_logs()
    try:
        result = api.run_study(args.study, args.out, workers=args.workers, progress=True,
                               executor=args.executor, scheduler=args.scheduler,
                               backend=args.backend)
    except KeyboardInterrupt as exc:
        print(f"rowsim: {'terminated' if isinstance(exc, Terminated) else 'interrupted'}; finished "
              "samples are saved, run the same command again to resume", file=sys.stderr)
        return _interrupted(exc)
    summary = result.summary
    if args.json:
        print(output.dumps(summary))
    else:
        for out, e in summary["outputs"].items():
            print(f"{out}: mean {e['mean']:.5g} {e['unit']}, std {e['std']:.3g}, order {e['order']} "
                  f"(LOO error {e['error']:.2e})")
            for n, v in e["sensitivities"].items():
                print(f"    d/d {n}: {v:+.4g} {e['sensitivity_units'][n]}")
        drive = {"measured": "the scenario's law (the paper's model)",
                 "water": "each sample's from the water"}.get(summary.get("drive"), "the scenario's law")
        print(f"{summary['samples']} samples, {summary['failed']} failed, "
              f"{summary['wall_time']:.1f} s; drive time {drive}; report in {result.folder}/report.md")
    if summary["failed"] > 0.01 * summary["samples"]:
        print(f"rowsim: {summary['failed']} of {summary['samples']} samples failed (more than 1 %)",
              file=sys.stderr)
        return 1
    return 0


def load_boat(path, overrides):
    """Validated scenario (with ``KEY=VALUE`` texts from --set) and its built units."""
    from . import api
    data = scenario.with_overrides(scenario.load(path), overrides, path)
    return api.build_boat(api.Scenario(data, path))


def _progress(enabled):
    if not enabled:
        return None
    start = time.perf_counter()

    def report(k, v):
        sys.stderr.write(f"\rstroke {k:3d}  mean surge velocity {v:.4f} m/s  "
                         f"{time.perf_counter() - start:6.1f} s")
        sys.stderr.flush()
    return report


def _race_progress(enabled):
    """A race's progress on one line of a terminal's stderr (None when it is not one)."""
    if not enabled:
        return None
    start = time.perf_counter()

    from .race import clock

    def report(x, t, strokes):
        sys.stderr.write(f"\r{x:7.1f} m  {clock(t):>7}  stroke {strokes:4d}  "
                         f"{time.perf_counter() - start:6.1f} s")
        sys.stderr.flush()
    return report


CADENCE_SOURCE = {"crew file": "the crew file's rate", "measured": "the EmPower exports' median rate",
                  "boat file": "the boat file's rate"}


def cmd_simulate(args):
    from . import api
    if args.engine == "reference" and (args.ssp or args.step is not None):
        raise UsageError("--ssp and --step need --engine cosim")
    if args.engine == "cosim" and args.ssp and args.set:
        raise UsageError("--set does not apply to a given --ssp (bind values in the SSP)")
    if args.parameter_set is not None and not (args.engine == "cosim" and args.ssp):
        raise UsageError("--parameter-set needs --engine cosim and --ssp")
    if args.order is not None and not args.crew:
        raise UsageError("--order needs --crew")
    if args.engine == "batch" and not args.crew:
        raise UsageError("--engine batch needs --crew (plain boats run on reference or cosim)")
    if args.drive == "water" and args.engine == "cosim":
        raise UsageError("--drive water runs on --engine reference (or batch with --crew), not cosim")
    if not (args.json or args.engine in ("cosim", "batch")):
        output.check_out(args.out or "runs")
    if args.crew:
        return cmd_simulate_crew(args, api)
    sc = None
    if not (args.engine == "cosim" and args.ssp):
        sc = api.Scenario(scenario.with_overrides(scenario.load(args.scenario), args.set,
                                                  args.scenario), args.scenario)
    tty = sys.stderr.isatty()
    wall = time.perf_counter()
    if args.engine == "reference" and not args.json:
        output.start_plotter()       # matplotlib imported beside the simulation
    result = api.simulate(sc, args.engine, master=args.master, step=args.step, ssp=args.ssp,
                          parameter_set=args.parameter_set, progress=_progress(tty), drive=args.drive)
    if tty:
        sys.stderr.write("\n")
    # the co-simulation writes no time series: its output is the JSON result
    return _report_simulation(result, wall, args.json or args.engine == "cosim", args.out)


def cmd_simulate_crew(args, api):
    from . import crew as crew_mod
    if args.engine == "cosim":
        raise UsageError("--crew runs on --engine reference or batch, not cosim")
    sc = api.Scenario(scenario.with_overrides(scenario.load(args.scenario), args.set,
                                              args.scenario), args.scenario)
    crew = api.load_crew(args.crew, sc)
    crew_mod.check_overrides(args.set, crew)
    tty = sys.stderr.isatty()
    wall = time.perf_counter()
    result = api.simulate_crew(sc, crew, args.order, args.engine,
                               progress=_progress(tty) if args.engine == "reference" else None,
                               drive=args.drive)
    if tty and args.engine == "reference":
        sys.stderr.write("\n")
    # the batched engine keeps no time series: its output is the JSON result
    heading = [f"order (bow to stroke): {', '.join(result.metrics['order'])}; "
               f"{result.metrics['cadence']:.2f} /min ({CADENCE_SOURCE[result.metrics['cadence_source']]})"]
    for name, m in result.metrics.get("measured", {}).items():
        said = [f"{m['strokes']} strokes" + (f" of interval {m['interval']}" if m["interval"] else "")]
        if m["stroke_rate"] is not None:
            said.append(f"{m['stroke_rate']:.1f} /min")
        if m["boat_speed"] is not None:
            said.append(f"boat {m['boat_speed']:.2f} m/s ({m['speed_source']})")
        if m.get("oarlocks"):            # a sculler's two exports: their mean, and each one's peak
            said.append("two oarlocks, peaks " + " and ".join(
                f"{o['peak']:.0f} N" + (f" ({o['oarlock_side']})" if o.get("oarlock_side") else "")
                for o in m["oarlocks"]))
        heading.append(f"{name}'s EmPower export{'s' if m.get('oarlocks') else ''}, measured: "
                       f"{', '.join(said)}" + _oarlock_settings(m, sc["rigging"]))
    return _report_simulation(result, wall, args.json or args.engine == "batch", args.out,
                              "\n".join(heading))


def _oarlock_settings(measured, rigging=None):
    """"; the port oarlock, oar 3.74 m, inboard 1.15 m (...)" of an EmPower
    export's oarlock settings, with the boat file's ``rigging`` where given
    and where it differs by more than half a centimetre (the simulation rows
    the boat file's)."""
    said = [f"the {measured['oarlock_side']} oarlock"] if measured.get("oarlock_side") else []
    oar, inboard = measured.get("oar_length"), measured.get("inboard")
    if oar is not None:
        said.append(f"oar {oar:.2f} m, inboard {inboard:.2f} m")
        if rigging is not None and (abs(oar - rigging["oar_length"]) > 0.005
                                    or abs(inboard - rigging["inboard"]) > 0.005):
            said[-1] += (f" (rowed here on the boat file's {rigging['oar_length']:.2f} / "
                         f"{rigging['inboard']:.2f} m)")
    return "; " + ", ".join(said) if said else ""


def _report_simulation(result, wall, as_json, out, heading=None):
    """Print a simulation's result: its metrics as JSON, or (with its time series
    written to ``out``) the summary, under ``heading``; wall_time (s) measured
    from ``wall`` includes the writing. Exit status 0."""
    if as_json:
        result.metrics["wall_time"] = time.perf_counter() - wall
        print(output.dumps(result.metrics))
        return 0
    folder = result.write(out)
    result.metrics["wall_time"] = time.perf_counter() - wall
    if heading:
        print(heading)
    print(result.summary(folder))
    return 0


def cmd_race(args):
    from . import api, crew as crew_mod
    if args.step is not None and args.engine != "cosim":
        raise UsageError("--step needs --engine cosim")
    if args.order is not None and not args.crew:
        raise UsageError("--order needs --crew")
    if args.crew and args.engine != "batch":
        raise UsageError("--crew races on --engine batch, not cosim")
    if args.drive == "water" and args.engine != "batch":
        raise UsageError("--drive water races on --engine batch, not cosim")
    if args.engine == "batch" and not args.json:
        output.check_out(args.out or "runs")
    sc = api.Scenario(scenario.with_overrides(scenario.load(args.scenario), args.set,
                                              args.scenario), args.scenario)
    wall = time.perf_counter()
    crew = api.load_crew(args.crew, sc) if args.crew else None
    if crew is not None:
        crew_mod.check_overrides(args.set, crew)
    tty = sys.stderr.isatty()
    result = api.run_race(sc, args.plan, engine=args.engine, step=args.step,
                          progress=_race_progress(tty), crew=crew, order=args.order,
                          drive=args.drive)
    if tty:
        sys.stderr.write("\n")
    if args.json:
        result.wall_time = time.perf_counter() - wall
        print(output.dumps(result.metrics))
        return 0
    folder = result.write(args.out) if args.engine == "batch" else None
    result.wall_time = time.perf_counter() - wall
    print(result.summary(folder))
    return 0


def cmd_lineup(args):
    from . import api, crew as crew_mod
    if args.top < 1:
        raise UsageError(f"--top must be at least 1, got {args.top}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    sc = api.Scenario(scenario.with_overrides(scenario.load(args.scenario), args.set,
                                              args.scenario), args.scenario)
    crew = api.load_crew(args.crew, sc)
    crew_mod.check_overrides(args.set, crew)
    tty = sys.stderr.isatty()
    start = time.perf_counter()

    def report(done, total):
        sys.stderr.write(f"\r{done}/{total} orders  {time.perf_counter() - start:6.1f} s")
        sys.stderr.flush()
    result = api.lineup(sc, crew, workers=args.workers, progress=report if tty else None,
                        drive=args.drive)
    if tty:
        sys.stderr.write("\n")
    if args.json:
        print(output.dumps({k: result[k] for k in ("evaluated", "orders", "wall_time")}))
    else:
        print(format_lineup(result, args.top, crew.name, sc["boat"]["name"]))
    if result["failed"]:
        print(f"rowsim: {result['failed']} of {result['evaluated']} orders failed (listed last "
              "with --json, their reason in 'failure')", file=sys.stderr)
        return 1
    return 0


def format_lineup(result, top, crew_name, boat_name):
    """The best ``top`` orders and the best order's seat worth, as text."""
    rows = result["orders"][:top]
    lines = [f"{crew_name} in the {boat_name}: {result['evaluated']} seat orders, "
             f"{result['wall_time']:.1f} s; the best {len(rows)} (bow to stroke):",
             f"{'rank':>4}  {'V_X m/s':>8}  {'2000 m':>7}  {'behind s':>8}  {'steer N m':>9}  "
             f"{'eta':>6}  order"]
    for k, o in enumerate(rows, start=1):
        if o["mean_surge_velocity"] is None:
            lines.append(f"{k:>4}  failed: {o.get('failure')}  {', '.join(o['order'])}")
            continue
        m, sec = divmod(o["race_time_2000m"], 60.0)
        lines.append(f"{k:>4}  {o['mean_surge_velocity']:8.4f}  {int(m)}:{sec:04.1f}  "
                     f"{o['time_behind_best']:8.3f}  {o['steering_moment']:9.1f}  "
                     f"{o['energy_ratio']:6.3f}  {', '.join(o['order'])}")
    if result["seat_worth"]:
        lines.append("seat worth in the best order (s over 2000 m lost by the best swap "
                     "with another allowed seat):")
        for w in result["seat_worth"]:
            swaps = ", ".join(f"seat {s}: +{v:.3f}" for s, v in w["swapped_into"].items()
                              if v is not None) or "no allowed swap"
            worth = "-" if w["worth"] is None else f"{w['worth']:.3f} s"
            lines.append(f"  seat {w['seat']} {w['rower']}: {worth} ({swaps})")
    return "\n".join(lines)


def cmd_build_fmus(args):
    from . import fmu_build
    output.check_out(args.out)
    with output.writing(args.out):
        paths = fmu_build.build_all(args.out, fmi=args.fmi)
    for unit, p in paths.items():
        print(f"{unit}: {p}")
    return 0


def cmd_export_ssp(args):
    from . import cosim
    cosim.check_step(args.step)
    variants = parse_variants(args.variant)
    output.check_out(args.out, "file")
    b = load_boat(args.scenario, _with_drive(args.scenario, args.set, args.drive))
    boats = {name: load_boat(args.scenario, _with_drive(args.scenario, args.set + values, args.drive, name))
             for name, values in variants.items()}
    fmi = parse_fmi(args.fmi)
    with output.writing(args.out):
        cosim.export_ssp(b, args.out, fmu_dir=args.fmus, step=args.step or cosim.DEFAULT_STEP,
                         variants=boats, fmi=fmi)
    print(args.out)
    return 0


def parse_fmi(text):
    """2, 3 or {unit: version} from --fmi 2, 3 or UNIT=VERSION[,UNIT=VERSION...]."""
    from . import cosim
    if "=" not in text:
        try:
            return _fmi_version(text)
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"--fmi {exc}") from None
    out = {}
    for item in text.split(","):
        unit, _, version = item.strip().partition("=")
        if unit not in cosim.UNITS:
            raise UsageError(f"--fmi {text!r}: no unit {unit!r} (units: {', '.join(cosim.UNITS)})")
        try:
            out[unit] = _fmi_version(version.strip())
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"--fmi {unit}={exc}") from None
    return out


def _with_drive(path, sets, drive, name="default"):
    """``sets`` (KEY=VALUE texts), with drive "water" followed by the drive time
    the water asks for of that scenario (rowsim simulate --drive water) as the
    law's intercept and zero slopes, so that FMUs and other masters row it."""
    if drive != "water":
        return sets
    from . import api
    b = load_boat(path, sets)
    tau = api.simulate(api.Scenario(b.scenario, path), drive="water").drive_time
    print(f"rowsim: {name}: drive time from the water {tau:.4f} s (the law's {b.drive_time:.4f} s)",
          file=sys.stderr)
    return list(sets) + [f"technique.drive_time_intercept={tau!r}", "technique.drive_time_slope=0.0",
                         "technique.drive_time_rate_slope=0.0"]


def parse_variants(specs):
    """{name: ["KEY=VALUE", ...]} from --variant NAME:KEY=VALUE[,KEY=VALUE...] texts."""
    import re
    out = {}
    for spec in specs:
        name, sep, rest = spec.partition(":")
        if not sep or not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name):
            raise UsageError(f"--variant {spec!r}: expected NAME:KEY=VALUE[,KEY=VALUE...] with NAME "
                             f"of letters, digits, '_', '.', '-'")
        if name in out or name in ("default", "SystemStructure"):
            raise UsageError(f"--variant {spec!r}: the name {name!r} is "
                             + ("given twice" if name in out else "reserved"))
        values = [v.strip() for v in rest.split(",")] if rest.strip() else []
        if not values or any("=" not in v for v in values):
            raise UsageError(f"--variant {spec!r}: expected KEY=VALUE pairs after {name}:")
        out[name] = values
    return out


def cmd_export_fmu(args):
    from . import cosim, fmu_export
    cosim.check_step(args.step)
    output.check_out(args.out, "file")
    b = load_boat(args.scenario, _with_drive(args.scenario, args.set, args.drive))
    with output.writing(args.out):
        fmu_export.export_fmu(b, args.out, fmu_dir=args.fmus, step=args.step or cosim.DEFAULT_STEP)
    print(args.out)
    return 0


def cmd_force_curve(args):
    import rowsim
    d = rowsim.describe_force_curve(args.file, args.rig)
    if args.json:
        print(output.dumps(d))
        return 0
    if d["layout"] != "EmPower":
        print(f"{d['file']}: {d['layout']} curve, {d['samples']} samples over the drive from "
              f"{d['catch_angle']:g} to {d['finish_angle']:g} deg, peak {d['peak']:.1f} N")
        return 0
    print(f"{d['file']}: EmPower export ({args.rig}: strokes with a peak above {d['threshold']:g} N)"
          + _oarlock_settings(d))
    print(f"{'interval':>8} {'strokes':>7} {'rate':>5} {'boat m/s':>8} {'catch':>6} {'slip':>5} "
          f"{'finish':>6} {'wash':>5} {'peak N':>7} {'at deg':>6} {'work J':>7}")

    def cell(x, f):
        return "-" if x is None else format(x, f)

    for r in d["intervals"]:
        name = "all" if r["interval"] is None else str(r["interval"])
        if "strokes" in r:
            print(f"{name:>8} {r['strokes']:>7} {cell(r['stroke_rate'], '5.1f'):>5} "
                  f"{cell(r['boat_speed'], '8.2f'):>8} {r['catch']:6.1f} {r['slip']:5.1f} "
                  f"{r['finish']:6.1f} {r['wash']:5.1f} {r['peak']:7.1f} {r['peak_angle']:6.1f} "
                  f"{cell(r['work'], '7.1f'):>7}")
        if "refused" in r:
            print(f"{name:>8}  no curve: {r['refused']}")
    if d["intervals_left_out"]:
        print(f"({d['intervals_left_out']} more intervals not listed)")
    print("(medians over each interval's strokes; deg; rate /min; `interval = N` in a crew file "
          "rows that interval's curve)")
    return 0


def cmd_posture(args):
    from . import api
    sc = api.Scenario(scenario.with_overrides(scenario.load(args.scenario), args.set, args.scenario),
                      args.scenario)
    p = api.posture(sc)
    if args.json:
        print(output.dumps(p))
        return 0
    print("seat  shin at catch  knee at catch  knee at finish  elbow at catch  elbow at finish (deg)")
    for r in p["seats"]:
        print(f"{r['seat']:4d}  {r['shin_angle_catch']:13.1f}  {r['knee_angle_catch']:13.1f}  "
              f"{r['knee_angle_finish']:14.1f}  {r['elbow_angle_catch']:14.1f}  {r['elbow_angle_finish']:15.1f}")
    f, legs = p["file"], p["legs"]
    print(f"legs for shins at 91.6 deg at the catch and the knee at 170 deg at the finish: "
          f"technique.ankle_offset_catch = {legs['ankle_offset_catch']:.4f} m (file {f['ankle_offset_catch']:.4f}), "
          f"technique.slide = {legs['slide']:.4f} m (file {f['slide']:.4f})")
    return 0


def cmd_calibrate(args):
    from . import api, crew as crew_mod
    from .calibrate import MAX_TARGET, MIN_TARGET, calibrate_drag
    if args.order and not args.crew:
        raise UsageError("--order seats a --crew")
    measured = args.target.strip().lower() == "measured"
    if measured and not args.crew:
        raise UsageError("--target measured takes the boat speed of a --crew file's EmPower exports")
    if not measured:
        try:
            target = float(args.target)
        except ValueError:
            raise UsageError(f"--target must be a speed in m/s or 'measured', got {args.target!r}") from None
        if not (MIN_TARGET <= target <= MAX_TARGET):
            raise UsageError(f"--target must be a speed from {MIN_TARGET:g} to {MAX_TARGET:g} m/s, "
                             f"got {target:g}")
    b = load_boat(args.scenario, args.set)
    data, extra = b.scenario, {}
    if args.crew:
        crew = api.load_crew(args.crew, api.Scenario(data, args.scenario))
        crew_mod.check_overrides(args.set, crew)
        data = dict(api.seat_crew(api.Scenario(data, args.scenario), crew, args.order))
        if measured:
            target = crew_mod.measured_speed(crew)
            if not MIN_TARGET <= target <= MAX_TARGET:
                raise ScenarioError(crew.path, "rower", f"the exports' boat speed, {target:.6g} m/s, is "
                                                        f"no speed to calibrate to ({MIN_TARGET:g} to "
                                                        f"{MAX_TARGET:g} m/s)")
        extra = {"crew": crew.name, "cadence": float(data["technique"]["cadence"]),
                 "cadence_source": crew.cadence_source or "boat file"}
    speed = None
    if args.drive == "water":
        drive_time.check_blade(data, args.scenario)
        speed = lambda sc: api.simulate(api.Scenario(sc, args.scenario),  # noqa: E731
                                        drive="water").mean_surge_velocity
    scale, v, hist, converged = calibrate_drag(
        data, target, speed=speed,
        report=lambda s, v: sys.stderr.write(f"drag_scale {s:.5f}: V_X {v:.5f} m/s\n"))
    print(output.dumps({"drag_scale": scale, "mean_surge_velocity": v, "drive": args.drive,
                        "target": target, "target_source": "measured" if measured else "given", **extra,
                        "converged": converged, "history": [list(h) for h in hist]}))
    if not converged:
        print(f"rowsim: drag_scale not converged in {len(hist)} runs (V_X {v:.5f} m/s against "
              f"{target:g})", file=sys.stderr)
        return 1
    return 0


def cmd_hull(args):
    from . import hull_bem
    data = scenario.with_overrides(scenario.load(args.scenario, check_coefficients=False),
                                   args.set, args.scenario, check_coefficients=False)
    if args.panels_length < 4 or args.panels_girth < 4 or args.panels_girth % 2:
        raise UsageError("--panels-length must be >= 4 and --panels-girth an even number >= 4")
    if args.panels_length * args.panels_girth > hull_bem.MAX_PANELS:
        raise UsageError(f"--panels-length x --panels-girth must be at most {hull_bem.MAX_PANELS} "
                         f"panels (the solver's dense matrices grow as its square), got "
                         f"{args.panels_length * args.panels_girth}")
    cadences = hull_bem.CADENCES
    if args.cadences:
        try:
            cadences = [float(c) for c in args.cadences.split(",")]
        except ValueError:
            raise UsageError(f"--cadences: expected numbers separated by commas, got {args.cadences!r}")
        if not all(math.isfinite(c) and 0.0 < c <= 120.0 for c in cadences):
            raise UsageError(f"--cadences: every cadence must be above 0 and at most 120 strokes/min, "
                             f"got {args.cadences!r}")
        if len(set(cadences)) < 2 or len(set(cadences)) != len(cadences):
            raise UsageError(f"--cadences needs at least two different cadences, each once, "
                             f"got {args.cadences!r}")
    out = args.out or data["hydrodynamics"].get("coefficients") or hull_bem.default_path(args.scenario)
    output.check_out(out, "file", "--out" if args.out else "the coefficients file")
    result = hull_bem.compute(data, args.panels_length, args.panels_girth, cadences=cadences,
                              boat_file=args.scenario,
                              report=lambda m: sys.stderr.write(m + "\n"))
    with output.writing(out):
        hull_bem.write(result, out)
    if args.json:
        print(output.dumps({**hull_bem.summary_json(result), "data_file": out}))
    else:
        k = result["stroke_index"]
        A, B, K = (np.array(result[n][k]) if n != "hydrostatic_stiffness" else np.array(result[n])
                   for n in ("added_mass", "radiation_damping", "hydrostatic_stiffness"))
        print(f"{out}: Capytaine {result['solver']['version']}, {result['mesh']['immersed_panels']} "
              f"immersed panels, {len(result['frequencies'])} frequencies, "
              f"{result['wall_time']:.1f} s")
        print(f"at {result['cadences'][k]:g} /min (omega {result['frequencies'][k]:.4f} rad/s): "
              f"A11 {A[0, 0]:.3f} A22 {A[1, 1]:.2f} A33 {A[2, 2]:.2f} kg, A55 {A[4, 4]:.2f} kg m^2; "
              f"B33 {B[2, 2]:.2f} kg/s; K33 {K[2, 2]:.1f} N/m, K44 {K[3, 3]:.2f} N m/rad, "
              f"K55 {K[4, 4]:.1f} N m/rad")
        print(f"displaced volume {result['displaced_volume']:.5f} m^3 (design "
              f"{result['design_volume']:.5f}), wetted area {result['wetted_area']:.4f} m^2")
    return 0


def main(argv=None):
    previous = _on_sigterm(_terminate)
    try:
        args = _parser().parse_args(argv)
        with quiet_numerics():
            return {"simulate": cmd_simulate, "calibrate": cmd_calibrate, "lineup": cmd_lineup,
                    "posture": cmd_posture, "force-curve": cmd_force_curve,
                    "race": cmd_race,
                    "build-fmus": cmd_build_fmus, "export-ssp": cmd_export_ssp,
                    "export-fmu": cmd_export_fmu,
                    "study": cmd_study, "hull": cmd_hull,
                    "validate": cmd_validate}[args.command](args)
    except RowsimError as exc:
        print(one_line(f"rowsim: {exc.headline}{exc}"), file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt as exc:
        print(f"rowsim: {'terminated' if isinstance(exc, Terminated) else 'interrupted'}", file=sys.stderr)
        return _interrupted(exc)
    except BrokenPipeError:
        # the reader of stdout went away (``rowsim simulate --json | head -1``):
        # point stdout at /dev/null so that the interpreter's last flush is quiet
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
            pass
        print("rowsim: error: standard output was closed before all output was written",
              file=sys.stderr)
        return 1
    finally:
        _on_sigterm(previous)


def one_line(text):
    """``text`` with its control characters escaped (a file name with a newline in
    it, a value quoted from a file), so that an error is one line on stderr."""
    return re.sub(r"[\x00-\x1f\x7f]", lambda m: repr(m.group())[1:-1], text)


@contextlib.contextmanager
def quiet_numerics():
    """No numpy floating-point RuntimeWarnings on stderr: a run that overflows or
    makes NaN is detected and reported as one line (SimulationDiverged, a
    failed sample), and the warnings' lines would bury it."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def _on_sigterm(handler):
    """Install ``handler`` for SIGTERM (main thread only); returns the one it replaces."""
    import signal
    import threading
    if handler is None or threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, handler)


def entry():
    """The ``rowsim`` command: ``main``, then the exit status.

    Once an FMU's library was loaded into this process (``--engine cosim``,
    ``study --backend fmu``), the process ends with os._exit after flushing
    its output: a PythonFMU's runtime sometimes aborts the interpreter's
    teardown after its instances were freed (glibc heap check, exit -6,
    NTNU-IHB/PythonFMU issue 228), which would turn a finished run or a
    one-line error into a crash. Every file is written and closed by then.
    """
    code = main()
    # only a process that ran FMUs has imported the master (importing it here
    # would load fmpy, some 0.05-0.3 s, into every other command)
    master = sys.modules.get(__package__ + ".master")
    if master is not None and master.NATIVE_FMU_LOADED:
        import atexit
        import logging
        atexit._run_exitfuncs()
        logging.shutdown()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code if isinstance(code, int) else 1)
    # The interpreter's last garbage collections at exit walk every object that
    # numpy, scipy and matplotlib made: 0.1-0.15 s of each command's end. Every
    # file is written and closed by now (outputs through with-blocks and atomic
    # renames, the study's store closed, pools and children joined), so the
    # objects are frozen out of them (gc.freeze; reference counting still frees
    # what it frees, and atexit handlers and weakref finalizers still run).
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    entry()
