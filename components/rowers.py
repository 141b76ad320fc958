"""Rower unit: the crew's prescribed motion and its mass moments (model.md section 2).

Each rower is twelve rigid body parts (head, trunk, and on each side upper
arm, forearm with hand, thigh, shank, foot) whose centres of mass x_k(t) in
the boat frame follow smooth periodic motion laws of period T = 60 / r:

- the seat (hips) slides towards the bow during the drive and back in the
  recovery; the feet stay on the stretcher; each knee follows from the
  two-link geometry of thigh and shank between hip and ankle;
- the trunk swings from leaning towards the stern at the catch to leaning
  towards the bow at the finish;
- the hands follow the oar handles: the hand's distance ahead of the shoulder
  (the reach) closes from straight arms at the catch to the finish; the oar
  angle follows from the handle's position on its arc about the oarlock, and
  each elbow from the two-link geometry of upper arm and forearm.

Legs, trunk and arms overlap in time through ``stroke.drive_recovery_profile``.
Every law is C2 (positions, velocities and accelerations continuous).

The unit hands the hull the aggregates of model.md section 3 rather than 48
trajectories (all boat-frame, about the hull's centre of gravity G):

    mass       sum m_k                      kg
    s, s1, s2  sum m_k x_k, its first and second time derivatives   kg m, kg m/s, kg m/s^2
    sxx        sum m_k x_k x_k^T            kg m^2
    sxv        sum m_k x_k x_k'^T           kg m^2/s
    sxa        sum m_k x_k x x_k''          kg m^2/s^2

A cox (``passive``) is a point mass still in the boat frame: it adds m x to
s and m x x^T to sxx, and nothing to the velocity and acceleration terms.

and, per oarlock, the hand position (m, boat frame) and the oar angle (rad,
zero with the shaft normal to the boat axis, positive with the handle towards
the bow).

Frames: boat frame X towards the bow, Y to port, Z up; the rower faces the stern.
"""
from __future__ import annotations

import bisect

from dataclasses import dataclass

import numpy as np

from . import jets, splines, stroke
from .jets import Jet, Vec3

TABLE_POINTS = 2048         # table points a stroke (about; more where kinks split it)

PARTS = ("head", "trunk",
         "upper_arm_port", "upper_arm_starboard",
         "forearm_hand_port", "forearm_hand_starboard",
         "thigh_port", "thigh_starboard",
         "shank_port", "shank_starboard",
         "foot_port", "foot_starboard")


@dataclass
class Anthropometry:
    """Segment data of one crew (fractions of body mass and of stature).

    mass fractions: head, trunk, upper arm, forearm, hand, thigh, shank, foot
    (one side); com ratios: distance of the segment's centre of mass from its
    proximal joint over the segment length; lengths over stature.
    """
    fractions: dict
    com_ratios: dict
    length_ratios: dict

    def mass_fractions(self):
        """Fractions of the twelve PARTS, normalised to sum exactly to 1."""
        f = self.fractions
        one_side = f["upper_arm"] + f["forearm"] + f["hand"] + f["thigh"] + f["shank"] + f["foot"]
        total = f["head"] + f["trunk"] + 2.0 * one_side
        if abs(total - 1.0) > 2e-3:
            raise ValueError(f"segment mass fractions sum to {total:.4f}, not 1")
        per_part = {
            "head": f["head"], "trunk": f["trunk"],
            "upper_arm": f["upper_arm"], "forearm_hand": f["forearm"] + f["hand"],
            "thigh": f["thigh"], "shank": f["shank"], "foot": f["foot"],
        }
        return np.array([per_part[p.replace("_port", "").replace("_starboard", "")]
                         for p in PARTS]) / total


@dataclass
class Technique:
    """The prescribed stroke (angles in radians, lengths in metres)."""
    catch_angle: float          # oar angle at the catch (negative: handle towards the stern)
    slide: float                # seat travel, m
    trunk_angle_catch: float    # trunk from vertical, negative leaning to the stern
    trunk_angle_finish: float
    reach_catch: float          # hand ahead of (sternward of) the shoulder at the catch, m
    reach_finish: float
    ankle_offset_catch: float   # hip ahead (bowward) of the ankle at the catch, m
    legs: tuple                 # ((drive on a, b), (recovery off a, b)) as fractions
    trunk: tuple
    arms: tuple
    arm_law: str = "reach"      # "reach": the hand reach_catch .. reach_finish ahead of the
    #                             shoulder; "straight" (sculls): the arm straight (elbow
    #                             ELBOW_STRAIGHT) on the handle's arc until the arms' window
    #                             bends it to reach_finish


