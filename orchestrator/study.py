"""The study runner: sample the uncertain inputs, run every boat, fit
polynomial chaos expansions and report what each input is worth (model.md
section 7).

This module is the orchestration; each piece is its own module:
study_definition (``load_study``: the study file and its validation),
study_store (``Store``: the SQLite record of every sample), study_evaluation
(one chunk of samples through the batched engine or the FMUs),
study_executors (chunks on a local process pool, the progress bar) and
dask_executor (chunks on a Dask cluster), study_analysis (expansions, choice
of order, sensitivities, Sobol indices, equivalences) and study_report
(figures and Markdown).
"""
from __future__ import annotations

import json
import os
import shutil
import time

import numpy as np

from . import output, study_analysis, study_definition, study_evaluation, study_executors
from .errors import ClusterError, ScenarioError, StorageError, StudyFailed, UsageError  # noqa: F401 (StudyFailed: raised by the analysis, importable from here)
from .study_definition import OUTPUTS, load_study  # noqa: F401 (load_study: importable from here)
from .study_store import Store

BACKENDS = ("batch", "fmu")


def run_samples(st, store, workers=None, progress=None, executor="pool", scheduler=None,
                backend="batch"):
    """Evaluate every sample not yet in the store, in chunks, streaming results in.

    executor "pool": a local process pool of ``workers`` processes (default one
    per core). executor "dask": the Dask scheduler at ``scheduler`` or, without
    one, a LocalCluster of ``workers`` processes (orchestrator.dask_executor).
    Either way this process alone writes the store, one transaction per chunk.
    backend "batch": chunks through the batched engine; "fmu": each sample
    through the FMUs (built once here, shared by the local workers).
    """
    check_choices(executor, backend)
    check_drive(st, backend)
    if backend == "fmu":
        import tempfile
        from . import fmu_build
        with tempfile.TemporaryDirectory(prefix="rowsim-fmus-") as fmu_dir:
            fmu_build.build_all(fmu_dir)
            return _run(st, store, workers, progress, executor, scheduler,
                        study_evaluation.evaluate_chunk_fmu, (fmu_dir,), cap=1)
    # the inputs' means and standard deviations: where and over what range the
    # batched engine expands its first guesses
    engine = dict(st["engine"], centre={i["key"]: float(i["mean"]) for i in st["inputs"]},
                  spread={i["key"]: float(i["std"]) for i in st["inputs"]})
    if executor == "pool" and _pool_processes(st, store, workers) > 1:
        # once here rather than once in every forked worker (one process
        # computes it once anyway), in a child while this process imports the
        # report's modules on the core the centre leaves free
        study_evaluation.prepare_beside(st["scenario_data"], [i["key"] for i in st["inputs"]], engine,
                                        _prepare_report)
    return _run(st, store, workers, progress, executor, scheduler,
                study_evaluation.evaluate_chunk, (engine,))


def _pool_processes(st, store, workers):
    """How many processes the local pool will run the samples still to do on."""
    workers = workers or os.cpu_count() or 1
    todo = st["samples"] - len(store.done())
    return min(workers, len(study_executors.chunks(list(range(todo)), st["engine"]["chunk"], workers)))


def _run(st, store, workers, progress, executor, scheduler, evaluate, extra, cap=None):
    from .sampling import sample
    cap = cap or st["engine"]["chunk"]
    n = st["samples"]
    xi, x = sample(study_definition.distributions(st), n, st["sampler"], st["seed"])
    keys = [i["key"] for i in st["inputs"]]
    done = store.done()
    todo = [i for i in range(n) if i not in done]
    finished = n - len(todo)
    if not todo:
        if progress:
            progress(finished, n)
        return

    def finish(c, result):
        nonlocal finished
        v, eta, f = result[:3]
        try:
            store.write(c, x[c], v, eta, f, result[3] if len(result) > 3 else None)
        except OSError as exc:            # a full disk or a folder gone read-only
            raise StorageError(store.folder, f"cannot store samples ({exc.strerror or exc}); the "
                                             "samples stored before are kept, rerun to resume") from None
        finished += len(c)
        if progress:
            progress(finished, n)

    study_executors.run_chunks(evaluate, todo, cap, lambda c: (st["scenario_data"], keys, x[c], *extra),
                               finish, executor, workers, scheduler, meanwhile=_prepare_report,
                               # the bar's first line once the executor is there (not
                               # before a Dask scheduler that cannot be reached)
                               ready=(lambda: progress(finished, n)) if progress else None)


def _prepare_report():
    """Import the report's plotting modules (matplotlib: 0.3-1.4 s),
    scipy.special (the samples' normal quantiles, orchestrator/sampling.py:
    0.3-0.6 s) and scipy.linalg (the fit, orchestrator/pce.py) while a child computes the centre
    (study_evaluation.prepare_beside) or, where none does, while the workers
    simulate (study_executors.run_pool's ``meanwhile``: then nothing is left
    to import)."""
    import scipy.linalg  # noqa: F401 (imported for what comes after: the fit)
    import scipy.special  # noqa: F401
    from . import study_report
    study_report._plt()


def check_drive(st, backend):
    """ScenarioError naming the study file's engine.drive when its "water"
    meets a backend that cannot find the drive time (the FMUs), and its crew
    when the FMUs cannot carry it (a seated crew's per-seat statures, arcs
    and measured curves are no FMU parameters)."""
    if backend == "fmu" and st["engine"]["drive"] == "water":
        raise ScenarioError(st["path"], "engine.drive", '"water" runs on the batched engine '
                                                        "(--backend batch), not the FMUs")
    if backend == "fmu" and "crew" in st:
        raise ScenarioError(st["path"], "crew", "a crew's study runs on the batched engine "
                                                "(--backend batch), not the FMUs")


