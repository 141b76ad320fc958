"""The coupled reference: all four units in one right-hand side, solved by an
adaptive Runge-Kutta pair at tight tolerance, stroke by stroke: RK45
(Dormand-Prince 5(4), orchestrator/adaptive.py, scipy's RK45 algorithm) or
scipy's DOP853.

It is the truth the co-simulation is measured against. Each stroke is
integrated in pieces (drive, recovery, the motion laws' windows) so that no
step straddles the kinks of the oarlock force curves and motion laws.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np

from rowsim.components.hull import rotation_matrix
from rowsim.components.vectors import matvec
from . import adaptive, periodic, steady
from .boat import Boat
from .errors import SimulationDiverged  # noqa: F401 (raised here, and importable from here)




class CoupledSystem:
    """hull + rowers + oars + hydrodynamics as one ODE dy/dt = f(t, y).

    Options switch terms off for the exact-answer tests: water (all water
    forces), buoyancy_only (hydrostatics without drag and radiation),
    oar_forces (the oars' propulsive loads; the crew balance stays), gravity, rowers_still (the crew frozen at a stroke phase),
    exact_crew (evaluate the motion laws' jets at every call instead of
    interpolating their periodic table: slower, exactly self-consistent).
    """

    def __init__(self, boat: Boat, water=True, oar_forces=True, gravity=True,
                 buoyancy_only=False, rowers_still=None, exact_crew=False):
        self.exact_crew = exact_crew
        self.boat = boat
        self.water, self.oar_forces, self.gravity = water, oar_forces, gravity
        self.buoyancy_only = buoyancy_only
        self.rowers_still = rowers_still
        self.evaluations = 0
        # gravity off is an argument of the accelerations: the boat is not changed
        self.gravity_vector = None if gravity else np.zeros(3)

    def crew(self, t):
        b = self.boat
        if self.rowers_still is None:
            return b.rowers.moments(t, exact=self.exact_crew)
        m = b.rowers.moments(self.rowers_still * b.period)
        for k in ("s1", "s2", "sxv", "sxa", "hand_velocity", "oar_angular_velocity"):
            m[k] = np.zeros_like(m[k])
        return m

    def outputs(self, t, y):
        """Every unit's outputs at (t, y), and the state derivative (``coupling``)."""
        b = self.boat
        self.evaluations += 1
        crew = self.crew(t)
        oar = b.oars.loads(t, crew["hands"])        # level: the balance is added at the state
        if not self.oar_forces:      # the crew still balances the boat
            oar["force"] = np.zeros(3)
            oar["moment"] = np.zeros(3)
        out = coupling(b, y, crew, oar, water=self.water, buoyancy_only=self.buoyancy_only,
                       gravity=self.gravity_vector)
        out["crew"] = crew
        return out

    def __call__(self, t, y):
        return self.outputs(t, y)["dydt"]


def coupling(boat: Boat, y, crew, oar, water=True, buoyancy_only=False, gravity=None,
             system_inverse=None):
    """The coupled right-hand side: every unit's outputs at the state(s) y, and dy/dt.

    The one coupling of the four units, for the reference engine (one state,
    the crew and oars evaluated at its time) and the batched engine (states
    (n, 12), the crew and oars tabulated at its stage phases). y: hull
    state(s), (12,) or (n, 12) (see Hull); crew: the rower unit's moments at
    this time (boat frame, as Rowers.moments gives them); oar: the oars'
    loads at this time without the crew balance ({"force": (..., 3) N,
    "moment": (..., 3) N m about G, boat frame, ...}, as Oars.loads gives
    them at zero roll).

    At the state: the rotation and the boat-frame velocities; the crew's
    balance moment (Oars.balance_moment at the roll and the boat-frame roll
    rate), added to the oars' moment; the water loads (global, about G) and
    the added-mass matrix (boat frame, as the hull solves in it; water=False:
    neither; buoyancy_only: hydrostatics
    without resistance and radiation), with the environment's air force and
    moment added to the water's (boat.environment; off with the water); the hull's accelerations (gravity:
    as for Hull.accelerations) and dy/dt. system_inverse: the inverse of the
    hull's system matrix for this crew and the water's added mass
    (Hull.system_matrix), where the caller holds it (the batched engine's
    stages), instead of solving the system at this state.

    Returns {"oar": ``oar`` with the balance in "moment" and alone in
    "balance_moment", "water", "rotation", "velocity_boat" (m/s),
    "angular_velocity_boat" (rad/s), "dydt"}.
    """
    hull, hydro = boat.hull, boat.hydrodynamics
    R, vb, wb = hull.boat_velocities(y)
    balance = boat.oars.balance_moment(y[..., 5], wb[..., 0])
    oar = {**oar, "moment": oar["moment"] + balance, "balance_moment": balance}
    lead = np.shape(y)[:-1]
    added_boat = None           # the added-mass matrix in the boat frame, where the hull solves
    if not water:
        loads = {"force": np.zeros(lead + (3,)), "moment": np.zeros(lead + (3,)), "resistance": 0.0}
        added = np.zeros(lead + (6, 6))
    else:
        if buoyancy_only:
            loads = hydro.hydrostatics(y[..., :3], R)
            loads["resistance"] = 0.0
        else:
            loads = hydro.loads(y[..., :3], R, vb, wb)
            if boat.environment is not None:        # the fifth unit: air drag (model.md 5.6)
                air = boat.environment.loads(y[..., 6:9], R)
                loads["force"] = loads["force"] + air["force"]
                loads["moment"] = loads["moment"] + air["moment"]
                loads["air_force"] = air["force"]
        added, added_boat = None, hydro.added_mass       # (Hydrodynamics.added_mass_global turns it)
    G_dd, w_d = hull.accelerations(y, crew, oar["force"], oar["moment"],
                                   loads["force"], loads["moment"], added, gravity, added_boat,
                                   rotation=R, system_inverse=system_inverse)
    return {"oar": oar, "water": loads, "rotation": R,
            "velocity_boat": vb, "angular_velocity_boat": wb,
            "dydt": hull.derivative(y, G_dd, w_d)}


def static_moments(boat: Boat, phase=None):
    """Crew mass moments frozen at a stroke phase, or averaged over a stroke."""
    if phase is not None:
        return boat.rowers.moments(phase * boat.period)
    ts = np.linspace(0.0, boat.period, 256, endpoint=False)
    ms = [boat.rowers.moments(t) for t in ts]
    return {"mass": ms[0]["mass"], "s": np.mean([m["s"] for m in ms], axis=0)}


def equilibrium(boat: Boat, phase=None):
    """Heave (Z of G, m) and pitch (rad) at which the boat floats at rest."""
    crew = static_moments(boat, phase)
    z, pitch, converged = equilibria(boat, np.atleast_2d(crew["s"]),
                                     np.atleast_1d(np.asarray(crew["mass"], dtype=float)))
    if not converged[0]:
        raise SimulationDiverged(0.0, "no hydrostatic equilibrium found")
    return float(z[0]), float(pitch[0])


def equilibria(boat: Boat, s_mean, crew_mass, tol=1e-13, max_iterations=50):
    """Heave and pitch at rest for many crews at once, by Newton's method.

    s_mean (n, 3): each crew's first mass moment (boat frame); crew_mass (n,).
    Balances the vertical force (buoyancy against the weight of hull and
    crew) and the pitch moment about G. Returns (Z of G (n,) m, pitch (n,)
    rad, converged (n,) bool).
    """
    hull, hydro = boat.hull, boat.hydrodynamics
    Mg = (hull.mass + crew_mass) * (-hull.g_vec[2])
    q = np.zeros((len(crew_mass), 2))
    q[:, 0] = -hydro.shape.centre_z

    def residual(q):
        R = rotation_matrix(0.0 * q[:, 1], q[:, 1], 0.0 * q[:, 1])
        G = np.stack([0.0 * q[:, 0], 0.0 * q[:, 0], q[:, 0]], -1)
        hs = hydro.hydrostatics(G, R)
        S = matvec(R, s_mean)
        gravity_pitch = S[:, 2] * hull.g_vec[0] - S[:, 0] * hull.g_vec[2]   # (S x g)_y
        return np.stack([(hs["force"][:, 2] - Mg) / Mg, (hs["moment"][:, 1] + gravity_pitch) / Mg], -1)

    eps = 1e-7
    for _ in range(max_iterations):
        r = residual(q)
        if np.abs(r).max() < tol:
            break
        J = np.stack([(residual(q + [eps, 0.0]) - r) / eps,
                      (residual(q + [0.0, eps]) - r) / eps], -1)          # (n, 2, 2)
        q = q - np.linalg.solve(J, r[..., None])[..., 0]
    converged = np.abs(residual(q)).max(axis=1) < tol
    return q[:, 0], q[:, 1], converged


def initial_state(boat: Boat, speed, phase=None):
    z, pitch = equilibrium(boat, phase)
    y = np.zeros(12)
    y[2], y[4], y[6] = z, pitch, speed
    return y


@dataclass
class Run:
    """Result of a reference run: stroke means and the dense solution.

    steady_state: "orbit" (the periodic orbit found by the search,
    orchestrator/orbit.py ``reference_orbit``:
    ``segments`` hold the converged stroke alone, its catch at t = 0, [t1, t2]
    = [0, T]) or "transient" (the plain method, ``simulate``: the whole
    run, [t1, t2] its averaging window). strokes: strokes integrated (the
    search's map evaluations, plus a fallback's strokes); orbit_residual: the
    search's last map residual (periodic.TOLERANCE), None without a search.
    """
    stroke_speeds: list
    segments: list = field(default_factory=list)   # (t0, t1, OdeSolution)
    t1: float = 0.0
    t2: float = 0.0
    wall_time: float = 0.0
    evaluations: int = 0
    steps: int = 0
    strokes: int = 0
    steady_state: str = "transient"
    orbit_residual: float | None = None

    def state(self, t):
        """State vector(s) at time(s) t from the dense output."""
        t = np.atleast_1d(t)
        out = np.empty((t.size, 12))
        starts = np.array([s[0] for s in self.segments])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.segments) - 1)
        for i in np.unique(idx):
            sel = idx == i
            out[sel] = self.segments[i][2](t[sel]).T
        return out