@dataclass
class Seat:
    """One rower's place in the boat (boat frame, m) and body."""
    mass: object            # kg (scalar or array over samples)
    stature: float          # m
    oarlock_x: float        # x of this seat's oarlock pins
    sides: tuple            # (+1,) port sweep, (-1,) starboard sweep, (+1, -1) sculler
    oarlock_y: float        # |y| of the pin (half the span, or the spread)
    oarlock_z: float        # z of the pin
    seat_z: float           # z of the seat top
    hip_height: float       # hip joint above the seat top
    stretcher_drop: float   # heel below the seat top (the ankle joint is ankle_height x stature above it)
    hand_radius: float      # r_h: hand (grip centre) to oarlock pin, m
    sweep_hand_gap: float   # distance between a sweep rower's hands along the shaft
    catch_angle: object = None  # rad, this rower's catch angle (default: the technique's)
    slide: object = None        # m, this rower's seat travel (default: the technique's)
    ankle_offset: object = None  # m, this rower's hips ahead of the ankles at the catch (default: the technique's)


class Rowers:
    """The crew: kinematics of every seat, and its aggregate mass moments.

    ``moments(t)`` returns a dict of the aggregates above at time t (s). The
    cadence and seat masses may be numpy arrays over samples; results then
    carry that leading shape, with vector axes last.
    """

    def __init__(self, seats, technique: Technique, anthropometry: Anthropometry,
                 cadence, drive_time_law=(0.35, 0.2333), passive=()):
        self.seats = list(seats)
        # passive crew members (a cox): (mass kg, centre of mass (x, y, z) m, boat
        # frame), still relative to the hull, so they add to s and sxx only
        self.passive = [(float(m), np.asarray(x, dtype=float)) for m, x in passive]
        self.technique = technique
        self.anthropometry = anthropometry
        self.cadence = np.asarray(cadence, dtype=float)
        self.period = stroke.stroke_period(self.cadence)
        self.drive_time = stroke.drive_time(self.period, *drive_time_law)
        self.drive_fraction = self.drive_time / self.period
        self.fractions = anthropometry.mass_fractions()
        self.n_oarlocks = sum(len(s.sides) for s in self.seats)
        self._coef = None                  # the periodic table (_build_table)

    # ----------------------------------------------------------- kinematics
    def part_positions(self, phase: Jet, joints=None, drive_fraction=None):
        """Boat-frame centres of mass of every part, as Vec3 jets in the phase.

        phase: stroke phase tau = (t mod T) / T as a jet (derivatives are with
        respect to tau; divide by T and T^2 for time derivatives).
        Returns (list over seats of list of 12 Vec3, list over oarlocks of
        (hand Vec3, oar angle Jet)). ``joints``, a list, gets per seat
        {"hip": hip midpoint, "shoulder": shoulder midpoint (Vec3 jets),
        "limbs": {"hip_port", "knee_port", "ankle_port", "shoulder_port",
        "elbow_port", "grip_port", and the same for starboard: the joints of
        the two-link legs and arms}, "oarlocks": indices of the seat's
        oarlocks} (orchestrator/stroke_kinematics.py, the posture).
        ``drive_fraction``: the laws' d = tau_a / T if not the unit's own.
        """
        tq = self.technique
        d = self.drive_fraction if drive_fraction is None else drive_fraction
        straight = tq.arm_law == "straight"
        legs = stroke.drive_recovery_profile(phase, d, *tq.legs)
        trunk = stroke.drive_recovery_profile(phase, d, *tq.trunk)
        arms = stroke.drive_recovery_profile(phase, d, *tq.arms)
        a = self.anthropometry
        parts_all, hands_all = [], []
        for seat in self.seats:
            H = seat.stature
            L = {k: v * H for k, v in a.length_ratios.items()}
            theta = tq.trunk_angle_catch + (tq.trunk_angle_finish - tq.trunk_angle_catch) * trunk
            # Catch geometry, fixed for the seat: the hand at the catch angle
            # sets where the hips must be at the catch.
            catch_angle = tq.catch_angle if seat.catch_angle is None else seat.catch_angle
            slide = tq.slide if seat.slide is None else seat.slide
            x_hand_catch = seat.oarlock_x + seat.hand_radius * np.sin(catch_angle)
            reach_catch = (straight_catch_reach(seat, L, catch_angle, tq.trunk_angle_catch)
                           if straight else tq.reach_catch)
            x_hip_catch = (x_hand_catch + reach_catch
                           - L["trunk"] * np.sin(tq.trunk_angle_catch))
            hip_x = x_hip_catch + slide * legs
            hip_z = seat.seat_z + seat.hip_height
            ankle_x = x_hip_catch - (tq.ankle_offset_catch if seat.ankle_offset is None else seat.ankle_offset)
            # heels on the stretcher, the ankle joint above the heel (Winter 0.039 H)
            ankle_z = seat.seat_z - seat.stretcher_drop + L["ankle_height"]
            e_trunk = Vec3(jets.sin(theta), 0.0, jets.cos(theta))
            hip_mid = Vec3(hip_x, 0.0, hip_z)
            shoulder_mid = hip_mid + e_trunk.scale(L["trunk"])
            if straight:   # the straight arm's hand, blended to the finish reach as the arms bend
                reach = ((shoulder_mid.x - _straight_hand_x(seat, L, shoulder_mid)) * (1.0 - arms)
                         + arms * tq.reach_finish)
            else:
                reach = tq.reach_catch + (tq.reach_finish - tq.reach_catch) * arms
            head = shoulder_mid + e_trunk.scale(L["head_com"])
            trunk_com = hip_mid + e_trunk.scale(L["trunk"] * a.com_ratios["trunk"])
            parts = {"head": head, "trunk": trunk_com}
            limbs = {}   # joint positions, handed out through ``joints``
            # legs, one per side (y = +-hip half width)
            for side, name in ((1.0, "port"), (-1.0, "starboard")):
                y = side * 0.5 * L["hip_width"]
                hip = Vec3(hip_x, y, hip_z)
                ankle = Vec3(ankle_x, y, ankle_z)
                knee = _two_link(hip, ankle, L["thigh"], L["shank"], Vec3(-1.0, 0.0, 1.0))
                limbs[f"hip_{name}"], limbs[f"knee_{name}"], limbs[f"ankle_{name}"] = hip, knee, ankle
                parts[f"thigh_{name}"] = hip.lerp(knee, a.com_ratios["thigh"])
                parts[f"shank_{name}"] = knee.lerp(ankle, a.com_ratios["shank"])
                parts[f"foot_{name}"] = ankle + Vec3(-L["foot_com_forward"], 0.0, -L["foot_com_drop"])
            # handles, oar angles and arms
            grips, seat_hands = self._grips(seat, shoulder_mid, reach)
            if joints is not None:
                joints.append({"hip": hip_mid, "shoulder": shoulder_mid, "limbs": limbs,
                               "oarlocks": list(range(len(hands_all), len(hands_all) + len(seat_hands)))})
            hands_all.extend(seat_hands)
            for side, name in ((1.0, "port"), (-1.0, "starboard")):
                shoulder = shoulder_mid + Vec3(0.0, side * 0.5 * L["shoulder_width"], 0.0)
                grip = grips[name]
                elbow = _two_link(shoulder, grip, L["upper_arm"], L["forearm_grip"],
                                  Vec3(1.0, side, -1.0))
                limbs[f"shoulder_{name}"], limbs[f"elbow_{name}"], limbs[f"grip_{name}"] = shoulder, elbow, grip
                parts[f"upper_arm_{name}"] = shoulder.lerp(elbow, a.com_ratios["upper_arm"])
                parts[f"forearm_hand_{name}"] = elbow.lerp(grip, a.com_ratios["forearm_hand"])
            parts_all.append([parts[p] for p in PARTS])
        return parts_all, hands_all

    def _grips(self, seat, shoulder_mid, reach):
        """Grip points of both arms and (hand, oar angle) per oarlock of a seat."""
        hand_x = shoulder_mid.x - reach
        out = []
        grips = {}
        if len(seat.sides) == 2:  # sculler: the port arm holds the port handle
            for side, name in ((1.0, "port"), (-1.0, "starboard")):
                angle = jets.arcsin((hand_x - seat.oarlock_x) / seat.hand_radius)
                hand = Vec3(hand_x, side * (seat.oarlock_y - seat.hand_radius * jets.cos(angle)),
                            seat.oarlock_z)
                grips[name] = hand
                out.append((hand, angle))
        else:  # sweep: both hands on one handle, the effective hand between them
            side = seat.sides[0]
            angle = jets.arcsin((hand_x - seat.oarlock_x) / seat.hand_radius)
            pin = Vec3(seat.oarlock_x, side * seat.oarlock_y, seat.oarlock_z)
            along = Vec3(jets.sin(angle), -side * jets.cos(angle), 0.0)  # pin -> handle
            hand = pin + along.scale(seat.hand_radius)
            half = 0.5 * seat.sweep_hand_gap
            outer = hand + along.scale(half)
            inner = hand - along.scale(half)
            # the outer hand (handle end) is held by the arm on the side away from the pin
            grips["port" if side < 0 else "starboard"] = outer
            grips["starboard" if side < 0 else "port"] = inner
            out.append((hand, angle))
        return grips, out

    # ------------------------------------------------------------ moments
    def phase_moments(self, phase):
        """Aggregates as functions of the phase tau (per-tau derivatives).

        Returns a dict of arrays: s, s_t, s_tt (.., 3); sxx, sxv (.., 3, 3)
        with sxv = sum m x x_tau^T; sxa (.., 3) = sum m x x x_tautau;
        hands (.., n_oarlocks, 3) and oar_angle (.., n_oarlocks).

        Phases (m, n) of n samples whose crews differ only in their cadence
        and seat masses (a study of the paper's inputs) take the shared path
        (``_shared_nodes``): the same numbers to about 1e-11 of their
        size (tests/test_speed_paths.py), at a fraction of the cost.
        """
        nodes = self._shared_nodes(phase)
        if nodes is not None:
            return self._shared_phase_moments(np.asarray(phase, dtype=float), *nodes)
        ph = Jet(phase, 1.0, 0.0)
        parts_all, hands_all = self.part_positions(ph)
        out = {k: 0.0 for k in ("s", "s_t", "s_tt", "sxx", "sxv", "sxa")}
        for seat, parts in zip(self.seats, parts_all):
            m = np.asarray(seat.mass, dtype=float)[..., None] * self.fractions  # (.., 12)
            for k, v in _seat_moments(m, _part_jets(parts)).items():
                out[k] = out[k] + v
        return self._finish_moments(out, hands_all)

    def _finish_moments(self, out, hands_all):
        """``phase_moments``' dict from the seats' sums: the cox, hands and oar angles."""
        self._add_passive(out)
        out["hands"] = _stack_parts([h.stack(0) for h, _ in hands_all])
        out["hands_t"] = _stack_parts([h.stack(1) for h, _ in hands_all])
        out["oar_angle"] = np.stack(np.broadcast_arrays(*[a.v for _, a in hands_all]), axis=-1)
        out["oar_angle_t"] = np.stack(np.broadcast_arrays(*[a.d for _, a in hands_all]), axis=-1)
        return out

    def _add_passive(self, out):
        """The cox's terms added to the seats' sums ``out``: a point mass that
        moves with the hull adds m x to s and m x x^T to sxx, nothing else."""
        for m, x in self.passive:
            out["s"] = out["s"] + m * x
            out["sxx"] = out["sxx"] + m * np.outer(x, x)

    # The shared path of phase_moments evaluates the laws at the nodes' drive or
    # recovery fractions u rounded to SHARED_NODE_DIGITS decimals (the study's
    # nodes, cut at the same kinks in u for every cadence, agree to about
    # 1e-14; the rounding moves a part by at most 5e-13 of its travel), with
    # the drive fraction SHARED_DRIVE_FRACTION: what a sample gets depends on
    # its own values only, never on the other samples of its batch.
    SHARED_NODE_DIGITS = 12
    SHARED_DRIVE_FRACTION = 0.5

    def _shared_nodes(self, phase):
        """(drive (m, n) bool, u (m, n)) for the shared path of phase_moments, or None.

        The laws are functions of the fraction u of the drive (tau / d) or of
        the recovery ((tau - d) / (1 - d)) that the phase tau has reached
        (stroke.drive_recovery_profile), d the drive fraction; everything else
        in the crew's geometry is the seats', the technique's and the
        anthropometry's. So where those are the same for every sample
        (scalars: only the cadence and the seat masses vary) the parts'
        positions at a node depend on its u alone, and their tau-derivatives
        scale with the sample's d: d/dtau = (1/d) d/du in the drive, 1/(1 - d)
        in the recovery. For phase (m, n) of n such samples (one too: a sample
        alone gets what it gets in a batch): which nodes
        lie in the drive, and their u rounded to SHARED_NODE_DIGITS; samples
        with the same columns share one evaluation. Otherwise None (the
        direct path).
        """
        phase = np.asarray(phase, dtype=float)
        if phase.ndim != 2 or not self._geometry_is_shared():
            return None
        n = phase.shape[1]
        d = np.asarray(self.drive_fraction, dtype=float)
        if d.ndim > 1 or d.size not in (1, n) or any(np.ndim(s.mass) > 1 or np.size(s.mass) not in (1, n)
                                                    for s in self.seats):
            return None
        d = np.broadcast_to(d, (n,))
        drive = phase < d
        u = np.round(np.where(drive, phase / d, (phase - d) / (1.0 - d)), self.SHARED_NODE_DIGITS)
        return drive, u

    def _geometry_is_shared(self):
        """Whether every value of the crew's geometry but the seat masses and
        the cadence is one number for all samples."""
        def scalar(v):
            if isinstance(v, (tuple, list)):
                return all(scalar(x) for x in v)
            if isinstance(v, dict):
                return all(scalar(x) for x in v.values())
            return v is None or isinstance(v, str) or np.ndim(v) == 0
        fields = [v for seat in self.seats for k, v in vars(seat).items() if k != "mass"]
        fields += list(vars(self.technique).values()) + list(vars(self.anthropometry).values())
        return all(scalar(v) for v in fields)

    def _shared_phase_moments(self, phase, drive, u):
        """``phase_moments`` on the shared path (``_shared_nodes``): the
        laws once per distinct column of nodes, at their u with the drive
        fraction D = SHARED_DRIVE_FRACTION, per seat per unit seat mass; then
        scaled to each sample's seat masses and drive fraction d (first
        tau-derivatives by g, second by g^2, g = D / d in the drive and
        (1 - D) / (1 - d) in the recovery)."""
        m_nodes, n = phase.shape
        d = np.broadcast_to(np.asarray(self.drive_fraction, dtype=float), (n,))
        D = self.SHARED_DRIVE_FRACTION
        columns, of = np.unique(np.vstack([drive, u]), axis=1, return_inverse=True)
        of = of.reshape(-1)
        dr, ur = columns[:m_nodes] > 0.5, columns[m_nodes:]                     # (m, G)
        parts_all, hands_all = self.part_positions(Jet(np.where(dr, D * ur, D + (1.0 - D) * ur), 1.0, 0.0),
                                                   drive_fraction=D)
        g = np.where(drive, D / d, (1.0 - D) / (1.0 - d))                       # (m, n)
        scale = {"s": None, "sxx": None, "s_t": g, "sxv": g, "s_tt": g * g, "sxa": g * g}
        out = {}
        for seat, parts in zip(self.seats, parts_all):
            mass = np.broadcast_to(np.asarray(seat.mass, dtype=float), (n,))
            for k, v in _seat_moments(self.fractions, _part_jets(parts)).items():   # (m, G, ..) per kg
                f = mass if scale[k] is None else mass * scale[k]
                term = v[:, of] * f.reshape(f.shape + (1,) * (v.ndim - 2))
                out[k] = out[k] + term if k in out else term
        self._add_passive(out)
        full = (m_nodes, columns.shape[1])
        out["hands"] = np.stack([np.broadcast_to(h.stack(0), full + (3,))[:, of] for h, _ in hands_all], axis=-2)
        out["hands_t"] = np.stack([np.broadcast_to(h.stack(1), full + (3,))[:, of] * g[..., None]
                                   for h, _ in hands_all], axis=-2)
        out["oar_angle"] = np.stack([np.broadcast_to(a.v, full)[:, of] for _, a in hands_all], axis=-1)
        out["oar_angle_t"] = np.stack([np.broadcast_to(a.d, full)[:, of] * g for _, a in hands_all], axis=-1)
        return out

    def kink_phases(self):
        """Stroke phases (fractions of T) of ``kink_phases`` in [0, 1), sorted and
        distinct, for a scalar cadence."""
        edges = set(kink_phases(self.drive_fraction, self.technique).tolist())
        return sorted(e for e in edges if 0.0 <= e < 1.0)

    def mass(self):
        """Total crew mass (kg), a passive cox included."""
        return (sum(np.asarray(s.mass, dtype=float) for s in self.seats)
                + sum(m for m, _ in self.passive))

    def moments(self, t, exact=False):
        """Crew aggregates at time t (s), time derivatives, boat frame.

        exact=False interpolates a periodic table of the exact jets (built once,
        2048 points a stroke, already in time derivatives); exact=True
        evaluates the jets directly.
        """
        T = self.period
        phase = stroke.phase_time(t, T) / T
        if exact or self.cadence.ndim > 0:
            return scale_to_time(self.phase_moments(phase), T, self.mass())
        return self._interpolate(phase)

    def table_row(self, t):
        """The periodic table's row at time t (scalar cadence): every aggregate of
        ``moments`` but the mass, flattened in the order ``table_layout`` gives."""
        return self._row(stroke.phase_time(t, self.period) / self.period)

    def table_layout(self):
        """[(key, shape, columns)] of ``table_row``, in order."""
        self._build_table()
        return list(self._keys)

    def _build_table(self):
        if self._coef is None:
            # a cubic spline on each smooth piece between the kinks of the motion
            # laws (kink_phases: catch, end of the drive, window edges), about
            # TABLE_POINTS a stroke, joined into one piecewise polynomial: across
            # a kink the laws' second derivatives are only continuous, and one
            # spline through it would ring on both sides
            edges = sorted(set(float(k) for k in self.kink_phases()) | {0.0, 1.0})
            pieces = [np.linspace(a, b, max(4, int(np.ceil((b - a) * TABLE_POINTS))) + 1)
                      for a, b in zip(edges[:-1], edges[1:]) if b - a > 1e-12]
            grid = np.unique(np.concatenate(pieces))        # the pieces share their ends
            p = scale_to_time(self.phase_moments(grid), self.period, self.mass())
            self._mass = p.pop("mass")
            self._keys = [(k, p[k].shape[1:], int(np.prod(p[k].shape[1:]))) for k in p]
            flat = np.concatenate([p[k].reshape(len(grid), -1) for k in p], axis=1)
            flat[-1] = flat[0]              # phase 1 is the next stroke's catch
            ends = np.searchsorted(grid, [piece[0] for piece in pieces] + [1.0])
            self._coef = np.concatenate([splines.not_a_knot(grid[i0:i1 + 1], flat[i0:i1 + 1])
                                         for i0, i1 in zip(ends[:-1], ends[1:])], axis=1)
            self._knots = grid
            self._knot_list = list(grid)

    def _row(self, phase):
        self._build_table()
        if np.ndim(phase) == 0:
            # one phase: evaluate the piece's cubic directly (the same Horner
            # evaluation as splines.evaluate, without its array overhead)
            c, x = self._coef, self._knots
            j = min(max(bisect.bisect_right(self._knot_list, phase) - 1, 0), len(x) - 2)
            d = phase - x[j]
            row = ((c[0, j] * d + c[1, j]) * d + c[2, j]) * d + c[3, j]
        else:
            row = splines.evaluate(self._coef, self._knots, phase, periodic=True)
        return row

    def _interpolate(self, phase):
        """``moments`` from the periodic table at stroke phase(s) ``phase`` (scalar cadence)."""
        row = self._row(phase)
        out, i = {"mass": self._mass}, 0
        lead = row.shape[:-1]
        for k, shape, n in self._keys:
            out[k] = row[..., i:i + n].reshape(lead + shape)
            i += n
        return out

    def check_reach(self, n=400):
        """Raise ValueError if the technique asks a limb to stretch past its length."""
        grid = np.linspace(0.0, 1.0, n, endpoint=False)
        with np.errstate(invalid="ignore"):
            p = self.phase_moments(grid.reshape((n,) + (1,) * self.cadence.ndim))
        bad = ~np.isfinite(p["s"]).all(axis=-1)
        if np.any(bad):
            tau = grid[np.argmax(bad.reshape(n, -1).any(axis=1))]
            raise ValueError(
                f"technique infeasible: a limb cannot reach at stroke phase {tau:.3f} "
                "(check reach, slide, trunk angles and rigging)")
        if np.any(np.abs(p["oar_angle"]) >= np.pi / 2):
            raise ValueError("technique infeasible: the handle leaves its arc about the oarlock")


