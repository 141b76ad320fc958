"""Environment unit: wind, air and water temperature; air drag on crew and hull.

model.md section 5.6. The weather of a boat file's ``[environment]`` table
(every value SI, angles in degrees):

- wind_speed U_w (m/s) and wind_direction theta (deg): the direction the
  wind comes FROM, relative to the course: 0 a head wind (blowing from the
  finish towards the start, along -X), 180 a tail wind, 90 from port (+Y).
  The wind's velocity over the water is W = -U_w (cos theta, sin theta, 0).
- air_temperature (deg C): the air's density, ideal gas at the standard
  sea-level pressure, rho_a = p0 / (R_d (T + 273.15)), p0 = 101325 Pa
  (ISO 2533:1975 standard atmosphere), R_d = 287.05 J/(kg K) (dry air).
- water_temperature (deg C): the water's density and kinematic viscosity
  from the ITTC fresh-water table (ITTC Recommended Procedure 7.5-02-01-03,
  "Fresh Water and Seawater Properties", 2011), interpolated linearly in
  density and in log viscosity between its 5 K rows; they feed the friction
  law of the resistance (components/hydrodynamics.py, model.md section 5.3).

- current_speed C (m/s): the water's speed over the ground along the course,
  positive towards the finish (a following stream, as on a river rowed
  downstream), negative against it; uniform over the course, 0 on a lake.

Frames: the hull's state (its position and velocity, the components' G and
G') is relative to the water, so the water's forces (resistance, radiation,
hydrostatics, the blades' slip) are those of still water, exactly (a uniform
current is a Galilean change of frame). Over the ground the hull moves at
G' + (C, 0, 0), and the course position is X + C t (orchestrator/race.py;
``mean_course_speed`` = V_X + C, orchestrator/metrics.py). The wind is
given over the ground, as it is measured on the bank.

Air drag: the air moves past the boat at the apparent wind W_a = W - V_h,
V_h the horizontal velocity of the hull's centre of gravity over the ground
(global), G' + (C, 0, 0). The
crew and the hull above water take the quadratic drag

    F_air = 1/2 rho_a (C_D A) |W_a| W_a        (global, horizontal)

with C_D A = crew_drag_area (1 + (n_rowers - 1) trailing_drag_fraction) +
hull_drag_area (m^2, drag areas: drag coefficient times frontal area, from
the boat file; trailing_drag_fraction, dimensionless, the drag area of each
rower behind the first as a fraction of a lone rower's, 1 by default: no
rower sheltered by the one ahead), the same area for
every horizontal direction of the apparent wind (the frontal one; a side
wind on the longer side areas is underestimated). It acts at the point
``air_centre_height`` above G along the boat's z axis, so its moment about G
is r x F_air with r = R (0, 0, h). A tail wind equal to the boat's speed
leaves no air drag (W_a = 0).

Every function takes floats or numpy arrays (samples of a batch broadcast
against states (n, ...)), as the other components do.
"""
from __future__ import annotations

import numpy as np

from .vectors import cross, stack3

# ITTC 7.5-02-01-03 (2011), fresh water: temperature (deg C), density (kg/m^3),
# kinematic viscosity (1e-6 m^2/s)
ITTC_TEMPERATURE = np.array([0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0])
ITTC_DENSITY = np.array([999.8426, 999.9668, 999.7026, 999.1026, 998.2071,
                         997.0479, 995.6502, 994.0349, 992.2187])
ITTC_VISCOSITY = 1e-6 * np.array([1.7918, 1.5182, 1.3063, 1.1386, 1.0034,
                                  0.8926, 0.8007, 0.7234, 0.6579])
REFERENCE_WATER_TEMPERATURE = 20.0   # deg C: the boat files' [water] values are at 20 C
STANDARD_PRESSURE = 101325.0         # Pa, ISO 2533 sea level
DRY_AIR_GAS_CONSTANT = 287.05        # J/(kg K)

