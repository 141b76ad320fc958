"""Hydrodynamics unit: resistance, hydrostatics, radiation added mass and damping.

model.md section 5. Inputs are the hull's pose and velocity; outputs the
water's force and moment about the hull's centre of gravity G (global frame)
and the added-mass matrix, which the hull unit treats implicitly (the
added-mass force is proportional to the acceleration; coupled explicitly it
would form an algebraic loop, and in heave it is of the order of the
displacement).

Resistance (mean motion), along the boat's X axis, applied at G:

    R = 1/2 rho (C_dx |Gamma_bX| + C_v |Gamma_b| + C_dw |Gamma_bZ|) |u| u

with u the surge velocity in the boat frame and the areas evaluated, strip by
strip, at the instantaneous heave, pitch and roll: Gamma_b the wetted surface
(sum of wetted girths), Gamma_bX its projection normal to X (the largest
immersed section), Gamma_bZ its projection normal to Z (the waterplane).
C_v = (1 + k) C_F with C_F from the ITTC-1957 model-ship correlation line at
the instantaneous Reynolds number Re = |u| L / nu (floored at RE_MIN, where
the line ends), or, when the boat file gives hydrodynamics.reference_speed,
frozen at that speed's Re (the earlier law, kept for files that name it);
C_dx and C_dw from the boat file; all three multiplied by a calibration
factor ``drag_scale`` (docs/model-choices.md). With hydrodynamics.wave_resistance
= "michell" the wave term is instead the hull's own Michell integral,
R_w = rho c_w(V, |u|) u^2 (c_w in m^2, components/wave_resistance.py: thin-ship
theory on the section shape, tabulated over the displaced volume V and the
speed, both instantaneous) and C_dw must be 0; drag_scale multiplies it too.

Hydrostatics: each strip's buoyancy rho g A(h) dx acts along the vertical
through its section centre (see hull_shape), nonlinear in heave, pitch and roll;
elliptic sections (hull_shape's draft_ratio k != 1) add each strip's
small-angle roll moment -rho g (1 - k^2) b^3/12 dx sin(phi) about the boat's
x axis (hull_shape.roll_stiffness_per_length).

Radiation (secondary motions), strip theory about G, frequency omega = the
stroke frequency 2 pi / T. Per unit length at a section of radius a:
heave added mass C_33 rho pi a^2 / 2, sway C_22 rho pi a^2 / 2 (rho pi a^2 / 2
is the high-frequency heave value of a semicircle, Newman 1977, Marine
Hydrodynamics, section 4.13; C_22, C_33 from the boat file), heave damping
rho omega B^2 / 4 with B = 2a (the low-frequency far-field limit: the strip's
volume flux B z_dot leaves as two waves, each of amplitude k B / 2 per unit
heave; derived in docs/model-choices.md), sway damping C_b22 times the same
(boat file). Surge added mass k_1 rho V, with k_1 Lamb's longitudinal
coefficient of the prolate spheroid of the hull's length and section
(Lamb 1932, Hydrodynamics, art. 373), spread along the hull in proportion to
section area. Each strip's force acts at its section centre, so the 6 x 6
matrices are sum over strips of T_s^T diag(a11, a22, a33) T_s dx with
T_s = [1, -[c_s]x], symmetric and positive semi-definite by construction.
They enter as -M_s alpha_ddot - S_s alpha_dot, in the boat frame, order
surge, sway, heave, roll, pitch, yaw.

Radiation from the boundary-element solver (issue 3): when the boat file names
a coefficient file (hydrodynamics.coefficients, written by ``rowsim hull``),
the added-mass and damping matrices are Capytaine's, tabulated over
cadences 20-48 /min and interpolated linearly in frequency to 2 pi / T
(elementwise, so arrays of cadences work); the strip estimates above are then
not used. docs/hull-hydrodynamics.md.

The damping acts on the secondary motions only (model.md section 5), but the
unit sees the whole surge velocity, whose mean (the boat's speed) is not a
secondary motion and is not known while the run goes on; applying the
zero-speed surge damping and its surge-pitch coupling to it would push a
boat at rest (and double the wave resistance, which the resistance law
carries). So the surge row and column of the boundary-element damping are
dropped, as the strip damping has none; they are small (LW1x at 30 /min:
B11 0.65 kg/s, B15 27 kg m/s) and zero-speed theory does not hold for them
at race speed (docs/hull-hydrodynamics.md). The surge added mass and its
couplings stay: they act on accelerations, whose mean is zero.

Fin (skeg): not in the paper, which has no force resisting a steady yaw rate
or drift; added so that a sweep boat keeps its course (docs/model-choices.md).
A low-aspect-ratio lifting surface of area A_f at (x_f, 0, z_f):
F_y = -1/2 rho A_f C_La |u| v_f, v_f the boat-frame lateral velocity at the
fin, C_La = pi AR / 2 (slender-wing theory; Hoerner & Borst 1985, Fluid-Dynamic
Lift, ch. 3) with AR = 2 span^2 / A_f (the hull bottom mirrors the fin).

Hull lift (not in the paper): a hull drifting sideways at v while moving at u
meets a lateral force; slender-body theory gives -1/2 rho pi T^2 |u| v for a
body of largest draft T (Newman 1977, Marine Hydrodynamics, section 7.9),
applied at G with T the largest section radius. Without it nothing resists a
steady sideways force (the rudder's, below) and the boat would slide sideways
ever faster.

Steering (not in the paper): a crew holds its course; a coxless four through
its foot-steered rudder. With unequal seats a sweep boat feels a mean yaw
moment and would otherwise turn in circles, so its global surge never
becomes periodic. The rudder, at the fin's position, gives the yaw moment
-K_psi psi - C_psi r (psi the yaw, r the yaw rate) through a lateral force
M / x_f (docs/model-choices.md).
"""
from __future__ import annotations