def kink_phases(drive_fraction, technique: Technique):
    """Stroke phases (fractions of T) where the stroke's laws have kinks.

    The catch (0) and the end of the drive (d = tau_a / T), where the oarlock
    force curves switch (components/oars.py), and the four edges of each of
    the legs, trunk and arms windows of ``stroke.drive_recovery_profile``
    (rise from a to b of the drive, fall from a to b of the recovery), where
    the motion laws' third derivative jumps. drive_fraction: scalar or (n,)
    over samples; returns (..., 14), in no order, with any repeats.
    """
    d = np.asarray(drive_fraction, dtype=float)
    phases = [np.zeros_like(d), d]
    for on, off in (technique.legs, technique.trunk, technique.arms):
        phases += [on[0] * d, on[1] * d, d + off[0] * (1 - d), d + off[1] * (1 - d)]
    return np.stack(phases, axis=-1)


def scale_to_time(p, T, mass):
    """Turn phase-derivative aggregates into time-derivative ones (period T)."""
    T = np.asarray(T, dtype=float)
    T1 = T[..., None] if T.ndim else T
    T2 = T[..., None, None] if T.ndim else T
    return {
        "mass": mass,
        "s": p["s"], "s1": p["s_t"] / T1, "s2": p["s_tt"] / T1 ** 2,
        "sxx": p["sxx"], "sxv": p["sxv"] / T2, "sxa": p["sxa"] / T1 ** 2,
        "hands": p["hands"], "hand_velocity": p["hands_t"] / T2,
        "oar_angle": p["oar_angle"], "oar_angular_velocity": p["oar_angle_t"] / T1,
    }


