"""The not-a-knot cubic spline (components/splines.py) against exact answers
and against scipy.interpolate.CubicSpline, which it replaces."""
import numpy as np
import pytest
from scipy.interpolate import CubicSpline, PPoly

from rowsim.components import splines


def test_a_cubic_is_reproduced_exactly():
    # not-a-knot: one cubic through all the points is its own spline
    x = np.array([0.0, 0.1, 0.35, 0.4, 0.7, 0.75, 1.0])
    y = 2.0 - x + 3.0 * x ** 2 - 5.0 * x ** 3
    c = splines.not_a_knot(x, y)
    u = np.linspace(0.0, 1.0, 101)
    assert np.max(np.abs(splines.evaluate(c, x, u) - (2.0 - u + 3.0 * u ** 2 - 5.0 * u ** 3))) < 1e-13
    assert np.allclose(c[0], -5.0, atol=1e-10)          # the third derivative / 6 everywhere


@pytest.mark.parametrize("n", [4, 5, 17, 600])
def test_coefficients_match_scipy(n):
    rng = np.random.default_rng(n)
    x = np.cumsum(rng.uniform(0.2, 1.0, n))           # an uneven grid
    y = rng.normal(size=(n, 3, 2))
    c = splines.not_a_knot(x, y)
    ref = CubicSpline(x, y, axis=0).c
    assert c.shape == ref.shape
    assert np.max(np.abs(c - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_periodic_evaluation_matches_ppoly():
    x = np.linspace(0.0, 1.0, 41)
    y = np.stack([np.sin(2 * np.pi * x), np.cos(2 * np.pi * x)], axis=1)
    c = splines.not_a_knot(x, y)
    u = np.array([-0.3, 0.0, 0.2, 0.999, 1.0, 1.7, 12.25])
    ref = PPoly(c, x, extrapolate="periodic")(u)
    assert np.max(np.abs(splines.evaluate(c, x, u, periodic=True) - ref)) < 1e-14


def test_refuses_too_few_or_unordered_points():
    with pytest.raises(ValueError):
        splines.not_a_knot([0.0, 0.5, 1.0], [0.0, 1.0, 0.0])
    with pytest.raises(ValueError):
        splines.not_a_knot([0.0, 0.5, 0.4, 1.0], [0.0, 1.0, 1.0, 0.0])
