"""Tests of the PCE statistics core and sampling (model.md section 7).

Each test compares with an answer known independently of orchestrator.pce:
analytic coefficients/moments/Sobol indices, brute-force refits, finite
differences, Gauss quadrature, or chaospy's own expansion.
"""
import json
import math

import numpy as np
import pytest
from numpy.polynomial import hermite_e, legendre

from rowsim import pce, sampling

LW1X = [("normal", 30.0, 1.5), ("normal", 1100.0, 55.0), ("normal", 100.0, 5.0),
        ("normal", 60.0, 3.0)]
NAMES = ("cadence", "fx_max", "fz_max", "mass")


def he(k, x):
    """Classical probabilists' Hermite He_k via numpy (independent of pce)."""
    return hermite_e.hermeval(x, [0] * k + [1])


# ------------------------------------------------------------------ basis

def test_term_count_and_grading():
    idx = pce.total_degree_indices(9, 6)
    assert len(idx) == pce.n_terms(9, 6) == 5005
    assert len({tuple(r) for r in idx}) == 5005
    assert idx.sum(axis=1).max() == 6 and np.all(np.diff(idx.sum(axis=1)) >= 0)
    assert not idx[0].any()
    assert len(pce.total_degree_indices(4, 3)) == math.factorial(7) // (math.factorial(4) * 6)


def test_hermite_table_orthonormal_and_matches_numpy():
    x, w = hermite_e.hermegauss(20)
    w = w / w.sum()
    t = pce.hermite_table(x, 7)
    np.testing.assert_allclose(t.T @ (w[:, None] * t), np.eye(8), atol=1e-12)
    for k in range(8):
        np.testing.assert_allclose(t[:, k], he(k, x) / math.sqrt(math.factorial(k)),
                                   rtol=1e-12, atol=1e-12)


def test_legendre_table_orthonormal():
    x, w = legendre.leggauss(20)
    w = w / w.sum()
    t = pce.legendre_table(x, 7)
    np.testing.assert_allclose(t.T @ (w[:, None] * t), np.eye(8), atol=1e-12)


@pytest.mark.parametrize("table,slope", [(pce.hermite_table, pce.hermite_derivative_table),
                                         (pce.legendre_table, pce.legendre_derivative_table)])
def test_derivative_tables_vs_finite_differences(table, slope):
    x = np.linspace(-0.9, 0.9, 7)
    eps = 1e-6
    fd = (table(x + eps, 6) - table(x - eps, 6)) / (2 * eps)
    np.testing.assert_allclose(slope(x, 6), fd, rtol=1e-6, atol=1e-6)


