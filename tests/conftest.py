"""Shared fixtures. Paths to the shipped boat files come from rowsim.paths
(tests import them from there, not from this file).

Boats handed to tests are fresh copies, so a test that changes its boat (a
unit's parameter, a cached table) cannot change another test's.
"""
import copy
import os

import pytest
from hypothesis import HealthCheck, Phase, settings

# Property-based fuzzing (tests/test_fuzz.py). "ci", the default: a few dozen
# cases per input kind, derandomized so that every run tries the same ones;
# "long": thousands per kind, new ones each run
# (python -m pytest tests/test_fuzz.py --hypothesis-profile long; benchmarks/fuzz.py).
# No "explain" phase: its line tracing crashed the embedded interpreter of the
# Python FMUs (pythonfmu) that the SSP cases load into this process.
_FUZZ = dict(deadline=None, database=None, print_blob=True,
             phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink],
             suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                    HealthCheck.data_too_large, HealthCheck.filter_too_much])
settings.register_profile("ci", max_examples=30, derandomize=True, **_FUZZ)
settings.register_profile("long", max_examples=int(os.environ.get("ROWSIM_FUZZ_EXAMPLES", 3000)),
                          derandomize=False, **_FUZZ)
settings.load_profile("ci")

from rowsim.paths import LW1X_RACE as LW1X, M4_RACE as M4

# The slow or heavy groups, marked here in one place (markers registered in
# pyproject.toml), so a quick loop can leave them out:
#     python -m pytest -m "not (capytaine or dask or libcosim or slow)"
MODULE_MARKS = {"test_hull_bem.py": "capytaine", "test_dask.py": "dask", "test_libcosim.py": "libcosim",
                "test_dask_faults.py": "dask"}
FIXTURE_MARKS = {"fmu_dir": "fmu", "fmu3_dir": "fmu"}   # fmu3_dir: tests/test_fmi3.py
SLOW = {"test_free_system_conserves_momentum",      # over 5 s on 2 cores
        "test_killed_study_leaves_nothing_running"}


def pytest_collection_modifyitems(items):
    for item in items:
        marks = {MODULE_MARKS.get(item.path.name)}
        marks |= {m for f, m in FIXTURE_MARKS.items() if f in getattr(item, "fixturenames", ())}
        if "libcosim" in item.name:
            marks.add("libcosim")
        if item.originalname in SLOW:
            marks.add("slow")
        for m in marks - {None}:
            item.add_marker(getattr(pytest.mark, m))


def _built(path):
    from rowsim import boat, scenario
    b = boat.build(scenario.load(path))
    b.rowers.moments(0.0)            # builds the crew's periodic table once
    return b


@pytest.fixture(scope="session")
def _lw1x_once():
    return _built(LW1X)


@pytest.fixture(scope="session")
def _m4_once():
    return _built(M4)


@pytest.fixture
def lw1x(_lw1x_once):
    """The LW1x race boat's four units (a copy of one built per session)."""
    return copy.deepcopy(_lw1x_once)


@pytest.fixture
def m4(_m4_once):
    """The M4- race boat's four units (a copy of one built per session)."""
    return copy.deepcopy(_m4_once)


@pytest.fixture
def fresh_boat():
    """A function building a boat from a scenario file with ``key=value`` overrides."""
    def build(path, **overrides):
        from rowsim import boat, scenario
        data = scenario.with_overrides(scenario.load(path),
                                       [f"{k}={v}" for k, v in overrides.items()], path)
        return boat.build(data)
    return build


@pytest.fixture(scope="session")
def reference_metrics():
    """rowsim.simulate's metrics for a scenario file, each case run once a session.

    A function of the path; it returns a fresh copy of the metrics dict, so a
    test that changes it cannot change another's.
    """
    import copy
    import rowsim
    done = {}

    def get(path):
        if path not in done:
            done[path] = rowsim.simulate(path).metrics
        return copy.deepcopy(done[path])
    return get


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The four units' FMUs, built once per test session."""
    from rowsim import fmu_build
    out = tmp_path_factory.mktemp("fmus")
    fmu_build.build_all(str(out))
    return str(out)


@pytest.fixture(scope="session")
def lw1x_ssp(fmu_dir, tmp_path_factory, _lw1x_once):
    from rowsim import cosim
    path = str(tmp_path_factory.mktemp("ssp") / "lw1x.ssp")
    return cosim.export_ssp(_lw1x_once, path, fmu_dir=fmu_dir)


@pytest.fixture(scope="session")
def m4_ssp(fmu_dir, tmp_path_factory, _m4_once):
    from rowsim import cosim
    path = str(tmp_path_factory.mktemp("ssp") / "m4.ssp")
    return cosim.export_ssp(_m4_once, path, fmu_dir=fmu_dir)


# ------------------------------------------------- the end of the test process
# Many tests load FMUs into this process (fmpy, libcosimpy). A PythonFMU's
# runtime sometimes aborts the interpreter's teardown after its instances
# were freed (glibc "corrupted double-linked list", SIGABRT; NTNU-IHB/PythonFMU
# issue 228; seen here after a fully passing run), which would turn a green
# run into a failed one. Once every other plugin has finished (trylast), the
# process ends with pytest's own exit status, without that teardown; the
# rowsim command does the same (rowsim.cli.entry).
_SESSION = {}


def pytest_sessionfinish(session, exitstatus):
    _SESSION["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    import sys
    if "status" not in _SESSION or not ({"fmpy", "libcosimpy"} & set(sys.modules)):
        return
    for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    os._exit(_SESSION["status"])


@pytest.fixture
def read_ssp():
    """ssp.read for a test: the folders it extracts are removed after the test."""
    import shutil
    from rowsim import ssp
    folders = []

    def read(path, parameter_set=None):
        system, folder = ssp.read(path, parameter_set)
        folders.append(folder)
        return system, folder
    yield read
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
