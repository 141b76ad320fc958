"""The batched engine: many samples at once, along a leading sample axis.

Studies (model.md section 7) run thousands of boats that differ in a few
scenario values. This engine builds the four units once with numpy arrays in
place of those values and advances every sample together with the classical
fourth-order Runge-Kutta scheme (components/runge_kutta.py) on the coupled
right-hand side of the reference engine (reference.coupling: the same
component classes, the same coupling), N steps a stroke. Each sample's steps
are laid between the kinks of its force curves and motion laws
(stroke_nodes), so no step straddles one and the scheme keeps its fourth
order. The crew's prescribed motion and the oarlock force curves repeat
every stroke, so their values at the 2N stage phases of a stroke are
computed once (exactly, from the jets) and reused every stroke.

Each sample's periodic steady state is found by the orbit search (model.md
section 6, orchestrator/periodic.py): one stroke is a map of the state at the
catch, whose fixed point Anderson acceleration finds per sample, from first
guesses expanded about the study's centre; a converged sample leaves the
batch (``subset``). ``run_plain`` is the plain transient and window.

A sample run alone and inside a batch follows the same arithmetic, so the
results agree to rounding (tested at 1e-9).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from rowsim.components import runge_kutta
from rowsim.components.hull import rotation_matrix
from rowsim.components.rowers import kink_phases
from rowsim.components.vectors import matvec
from . import boat as boat_mod, periodic, steady
from .power import crew_motion_power
from .errors import NUMERICAL_ERRORS, ScenarioError
from .reference import coupling, equilibria
from .scenario import _spec_for


@dataclass
class BatchResult:
    """Per-sample results; failed samples carry a reason and NaN metrics."""
    mean_surge_velocity: np.ndarray
    energy_ratio: np.ndarray
    stroke_speeds: np.ndarray          # (n, strokes) stroke-mean surge velocities (run_plain; None for run_orbit)
    failure: list                      # None or a reason per sample
    # eta's denominator term by term, (n, 3) each: rms of G_dot_i - V_i (global
    # X, Y, Z) and rms of r_gi omega_i (boat frame), as metrics.performance gives them
    rms_translational_velocity: np.ndarray = None
    rms_rotational_velocity: np.ndarray = None
    # (n,) bool: the orbit search failed and the sample ran the plain transient
    fallback: np.ndarray = None
    # (n,) strokes integrated for each sample (the search's map evaluations,
    # plus the plain run's strokes after a fallback)
    strokes: np.ndarray = None
    # (n,) the orbit search's last residual (periodic.anderson; None for run_plain)
    residual: np.ndarray = None
    # (n,) mean yaw (rad) over the averaging window (the orbit's stroke or the
    # plain window): the rudder's mean moment is -K_psi times it (lineup.py)
    mean_yaw: np.ndarray = None
    # (n,) with ``powers``: the cycle-mean propulsive power of the blade forces
    # on the moving boat and the power that moves the crew's masses relative
    # to the hull over the orbit's stroke (W, StrokePowers; NaN after a fallback)
    blade_propulsive_power: np.ndarray = None
    crew_motion_power: np.ndarray = None

    @property
    def ok(self):
        return np.array([f is None for f in self.failure])


def base_value(scenario, key):
    """The scenario's own value of a dotted key the batched engine varies
    (a seat's mass or peak force defaults to the crew's, components/build.py)."""
    parts = key.split(".")
    if parts[0] == "seat":
        seat = scenario["seat"][parts[1]]
        return float(seat.get(parts[2], scenario["crew" if parts[2] == "mass" else "technique"][parts[2]]))
    node = scenario
    for p in parts:
        node = node[p]
    return float(node)


def set_dotted(data, key, value):
    node = data
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


def build_batch(scenario, values):
    """Units whose varied values are arrays: ``values`` maps dotted keys to (n,) arrays."""
    sc = copy.deepcopy(scenario)
    for key, v in values.items():
        set_dotted(sc, key, np.asarray(v, dtype=float))
    return boat_mod.build(sc)


class BatchEngine:
    """Fixed-step RK4 over a batch of samples of one scenario.

    steps_per_stroke N; ``run`` finds each sample's periodic steady state by
    the orbit search (``run_orbit``, the scenario's averaging_strokes = 1) or
    the plain method (``run_plain``: at least transient_strokes strokes
    before the averaging window, more while any sample is not yet steady; the
    window holds averaging_strokes). centre: {dotted key: value} about which
    the orbit search expands its first guesses (a study's input means;
    default the scenario's own values); spread: {dotted key: value}, how far
    the samples' values lie from it (a study's input standard deviations),
    the range the expansion is taken over (``centre_guess``).
    """

    def __init__(self, scenario, values, steps_per_stroke=100, transient_strokes=12, centre=None,
                 spread=None, powers=False):
        self.scenario = scenario
        self.centre = centre
        self.spread = spread
        self.powers = powers        # run_orbit also measures StrokePowers over the orbit
        self.values = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in values.items()}
        self.n = len(next(iter(self.values.values()))) if self.values else 1
        if not self.values:
            self.values = {"technique.cadence": np.full(1, scenario["technique"]["cadence"])}
        self.boat = build_batch(scenario, self.values)
        self.N = steps_per_stroke
        self.transient = transient_strokes
        self.period = np.broadcast_to(np.asarray(self.boat.period, dtype=float), (self.n,)).copy()
        self._tabulate()
        self.system_inverse = self._system_inverses()

    # ------------------------------------------------------------ tables
    def _tabulate(self):
        """Crew moments and oarlock forces at the 2N stage phases of a stroke.

        Tabulated in blocks of at most TABLE_BLOCK samples (each block's units
        built for its values, as ``subset`` does): a sample's tables are
        elementwise in the sample axis, so blocks give the same numbers while
        the crew's (2N, block, parts, 3) temporaries stay in cache (a 500-sample
        chunk of the M4- study tabulated some 10-25 % faster in CPU time).
        """
        b = self.boat
        T = self.period
        d = np.broadcast_to(np.asarray(b.rowers.drive_fraction, dtype=float), (self.n,))
        self.nodes = stroke_nodes(d, b.rowers.technique, self.N)            # (n, N + 1)
        self.step_fraction = np.diff(self.nodes, axis=1)                     # (n, N)
        if self.n <= TABLE_BLOCK:
            blocks = [(b, slice(None))]
        else:
            blocks = [(build_batch(self.scenario, {k: v[s:s + TABLE_BLOCK] for k, v in self.values.items()}),
                       slice(s, s + TABLE_BLOCK)) for s in range(0, self.n, TABLE_BLOCK)]
        parts = [self._tables(bb, self.nodes[sl], T[sl], sl) for bb, sl in blocks]
        crew, mass, force, moment = parts[0] if len(parts) == 1 else _join_blocks(*zip(*parts))
        self.crew, self.crew_mass, self.oar_force, self.oar_moment = crew, mass, force, moment

    def _tables(self, b, nodes, T, samples=slice(None)):
        """(crew tables, crew mass, oar force, oar moment) of the units ``b`` whose
        samples (``samples`` of the batch) have step nodes ``nodes`` (m, N + 1)
        and periods T (m,)."""
        n = nodes.shape[0]
        mids = 0.5 * (nodes[:, :-1] + nodes[:, 1:])
        phases = np.empty((2 * self.N, n))
        phases[0::2] = nodes[:, :-1].T
        phases[1::2] = mids.T
        p = self.crew_phase_moments(b, phases, samples)
        from rowsim.components.rowers import scale_to_time
        crew = scale_to_time(p, T, b.rowers.mass())
        tables = {k: np.broadcast_to(v, (2 * self.N, n) + np.shape(v)[2:]).copy()
                  if np.ndim(v) >= 2 else np.broadcast_to(v, (n,)).copy()
                  for k, v in crew.items() if k != "mass"}
        crew_mass = np.broadcast_to(np.asarray(crew["mass"], dtype=float), (n,)).copy()
        t_stage = phases * T[None, :]                                       # (2N, n)
        # the oars' force and moment at each stage (level, no roll: the crew
        # balance, which depends on the state, is added by reference.coupling)
        oar = b.oars.loads(t_stage, tables["hands"])
        return (tables, crew_mass, np.broadcast_to(oar["force"], (2 * self.N, n, 3)).copy(),
                np.broadcast_to(oar["moment"], (2 * self.N, n, 3)).copy())

    def _system_inverses(self):
        """The inverse of the hull's boat-frame system matrix at each stage,
        (2N, n, 6, 6) (Hull.system_matrix): it holds the crew's tabulated
        moments and the added mass, not the state, so each stage's is
        inverted once here instead of solved at every step (``rhs``)."""
        crew = {"mass": self.crew_mass, "s": self.crew["s"], "sxx": self.crew["sxx"]}
        A = self.boat.hull.system_matrix(crew, self.boat.hydrodynamics.added_mass,
                                         (2 * self.N, self.n))
        return np.linalg.inv(A)

    def crew_phase_moments(self, b, phases, samples):
        """The crew's aggregates of units ``b`` at the stage phases (2N, m) of the
        batch's ``samples`` (Rowers.phase_moments); orchestrator/lineups.py
        assembles them from each rower's in each seat."""
        return b.rowers.phase_moments(phases)

    def _crew_at(self, j):
        out = {k: v[j] for k, v in self.crew.items()}
        out["mass"] = self.crew_mass
        return out

    # ------------------------------------------------------------- physics
    def rhs(self, j, y):
        """dy/dt at stage phase index j (0..2N-1) for states y (n, 12): the
        reference's coupling with the crew and oars from the tables."""
        oar = {"force": self.oar_force[j], "moment": self.oar_moment[j]}
        return coupling(self.boat, y, self._crew_at(j), oar, system_inverse=self.system_inverse[j])["dydt"]

    def initial_state(self):
        """Each sample at the hydrostatic equilibrium of its stroke-mean crew,
        moving so that its stroke-mean speed is where the cycle-mean thrust meets
        the resistance.

        The estimate V0 = sqrt(thrust / (1.04 R/u^2)) uses the resistance at the
        equilibrium's wetted areas; 1.04 stands for the mean of u^2 over a
        stroke exceeding V^2 (surge swings of about 20 % of V). It only shortens
        the transient.
        """
        w = self.step_fraction.T[..., None]                        # (N, n, 1) weights of the nodes
        s_mean = (self.crew["s"][0::2] * w).sum(axis=0)             # (n, 3)
        z, pitch, _ = equilibria(self.boat, s_mean, self.crew_mass)
        y = np.zeros((self.n, 12))
        y[:, 2], y[:, 4] = z, pitch
        # stroke-mean thrust: Simpson on each step (node, midpoint, node)
        f = self.oar_force[:, :, 0]                                  # (2N, n)
        f_next = np.roll(f[0::2], -1, axis=0)
        thrust = ((f[0::2] + 4.0 * f[1::2] + f_next) / 6.0 * self.step_fraction.T).sum(axis=0)
        hs = self.boat.hydrodynamics.hydrostatics(
            np.stack([0.0 * z, 0.0 * z, z], -1), rotation_matrix(0.0 * z, pitch, 0.0 * z))
        hd = self.boat.hydrodynamics
        V = np.full(self.n, 5.0)        # m/s; R / u^2 depends weakly on the speed (C_F(Re))
        for _ in range(3):
            k = hd.resistance_per_speed_squared(hs, np.maximum(V, 0.5))
            V = np.sqrt(np.maximum(thrust, 0.0) / (1.04 * k))
        # At the catch the crew is still relative to the hull, so the hull moves
        # with the system's centre of mass, which is then at its slowest: the
        # centre of mass speeds up by (1/M) int (F - mean F) dt within a stroke,
        # and its stroke mean is V.
        step = ((f[0::2] + 4.0 * f[1::2] + f_next) / 6.0 - thrust) * self.step_fraction.T * self.period
        cum = np.cumsum(step, axis=0)                                # (N, n) at the nodes 1..N
        cum = np.vstack([np.zeros((1, self.n)), cum])
        mean_cum = (0.5 * (cum[1:] + cum[:-1]) * self.step_fraction.T).sum(axis=0)
        y[:, 6] = V - mean_cum / (self.boat.hull.mass + self.crew_mass)
        return y

    def subset(self, idx):
        """The engine of the samples ``idx`` (ascending indices) alone: the same
        tables sliced, and units built for their values (cheap; nothing is
        tabulated again). Its arithmetic for a sample is the full engine's."""
        idx = np.asarray(idx, dtype=int)
        e = object.__new__(BatchEngine)
        e.scenario, e.N, e.transient, e.centre = self.scenario, self.N, self.transient, self.centre
        e.spread, e.powers = self.spread, self.powers
        e.values = {k: v[idx] for k, v in self.values.items()}
        e.n = idx.size
        e.boat = build_batch(self.scenario, e.values)
        e.period = self.period[idx]
        e.nodes, e.step_fraction = self.nodes[idx], self.step_fraction[idx]
        e.crew = {k: (v[:, idx] if v.ndim >= 2 else v[idx]) for k, v in self.crew.items()}
        e.crew_mass = self.crew_mass[idx]
        e.oar_force, e.oar_moment = self.oar_force[:, idx], self.oar_moment[:, idx]
        e.system_inverse = self.system_inverse[:, idx]
        return e

    # ---------------------------------------------------------------- run
    def run(self, progress=None):
        """Integrate every sample to its periodic steady state; returns a BatchResult.

        With the scenario's ``averaging_strokes`` = 1 the orbit search
        (``run_orbit``), otherwise the plain transient and window (``run_plain``).
        """
        if periodic.uses_orbit(self.scenario["simulation"]["averaging_strokes"]):
            return self.run_orbit(progress)
        return self.run_plain(progress)

    def run_orbit(self, progress=None, guess=None, precondition=None):
        """Each sample's periodic orbit by Anderson acceleration on its stroke map
        (orchestrator/periodic.py), V_X and eta over the converged stroke.

        The map integrates one stroke (``_stroke``) of the samples still
        searching, from the catch state periodic.StrokeCoordinates.expand(z);
        a sample leaves the batch once the map's residual is within
        periodic.TOLERANCE (or its budget is spent, or it diverged), and the
        later strokes run on an engine of the remaining samples only
        (``subset``). ``guess`` (n, d): first guesses of z, ``precondition``
        as for periodic.anderson (default both from the orbit at the centre
        values, ``centre_guess``; a centre without a stable orbit runs the
        plain method for every sample).
        A sample whose search fails (no convergence within
        periodic.MAX_EVALUATIONS strokes, a capsize, a stroke that turns the
        boat) falls back to the plain transient with the paper's 15-stroke
        window (``run_plain``), and fails with that method's reason if it fails
        too.
        """
        n = self.n
        coords = periodic.StrokeCoordinates.for_boat(self.boat)
        if guess is None:
            race = self.centre_guess(coords)
            if race is None:                 # no stable orbit to search for: all plain
                return self._fallback(np.ones(n, dtype=bool), np.zeros(n, dtype=int),
                                      np.full(n, np.inf))
            guess, precondition = race
        z0 = np.asarray(guess, dtype=float)
        r_g = np.asarray(self.boat.hull.radii_of_gyration)
        current = {"idx": None, "engine": None}
        calls = [0]

        def stroke_map(z, idx):
            # the samples still searching, on an engine of their own (a diverged
            # sample's reason is not kept: it falls back and runs again)
            if current["idx"] is None or not np.array_equal(current["idx"], idx):
                current["engine"] = self if idx.size == n else self.subset(idx)
                current["idx"] = idx.copy()
            moments = WindowMoments(idx.size, r_g)
            powers = StrokePowers(idx.size) if self.powers else None
            g, y1, y, _ = current["engine"].stroke_map(z, coords, moments, powers)
            trans, rot = moments.rms()
            calls[0] += 1
            if progress:
                progress(calls[0], None)
            info = {"surge": y1[:, 0], "turn": coords.turn(y, y1), "trans": trans, "rot": rot,
                    "yaw": moments.mean_yaw()}
            if powers is not None:
                info["prop"], info["crew"] = powers.means()
            return g, info

        fp = periodic.anderson(stroke_map, z0, periodic.SCALE, periodic.TOLERANCE,
                               periodic.MAX_EVALUATIONS, periodic.MEMORY, precondition=precondition)
        info = fp.info
        ok = fp.converged & (np.abs(info["turn"]) <= periodic.TOLERANCE * periodic.SCALE)
        V_X = np.where(ok, info["surge"] / self.period, np.nan)
        trans, rot = info["trans"], info["rot"]
        eta = V_X / (trans.sum(axis=1) + rot.sum(axis=1))
        r = self._fallback(~ok, fp.evaluations, fp.residual, V_X, eta, trans, rot, info["yaw"])
        if self.powers:         # over the orbit's stroke only: none for a fallback
            r.blade_propulsive_power = np.where(ok & r.ok, info["prop"], np.nan)
            r.crew_motion_power = np.where(ok & r.ok, info["crew"], np.nan)
        return r

    def _fallback(self, fallback, strokes, residual, V_X=None, eta=None, trans=None, rot=None,
                  yaw=None):
        """The orbit search's result with the samples ``fallback`` run by
        ``run_plain`` (the paper's 15-stroke window) instead."""
        n = self.n
        V_X = np.full(n, np.nan) if V_X is None else V_X
        eta = np.full(n, np.nan) if eta is None else eta
        trans = np.full((n, 3), np.nan) if trans is None else trans
        rot = np.full((n, 3), np.nan) if rot is None else rot
        yaw = np.full(n, np.nan) if yaw is None else np.array(yaw)
        strokes = np.array(strokes)
        failure = [None] * n
        if fallback.any():
            idx = np.flatnonzero(fallback)
            r = self.subset(idx).run_plain(averaging_strokes=periodic.PLAIN_AVERAGING_STROKES)
            V_X[idx], eta[idx] = r.mean_surge_velocity, r.energy_ratio
            trans[idx], rot[idx] = r.rms_translational_velocity, r.rms_rotational_velocity
            yaw[idx] = r.mean_yaw
            strokes[idx] += r.strokes
            for i, f in zip(idx, r.failure):
                failure[i] = f
        good = np.array([f is None for f in failure])
        return BatchResult(np.where(good, V_X, np.nan), np.where(good, eta, np.nan), None, failure,
                           np.where(good[:, None], trans, np.nan), np.where(good[:, None], rot, np.nan),
                           fallback=fallback, strokes=strokes, residual=residual,
                           mean_yaw=np.where(good, yaw, np.nan))

    def stroke_map(self, z, coords, moments=None, powers=None):
        """One stroke of every sample from the catch states expand(z): (z at the
        end, end states (n, 12), start states); a sample that diverged has NaN."""
        y = coords.expand(z)
        failure = [None] * self.n
        self.alive = np.ones(self.n, dtype=bool)
        y1 = self._stroke(y, 0, self.step_fraction * self.period[:, None], failure, moments, powers)
        g = coords.reduce(y1)
        g[~self.alive] = np.nan
        return g, y1, y, failure

    def orbit_newton(self, z, coords, tol=1e-9, max_iterations=8, h=1e-6):
        """Each sample's orbit by Newton's method on its stroke map, the Jacobian by
        forward differences (step h in m, rad, m/s, rad/s): the d + 1 strokes of an
        iteration run together in one batch, so for a few samples an iteration
        costs little more than one stroke. For the reference engine's first guess
        and preconditioner (orbit.reference_orbit) and a study's centre.

        Returns (z (n, d), J (n, d, d) the map's Jacobian at the last iterate
        evaluated, residual (n,)); a sample that diverged has NaN.
        """
        z = np.array(z, dtype=float)
        n, d = z.shape
        wide = self.subset(np.repeat(np.arange(self.n), d + 1))
        offsets = np.vstack([np.zeros(d), h * np.eye(d)])                # (d + 1, d)
        residual = np.full(n, np.inf)
        for _ in range(max_iterations):
            Z = (z[:, None, :] + offsets[None]).reshape(-1, d)
            G = wide.stroke_map(Z, coords)[0].reshape(n, d + 1, d)
            f = G[:, 0] - z
            J = np.swapaxes((G[:, 1:] - G[:, :1]) / h, 1, 2)             # J[s, i, j] = dG_i/dz_j
            residual = np.abs(f).max(axis=1)
            if np.all((residual <= tol) | ~np.isfinite(residual)):
                break
            good = np.isfinite(residual) & np.isfinite(J).all(axis=(1, 2))
            step = np.zeros_like(z)
            step[good] = np.linalg.solve(np.eye(d) - J[good], f[good][..., None])[..., 0]
            z = np.where(good[:, None], z + step, np.nan)
        return z, J, residual

    def centre_values(self):
        """The values of the varied keys at which first guesses are expanded:
        ``centre`` (a study's input means) or the scenario's own (the race case)."""
        centre = self.centre or {}

        def own(k):
            try:
                return base_value(self.scenario, k)
            except KeyError:          # a key the file leaves to its default (water.kinematic_viscosity)
                return float(np.mean(self.values[k]))
        return {k: float(centre[k]) if k in centre else own(k) for k in self.values}

    def centre_guess(self, coords):
        """First guesses and preconditioners from the orbit at the centre values
        (``centre_values``: a study's input means, or the race case).

        At the centre: the orbit z_c by Newton's method, then in one batch of
        strokes the map's Jacobian J_c and its derivatives with respect to
        the varied values p (``_centre_orbit``). Each sample, at p = p_c +
        dp, is given the Jacobian model J_s = J_c + dJ/dp dp (+ 1/2
        d2J/dp_j2 dp_j^2 with a spread), the preconditioner P_s = (I -
        J_s)^-1 and the guess z_c + P_s g(dp) (Newton's first step from z_c),
        g(dp) the model of G(z_c; p_c + dp) - z_c: dG/dp dp, with a spread
        its quadratic Taylor polynomial (or, where the values a spread away
        have no boat or no stroke, the small steps as without one). The
        centre depends on the scenario,
        the keys, the spread and the steps a stroke only, so a sample's guess
        does not depend on its neighbours; it is computed once a process.

        Returns (guess (n, d), P (n, d, d)), or None when the centre has no
        stable orbit (periodic.stable): the search would find an orbit the boat
        never settles on (a crew without balance rolls over), so none is
        searched for.
        """
        centre = self.centre_values()
        keys = sorted(centre)
        steps = self.parameter_steps(keys, centre)
        key = (repr(self.scenario), self.N, tuple((k, centre[k]) for k in keys),
               None if steps is None else tuple(steps))
        if key not in _CENTRE_ORBITS:
            _CENTRE_ORBITS.clear()
            found = None
            if steps is not None:
                # values a spread away may have no boat (a cadence outside the
                # hull's coefficient table, a stroke that diverges): then the
                # small steps, which any centre with an orbit has
                try:
                    found = self._centre_orbit(coords, keys, centre, steps)
                except (ScenarioError,) + NUMERICAL_ERRORS:
                    found = None
            _CENTRE_ORBITS[key] = found if found is not None else self._centre_orbit(coords, keys, centre)
        found = _CENTRE_ORBITS[key]
        if found is None:
            return None
        z_c, J_c, dG_dp, dJ_dp, d2G_dp2, d2J_dp2 = found
        dp = np.stack([self.values[k] - centre[k] for k in keys], axis=-1)          # (n, k)
        J = J_c + np.einsum("kij,nk->nij", dJ_dp, dp)
        g = dp @ dG_dp.T
        if d2G_dp2 is not None:
            J = J + 0.5 * np.einsum("kij,nk->nij", d2J_dp2, dp * dp)
            g = g + 0.5 * np.einsum("ijk,nj,nk->ni", d2G_dp2, dp, dp)
        P = np.linalg.inv(np.eye(coords.dimension) - J)
        return z_c + np.einsum("nij,nj->ni", P, g), P

    def parameter_steps(self, keys, centre):
        """The steps (k,) in the varied values by which ``_centre_orbit`` takes
        its differences: the spread (a study's standard deviations, so that
        the model fits where the samples are), or None without one (forward
        differences at CENTRE_RELATIVE_STEP of each value)."""
        if not self.spread or not all(k in self.spread and float(self.spread[k]) > 0 for k in keys):
            return None
        return np.array([float(self.spread[k]) for k in keys])

    def _centre_orbit(self, coords, keys, centre, steps=None, h=1e-6):
        """(z_c, J_c (d, d), dG/dp (d, k), dJ/dp (k, d, d), d2G/dp2 (d, k, k),
        d2J/dp_j2 (k, d, d)) at the centre, or None; the last two None
        without ``steps``.

        Newton's method on the centre's stroke map to a residual of 1e-5 (as
        ``orbit_newton``: each iteration the d + 1 strokes of the forward
        differences in one batch), whose last stroke is the one of the
        derivatives, one wide batch at the last iterate z: the d + 1 strokes
        of the state's forward differences (step h) at each of the value
        sets p_c, p_c + s_j e_j and p_c - s_j e_j (``steps`` s), and single
        strokes from z at p_c + s_i e_i + s_j e_j (i < j): central
        differences for dG/dp and dJ/dp, the second differences for
        d2G/dp2 (all of it: the cross terms from the pairs) and the diagonal
        of d2J/dp2. Taken over the spread rather than at a small step, they
        are the secants of the map over the range the samples cover (on the
        paper studies J_c + dJ/dp dp from steps of 1e-3 of the values was
        off by 0.2 to 0.9 in its worst entry: the map is smooth only to
        about 1e-9, so differences at small steps of the values are
        noise-ridden, and the quadratic terms halve the first residual
        several times over). Without ``steps``: forward differences at
        CENTRE_RELATIVE_STEP of the values, p_c and p_c + s_j e_j only.
        Once the residual is within CENTRE_SPECULATE the next iteration runs
        the wide batch directly (Newton's convergence, r -> about 0.1 r^2 on
        the race cases, promises the tolerance there), instead of the d + 1
        strokes and then the wide batch at the same state.
        """
        c = BatchEngine(self.scenario, {k: np.array([centre[k]]) for k in keys},
                        steps_per_stroke=self.N)
        d, k = coords.dimension, len(keys)
        central = steps is not None
        if not central:
            steps = CENTRE_RELATIVE_STEP * np.array([max(abs(centre[q]), 1.0) for q in keys])
        # value set r: p_c (r = 0), then p_c + s_j e_j (and p_c - s_j e_j: central)
        shifts = [np.zeros(k)]
        for j in range(k):
            for sign in ((1.0, -1.0) if central else (1.0,)):
                shifts.append(sign * steps[j] * np.eye(k)[j])
        pairs = [(i, j) for i in range(k) for j in range(i + 1, k)] if central else []
        pair_shifts = [steps[i] * np.eye(k)[i] + steps[j] * np.eye(k)[j] for i, j in pairs]
        sets = len(shifts)
        values = {q: np.concatenate([np.repeat([centre[q] + sh[j] for sh in shifts], d + 1),
                                     [centre[q] + sh[j] for sh in pair_shifts]])
                  for j, q in enumerate(keys)}
        wide = BatchEngine(self.scenario, values, steps_per_stroke=self.N)
        narrow = c.subset(np.zeros(d + 1, dtype=int))
        offsets = np.vstack([np.zeros(d), h * np.eye(d)])                # (d + 1, d)
        z = coords.reduce(c.initial_state())[0]
        residual, G = np.inf, None
        for _ in range(CENTRE_NEWTON_ITERATIONS):
            if residual <= CENTRE_SPECULATE:
                G = _wide_strokes(wide, z, offsets, coords, sets, len(pairs))
                Gz = G[0][0]
            else:
                G, Gz = None, narrow.stroke_map(z + offsets, coords)[0]
            f = Gz[0] - z
            Jz = ((Gz[1:] - Gz[:1]) / h).T                               # J[i, j] = dG_i/dz_j
            residual = float(np.abs(f).max())
            if not (np.isfinite(residual) and np.all(np.isfinite(Jz))):
                return None
            if residual <= 1e-5:
                if G is None:        # converged on the narrow strokes: the wide ones at this z
                    G = _wide_strokes(wide, z, offsets, coords, sets, len(pairs))
                break
            z = z + np.linalg.solve(np.eye(d) - Jz, f)
        else:
            return None
        G, G_pairs = G
        Js = np.swapaxes((G[:, 1:] - G[:, :1]) / h, 1, 2)                        # (sets, d, d)
        if not periodic.stable(Js[0]):
            return None
        G0 = G[:, 0]                                                               # (sets, d)
        if central:
            plus, minus = slice(1, None, 2), slice(2, None, 2)
            dG_dp = ((G0[plus] - G0[minus]) / (2.0 * steps[:, None])).T            # (d, k)
            dJ_dp = (Js[plus] - Js[minus]) / (2.0 * steps[:, None, None])          # (k, d, d)
            d2J_dp2 = (Js[plus] - 2.0 * Js[:1] + Js[minus]) / (steps ** 2)[:, None, None]
            d2G = np.empty((d, k, k))
            for j in range(k):
                d2G[:, j, j] = (G0[plus][j] - 2.0 * G0[0] + G0[minus][j]) / steps[j] ** 2
            for (i, j), Gij in zip(pairs, G_pairs):
                d2G[:, i, j] = d2G[:, j, i] = ((Gij - G0[plus][i] - G0[plus][j] + G0[0])
                                               / (steps[i] * steps[j]))
            second = (d2G, d2J_dp2)
        else:
            dG_dp = ((G0[1:] - G0[:1]) / steps[:, None]).T                           # (d, k)
            dJ_dp = (Js[1:] - Js[:1]) / steps[:, None, None]                         # (k, d, d)
            second = (None, None)
        if not all(np.all(np.isfinite(a)) for a in (dG_dp, dJ_dp) + (second if central else ())):
            return None
        # Newton's step from z with the Jacobian there: z_c to about (1e-5)^2
        z_c = z + np.linalg.solve(np.eye(d) - Js[0], G0[0] - z)
        return (z_c, Js[0], dG_dp, dJ_dp) + second

    def run_plain(self, progress=None, averaging_strokes=None):
        """Integrate every sample stroke by stroke; returns a BatchResult.

        Transient strokes run until every live sample's last three
        stroke-to-stroke speed changes are within steady_tolerance (at least
        ``transient_strokes``, at most the scenario's max_strokes); then the
        averaging window of ``averaging_strokes`` strokes (default the
        scenario's, periodic.plain_window) follows for all.
        """
        sim = self.scenario["simulation"]
        n, N = self.n, self.N
        n_avg = averaging_strokes or periodic.plain_window(sim["averaging_strokes"])
        tol = sim["steady_tolerance"]
        steps = self.step_fraction * self.period[:, None]                  # (n, N) s
        y = self.initial_state()
        failure = [None] * n
        self.alive = np.ones(n, dtype=bool)
        speeds = []
        moments = WindowMoments(n, np.asarray(self.boat.hull.radii_of_gyration))
        k, window_start, x_window_start = 0, None, None
        while window_start is None or k < window_start + n_avg:
            x0 = y[:, 0].copy()
            in_window = window_start is not None
            y = self._stroke(y, k, steps, failure, moments if in_window else None)
            speeds.append((y[:, 0] - x0) / self.period)
            k += 1
            if not in_window:
                settled = ~self.alive | steady.is_steady(speeds, tol)
                if k >= self.transient and (settled.all() or k >= sim["max_strokes"]):
                    window_start, x_window_start = k, y[:, 0].copy()
                    change = steady.stroke_changes(speeds)
                    for s in np.flatnonzero(~settled):
                        failure[s] = (f"no periodic steady state after {k} strokes "
                                      f"(stroke speeds still change by {change[s]:.1e})")
            if progress:
                progress(k, window_start + n_avg if window_start is not None else None)
        V_X = (y[:, 0] - x_window_start) / (n_avg * self.period)
        trans, rot = moments.rms()
        eta = V_X / (trans.sum(axis=1) + rot.sum(axis=1))
        ok = np.array([f is None for f in failure])
        return BatchResult(np.where(ok, V_X, np.nan), np.where(ok, eta, np.nan),
                           np.array(speeds).T, failure,
                           np.where(ok[:, None], trans, np.nan), np.where(ok[:, None], rot, np.nan),
                           fallback=np.zeros(n, dtype=bool), strokes=np.full(n, k),
                           mean_yaw=np.where(ok, moments.mean_yaw(), np.nan))

    def _stroke(self, y, k, steps, failure, moments, powers=None):
        """One stroke of N RK4 steps (runge_kutta.CLASSICAL4, its stages at the
        tabulated phases: c = 0, 1/2, 1 of step i are the table's 2i, 2i + 1,
        2i + 2); records divergence; accumulates window moments (and, given
        ``powers``, a StrokePowers, the stroke's power terms)."""
        N = self.N
        h_prev = node = start = None
        for i in range(N):
            j = 2 * i
            h = steps[:, i:i + 1]
            k1 = self.rhs(j, y)
            if moments is not None and node is not None:
                moments.add(node, secondary_velocities(y, k1), h_prev, (yaw_node, (y[:, 3], k1[:, 3])))
            if powers is not None and start is not None:
                powers.add(self, *start, y, k1, h_prev)
            node, h_prev, start = secondary_velocities(y, k1), h, (j, y, k1)
            yaw_node = (y[:, 3], k1[:, 3])
            y = runge_kutta.step(lambda c, x, j=j: self.rhs((j + _HALF_STEPS[c]) % (2 * N), x),
                                 y, h, runge_kutta.CLASSICAL4, first=k1)
            bad = self.alive & ~(np.isfinite(y).all(axis=1) & (np.abs(y[:, 5]) < np.pi / 2))
            if bad.any():
                for s in np.flatnonzero(bad):
                    what = ("roll passed 90 degrees (capsize)" if np.isfinite(y[s]).all()
                            else "state is not a number")
                    t_fail = (k + self.nodes[s, i + 1]) * self.period[s]
                    failure[s] = f"diverged at t = {t_fail:.3f} s: {what}"
                self.alive &= ~bad
                dead = ~self.alive
                y[dead] = np.where(np.isfinite(y[dead]), y[dead], 0.0)
                y[dead, 5] = 0.0
        if moments is not None or powers is not None:
            k_end = self.rhs(0, y)
        if moments is not None:
            moments.add(node, secondary_velocities(y, k_end), h_prev, (yaw_node, (y[:, 3], k_end[:, 3])))
        if powers is not None:
            powers.add(self, *start, y, k_end, h_prev)
        return y

    def prescribed_powers(self):
        """(handle, blade law) (n,) W, cycle means over a stroke of the
        prescribed crew motion and oarlock forces: the rowers' handle power
        summed (power.rower_powers' integrand) and what the quasi-steady blade
        law at normal flow takes from the blade forces (power.energy_balance's
        ``blade_law``; NaN without the boat's blade), by Simpson's rule on each
        step (its node, midpoint and end, the tables' stage phases)."""
        from rowsim.components.oars import blade_slip_power
        from .power import blade_constants, handle_power
        b = self.boat
        N = self.N
        mids = 0.5 * (self.nodes[:, :-1] + self.nodes[:, 1:])
        phases = np.empty((2 * N, self.n))
        phases[0::2], phases[1::2] = self.nodes[:, :-1].T, mids.T
        loads = b.oars.loads(phases * self.period[None, :], self.crew["hands"])
        handle = handle_power(loads["hand_force"], self.crew["hand_velocity"])             # (2N, n)
        law = np.full_like(handle, np.nan)
        c = blade_constants(b.scenario)
        if c is not None:
            if c[3] is not None:
                raise ScenarioError(getattr(self.scenario, "path", "scenario"), "rigging.blade_lift_coefficient",
                                    "the batched engine's blade law is the one at normal flow "
                                    "(leave the lift out, or run the reference engine)")
            rho, A_d, A = (np.asarray(v, dtype=float)[..., None] for v in c[:3])    # (n, 1) or scalars
            F = loads["blade_force"]
            law = np.sum(blade_slip_power(np.hypot(F[..., 0], F[..., 1]), rho, A_d, A), axis=-1)

        def simpson(f):
            return np.sum((f[0::2] + 4.0 * f[1::2] + np.roll(f[0::2], -1, axis=0)) / 6.0
                          * self.step_fraction.T, axis=0)
        return simpson(handle), simpson(law)


