"""Explicit Runge-Kutta steps: each method only a Butcher tableau, one kernel.

A step of size h (s) from the state y takes the stages

    k_i = f(c_i, y + h sum_{j<i} a_ij k_j)        i = 1 .. s
    y_new = y + h sum_i b_i k_i

(Hairer, Norsett & Wanner 1993, Solving Ordinary Differential Equations I,
section II.1; scipy.integrate's Runge-Kutta solvers are written the same
way: a method is its tableau c, A, b). f(c, y) is the state's rate of
change at the stage abscissa c, a fraction of the step (the stage's time is
t + c h), so a caller with inputs tabulated at fractions of its steps (the
batched engine) or given as functions of time (the hull FMU) maps c itself.

The fixed-step methods (MIDPOINT, KUTTA3, CLASSICAL4: BY_ORDER) step the
batched engine and the hull FMU; the embedded pair DORMAND_PRINCE, its error
weights and continuous extension part of its tableau, steps the reference
engine through orchestrator/adaptive.py's step-size control.

``step`` works on numpy arrays (any shape; h a scalar or broadcasting
against y); ``step_floats`` is the same kernel on lists of Python floats,
for the hull FMU's integrator, which runs at every macro step: only the
arithmetic of the linear combinations differs (component by component on
floats), never the formula.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Tableau:
    """Butcher tableau of an explicit method: abscissae c (s), the strictly lower
    triangle of A by rows (row i holds a_i1 .. a_i,i-1), weights b (s), and the
    method's order. ``rows`` and ``weights`` are the same coefficients as the
    kernel reads them: per stage after the first, (c_i, its nonzero (j, a_ij));
    and the nonzero (j, b_j).

    An embedded pair (orchestrator/adaptive.py steps it) adds ``error``, the
    weights e_j of its error estimate h sum_j e_j k_j over the s stages and
    the derivative at the new state (stage s + 1, "first same as last"), the
    order ``error_order`` of the method that estimate belongs to, and
    ``dense``, the (s + 1) x 4 coefficients of its continuous extension
    y(t + x h) = y + h sum_j k_j sum_q dense[j][q] x^(q+1).
    """
    name: str
    order: int
    c: tuple
    a: tuple
    b: tuple
    error: tuple = ()
    error_order: int = 0
    dense: tuple = ()
    rows: tuple = field(init=False, repr=False, compare=False)
    weights: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        nonzero = lambda coefficients: tuple((j, w) for j, w in enumerate(coefficients) if w != 0.0)
        object.__setattr__(self, "rows", tuple((c, nonzero(row))
                                               for c, row in zip(self.c[1:], self.a[1:])))
        object.__setattr__(self, "weights", nonzero(self.b))


MIDPOINT = Tableau("the midpoint rule", 2,
                   c=(0.0, 0.5), a=((), (0.5,)), b=(0.0, 1.0))
KUTTA3 = Tableau("Kutta's third-order method", 3,
                 c=(0.0, 0.5, 1.0), a=((), (0.5,), (-1.0, 2.0)), b=(1 / 6, 2 / 3, 1 / 6))
CLASSICAL4 = Tableau("the classical fourth-order method", 4,
                     c=(0.0, 0.5, 0.5, 1.0), a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
                     b=(1 / 6, 1 / 3, 1 / 3, 1 / 6))
BY_ORDER = {t.order: t for t in (MIDPOINT, KUTTA3, CLASSICAL4)}

# Dormand & Prince's RK5(4)7M pair (J. Comput. Appl. Math. 6 (1980) 19-26,
# Table 2): fifth-order steps, the error of the embedded fourth-order method
# (error = b_hat - b over seven stages, the seventh the derivative at the
# new state); its quartic continuous extension is Shampine's (Math. Comp. 46
# (1986) 135-150, with his optimal c_6). The coefficients are the ones
# scipy.integrate.RK45 uses (tests/test_adaptive.py checks the steps agree).
DORMAND_PRINCE = Tableau(
    "Dormand and Prince's 5(4) pair", 5,
    c=(0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0),
    a=((),
       (1 / 5,),
       (3 / 40, 9 / 40),
       (44 / 45, -56 / 15, 32 / 9),
       (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
       (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656)),
    b=(35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
    error=(-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40),
    error_order=4,
    dense=((1.0, -8048581381 / 2820520608, 8663915743 / 2820520608,
            -12715105075 / 11282082432),
           (0.0, 0.0, 0.0, 0.0),
           (0.0, 131558114200 / 32700410799, -68118460800 / 10900136933,
            87487479700 / 32700410799),
           (0.0, -1754552775 / 470086768, 14199869525 / 1410260304,
            -10690763975 / 1880347072),
           (0.0, 127303824393 / 49829197408, -318862633887 / 49829197408,
            701980252875 / 199316789632),
           (0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844),
           (0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423)))


def step(f, y, h, tableau: Tableau, first=None, combine=None):
    """One explicit Runge-Kutta step of size h from y: the new state.

    f(c, y): rate of change at stage abscissa c (fraction of the step) and
    state y; first: f(0, y) if the caller has it already (c_1 = 0: it is the
    first stage); combine(y, h, terms, stages): y + h sum_j w_j k_j over the
    nonzero terms (j, w_j), numpy's by default (``step_floats`` passes the
    float one).
    """
    return step_and_stages(f, y, h, tableau, first, combine)[0]


def step_and_stages(f, y, h, tableau: Tableau, first=None, combine=None):
    """``step``, also returning the list of its stages k_1 .. k_s (an embedded
    pair's error estimate and dense output combine them)."""
    combine = combine or _combine_arrays
    stages = [f(tableau.c[0], y) if first is None else first]
    for c, terms in tableau.rows:
        stages.append(f(c, combine(y, h, terms, stages)))
    return combine(y, h, tableau.weights, stages), stages


def step_floats(f, y, h, tableau: Tableau, first=None):
    """``step`` on a list of Python floats (f returns lists too): a list."""
    return step(f, y, h, tableau, first, _combine_floats)


def _combine_arrays(y, h, terms, stages):
    """y + h (w_1 k_1 + w_2 k_2 + ...) over the terms (j, w_j), summed left to right."""
    if not terms:
        return y
    (j, w), *rest = terms
    acc = w * stages[j]
    for j, w in rest:
        acc = acc + w * stages[j]
    return y + h * acc


def _combine_floats(y, h, terms, stages):
    """``_combine_arrays`` component by component on lists of floats (the same
    sums in the same order; written out for up to four terms, the most the
    tableaus here have, as these list comprehensions are the hot path)."""
    n = len(terms)
    if n == 1:
        (j, w), = terms
        return [a + h * (w * u) for a, u in zip(y, stages[j])]
    if n == 2:
        (i, v), (j, w) = terms
        return [a + h * (v * p + w * q) for a, p, q in zip(y, stages[i], stages[j])]
    if n == 3:
        (i, v), (j, w), (k, x) = terms
        return [a + h * (v * p + w * q + x * r)
                for a, p, q, r in zip(y, stages[i], stages[j], stages[k])]
    if n == 4:
        (i, v), (j, w), (k, x), (m, z) = terms
        return [a + h * (v * p + w * q + x * r + z * s)
                for a, p, q, r, s in zip(y, stages[i], stages[j], stages[k], stages[m])]
    if not terms:
        return y
    (j, w), *rest = terms
    acc = [w * u for u in stages[j]]
    for j, w in rest:
        acc = [s + w * u for s, u in zip(acc, stages[j])]
    return [a + h * s for a, s in zip(y, acc)]
