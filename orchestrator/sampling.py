"""Input distributions and seeded sampling for the PCE study (model.md section 7).

Each uncertain input is described by a tuple ``(kind, mean, std)`` in its own
physical unit (strokes/min, N, kg, ...):

* ``"normal"``  -- the paper's case: parameter = mean + std * xi, xi ~ N(0, 1);
  the matching orthonormal basis is probabilists' Hermite.
* ``"uniform"`` -- parameter = mean + sqrt(3) * std * xi, xi ~ U(-1, 1), so the
  parameter has the given mean and standard deviation; basis: Legendre.

``scale`` below is the factor multiplying xi (std for a normal, sqrt(3) std for
a uniform), i.e. physical units per unit of xi.

Sampling goes through chaospy (unit hypercube -> inverse Rosenblatt map of the
standardised variables) and is reproducible with ``seed``.  The Sobol and
Halton sequences are deterministic: for them the seed changes nothing (the same
points come back for every seed), which is reproducible but not a
randomised-QMC replicate.
"""
from __future__ import annotations

import math

import chaospy
import numpy as np

SAMPLERS = {
    "monte-carlo": "random",
    "latin-hypercube": "latin_hypercube",
    "sobol": "sobol",
    "halton": "halton",
}

KINDS = ("normal", "uniform")


def normalise_distributions(distributions):
    """Validate ``[(kind, mean, std), ...]`` and return it as a list of tuples."""
    out = []
    for item in distributions:
        kind, mean, std = item
        kind = str(kind).lower()
        if kind not in KINDS:
            raise ValueError(f"unknown distribution kind {kind!r}; use one of {KINDS}")
        if not std > 0:
            raise ValueError(f"standard deviation must be positive, got {std!r}")
        out.append((kind, float(mean), float(std)))
    if not out:
        raise ValueError("at least one input distribution is needed")
    return out


def scales(distributions):
    """Physical units per unit of xi for each input (std, or sqrt(3) std)."""
    return np.array([std if kind == "normal" else math.sqrt(3.0) * std
                     for kind, _, std in normalise_distributions(distributions)])


def means(distributions):
    """Mean of each input, in its physical unit."""
    return np.array([mean for _, mean, _ in normalise_distributions(distributions)])


def kinds(distributions):
    """Tuple of distribution kinds ("normal"/"uniform"), one per input."""
    return tuple(kind for kind, _, _ in normalise_distributions(distributions))


def standard_joint(distributions):
    """chaospy joint distribution of the standardised variables xi."""
    marginals = [chaospy.Normal(0.0, 1.0) if kind == "normal" else chaospy.Uniform(-1.0, 1.0)
                 for kind in kinds(distributions)]
    return chaospy.J(*marginals)


def to_physical(xi, distributions):
    """x = mean + scale * xi, shape (n_samples, n_inputs), physical units."""
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    return means(distributions) + scales(distributions) * xi


def to_standard(x, distributions):
    """xi = (x - mean) / scale, the inverse of :func:`to_physical`."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    return (x - means(distributions)) / scales(distributions)


def sample(distributions, n, sampler="latin-hypercube", seed=0):
    """Draw ``n`` input samples (model.md section 7).

    Returns ``(xi, x)``: the standardised variables and the physical-unit
    parameters, both of shape (n, n_inputs).  ``sampler`` is one of
    "monte-carlo", "latin-hypercube" (the paper's choice), "sobol", "halton".
    """
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}; use one of {tuple(SAMPLERS)}")
    n = int(n)
    if n < 1:
        raise ValueError("need at least one sample")
    joint = standard_joint(distributions)
    raw = joint.sample(n, rule=SAMPLERS[sampler], seed=seed, include_axis_dim=True)
    xi = np.ascontiguousarray(np.asarray(raw, dtype=float).reshape(len(joint), n).T)
    return xi, to_physical(xi, distributions)