# the centre's orbit and derivatives, by (scenario, steps a stroke, centre), for
# centre_guess: one entry, computed once a process (a study's chunks share it)
_CENTRE_ORBITS = {}

# the centre's Newton iteration (BatchEngine._centre_orbit): at most this many
# iterations, and the wide batch of the derivatives once the residual is
# within CENTRE_SPECULATE (m, rad, m/s, rad/s)
CENTRE_NEWTON_ITERATIONS = 8
CENTRE_SPECULATE = 1e-2
# the forward differences' step in the varied values without a spread, relative
# to each value (at least 1 in its unit)
CENTRE_RELATIVE_STEP = 1e-3


def _wide_strokes(wide, z, offsets, coords, sets, pairs):
    """One stroke of ``wide`` (BatchEngine._centre_orbit's sets (d + 1) + pairs
    samples): the first sets (d + 1) from the states z + offsets, the pairs
    from z. Returns (G (sets, d + 1, d), G of the pairs (pairs, d))."""
    d = z.size
    Z = np.concatenate([np.broadcast_to(z + offsets, (sets, d + 1, d)).reshape(-1, d),
                        np.broadcast_to(z, (pairs, d))])
    G = wide.stroke_map(Z, coords)[0]
    return G[:sets * (d + 1)].reshape(sets, d + 1, d), G[sets * (d + 1):]