def _seat_moments(m, W):
    """One seat's sums over its parts of masses ``m`` (.., 12) and part jets
    ``W`` (.., 12, 9) (``_part_jets``): s, s_t, s_tt (.., 3), sxx, sxv (.., 3, 3), sxa (.., 3)."""
    mW = m[..., None] * W
    mX = mW[..., :3]
    first = np.einsum("...kc->...c", mW)              # sum_k m_k (x, x_tau, x_tautau)_k
    second = np.swapaxes(mX, -1, -2) @ W              # sum_k m_k x_k (x, x_tau, x_tautau)_k^T
    P = second[..., 6:]                               # sum_k m_k x_k x_tautau_k^T
    # sum_k m_k x_k x x_tautau_k, the axial vector of P: (P_yz - P_zy, P_zx - P_xz, P_xy - P_yx)
    sxa = np.stack([P[..., 1, 2] - P[..., 2, 1], P[..., 2, 0] - P[..., 0, 2], P[..., 0, 1] - P[..., 1, 0]],
                   axis=-1)
    return {"s": first[..., :3], "s_t": first[..., 3:6], "s_tt": first[..., 6:],
            "sxx": second[..., :3], "sxv": second[..., 3:6], "sxa": sxa}


def _part_jets(parts):
    """The parts' Vec3 jets as one array (.., len(parts), 9): per part its
    position, first and second derivative (3 components each), the batch
    shapes of the parts' components broadcast together."""
    comps = [(k, i, c) for k, p in enumerate(parts) for i, c in enumerate((p.x, p.y, p.z))]
    shape = np.broadcast_shapes(*[np.shape(v) for _, _, c in comps for v in (c.v, c.d, c.dd)])
    W = np.empty(shape + (len(parts), 9))
    for k, i, c in comps:
        W[..., k, i], W[..., k, 3 + i], W[..., k, 6 + i] = c.v, c.d, c.dd
    return W


