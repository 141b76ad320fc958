"""Non-intrusive polynomial chaos expansions by least squares (model.md section 7).

Pure mathematics: no physics, no file I/O.  The inputs are independent
standardised variables xi_k with parameter = mean_k + scale_k xi_k (see
:mod:`orchestrator.sampling`; scale = sigma for the paper's Gaussians).  The
output y is approximated by

    y(xi) ~ sum_i a_i Psi_i(xi),   Psi_i(xi) = prod_k psi_{alpha_ik}(xi_k),

over all multi-indices alpha of total degree <= p, i.e.
P + 1 = (n + p)! / (n! p!) terms.  The one-dimensional factors psi_j are
ORTHONORMAL: psi_j = He_j / sqrt(j!) (probabilists' Hermite, for normal
inputs) or sqrt(2j + 1) P_j (Legendre, for uniform inputs on [-1, 1]).  With an
orthonormal basis <Psi_i^2> = 1, so the section-7 formulas become

    mean = a_0,   variance = sum_{i >= 1} a_i^2,

and Sobol indices are sums of squared coefficients grouped by multi-index.
(chaospy's ``normed=False`` basis uses He_j itself; its coefficients are ours
divided by sqrt(alpha!) -- see tests/test_pce.py.)

Fast path (why this module exists rather than chaospy.fit_regression): the
design matrix is built from 1-D recurrence tables, one multiply per column
(each column = a parent column times one 1-D factor), and the least-squares
problem is solved through the normal equations with a Cholesky factor, which
is reused for the leave-one-out leverages.  Units: ``x`` in the inputs'
physical units, ``y`` in the output's unit; gradients are output units per
input unit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations_with_replacement

import numpy as np

from rowsim import sampling

FORMAT = "rowsim-pce/1"
_CHUNK_BYTES = 64 * 2**20  # memory bound for evaluating the basis on many points


# ---------------------------------------------------------------- multi-indices

def n_terms(n_inputs, degree):
    """Number of terms P + 1 = (n + p)! / (n! p!) of a total-degree-p basis."""
    return math.comb(int(n_inputs) + int(degree), int(degree))


def total_degree_indices(n_inputs, degree):
    """All multi-indices of total degree <= ``degree``, graded (degree 0 first).

    Returns an int array of shape (P + 1, n_inputs); row 0 is the constant.
    """
    if n_inputs < 1 or degree < 0:
        raise ValueError("need n_inputs >= 1 and degree >= 0")
    rows = []
    for d in range(degree + 1):
        for combo in combinations_with_replacement(range(n_inputs), d):
            rows.append(np.bincount(np.asarray(combo, dtype=int), minlength=n_inputs))
    return np.array(rows, dtype=np.int64).reshape(-1, n_inputs)


# ---------------------------------------------------------- 1-D orthonormal polys

def hermite_table(xi, degree):
    """psi_j(xi) = He_j(xi) / sqrt(j!) for j = 0..degree, shape (len(xi), degree + 1).

    Orthonormal recurrence of He_{k+1} = xi He_k - k He_{k-1}:
    psi_{k+1} = (xi psi_k - sqrt(k) psi_{k-1}) / sqrt(k + 1).
    """
    xi = np.asarray(xi, dtype=float)
    t = np.empty((xi.size, degree + 1))
    t[:, 0] = 1.0
    if degree >= 1:
        t[:, 1] = xi
    for k in range(1, degree):
        t[:, k + 1] = (xi * t[:, k] - math.sqrt(k) * t[:, k - 1]) / math.sqrt(k + 1)
    return t


def hermite_derivative_table(xi, degree):
    """d psi_j / d xi = sqrt(j) psi_{j-1} (from He_j' = j He_{j-1})."""
    t = hermite_table(xi, degree)
    d = np.zeros_like(t)
    for j in range(1, degree + 1):
        d[:, j] = math.sqrt(j) * t[:, j - 1]
    return d


def _legendre_raw(xi, degree):
    """Classical Legendre P_j and P_j' on [-1, 1], each (len(xi), degree + 1)."""
    xi = np.asarray(xi, dtype=float)
    p = np.empty((xi.size, degree + 1))
    dp = np.zeros_like(p)
    p[:, 0] = 1.0
    if degree >= 1:
        p[:, 1] = xi
        dp[:, 1] = 1.0
    for k in range(1, degree):
        p[:, k + 1] = ((2 * k + 1) * xi * p[:, k] - k * p[:, k - 1]) / (k + 1)
        dp[:, k + 1] = dp[:, k - 1] + (2 * k + 1) * p[:, k]
    return p, dp


def legendre_table(xi, degree):
    """psi_j = sqrt(2j + 1) P_j, orthonormal for xi ~ U(-1, 1)."""
    p, _ = _legendre_raw(xi, degree)
    return p * np.sqrt(2.0 * np.arange(degree + 1) + 1.0)


def legendre_derivative_table(xi, degree):
    """d psi_j / d xi = sqrt(2j + 1) P_j', P_{k+1}' = P_{k-1}' + (2k + 1) P_k."""
    _, dp = _legendre_raw(xi, degree)
    return dp * np.sqrt(2.0 * np.arange(degree + 1) + 1.0)


_TABLES = {"normal": (hermite_table, hermite_derivative_table),
           "uniform": (legendre_table, legendre_derivative_table)}


def one_d_tables(xi, degree, kinds, derivative=None):
    """List of 1-D tables, one per input; input ``derivative`` gets psi_j'."""
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    tables = []
    for k, kind in enumerate(kinds):
        value, slope = _TABLES[kind]
        tables.append((slope if k == derivative else value)(xi[:, k], degree))
    return tables


# ---------------------------------------------------------------- design matrix

_PARENTS = {}            # (shape, bytes of the multi-indices) -> _parents of them


def _parents(indices):
    """``_find_parents`` of the multi-indices, kept for the last few sets seen
    (evaluating an expansion in row chunks, or one per input for a gradient,
    asks for the same set again; 5,005 terms take some 40 ms in Python)."""
    key = (indices.shape, indices.tobytes())
    if key not in _PARENTS:
        if len(_PARENTS) >= 8:
            _PARENTS.clear()
        _PARENTS[key] = _find_parents(indices)
    return _PARENTS[key]


def _find_parents(indices):
    """For each multi-index: (parent row, input k, order alpha_k).

    The parent is alpha with its last nonzero component set to zero, so the
    column of alpha = column of parent * psi_{alpha_k}(xi_k).  Parent row -1
    marks the constant; -2 marks a missing parent (non downward-closed set),
    which is evaluated as a plain product instead.
    """
    where = {tuple(row): i for i, row in enumerate(indices.tolist())}
    parent = np.full(len(indices), -1, dtype=np.int64)
    dim = np.zeros(len(indices), dtype=np.int64)
    order = np.zeros(len(indices), dtype=np.int64)
    for i, row in enumerate(indices.tolist()):
        nonzero = [k for k, a in enumerate(row) if a]
        if not nonzero:
            continue
        k = nonzero[-1]
        up = list(row)
        up[k] = 0
        parent[i] = where.get(tuple(up), -2)
        dim[i], order[i] = k, row[k]
    return parent, dim, order


def basis_matrix(xi, indices, kinds=None, derivative=None):
    """Design matrix Psi_i(xi_j), shape (n_samples, P + 1), one multiply a column.

    ``xi`` standardised inputs (n_samples, n_inputs); ``kinds`` one of
    "normal"/"uniform" per input (default all normal).  With ``derivative=k``
    the columns are d Psi_i / d xi_k instead.  The result is the transpose
    view of a C-contiguous (P + 1, n_samples) array, so each column is
    contiguous in memory while it is built.
    """
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    indices = np.asarray(indices, dtype=np.int64)
    kinds = tuple(kinds) if kinds is not None else ("normal",) * indices.shape[1]
    degree = int(indices.max()) if indices.size else 0
    tables = [np.ascontiguousarray(t.T) for t in one_d_tables(xi, degree, kinds, derivative)]
    parent, dim, order = _parents(indices)
    cols = np.empty((len(indices), xi.shape[0]))
    for i in np.argsort(indices.sum(axis=1), kind="stable"):
        if parent[i] == -1:
            cols[i] = 1.0  # psi_0 = 1; derivative columns with alpha_k = 0 are zeroed below
        elif parent[i] >= 0:
            np.multiply(cols[parent[i]], tables[dim[i]][order[i]], out=cols[i])
        else:
            cols[i] = np.prod([tables[k][a] for k, a in enumerate(indices[i])], axis=0)
    if derivative is not None:
        cols[indices[:, derivative] == 0] = 0.0
    return cols.T


def evaluate(xi, indices, coefficients, kinds=None, derivative=None):
    """sum_i a_i Psi_i(xi) (or its xi_k-derivative) in row chunks to bound memory."""
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    coefficients = np.asarray(coefficients, dtype=float)
    step = max(1, _CHUNK_BYTES // (8 * max(1, len(indices))))
    out = np.empty(xi.shape[0])
    for s in range(0, xi.shape[0], step):
        out[s:s + step] = basis_matrix(xi[s:s + step], indices, kinds, derivative) @ coefficients
    return out


# ---------------------------------------------------------------- least squares

@dataclass
class LeastSquares:
    """Solution of min ||A a - y||: coefficients plus what LOO needs.

    ``factor`` is the lower Cholesky factor L of A^T A (solver "cholesky") or
    the R^T of a QR factorisation (solver "qr", the fallback when A^T A is not
    numerically positive definite); either way A^T A = L L^T.
    """
    coefficients: np.ndarray
    factor: np.ndarray
    solver: str


def normal_equations(A, y):
    """Gram matrix A^T A (symmetric, BLAS syrk) and right-hand side A^T y."""
    return A.T @ A, A.T @ np.asarray(y, dtype=float)


def solve_normal_equations(gram, rhs, A=None):
    """Cholesky solve of (A^T A) a = A^T y; QR on ``A`` if Cholesky fails.

    ``gram`` is overwritten by its factor.  Without ``A`` a failed
    factorisation raises numpy.linalg.LinAlgError.
    """
    import scipy.linalg   # here: a study's setup (n_terms) needs none of it
    try:
        # gram is symmetric, so its transpose is the same matrix in Fortran
        # order: LAPACK then factors it in place without a copy.
        L = scipy.linalg.cholesky(gram.T, lower=True, overwrite_a=True, check_finite=False)
        coef = scipy.linalg.cho_solve((L, True), rhs, check_finite=False)
        return LeastSquares(coef, L, "cholesky")
    except np.linalg.LinAlgError:
        if A is None:
            raise
        R = np.linalg.qr(A, mode="r")
        z = scipy.linalg.solve_triangular(R.T, rhs, lower=True)
        coef = scipy.linalg.solve_triangular(R, z, lower=False)
        return LeastSquares(coef, np.ascontiguousarray(R.T), "qr")


def least_squares(A, y):
    """Fit coefficients by the normal equations with a Cholesky factor.

    ``y`` may be (n_samples,) or (n_samples, n_outputs): one factorisation
    serves all outputs.  Falls back to Householder QR if Cholesky fails
    (A^T A not numerically positive definite).  The normal equations square
    the condition number; with an orthonormal basis and N > P + 1 samples
    A^T A / N is close to the identity, which is what makes this safe.
    """
    gram, rhs = normal_equations(A, y)
    return solve_normal_equations(gram, rhs, A)


def leverages(A, factor, chunk=2048):
    """Hat-matrix diagonal h_jj = ||L^{-1} a_j||^2 for each row a_j of A.

    H = A (A^T A)^{-1} A^T and A^T A = L L^T give h_jj = ||L^{-1} a_j||^2:
    one triangular solve, done in column chunks so the memory stays bounded.
    """
    import scipy.linalg   # here: a study's setup (n_terms) needs none of it
    At = A.T
    h = np.empty(A.shape[0])
    for s in range(0, A.shape[0], chunk):
        B = scipy.linalg.solve_triangular(factor, At[:, s:s + chunk], lower=True,
                                          check_finite=False)
        h[s:s + chunk] = np.einsum("ij,ij->j", B, B)
    return h


def loo_error(y, fitted, h):
    """Normalised leave-one-out error mean((r_j / (1 - h_jj))^2) / var(y).

    The PRESS identity: r_j / (1 - h_jj) is exactly the residual at sample j
    of the fit without sample j, so no refit is needed.  var(y) uses ddof=0.
    Rows with h_jj >= 1 (interpolated points) make the error infinite.
    """
    y = np.asarray(y, dtype=float)
    r = y - fitted
    gap = 1.0 - np.asarray(h)
    if y.ndim == 2:
        gap = gap[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        press = np.where(gap > 1e-12, r / np.where(gap > 1e-12, gap, 1.0), np.inf)
        num = np.mean(press ** 2, axis=0)
        var = np.var(y, axis=0)
        err = np.where(var > 0, num / np.where(var > 0, var, 1.0),
                       np.where(num <= 1e-300, 0.0, np.inf))
    return err


def check_sample_size(n_samples, n_inputs, degree):
    """Refuse a degree whose P + 1 terms need more samples than given (N > P + 1)."""
    terms = n_terms(n_inputs, degree)
    if n_samples <= terms:
        raise ValueError(f"order {degree}: {terms} terms need more than {terms} samples "
                         f"(N > P + 1), got N = {n_samples}")


# ---------------------------------------------------------------- statistics

def _constant_row(indices):
    rows = np.flatnonzero(~np.asarray(indices).any(axis=1))
    return int(rows[0]) if rows.size else None


def mean_of(indices, coefficients):
    """Mean = a_0, the coefficient of the constant (orthonormal basis)."""
    i = _constant_row(indices)
    return float(coefficients[i]) if i is not None else 0.0


def variance_of(indices, coefficients):
    """Variance = sum_{i >= 1} a_i^2 (orthonormal basis, <Psi_i^2> = 1)."""
    nonconst = np.asarray(indices).any(axis=1)
    return float(np.sum(np.asarray(coefficients)[nonconst] ** 2))


def sobol_first_of(indices, coefficients):
    """First-order Sobol indices S_k: terms in xi_k alone, over the variance."""
    indices = np.asarray(indices)
    a2 = np.asarray(coefficients) ** 2
    var = variance_of(indices, coefficients)
    active = indices > 0
    alone = active & (active.sum(axis=1, keepdims=True) == 1)
    return (a2[:, None] * alone).sum(axis=0) / var if var > 0 else np.zeros(indices.shape[1])


def sobol_total_of(indices, coefficients):
    """Total Sobol indices S_Tk: all terms involving xi_k, over the variance."""
    indices = np.asarray(indices)
    a2 = np.asarray(coefficients) ** 2
    var = variance_of(indices, coefficients)
    return (a2[:, None] * (indices > 0)).sum(axis=0) / var if var > 0 else np.zeros(indices.shape[1])


def equivalence(sensitivities, numerator, denominator):
    """How many units of ``denominator`` make up for one unit of ``numerator``.

    Ratio of local sensitivities (model.md section 7, the paper's
    equivalences): e.g. equivalence(sens, "cadence", "fx_max") =
    sens["cadence"] / sens["fx_max"] in N per (stroke/min).
    """
    return float(sensitivities[numerator]) / float(sensitivities[denominator])


# ---------------------------------------------------------------- the expansion

def binned_kde(y, grid, bins=4096):
    """Gaussian kernel density of the samples y at the points ``grid``, Scott's
    bandwidth (scipy.stats.gaussian_kde's, 1-D), computed on a fine grid.

    The samples are linearly binned onto ``bins`` points spanning them and
    the grid with four bandwidths to spare, the kernel applied by FFT and the
    result interpolated: O(n + bins log bins) instead of gaussian_kde's
    O(n len(grid)); with the bin a small fraction of the bandwidth (here
    below 1/400 for the studies' samples) the two agree to about 1e-5 of the
    peak density (tests/test_pce.py).
    """
    y = np.asarray(y, dtype=float)
    grid = np.asarray(grid, dtype=float)
    h = np.std(y, ddof=1) * len(y) ** (-1.0 / 5.0)
    if not (np.isfinite(h) and h > 1e-12 * max(1.0, float(np.max(np.abs(y))))):
        # samples that do not spread (an output no input moves): a point mass,
        # which no density on a grid draws
        return np.zeros_like(grid)
    lo = min(y.min(), grid.min()) - 4.0 * h
    hi = max(y.max(), grid.max()) + 4.0 * h
    dx = (hi - lo) / (bins - 1)
    pos = (y - lo) / dx
    i = np.minimum(np.floor(pos).astype(int), bins - 2)
    w = pos - i
    counts = np.bincount(i, 1.0 - w, minlength=bins) + np.bincount(i + 1, w, minlength=bins)
    size = 2 * bins
    offsets = np.arange(size)
    offsets = np.where(offsets < bins, offsets, offsets - size) * dx
    kernel = np.exp(-0.5 * (offsets / h) ** 2) / (h * np.sqrt(2.0 * np.pi) * len(y))
    dens = np.fft.irfft(np.fft.rfft(counts, size) * np.fft.rfft(kernel), size)[:bins]
    return np.interp(grid, lo + dx * np.arange(bins), np.maximum(dens, 0.0))


def densities(expansions, grid, n=100_000, seed=0):
    """[e.density(grid, n, seed) for e in expansions], evaluated together.

    Expansions of the same inputs whose multi-indices are leading blocks of
    the largest one's (the orders of one fit_degrees) share the n Monte Carlo
    samples and the largest basis: each is the product of its leading columns
    with its coefficients, the columns being the ones its own basis would have
    (the same recurrences), so every density is what ``density`` gives to the
    rounding of the sums (measured: 2e-15 of the peak on the M4- study's
    expansions). Others are evaluated one by one.
    """
    expansions = list(expansions)
    if not expansions:
        return []
    big = max(expansions, key=lambda e: len(e.indices))
    shared = all(e.distributions == big.distributions and len(e.indices) <= len(big.indices)
                 and np.array_equal(big.indices[:len(e.indices)], e.indices) for e in expansions)
    if not shared:
        return [e.density(grid, n=n, seed=seed) for e in expansions]
    xi, _ = sampling.sample(big.distributions, n, "monte-carlo", seed)
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    # the coefficients side by side, zero past each expansion's own terms: one
    # pass over each chunk of the basis serves every expansion
    C = np.zeros((len(big.indices), len(expansions)))
    for q, e in enumerate(expansions):
        C[:len(e.indices), q] = e.coefficients
    y = np.empty((xi.shape[0], len(expansions)))
    step = max(1, _CHUNK_BYTES // (8 * max(1, len(big.indices))))
    for s in range(0, xi.shape[0], step):
        y[s:s + step] = basis_matrix(xi[s:s + step], big.indices, big.kinds) @ C
    return [binned_kde(yq, grid) for yq in y.T]


@dataclass
class Expansion:
    """A fitted PCE in an orthonormal basis (model.md section 7).

    ``indices`` (P + 1, n) multi-indices; ``coefficients`` (P + 1,) in the
    output's unit; ``kinds``/``means``/``stds`` describe the inputs in physical
    units (parameter = mean + scale xi, scale = std for normal inputs);
    ``loo_error`` is the normalised leave-one-out error of the fit.
    """
    indices: np.ndarray
    coefficients: np.ndarray
    kinds: tuple
    means: np.ndarray
    stds: np.ndarray
    degree: int
    loo_error: float | None = None
    names: tuple = ()
    n_samples: int | None = None
    solver: str = ""
    output: str = ""
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        self.indices = np.asarray(self.indices, dtype=np.int64)
        self.coefficients = np.asarray(self.coefficients, dtype=float)
        self.means = np.asarray(self.means, dtype=float)
        self.stds = np.asarray(self.stds, dtype=float)
        self.kinds = tuple(self.kinds)
        if not self.names:
            self.names = tuple(f"x{k}" for k in range(self.indices.shape[1]))
        self.names = tuple(self.names)

    @property
    def distributions(self):
        """[(kind, mean, std), ...], the inputs in physical units."""
        return [(k, float(m), float(s)) for k, m, s in zip(self.kinds, self.means, self.stds)]

    @property
    def scales(self):
        """Physical units per unit of xi, per input."""
        return sampling.scales(self.distributions)

    def standardise(self, x):
        """xi from physical-unit inputs x (n_points, n_inputs)."""
        return sampling.to_standard(x, self.distributions)

    def predict(self, x):
        """Expansion at physical-unit points x, shape (n_points, n_inputs) or (n_inputs,)."""
        x = np.asarray(x, dtype=float)
        y = evaluate(self.standardise(x), self.indices, self.coefficients, self.kinds)
        return y if x.ndim == 2 else y[0]

    @property
    def mean(self):
        """Mean of the output (a_0), output unit."""
        return mean_of(self.indices, self.coefficients)

    @property
    def variance(self):
        """Variance of the output (sum a_i^2, i >= 1), output unit squared."""
        return variance_of(self.indices, self.coefficients)

    def sobol_first(self):
        """{input name: first-order Sobol index}."""
        return dict(zip(self.names, map(float, sobol_first_of(self.indices, self.coefficients))))

    def sobol_total(self):
        """{input name: total Sobol index}."""
        return dict(zip(self.names, map(float, sobol_total_of(self.indices, self.coefficients))))

    def gradient(self, x=None):
        """d y / d x_k at physical points x (default: the means), output unit per input unit.

        d y / d x_k = (d y / d xi_k) / scale_k, with psi_j' from the
        recurrences.  Shape (n_inputs,) for one point, (n_points, n_inputs)
        for several.
        """
        x = self.means if x is None else np.asarray(x, dtype=float)
        xi = self.standardise(x)
        g = np.column_stack([evaluate(xi, self.indices, self.coefficients, self.kinds, k)
                             for k in range(len(self.kinds))]) / self.scales
        return g if np.ndim(x) == 2 else g[0]

    def sensitivities(self, x=None):
        """{input name: local sensitivity d y / d x_k} at x (default the means)."""
        return dict(zip(self.names, map(float, self.gradient(x))))

    def sample_outputs(self, n=100_000, seed=0, sampler="monte-carlo"):
        """The expansion evaluated on n fresh input samples (output unit)."""
        xi, _ = sampling.sample(self.distributions, n, sampler, seed)
        return evaluate(xi, self.indices, self.coefficients, self.kinds)

    def density(self, grid, n=100_000, seed=0, method="kde"):
        """Probability density of the output on ``grid`` (per output unit).

        The expansion is evaluated on n fresh Monte Carlo input samples, then
        either a Gaussian KDE (Scott's bandwidth, as scipy's gaussian_kde, on
        linearly binned samples: ``binned_kde``) or a histogram whose bins are
        centred on the (uniform) grid points.  For the section-7
        comparison with plain Monte Carlo.
        """
        grid = np.asarray(grid, dtype=float)
        y = self.sample_outputs(n, seed)
        if method == "kde":
            return binned_kde(y, grid)
        if method == "histogram":
            mid = 0.5 * (grid[1:] + grid[:-1])
            edges = np.concatenate([[grid[0] - (mid[0] - grid[0])], mid,
                                    [grid[-1] + (grid[-1] - mid[-1])]])
            counts, _ = np.histogram(y, bins=edges)
            return counts / (len(y) * np.diff(edges))
        raise ValueError(f"unknown density method {method!r}; use 'kde' or 'histogram'")

    def to_dict(self):
        """JSON-serialisable description (non-finite LOO errors become None)."""
        loo = self.loo_error
        return {"format": FORMAT, "output": self.output, "names": list(self.names),
                "distributions": [list(d) for d in self.distributions],
                "degree": int(self.degree),
                "indices": self.indices.tolist(),
                "coefficients": self.coefficients.tolist(),
                "loo_error": float(loo) if loo is not None and np.isfinite(loo) else None,
                "n_samples": self.n_samples, "solver": self.solver,
                "extra": dict(self.extra)}

    @classmethod
    def from_dict(cls, data):
        """Rebuild an Expansion from :meth:`to_dict` output."""
        if data.get("format") != FORMAT:
            raise ValueError(f"not a {FORMAT} expansion: format {data.get('format')!r}")
        dist = sampling.normalise_distributions(data["distributions"])
        return cls(indices=np.array(data["indices"], dtype=np.int64).reshape(-1, len(dist)),
                   coefficients=data["coefficients"],
                   kinds=[d[0] for d in dist], means=[d[1] for d in dist],
                   stds=[d[2] for d in dist], degree=data["degree"],
                   loo_error=data.get("loo_error"), names=tuple(data.get("names", ())),
                   n_samples=data.get("n_samples"), solver=data.get("solver", ""),
                   output=data.get("output", ""), extra=dict(data.get("extra", {})))


# ---------------------------------------------------------------- fitting

def nested_leverages(A, factor, sizes, chunk=2048):
    """Hat diagonals of the leading-column sub-designs A[:, :m] for each m in sizes.

    With graded multi-indices the degree-q basis is the first n_terms(n, q)
    columns of the degree-p one, its Gram matrix the leading block of A^T A
    and its Cholesky factor the leading block of L.  Row i of L^{-1} A^T
    depends only on that leading block, so h^(m)_jj = sum_{i < m} B_ij^2 with
    B = L^{-1} A^T: one triangular solve serves every order.  Returns an
    array (len(sizes), n_samples).
    """
    import scipy.linalg   # here: a study's setup (n_terms) needs none of it
    sizes = [int(m) for m in sizes]
    At = A.T
    h = np.empty((len(sizes), A.shape[0]))
    order = np.argsort(sizes)
    for s in range(0, A.shape[0], chunk):
        B = scipy.linalg.solve_triangular(factor, At[:, s:s + chunk], lower=True,
                                          check_finite=False)
        B *= B
        acc, done = np.zeros(B.shape[1]), 0
        for q in order:
            acc = acc + B[done:sizes[q]].sum(axis=0)
            done = sizes[q]
            h[q, s:s + chunk] = acc
    return h


def _solve_nested(A, y, sizes):
    """[(coefficients, leverages, solver)] for A[:, :m], m in sizes, one factorisation."""
    import scipy.linalg   # here: a study's setup (n_terms) needs none of it
    gram, rhs = normal_equations(A, y)
    try:
        L = scipy.linalg.cholesky(gram.T, lower=True, overwrite_a=True, check_finite=False)
    except np.linalg.LinAlgError:
        out = []
        for m in sizes:
            ls = least_squares(A[:, :m], y)
            out.append((ls.coefficients, leverages(A[:, :m], ls.factor), ls.solver))
        return out
    H = nested_leverages(A, L, sizes)
    return [(scipy.linalg.cho_solve((L[:m, :m], True), rhs[:m], check_finite=False), H[q],
             "cholesky") for q, m in enumerate(sizes)]


def fit_degrees(x, y, distributions, degrees, names=(), outputs=()):
    """Least-squares PCEs of every total degree in ``degrees``: {degree: fit}.

    ``x`` (n_samples, n_inputs) in physical units, ``distributions`` the
    matching [(kind, mean, std), ...].  A fit is one Expansion for y of shape
    (n_samples,), a list of them (one per column, labelled by ``outputs``) for
    y of shape (n_samples, n_outputs).  The design matrix and the Cholesky
    factor of the highest degree serve all lower ones (leading blocks).
    Raises ValueError naming the order if N <= P + 1 for any degree.
    """
    dist = sampling.normalise_distributions(distributions)
    x = np.atleast_2d(np.asarray(x, dtype=float))
    y = np.asarray(y, dtype=float)
    if x.shape[1] != len(dist) or y.shape[0] != x.shape[0]:
        raise ValueError(f"x {x.shape}, y {y.shape} and {len(dist)} distributions disagree")
    degrees = sorted(set(int(p) for p in degrees))
    for p in degrees:
        check_sample_size(x.shape[0], len(dist), p)
    kinds = sampling.kinds(dist)
    indices = total_degree_indices(len(dist), degrees[-1])
    A = basis_matrix(sampling.to_standard(x, dist), indices, kinds)
    sizes = [n_terms(len(dist), p) for p in degrees]
    labels = list(outputs) or [""] * (y.shape[1] if y.ndim == 2 else 1)
    fits = {}
    for p, m, (coef, h, solver) in zip(degrees, sizes, _solve_nested(A, y, sizes)):
        errs = np.atleast_1d(loo_error(y, A[:, :m] @ coef, h))
        coefs = coef.reshape(m, -1)
        fits[p] = [Expansion(indices[:m], coefs[:, j], kinds, [d[1] for d in dist],
                             [d[2] for d in dist], p, float(errs[j]), tuple(names),
                             x.shape[0], solver, labels[j]) for j in range(coefs.shape[1])]
        if y.ndim == 1:
            fits[p] = fits[p][0]
    return fits


def fit(x, y, distributions, degree, names=(), outputs=()):
    """Least-squares PCE of total degree ``degree`` (see :func:`fit_degrees`)."""
    return fit_degrees(x, y, distributions, [degree], names, outputs)[int(degree)]


def fit_best(x, y, distributions, degrees, names=()):
    """Fit every degree asked for and keep the smallest LOO error (1-D y).

    Returns (best Expansion, {degree: Expansion}); ties go to the lower
    degree.  Every degree must satisfy N > P + 1, otherwise ValueError
    naming the order.
    """
    if np.ndim(y) != 1:
        raise ValueError("fit_best takes one output; use fit_degrees for several")
    fits = fit_degrees(x, y, distributions, degrees, names)
    best = min(fits.values(), key=lambda e: (e.loo_error, e.degree))
    return best, fits