import numpy as np

from .hull_shape import (HullShape, roll_stiffness_depth_derivative, roll_stiffness_per_length,
                         section_properties)
from .vectors import matvec, skew, stack3
from .wave_resistance import wave_table

WAVE_RESISTANCE = ("waterplane", "michell")


# Lowest Reynolds number of the friction law: the ITTC-1957 line is a
# turbulent-flow fit (it diverges at Re = 100); below 1e5 (a single at about
# 1.3 cm/s) C_F is held at its value there. Only a boat starting from rest
# passes through it.
RE_MIN = 1e5


def ittc57_friction(reynolds):
    """ITTC-1957 model-ship correlation line C_F = 0.075 / (log10 Re - 2)^2."""
    return 0.075 / (np.log10(reynolds) - 2.0) ** 2


def ittc57_friction_at(speed, length, nu):
    """C_F at the Reynolds number |speed| length / nu (floored at RE_MIN), and
    u dC_F/du there (zero on the floor): the friction law at the instantaneous
    speed. Elementwise on arrays."""
    re = np.maximum(np.abs(np.asarray(speed, dtype=float)) * length / nu, RE_MIN)
    x = np.log10(re) - 2.0
    cf = 0.075 / x ** 2
    u_dcf = np.where(re > RE_MIN, -0.15 / (x ** 3 * np.log(10.0)), 0.0)
    return cf, u_dcf


def lamb_surge_coefficient(length, diameter):
    """Lamb's k_1 for a prolate spheroid of given length and (equatorial) diameter."""
    e = np.sqrt(1.0 - (diameter / length) ** 2)
    alpha0 = 2.0 * (1.0 - e * e) / e ** 3 * (0.5 * np.log((1.0 + e) / (1.0 - e)) - e)
    return alpha0 / (2.0 - alpha0)


