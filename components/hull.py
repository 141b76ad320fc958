"""Hull unit: Newton-Euler for hull plus crew (model.md section 3).

State (global frame): G (surge, sway, heave position, m), Euler angles
(yaw psi, pitch theta, roll phi; rad), G_dot (m/s) and the angular velocity
omega (rad/s, global components).

Orientation: Z-Y-X Euler angles, R = Rz(psi) Ry(theta) Rx(phi) maps boat to
global. With X to the bow, Y to port and Z up, positive pitch puts the bow
down and positive roll lifts the port side. The kinematic relation is
omega = psi' e_z + theta' Rz e_y + phi' Rz Ry e_x (singular only at pitch 90 deg).

Accelerations from one 6 x 6 linear system per evaluation:

    [ M_tot 1 + A_tt     -[S]x + A_tr ] [G'']     [ F_ext - f_c                      ]
    [ [S]x + A_rt     I_h + J + A_rr ] [w' ]  =  [ M_ext - w x (I_h w) - m_c        ]

with S = R s, J = R (tr(sxx) 1 - sxx) R^T, I_h = R I_G R^T, A the added-mass
matrix (global, about G), and the crew terms

    f_c = w x (w x S) + 2 w x (R s1) + R s2
    m_c = w x (J w) + 2 (w tr(sxv) - R sxv^T R^T w) + R sxa

(sum m r x (w x (w x r)) = w x (J w); sum m r x (2 w x v) = 2 (w (r.v) - v (r.w)) summed).
F_ext = M_tot g + F_w + R F_oar; M_ext = S x g + M_w + R M_oar.
"""
from __future__ import annotations

import math

import numpy as np

from .vectors import cross, matvec as _mv, skew

_I3 = np.eye(3)


def _cross1(a, b):
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _rotation_single(yaw, pitch, roll):
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rotation_matrix(yaw, pitch, roll):
    """R = Rz(yaw) Ry(pitch) Rx(roll), boat to global, shape (..., 3, 3)."""
    if np.ndim(yaw) == 0 and np.ndim(pitch) == 0 and np.ndim(roll) == 0:
        return _rotation_single(float(yaw), float(pitch), float(roll))
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
        np.stack([-sp, cp * sr, cp * cr], -1)], -2)


