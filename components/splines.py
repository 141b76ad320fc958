"""The not-a-knot cubic spline, as piecewise-polynomial coefficients.

Through the points (x_i, y_i), i = 0 .. n-1 (x increasing, n >= 4), the
interpolating cubic spline whose third derivative is continuous at x_1 and
x_{n-2} (de Boor 2001, A Practical Guide to Splines, chapter IV, "not-a-knot").
Its slopes s_i solve the tridiagonal system (de Boor, eq. IV.(9))

    dx_i s_{i-1} + 2 (dx_{i-1} + dx_i) s_i + dx_{i-1} s_{i+1}
        = 3 (dx_i m_{i-1} + dx_{i-1} m_i),          i = 1 .. n-2,

with dx_i = x_{i+1} - x_i and m_i = (y_{i+1} - y_i) / dx_i, closed by the two
not-a-knot rows; each piece is then the cubic Hermite polynomial of its end
values and slopes. ``not_a_knot`` returns the coefficients in scipy's layout,
(4, n-1, ...) with the highest power first in x - x_i, and is the same
algorithm and arithmetic as ``scipy.interpolate.CubicSpline(x, y, axis=0).c``
(tests/test_splines.py holds them to 1e-12): rowsim writes it out because the
reference engine's only use of scipy.interpolate was this call, and importing
that package costs about 0.45 s of every ``rowsim simulate`` (issue 16).
The system is solved by the Thomas algorithm (no pivoting; its not-a-knot
rows are eliminated stably for the grids here, whose neighbouring
intervals differ little; the tests include uneven grids).

>>> import numpy as np
>>> x = np.linspace(0.0, 1.0, 6); c = not_a_knot(x, x ** 3)
>>> bool(np.allclose(evaluate(c, x, np.array([0.1, 0.55, 0.93])), [0.001, 0.166375, 0.804357]))
True
"""
from __future__ import annotations

import numpy as np


def not_a_knot(x, y):
    """Coefficients (4, n-1, ...) of the not-a-knot cubic spline through (x, y).

    x (n,) strictly increasing, n >= 4; y (n, ...) the values, any trailing
    shape (each column is its own spline). c[k, i] multiplies (x - x_i)^(3-k)
    on [x_i, x_{i+1}].
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(x)
    if n < 4 or y.shape[0] != n:
        raise ValueError(f"not_a_knot needs n >= 4 points and as many values, got {n} and {y.shape[0]}")
    dx = np.diff(x)
    if not np.all(dx > 0.0):
        raise ValueError("not_a_knot needs strictly increasing x")
    dxr = dx.reshape((n - 1,) + (1,) * (y.ndim - 1))
    slope = np.diff(y, axis=0) / dxr
    # the system in rows: lower[i] s[i-1] + diag[i] s[i] + upper[i] s[i+1] = b[i]
    lower = np.empty(n)
    diag = np.empty(n)
    upper = np.empty(n)
    b = np.empty_like(y)
    diag[1:-1] = 2.0 * (dx[:-1] + dx[1:])
    upper[1:-1] = dx[:-1]
    lower[1:-1] = dx[1:]
    b[1:-1] = 3.0 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    d = x[2] - x[0]                         # not-a-knot at x_1
    diag[0], upper[0] = dx[1], d
    b[0] = ((dxr[0] + 2.0 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
    d = x[-1] - x[-3]                       # not-a-knot at x_{n-2}
    diag[-1], lower[-1] = dx[-2], d
    b[-1] = (dxr[-1] ** 2 * slope[-2] + (2.0 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
    s = _thomas(lower, diag, upper, b)
    t = (s[:-1] + s[1:] - 2.0 * slope) / dxr
    c = np.empty((4, n - 1) + y.shape[1:])
    c[0] = t / dxr
    c[1] = (slope - s[:-1]) / dxr - t
    c[2] = s[:-1]
    c[3] = y[:-1]
    return c


def _thomas(lower, diag, upper, b):
    """x of the tridiagonal system lower[i] x[i-1] + diag[i] x[i] + upper[i] x[i+1]
    = b[i] (lower[0] and upper[-1] unused), b (n, ...): forward elimination,
    back substitution."""
    n = len(diag)
    w = np.empty(n)
    g = np.empty_like(b)
    w[0] = upper[0] / diag[0]
    g[0] = b[0] / diag[0]
    for i in range(1, n):
        pivot = diag[i] - lower[i] * w[i - 1]
        w[i] = upper[i] / pivot if i < n - 1 else 0.0
        g[i] = (b[i] - lower[i] * g[i - 1]) / pivot
    for i in range(n - 2, -1, -1):
        g[i] -= w[i] * g[i + 1]
    return g


def evaluate(c, x, points, periodic=False):
    """The piecewise cubic with coefficients c (4, m, ...) on breakpoints x
    (m + 1,) at ``points`` (any shape): (points.shape + c.shape[2:]). Points
    outside [x_0, x_m] take the end pieces' polynomials, or with ``periodic``
    are first wrapped into [x_0, x_m) (as scipy's PPoly with extrapolate
    "periodic")."""
    points = np.asarray(points, dtype=float)
    if periodic:
        points = x[0] + (points - x[0]) % (x[-1] - x[0])
    i = np.clip(np.searchsorted(x, points, side="right") - 1, 0, len(x) - 2)
    d = (points - x[i]).reshape(points.shape + (1,) * (c.ndim - 2))
    return ((c[0, i] * d + c[1, i]) * d + c[2, i]) * d + c[3, i]