def _stack_parts(vectors):
    """Stack (.., 3) arrays of possibly different batch shapes along axis -2."""
    shape = np.broadcast_shapes(*[v.shape for v in vectors])
    return np.stack([np.broadcast_to(v, shape) for v in vectors], axis=-2)


# the elbow of a straight arm, short of the straight chain, whose elbow
# acceleration grows without bound (as the knee's at the finish, components/build.py):
# 165 deg, since at 170 the crew table follows the jets only to 2.3e-7 (relative,
# in s'') where the arm straightens again early in the recovery; 6.7e-8 at 165 (assumed)
ELBOW_STRAIGHT = 165.0   # deg


def _straight_arm(L):
    """Shoulder-to-grip distance (m) of an arm with the elbow at ELBOW_STRAIGHT."""
    c = np.cos(np.radians(ELBOW_STRAIGHT))
    return np.sqrt(L["upper_arm"] ** 2 + L["forearm_grip"] ** 2 - 2.0 * L["upper_arm"] * L["forearm_grip"] * c)


def _straight_arm_geometry(seat, L):
    """(side of the pin, radius of the grip about the pin, y of the arm's shoulder
    relative to the shoulder midpoint) of a sculler's port arm on the port handle
    (the starboard arm mirrors it). Sculls only: a sweep rower's two hands on one
    handle cannot both keep a straight arm (orchestrator/scenario.py refuses it)."""
    if len(seat.sides) != 2:
        raise ValueError('arm_law "straight" is for sculls')
    return 1.0, seat.hand_radius, 0.5 * L["shoulder_width"]


