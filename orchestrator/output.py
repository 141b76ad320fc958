"""Write a run's time series (CSV) and figures (PNG) into an output folder."""
from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import tempfile
import time

import numpy as np

COLUMNS = [
    ("time", "s"), ("surge", "m"), ("sway", "m"), ("heave", "m"),
    ("yaw", "rad"), ("pitch", "rad"), ("roll", "rad"),
    ("surge_velocity", "m/s"), ("sway_velocity", "m/s"), ("heave_velocity", "m/s"),
    ("roll_rate", "rad/s"), ("pitch_rate", "rad/s"), ("yaw_rate", "rad/s"),
]


def time_series(system, run, rate):
    """Sampled states and unit outputs over the whole run at ``rate`` Hz."""
    t = np.arange(0.0, run.t2, 1.0 / rate)
    y = run.state(t)
    rows = []
    n_oar = system.boat.oars.oarlock_position.shape[0]
    for ti, yi in zip(t, y):
        out = system.outputs(ti, yi)
        wb = out["angular_velocity_boat"]
        rows.append(np.concatenate([[ti], yi[:9], wb, out["oar"]["oarlock_force"][:, 0],
                                    out["oar"]["oarlock_force"][:, 2], out["crew"]["oar_angle"],
                                    [out["water"]["resistance"], out["water"]["wetted_area"]]]))
    names = [c for c, _ in COLUMNS]
    units = [u for _, u in COLUMNS]
    for kind, unit in (("oarlock_force_x", "N"), ("oarlock_force_z", "N"), ("oar_angle", "rad")):
        names += [f"{kind}_{i + 1}" for i in range(n_oar)]
        units += [unit] * n_oar
    names += ["resistance", "wetted_area"]
    units += ["N", "m^2"]
    return names, units, np.array(rows)


