"""The ``rowsim`` command line.

    rowsim simulate SCENARIO [--json] [--out DIR] [--set key=value ...]
    rowsim calibrate SCENARIO --target V_X [--set key=value ...]
    rowsim study STUDY [--out DIR] [--json] [--workers N]
                       [--executor pool|dask] [--scheduler tcp://HOST:PORT]
    rowsim study --report-only DIR

Bad input: one line on stderr naming the file and the key, exit status 2.
A diverging simulation: exit status 1 with when and which quantity.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time

import numpy as np

from . import boat as boat_mod, metrics, output, reference, scenario
from .scenario import ScenarioError
from .dask_executor import ClusterError
from .study import StudyFailed


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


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
    s.add_argument("--engine", choices=["reference"], default="reference",
                   help="simulation engine (default: reference)")
    c = sub.add_parser("calibrate", help="fit hydrodynamics.drag_scale to a target mean speed")
    c.add_argument("scenario")
    c.add_argument("--target", type=float, required=True, help="target V_X, m/s")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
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
    return p


def cmd_study(args):
    from . import study
    if args.report_only:
        path, summary = study.report_only(args.report_only)
        print(json.dumps(summary, indent=2) if args.json else f"report rebuilt: {path}")
        return 0
    if not args.study:
        raise UsageError("study: give a study file or --report-only DIR")
    if args.scheduler and args.executor != "dask":
        raise UsageError("study: --scheduler needs --executor dask")
    if args.scheduler and args.workers:
        raise UsageError("study: --workers sizes a local pool or LocalCluster; a cluster at "
                         "--scheduler has its own workers")
    try:
        summary, folder = study.run_study(args.study, args.out, args.workers,
                                          executor=args.executor, scheduler=args.scheduler)
    except KeyboardInterrupt:
        print("rowsim: interrupted; finished samples are saved, run the same command again to resume",
              file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for out, e in summary["outputs"].items():
            print(f"{out}: mean {e['mean']:.5g} {e['unit']}, std {e['std']:.3g}, order {e['order']} "
                  f"(LOO error {e['error']:.2e})")
            for n, v in e["sensitivities"].items():
                print(f"    d/d {n}: {v:+.4g} {e['sensitivity_units'][n]}")
        print(f"{summary['samples']} samples, {summary['failed']} failed, "
              f"{summary['wall_time']:.1f} s; report in {folder}/report.md")
    if summary["failed"] > 0.01 * summary["samples"]:
        print(f"rowsim: {summary['failed']} of {summary['samples']} samples failed (more than 1 %)",
              file=sys.stderr)
        return 1
    return 0


def load_boat(path, overrides):
    """Validated scenario and built units; bad input raises ScenarioError."""
    data = scenario.with_overrides(scenario.load(path), overrides, path)
    b = boat_mod.build(data)
    try:
        b.rowers.check_reach()
    except ValueError as exc:
        raise ScenarioError(path, "technique", str(exc)) from None
    return b


def _progress(enabled):
    if not enabled:
        return None
    start = time.perf_counter()

    def report(k, v):
        sys.stderr.write(f"\rstroke {k:3d}  mean surge velocity {v:.4f} m/s  "
                         f"{time.perf_counter() - start:6.1f} s")
        sys.stderr.flush()
    return report


def cmd_simulate(args):
    b = load_boat(args.scenario, args.set)
    system = reference.CoupledSystem(b)
    tty = sys.stderr.isatty()
    wall = time.perf_counter()
    run = reference.simulate(b, system, progress=_progress(tty))
    if tty:
        sys.stderr.write("\n")
    perf = metrics.performance(run, b.hull.radii_of_gyration, b.period)
    balance = force_balance(system, run)
    result = {
        "boat": b.scenario["boat"]["name"],
        **{k: perf[k] for k in ("mean_surge_velocity", "energy_ratio", "race_time_2000m")},
        "t1": run.t1, "t2": run.t2, "stop_time": run.t2,
        "step_size": run.t2 / run.steps, "steps": run.steps,
        "engine": "reference", "method": b.scenario["simulation"]["method"],
        "strokes": len(run.stroke_speeds), "stroke_period": b.period, "drive_time": b.drive_time,
        **balance,
        "rms_translational_velocity": perf["rms_translational_velocity"],
        "rms_rotational_velocity": perf["rms_rotational_velocity"],
    }
    if args.json:
        result["wall_time"] = time.perf_counter() - wall
        print(json.dumps(result, indent=2))
        return 0
    folder = write_outputs(args.out, b, system, run)
    result["wall_time"] = time.perf_counter() - wall
    print(summary(result, folder))
    return 0


def force_balance(system, run, per_stroke=200):
    """Cycle means over the window: blade thrust and resistance along global X."""
    t = metrics.window_samples(run, per_stroke, system.boat.period)
    y = run.state(t)
    thrust, resistance, coeff = [], [], []
    for ti, yi in zip(t, y):
        o = system.outputs(ti, yi)
        thrust.append((o["rotation"] @ o["oar"]["force"])[0])
        resistance.append(o["water"]["resistance"] * o["rotation"][0, 0])
        coeff.append(system.boat.hydrodynamics.resistance_per_speed_squared(o["water"]))
    return {"mean_blade_thrust": float(np.mean(thrust)),
            "mean_resistance": float(np.mean(resistance)),
            "resistance_per_speed_squared": float(np.mean(coeff))}


def write_outputs(out, b, system, run):
    """CSV and PNGs into ``out``, written in a temporary folder and moved in whole."""
    if out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        name = b.scenario["boat"]["name"].replace("/", "-")
        out = os.path.join("runs", f"{name}-{stamp}")
    parent = os.path.dirname(os.path.abspath(out))
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(dir=parent, prefix=".rowsim-")
    try:
        names, units, data = output.time_series(system, run, b.scenario["simulation"]["output_rate"])
        output.write_csv(os.path.join(tmp, "timeseries.csv"), names, units, data)
        output.write_plots(tmp, names, data, max(run.t2 - 5 * b.period, 0.0))
        if os.path.isdir(out):
            for f in os.listdir(tmp):
                os.replace(os.path.join(tmp, f), os.path.join(out, f))
            os.rmdir(tmp)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def summary(r, folder):
    m, s = divmod(r["race_time_2000m"], 60.0)
    return "\n".join([
        f"{r['boat']}: mean surge velocity {r['mean_surge_velocity']:.3f} m/s, "
        f"2000 m in {int(m)}:{s:04.1f}, energy ratio {r['energy_ratio']:.3f}",
        f"averaged over t = {r['t1']:.2f} .. {r['t2']:.2f} s ({r['strokes']} strokes simulated, "
        f"stroke period {r['stroke_period']:.3f} s, drive {r['drive_time']:.3f} s)",
        f"cycle-mean blade thrust {r['mean_blade_thrust']:.1f} N, resistance "
        f"{r['mean_resistance']:.1f} N, R/u^2 {r['resistance_per_speed_squared']:.2f} N s^2/m^2",
        f"wall time {r['wall_time']:.1f} s; time series and plots in {folder}/",
    ])


def cmd_calibrate(args):
    from .calibrate import calibrate_drag
    b = load_boat(args.scenario, args.set)
    scale, v, hist = calibrate_drag(
        b.scenario, args.target,
        report=lambda s, v: sys.stderr.write(f"drag_scale {s:.5f}: V_X {v:.5f} m/s\n"))
    print(json.dumps({"drag_scale": scale, "mean_surge_velocity": v,
                      "history": [list(h) for h in hist]}, indent=2))
    return 0


def main(argv=None):
    try:
        args = _parser().parse_args(argv)
        return {"simulate": cmd_simulate, "calibrate": cmd_calibrate,
                "study": cmd_study}[args.command](args)
    except UsageError as exc:
        print(f"rowsim: error: {exc}", file=sys.stderr)
        return 2
    except ScenarioError as exc:
        print(f"rowsim: error: {exc}", file=sys.stderr)
        return 2
    except ClusterError as exc:
        print(f"rowsim: error: {exc}", file=sys.stderr)
        return 2
    except StudyFailed as exc:
        print(f"rowsim: study failed: {exc}", file=sys.stderr)
        return 1
    except reference.SimulationDiverged as exc:
        print(f"rowsim: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("rowsim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