# samples a block of the crew and oar tables holds (BatchEngine._tabulate)
TABLE_BLOCK = 100


def _join_blocks(crews, masses, forces, moments):
    """The tables of consecutive sample blocks (tuples over the blocks of what
    BatchEngine._tables gives) joined along the sample axis."""
    crew = {k: np.concatenate([c[k] for c in crews], axis=1 if crews[0][k].ndim >= 2 else 0)
            for k in crews[0]}
    return (crew, np.concatenate(masses), np.concatenate(forces, axis=1),
            np.concatenate(moments, axis=1))


# the crew and oar tables hold each step's node and midpoint: a stage at
# abscissa c of step i reads row 2i + _HALF_STEPS[c] (a tableau with other
# abscissae would need other tables)
_HALF_STEPS = {0.0: 0, 0.5: 1, 1.0: 2}


def secondary_velocities(y, dydt):
    """(v, v') at a node: G_dot (3) and r_g-free boat-frame omega (3), with their rates.

    omega_b = R^T omega has the rate R^T omega' (the term in R^T' omega vanishes).
    """
    R = rotation_matrix(y[:, 3], y[:, 4], y[:, 5])
    Rt = np.swapaxes(R, -1, -2)
    v = np.concatenate([y[:, 6:9], matvec(Rt, y[:, 9:12])], axis=1)
    a = np.concatenate([dydt[:, 6:9], matvec(Rt, dydt[:, 9:12])], axis=1)
    return v, a