def _roll_limit(t, y):
    return np.pi / 2 - abs(y[5])


_roll_limit.terminal = True


def _stroke_cuts(boat):
    """Phases (0, 1] that cut a stroke into pieces: the kinks of the force curves
    and motion laws, and the stroke's end."""
    cuts = np.unique(np.concatenate([boat.rowers.kink_phases(),
                                     [boat.drive_time / boat.period, 1.0]]))
    return cuts[cuts > 0.0]


# Right-hand side evaluations allowed in one stroke: the race cases need about
# 1,000 at rtol 1e-7; a scenario that needs 30 times as many is stiff beyond
# any physical boat (a 1e20 m fin span, found by fuzzing) and would otherwise
# run for hours and hold every step's dense output in memory (issue 15).
MAX_EVALUATIONS_PER_STROKE = 30_000


class _TooStiff(Exception):
    pass


class _NotFinite(Exception):
    pass


def _integrate_stroke(system, y, t0, cuts, sim):
    """One stroke from state y at time t0 (a catch), piece by piece between the
    kinks; returns (segments, end state, steps). Raises SimulationDiverged, also
    after MAX_EVALUATIONS_PER_STROKE right-hand side evaluations."""
    T = system.boat.period
    edges = np.concatenate([[t0], t0 + T * cuts])
    segments, steps = [], 0
    budget = system.evaluations + MAX_EVALUATIONS_PER_STROKE
    start = [True]          # the next evaluation is at a piece's first state

    def rhs(t, y):
        if system.evaluations > budget:
            raise _TooStiff(t)
        f = system(t, y)
        if start[0]:
            start[0] = False
            # no step size makes a non-finite derivative at the piece's first
            # state finite: the integrator would shrink its steps until the
            # evaluation budget ran out (an unphysical value, found by fuzzing)
            if not np.all(np.isfinite(f)):
                raise _NotFinite(t)
        return f

    for a, b in zip(edges[:-1], edges[1:]):
        start[0] = True
        try:
            sol = _integrate_piece(rhs, a, b, y, sim)
        except _TooStiff as exc:
            raise SimulationDiverged(float(exc.args[0]), f"the integrator needed more than "
                                     f"{MAX_EVALUATIONS_PER_STROKE:,} evaluations in the stroke "
                                     f"from t = {t0:.3f} s (stiff: an unphysical value?)") from None
        except _NotFinite as exc:
            raise SimulationDiverged(float(exc.args[0]), "the equations of motion give no finite "
                                     "derivative at the state there (an unphysical value?)") from None
        if sol.status == 1:
            raise SimulationDiverged(sol.t_event, "roll passed 90 degrees (capsize)")
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            bad = _first_bad(sol)
            raise SimulationDiverged(bad[0], bad[1])
        segments.append((a, b, sol.sol))
        steps += len(sol.t) - 1
        y = sol.y[:, -1]
    return segments, y, steps


