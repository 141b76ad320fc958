"""Adaptive steps of an embedded Runge-Kutta pair, with dense output: the
reference engine's integrator for ``simulation.method = "RK45"``.

The algorithm is scipy.integrate's RK45 (``solve_ivp``) step for step, so the
two take the same steps and agree to rounding (tests/test_adaptive.py):

- the first step by Hairer, Norsett & Wanner's rule (1993, Solving Ordinary
  Differential Equations I, section II.4, "automatic step size control",
  with scipy's constants: h0 = 0.01 d0 / d1, h1 = (0.01 / max(d1, d2))^(1/(q+1)),
  at most 100 h0);
- a step of size h from (t, y) is the tableau's (components/runge_kutta.py,
  the kernel every rowsim integrator steps with), its error
  err = h sum_j e_j k_j measured as the rms of err / (atol + rtol max(|y|, |y_new|));
- accepted when that norm is below 1, the next step then
  h min(10, 0.9 norm^(-1/(q+1))) (no growth right after a rejection),
  otherwise retried at h max(0.2, 0.9 norm^(-1/(q+1))); q the order of the
  error estimate. A step below ten times the spacing of floats at t fails;
- each accepted step's continuous extension (the tableau's ``dense``
  coefficients) gives the solution between steps;
- an event function g(t, y) stops the integration when its sign changes
  over a step (or it reaches zero): its root is located on the dense output
  by bisection to the float resolution (scipy uses Brent's method to 4 eps:
  the same root to that tolerance).

rowsim carries it instead of calling solve_ivp because importing
scipy.integrate costs about 0.45 s of every ``rowsim simulate`` (issue 16:
its target is 1.5 s), and the reference engine used nothing else of scipy.
``simulation.method = "DOP853"`` still calls scipy's solve_ivp.

>>> import numpy as np
>>> r = solve(lambda t, y: -y, 0.0, 1.0, np.array([1.0]), rtol=1e-10, atol=1e-12)
>>> r.status, bool(abs(r.y[0, -1] - np.exp(-1.0)) < 1e-10), bool(abs(r.sol(0.5)[0] - np.exp(-0.5)) < 1e-9)
(0, True, True)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rowsim.components import runge_kutta as rk

SAFETY = 0.9          # the step predicted from the error estimate, times this
MIN_FACTOR = 0.2      # a step shrinks by at most this factor at a time
MAX_FACTOR = 10.0     # and grows by at most this one
EPS = np.finfo(float).eps
TOO_SMALL = "Required step size is less than spacing between numbers."


class DenseSolution:
    """The continuous solution over accepted steps: on [ts[i], ts[i+1]],
    y(t) = y_i + h_i Q_i (x, x^2, x^3, x^4) with x = (t - ts[i]) / h_i.
    Called with a time, (n,); with an array of m times, (n, m). Times outside
    [ts[0], ts[-1]] take the nearest step's polynomial (as scipy's OdeSolution;
    a time on a step boundary takes the step before it)."""

    def __init__(self, ts, y_old, Q):
        self.ts = np.asarray(ts, dtype=float)
        self.h = np.diff(self.ts)
        self.y_old = y_old            # (steps, n)
        self.Q = Q                    # (steps, n, 4)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.ts, t, side="left") - 1, 0, len(self.h) - 1)
        x = (t - self.ts[i]) / self.h[i]
        powers = np.cumprod(np.stack([x] * 4), axis=0)           # (4,) or (4, m)
        if t.ndim == 0:
            return self.y_old[i] + self.h[i] * (self.Q[i] @ powers)
        return (self.y_old[i] + self.h[i][:, None] * np.einsum("mnq,qm->mn", self.Q[i], powers)).T


@dataclass
class Solution:
    """What ``solve`` returns, named as solve_ivp's result: t (k + 1,) the
    accepted steps' times; y (n, k + 1) the states there; sol the
    DenseSolution; status 0 (reached the end), 1 (the event stopped it, at
    t_event) or -1 (a step failed: message); nfev, evaluations of f."""
    t: np.ndarray
    y: np.ndarray
    sol: DenseSolution
    status: int
    message: str
    t_event: float | None
    nfev: int


def _rms(x):
    return float(np.linalg.norm(x)) / x.size ** 0.5


def initial_step(f, t0, y0, f0, t_end, order, rtol, atol):
    """The first step's size (s): Hairer, Norsett & Wanner's rule, as scipy's
    select_initial_step; ``order`` that of the error estimate; one evaluation of f."""
    length = abs(t_end - t0)
    if length == 0.0:
        return 0.0
    scale = atol + np.abs(y0) * rtol
    d0, d1 = _rms(y0 / scale), _rms(f0 / scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, length)
    f1 = f(t0 + h0, y0 + h0 * f0)
    d2 = _rms((f1 - f0) / scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (order + 1))
    return min(100.0 * h0, h1, length)


def solve(f, t0, t_end, y0, rtol, atol, tableau: rk.Tableau = rk.DORMAND_PRINCE, event=None):
    """Integrate y' = f(t, y) from (t0, y0) to t_end > t0 with the embedded pair
    ``tableau`` at tolerances rtol, atol (scalars; rtol at least 100 eps).
    event: None or g(t, y), a float; the integration stops where it changes
    sign. Returns a Solution (exceptions raised by f pass through)."""
    y = np.array(y0, dtype=float)
    rtol = max(float(rtol), 100.0 * EPS)
    count = [0]

    def fun(t, state):
        count[0] += 1
        return np.asarray(f(t, state), dtype=float)

    E = np.array(tableau.error)
    P = np.array(tableau.dense)
    exponent = -1.0 / (tableau.error_order + 1)
    t = float(t0)
    fy = fun(t, y)
    h_abs = initial_step(fun, t, y, fy, t_end, tableau.error_order, rtol, atol)
    ts, ys, stages_of = [t], [y], []
    g = event(t, y) if event is not None else None
    status, message, t_event = None, "The solver successfully reached the end of the integration interval.", None
    if t == t_end:
        status = 0
    while status is None:
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        h_abs = max(h_abs, min_step)
        rejected = False
        while True:
            if h_abs < min_step:
                status, message = -1, TOO_SMALL
                break
            t_new = t + h_abs
            if t_new > t_end:
                t_new = t_end
            h = t_new - t
            h_abs = abs(h)
            y_new, k = rk.step_and_stages(lambda c, state: fun(t + c * h, state), y, h, tableau,
                                          first=fy)
            f_new = fun(t + h, y_new)
            k.append(f_new)
            K = np.array(k)                                   # (s + 1, n)
            scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
            norm = _rms(K.T @ E * h / scale)
            if norm < 1.0:
                factor = MAX_FACTOR if norm == 0.0 else min(MAX_FACTOR, SAFETY * norm ** exponent)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            h_abs *= max(MIN_FACTOR, SAFETY * norm ** exponent)
            rejected = True
        if status == -1:
            break
        t_old, y_old = t, y
        t, y, fy = t_new, y_new, f_new
        ts.append(t)
        ys.append(y)
        stages_of.append(K)
        if t >= t_end:
            status = 0
        if event is not None:
            g_new = event(t, y)
            if (g <= 0.0 <= g_new) or (g >= 0.0 >= g_new):
                step = DenseSolution([t_old, t], y_old[None], (K.T @ P)[None])
                t_event = _root(lambda s: event(s, step(s)), t_old, t, g, g_new)
                status, message = 1, "A termination event occurred."
            g = g_new
    Q = np.einsum("msn,sq->mnq", np.array(stages_of), P) if stages_of else np.zeros((0, y.size, 4))
    ys = np.array(ys)
    if not stages_of:                              # nothing accepted: a constant solution
        sol = DenseSolution([ts[0], ts[0] + 1.0], ys[:1], np.zeros((1, y.size, 4)))
    else:
        sol = DenseSolution(ts, ys[:-1], Q)
    return Solution(np.array(ts), ys.T, sol, status, message, t_event, count[0])


def _root(g, a, b, ga, gb):
    """A root of g on [a, b] given g(a) = ga and g(b) = gb of opposite signs
    (or one of them zero), by bisection to the float resolution."""
    if ga == 0.0:
        return a
    if gb == 0.0:
        return b
    for _ in range(200):
        m = 0.5 * (a + b)
        if m <= a or m >= b:
            break
        gm = g(m)
        if gm == 0.0:
            return m
        if (gm > 0.0) == (ga > 0.0):
            a, ga = m, gm
        else:
            b = m
    return 0.5 * (a + b)