# defaults of the [environment] keys a boat file may leave out (model.md section 5.6)
DEFAULTS = {
    "wind_speed": 0.0,               # m/s, still air
    "wind_direction": 0.0,           # deg, 0 head wind
    "air_temperature": 20.0,         # deg C
    "water_temperature": 20.0,       # deg C
    "current_speed": 0.0,            # m/s over the ground, + towards the finish: still water
    # m^2 per rower: frontal area of an upright rower 0.51 m^2 (Br. J. Sports
    # Med., "Sample dimensions" table for a coxless eight, rower upright
    # 85 x 60 cm) times C_D = 0.9 for a seated human body (Hoerner 1965,
    # Fluid-Dynamic Drag, ch. 3, 0.9-1.2 for a person, the lower end for a
    # seated, compact posture; assumed)
    "crew_drag_area": 0.46,
    # 1: each rower behind the first takes a lone rower's drag area (no
    # shelter; docs/model-choices.md, "Environment"). A fraction below 1 is
    # the shelter of a rower in the wake of the one ahead (no rowing
    # measurement read: a cycling team-pursuit line gives about 0.54 for
    # positions 2-4, Fitton, Symons and Caddy 2018, Proc. IMechE P)
    "trailing_drag_fraction": 1.0,
    # m^2: hull above the waterline and riggers, 0.055 + 0.033 m^2 frontal
    # for an eight (same table), C_D 1 (bluff, assumed); the same for every
    # boat (assumed: the shell's section above water barely changes with size)
    "hull_drag_area": 0.09,
    # m: height above the hull's G at which the air force acts: the trunk's
    # centre of area of a seated rower, about 0.45 m above the seat (Winter
    # 2009 segment lengths, assumed), the seat about 3 cm above G (boat files)
    "air_centre_height": 0.48,
}


def water_density(temperature):
    """Fresh-water density (kg/m^3) at ``temperature`` (deg C, 0..40), ITTC 2011."""
    return np.interp(temperature, ITTC_TEMPERATURE, ITTC_DENSITY)


def water_viscosity(temperature):
    """Fresh-water kinematic viscosity (m^2/s) at ``temperature`` (deg C, 0..40), ITTC 2011."""
    return np.exp(np.interp(temperature, ITTC_TEMPERATURE, np.log(ITTC_VISCOSITY)))


def air_density(temperature):
    """Dry-air density (kg/m^3) at ``temperature`` (deg C) and 101325 Pa."""
    return STANDARD_PRESSURE / (DRY_AIR_GAS_CONSTANT * (np.asarray(temperature) + 273.15))


def friction_water(sc):
    """(density kg/m^3, kinematic viscosity m^2/s) of the resistance's friction law.

    The kinematic viscosity is ``water.kinematic_viscosity`` when the boat file
    gives it, else the ITTC value at ``environment.water_temperature``. The
    density is ``water.density`` (the boat file's water, at 20 C) times the
    ITTC density ratio rho(T) / rho(20 C), so fresh water at 20 C is exactly the
    file's value and salt water keeps its own density.
    """
    w = sc["water"]
    T = sc.get("environment", {}).get("water_temperature", REFERENCE_WATER_TEMPERATURE)
    # an FMU's parameter 0 stands for "not given" (fmu_build.default_parameters)
    # given (a float, or a study's array), else from the temperature; 0 is the
    # FMUs' "not given" (an FMU parameter cannot be absent)
    given = w.get("kinematic_viscosity")
    nu = given if given is not None and np.all(np.asarray(given) > 0.0) else water_viscosity(T)
    rho = w["density"] * water_density(T) / water_density(REFERENCE_WATER_TEMPERATURE)
    return rho, nu