class Hydrodynamics:
    """Water forces on the hull.

    shape: HullShape; rho (kg/m^3), g (m/s^2), nu (m^2/s);
    friction_density (kg/m^3, the resistance's; default rho);
    form_factor k; reference_speed (m/s, for the Reynolds number of C_F; None:
    C_F at the instantaneous speed);
    shape_drag_coefficient C_dx; wave_drag_coefficient C_dw; drag_scale;
    heave_added_mass_coefficient C_33; sway_added_mass_coefficient C_22;
    sway_damping_coefficient C_b22; frequency omega (rad/s);
    fin = (area m^2, span m, x m, z m); steering = (K_psi N m/rad, C_psi N m s/rad).
    """

    def __init__(self, shape: HullShape, rho, g, nu, form_factor, reference_speed,
                 shape_drag_coefficient, wave_drag_coefficient, drag_scale,
                 heave_added_mass_coefficient, sway_added_mass_coefficient,
                 sway_damping_coefficient, frequency, fin=(0.0, 1.0, 0.0, 0.0),
                 steering=(0.0, 0.0), coefficients=None, friction_density=None,
                 wave_resistance="waterplane"):
        self.steering = steering
        if wave_resistance not in WAVE_RESISTANCE:
            raise ValueError(f"wave_resistance must be one of {', '.join(WAVE_RESISTANCE)}, "
                             f"got {wave_resistance!r}")
        if wave_resistance == "michell" and wave_drag_coefficient != 0.0:
            raise ValueError("wave_drag_coefficient must be 0 with Michell's wave resistance")
        # Michell's integral of this hull, tabulated once per process (components/wave_resistance.py);
        # None: the waterplane form
        self.wave_table = wave_table(shape, g) if wave_resistance == "michell" else None
        # the resistance's water density (model.md section 5.6: the water
        # temperature's); the hydrostatics and radiation keep rho
        self.friction_rho = rho if friction_density is None else friction_density
        self.shape = shape
        self.rho, self.g, self.nu = rho, g, nu
        self.form_factor = form_factor
        self.reference_speed = reference_speed
        if reference_speed is None:          # C_F at the instantaneous speed (``_C_v``)
            self.friction_coefficient = None
            self.C_v = None
        else:
            self.friction_coefficient = ittc57_friction(reference_speed * shape.length / nu)
            self.C_v = (1.0 + form_factor) * self.friction_coefficient
        self.C_dx = shape_drag_coefficient
        self.C_dw = wave_drag_coefficient
        self.drag_scale = drag_scale
        self.frequency = frequency
        area, span, self.fin_x, self.fin_z = fin
        # 1/2 rho A C_La with C_La = pi AR / 2, AR = 2 span^2 / A: 1/2 rho pi span^2, and
        # nothing without a fin (floats or a study's arrays of areas alike)
        self.fin_coefficient = np.where(np.asarray(area) > 0.0, 0.5 * rho * np.pi * span ** 2, 0.0)
        if self.fin_coefficient.ndim == 0:
            self.fin_coefficient = float(self.fin_coefficient)
        draft = shape.draft_ratio * shape.section_radius             # largest section depth
        self.hull_lift_coefficient = 0.5 * rho * np.pi * draft ** 2   # N s^2/m^2
        self.x_s, self.dx = shape.station_x()
        self.a_s = shape.station_radius(self.x_s)
        self.centres = np.stack([self.x_s, 0.0 * self.x_s, shape.centre_z + 0.0 * self.x_s], -1)
        self._x_moments = np.stack([self.dx, self.x_s * self.dx, self.x_s ** 2 * self.dx])  # sum x^k . dx
        if coefficients is not None:
            freqs, A, B = coefficients
            self.radiation_source = "boundary-element"
            self.added_mass = interpolate_matrices(freqs, A, frequency)
            self.damping = interpolate_matrices(freqs, B, frequency)
            self.surge_damping_dropped = self.damping[..., 0, :].copy()
            self.damping[..., 0, :] = 0.0
            self.damping[..., :, 0] = 0.0
            return
        self.radiation_source = "strip"
        self.added_mass = self._strip_matrix(
            surge=lamb_surge_coefficient(shape.length, 2.0 * shape.section_radius)
            * rho * 0.5 * np.pi * self.a_s ** 2,
            sway=sway_added_mass_coefficient * rho * 0.5 * np.pi * self.a_s ** 2,
            heave=heave_added_mass_coefficient * rho * 0.5 * np.pi * self.a_s ** 2)
        heave_damping = rho * np.asarray(frequency)[..., None] * (2.0 * self.a_s) ** 2 / 4.0
        self.damping = self._strip_matrix(surge=0.0 * heave_damping,
                                          sway=sway_damping_coefficient * heave_damping,
                                          heave=heave_damping)

    def _strip_matrix(self, surge, sway, heave):
        """sum_s T_s^T diag(surge, sway, heave) T_s dx, T_s = [1, -[c_s]x]; (..., 6, 6)."""
        C = skew(self.centres)                               # (S, 3, 3)
        T = np.concatenate([np.broadcast_to(np.eye(3), C.shape), -C], axis=-1)  # (S, 3, 6)
        surge, sway, heave = np.broadcast_arrays(surge, sway, heave)
        D = np.stack([surge, sway, heave], axis=-1) * self.dx[..., :, None]  # (..., S, 3)
        return np.einsum("sia,...si,sib->...ab", T, D, T)

    def strips(self, position, rotation):
        """Depth below the surface of each section centre, and the centres'
        global offsets from G: (depth, r_x, r_y), each (..., S)."""
        R = np.asarray(rotation)
        x, z = self.x_s, self.shape.centre_z
        r = [R[..., i, 0, None] * x + R[..., i, 2, None] * z for i in range(3)]
        depth = -(np.asarray(position)[..., 2, None] + r[2])
        return depth, r[0], r[1]

    def hydrostatics(self, position, rotation):
        """Buoyancy force and moment about G (global) and the wetted areas.

        position: G (..., 3) m; rotation: R (..., 3, 3) boat to global.
        Returns dict: force, moment (..., 3); volume m^3; wetted_area,
        frontal_area (Gamma_bX), waterplane_area (Gamma_bZ) m^2.
        """
        R = np.asarray(rotation)
        x, z = self.x_s, self.shape.centre_z
        # the depths of ``strips``; its offsets r_i = R[i, 0] x_s + R[i, 2] z_c enter
        # only the moment sums sum_s r_i f_s = R[i, 0] (f . x_s) + R[i, 2] z_c sum_s f_s
        # (the same sums, the row of R taken outside: no (..., S) arrays of offsets)
        depth = -(np.asarray(position)[..., 2, None] + (R[..., 2, 0, None] * x + R[..., 2, 2, None] * z))
        k = self.shape.draft_ratio
        area, girth, breadth = section_properties(self.a_s, depth, self.shape.freeboard, k)
        f = (self.rho * self.g * self.dx) * area                        # (..., S)
        lift = f.sum(-1)
        fx = f @ x
        zero = 0.0 * lift
        force = stack3(zero, zero, lift)
        moment = stack3(R[..., 1, 0] * fx + R[..., 1, 2] * (z * lift),
                        -(R[..., 0, 0] * fx + R[..., 0, 2] * (z * lift)), zero)
        if k != 1.0:        # elliptic sections: their roll moment about the boat's x axis
            c = roll_stiffness_per_length(self.a_s, depth, self.shape.freeboard,
                                          self.rho * self.g, k) @ self.dx
            m_x = -c * R[..., 2, 1]                   # sin(roll) cos(pitch): the heel of boat y
            moment = moment + R[..., :, 0] * m_x[..., None]
        return {"force": force, "moment": moment,
                "volume": area @ self.dx,
                "wetted_area": girth @ self.dx,
                "frontal_area": area.max(-1),
                "waterplane_area": breadth @ self.dx}

    def viscous_coefficient(self, surge_velocity):
        """C_v = (1 + k) C_F at surge velocity u (m/s): at the instantaneous
        Reynolds number, or frozen at reference_speed's when the file names it."""
        if self.C_v is not None:
            return self.C_v
        cf, _ = ittc57_friction_at(surge_velocity, self.shape.length, self.nu)
        return (1.0 + self.form_factor) * cf

    def resistance_parts(self, surge_velocity, areas):
        """(R, R_w): the resistance (N, positive against forward motion) at surge
        velocity u (m/s) and its wave term (N), C_dw's on the waterplane area or,
        with "michell", rho c_w(V, |u|) u^2 (c_w in m^2); drag_scale on both."""
        u = np.asarray(surge_velocity)
        c = self.C_dx * areas["frontal_area"] + self.viscous_coefficient(u) * areas["wetted_area"]
        if self.wave_table is not None:     # Michell: R_w = rho c_w(V, |u|) u^2
            c_w = 2.0 * self.wave_table.coefficient(areas["volume"], u)[0]
        else:
            c_w = self.C_dw * areas["waterplane_area"]
        q = 0.5 * self.friction_rho * self.drag_scale * np.abs(u) * u
        return q * (c + c_w), q * c_w

    def resistance(self, surge_velocity, areas):
        """Resistance R (N, positive against forward motion) at surge velocity u (m/s)."""
        return self.resistance_parts(surge_velocity, areas)[0]

    def resistance_per_speed_squared(self, areas, speed=None):
        """R / u^2 (N s^2/m^2) at the given wetted areas and surge speed (m/s;
        needed when C_F follows the instantaneous speed, ignored when frozen)."""
        if self.C_v is None and speed is None:
            raise ValueError("R / u^2 depends on the speed when C_F follows it: give speed")
        u = 1.0 if speed is None else np.abs(np.asarray(speed, dtype=float))
        return self.resistance(u, areas) / u ** 2

    def loads(self, position, rotation, velocity_boat, angular_velocity_boat, hydrostatics=None):
        """Water force and moment about G (global frame), excluding added-mass terms.

        velocity_boat, angular_velocity_boat: R^T G_dot and R^T omega (..., 3).
        hydrostatics: ``self.hydrostatics(position, rotation)`` if already computed.
        Returns dict with force, moment (global), resistance (N) and its wave
        term wave_resistance (N), and the areas.
        """
        hs = self.hydrostatics(position, rotation) if hydrostatics is None else hydrostatics
        R_drag, R_wave = self.resistance_parts(velocity_boat[..., 0], hs)
        nu6 = np.concatenate([velocity_boat, angular_velocity_boat], axis=-1)
        damp = -matvec6(self.damping, nu6)
        u, v, w = velocity_boat[..., 0], velocity_boat[..., 1], velocity_boat[..., 2]
        p, r = angular_velocity_boat[..., 0], angular_velocity_boat[..., 2]
        F_fin = -self.fin_coefficient * np.abs(u) * (v + r * self.fin_x - p * self.fin_z)
        K_psi, C_psi = self.steering
        if np.any(K_psi) or np.any(C_psi):
            yaw = np.arctan2(rotation[..., 1, 0], rotation[..., 0, 0])
            F_fin = F_fin + (-K_psi * yaw - C_psi * r) / self.fin_x
        zero = 0.0 * R_drag
        F_hull = -self.hull_lift_coefficient * np.abs(u) * v
        f_boat = damp[..., :3] + stack3(-R_drag, F_fin + F_hull, zero)
        m_boat = damp[..., 3:] + stack3(-self.fin_z * F_fin, zero, self.fin_x * F_fin)
        force = hs["force"] + matvec(rotation, f_boat)
        moment = hs["moment"] + matvec(rotation, m_boat)
        out = dict(hs)
        out.update(force=force, moment=moment, resistance=R_drag, wave_resistance=R_wave)
        return out

    def added_mass_global(self, rotation):
        """Added-mass matrix rotated to the global frame, about G, (..., 6, 6)."""
        return _rotate6(self.added_mass, rotation)

    def load_velocity_jacobian(self, velocity_boat, angular_velocity_boat, areas, rotation):
        """-d(water force, moment about G)/d(G_dot, omega), global, (6, 6).

        The radiation damping plus the linearisation of the resistance and
        the fin's lift about the given velocities (boat frame) and wetted
        areas; the loads change by -D d(G_dot, omega) to first order.
        For a co-simulation unit that integrates the hull across a step with
        the water loads linearised about the communication point.
        """
        u, v = float(velocity_boat[0]), float(velocity_boat[1])
        p, r = float(angular_velocity_boat[0]), float(angular_velocity_boat[2])
        c = (self.C_dx * areas["frontal_area"] + self.viscous_coefficient(u) * areas["wetted_area"]
             + self.C_dw * areas["waterplane_area"])
        J = np.zeros((6, 6))
        J[0, 0] = -self.friction_rho * self.drag_scale * c * abs(u)
        if self.C_v is None:    # d/du of C_F(u) |u| u: the friction law's own speed dependence
            _, u_dcf = ittc57_friction_at(u, self.shape.length, self.nu)
            J[0, 0] += -0.5 * self.friction_rho * self.drag_scale * (1.0 + self.form_factor) * float(
                u_dcf) * areas["wetted_area"] * abs(u)
        if self.wave_table is not None:     # d/du of rho c_w(V, |u|) |u| u
            cw, dcw = self.wave_table.coefficient(areas["volume"], u)
            J[0, 0] += -self.friction_rho * self.drag_scale * float(2.0 * cw * abs(u) + dcw * u * u)
        k = self.fin_coefficient
        lateral = v + r * self.fin_x - p * self.fin_z
        g = np.array([-k * np.sign(u) * lateral, -k * abs(u), 0.0, k * abs(u) * self.fin_z,
                      0.0, -k * abs(u) * self.fin_x])
        # slender-body hull lift -c_h |u| v at G, and the rudder's yaw-rate term
        J[1, 0] += -self.hull_lift_coefficient * np.sign(u) * v
        J[1, 1] += -self.hull_lift_coefficient * abs(u)
        g[5] += -self.steering[1] / self.fin_x
        J[1] += g
        J[3] += -self.fin_z * g
        J[5] += self.fin_x * g
        return _rotate6(self.damping - J, rotation)

    def hydrostatic_jacobian(self, position, yaw, pitch, roll, rotation=None):
        """d(buoyancy force, moment about G; global) / d(heave, pitch, roll), (6, 3),
        for one pose.

        Analytic, from one strip evaluation: a section's immersed area grows
        with its depth h at the rate of its waterline breadth (zero once the
        section is swamped, h > freeboard), and the section centres
        r_s = R c_s move with pitch and roll at dR/dtheta c_s, dR/dphi c_s.
        The centres c_s = (x_s, 0, z_c) lie on a line, so every offset and
        depth is linear in x_s and the strip sums reduce to the moments
        sum x^k A dx and sum x^k b dx (k = 0, 1, 2) of the immersed areas A
        and the live waterline breadths b. Units N/m, N/rad, N m/m, N m/rad.
        For a co-simulation unit that integrates the hull across a step with
        the water loads linearised about the communication point. Returns
        (jacobian, hydrostatics at the pose, as ``hydrostatics`` returns them;
        tests/test_hull.py checks both against finite differences and
        ``hydrostatics``). rotation: R at the pose, if known.
        """
        from .hull import rotation_derivatives, rotation_matrix
        R = (rotation_matrix(yaw, pitch, roll) if rotation is None else np.asarray(rotation)).tolist()
        dRs = rotation_derivatives(yaw, pitch, roll).tolist()
        x, zc, fb = self.x_s, self.shape.centre_z, self.shape.freeboard
        depth = -(float(position[2]) + R[2][2] * zc) - R[2][0] * x
        k = self.shape.draft_ratio
        area, girth, breadth = section_properties(self.a_s, depth, fb, k)
        A0, A1 = (self._x_moments[:2] @ area).tolist()
        W0, W1, W2 = (self._x_moments @ np.where(depth < fb, breadth, 0.0)).tolist()
        rg = self.rho * self.g
        F0, F1 = rg * A0, rg * A1                       # sum f, sum x f (strip buoyancy f)
        # offsets r_i = R[i][0] x + R[i][2] z_c; depth = -(heave + r_z)
        gx, dx_, gy, dy_ = R[0][2] * zc, R[0][0], R[1][2] * zc, R[1][0]
        jac = [[0.0] * 3 for _ in range(6)]
        for q, dR in enumerate([None] + dRs):
            if dR is None:                             # heave: depth moves, centres stay
                al, be, ex, fx, ey, fy = -1.0, 0.0, 0.0, 0.0, 0.0, 0.0
            else:                                      # d depth, d r_x, d r_y = e + f x
                al, be = -dR[2][2] * zc, -dR[2][0]
                ex, fx, ey, fy = dR[0][2] * zc, dR[0][0], dR[1][2] * zc, dR[1][0]
            jac[2][q] = rg * (al * W0 + be * W1)
            jac[3][q] = ey * F0 + fy * F1 + rg * (gy * al * W0 + (gy * be + dy_ * al) * W1
                                                  + dy_ * be * W2)
            jac[4][q] = -(ex * F0 + fx * F1 + rg * (gx * al * W0 + (gx * be + dx_ * al) * W1
                                                    + dx_ * be * W2))
        moment = np.array([gy * F0 + dy_ * F1, -(gx * F0 + dx_ * F1), 0.0])
        if k != 1.0:    # elliptic sections' roll moment R e_x (-C R[2][1]) (``hydrostatics``)
            C = float(roll_stiffness_per_length(self.a_s, depth, fb, rg, k) @ self.dx)
            Cd0, Cd1 = (self._x_moments[:2] @ roll_stiffness_depth_derivative(
                self.a_s, depth, fb, rg, k)).tolist()
            ex = np.array([R[0][0], R[1][0], R[2][0]])
            moment = moment + ex * (-C * R[2][1])
            for q, dR in enumerate([None] + dRs):
                if dR is None:
                    dex, dR21, al, be = np.zeros(3), 0.0, -1.0, 0.0
                else:
                    dex = np.array([dR[0][0], dR[1][0], dR[2][0]])
                    dR21, al, be = dR[2][1], -dR[2][2] * zc, -dR[2][0]
                dC = al * Cd0 + be * Cd1
                col = dex * (-C * R[2][1]) + ex * (-C * dR21 - dC * R[2][1])
                for i in range(3):
                    jac[3 + i][q] += float(col[i])
        hs = {"force": np.array([0.0, 0.0, F0]),
              "moment": moment,
              "volume": A0, "wetted_area": girth @ self.dx,
              "frontal_area": area.max(), "waterplane_area": breadth @ self.dx}
        return np.array(jac), hs


