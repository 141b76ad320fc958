"""The reference engine's adaptive integrator (orchestrator/adaptive.py, the
Dormand-Prince pair of components/runge_kutta.py) against exact answers and
against scipy's solve_ivp RK45, whose algorithm it follows step for step."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rowsim import adaptive, api, reference
from rowsim.components import runge_kutta as rk

DP = rk.DORMAND_PRINCE


def _van_der_pol(t, y):
    return np.array([y[1], 2.0 * (1.0 - y[0] ** 2) * y[1] - y[0] + 0.5 * np.cos(1.3 * t)])


def test_the_pair_is_consistent_with_its_continuous_extension():
    """The extension at x = 1 is the step (its coefficients sum to b, the
    seventh stage's to 0), its derivative at x = 0 is k_1, and the embedded
    method's weights b + e sum to 1."""
    b = list(DP.b) + [0.0]
    assert [sum(row) for row in DP.dense] == pytest.approx(b, abs=1e-15)
    assert [row[0] for row in DP.dense] == [1.0] + [0.0] * 6
    assert sum(DP.b) == pytest.approx(1.0, abs=1e-15)
    assert sum(bj + ej for bj, ej in zip(b, DP.error)) == pytest.approx(1.0, abs=1e-15)


def test_fifth_order_on_y_prime_y():
    """One step of y' = y from 1 is the pair's stability polynomial
    R(h) = sum_{k<=5} h^k / k! + h^6 / 600 (Hairer & Wanner 1996, Solving
    Ordinary Differential Equations II, section IV.2, DOPRI5): fifth order,
    and its embedded method's fourth."""
    estimates = []
    for h in (0.5, 0.2, 0.1, 0.05):
        y, k = rk.step_and_stages(lambda c, y: y, np.array([1.0]), h, DP)
        R = sum(h ** k / math.factorial(k) for k in range(6)) + h ** 6 / 600
        assert y[0] == pytest.approx(R, rel=1e-15)
        k.append(y)
        estimates.append(h * sum(e * kj[0] for e, kj in zip(DP.error, k)))
    # the estimate is the embedded fourth-order method's local error: h^5
    assert estimates[2] / estimates[3] == pytest.approx(32.0, rel=0.05)


@pytest.mark.parametrize("rtol, atol", [(1e-4, 1e-7), (1e-7, 1e-9), (1e-10, 1e-12)])
def test_the_same_steps_as_scipy_rk45(rtol, atol):
    y0 = np.array([2.0, 0.0])
    ours = adaptive.solve(_van_der_pol, 0.0, 7.0, y0, rtol, atol)
    ref = solve_ivp(_van_der_pol, (0.0, 7.0), y0, method="RK45", rtol=rtol, atol=atol,
                    dense_output=True)
    assert ours.status == ref.status == 0
    # the same steps: as many, and as many evaluations; their ends agree to
    # the rounding of the error estimate (a difference of nearly equal sums,
    # summed in another order here), which moves them by up to 1.3e-9 s at
    # rtol 1e-10; the solutions, as functions of time, agree to 1e-13
    assert len(ours.t) == len(ref.t) and ours.nfev == ref.nfev
    assert np.max(np.abs(ours.t - ref.t)) < 1e-8
    t = np.linspace(0.0, 7.0, 333)
    assert np.max(np.abs(ours.sol(t) - ref.sol(t))) < 1e-12
    assert np.max(np.abs(ours.sol(3.21) - ref.sol(3.21))) < 1e-12


def test_accuracy_against_the_exact_solution():
    """y' = -2 t y: y = exp(-t^2); the error follows the tolerance."""
    for rtol in (1e-6, 1e-9):
        r = adaptive.solve(lambda t, y: -2.0 * t * y, 0.0, 2.0, np.array([1.0]), rtol, rtol * 1e-3)
        assert abs(r.y[0, -1] - math.exp(-4.0)) < 50 * rtol * math.exp(-4.0) + 1e-12
        t = np.linspace(0.0, 2.0, 50)
        assert np.max(np.abs(r.sol(t)[0] - np.exp(-t ** 2))) < 100 * rtol


def test_an_event_stops_at_its_root():
    """y' = y from 1: g = 3 - y changes sign at t = ln 3."""
    r = adaptive.solve(lambda t, y: y, 0.0, 5.0, np.array([1.0]), 1e-9, 1e-12,
                       event=lambda t, y: 3.0 - y[0])
    ref = solve_ivp(lambda t, y: y, (0.0, 5.0), [1.0], rtol=1e-9, atol=1e-12,
                    events=lambda t, y: 3.0 - y[0])
    assert r.status == 1
    assert r.t_event == pytest.approx(math.log(3.0), abs=1e-8)
    assert r.t_event == pytest.approx(ref.t_events[0][0], abs=1e-13)


def test_a_derivative_that_is_not_a_number_fails_the_step():
    """The step shrinks until it is below the float spacing, then fails, as scipy's."""
    f = lambda t, y: np.array([np.nan if t > 0.5 else 1.0])
    r = adaptive.solve(f, 0.0, 1.0, np.array([0.0]), 1e-6, 1e-9)
    ref = solve_ivp(f, (0.0, 1.0), [0.0], rtol=1e-6, atol=1e-9)
    assert r.status == ref.status == -1
    assert r.message == ref.message
    assert r.t[-1] == pytest.approx(ref.t[-1], abs=1e-14)


@pytest.mark.parametrize("case", ["lw1x_race.toml", "m4_race.toml"])
def test_a_race_stroke_matches_solve_ivp(case, monkeypatch):
    """One stroke of either race case, piece by piece: the same steps as
    scipy's RK45 and the same state at the end, to rounding."""
    sc = api.load_scenario(f"studies/{case}")
    boat = api.build_boat(sc)
    system = reference.CoupledSystem(boat)
    sim = boat.scenario["simulation"]
    cuts = reference._stroke_cuts(boat)
    y0 = reference.initial_state(boat, sim["initial_speed"])
    _, y_ours, steps_ours = reference._integrate_stroke(system, y0, 0.0, cuts, sim)

    def scipy_piece(rhs, a, b, y, sim):
        sol = solve_ivp(rhs, (a, b), y, method="RK45", rtol=sim["rtol"], atol=sim["atol"],
                        dense_output=True, events=reference._roll_limit)
        return adaptive.Solution(sol.t, sol.y, sol.sol, sol.status, sol.message, None, sol.nfev)
    monkeypatch.setattr(reference, "_integrate_piece", scipy_piece)
    _, y_ref, steps_ref = reference._integrate_stroke(system, y0, 0.0, cuts, sim)
    assert steps_ours == steps_ref
    assert np.max(np.abs(y_ours - y_ref) / (1.0 + np.abs(y_ref))) < 1e-10


def test_a_capsize_stops_rk45_and_dop853_at_the_same_time():
    """The four without crew balance and with a heavy bow rolls over: the
    terminal event stops rowsim's RK45 and scipy's DOP853 at the same roll
    of 90 degrees, at the same time to their tolerance."""
    from rowsim.errors import SimulationDiverged
    times = {}
    for method in ("RK45", "DOP853"):
        sc = api.load_scenario("studies/m4_race.toml", {
            "crew.balance_stiffness": 0, "crew.balance_damping": 0, "seat.1.mass": 95,
            "simulation.method": method})
        boat = api.build_boat(sc)
        with pytest.raises(SimulationDiverged, match="capsize") as exc:
            reference.simulate(boat, strokes=6)
        times[method] = exc.value.t
    assert 0.0 < times["RK45"] < 6 * boat.period
    assert times["RK45"] == pytest.approx(times["DOP853"], abs=1e-5)      # 2e-7 s apart