def wind_velocity(speed, direction):
    """The wind's global velocity (m/s, (..., 3)) from its speed (m/s) and the
    direction it comes from (deg, 0 head wind, 180 tail wind, 90 from port)."""
    th = np.radians(direction)
    s = np.asarray(speed, dtype=float)
    # cos and sin snapped to 0 within rounding of their zeros, so that a head,
    # tail or side wind has no component across it (sin(pi) is 1.2e-16 in floats)
    c, d = np.cos(th), np.sin(th)
    c, d = np.where(np.abs(c) < 1e-12, 0.0, c), np.where(np.abs(d) < 1e-12, 0.0, d)
    return stack3(-s * c, -s * d, 0.0 * s * th)


class Environment:
    """Air drag on crew and hull (model.md section 5.6).

    wind_speed (m/s), wind_direction (deg); air_temperature (deg C);
    drag_area C_D A (m^2, crew and hull together); centre_height h (m above G
    along the boat's z); current_speed C (m/s, the water over the ground along
    +X). Parameters may be arrays over samples.

    >>> e = Environment(3.0, 0.0, 20.0, 0.5, 0.48, current_speed=1.0)
    >>> (e.apparent_wind([4.0, 0.0, 0.0]) + 0.0).tolist()   # 3 m/s head wind, 4 + 1 m/s over ground
    [-8.0, 0.0, 0.0]
    """

    def __init__(self, wind_speed, wind_direction, air_temperature, drag_area, centre_height,
                 current_speed=0.0):
        self.wind = wind_velocity(wind_speed, wind_direction)              # (..., 3), over ground
        c = np.asarray(current_speed, dtype=float)
        self.current = stack3(c, 0.0 * c, 0.0 * c)                         # (..., 3), over ground
        self.air_density = air_density(air_temperature)
        self.drag_area = np.asarray(drag_area, dtype=float)
        self.centre_height = np.asarray(centre_height, dtype=float)
        self.coefficient = 0.5 * self.air_density * self.drag_area          # N s^2/m^2

    def apparent_wind(self, velocity):
        """The air's horizontal velocity relative to G (global, (..., 3), m/s)
        for G's global velocity ``velocity`` (..., 3) relative to the water."""
        v = np.asarray(velocity, dtype=float)
        w = self.wind - self.current - v
        return stack3(w[..., 0], w[..., 1], 0.0 * w[..., 2])

    def loads(self, velocity, rotation):
        """Air force (N) and moment about G (N m), global, (..., 3) each.

        velocity: G's global velocity (..., 3) m/s relative to the water;
        rotation: R (..., 3, 3)."""
        wa = self.apparent_wind(velocity)
        speed = np.sqrt(np.sum(wa * wa, axis=-1))
        force = (self.coefficient * speed)[..., None] * wa
        R = np.asarray(rotation)
        h = self.centre_height
        r = stack3(h * R[..., 0, 2], h * R[..., 1, 2], h * R[..., 2, 2])   # R (0, 0, h)
        return {"force": force, "moment": cross(r, force), "apparent_wind": wa}

    def drag_per_speed_squared(self):
        """Still-air drag / u^2 (N s^2/m^2) of a boat moving at u along X."""
        return self.coefficient


def build_environment(sc, n_rowers):
    """The environment unit of a validated scenario (floats or arrays over samples)."""
    e = {**DEFAULTS, **sc.get("environment", {})}
    area = (np.asarray(e["crew_drag_area"], dtype=float)
            * (1.0 + (n_rowers - 1) * np.asarray(e["trailing_drag_fraction"], dtype=float))
            + e["hull_drag_area"])
    return Environment(e["wind_speed"], e["wind_direction"], e["air_temperature"],
                       area, e["air_centre_height"], e["current_speed"])


def current_speed(sc):
    """The water's speed over the ground along the course (m/s) of a scenario."""
    return sc.get("environment", {}).get("current_speed", DEFAULTS["current_speed"])


__all__ = ["Environment", "build_environment", "current_speed", "friction_water", "water_density",
           "water_viscosity", "air_density", "wind_velocity", "DEFAULTS"]
