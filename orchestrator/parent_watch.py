"""A process that exits when its parent dies: the study's workers (the local
pool's, a LocalCluster's) must not run on as orphans after ``kill -9`` of the
``rowsim study`` that started them (issue 15).

A thread polls ``os.getppid()``: once the parent is gone the process has been
re-parented (to init or a subreaper) and the value changes. Chosen over
Linux's PR_SET_PDEATHSIG, which fires when the *thread* that forked the child
exits, not the process, and exists on Linux only.
"""
from __future__ import annotations

import os
import threading
import time

INTERVAL = 0.5      # s between looks at the parent


def watch_parent(parent, interval=INTERVAL):
    """Start a daemon thread that ends this process (os._exit(70)) once ``parent``
    (a pid) is no longer its parent."""

    def watch():
        while True:
            time.sleep(interval)
            if os.getppid() != parent:
                os._exit(70)

    threading.Thread(target=watch, name="rowsim-parent-watch", daemon=True).start()


def fork_child(target, *args, duplex=False):
    """``target(pipe, *args)`` in a forked daemon child, which sends its one
    value through ``pipe`` (and, with ``duplex``, may first receive through it).
    Returns the child, ``(process, pipe)``, for ``child_result``; None where
    there is no fork or it fails (the caller then does the work itself). The
    study forks such helpers for a head start (orchestrator/study_evaluation.py,
    study_report.py), rowsim simulate for its plots (output.py)."""
    import multiprocessing
    if "fork" not in multiprocessing.get_all_start_methods():
        return None
    ctx = multiprocessing.get_context("fork")
    here, there = ctx.Pipe(duplex=duplex)
    proc = ctx.Process(target=_child_main, args=(target, here, there, args), daemon=True)
    try:
        proc.start()
    except OSError:
        here.close()
        there.close()
        return None
    there.close()
    return proc, here


def _child_main(target, here, there, args):
    here.close()            # the parent's end: its exit then ends a wait on ``there``
    target(there, *args)


def child_result(child, timeout=None):
    """The one value a forked child (``(process, pipe)``, ``fork_child``) sends,
    and its exit code: (value, exitcode), value None if it sent nothing (it
    failed, died, or sent nothing within ``timeout`` s, after which it is
    killed); the pipe is closed and the child joined either way."""
    proc, pipe = child
    try:
        if timeout is not None and not pipe.poll(timeout):
            proc.kill()
            value = None
        else:
            value = pipe.recv()
    except (EOFError, OSError):
        value = None
    finally:
        pipe.close()
        proc.join()
    return value, proc.exitcode
