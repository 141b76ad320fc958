"""A killed study leaves nothing running (issue 15, item 2).

``rowsim study`` runs in a subprocess, on the local pool or a Dask
LocalCluster, and is killed while chunks run: with SIGTERM (``kill PID``) it
ends as Ctrl-C does, exit status 143 (128 + SIGTERM, what a shell reports
for a process ended by kill; Ctrl-C's is 130), finished samples kept, and
the same command resumes; with SIGKILL its workers notice that their parent
is gone and exit (parent_watch.watch_parent; for a LocalCluster a worker
plugin, dask_executor.ParentWatch). Either way, within a few seconds no
process of the study remains (psutil) and its stderr pipe closes, so a
caller reading it does not hang.
"""
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time

import pytest

from rowsim.paths import LW1X_RACE as LW1X
from test_study import SMALL

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

psutil = pytest.importorskip("psutil")

SAMPLES, CHUNK = 40, 2
GONE_WITHIN = 8.0           # s for every process of a killed study to exit


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    """Short LW1x runs (4 + 3 strokes, 20 steps a stroke), cut into chunks of two."""
    d = tmp_path_factory.mktemp("signals")
    text = open(LW1X).read()
    for old, new in (("steady_tolerance = 1e-4", "steady_tolerance = 1.0"),
                     ("averaging_strokes = 1 ", "averaging_strokes = 3 ")):
        assert old in text
        text = text.replace(old, new)
    (d / "lw1x.toml").write_text(text)
    shutil.copy(os.path.join(os.path.dirname(LW1X), "lw1x_race.hydro.json"), d)
    p = d / "study.toml"
    p.write_text(SMALL.format(scenario=d / "lw1x.toml", samples=SAMPLES, chunk=CHUNK)
                 .replace("steps_per_stroke = 30", "steps_per_stroke = 20")
                 .replace("transient_strokes = 10", "transient_strokes = 4"))
    return str(p)


def stored(db_path):
    if not os.path.exists(db_path):
        return 0
    db = sqlite3.connect(db_path, timeout=10)
    try:
        return db.execute("SELECT COUNT(*) FROM samples").fetchone()[0]
    except sqlite3.OperationalError:
        return 0
    finally:
        db.close()


def command(study_file, out, executor):
    return [sys.executable, "-m", "rowsim.cli", "study", study_file, "--out", str(out),
            "--workers", "2", "--executor", executor]


class Study:
    """A ``rowsim study`` subprocess and every process it started."""

    def __init__(self, cmd):
        self.p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.me = psutil.Process(self.p.pid)
        self.tree = {}
        self.err = None
        self.reader = None

    def note_children(self):
        try:
            for c in self.me.children(recursive=True):
                self.tree.setdefault(c.pid, c)
        except psutil.NoSuchProcess:
            pass

    def run_until_stored(self, db_path, n, timeout=120):
        deadline = time.monotonic() + timeout
        while stored(db_path) < n:
            self.note_children()
            assert self.p.poll() is None, self.p.stderr.read().decode()
            assert time.monotonic() < deadline, "no chunk stored in time"
            time.sleep(0.05)
        self.note_children()

    def read_stderr(self):
        """Read stderr to its end in a thread (it ends when the last holder of the pipe exits)."""
        def read():
            self.err = self.p.stderr.read().decode()
        self.reader = threading.Thread(target=read, daemon=True)
        self.reader.start()

    def alive(self):
        out = []
        for pid, proc in self.tree.items():
            try:
                if proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE:
                    out.append((pid, " ".join(proc.cmdline())[:120]))
            except psutil.NoSuchProcess:
                pass
        return out

    def assert_all_gone(self):
        deadline = time.monotonic() + GONE_WITHIN
        while self.alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        left = self.alive()
        for pid, _ in left:                  # leave nothing behind for the other tests
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        assert not left, f"still running {GONE_WITHIN} s after the kill: {left}"
        self.reader.join(timeout=GONE_WITHIN)
        assert not self.reader.is_alive(), "the study's stderr pipe is still open"


def integrity(db_path):
    db = sqlite3.connect(db_path)
    try:
        return db.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        db.close()


@pytest.mark.parametrize("executor", ["pool", "dask"])
@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_killed_study_leaves_nothing_running(study_file, tmp_path, executor, how):
    if executor == "dask":
        pytest.importorskip("distributed")
    out = tmp_path / "out"
    db_path = str(out / "study.sqlite")
    s = Study(command(study_file, out, executor))
    try:
        s.run_until_stored(db_path, CHUNK)
        assert len(s.tree) >= 2, s.tree            # the workers are running
        s.read_stderr()
        os.kill(s.p.pid, getattr(signal, how))
        code = s.p.wait(timeout=60)
        s.assert_all_gone()
    finally:
        if s.p.poll() is None:
            s.p.kill()
            s.p.wait()
    if how == "SIGTERM":
        assert code == 143, s.err
        last = s.err.strip().splitlines()[-1]
        assert "terminated" in last and "resume" in last and "Traceback" not in s.err, s.err
    else:
        assert code == -signal.SIGKILL
    kept = stored(db_path)
    assert CHUNK <= kept < SAMPLES
    assert integrity(db_path) == "ok"
    if (executor, how) in (("pool", "SIGTERM"), ("dask", "SIGKILL")):
        # the same command resumes from the stored samples and finishes
        r = subprocess.run(command(study_file, out, executor), cwd=ROOT, capture_output=True,
                           text=True, timeout=180)
        assert r.returncode == 0, r.stderr
        # the bar's first line, once the executor is up (a LocalCluster may warn
        # before it, e.g. that the dashboard's port is taken)
        first_bar = next(line for line in r.stderr.splitlines() if " samples" in line)
        assert f" {kept}/{SAMPLES} samples" in first_bar, r.stderr
        assert stored(db_path) == SAMPLES


def test_a_forked_helper_sends_its_value_or_is_killed_after_its_timeout():
    """parent_watch.fork_child and child_result, which the study's centre and
    report figures and rowsim simulate's plots use: the child's value and exit
    code 0; a child that sends nothing gives None; one that hangs is killed
    once the timeout passes."""
    import time
    from rowsim.parent_watch import child_result, fork_child
    assert child_result(fork_child(lambda pipe, a, b: pipe.send(a + b), 40, 2)) == (42, 0)
    assert child_result(fork_child(lambda pipe: None)) == (None, 0)
    t = time.perf_counter()
    value, code = child_result(fork_child(lambda pipe: time.sleep(60)), timeout=0.5)
    assert (value, code) == (None, -9) and time.perf_counter() - t < 10
