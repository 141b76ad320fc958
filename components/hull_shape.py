"""Parametric hull shape and its sections (model.md section 5, geometry).

A rowing shell is long and narrow with nearly semicircular sections. The
shape used here: station sections are circles of radius

    a(x) = a0 (1 - (2 (x - x_m) / L)^2)^p        for |x - x_m| <= L / 2

whose centres lie on one straight line z = z_c (boat frame) running the
length of the hull, with vertical sides above that line up to the sheer at
z_c + freeboard. At a waterline through the centre line every section is
immersed to its full semicircle; the keel line rises towards both ends
(rocker). p sets the fullness: the prismatic coefficient is the integral of
(1 - u^2)^(2p) over [-1, 1] divided by 2 (8/15 for p = 1).

Everything is per station: ``section_properties(a, h)`` gives, for a section of
radius a whose centre lies a depth h below the water surface, the immersed
area, the wetted girth and the waterline breadth. Because a circle is
unchanged by rotation about its centre, a section's buoyancy acts along the
vertical through its centre while it is immersed no deeper than its centre
(h <= 0), whatever the roll; with vertical sides (h > 0) that remains the
small-angle result.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class HullShape:
    length: float            # L, waterline length of the section-centre line, m
    section_radius: float    # a0, largest section radius (half the largest beam), m
    fullness: float          # p, exponent of the section-radius law
    centre_z: float          # z_c, height of the section-centre line in the boat frame, m
    midship_x: float         # x_m, boat-frame x of the mid-length, m
    freeboard: float         # sheer height above the centre line, m
    stations: int = 80       # strips along the length

    def station_x(self):
        """Station midpoints (m, boat frame) and strip widths (m)."""
        edges = self.midship_x + np.linspace(-0.5, 0.5, self.stations + 1) * self.length
        return 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)

    def station_radius(self, x=None):
        """Section radius a(x), m."""
        if x is None:
            x = self.station_x()[0]
        u = 2.0 * (np.asarray(x) - self.midship_x) / self.length
        return self.section_radius * np.clip(1.0 - u * u, 0.0, None) ** self.fullness


def section_properties(a, h, freeboard):
    """Immersed area (m^2), wetted girth (m) and waterline breadth (m) of one section.

    a: section radius; h: depth of the section centre below the water surface
    (negative when the centre is above water); freeboard: the sides end at
    h = freeboard (deeper, the section is swamped and its area stops growing).
    Works elementwise on arrays.
    """
    a = np.asarray(a, dtype=float)
    h = np.minimum(np.asarray(h, dtype=float), freeboard)
    submerged = np.minimum(h, 0.0)
    d = np.maximum(a + submerged, 0.0)                  # immersion of the circular part
    half_b = np.sqrt(np.maximum(d * (2.0 * a - d), 0.0))
    arc = a * np.arccos(np.clip(-submerged / a, -1.0, 1.0))  # a angle; (a - d) / a, a > 0 everywhere
    wall = h - submerged                                 # max(h, 0): height up the vertical sides
    half_girth = arc + wall
    area = a * (half_girth + wall) - (a - d) * half_b
    return area, 2.0 * half_girth, 2.0 * half_b


def section_area_integral(a, h, freeboard):
    """Q(h) = integral of the immersed area from the dry state to depth h (m^3/m).

    The hydrostatic potential energy of a strip of width dx is rho g Q(h) dx
    (used by the energy test).
    """
    from scipy.integrate import quad
    lo = -np.asarray(a, dtype=float)
    return np.array([quad(lambda s, ai=ai: section_properties(ai, s, freeboard)[0], li, hi)[0]
                     for ai, li, hi in np.broadcast(a, lo, h)])