def test_basis_matrix_equals_direct_products_even_without_parents():
    rng = np.random.default_rng(0)
    xi = rng.standard_normal((50, 3))
    idx = pce.total_degree_indices(3, 4)
    direct = np.stack([np.prod([he(a, xi[:, k]) / math.sqrt(math.factorial(a))
                                for k, a in enumerate(row)], axis=0) for row in idx], axis=1)
    np.testing.assert_allclose(pce.basis_matrix(xi, idx), direct, rtol=1e-12, atol=1e-12)
    sparse = np.array([[0, 0, 0], [2, 0, 3], [0, 4, 0]])  # (2,0,3) lacks its parent (2,0,0)
    want = np.stack([direct[:, 0], he(2, xi[:, 0]) * he(3, xi[:, 2]) / math.sqrt(2 * 6),
                     he(4, xi[:, 1]) / math.sqrt(24)], axis=1)
    np.testing.assert_allclose(pce.basis_matrix(xi, sparse), want, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ exact recovery

def known_polynomial(xi):
    """y = 1 + 2 xi1 + 3 xi1 xi2 + 0.5 He_2(xi3)."""
    return 1 + 2 * xi[:, 0] + 3 * xi[:, 0] * xi[:, 1] + 0.5 * (xi[:, 2] ** 2 - 1)


def test_exact_recovery_of_known_polynomial():
    dist = LW1X[:3]
    xi, x = sampling.sample(dist, 80, "latin-hypercube", seed=3)
    e = pce.fit(x, known_polynomial(xi), dist, 3, names=NAMES[:3])
    want = {(0, 0, 0): 1.0, (1, 0, 0): 2.0, (1, 1, 0): 3.0, (0, 0, 2): 0.5 * math.sqrt(2)}
    for row, a in zip(map(tuple, e.indices), e.coefficients):
        assert a == pytest.approx(want.get(row, 0.0), abs=1e-10), row
    assert e.mean == pytest.approx(1.0, abs=1e-12)
    var = 4 + 9 + 0.25 * 2
    assert e.variance == pytest.approx(var, rel=1e-12)
    s1, st = e.sobol_first(), e.sobol_total()
    assert s1["cadence"] == pytest.approx(4 / var) and st["cadence"] == pytest.approx(13 / var)
    assert s1["fx_max"] == pytest.approx(0, abs=1e-12) and st["fx_max"] == pytest.approx(9 / var)
    assert s1["fz_max"] == pytest.approx(0.5 / var) and st["fz_max"] == pytest.approx(0.5 / var)
    assert e.loo_error < 1e-20


def test_exponential_hermite_coefficients_and_sobol():
    """y = exp(c . xi): a_alpha = exp(|c|^2/2) prod c_k^a_k / sqrt(a_k!), analytic Sobol."""
    c = np.array([0.3, 0.2, 0.1])
    dist = [("normal", 0.0, 1.0)] * 3
    xi, x = sampling.sample(dist, 2000, "sobol")
    e = pce.fit(x, np.exp(xi @ c), dist, 8)  # truncation error ~ 0.3**9 / sqrt(9!) ~ 3e-8
    s = float(c @ c)
    for row, a in zip(e.indices, e.coefficients):
        exact = math.exp(s / 2) * np.prod([ck ** ak / math.sqrt(math.factorial(ak))
                                           for ck, ak in zip(c, row)])
        assert a == pytest.approx(exact, abs=2e-6), tuple(row)
    var = math.exp(2 * s) - math.exp(s)
    assert e.mean == pytest.approx(math.exp(s / 2), rel=1e-7)
    assert e.variance == pytest.approx(var, rel=1e-5)
    first = [math.exp(s - ck ** 2) * (math.exp(2 * ck ** 2) - math.exp(ck ** 2)) / var for ck in c]
    total = [1 - math.exp(ck ** 2) * (math.exp(2 * (s - ck ** 2)) - math.exp(s - ck ** 2)) / var
             for ck in c]
    np.testing.assert_allclose(list(e.sobol_first().values()), first, rtol=1e-4)
    np.testing.assert_allclose(list(e.sobol_total().values()), total, rtol=1e-4)


def test_ishigami_sobol_indices_with_uniform_inputs():
    a, b = 7.0, 0.1
    dist = [("uniform", 0.0, math.pi / math.sqrt(3))] * 3  # U(-pi, pi)
    _, x = sampling.sample(dist, 3000, "halton")
    y = np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])
    e = pce.fit(x, y, dist, 12)
    v1 = 0.5 * (1 + b * math.pi ** 4 / 5) ** 2
    v2 = a ** 2 / 8
    v13 = 8 * b ** 2 * math.pi ** 8 / 225
    var = v1 + v2 + v13
    assert e.mean == pytest.approx(a / 2, abs=1e-3)
    assert e.variance == pytest.approx(var, rel=1e-3)
    np.testing.assert_allclose(list(e.sobol_first().values()), [v1 / var, v2 / var, 0.0], atol=2e-3)
    np.testing.assert_allclose(list(e.sobol_total().values()),
                               [(v1 + v13) / var, v2 / var, v13 / var], atol=2e-3)


def test_additive_linear_function_sobol_gradient_equivalence():
    """y = 0.05 r + 0.002 F_X - 0.01 m (physical units): exact everything."""
    g = np.array([0.05, 0.002, 0.0, -0.01])
    xi, x = sampling.sample(LW1X, 40, "monte-carlo", seed=11)
    e = pce.fit(x, 4.0 + x @ g, LW1X, 1, names=NAMES)
    sigma = np.array([s for _, _, s in LW1X])
    a_k = g * sigma  # coefficient of xi_k
    np.testing.assert_allclose(e.coefficients[1:][np.argmax(e.indices[1:], axis=1)], a_k, atol=1e-12)
    np.testing.assert_allclose(e.gradient(), g, atol=1e-12)
    np.testing.assert_allclose(e.gradient(x[:5]), np.tile(g, (5, 1)), atol=1e-12)
    np.testing.assert_allclose(list(e.sobol_first().values()), a_k ** 2 / np.sum(a_k ** 2), atol=1e-12)
    sens = e.sensitivities()
    assert pce.equivalence(sens, "cadence", "fx_max") == pytest.approx(25.0)   # N per stroke/min
    assert pce.equivalence(sens, "mass", "fx_max") == pytest.approx(-5.0)      # N per kg
    assert e.mean == pytest.approx(4.0 + pce.sampling.means(LW1X) @ g)


