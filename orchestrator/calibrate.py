"""Calibrate the resistance factor ``hydrodynamics.drag_scale`` to a target speed.

model.md section 5 allows calibrating the drag to the paper's race cases, as
the paper's fit to RANS effectively did. At the periodic steady state mean
thrust equals mean resistance, so with the drive time of the scenario's law
V_X scales nearly as drag_scale^(-1/2), and with the drive time from the
water (``rowsim simulate --drive water``) nearly as drag_scale^(-0.35)
(docs/validation.md section 8). The iteration scale <- scale (V_X /
V_target)^e starts from e = 2 and then takes e from the last two runs (a
secant in the logarithms), so either converges in a few runs.
"""
from __future__ import annotations

import copy
import math

from . import boat as boat_mod, metrics, orbit

MAX_TARGET = 15.0       # m/s, above any rowing boat's mean speed
# m/s, below which a target is no rowing (a paddling crew makes 2-3 m/s): the
# drag factor it asks is beyond any hull's and every run of the search slow
MIN_TARGET = 1.0
# the drag factors the search may try: a factor beyond them fits no boat
# (the shipped files' lie between 0.77 and 2.1), and the search stops there
SCALE_RANGE = (1e-2, 1e2)


def orbit_speed(sc):
    """V_X (m/s) of the scenario dict ``sc`` at its periodic steady state
    (reference engine, the drive time of its law)."""
    b = boat_mod.build(sc)
    run = orbit.simulate(b)
    return metrics.performance(run, b.hull.radii_of_gyration, b.period)["mean_surge_velocity"]


def calibrate_drag(scenario, target_speed, tolerance=1e-4, max_iterations=8, report=None, speed=None):
    """drag_scale giving V_X = target_speed (m/s) to ``tolerance`` of it;
    returns (scale, V_X, history [(scale, V_X), ...], converged). speed:
    a callable giving a scenario dict's V_X (default ``orbit_speed``). The
    search stops, not converged, at a next factor outside SCALE_RANGE."""
    speed = speed or orbit_speed
    sc = copy.deepcopy(scenario)
    scale = sc["hydrodynamics"]["drag_scale"]
    history = []
    for _ in range(max_iterations):
        sc["hydrodynamics"]["drag_scale"] = scale
        sc["simulation"]["initial_speed"] = history[-1][1] if history else target_speed
        v = speed(sc)
        history.append((scale, v))
        if report:
            report(scale, v)
        if abs(v - target_speed) <= tolerance * target_speed:
            return scale, v, history, True
        e = 2.0
        if len(history) >= 2:
            (s0, v0), (s1, v1) = history[-2:]
            if s1 != s0 and v1 != v0 and v0 > 0 and v1 > 0:
                e = min(max(-math.log(s1 / s0) / math.log(v1 / v0), 1.0), 6.0)
        scale = scale * (v / target_speed) ** e
        if not SCALE_RANGE[0] <= scale <= SCALE_RANGE[1]:
            break                      # no boat's factor: not converged
    return scale, v, history, False
