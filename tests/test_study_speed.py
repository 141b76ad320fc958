"""The study pipeline's shortcuts (issue 16) give what the long way gives."""
import copy
import os
import threading

import numpy as np
import pytest

from rowsim import batch, pce, scenario, study_evaluation
from rowsim.study_executors import run_pool

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
M4 = os.path.join(HERE, "studies", "m4_race.toml")


def test_tables_in_blocks_equal_tables_in_one(monkeypatch):
    sc = scenario.load(M4)
    rng = np.random.default_rng(3)
    values = {"technique.cadence": rng.normal(35.0, 1.5, 7), "seat.2.mass": rng.normal(80.0, 4.0, 7)}
    whole = batch.BatchEngine(sc, values, steps_per_stroke=8)
    monkeypatch.setattr(batch, "TABLE_BLOCK", 3)
    blocks = batch.BatchEngine(sc, values, steps_per_stroke=8)
    assert sorted(blocks.crew) == sorted(whole.crew)
    for k in whole.crew:
        assert blocks.crew[k].shape == whole.crew[k].shape
        assert np.array_equal(blocks.crew[k], whole.crew[k]), k
    for name in ("crew_mass", "oar_force", "oar_moment", "nodes"):
        assert np.array_equal(getattr(blocks, name), getattr(whole, name)), name


def long_way(sc, keys, x):
    """validate_samples as it was: every sample's full validation."""
    out = []
    for s in range(x.shape[0]):
        try:
            scenario.with_overrides(sc, [f"{k}={float(x[s, j])!r}" for j, k in enumerate(keys)], "sample")
            out.append(None)
        except scenario.ScenarioError as exc:
            out.append(f"unphysical input: {exc.key}: {exc.message}")
    return out


@pytest.mark.parametrize("stale_file", [False, True])
def test_sample_validation_with_one_coefficient_check(stale_file):
    sc = scenario.load(M4)
    if stale_file:                 # a hull the coefficient file was not computed for
        sc = copy.deepcopy(sc)
        sc["hull"]["length"] = sc["hull"]["length"] * 1.01
    keys = ["technique.cadence", "seat.1.fx_max"]
    x = np.array([[35.0, 1200.0], [300.0, 1200.0], [36.0, -5.0], [34.0, 1100.0]])
    valid, failures = study_evaluation.validate_samples(sc, keys, x)
    assert failures == long_way_with_the_table(sc, keys, x, failures)
    assert list(valid) == [f is None for f in failures]
    assert failures[1].startswith("unphysical input: technique.cadence")
    if stale_file:
        assert failures[0].startswith(f"unphysical input: {scenario.COEFFICIENT_KEY}")
        assert failures[3] == failures[0]
    else:
        assert failures[0] is None and failures[3] is None
    # an input of the hull itself: every sample's own check
    keys = ["hull.length"]
    x = np.array([[sc["hull"]["length"]], [sc["hull"]["length"] * 1.05]])
    assert study_evaluation.validate_samples(sc, keys, x)[1] == long_way(sc, keys, x)


def long_way_with_the_table(sc, keys, x, failures):
    """long_way's refusals, and beyond the scenario's checks the one that
    validate_samples adds: a cadence (keys[0]) outside the hull coefficient
    file's table fails that sample alone (the build would refuse the batch)."""
    expected = long_way(sc, keys, x)
    table = scenario.read_coefficients(sc["hydrodynamics"]["coefficients"], M4)["cadences"]
    for s, f in enumerate(expected):
        if f is None and not min(table) <= x[s, 0] <= max(table):
            assert "outside the cadences tabulated" in failures[s]
            expected[s] = failures[s]
    return expected