# ------------------------------------------------------------------ LOO and order selection

def test_loo_from_hat_matrix_equals_brute_force_refits():
    rng = np.random.default_rng(5)
    dist = [("normal", 2.0, 0.5), ("uniform", -1.0, 2.0)]
    xi, x = sampling.sample(dist, 25, "monte-carlo", seed=9)
    y = np.sin(xi[:, 0]) + xi[:, 0] * xi[:, 1] ** 2 + 0.1 * rng.standard_normal(25)
    e = pce.fit(x, y, dist, 3)
    A = pce.basis_matrix(xi, e.indices, e.kinds)
    press = []
    for j in range(len(y)):
        keep = np.arange(len(y)) != j
        coef, *_ = np.linalg.lstsq(A[keep], y[keep], rcond=None)
        press.append(y[j] - A[j] @ coef)
    brute = np.mean(np.square(press)) / np.var(y)
    assert e.loo_error == pytest.approx(brute, rel=1e-9)
    ls = pce.least_squares(A, y)
    H = A @ np.linalg.solve(A.T @ A, A.T)
    np.testing.assert_allclose(pce.leverages(A, ls.factor, chunk=7), np.diag(H), atol=1e-12)


def test_qr_fallback_matches_cholesky(monkeypatch):
    rng = np.random.default_rng(1)
    A = pce.basis_matrix(rng.standard_normal((40, 2)), pce.total_degree_indices(2, 3))
    y = rng.standard_normal(40)
    chol = pce.least_squares(A, y)
    dist = LW1X[:2]
    _, x = sampling.sample(dist, 40, "halton")
    before = pce.fit_degrees(x, x[:, 0] * x[:, 1] ** 2, dist, [1, 2, 3])

    def refuse(*args, **kwargs):
        raise np.linalg.LinAlgError("forced")
    import scipy.linalg
    monkeypatch.setattr(scipy.linalg, "cholesky", refuse)
    qr = pce.least_squares(A, y)
    assert (chol.solver, qr.solver) == ("cholesky", "qr")
    np.testing.assert_allclose(qr.coefficients, chol.coefficients, atol=1e-12)
    np.testing.assert_allclose(pce.leverages(A, qr.factor), pce.leverages(A, chol.factor), atol=1e-12)
    after = pce.fit_degrees(x, x[:, 0] * x[:, 1] ** 2, dist, [1, 2, 3])
    for p in before:
        assert (before[p].solver, after[p].solver) == ("cholesky", "qr")
        scale = np.max(np.abs(before[p].coefficients))  # y ~ 4e7 in physical units
        np.testing.assert_allclose(after[p].coefficients, before[p].coefficients,
                                   atol=1e-12 * scale)
        assert after[p].loo_error == pytest.approx(before[p].loo_error, rel=1e-8)


def test_too_few_samples_refused_naming_the_order():
    _, x = sampling.sample(LW1X, 35, "monte-carlo", seed=0)  # degree 3, n = 4: 35 terms
    with pytest.raises(ValueError, match="order 3"):
        pce.fit(x, x[:, 0], LW1X, 3)
    with pytest.raises(ValueError, match="order 3"):
        pce.fit_best(x, x[:, 0], LW1X, [1, 2, 3])
    pce.fit(x, x[:, 0], LW1X, 2)  # 15 terms < 35 samples is fine