class WindowMoments:
    """Time integrals of the velocities and their squares over the averaging window.

    Each step's velocities are the cubic Hermite interpolant of the values and
    rates at its two nodes (fourth order, like the scheme), integrated by
    4-point Gauss-Legendre (exact for its square), so non-uniform steps cost
    no accuracy.
    """
    _s, _w = np.polynomial.legendre.leggauss(4)
    S = 0.5 * (_s + 1.0)
    W = 0.5 * _w

    def __init__(self, n, radii_of_gyration):
        self.r_g = radii_of_gyration
        self.first = np.zeros((n, 6))
        self.second = np.zeros((n, 6))
        self.time = np.zeros((n, 1))
        self.yaw = np.zeros(n)

    def add(self, a, b, h, yaw=None):
        (v0, a0), (v1, a1) = a, b
        for s, w in zip(self.S, self.W):
            h00 = 2 * s ** 3 - 3 * s ** 2 + 1
            h10 = s ** 3 - 2 * s ** 2 + s
            h01 = -2 * s ** 3 + 3 * s ** 2
            h11 = s ** 3 - s ** 2
            p = h00 * v0 + h10 * h * a0 + h01 * v1 + h11 * h * a1
            self.first += w * h * p
            self.second += w * h * p * p
        self.time += h
        if yaw is not None:      # ((psi, psi') at a, at b): the Hermite cubic's integral
            (p0, d0), (p1, d1) = yaw
            hh = h[:, 0]
            self.yaw += 0.5 * hh * (p0 + p1) + hh ** 2 * (d0 - d1) / 12.0

    def mean_yaw(self):
        """Mean yaw (rad) over the window, (n,)."""
        return self.yaw / self.time[:, 0]

    def rms(self):
        """(rms of G_dot_i - V_i, rms of r_gi omega_i), each (n, 3)."""
        mean = self.first / self.time
        var = np.maximum(self.second / self.time - mean ** 2, 0.0)
        return np.sqrt(var[:, :3]), self.r_g * np.sqrt(self.second[:, 3:] / self.time)