def test_sample_validation_refuses_what_the_long_way_refuses():
    """Samples with several refused values at once (each key somewhere else in
    the schema, a seat's among them), values that break a relation between
    fields (inboard against the oar's length, a drive longer than the stroke)
    and good ones: validate_samples (values set without TOML text, the
    coefficient file checked once) gives the same refusal, key and message, as
    each sample's --set overrides validated on their own."""
    sc = scenario.load(M4)
    keys = ["technique.cadence", "seat.3.mass", "rigging.inboard", "seat.1.fx_max",
            "hydrodynamics.drag_scale"]
    good = [35.0, 80.0, sc["rigging"]["inboard"], 1200.0, 2.0]
    bad = [[300.0, 1.0, 2.0, 0.0], [-4.0, float("nan"), 0.0], [5.0, float("inf"), 0.0],
           [-1.0, float("nan")], [-2.0, 0.0, float("inf")]]
    rng = np.random.default_rng(7)
    rows = [good]
    for _ in range(200):
        row = list(good)
        for j in rng.choice(len(keys), size=rng.integers(1, len(keys) + 1), replace=False):
            row[j] = bad[j][rng.integers(len(bad[j]))]
        rows.append(row)
    x = np.array(rows)
    valid, failures = study_evaluation.validate_samples(sc, keys, x)
    assert failures == long_way_with_the_table(sc, keys, x, failures)
    assert failures[0] is None and sum(f is None for f in failures) < 20
    assert {f.split(":")[1].strip() for f in failures if f} >= {"technique.cadence", "seat.3.mass",
                                                                   "rigging.inboard", "seat.1.fx_max"}


def test_densities_of_all_orders_equal_each_density():
    rng = np.random.default_rng(0)
    dist = [("normal", 1.0, 0.1), ("normal", 5.0, 2.0), ("normal", 0.0, 1.0)]
    x = np.column_stack([rng.normal(m, s, 400) for _, m, s in dist])
    y = np.sin(x[:, 0]) + 0.1 * x[:, 1] ** 2 + x[:, 0] * x[:, 2]
    fits = pce.fit_degrees(x, y, dist, [1, 2, 3])
    grid = np.linspace(-2.0, 8.0, 50)
    together = pce.densities([fits[p] for p in (1, 2, 3)], grid, n=3000, seed=1)
    for p, d in zip((1, 2, 3), together):
        alone = fits[p].density(grid, n=3000, seed=1)
        assert np.max(np.abs(d - alone)) <= 1e-12 * np.max(alone)
        assert np.max(alone) > 0


def test_meanwhile_runs_beside_the_workers():
    ran = []
    got = {}
    run_pool(pow, [(k, (k, 2)) for k in range(4)], got.__setitem__, 2,
             meanwhile=lambda: ran.append(threading.current_thread() is not threading.main_thread()))
    assert got == {k: k * k for k in range(4)} and ran == [True]
    got.clear()
    run_pool(pow, [(1, (3, 2)), (2, (2, 3))], got.__setitem__, 2, meanwhile=lambda: 1 / 0)   # ignored
    assert got == {1: 9, 2: 8}


def test_the_parents_centre_orbit_is_the_chunks():
    sc = scenario.load(os.path.join(HERE, "studies", "lw1x_race.toml"))
    keys = ["technique.cadence", "crew.mass"]
    engine = {"steps_per_stroke": 10, "transient_strokes": 2, "centre": {"technique.cadence": 30.0}}
    x = np.array([[29.0, 60.0], [31.0, 62.0]])
    batch._CENTRE_ORBITS.clear()
    alone = study_evaluation.evaluate_chunk(sc, keys, x, engine)
    batch._CENTRE_ORBITS.clear()
    study_evaluation.prepare(sc, keys, engine)
    (key, found), = batch._CENTRE_ORBITS.items()
    after = study_evaluation.evaluate_chunk(sc, keys, x, engine)
    assert list(batch._CENTRE_ORBITS) == [key] and batch._CENTRE_ORBITS[key] is found   # not computed again
    assert np.array_equal(after[0], alone[0]) and np.array_equal(after[1], alone[1])
    assert after[2] == alone[2] == [None, None]
    study_evaluation.prepare(sc, ["no.such.key"], engine)      # errors are left to the chunks
    # computed in a child while this process runs ``meanwhile``: the same arrays
    ran = []
    batch._CENTRE_ORBITS.clear()
    study_evaluation.prepare_beside(sc, keys, engine, lambda: ran.append(len(batch._CENTRE_ORBITS)))
    (key2, found2), = batch._CENTRE_ORBITS.items()
    assert ran == [0] and key2 == key
    for a, b in zip(found, found2):
        assert (a is None and b is None) or np.array_equal(a, b)
    batch._CENTRE_ORBITS.clear()
    study_evaluation.prepare_beside(sc, ["no.such.key"], engine, lambda: 1 / 0)   # both ignored
    assert not batch._CENTRE_ORBITS
