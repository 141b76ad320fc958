"""rowsim's errors: one hierarchy, each class carrying its exit status.

Every error rowsim raises on purpose derives from :class:`RowsimError`; the
command line has one handler, which prints ``rowsim: `` + ``headline`` + the
message as one line on stderr and exits with ``exit_status``:

- 2, bad input: a file, key or command-line argument that rowsim refuses
  before it writes anything (:class:`BadInput` and its file-naming kinds
  :class:`ScenarioError`, :class:`InputError`; :class:`UsageError`;
  :class:`ClusterError`, a Dask cluster that cannot run the study;
  :class:`StorageError`, a study folder that is locked, read-only or full);
- 1, a run that failed: a simulation that left the physical range
  (:class:`SimulationDiverged`), an FMU whose step failed
  (:class:`StepFailed`), a study with too many failed samples
  (:class:`StudyFailed`).

Python callers catch :class:`RowsimError` (or a kind of it) and read
``exit_status`` if they need the verdict:

>>> from rowsim.errors import ScenarioError, RowsimError
>>> e = ScenarioError("boat.toml", "crew.mass", "must be positive, got -60")
>>> str(e), e.exit_status, isinstance(e, RowsimError)
('boat.toml: crew.mass: must be positive, got -60', 2, True)
"""
from __future__ import annotations


class RowsimError(Exception):
    """Base of every error rowsim raises on purpose."""

    exit_status = 1
    headline = ""          # the CLI prints "rowsim: " + headline + message


class BadInput(RowsimError):
    """Bad input: ``file: key: message`` (``file: message`` without a key)."""

    exit_status = 2
    headline = "error: "

    def __init__(self, file, key, message):
        self.file, self.key, self.message = str(file), key, message
        super().__init__(f"{file}: {key}: {message}" if key else f"{file}: {message}")


class ScenarioError(BadInput):
    """A bad scenario, study or coefficient file, or a bad ``--set``."""


class InputError(BadInput):
    """A bad SSP archive, system description or FMU (``key`` names the element)."""

    @property
    def element(self):
        return self.key


class UsageError(RowsimError):
    """Command-line arguments that do not go together or are out of range."""

    exit_status = 2
    headline = "error: "


class ClusterError(RowsimError):
    """The Dask cluster cannot be reached or cannot run the study."""

    exit_status = 2
    headline = "error: "


class StorageError(RowsimError):
    """An output that cannot be written: a study folder locked by another study,
    read-only or on a full disk (the samples stored before are kept), or an
    ``--out`` file or folder (``path: message``)."""

    exit_status = 2
    headline = "error: "

    def __init__(self, folder, message):
        self.folder, self.message = str(folder), message
        super().__init__(f"{folder}: {message}")


class SimulationDiverged(RowsimError):
    """The simulation left the physical range: ``at t = ... s: quantity ...``."""

    def __init__(self, t, quantity):
        self.t, self.quantity = t, quantity
        super().__init__(f"simulation diverged at t = {t:.3f} s: {quantity}" if t is not None
                         else f"simulation diverged: {quantity}")


class NoHeadway(RowsimError):
    """The boat does not move forward over the course at its steady state (a
    force too small for the crew's own motion, a current stronger than the
    boat): there is no race time to give."""

    def __init__(self, speed):
        self.speed = speed
        super().__init__(f"the boat does not move forward over the course: its mean speed is "
                         f"{speed:.4g} m/s, so it has no race time")


def check_headway(metrics):
    """``metrics`` unchanged if the mean course speed is positive, else NoHeadway (exit 1)."""
    v = metrics.get("mean_course_speed", metrics.get("mean_surge_velocity"))
    if v is not None and not v > 0.0:
        raise NoHeadway(v)
    return metrics


# what the engines' numerics raise on values the schema accepts but no boat
# has (a 1e300 radius of gyration, a 1e20 kg hull): a failed run, not a bug
NUMERICAL_ERRORS = (ArithmeticError, ValueError)


def numerical_failure(exc):
    """SimulationDiverged for an engine's numerical exception ``exc``."""
    return SimulationDiverged(None, f"numerical failure ({type(exc).__name__}: {exc}; "
                                    "an unphysical scenario value?)")


class StepFailed(RowsimError):
    """A unit's doStep (or another FMI ``call`` while stepping) returned an error status."""

    def __init__(self, unit, t, status, call="doStep", detail=None):
        self.unit, self.t, self.status, self.call, self.detail = unit, t, status, call, detail
        super().__init__(f"unit {unit} failed its {call} at t = {t:.6g} s with status {status}"
                         + (f" ({detail})" if detail else ""))


class StudyFailed(RowsimError):
    """Too many samples failed to fit the expansions."""

    headline = "study failed: "