class StrokePowers:
    """Cycle means over one stroke of the two state-dependent terms of the
    crew's energy balance (power.energy_balance), W:

      prop   sum over the blades of F_blade . (G' + omega x R x_blade), the
             power of the blade forces on the moving boat: with the oar
             tables' total force F and moment M about G (boat frame,
             Oars.loads) it is F . R^T G' + R^T omega . M; the blades' slip is
             the handle power minus it (their velocity relative to the boat
             does minus the handle's power, the lever being massless);
      crew   the power that moves the crew's masses relative to the hull
             (power.crew_motion_power, the reference's formula).

    Each RK4 step is integrated by Simpson's rule: its start, its end and the
    midpoint of the cubic Hermite through them (the state's rate there from
    the right-hand side).
    """

    def __init__(self, n):
        self.prop = np.zeros(n)
        self.crew = np.zeros(n)
        self.time = np.zeros(n)

    @staticmethod
    def terms(engine, j, y, dydt):
        """(prop, crew) (n,) W at stage phase index j, states y and rates dydt."""
        R = rotation_matrix(y[:, 3], y[:, 4], y[:, 5])
        Rt = np.swapaxes(R, -1, -2)
        w = y[:, 9:12]
        w_b = matvec(Rt, w)
        prop = (np.sum(engine.oar_force[j] * matvec(Rt, y[:, 6:9]), axis=1)
                + np.sum(engine.oar_moment[j] * w_b, axis=1))
        crew = crew_motion_power(R, w, dydt[:, 6:9], dydt[:, 9:12], engine.crew["s1"][j],
                                 engine.crew["sxv"][j], engine.boat.hull.g_vec)
        return prop, crew

    def add(self, engine, j, ya, ka, yb, kb, h):
        """One step from (ya, ka) at stage index j to (yb, kb), h (n, 1) s."""
        y_m = 0.5 * (ya + yb) + h / 8.0 * (ka - kb)
        k_m = engine.rhs(j + 1, y_m)
        a = self.terms(engine, j, ya, ka)
        m = self.terms(engine, j + 1, y_m, k_m)
        b = self.terms(engine, (j + 2) % (2 * engine.N), yb, kb)
        hh = h[:, 0]
        self.prop += hh / 6.0 * (a[0] + 4.0 * m[0] + b[0])
        self.crew += hh / 6.0 * (a[1] + 4.0 * m[1] + b[1])
        self.time += hh

    def means(self):
        return self.prop / self.time, self.crew / self.time