def write_csv(path, names, units, data):
    """Write atomically: a temporary file renamed into place."""
    d = os.path.dirname(path) or "."
    fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
    with os.fdopen(fd, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([f"{n} [{u}]" for n, u in zip(names, units)])
        w.writerows(data.tolist())
    os.replace(tmp, path)


_plotter = None      # start_plotter's child: (process, connection), or None
PLOTTER_TIMEOUT = 60.0   # s a plotter child may take for the five figures (0.5 s here)


def start_plotter():
    """Fork a child that imports matplotlib now and then draws ``write_plots``'
    figures when asked. ``rowsim simulate`` starts it before it simulates, so
    that the import (0.4 s) runs on the core the simulation leaves free. One
    at a time; without fork it does nothing, and write_plots draws here."""
    global _plotter
    if _plotter is None:
        from .parent_watch import fork_child
        _plotter = fork_child(_plot_in_child, duplex=True)


def _plot_in_child(conn):
    try:
        pyplot()
        conn.send(_draw_plots(*conn.recv()))
    except BaseException:         # noqa: BLE001 (the parent draws them itself)
        with contextlib.suppress(Exception):
            conn.send(None)
    finally:
        conn.close()


def pyplot():
    """matplotlib.pyplot on the Agg backend (files only, no display)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def write_plots(folder, names, data, t_from):
    """surge velocity, heave, pitch, roll and oarlock forces over the last
    strokes: PNG files in ``folder``, their paths. Drawn by start_plotter's
    child if one waits (and here if it fails, or does not answer within
    PLOTTER_TIMEOUT)."""
    global _plotter
    child, _plotter = _plotter, None
    if child is not None:
        from .parent_watch import child_result
        with contextlib.suppress(OSError, ValueError):      # a child gone: drawn here
            child[1].send((folder, names, data, t_from))
        paths, _ = child_result(child, timeout=PLOTTER_TIMEOUT)
        if paths is not None:
            return paths
    return _draw_plots(folder, names, data, t_from)


def _draw_plots(folder, names, data, t_from):
    plt = pyplot()
    col = {n: i for i, n in enumerate(names)}
    sel = data[:, 0] >= t_from
    t = data[sel, 0]
    panels = [("surge_velocity", "surge velocity [m/s]", 1.0),
              ("heave", "heave [mm]", 1e3), ("pitch", "pitch [deg]", 180 / np.pi),
              ("roll", "roll [deg]", 180 / np.pi)]
    paths = []
    for key, label, k in panels:
        fig, ax = plt.subplots(figsize=(7, 3))
        ax.plot(t, data[sel, col[key]] * k)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        p = os.path.join(folder, f"{key}.png")
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    fig, ax = plt.subplots(figsize=(7, 3))
    for n in names:
        if n.startswith("oarlock_force_x_"):
            ax.plot(t, data[sel, col[n]], label=f"oarlock {n.rsplit('_', 1)[1]} X")
        if n.startswith("oarlock_force_z_"):
            ax.plot(t, data[sel, col[n]], "--", label=f"oarlock {n.rsplit('_', 1)[1]} Z")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("oarlock force [N]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    p = os.path.join(folder, "oarlock_forces.png")
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    return paths


def finite(obj):
    """``obj`` with every non-finite float (nan, inf) replaced by None, through
    dicts, lists and tuples: JSON has no NaN or Infinity, and a reader of
    rowsim's JSON (a coach's script, another tool) need not know Python's
    extension (a leave-one-out error of an output no input moves is inf).

    >>> finite({"a": float("inf"), "b": [1.0, float("nan")], "c": "x"})
    {'a': None, 'b': [1.0, None], 'c': 'x'}
    """
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj


def dumps(obj):
    """Strict JSON text of ``obj`` (``finite``), indented as rowsim prints it."""
    return json.dumps(finite(obj), indent=2, allow_nan=False)


def check_out(path, kind="folder", option="--out"):
    """Refuse, before any work is done, an output that could not be written
    (UsageError, exit 2): ``kind`` "folder" (written whole, its parents made
    as needed) or "file" (in a folder that exists). A folder asked for where a file is (or the other
    way round) is refused, and so is a place where no file can be made: the
    nearest existing folder on the way is probed with a temporary file,
    which is gone again at once (``os.access`` says yes to root on a
    read-only or virtual file system)."""
    from .errors import UsageError
    if path is None:
        return
    full = os.path.abspath(path)
    if kind == "folder" and os.path.exists(full) and not os.path.isdir(full):
        raise UsageError(f"{option} {path}: exists and is not a folder")
    if kind == "file" and os.path.isdir(full):
        raise UsageError(f"{option} {path}: is a folder; name the file to write")
    probe = full if kind == "folder" and os.path.isdir(full) else os.path.dirname(full)
    if kind == "file" and not os.path.isdir(probe):
        raise UsageError(f"{option} {path}: no folder {probe} to write it in")
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise UsageError(f"{option} {path}: {probe} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=probe, prefix=".rowsim-probe-"):
            pass
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write in {probe} "
                         f"({exc.strerror or type(exc).__name__})") from None


@contextlib.contextmanager
def writing(path):
    """Report an OSError while writing ``path`` (a full disk, a folder removed
    under the run) as StorageError (exit 2), one line naming it."""
    from .errors import StorageError
    try:
        yield
    except OSError as exc:
        raise StorageError(path, f"cannot write ({exc.strerror or exc})") from None


@contextlib.contextmanager
def replacing(path):
    """Write the file ``path`` whole or not at all: yields a temporary path
    beside it (``path`` + ".tmp") for the caller to write, which then replaces
    ``path``; on any failure (an error, Ctrl-C) the temporary file is removed."""
    tmp = str(path) + ".tmp"
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)            # nothing half-written is left beside the file
        raise


def write_folder(out, fill):
    """Write the folder ``out`` whole: ``fill(folder)`` writes its files into a
    temporary folder beside it, which then replaces ``out`` (or its files join
    an existing ``out``), so an interrupted write leaves nothing half-written.
    Returns ``out``."""
    parent = os.path.dirname(os.path.abspath(out))
    with writing(out):
        os.makedirs(parent, exist_ok=True)
        tmp = tempfile.mkdtemp(dir=parent, prefix=".rowsim-")
        try:
            fill(tmp)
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


def write_outputs(out, boat, names, units, data, t_plots):
    """timeseries.csv and the PNG plots (from ``t_plots`` s on) into folder ``out``
    (default runs/NAME-TIME), written whole (``write_folder``). Returns the
    folder."""
    if out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        name = boat.scenario["boat"]["name"].replace("/", "-")
        out = os.path.join("runs", f"{name}-{stamp}")

    def fill(folder):
        write_csv(os.path.join(folder, "timeseries.csv"), names, units, data)
        write_plots(folder, names, data, t_plots)

    return write_folder(out, fill)