def euler_rates(yaw, pitch, omega):
    """(psi', theta', phi') from the global angular velocity omega (..., 3)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    wx, wy, wz = omega[..., 0], omega[..., 1], omega[..., 2]
    # omega = E [psi', theta', phi'], E columns: e_z, (-sy, cy, 0), (cy cp, sy cp, -sp)
    phi_d = (cy * wx + sy * wy) / cp
    theta_d = -sy * wx + cy * wy
    psi_d = wz + sp * phi_d
    return np.stack([psi_d, theta_d, phi_d], -1)


class Hull:
    """Rigid hull of mass m_h (kg) and radii of gyration r_g (m, about G, boat axes).

    gravity: g (m/s^2, positive). The state vector y (..., 12) is
    [G (3), yaw, pitch, roll, G_dot (3), omega (3)].
    """

    def __init__(self, mass, radii_of_gyration, gravity):
        self.mass = np.asarray(mass, dtype=float)
        r = np.asarray(radii_of_gyration, dtype=float)
        self.inertia = self.mass[..., None, None] * np.einsum("...i,ij->...ij", r ** 2, np.eye(3))
        self.radii_of_gyration = r
        self.g_vec = np.array([0.0, 0.0, -gravity])

    @staticmethod
    def unpack(y):
        y = np.asarray(y, dtype=float)
        return y[..., 0:3], y[..., 3], y[..., 4], y[..., 5], y[..., 6:9], y[..., 9:12]

    def accelerations(self, y, crew, oar_force, oar_moment, water_force, water_moment,
                      added_mass):
        """G'' and omega' (global, (..., 3) each) from the state and the loads.

        crew: the rower unit's moments (boat frame); oar_force, oar_moment:
        boat frame, about G; water_force, water_moment: global, about G;
        added_mass: (..., 6, 6) global, about G.
        A single state (y of shape (12,), scalar crew) takes a faster path
        with the same equations (tests/test_hull.py checks they agree).
        """
        if np.ndim(y) == 1 and self.mass.ndim == 0 and np.ndim(crew["mass"]) == 0:
            return self._accelerations_single(y, crew, oar_force, oar_moment, water_force,
                                              water_moment, added_mass)
        G, yaw, pitch, roll, Gd, w = self.unpack(y)
        R = rotation_matrix(yaw, pitch, roll)
        Rt = np.swapaxes(R, -1, -2)
        M_tot = self.mass + crew["mass"]
        S = _mv(R, crew["s"])
        sxx = crew["sxx"]
        J_b = np.trace(sxx, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - sxx
        J = R @ J_b @ Rt
        I_h = R @ self.inertia @ Rt
        Rs1 = _mv(R, crew["s1"])
        f_c = cross(w, cross(w, S)) + 2.0 * cross(w, Rs1) + _mv(R, crew["s2"])
        C = R @ np.swapaxes(crew["sxv"], -1, -2) @ Rt       # sum m v r^T, global
        m_c = (cross(w, _mv(J, w))
               + 2.0 * (w * np.trace(crew["sxv"], axis1=-2, axis2=-1)[..., None] - _mv(C, w))
               + _mv(R, crew["sxa"]))
        F_ext = M_tot[..., None] * self.g_vec + water_force + _mv(R, oar_force)
        M_ext = cross(S, self.g_vec) + water_moment + _mv(R, oar_moment)
        rhs = np.concatenate([F_ext - f_c, M_ext - cross(w, _mv(I_h, w)) - m_c], -1)
        Sx = skew(S)
        A = np.array(added_mass, dtype=float, copy=True)
        A[..., :3, :3] += M_tot[..., None, None] * np.eye(3)
        A[..., :3, 3:] -= Sx
        A[..., 3:, :3] += Sx
        A[..., 3:, 3:] += I_h + J
        acc = np.linalg.solve(A, rhs[..., None])[..., 0]
        return acc[..., :3], acc[..., 3:]

    def _accelerations_single(self, y, crew, oar_force, oar_moment, water_force,
                              water_moment, added_mass):
        """``accelerations`` for one state, without broadcasting overhead.

        The same equations, with the boat-frame vectors rotated in one product:
        J w = R J_b R^T w, I_h w likewise, and R sxv^T R^T w = R (sxv^T w_b).
        """
        R = _rotation_single(float(y[3]), float(y[4]), float(y[5]))
        w = np.asarray(y[9:12], dtype=float)
        wb = w @ R                                   # R^T w
        sxx = np.asarray(crew["sxx"], dtype=float)
        sxv = np.asarray(crew["sxv"], dtype=float)
        Jb = (sxx[0, 0] + sxx[1, 1] + sxx[2, 2]) * _I3 - sxx
        V = np.empty((3, 9))
        V[:, 0] = crew["s"]
        V[:, 1] = crew["s1"]
        V[:, 2] = crew["s2"]
        V[:, 3] = crew["sxa"]
        V[:, 4] = oar_force
        V[:, 5] = oar_moment
        V[:, 6] = Jb @ wb
        V[:, 7] = self.inertia @ wb
        V[:, 8] = sxv.T @ wb
        G = R @ V
        S, Rs1, Rs2, Rsxa, F_oar, M_oar, Jw, Ihw, Cw = G.T
        M_tot = float(self.mass) + float(crew["mass"])
        f_c = _cross1(w, _cross1(w, S)) + 2.0 * _cross1(w, Rs1) + Rs2
        m_c = _cross1(w, Jw) + 2.0 * (w * (sxv[0, 0] + sxv[1, 1] + sxv[2, 2]) - Cw) + Rsxa
        rhs = np.empty(6)
        rhs[:3] = M_tot * self.g_vec + water_force + F_oar - f_c
        rhs[3:] = _cross1(S, self.g_vec) + water_moment + M_oar - _cross1(w, Ihw) - m_c
        Sx = np.array([[0.0, -S[2], S[1]], [S[2], 0.0, -S[0]], [-S[1], S[0], 0.0]])
        A = np.array(added_mass, dtype=float)
        A[:3, :3] += M_tot * _I3
        A[:3, 3:] -= Sx
        A[3:, :3] += Sx
        A[3:, 3:] += R @ (self.inertia + Jb) @ R.T
        acc = np.linalg.solve(A, rhs)
        return acc[:3], acc[3:]

    def derivative(self, y, G_dd, w_d):
        """dy/dt from the state and the accelerations."""
        if np.ndim(y) == 1:
            out = np.empty(12)
            out[0:3] = y[6:9]
            yaw, pitch = y[3], y[4]
            cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
            wx, wy, wz = y[9], y[10], y[11]
            phi_d = (cy * wx + sy * wy) / cp
            out[3] = wz + sp * phi_d
            out[4] = -sy * wx + cy * wy
            out[5] = phi_d
            out[6:9] = G_dd
            out[9:12] = w_d
            return out
        G, yaw, pitch, roll, Gd, w = self.unpack(y)
        return np.concatenate([Gd, euler_rates(yaw, pitch, w), G_dd, w_d], -1)

    def boat_velocities(self, y):
        """(R, R^T G_dot, R^T omega): rotation and boat-frame velocities."""
        G, yaw, pitch, roll, Gd, w = self.unpack(y)
        R = rotation_matrix(yaw, pitch, roll)
        Rt = np.swapaxes(R, -1, -2)
        return R, _mv(Rt, Gd), _mv(Rt, w)
