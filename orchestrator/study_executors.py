"""Where a study's chunks run: a local process pool or a Dask cluster, and the progress bar.

A study's samples are cut into consecutive chunks (``chunks``: at most the
study's ``[engine] chunk``, at least one chunk per worker); ``run_chunks``
evaluates them on an executor, "pool" (``run_pool``, one process per core by
default) or "dask" (orchestrator/dask_executor.py), and calls
``finish(chunk, result)`` in this process as each completes, so this process
alone writes the store.
"""
from __future__ import annotations

import math
import os
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from . import parent_watch

EXECUTORS = ("pool", "dask")


def chunks(todo, cap, workers):
    """Consecutive chunks of at most ``cap`` samples, at least one per worker."""
    chunk = max(1, min(cap, math.ceil(len(todo) / workers)))
    return [todo[i:i + chunk] for i in range(0, len(todo), chunk)]


def run_chunks(fn, todo, cap, args, finish, executor="pool", workers=None, scheduler=None,
               meanwhile=None, ready=None):
    """Call ``finish(chunk, fn(*args(chunk)))`` for every chunk of the sample ids ``todo``.

    executor "pool": a local process pool of ``workers`` processes (default one
    per core). executor "dask": the Dask scheduler at ``scheduler`` or, without
    one, a LocalCluster of ``workers`` processes; chunks are sized by the
    cluster's worker threads. ``meanwhile``: see run_pool (pool only).
    ``ready()``, if given, is called once the executor can take the chunks
    (for Dask, once connected: a cluster that cannot be reached raises
    ClusterError before it), before the first chunk is handed out.
    """
    if executor not in EXECUTORS:
        from .errors import UsageError
        raise UsageError(f"study: executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if executor == "dask":
        from .dask_executor import DaskRunner
        with DaskRunner(scheduler, workers) as runner:
            if ready:
                ready()
            runner.run(fn, [(c, args(c)) for c in chunks(todo, cap, runner.nthreads)], finish)
        return
    if ready:
        ready()
    workers = workers or os.cpu_count() or 1
    run_pool(fn, [(c, args(c)) for c in chunks(todo, cap, workers)], finish, workers, meanwhile)


def run_pool(fn, tasks, finish, workers, meanwhile=None):
    """``tasks``: (tag, args) pairs; calls finish(tag, fn(*args)) here as each completes,
    on at most ``workers`` processes (in this process when one would do).

    Ctrl-C or SIGTERM (KeyboardInterrupt here), or an exception in ``finish``,
    cancels the chunks not yet started, ends the workers and re-raises;
    finished chunks have been handed to ``finish``. A worker whose parent
    dies (kill -9) exits within parent_watch.INTERVAL.

    ``meanwhile()``, if given, runs in a thread of this process once every
    worker has been forked, while this process has nothing to do but wait for
    them (a study imports its report's modules then); an error in it is
    ignored (whatever it prepared is simply done again later).
    """
    workers = min(workers, len(tasks))
    if workers <= 1:
        for tag, args in tasks:
            finish(tag, fn(*args))
        return
    pool = ProcessPoolExecutor(max_workers=workers, initializer=worker_init,
                               initargs=(os.getpid(),))
    helper = None
    try:
        pending = {pool.submit(fn, *args): tag for tag, args in tasks}
        if meanwhile is not None:
            # after the submissions: with the fork start method every worker
            # is started at the first one, so no fork happens while the
            # thread may hold an import lock (other start methods do not fork)
            helper = threading.Thread(target=_quietly, args=(meanwhile,), daemon=True)
            helper.start()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                tag = pending.pop(fut)
                finish(tag, fut.result())
    except BaseException:
        # Ctrl-C, a SIGTERM (rowsim.cli raises it as KeyboardInterrupt) or a
        # failed chunk or store write: end the workers now rather than let them
        # finish chunks nobody will store (the workers ignore SIGINT, see
        # worker_init, so this process decides)
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    if helper is not None:
        helper.join()


def _quietly(fn):
    try:
        fn()
    except Exception:          # noqa: BLE001 (an optional head start, see run_pool)
        pass


def stop_pool(pool):
    """Cancel a ProcessPoolExecutor's queued chunks and end its worker processes."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)
        if p.is_alive():
            p.kill()
            p.join(timeout=5)


def worker_init(parent):
    """In each pool worker: leave Ctrl-C to the parent (which ends the workers),
    take SIGTERM's default action (not the parent's handler, inherited through
    fork), print no numpy RuntimeWarnings, and exit if the parent dies
    (SIGKILL, a crash) instead of running on as an orphan."""
    import signal
    import warnings
    import numpy as np
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    np.seterr(all="ignore")                # a diverging sample is recorded as failed, not
    warnings.simplefilter("ignore", RuntimeWarning)     # a screenful of warnings
    parent_watch.watch_parent(parent)


class ProgressBar:
    """samples done, rate, time left, on stderr (the one of when the bar is made)."""

    def __init__(self, stream=None, width=30):
        self.stream, self.width = stream or sys.stderr, width
        self.start = time.perf_counter()
        self.first = None
        self.last_line = 0.0
        self.tty = self.stream.isatty()

    def __call__(self, done, total):
        now = time.perf_counter()
        if self.first is None:
            self.first = (done, now)
            return self._draw(done, total, None, None)
        d0, t0 = self.first
        rate = (done - d0) / max(now - t0, 1e-9)
        left = (total - done) / rate if rate > 0 else None
        if self.tty or done == total or now - self.last_line > 10.0:
            self._draw(done, total, rate, left)
            self.last_line = now

    def _draw(self, done, total, rate, left):
        k = int(self.width * done / total) if total else self.width
        bar = "#" * k + "." * (self.width - k)
        r = f"{rate:7.1f} samples/s" if rate else "      - samples/s"
        l = f"{left:6.0f} s left" if left is not None else "     - s left"
        end = "\r" if self.tty and done < total else "\n"
        self.stream.write(f"[{bar}] {done}/{total} samples {r} {l}{end}")
        self.stream.flush()