def test_order_selection_picks_smallest_loo():
    dist = LW1X[:2]
    xi, x = sampling.sample(dist, 100, "latin-hypercube", seed=2)
    rng = np.random.default_rng(0)
    y = he(3, xi[:, 0]) + 0.5 * xi[:, 1] + 0.01 * rng.standard_normal(100)
    best, fits = pce.fit_best(x, y, dist, [1, 2, 3, 4])
    loo = {p: f.loo_error for p, f in fits.items()}
    assert best.degree == min(loo, key=loo.get)
    assert best.degree >= 3 and loo[3] < 1e-3 < loo[2]


def test_nested_fits_equal_separate_fits():
    """fit_degrees reuses the top-degree factor; each order must equal its own fit."""
    dist = LW1X[:3]
    xi, x = sampling.sample(dist, 120, "latin-hypercube", seed=6)
    y = np.sin(xi[:, 0]) * np.exp(0.4 * xi[:, 1]) + xi[:, 2] ** 3
    fits = pce.fit_degrees(x, y, dist, [3, 1, 4])
    assert sorted(fits) == [1, 3, 4]
    for p, e in fits.items():
        A = pce.basis_matrix(xi, pce.total_degree_indices(3, p))
        coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        np.testing.assert_allclose(e.coefficients, coef, atol=1e-10)
        H = A @ np.linalg.solve(A.T @ A, A.T)
        r = (y - A @ coef) / (1 - np.diag(H))
        assert e.loo_error == pytest.approx(np.mean(r ** 2) / np.var(y), rel=1e-9)
        assert e.degree == p and len(e.indices) == pce.n_terms(3, p)


# ------------------------------------------------------------------ gradient

def test_gradient_matches_finite_differences_of_predict():
    dist = [("normal", 30.0, 1.5), ("uniform", 1100.0, 55.0), ("normal", 60.0, 3.0)]
    xi, x = sampling.sample(dist, 200, "halton")
    y = np.exp(0.3 * xi[:, 0]) * (1 + xi[:, 1] ** 2) + np.sin(xi[:, 2]) * xi[:, 0]
    e = pce.fit(x, y, dist, 4)
    pts = x[:4] + 0.1
    h = 1e-5 * sampling.scales(dist)
    fd = np.column_stack([(e.predict(pts + h[k] * np.eye(3)[k]) - e.predict(pts - h[k] * np.eye(3)[k]))
                          / (2 * h[k]) for k in range(3)])
    np.testing.assert_allclose(e.gradient(pts), fd, rtol=1e-6, atol=1e-9)
    assert e.gradient().shape == (3,)


# ------------------------------------------------------------------ chaospy cross-check

def test_chaospy_expansion_agrees():
    chaospy = pytest.importorskip("chaospy")
    dist = LW1X[:3]
    xi, x = sampling.sample(dist, 60, "latin-hypercube", seed=7)
    y = np.sin(xi[:, 0]) + xi[:, 1] * np.exp(0.3 * xi[:, 2]) + 0.2 * xi[:, 0] ** 2 * xi[:, 2]
    mine = pce.fit(x, y, dist, 3)
    joint = sampling.standard_joint(dist)
    xi_new, x_new = sampling.sample(dist, 30, "monte-carlo", seed=8)
    for normed in (True, False):
        basis = chaospy.generate_expansion(3, joint, normed=normed)
        model, coef = chaospy.fit_regression(basis, xi.T, y, retall=1)
        np.testing.assert_allclose(model(*xi_new.T), mine.predict(x_new), rtol=1e-10, atol=1e-10)
        for poly, c in zip(basis, coef):
            lead = tuple(poly.exponents[np.argmax(poly.exponents.sum(axis=1))])
            row = [tuple(r) for r in mine.indices].index(lead)
            # chaospy's names q0, q1, q2 are our inputs 0, 1, 2; the classical
            # He basis has norm sqrt(alpha!), so its coefficients are ours / sqrt(alpha!)
            norm = 1.0 if normed else math.sqrt(np.prod([math.factorial(a) for a in lead]))
            assert c * norm == pytest.approx(mine.coefficients[row], abs=1e-10), lead


# ------------------------------------------------------------------ Expansion object