class LinearisedWaterLoads:
    """The water loads expanded about the point p where they were evaluated:

        F_w(y) = F_w,p + K (q - q_p) - D (nu - nu_p)

    q = (heave, pitch, roll), nu = (G_dot, omega) (global), K the
    hydrostatic stiffness (``hydrostatic_jacobian``), D the velocity damping
    (``load_velocity_jacobian``). For a co-simulation unit that integrates
    the hull across a step while the water loads are known at one point
    only (docs/cosimulation.md). Called with a hull state (12 floats:
    G, yaw, pitch, roll, G_dot, omega), returns 6 floats (force, moment;
    global, about G). Plain floats: it runs at every integrator stage.
    """

    def __init__(self, loads, stiffness, damping, point):
        floats = lambda v: v if type(v) is list else np.ravel(v).tolist()
        K, D = floats(stiffness), floats(damping)       # 18 and 36 entries by rows
        self.loads, self.point = floats(loads), floats(point)
        self.K = [K[3 * i:3 * i + 3] for i in range(6)]
        self.D = [D[6 * i:6 * i + 6] for i in range(6)]

    def __call__(self, y):
        p = self.point
        a, b, c = y[2] - p[0], y[4] - p[1], y[5] - p[2]
        u, v, w, x, s, z = [y[6 + i] - p[3 + i] for i in range(6)]
        return [f + k[0] * a + k[1] * b + k[2] * c
                - (d[0] * u + d[1] * v + d[2] * w + d[3] * x + d[4] * s + d[5] * z)
                for f, k, d in zip(self.loads, self.K, self.D)]