def straight_catch_reach(seat, L, catch_angle, trunk_angle):
    """Hand (the effective hand, r_h from the pin) ahead of the shoulder midpoint
    at the catch (m) when the arm is straight there (arm_law = "straight"): the
    grip at the catch angle on the handle's arc, the shoulder D (_straight_arm)
    from it, bowward, at the trunk's catch height (model.md section 2.3)."""
    side, r_g, y_sh = _straight_arm_geometry(seat, L)
    grip_x = seat.oarlock_x + r_g * np.sin(catch_angle)
    grip_y = side * (seat.oarlock_y - r_g * np.cos(catch_angle))
    dz = seat.seat_z + seat.hip_height + L["trunk"] * np.cos(trunk_angle) - seat.oarlock_z
    x_sh = grip_x + np.sqrt(_straight_arm(L) ** 2 - (y_sh - grip_y) ** 2 - dz ** 2)
    return x_sh - (seat.oarlock_x + seat.hand_radius * np.sin(catch_angle))


def _straight_hand_x(seat, L, shoulder_mid):
    """x (m, jet) of the effective hand when the arm is straight: its grip where the
    circle of the handle about the pin meets the circle of the straight arm's
    horizontal reach about the shoulder, in the oarlocks' plane (_two_link of
    pin, shoulder, with the grip sternward of their line)."""
    side, r_g, y_sh = _straight_arm_geometry(seat, L)
    dz = shoulder_mid.z - seat.oarlock_z
    rho = jets.sqrt(_straight_arm(L) ** 2 - dz * dz)
    pin = Vec3(seat.oarlock_x, side * seat.oarlock_y, seat.oarlock_z)
    shoulder = Vec3(shoulder_mid.x, shoulder_mid.y + y_sh, seat.oarlock_z)
    grip = _two_link(pin, shoulder, r_g, rho, Vec3(-1.0, 0.0, 0.0))
    sin_a = (grip.x - seat.oarlock_x) / r_g
    return seat.oarlock_x + seat.hand_radius * sin_a


def _two_link(root: Vec3, tip: Vec3, l1, l2, bend: Vec3) -> Vec3:
    """Middle joint of a two-link chain root-tip with link lengths l1, l2.

    The joint lies in the plane of root-tip and the ``bend`` direction, on the
    bend side.  NaN where the chain cannot reach (checked by check_reach).
    """
    D = tip - root
    c = D.norm()
    u = D.scale(1.0 / c)
    a = (l1 * l1 - l2 * l2 + c * c) / (2.0 * c)
    h = jets.sqrt(l1 * l1 - a * a)
    n = bend - u.scale(bend.dot(u))
    n = n.scale(1.0 / n.norm())
    return root + u.scale(a) + n.scale(h)