def test_round_trip_through_json():
    xi, x = sampling.sample(LW1X, 100, "sobol")
    e = pce.fit(x, np.exp(0.1 * xi.sum(axis=1)), LW1X, 2, names=NAMES)
    e.output = "mean_surge_velocity"
    back = pce.Expansion.from_dict(json.loads(json.dumps(e.to_dict())))
    np.testing.assert_array_equal(back.predict(x[:10]), e.predict(x[:10]))
    assert (back.names, back.degree, back.loo_error, back.output) == (e.names, 2, e.loo_error, e.output)
    assert back.sobol_total() == e.sobol_total()


def test_multiple_outputs_share_one_fit():
    xi, x = sampling.sample(LW1X, 100, "latin-hypercube", seed=4)
    Y = np.column_stack([xi[:, 0] ** 2, np.cos(xi[:, 1]) + xi[:, 3]])
    both = pce.fit(x, Y, LW1X, 2, outputs=("a", "b"))
    for j, e in enumerate(both):
        one = pce.fit(x, Y[:, j], LW1X, 2)
        np.testing.assert_allclose(e.coefficients, one.coefficients, atol=1e-12)
        assert e.loo_error == pytest.approx(one.loo_error, rel=1e-10)
    assert [e.output for e in both] == ["a", "b"]


@pytest.mark.parametrize("method", ["kde", "histogram"])
def test_density_of_linear_expansion_is_the_normal_pdf(method):
    dist = [("normal", 30.0, 1.5)]
    _, x = sampling.sample(dist, 10, "latin-hypercube", seed=1)
    e = pce.fit(x, 1.0 + 2.0 * (x[:, 0] - 30.0) / 1.5, dist, 1)   # y ~ N(1, 2^2)
    grid = np.linspace(-5, 7, 121)
    pdf = np.exp(-((grid - 1) / 2) ** 2 / 2) / (2 * math.sqrt(2 * math.pi))
    dens = e.density(grid, n=100_000, seed=3, method=method)
    assert np.max(np.abs(dens - pdf)) < 0.01
    assert np.sum(dens) * (grid[1] - grid[0]) == pytest.approx(1.0, abs=0.01)


# ------------------------------------------------------------------ sampling

@pytest.mark.parametrize("sampler", list(sampling.SAMPLERS))
def test_samplers_reproducible_with_right_marginals(sampler):
    dist = LW1X + [("uniform", 5.0, 2.0)]
    xi, x = sampling.sample(dist, 4000, sampler, seed=12)
    xi2, x2 = sampling.sample(dist, 4000, sampler, seed=12)
    np.testing.assert_array_equal(x, x2)
    assert xi.shape == x.shape == (4000, 5) and np.isfinite(xi).all()
    mu = np.array([m for _, m, _ in dist])
    sd = np.array([s for _, _, s in dist])
    np.testing.assert_allclose(x, mu + sampling.scales(dist) * xi)
    assert np.all(np.abs(x.mean(axis=0) - mu) < 0.1 * sd)
    np.testing.assert_allclose(x.std(axis=0), sd, rtol=0.05)
    assert np.all(np.abs(xi[:, 4]) <= 1.0)
    if sampler in ("monte-carlo", "latin-hypercube"):
        assert not np.array_equal(sampling.sample(dist, 4000, sampler, seed=13)[1], x)


def test_latin_hypercube_stratifies_each_margin():
    from scipy.stats import norm
    n = 50
    xi, _ = sampling.sample(LW1X, n, "latin-hypercube", seed=0)
    strata = np.floor(norm.cdf(xi) * n).astype(int)
    for k in range(xi.shape[1]):
        assert sorted(strata[:, k]) == list(range(n))


def test_bad_inputs_rejected():
    with pytest.raises(ValueError):
        sampling.sample(LW1X, 10, "grid")
    with pytest.raises(ValueError):
        sampling.sample([("lognormal", 1.0, 1.0)], 10)
    with pytest.raises(ValueError):
        sampling.sample([("normal", 1.0, 0.0)], 10)


def test_binned_kde_is_scipys_gaussian_kde():
    from scipy.stats import gaussian_kde
    rng = np.random.default_rng(0)
    y = np.concatenate([rng.normal(4.5, 0.13, 15000), rng.normal(4.8, 0.05, 5000)])
    grid = np.linspace(4.0, 5.2, 300)
    exact = gaussian_kde(y)(grid)
    assert np.max(np.abs(pce.binned_kde(y, grid) - exact)) < 1e-4 * exact.max()