def _integrate_piece(rhs, a, b, y, sim):
    """One smooth piece [a, b] of a stroke at the scenario's method and
    tolerances, stopped by a capsize (_roll_limit): an adaptive.Solution.
    RK45 is orchestrator/adaptive.py (scipy's RK45 algorithm, without the
    0.45 s import of scipy.integrate); DOP853 is scipy's solve_ivp."""
    if sim["method"] == "RK45":
        return adaptive.solve(rhs, a, b, y, sim["rtol"], sim["atol"], event=_roll_limit)
    from scipy.integrate import solve_ivp   # here: only DOP853 needs it
    sol = solve_ivp(rhs, (a, b), y, method=sim["method"], rtol=sim["rtol"], atol=sim["atol"],
                    dense_output=True, events=_roll_limit)
    t_event = sol.t_events[0][0] if sol.status == 1 else None
    return adaptive.Solution(sol.t, sol.y, sol.sol, sol.status, sol.message, t_event, sol.nfev)


def simulate(boat: Boat, system: CoupledSystem | None = None, strokes=None, progress=None,
             averaging_strokes=None):
    """The plain method (model.md section 6): integrate stroke by stroke to the
    periodic steady state, then average (orchestrator/orbit.py chooses between
    it and the orbit search).

    Returns a Run with t1, t2 the averaging window of ``averaging_strokes``
    strokes (default the scenario's, periodic.plain_window). ``strokes``
    forces a fixed number of strokes (no steady-state search, window = last
    averaging_strokes). Raises SimulationDiverged.
    """
    sim = boat.scenario["simulation"]
    system = system or CoupledSystem(boat)
    T = boat.period
    cuts = _stroke_cuts(boat)
    y = initial_state(boat, sim["initial_speed"])
    run = Run(stroke_speeds=[])
    start = _time.perf_counter()
    n_avg = averaging_strokes or periodic.plain_window(sim["averaging_strokes"])
    steady_at = None
    k = 0
    limit = strokes if strokes is not None else sim["max_strokes"] + n_avg
    while k < limit:
        x0 = y[0]
        segments, y, steps = _integrate_stroke(system, y, k * T, cuts, sim)
        run.segments += segments
        run.steps += steps
        run.stroke_speeds.append((y[0] - x0) / T)
        k += 1
        if progress:
            progress(k, run.stroke_speeds[-1])
        if (strokes is None and steady_at is None
                and steady.is_steady(run.stroke_speeds, sim["steady_tolerance"])):
            steady_at = k
            limit = k + n_avg
    if strokes is None and steady_at is None:
        raise SimulationDiverged(k * T, f"no periodic steady state within {sim['max_strokes']} strokes")
    run.t2 = k * T
    run.t1 = run.t2 - n_avg * T
    run.strokes = k
    run.wall_time = _time.perf_counter() - start
    run.evaluations = system.evaluations
    return run


def _first_bad(sol):
    names = ["surge", "sway", "heave", "yaw", "pitch", "roll",
             "surge velocity", "sway velocity", "heave velocity",
             "angular velocity x", "angular velocity y", "angular velocity z"]
    finite = np.isfinite(sol.y)
    if finite.all():
        return float(sol.t[-1]), f"integrator failed ({sol.message})"
    j = int(np.argmax(~finite.all(axis=0)))
    i = int(np.argmax(~finite[:, j]))
    return float(sol.t[j]), f"{names[i]} is not a number"
