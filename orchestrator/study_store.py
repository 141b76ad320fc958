"""The SQLite record of a study's samples (DIR/study.sqlite): all of rowsim's SQL.

Two tables. ``meta`` (key, value): ``fingerprint``, the hash of the study and
scenario files the results belong to (study_definition.fingerprint),
``study``, the study definition as JSON (what ``--report-only`` rebuilds the
report from), and ``fallbacks``, the ids of samples whose orbit search failed
and which ran the plain transient (a JSON list; absent when none did). ``samples``: per sample its id, its physical inputs (a JSON
list, in the order of the study's inputs), status ("ok" or "failed"), the
outputs mean_surge_velocity (m/s) and energy_ratio (-), NULL when failed,
and the error text of a failed sample. The schema is what every study
folder holds: an existing folder resumes.
"""
from __future__ import annotations

import json
import os
import sqlite3

from .errors import ScenarioError, StorageError

FILE = "study.sqlite"
SAMPLE_COLUMNS = ("id", "inputs", "status", "mean_surge_velocity", "energy_ratio", "error")


class Store:
    """Every sample's inputs, outputs, status and error text in SQLite (DIR/study.sqlite).

    Written in one transaction per finished chunk, so an interrupted study
    (Ctrl-C, kill -9, power cut) keeps every finished sample and resumes.
    A folder holding another study's results (another fingerprint) is refused,
    and so is one that another study is writing (``lock_folder``); a folder
    that cannot be written (read-only, a full disk) raises StorageError.
    """

    def __init__(self, folder, fingerprint, study_path):
        self.folder = folder
        self.db = None
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as exc:
            raise StorageError(folder, f"cannot create the study folder ({exc.strerror or exc})") from None
        self.lock = lock_folder(folder)
        try:
            self.path = os.path.join(folder, FILE)
            self.db = sqlite3.connect(self.path)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=FULL")
            with self.db:
                self.db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
                self.db.execute("CREATE TABLE IF NOT EXISTS samples (id INTEGER PRIMARY KEY, "
                                "inputs TEXT NOT NULL, status TEXT NOT NULL, "
                                "mean_surge_velocity REAL, energy_ratio REAL, error TEXT)")
                row = self.db.execute("SELECT value FROM meta WHERE key='fingerprint'").fetchone()
                if row is None:
                    self.db.execute("INSERT INTO meta (key, value) VALUES ('fingerprint', ?)",
                                    (fingerprint,))
        except (sqlite3.Error, OSError) as exc:
            self.close()
            raise StorageError(folder, f"cannot open {FILE} for writing ({exc})") from None
        if row is not None and row[0] != fingerprint:
            self.close()
            raise ScenarioError(study_path, None,
                                f"{folder} holds results of a different study (the study file, "
                                "its scenario or its crew and curve files changed since); use "
                                "another --out")

    @classmethod
    def open(cls, folder):
        """The store of an existing study folder, as it is (no fingerprint check, nothing written)."""
        store = cls.__new__(cls)
        store.folder, store.lock = folder, None
        store.path = os.path.join(folder, FILE)
        store.db = sqlite3.connect(store.path)
        return store

    def save_study(self, record):
        """Record the study definition (JSON-ready: study_definition.public)."""
        try:
            with self.db:
                self.db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('study', ?)",
                                (json.dumps(record),))
        except sqlite3.Error as exc:
            raise StorageError(self.folder, f"cannot write {FILE} ({exc})") from None

    def study(self):
        """The recorded study definition (a dict, as save_study got it)."""
        return json.loads(self.db.execute("SELECT value FROM meta WHERE key='study'").fetchone()[0])

    def done(self):
        """Ids of the samples stored, failed ones included."""
        return {r[0] for r in self.db.execute("SELECT id FROM samples")}

    def write(self, ids, inputs, v, eta, failures, fallback=None):
        """Store one chunk in one transaction: ids, inputs (n, k), V_X (m/s), eta,
        failures (None, or the reason a sample failed; its outputs are then NULL),
        fallback (optional, per sample: its orbit search failed and it ran the
        plain transient; the ids are kept in meta ``fallbacks``, a JSON list)."""
        rows = [(int(i), json.dumps(list(map(float, x))), "ok" if f is None else "failed",
                 None if f else float(a), None if f else float(b), f)
                for i, x, a, b, f in zip(ids, inputs, v, eta, failures)]
        try:
            with self.db:                      # one transaction: a failure leaves none of the chunk
                new = [int(i) for i, fb in zip(ids, fallback or ()) if fb]
                if new:
                    self.db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('fallbacks', ?)",
                                    (json.dumps(sorted(set(self.fallbacks()) | set(new))),))
                self.db.executemany(
                    f"INSERT OR REPLACE INTO samples ({', '.join(SAMPLE_COLUMNS)}) "
                    "VALUES (?, ?, ?, ?, ?, ?)", rows)
        except sqlite3.Error as exc:          # a full disk is "database or disk is full"
            raise StorageError(self.folder, f"cannot store samples in {FILE} ({exc}); the samples "
                                            "stored before are kept, rerun to resume") from None

    def fallbacks(self):
        """Ids of the stored samples whose orbit search fell back to the plain transient."""
        row = self.db.execute("SELECT value FROM meta WHERE key='fallbacks'").fetchone()
        return json.loads(row[0]) if row else []

    def results(self):
        """Every stored sample by id, as {column name: value} with the inputs a list of floats."""
        cur = self.db.execute(f"SELECT {', '.join(SAMPLE_COLUMNS)} FROM samples ORDER BY id")
        names = [d[0] for d in cur.description]
        rows = [dict(zip(names, r)) for r in cur.fetchall()]
        for r in rows:
            r["inputs"] = json.loads(r["inputs"])
        return rows

    def close(self):
        if self.db is not None:
            self.db.close()
            self.db = None
        if getattr(self, "lock", None) is not None:
            os.close(self.lock)              # releases the folder's lock
            self.lock = None


LOCK = "study.lock"


def lock_folder(folder):
    """Take the study folder's lock: an exclusive flock on DIR/study.lock, which
    then holds this process's pid. The kernel drops the lock when the process
    ends, however it ends (kill -9 included), so no stale lock survives; the
    local pool's forked workers share it until they exit. Returns the file
    descriptor (closing it releases the lock); StorageError naming the folder
    and the holder's pid if another study holds it."""
    import fcntl
    path = os.path.join(folder, LOCK)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise StorageError(folder, f"cannot write in the study folder ({exc.strerror or exc})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
        os.close(fd)
        raise StorageError(folder, f"another rowsim study (pid {holder}) is writing this folder; "
                                   "wait for it to end or use another --out") from None
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    except OSError as exc:
        os.close(fd)
        raise StorageError(folder, f"cannot write in the study folder ({exc.strerror or exc})") from None
    return fd
