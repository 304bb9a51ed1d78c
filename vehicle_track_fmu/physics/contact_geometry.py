"""Wheel–rail contact search on (possibly perturbed) profiles, and contact tables for the 2-D case.

One :class:`ContactGeometry` describes one side (left and right are mirror images in the side frame of
:mod:`profiles`). For a wheel displaced laterally by ``de`` relative to its rail (towards the track centre),
rolled by ``phi`` (positive: the track-centre side of the wheelset goes down) and yawed by ``psi``, the
search evaluates the vertical gap between the wheel's *trace line* and the rail surface at every wheel
profile point at once (numpy, vectorised over points and over wheels) and returns, per contact zone
(tread, flange root, flange face), the point of minimum gap. The rail surface may be perturbed across its width,
``z_rail(s) - r(x_c, s)``, which is how 3-D irregularities enter (PHYSICS.md §3).

Trace line (Wang 1984; Shabana et al., Railroad Vehicle Dynamics, 2008, ch. 3): on a yawed wheel the
contact lies at the angle ``tan(theta) = -tan(delta) sin(psi)`` around the axle, not under the axle; it
leads the axle by ``x = r sin(theta)`` and stands ``r (1 - cos(theta))`` higher.

Multi-point contact: the zones are searched separately; all are returned, and the normal contact law
decides which carry load (Hertz: every zone with penetration; constraint: gap = 0). The flange root and
face are zones of their own: where the contact jumps between them the gap has two local minima of the
same depth, and each must hold its own contact (one zone for both made a rigid contact alternate).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .compiled import float_arrays, kernel
from ..config import ConfigError
from .profiles import Profile, resample

GRID_STEP = 1e-4          # m, resampling step of both profiles (0.1 mm)
GAUGE_POINT_DEPTH = 0.014  # m below top of rail, where gauge is measured (EN 13848-1)
OFF_RAIL_GAP = 1.0       # m, gap assigned to wheel points beyond the rail profile
FLANGE_SLOPE = 0.2        # wheel profile slope above which a point belongs to the flange zone: on S1002 at
#                           e = 23.7 mm, inside the stretch no contact reaches (the tread contact jumps from
#                           e ≈ 19 to the flange root at 28.3 mm); at 0.3 the split (28.55 mm) lay inside the
#                           flange root's contacts, whose minimum then flipped between the zones
FACE_SLOPE = 2.0          # wheel profile slope above which a flange point belongs to the flange face: on S1002
#                           at e = 37.9 mm (δ 1.11 rad), between the flange root's last contacts (δ ≤ 0.93 rad,
#                           e ≈ 36.7 mm, at a roll of 20 mrad; ≤ 0.72 rad unrolled) and the face's first
#                           (δ ≥ 1.18 rad): the contact jumps from root to face at a shift of 6.6–6.7 mm.
#                           One zone for both made a rigid contact alternate between them step by step
N_ZONES = 3               # contact zones per wheel: tread, flange root, flange face


@dataclass
class ContactPoints:
    """Per wheel and zone (arrays shape (n, N_ZONES): zone 0 = tread, 1 = flange root, 2 = flange face)."""
    gap: np.ndarray          # vertical gap between wheel and rail surface, m (< 0: overlap)
    e_wheel: np.ndarray      # contact position on the wheel, from the tape circle, + towards flange, m
    s_rail: np.ndarray       # contact position on the rail head, from the profile origin, + gauge side, m
    delta: np.ndarray        # contact angle, rad (+: normal on the wheel points towards track centre)
    radius: np.ndarray       # rolling radius at the contact, m
    kappa_wheel: np.ndarray  # transverse curvature of the wheel profile (convex +), 1/m
    kappa_rail: np.ndarray   # transverse curvature of the rail profile (convex +), 1/m
    x_lead: np.ndarray       # longitudinal position of the contact ahead of the axle, m
    arm: np.ndarray          # lateral distance of the contact from the wheelset centre, m


@dataclass
class ContactConstants:
    """Load-independent Hertz/Kalker data of a contact (arrays like ContactPoints')."""
    a_unit: np.ndarray       # semi-axis in rolling direction at N = 1 N (a = a_unit N^(1/3)), m
    b_unit: np.ndarray       # lateral semi-axis at N = 1 N, m
    G_exact: np.ndarray      # exact Hertz coefficient, approach = G N^(2/3), m/N^(2/3)
    C11: np.ndarray
    C22: np.ndarray
    C23: np.ndarray
    C33: np.ndarray


class ContactGeometry:
    """Contact search between one wheel profile and one rail profile, in the side frame."""

    def __init__(self, wheel: Profile, rail: Profile, nominal_radius: float, tape_half_distance: float,
                 gauge: float, step: float = GRID_STEP, gap_ref: float | None = None):
        """``gap_ref``: the centred wheel's gap, when known (from the set-up cache): saves its search."""
        self.R0 = nominal_radius
        self.b0 = tape_half_distance
        self.step = step
        self.wheel_profile, self.rail_profile = wheel, rail     # for the files' own coordinates
        ew, zw, dzw, kappa_w = resample(wheel, step)        # slopes and curvatures along the arc
        er, zr, dzr, kappa_r = resample(rail, step)
        # place the rail so that its gauge point (14 mm below top, gauge side) is gauge/2 from the
        # track centre, i.e. b0 - gauge/2 inwards of the tape circle
        gauge_side = er > er[np.argmin(zr)]
        if not np.any(gauge_side & (zr >= GAUGE_POINT_DEPTH)):
            raise ConfigError(f"rail profile {rail.name}: no gauge point {GAUGE_POINT_DEPTH * 1e3} mm below top")
        i_gp = np.argmax(gauge_side & (zr >= GAUGE_POINT_DEPTH))
        e_gp = np.interp(GAUGE_POINT_DEPTH, [zr[i_gp - 1], zr[i_gp]], [er[i_gp - 1], er[i_gp]])
        self.rail_shift = (self.b0 - gauge / 2.0) - e_gp     # tape frame = rail frame + shift
        self.ew, self.zw, self.dzw = ew, zw, dzw
        self.kw = -kappa_w                                   # wheel: z is the radius increase
        self.er0 = er[0] + self.rail_shift                   # rail grid start in the tape frame
        self.zr, self.dzr = zr, dzr
        self.kr = kappa_r
        self.n_rail = zr.size
        # zones (ew ascending): the tread up to the first point steeper than FLANGE_SLOPE, the flange root up
        # to the first steeper than FACE_SLOPE, the flange face beyond (a zone may be empty: a cone's root)
        inner = (ew > 0) & (dzw > FLANGE_SLOPE)
        self.e_split = ew[np.argmax(inner)] if inner.any() else ew[-1] + 1.0
        face = (ew > self.e_split) & (dzw > FACE_SLOPE)
        self.e_face = ew[np.argmax(face)] if face.any() else ew[-1] + 1.0
        self.zone_first = np.array([0, np.count_nonzero(ew <= self.e_split), np.count_nonzero(ew <= self.e_face),
                                    ew.size], dtype=np.int64)
        self.gap_ref = 0.0
        self.gap_ref = float(self.search(np.zeros(1)).gap.min()) if gap_ref is None else float(gap_ref)

    # ---------------------------------------------------------------------------------------
    def rail_grid(self) -> np.ndarray:
        """Lateral coordinates s of the rail grid (rail-profile frame) for perturbations r(x, s), m."""
        return self.er0 - self.rail_shift + self.step * np.arange(self.n_rail)

    def search(self, de, phi=None, psi=None, rail_perturbation=None, uniform=None, amplitude=None) -> ContactPoints:
        """Contact points for n wheels.

        de: (n,) lateral displacement of the wheel relative to the rail, + towards the track centre, m.
        phi, psi: (n,) roll and yaw in the side frame, rad. rail_perturbation: (n, n_rail) or (n_rail,)
        upward displacement of the rail surface on :meth:`rail_grid`, m (a 3-D irregularity). With
        ``uniform`` and ``amplitude`` (n,) the perturbation under wheel a is uniform[a] + amplitude[a] ·
        rail_perturbation (a shape across the head, (n_rail,)), evaluated inside the search.
        """
        de = np.atleast_1d(np.asarray(de, float))
        n = de.size
        phi, psi = float_arrays(0.0 if phi is None else phi, 0.0 if psi is None else psi, shape=(n,))
        perturbed = rail_perturbation is not None
        if not perturbed:
            rp = np.zeros((1, 1))
        elif amplitude is None:
            rp = float_arrays(rail_perturbation, shape=(n, self.n_rail))[0]
        else:
            rp = float_arrays(rail_perturbation, shape=(self.n_rail,))[0].reshape(1, self.n_rail)
        base, amp = float_arrays(0.0 if uniform is None else uniform, 1.0 if amplitude is None else amplitude,
                                 shape=(n,))
        return self._minima(*self._gaps(de, phi, psi, rp, base, amp, perturbed), perturbed)

    def search_rolled(self, de, rolls) -> list[ContactPoints]:
        """Contact points of unyawed wheels over the unperturbed rail at the shifts de (n,), for each roll θ
        of ``rolls``: the same as ``search(de + R0 θ, θ)`` (the wheel rolled without its lateral shift
        R0 θ). Roll adds (b0 − e) θ to every point's gap, so the rail is read once for all rolls."""
        de = np.atleast_1d(np.asarray(de, float))
        zero = np.zeros(de.size)
        gap, e_tape, sin_theta = self._gaps(de, zero, zero, np.zeros((1, 1)), zero, zero, False)
        lever, tilted = self.b0 - self.ew, np.empty_like(gap)
        return [self._minima(_tilt(gap, theta, lever, tilted), e_tape, sin_theta, False) for theta in rolls]

    def _gaps(self, de, phi, psi, rail_perturbation, uniform, amplitude, perturbed):
        """(gap, e_tape, sin θ) of every wheel-profile point of n wheels (see :func:`_wheel_rail_gaps`)."""
        return _wheel_rail_gaps(de, phi, psi, rail_perturbation, uniform, amplitude, perturbed, self.ew, self.zw,
                                self.dzw, self.R0, self.b0, self.er0, self.step, self.zr, self.dzr, self.gap_ref)

    def _minima(self, gap, e_tape, sin_theta, perturbed) -> ContactPoints:
        """The point of minimum gap in each zone (tread, flange root, flange face), refined by a parabola
        through its neighbours, with the geometry there (see :func:`_zone_minima`)."""
        v = _zone_minima(gap, e_tape, sin_theta, perturbed, self.zone_first, self.ew, self.zw, self.dzw, self.kw,
                         self.dzr, self.kr, self.step, self.er0, self.rail_shift, self.b0, self.R0)
        return ContactPoints(*v)


class ContactTable:
    """Contact points tabulated over the lateral displacement ``de`` and the wheel's roll (no yaw or
    perturbation).

    The accelerator for 2-D irregularities (PHYSICS.md §3). The roll axis holds the search of a wheel
    rolled by φ about its wheelset centre, as :meth:`ContactGeometry.search` treats it, except the
    lateral shift ``R0 φ`` of the rolled wheel, which the caller applies by reading the table at
    ``de − R0 φ``. Where the contact point jumps across the head, roll moves the jump and the gap — the
    minimum over the profile — stays continuous; rolling an unrolled table's contact afterwards
    (``gap + arm φ``) jumps there by Δarm · φ (Δarm ≈ 10 mm: 10 µm per mrad), which a rigid contact
    turns into a force spike.
    Beyond the roll range the gap is extended by ``arm Δφ``. Optionally the load-independent Hertz and
    Kalker constants of every entry are tabulated too (``constants``), so a time step needs one lookup.
    """

    def __init__(self, geometry: ContactGeometry, de_max: float = 0.025, step: float = 5e-5,
                 roll_max: float = 0.02, roll_step: float = 1e-3, constants=None, stack=None):
        """``stack``: the tabulated values as computed before for the same geometry, grid and constants
        (from the set-up cache); they are taken as they are."""
        self.geometry = geometry
        self.de0, self.step = -de_max, step
        self.de = np.arange(-de_max, de_max + step / 2, step)
        m = int(round(roll_max / roll_step))
        if m < 1:
            raise ValueError(f"contact table: roll range ±{roll_max} rad holds no step of {roll_step} rad")
        self.roll = roll_step * np.arange(-m, m + 1)                  # holds θ = 0 exactly
        self.roll0, self.roll_step = float(self.roll[0]), roll_step
        self.names = tuple(ContactPoints.__dataclass_fields__)
        self.n_geo = len(self.names)
        self._gap_arm = self.names.index("gap"), self.names.index("arm"), self.names.index("delta")
        self.has_constants = constants is not None
        if stack is None:
            rolled = geometry.search_rolled(self.de, self.roll)             # (n_roll) × (n_de, zone)
            pts = ContactPoints(*(np.concatenate([getattr(p, k) for p in rolled]) for k in self.names))
            arrays = [getattr(pts, k) for k in self.names]
            if constants is not None:
                cc = constants(pts)
                arrays += [getattr(cc, k) for k in ContactConstants.__dataclass_fields__]
            stack = np.stack(arrays, axis=1)                                 # (n_roll · n_de, field, zone)
        n_field = self.n_geo + (len(ContactConstants.__dataclass_fields__) if self.has_constants else 0)
        stack = np.asarray(stack, float).reshape(self.roll.size, self.de.size, n_field, -1)
        self.stack = np.ascontiguousarray(stack)
        self.fields = {k: self.stack[m, :, j] for j, k in enumerate(self.names)}   # at zero roll
        self.n = self.de.size

    def lookup(self, de: np.ndarray, roll: np.ndarray | None = None):
        """ContactPoints (and ContactConstants, or None) at the displacements de (n,) [m] and the wheels'
        rolls (n,) [rad, side frame as in the search; default 0]."""
        de = np.asarray(de, float).ravel()
        roll = np.zeros(de.size) if roll is None else np.asarray(roll, float).ravel()
        v = _interpolate_table(self.stack, self.de0, self.step, self.roll0, self.roll_step, de, roll, *self._gap_arm)
        pts = ContactPoints(*v[:self.n_geo])
        cc = ContactConstants(*v[self.n_geo:]) if self.has_constants else None
        return pts, cc

    def flange_contact_shift(self) -> float:
        """Smallest outward shift |de| [m] at which the flange zone becomes the closest contact (no roll)."""
        gap = self.fields["gap"]
        outward = self.de <= 0
        jump = outward & (gap[:, 1:].min(axis=1) < gap[:, 0])
        return float(-self.de[jump].max()) if jump.any() else float("inf")


@kernel
def _row_weights(closed0, closed1, w, step, delta0, delta1):
    """Weights of a table row's two de corners at weight w between them, and the gap's change [m] that
    goes with them: linear where both have a contact or neither (no change), else all on the one that has,
    its gap carried to the point along the contact's slope tan δ."""
    if closed0 and not closed1:
        return 1.0, 0.0, w * step * math.tan(delta0)
    if closed1 and not closed0:
        return 0.0, 1.0, (w - 1.0) * step * math.tan(delta1)
    return 1.0 - w, w, 0.0


@kernel
def _interpolate_table(stack, de0, step, roll0, roll_step, de, roll, gap_field, arm_field, delta_field):
    """Bilinear interpolation of the table stack (n_roll, n_de, field, zone) at (de, roll) (m,), clamped
    to the table, the gap extended by arm × (roll beyond the range); per zone over the corners where the
    zone has a contact (weights renormalised), over all four where it has none; returns (field, m, zone)
    so that each field is a contiguous (m, zone) array.

    Where a row has a contact at one de corner only (the zone's local minimum appears or vanishes within
    the cell), the fields are the closed corner's, but its gap is carried to de along the contact's slope,
    ∂gap/∂de = tan δ: held constant, the gap of a flange face appearing 0.05 mm away came out up to 0.1 mm
    too deep, and a Hertz contact there pressed with a penetration it did not have."""
    n_r, n, n_field, n_zone = stack.shape
    out = np.empty((n_field, de.size, n_zone))
    for k in range(de.size):
        u = (de[k] - de0) / step
        i = min(max(int(u), 0), n - 2) if u > 0.0 else 0
        w = min(max(u - i, 0.0), 1.0)
        r = (roll[k] - roll0) / roll_step
        j = min(max(int(r), 0), n_r - 2) if r > 0.0 else 0
        v = min(max(r - j, 0.0), 1.0)
        beyond = roll[k] - (roll0 + (j + v) * roll_step)
        for z in range(n_zone):
            # along de within each roll row, over the corners where this zone has a contact (weights
            # renormalised): an open corner's 1 m "gap" mixed into a real one made gaps of centimetres and,
            # a step later, penetrations of 0.1–1 mm. Across roll: both rows, or the one row with a contact,
            # its gap carried to the roll by the gap's roll derivative, the arm (≈ 0.75 mm per mrad)
            lo_c0 = stack[j, i, gap_field, z] < 0.5 * OFF_RAIL_GAP
            lo_c1 = stack[j, i + 1, gap_field, z] < 0.5 * OFF_RAIL_GAP
            hi_c0 = stack[j + 1, i, gap_field, z] < 0.5 * OFF_RAIL_GAP
            hi_c1 = stack[j + 1, i + 1, gap_field, z] < 0.5 * OFF_RAIL_GAP
            lo_w0, lo_w1, lo_dg = _row_weights(lo_c0, lo_c1, w, step, stack[j, i, delta_field, z],
                                               stack[j, i + 1, delta_field, z])
            hi_w0, hi_w1, hi_dg = _row_weights(hi_c0, hi_c1, w, step, stack[j + 1, i, delta_field, z],
                                               stack[j + 1, i + 1, delta_field, z])
            lo_open, hi_open = not (lo_c0 or lo_c1), not (hi_c0 or hi_c1)
            v_lo, v_hi, shift = 1.0 - v, v, 0.0
            if lo_open and not hi_open:
                v_lo, v_hi, shift = 0.0, 1.0, (v - 1.0) * roll_step
            elif hi_open and not lo_open:
                v_lo, v_hi, shift = 1.0, 0.0, v * roll_step
            for f in range(n_field):
                lo = stack[j, i, f, z] * lo_w0 + stack[j, i + 1, f, z] * lo_w1
                hi = stack[j + 1, i, f, z] * hi_w0 + stack[j + 1, i + 1, f, z] * hi_w1
                out[f, k, z] = lo * v_lo + hi * v_hi
            out[gap_field, k, z] += lo_dg * v_lo + hi_dg * v_hi + out[arm_field, k, z] * shift
        for z in range(n_zone):
            out[gap_field, k, z] += out[arm_field, k, z] * beyond
    return out


@kernel
def trace_line(gap, delta, radius, roll, yaw):
    """Where a yawed wheel touches, from the contact of the unyawed one (a contact table's entry): per
    wheel and zone (n, N_ZONES), the contact's lead x_c ahead of the axle and the gap — the search's trace line
    (module docstring) at the contact point alone. ``roll``, ``yaw`` (n,): the wheel's roll and its yaw
    relative to the rail in the side frame [rad]; ``delta``, ``radius``, ``gap``: the unyawed contact's.

    The wheel profile's slope there is tan δ − φ (the contact angle is the rolled wheel's slope); the
    contact sits at θ around the axle with tan θ = −(tan δ − φ) sin ψ, so x_c = r sin θ, and its gap
    falls by r (1 − cos θ) (the point rises by that, and the yaw's lateral shift of it, ψ x_c, moves it
    down the slope by twice as much). Against the search (which re-minimises over the whole trace line)
    on S1002/UIC60, |ψ| ≤ 5 mrad: x_c within 0.2–0.4 % (median), 5.5 % at worst (the search's 0.1 mm grid),
    the gap's fall within 2.4 µm of 43 µm on the flange (tests/test_contact_geometry.py). Returns
    (x_lead, gap), new arrays (n, N_ZONES)."""
    n, n_z = gap.shape
    x_lead, gap_yawed = np.empty((n, n_z)), np.empty((n, n_z))
    for a in range(n):
        sp = math.sin(yaw[a])
        for z in range(n_z):
            t = (math.tan(delta[a, z]) - roll[a]) * sp
            c = 1.0 / math.sqrt(1.0 + t * t)
            x_lead[a, z] = -radius[a, z] * t * c
            gap_yawed[a, z] = gap[a, z] if gap[a, z] >= OFF_RAIL_GAP else gap[a, z] - radius[a, z] * (1.0 - c)
    return x_lead, gap_yawed


@kernel
def _wheel_rail_gaps(de, phi, psi, rail_perturbation, uniform, amplitude, perturbed, ew, zw, dzw, R0, b0, er0, step,
                     zr, dzr, gap_ref):
    """Vertical gap between every wheel-profile point and the rail below it, for n wheels (n, m).

    Wheel point j (lateral ew, height zw, slope dzw; radius R0 + zw) of a wheel shifted by de, rolled by
    φ and yawed by ψ: in yaw the point of the wheel's circle nearest the rail lies on the trace line,
    at the angle θ = −atan(dzw sin ψ) ahead of the axle, which moves it laterally by sin ψ R sin θ and
    raises it by R (1 − cos θ); roll lowers it by (b0 − ew) φ. The rail surface is the profile zr (depth,
    grid er0 + k step, slopes dzr; cubic Hermite between grid points, so that the surface is smooth and
    a minimum does not snap to the grid points, as it would to the kinks of a linear one) less, when ``perturbed``, the perturbation uniform[a] + amplitude[a] · p(s) with p
    the row a of rail_perturbation, or its only row (shape across the head). Points beyond the rail
    get OFF_RAIL_GAP. Returns (gap, e_tape, sin θ), e_tape the lateral position in the tape frame.
    """
    n, m, n_rail = de.size, ew.size, zr.size
    gap, e_tape, sin_theta = np.empty((n, m)), np.empty((n, m)), np.empty((n, m))
    for a in range(n):
        row = a if rail_perturbation.shape[0] == n else 0
        sp = math.sin(psi[a])
        for j in range(m):
            radius = R0 + zw[j]
            t = dzw[j] * sp                      # tan θ = −dzw sin ψ: sin θ = −t / √(1 + t²), cos θ = 1 / √(1 + t²)
            c = 1.0 / math.sqrt(1.0 + t * t)
            st = -t * c
            et = ew[j] + de[a] - R0 * phi[a] + sp * radius * st
            depth_w = zw[j] - (b0 - ew[j]) * phi[a] - radius * (1.0 - c)
            u = (et - er0) / step
            if u < 0.0 or u > n_rail - 1:
                g = OFF_RAIL_GAP
            else:
                i = min(int(u), n_rail - 2)
                w = min(max(u - i, 0.0), 1.0)
                w2 = w * w
                depth_r = ((1.0 + 2.0 * w) * (1.0 - w) ** 2 * zr[i] + w2 * (3.0 - 2.0 * w) * zr[i + 1]
                           + step * (w * (1.0 - w) ** 2 * dzr[i] - w2 * (1.0 - w) * dzr[i + 1]))
                if perturbed:
                    depth_r -= uniform[a] + amplitude[a] * (rail_perturbation[row, i] * (1.0 - w)
                                                            + rail_perturbation[row, i + 1] * w)
                g = depth_r - depth_w - gap_ref
            gap[a, j], e_tape[a, j], sin_theta[a, j] = g, et, st
    return gap, e_tape, sin_theta


@kernel
def _tilt(gap, theta, lever, out):
    """out = gap + θ · lever per profile point (n, m), points beyond the rail (OFF_RAIL_GAP) left off it."""
    n, m = gap.shape
    for a in range(n):
        for j in range(m):
            g = gap[a, j]
            out[a, j] = g if g == OFF_RAIL_GAP else g + theta * lever[j]
    return out


@kernel
def _interp_uniform(x, x0, step, f):
    """f on the uniform grid x0 + k step at x, linear, clamped to the ends (np.interp on that grid)."""
    u = (x - x0) / step
    n = f.size
    if not u > 0.0:
        return f[0]
    if u >= n - 1:
        return f[n - 1]
    i = int(u)
    w = u - i
    return f[i] * (1.0 - w) + f[i + 1] * w


@kernel
def _zone_minima(gap, e_tape, sin_theta, perturbed, zone_first, ew, zw, dzw, kw, dzr, kr, step, er0, rail_shift,
                 b0, R0):
    """Contact points of n wheels (fields of ContactPoints, each (n, N_ZONES)) from the gaps (n, m).

    Per zone (wheel points zone_first[z] … zone_first[z + 1] − 1: tread, flange root, flange face), the
    minimum gap point k is refined by the parabola through k − 1, k, k + 1 (fraction of a grid step,
    |frac| ≤ 1/2). The contact angle is the slope of the wheel profile there on a perturbed rail (the
    contact must match it), of the rail profile on the unperturbed one (smoother). A zone whose minimum
    lies on a split with a neighbouring zone takes its lowest interior local minimum instead (a contact of
    its own: multi-point contact); without one it has no contact of its own — unless the neighbour's
    minimum lies on the same split too (the gap's minimum is the split point itself): then the one of the
    two with the smaller gap keeps it. A zone without a contact is open (OFF_RAIL_GAP); so is a zone of
    fewer than three points (a profile without that part), with the geometry of its last point.
    """
    n, m = gap.shape
    n_zone = zone_first.size - 1
    out = np.empty((9, n, n_zone))     # gap, e_wheel, s_rail, delta, radius, kappa_w, kappa_r, x_lead, arm
    n_rail = dzr.size
    for a in range(n):
        at_lo = np.zeros(n_zone, np.bool_)        # the zone's minimum is its first point, shared with z − 1
        at_hi = np.zeros(n_zone, np.bool_)        # … its last point, shared with z + 1
        empty = np.zeros(n_zone, np.bool_)
        for z in range(n_zone):
            k0, k1 = zone_first[z], zone_first[z + 1] - 1
            if k1 - k0 < 2:
                empty[z] = True
                k = min(max(k1, 1), m - 2)
                frac = 0.0
                out[0, a, z] = OFF_RAIL_GAP
            else:
                kmin = k0
                for k in range(k0 + 1, k1 + 1):
                    if gap[a, k] < gap[a, kmin]:
                        kmin = k
                lo, hi = z > 0 and kmin == k0, z < n_zone - 1 and kmin == k1
                if lo or hi:
                    # the zone's lowest point is where it borders a neighbour (whose contact that is); a
                    # local minimum inside the zone is a contact of its own all the same (multi-point)
                    kloc = -1
                    for k in range(k0 + 1, k1):
                        if gap[a, k] < gap[a, k - 1] and gap[a, k] <= gap[a, k + 1] and (
                                kloc < 0 or gap[a, k] < gap[a, kloc]):
                            kloc = k
                    if kloc >= 0:
                        kmin, lo, hi = kloc, False, False
                at_lo[z], at_hi[z] = lo, hi
                k = min(max(kmin, k0 + 1), k1 - 1)
                g0, gm, gp = gap[a, k - 1], gap[a, k], gap[a, k + 1]
                curv = gp - 2.0 * gm + g0
                frac = min(max(0.5 * (g0 - gp) / curv, -0.5), 0.5) if curv > 0.0 else 0.0
                out[0, a, z] = gm - 0.25 * (g0 - gp) * frac if curv > 0.0 else gm
            e_w = ew[k] + frac * step
            et = e_tape[a, k] + frac * (e_tape[a, k + 1] - e_tape[a, k - 1]) * 0.5
            ir = min(max((et - er0) / step, 0.0), n_rail - 1.0)
            slope = _interp_uniform(e_w, ew[0], step, dzw) if perturbed else _interp_uniform(ir, 0.0, 1.0, dzr)
            out[1, a, z] = e_w
            out[2, a, z] = et - rail_shift
            out[3, a, z] = math.atan(slope)
            out[4, a, z] = R0 + _interp_uniform(e_w, ew[0], step, zw)
            out[5, a, z] = _interp_uniform(e_w, ew[0], step, kw)
            out[6, a, z] = _interp_uniform(ir, 0.0, 1.0, kr)
            out[7, a, z] = (R0 + zw[k]) * sin_theta[a, k]
            out[8, a, z] = b0 - e_w
        for z in range(n_zone):
            if empty[z]:
                continue
            # a minimum on a split: the zone keeps it only if its neighbour's minimum is the same split point
            # and its gap is the smaller (the tread wins a tie)
            keep = False
            if at_hi[z] and at_lo[z + 1] and not empty[z + 1]:
                keep = out[0, a, z] <= out[0, a, z + 1]
            if at_lo[z] and at_hi[z - 1] and not empty[z - 1]:
                keep = out[0, a, z] < out[0, a, z - 1]
            if (at_lo[z] or at_hi[z]) and not keep:
                out[0, a, z] = OFF_RAIL_GAP
    return out