def stroke_nodes(drive_fraction, technique, N):
    """Step nodes over one stroke (phases 0..1, shape (n, N + 1)) for each sample.

    The stroke is cut at its kinks (rowers.kink_phases: the catch, the end of
    the drive and every edge of the legs, trunk and arms windows) and at its
    end; the N steps are shared among the pieces in proportion to their
    length (at least one each), uniform within a piece (numpy.linspace's
    arithmetic, start + k (end - start) / m). Samples whose pieces get the
    same counts are done together.
    """
    d = np.atleast_1d(np.asarray(drive_fraction, dtype=float))
    cuts = np.round(np.append(kink_phases(d, technique), np.ones((d.size, 1)), axis=1), 14)
    cuts = np.sort(cuts, axis=1)
    nodes = np.empty((d.size, N + 1))
    nodes[:, -1] = 1.0
    # the distinct cuts of each sample (np.unique of its row), rows with the
    # same repeats together
    repeat = np.diff(cuts, axis=1) == 0.0
    for pattern in np.unique(repeat, axis=0):
        rows = np.flatnonzero(np.all(repeat == pattern, axis=1))
        c = cuts[rows][:, np.append(True, ~pattern)]                 # (r, pieces + 1)
        lengths = np.diff(c, axis=1)
        counts = np.maximum(1, np.floor(lengths * N).astype(int))
        # the rounding's leftover steps, row by row as a loop over one sample
        # would give them: take from the largest count, give where the step is longest
        while np.any(over := counts.sum(axis=1) > N):
            r = np.flatnonzero(over)
            counts[r, np.argmax(counts[r], axis=1)] -= 1
        while np.any(under := counts.sum(axis=1) < N):
            r = np.flatnonzero(under)
            counts[r, np.argmax(lengths[r] / counts[r], axis=1)] += 1
        for split in np.unique(counts, axis=0):
            same = np.flatnonzero(np.all(counts == split, axis=1))
            a, b = c[same, :-1], c[same, 1:]
            pieces = [np.arange(m, dtype=float)[None, :] * ((b[:, j] - a[:, j]) / max(m, 1))[:, None]
                      + a[:, j, None] for j, m in enumerate(split)]       # m = 0: an empty piece
            nodes[rows[same], :-1] = np.concatenate(pieces, axis=1)
    return nodes