def _rotate6(M, rotation):
    Rb = np.zeros(rotation.shape[:-2] + (6, 6))
    Rb[..., :3, :3] = rotation
    Rb[..., 3:, 3:] = rotation
    return Rb @ M @ np.swapaxes(Rb, -1, -2)


def interpolate_matrices(frequencies, matrices, frequency):
    """Matrices (n, 6, 6) tabulated at increasing ``frequencies`` (n,), linearly
    interpolated to ``frequency`` (scalar or array): shape frequency.shape + (6, 6).
    Outside the tabulated range raises ValueError (no extrapolation)."""
    f = np.asarray(frequencies, dtype=float)
    w = np.asarray(frequency, dtype=float)
    lo, hi = f[0], f[-1]
    if np.any(w < lo * (1 - 1e-12)) or np.any(w > hi * (1 + 1e-12)):
        raise ValueError(f"stroke frequency {np.min(w):.4f}..{np.max(w):.4f} rad/s outside the "
                         f"tabulated {lo:.4f}..{hi:.4f} rad/s (cadence "
                         f"{lo * 30 / np.pi:.0f}..{hi * 30 / np.pi:.0f} /min)")
    i = np.clip(np.searchsorted(f, w, side="right") - 1, 0, f.size - 2)
    t = np.clip((w - f[i]) / (f[i + 1] - f[i]), 0.0, 1.0)[..., None, None]
    return np.array((1.0 - t) * matrices[i] + t * matrices[i + 1])


def matvec6(M, v):
    """M v for (..., 6, 6) M and (..., 6) v."""
    return (M @ v[..., None])[..., 0]