def check_choices(executor, backend):
    """UsageError unless ``executor`` and ``backend`` are known and go together."""
    if executor not in study_executors.EXECUTORS:
        raise UsageError(f"study: executor must be one of {', '.join(study_executors.EXECUTORS)}, "
                         f"got {executor!r}")
    if backend not in BACKENDS:
        raise UsageError(f"study: backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "fmu" and executor != "pool":
        raise UsageError("study: the fmu backend runs on the local process pool only (--executor pool)")


def _write_json(path, data):
    """Write JSON whole or not at all (output.replacing)."""
    with output.replacing(path) as tmp, open(tmp, "w") as fh:
        fh.write(output.dumps(data))


def run_study(study_path, out=None, workers=None, progress=True, executor="pool", scheduler=None,
              backend="batch"):
    """Load, run (resuming), fit and report. Returns (summary, folder).

    ``executor`` and ``scheduler`` choose where the samples run, ``backend``
    how: "batch" (the batched engine) or "fmu" (every sample through the
    FMUs); a study folder holds the results of one backend only (run_samples).
    """
    start = time.perf_counter()
    check_choices(executor, backend)         # before anything is read or written
    st = load_study(study_path)
    check_drive(st, backend)                 # before the folder is made
    folder = out or os.path.join("runs", os.path.splitext(os.path.basename(study_path))[0])
    # the store holds the folder's lock (study_store.lock_folder) until the
    # report is written, so a second study into the folder is refused throughout
    created = not os.path.exists(folder)
    store = Store(folder, study_definition.fingerprint(st) + ("" if backend == "batch" else f":{backend}"),
                  study_path)
    discard = False
    try:
        store.save_study(study_definition.public(st))
        bar = study_executors.ProgressBar() if progress else None
        t_sim = time.perf_counter()
        run_samples(st, store, workers, bar, executor, scheduler, backend)
        rows = store.results()
        fallbacks = len(store.fallbacks())
        t_fit = time.perf_counter()
        summary, expansions = study_analysis.analyse(st, rows)
        t_report = time.perf_counter()
        summary["failures"] = study_analysis.failures(rows)
        summary["fallbacks"] = fallbacks
        summary["drive"] = st["engine"]["drive"]        # which drive time the samples rowed at
        if "crew" in st:                                 # the crew seated, bow first
            summary["crew"] = {"file": st["crew"], "order": st["crew_order"]}
        try:
            write_report_from(folder, st, summary, expansions, rows, wall_time=t_report - start)
            end = time.perf_counter()
            summary["wall_time"] = end - start
            summary["timings"] = {"setup": t_sim - start, "simulation": t_fit - t_sim,
                                  "fit": t_report - t_fit, "report": end - t_report}
            _write_json(os.path.join(folder, "expansions.json"), expansions)
            _write_json(os.path.join(folder, "summary.json"), summary)
        except OSError as exc:
            raise StorageError(folder, f"cannot write the results ({exc.strerror or exc}); every "
                                       "sample is stored, rerun to write them") from None
    except ClusterError:
        # a cluster that cannot run the study, found before any sample ran: the
        # folder this run made is taken away again (nothing half-written)
        discard = created and not store.results()
        raise
    finally:
        store.close()
        if discard:
            shutil.rmtree(folder, ignore_errors=True)
    return summary, folder


def write_report_from(folder, st, summary, expansions, rows, wall_time=None):
    """Figures and report.md from the stored samples (the store's rows) and the fit."""
    from .study_report import write_report
    ok = [r for r in rows if r["status"] == "ok"]
    samples = {out: np.array([r[out] for r in ok]) for out in OUTPUTS}
    wall = summary.get("wall_time", wall_time)
    return write_report(folder, st, summary, expansions, samples, wall)


def report_only(folder):
    """Rebuild the report from a study folder's saved expansions and samples."""
    for name in ("summary.json", "expansions.json", "study.sqlite"):
        if not os.path.exists(os.path.join(folder, name)):
            raise ScenarioError(folder, None, f"no {name} here: not a finished study folder")
    import sqlite3
    what = None
    try:
        what = "summary.json"
        with open(os.path.join(folder, what), "rb") as fh:
            summary = json.loads(fh.read().decode("utf-8"))
        if not isinstance(summary, dict):
            raise ValueError("expected a JSON object")
        what = "expansions.json"
        with open(os.path.join(folder, what), "rb") as fh:
            expansions = json.loads(fh.read().decode("utf-8"))
        if not isinstance(expansions, dict):
            raise ValueError("expected a JSON object")
        what = "study.sqlite"
        store = Store.open(folder)
        try:
            st = store.study()
            rows = store.results()
        finally:
            store.close()
        what = "the saved study"
        return write_report_from(folder, st, summary, expansions, rows), summary
    except (ValueError, KeyError, TypeError, AttributeError, IndexError, sqlite3.Error) as exc:
        # a file of the folder that is not what rowsim wrote there (edited, cut short)
        raise ScenarioError(os.path.join(folder, what) if what != "the saved study" else folder, None,
                            f"cannot rebuild the report from {what} ({type(exc).__name__}: {exc}); "
                            "rerun the study into a new folder") from None
