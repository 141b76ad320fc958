"""The periodic orbit of a stroke map, by Anderson acceleration, per sample.

A boat at its periodic steady state repeats its motion every stroke: with the
state at the catch written as z (everything but what only drifts: the surge
and sway positions, and the heading), one stroke is a map z -> G(z) and the
steady state is its fixed point z* = G(z*). Integrating stroke after stroke is
the plain iteration z_{k+1} = G(z_k), which converges only as fast as the
slowest mode of the boat decays (the surge velocity relaxes by about 1/e a
stroke). Anderson acceleration (type II, Walker & Ni, SIAM J. Numer. Anal. 49
(2011) 1715-1735, algorithm AA with mixing 1) combines the last ``memory``
map evaluations:

    f_k = G(z_k) - z_k,   dF = [f_{j+1} - f_j],   dG = [G(z_{j+1}) - G(z_j)]
    gamma = argmin || W (f_k - dF gamma) ||_2
    z_{k+1} = G(z_k) - dG gamma

with W the diagonal of 1 / ``scale`` (the components' units differ). On a
linear map it is a Krylov method (GMRES-equivalent), so it reaches the fixed
point of a d-dimensional affine map in at most d + 1 evaluations; on the
stroke map it converges in a few strokes where the plain iteration needs
tens.

Samples are rows of a batch: each keeps its own history, converges at its own
pace, and a finished sample is no longer passed to the map. The map is told
which samples to advance.

>>> import numpy as np
>>> A = np.array([[0.5, 0.2], [0.0, 0.9]]); b = np.array([1.0, 2.0])
>>> r = anderson(lambda z, idx: (z @ A.T + b, {}), np.zeros((1, 2)), np.ones(2), 1e-12, 20)
>>> bool(np.allclose(r.fixed_point[0], np.linalg.solve(np.eye(2) - A, b))), int(r.evaluations[0]) <= 4
(True, True)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class FixedPoint:
    """Per-sample outcome of :func:`anderson`.

    fixed_point (n, d): the last iterate z_k whose map value G(z_k) met the
    tolerance; residual (n,): max_i |G(z_k) - z_k|_i / scale_i there;
    converged (n,) bool; evaluations (n,): map evaluations spent on each
    sample; info: {key: (n, ...) array}, what the map returned for each
    sample's last evaluation (the stroke that starts at ``fixed_point``).
    """
    fixed_point: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    evaluations: np.ndarray
    info: dict


def anderson(stroke_map, z0, scale, tol, max_evaluations, memory=5, regularisation=1e-14,
             precondition=None):
    """Fixed points of a batched map by Anderson acceleration.

    stroke_map(z, idx) -> (G(z), info): z (m, d) the states of the samples
    ``idx`` (indices into the batch, (m,)); info a dict of (m, ...) arrays
    describing each evaluation (kept for each sample's last one).
    z0 (n, d) first guesses; scale (d,) or (n, d): the size of one unit of
    each component in the residual (tol is relative to it); max_evaluations:
    the budget per sample; memory: past evaluations combined (0 is the plain
    iteration). precondition: None or P, (d, d) or (n, d, d), an estimate of
    (I - J)^-1 with J the map's Jacobian at the fixed point: the iteration is
    then on H(z) = z + P (G(z) - z) (Newton's step with a fixed Jacobian, whose
    fixed points are G's; with P exact a linear map's in one step), the
    residual still G(z) - z. Returns a :class:`FixedPoint`; samples out of
    budget have converged False and their last iterate.
    """
    z = np.array(z0, dtype=float)
    n, d = z.shape
    scale = np.broadcast_to(np.asarray(scale, dtype=float), (n, d))
    if precondition is not None:
        precondition = np.broadcast_to(np.asarray(precondition, dtype=float), (n, d, d))
    converged = np.zeros(n, dtype=bool)
    residual = np.full(n, np.inf)
    evaluations = np.zeros(n, dtype=int)
    fixed = z.copy()
    info_out = {}
    active = np.arange(n)
    hist_f, hist_g = [], []              # (m_active, d) per past evaluation, weighted f and raw g
    while active.size:
        za = z[active]
        g, info = stroke_map(za, active)
        g = np.asarray(g, dtype=float)
        evaluations[active] += 1
        f = (g - za) / scale[active]
        res = np.abs(f).max(axis=1)
        res = np.where(np.isfinite(res), res, np.inf)
        residual[active] = res
        done = res <= tol
        out = done | (evaluations[active] >= max_evaluations) | ~np.isfinite(g).all(axis=1)
        fixed[active] = za
        for key, v in info.items():
            v = np.asarray(v)
            if key not in info_out:
                info_out[key] = np.full((n,) + v.shape[1:], np.nan if v.dtype.kind == "f" else 0,
                                        dtype=v.dtype)
            info_out[key][active] = v
        converged[active[done]] = True
        if precondition is not None:
            step = np.einsum("mij,mj->mi", precondition[active], g - za)
            g, f = za + step, step / scale[active]
        keep = ~out
        hist_f = [h[keep] for h in hist_f] + [f[keep]]
        hist_g = [h[keep] for h in hist_g] + [g[keep]]
        active = active[keep]
        f, g = f[keep], g[keep]
        if memory > 0 and len(hist_f) > 1:
            hist_f, hist_g = hist_f[-(memory + 1):], hist_g[-(memory + 1):]
            dF = np.stack([b - a for a, b in zip(hist_f[:-1], hist_f[1:])], axis=-1)   # (m, d, k)
            dG = np.stack([b - a for a, b in zip(hist_g[:-1], hist_g[1:])], axis=-1)
            gram = np.einsum("mdi,mdj->mij", dF, dF)
            diag = np.einsum("mii->mi", gram)
            gram = gram + regularisation * (diag.max(axis=1)[:, None, None] + 1e-300) \
                * np.eye(gram.shape[-1])
            gamma = np.linalg.solve(gram, np.einsum("mdi,md->mi", dF, f)[..., None])[..., 0]
            z[active] = g - np.einsum("mdi,mi->md", dG, gamma)
        else:
            z[active] = g
    return FixedPoint(fixed, residual, converged, evaluations, info_out)


# ----------------------------------------------------------------- the boat's stroke map
#
# The settings of the orbit search (model.md section 6), for both engines.
#
# TOLERANCE: the map's residual max_i |G(z) - z|_i in SI units (m, rad, m/s,
# rad/s; SCALE = 1). benchmarks/orbit_tolerance.py solves both paper studies'
# race cases and the 8 samples of each design farthest from its mean at 1e-12
# and at looser tolerances: the stroke that starts at an iterate of residual r
# has V_X within 0.35 r and eta within 0.5 r (relative) of the 1e-12 orbit's
# (measured at 1e-7: 1.7e-8 and 2.3e-8), and each decade of r costs about
# half a stroke. At 1e-7 V_X and eta are within about 1e-7 of the map's
# exact orbit (every sample of both paper studies against their results at
# 1e-8: at most 3.4e-8 and 1.0e-7, medians 1.5e-9 and 2.7e-9, M4-; 2.6e-8 and
# 5.5e-8, LW1x): 100 times below the agreement with the plain method asked for (1e-5,
# 1e-4; the plain method's own settling is up to 8e-6), 100 to 600 times
# below the batched engine's step error (1e-5 to 6e-5 at 40-50 steps a
# stroke), 100 times below the rms error of the paper studies' V_X expansions
# (the square root of their LOO errors, 1.7e-7, times the spread of V_X:
# 1.3e-5 and 0.8e-5 relative; their sensitivities moved by at most 4.6e-6
# relative, Sobol indices and LOO errors by less than their printed digits)
# and about the reference's own integration tolerance (RK45 rtol 1e-7),
# so no result downstream depends on it; and
# 10^6 above a stroke's rounding (about 1e-13), so it is reached without
# stalling. At 1e-8 (the tolerance before) a sample took 0.35 to 0.4 strokes
# more (3.43 against 3.08 on the LW1x study's first 128 samples, 3.52 against
# 3.12 on the M4- study's first 500).
TOLERANCE = 1e-7
SCALE = 1.0
MAX_EVALUATIONS = 40        # strokes of search before a sample falls back to the plain transient
MEMORY = 5                  # past evaluations Anderson combines
# the plain method's window where the orbit search is not used or failed:
# the paper's 15 strokes after the steady state (model.md section 6)
PLAIN_AVERAGING_STROKES = 15


def uses_orbit(averaging_strokes):
    """Whether ``simulation.averaging_strokes`` asks for the orbit search (1)
    rather than the plain transient and an n-stroke window (n > 1)."""
    return int(averaging_strokes) == 1


def plain_window(averaging_strokes):
    """Strokes the plain method averages over: the scenario's, or the paper's
    15 where the scenario asks for the orbit search (a fallback, an engine
    without the search)."""
    n = int(averaging_strokes)
    return PLAIN_AVERAGING_STROKES if uses_orbit(n) else n


def stable(jacobian):
    """Whether a periodic orbit whose stroke map has this Jacobian (d, d) is
    stable: every eigenvalue inside the unit circle, so that the boat, left to
    itself, settles on it (the plain transient converges to it)."""
    return bool(np.abs(np.linalg.eigvals(jacobian)).max() < 1.0)


class StrokeCoordinates:
    """The periodic part z of the hull state y (components/hull.py: X, Y, Z,
    yaw, pitch, roll, G_dot (3), omega (3), global frame) at a catch.

    The surge and sway positions X, Y only drift and are left out. Water and
    gravity are unchanged by a rotation about the vertical, so unless a rudder
    holds the course (``hydrodynamics`` steering stiffness K_psi > 0, which
    restores the yaw itself) the heading is left out too and the horizontal
    velocities and angular velocities are taken in the heading frame
    (rotated by -yaw): the map is then the same for every constant yaw offset
    and its fixed point unique. z is then (Z, pitch, roll, heading-frame
    G_dot (3), heading-frame omega (3)), 9 components; with a rudder (Z, yaw,
    pitch, roll, G_dot (3), omega (3)), 10. ``expand`` starts the stroke at
    X = Y = 0 (and yaw 0 without a rudder); ``turn`` is the yaw a stroke
    turned the boat through, which must vanish on a periodic orbit.
    """

    def __init__(self, keep_heading):
        self.keep_heading = bool(keep_heading)
        self.columns = [2, 3, 4, 5, 6, 7, 8, 9, 10, 11] if keep_heading else [2, 4, 5, 6, 7, 8, 9, 10, 11]
        self.dimension = len(self.columns)

    @classmethod
    def for_boat(cls, boat):
        stiffness = np.asarray(boat.hydrodynamics.steering[0], dtype=float)
        return cls(bool(np.any(stiffness != 0.0)))

    def reduce(self, y):
        """z (n, d) of states y (n, 12)."""
        y = np.asarray(y, dtype=float)
        if self.keep_heading:
            return y[:, self.columns].copy()
        out = y[:, self.columns].copy()
        c, s = np.cos(y[:, 3]), np.sin(y[:, 3])
        for i in (3, 6):                               # (G_dot_X, G_dot_Y), (omega_X, omega_Y) in z
            gx, gy = out[:, i].copy(), out[:, i + 1].copy()
            out[:, i], out[:, i + 1] = c * gx + s * gy, -s * gx + c * gy
        return out

    def expand(self, z):
        """States y (n, 12) at X = Y = 0 (and yaw 0 without a rudder) of z (n, d)."""
        z = np.asarray(z, dtype=float)
        y = np.zeros((z.shape[0], 12))
        y[:, self.columns] = z
        return y

    def turn(self, y_start, y_end):
        """Yaw turned through over a stroke (rad, (n,))."""
        return np.asarray(y_end)[:, 3] - np.asarray(y_start)[:, 3]
