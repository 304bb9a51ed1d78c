"""Wheel–rail interface shared by both coupling strategies: kinematics, creepages, force resolution.

The eight wheels are ordered ws1.L, ws1.R, ws2.L, … ws4.R. Each wheel has N_ZONES contact zones
(tread, flange root, flange face) from :mod:`contact_geometry`; arrays below are (8, N_ZONES).

Contact frame per zone (right-handed): x forward; t the tangent of the rail profile pointing towards
the track centre and down the slope, ``t = (0, σ cos δ, sin δ)``; ``n_K = x × t``; the outward normal
of the rail towards the wheel is ``n = (0, σ sin δ, -cos δ)`` (σ = +1 left, -1 right, so that
``e = σ y`` points to the track centre). Creepages (Kalker): relative velocity of the wheel's contact
point over the rail's, including rail vibration and irregularity rates, divided by V:
``ξ = v_rel·x / V``, ``η = v_rel·t / V``, spin ``φ = ω_rel·n_K / V``.
Forces on the wheel: ``N n + F_ξ x + F_η t``, moment ``M_s n_K``; the rail receives the opposite.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .compiled import float_arrays, kernel
from .creep import LAW_CODES, KalkerCoefficients, creep_forces_contacts, lateral_creep_implicit

N_WHEELS = 8
WHEELSET_OF_WHEEL = np.repeat(np.arange(4), 2)
Y_SIDE = np.tile([-1.0, 1.0], 4)           # track-frame side of each wheel (left = -y)
SIGMA = -Y_SIDE                             # e = σ y points to the track centre
IS_LEFT = Y_SIDE < 0
WHEEL_NAMES = [f"ws{j}.{s}" for j in range(1, 5) for s in ("L", "R")]
V_MIN = 5.0   # m/s, the default creepage reference speed floor (scenario key creep_speed_floor): creepages
#                are undefined at standstill, and a floor keeps the creep "damping" (f11 r² / V on the spin,
#                84 kg m²) explicit-stable at 1e-4 s


@dataclass
class CreepModel:
    law: str
    friction: float
    shear_modulus: float
    youngs_modulus: float
    poisson: float
    speed: float

    def __post_init__(self):
        self.coeffs = KalkerCoefficients(self.poisson)

    def forces(self, xi, eta, spin, N, a, b, coeffs):
        """(Fξ, Fη, Ms) on the wheel for every contact, zero where N = 0 (``coeffs``: Kalker's C11, C22,
        C23, C33 of the contacts)."""
        arrays = float_arrays(xi, eta, spin, a, b, N, *coeffs)
        shape = arrays[0].shape
        out = creep_forces_contacts(LAW_CODES[self.law], *(v.ravel() for v in arrays[:6]),
                                    *(v.ravel() for v in arrays[6:]), self.shear_modulus, self.friction,
                                    self.FASTSIM_CELLS, self.FASTSIM_CELLS)
        return tuple(v.reshape(shape) for v in out)

    FASTSIM_CELLS = 16          # FASTSIM's strips and cells per strip in the dynamic models

    def lateral_implicit(self, xi, spin, N, a, b, coeffs, eta0, mobility, newton_iterations=3,
                         bracket_iterations=12, mobility_cross=None):
        """Creep forces with the lateral creepage implicit: Fη = law(η0 + m Fη) per contact.

        ``m`` [1/N] (``mobility``) is the lateral creepage that a unit creep force induces through the
        rail's response within the step. A compiled solve per contact (:func:`creep.lateral_creep_implicit`):
        Newton for Kalker/SHE, the bracketing Illinois iteration for FASTSIM (no derivative); with
        ``mobility_cross`` (n_w, n_z, n_z) for arrays (n_w, n_z), a wheel's loaded zones solved together. Returns
        (Fξ, Fη, Ms, η).
        """
        C11, C22, C23, C33 = coeffs
        fastsim_law = self.law.startswith("fastsim")
        return lateral_creep_implicit(LAW_CODES[self.law], xi, spin, N, a, b, C11, C22, C23, C33, self.shear_modulus,
                                      self.friction, self.FASTSIM_CELLS, eta0, mobility,
                                      0 if fastsim_law else newton_iterations, bracket_iterations,
                                      np.zeros((0, 0, 0)) if mobility_cross is None else mobility_cross)


@dataclass
class WheelKinematics:
    """Per wheel (8,): wheelset motion mapped to each wheel, rail motion under it, speed."""
    y: np.ndarray; yd: np.ndarray        # wheelset lateral, m, m/s
    z: np.ndarray; zd: np.ndarray        # wheelset vertical centre (down +, absolute from rail contact ref)
    roll: np.ndarray; rolld: np.ndarray
    spind: np.ndarray                    # spin perturbation rate, rad/s
    yaw: np.ndarray; yawd: np.ndarray
    rail_w: np.ndarray; rail_wd: np.ndarray    # rail centre-line vertical, m (down +)
    rail_v: np.ndarray; rail_vd: np.ndarray    # rail lateral, m
    rail_phi: np.ndarray; rail_phid: np.ndarray
    speed: float
    frame_yaw_rate: np.ndarray | None = None   # V κ of the track-following frame at each wheel, rad/s (curving)


@dataclass
class ContactForces:
    """Per wheel and zone (8, N_ZONES) unless noted; forces on the wheel in track axes, N."""
    N: np.ndarray; Fxi: np.ndarray; Feta: np.ndarray; Ms: np.ndarray
    fx: np.ndarray; fy: np.ndarray; fz: np.ndarray
    xi: np.ndarray; eta: np.ndarray; spin: np.ndarray
    a: np.ndarray; b: np.ndarray
    penetration: np.ndarray


@kernel
def contact_point_jacobian(radius, arm_signed, x_lead, roll, yaw):
    """The contact kinematics every part of the model shares (creepages, interface rows, generalised
    forces): per wheel and zone, the track-frame velocity of the wheel's *material* point at the contact
    per unit rate of its wheelset's [ẏ, ż, φ̇, β̇, ψ̇] — J (n_w, n_z, 3, 5) — and the wheel's angular
    velocity per unit rate, Jω (n_w, 3, 5) [m/s and rad/s per unit rate].

    The wheelset is rotated by R = R_z(ψ) R_x(φ) (yaw, then roll about the yawed x axis; roll, yaw (n_w,)
    of each wheel's wheelset, rad). The contact point sits on the wheel at p = (x_c, y_c, √(r² − x_c²)) in
    the wheelset's axes: x_c ahead of the axle on the trace line (``x_lead``), y_c along the axle
    (``arm_signed``), on the circle of rolling radius r (``radius``); in the track frame r_c = R p.
    Unit rates: ẏ → ŷ, ż → ẑ, φ̇ → e_φ × r_c with e_φ = R_z x̂, β̇ (spin about the axle) → e_β × r_c with
    e_β = R ŷ, ψ̇ → ẑ × r_c (rigid-body velocity v = v_centre + ω × r_c; Shabana, Zaazaa & Sugiyama,
    Railroad Vehicle Dynamics, 2008, §3). The rolling spin is the β rate −V/R0 itself: its e_β × r_c
    carries the spin term −Ω x_c normal to the axle at a yawed contact.
    """
    n_w, n_z = radius.shape
    J = np.zeros((n_w, n_z, 3, 5))
    J_omega = np.zeros((n_w, 3, 5))
    for w in range(n_w):
        cp, sp = math.cos(yaw[w]), math.sin(yaw[w])
        cr, sr = math.cos(roll[w]), math.sin(roll[w])
        # R = R_z(ψ) R_x(φ) = [[cψ, −sψ cφ, sψ sφ], [sψ, cψ cφ, −cψ sφ], [0, sφ, cφ]]
        e_phi = (cp, sp, 0.0)
        e_beta = (-sp * cr, cp * cr, sr)
        for i in range(3):
            J_omega[w, i, 2], J_omega[w, i, 3] = e_phi[i], e_beta[i]
        J_omega[w, 2, 4] = 1.0
        for z in range(n_z):
            r, xc, yc = radius[w, z], x_lead[w, z], arm_signed[w, z]
            zc = math.sqrt(max(r * r - xc * xc, 0.0))
            rx = cp * xc - sp * cr * yc + sp * sr * zc
            ry = sp * xc + cp * cr * yc - cp * sr * zc
            rz = sr * yc + cr * zc
            J[w, z, 1, 0] = 1.0
            J[w, z, 2, 1] = 1.0
            # e × r_c for e_φ (col 2), e_β (col 3), ẑ (col 4)
            J[w, z, 0, 2], J[w, z, 1, 2], J[w, z, 2, 2] = sp * rz, -cp * rz, cp * ry - sp * rx
            J[w, z, 0, 3] = e_beta[1] * rz - e_beta[2] * ry
            J[w, z, 1, 3] = e_beta[2] * rx - e_beta[0] * rz
            J[w, z, 2, 3] = e_beta[0] * ry - e_beta[1] * rx
            J[w, z, 0, 4], J[w, z, 1, 4] = -ry, rx
    return J, J_omega


def creepages(kin: WheelKinematics, jacobian, delta, R0: float, dy, head_height: float,
              irr_r_x, irr_r_rate, speed_floor: float = V_MIN):
    """Kalker creepages (ξ, η, spin) per wheel and zone (geometry arrays (8, N_ZONES)).

    ``jacobian``: (J, Jω) of :func:`contact_point_jacobian` at the contacts; ``dy``: the contact's offset
    from the rail centre line [m] (the rail's torsion moves the contact point on the head vertically by
    Δy φ̇ and, at the head height h, laterally by h φ̇). The vertical irregularity's rate at the contact,
    V ∂r/∂x + an input rate [m/s] per wheel (8,), is taken off the vertical velocity: the contact frame
    here ignores the head's longitudinal slope, and on the sloped head that part of the wheel's velocity
    is normal to it, no slip. A lateral (alignment, gauge) irregularity has no such term: the rail's
    material under it is at rest, so the slip is the wheel's velocity itself; its plan angle ∂y/∂x enters
    the geometry instead, as the yaw relative to the rail that places the contact on the trace line
    (contact_geometry.trace_line). The wheel spins at β̇ − V/R0 about its
    axle. The velocities are divided by the reference speed max(V, ``speed_floor``) [m/s]: V itself at
    V ≥ speed_floor; below it the creepages are regularised (smaller than the kinematic ones by V/floor),
    the price of a creep law that is undefined at standstill (the Simulator warns when a run is there).
    """
    J, J_omega = jacobian
    frame = kin.frame_yaw_rate if kin.frame_yaw_rate is not None else np.zeros_like(kin.y)
    return _creepages(kin.speed, max(kin.speed, speed_floor), R0, kin.y, kin.yd, kin.zd, kin.rolld, kin.spind, kin.yawd,
                      frame, J, J_omega, delta, dy, head_height, kin.rail_vd, kin.rail_wd, kin.rail_phid, irr_r_x,
                      irr_r_rate)


@kernel
def _creepages(speed, V, R0, y, yd, zd, rolld, spind, yawd, frame_yaw_rate, J, J_omega, delta, dy, head_height,
               rail_vd, rail_wd, rail_phid, irr_r_x, irr_r_rate):
    n_w, n_z = delta.shape
    xi, eta, spin = np.empty((n_w, n_z)), np.empty((n_w, n_z)), np.empty((n_w, n_z))
    rates = np.empty(5)
    for w in range(n_w):
        sig = SIGMA[w]
        rates[0], rates[1], rates[2] = yd[w], zd[w], rolld[w]
        # the wheel's spin about its axle; its yaw rate includes the track-following frame's V κ (curving)
        rates[3], rates[4] = -speed / R0 + spind[w], yawd[w] + frame_yaw_rate[w]
        om_y, om_z = 0.0, 0.0
        for k in range(5):
            om_y += J_omega[w, 1, k] * rates[k]
            om_z += J_omega[w, 2, k] * rates[k]
        rail_head_vd = rail_vd[w] + head_height * rail_phid[w]
        for z in range(n_z):
            sd, cd = math.sin(delta[w, z]), math.cos(delta[w, z])
            # velocity of the wheel's material point at the contact relative to the rail's (track frame)
            # the frame origin moves at V; the wheelset centre, y to its side, at V − V κ y (frame turning)
            v_x, v_y, v_z = speed - frame_yaw_rate[w] * y[w], 0.0, 0.0
            for k in range(5):
                v_x += J[w, z, 0, k] * rates[k]
                v_y += J[w, z, 1, k] * rates[k]
                v_z += J[w, z, 2, k] * rates[k]
            v_y -= rail_head_vd                  # the rail's material: its vibration, not its alignment
            v_z -= rail_wd[w] + dy[w, z] * rail_phid[w] - (speed * irr_r_x[w] + irr_r_rate[w])
            xi[w, z] = v_x / V
            eta[w, z] = (v_y * sig * cd + v_z * sd) / V
            # n_K = x × t = (0, −sin δ, σ cos δ); the rail's rotation neglected
            spin[w, z] = (-om_y * sd + om_z * sig * cd) / V
    return xi, eta, spin


@kernel
def rail_point_row(cy, cz, Nw, Nv, Nphi, dy, head_height):
    """Velocity of the rail's contact point along the direction (0, cy, cz) per unit velocity of one rail
    element DOF: head lateral v + h φ, contact vertical w + Δy φ, from that DOF's shape functions."""
    return cy * (Nv + head_height * Nphi) + cz * (Nw + dy * Nphi)


@kernel
def resolve_forces(N, Fxi, Feta, Ms, delta):
    """Track-frame forces (fx, fy, fz) on the wheel from normal force and creep forces (arrays (8, N_ZONES)):
    N n + Fξ x + Fη t with n = (0, σ sin δ, −cos δ), t = (0, σ cos δ, sin δ)."""
    n_w, n_z = N.shape
    fx, fy, fz = np.empty((n_w, n_z)), np.empty((n_w, n_z)), np.empty((n_w, n_z))
    for w in range(n_w):
        for z in range(n_z):
            s, c = math.sin(delta[w, z]), math.cos(delta[w, z])
            fx[w, z] = Fxi[w, z]
            fy[w, z] = SIGMA[w] * (N[w, z] * s + Feta[w, z] * c)
            fz[w, z] = -N[w, z] * c + Feta[w, z] * s
    return fx, fy, fz


def wheelset_generalised_forces(f: ContactForces, jacobian, delta):
    """Generalised forces on each wheelset [y, z, roll, spin, yaw], shape (4, 5): the virtual power of the
    contact forces f and the spin moments M_s n_K through the contact kinematics (J, Jω) of
    :func:`contact_point_jacobian` — Jᵀ f + Jωᵀ M_s n_K, the transpose of what the creepages use."""
    J, J_omega = jacobian
    return _wheelset_generalised_forces(f.fx, f.fy, f.fz, f.Ms, J, J_omega, delta)


@kernel
def _wheelset_generalised_forces(fx, fy, fz, Ms, J, J_omega, delta):
    gen = np.zeros((fx.shape[0] // 2, 5))
    for w in range(fx.shape[0]):
        ws = w // 2
        for z in range(fx.shape[1]):
            m_y, m_z = -Ms[w, z] * math.sin(delta[w, z]), Ms[w, z] * SIGMA[w] * math.cos(delta[w, z])
            for k in range(5):
                gen[ws, k] += (J[w, z, 0, k] * fx[w, z] + J[w, z, 1, k] * fy[w, z] + J[w, z, 2, k] * fz[w, z]
                               + J_omega[w, 1, k] * m_y + J_omega[w, 2, k] * m_z)
    return gen


# the rows of _wheel_outputs, in its order
WHEEL_OUTPUT_KEYS = ("Q", "Y", "YQ", "dQQ", "s_rail", "delta", "jump", "e_wheel", "N", "radius", "xi", "eta",
                     "spin", "Fx", "Fy", "two_point", "penetration", "a_irr", "Q2", "delta2", "s_rail2")


def wheel_outputs(f: ContactForces, geo, static_load: float, a_irr):
    """Q, Y, Y/Q, ΔQ/Q, s_rail, δ, jump, …, a_irr, and the second contact's Q2, δ2, s_rail2 per wheel: rows
    (21, 8) in the order of WHEEL_OUTPUT_KEYS; and H per wheelset (4,)."""
    return _wheel_outputs(f.N, f.fy, f.fz, f.Fxi, f.Feta, f.xi, f.eta, f.spin, f.penetration, geo.s_rail,
                          geo.e_wheel, geo.delta, geo.radius, static_load, a_irr)


@kernel
def table_wheel_outputs(contact, values, output_fields, penetration, static_load, a_irr):
    """wheel_outputs of a step whose contacts came from the contact table in one compiled call: ``contact``
    (12, 8, 3) in the order of ContactForces' fields but the penetration (N, Fξ, Fη, Ms, fx, fy, fz, ξ, η, φ, a,
    b), the table ``values`` (field, 8, 3) with the fields of e_wheel, s_rail, δ and the rolling radius at
    ``output_fields``."""
    f_e, f_s, f_d, f_r = output_fields
    return _wheel_outputs(contact[0], contact[5], contact[6], contact[1], contact[2], contact[7], contact[8],
                          contact[9], penetration, values[f_s], values[f_e], values[f_d], values[f_r], static_load,
                          a_irr)


@kernel
def _wheel_outputs(N, fy, fz, Fxi, Feta, xi, eta, spin, penetration, s_rail, e_wheel, delta, radius, static_load,
                   a_irr):
    n_w, n_z = N.shape
    out = np.zeros((21, n_w))
    H = np.zeros(n_w // 2)
    for w in range(n_w):
        # the zone carrying the largest normal force, and the second largest (the second contact)
        main, other, n_loaded = 0, -1, 0
        for z in range(1, n_z):
            if N[w, z] > N[w, main]:
                main = z
        for z in range(n_z):
            if z != main and N[w, z] > 0.0 and (other < 0 or N[w, z] > N[w, other]):
                other = z
        Q, Y, Nw = 0.0, 0.0, 0.0
        pen = penetration[w, 0]
        for z in range(n_z):
            Q -= fz[w, z]
            Y += SIGMA[w] * fy[w, z]
            Nw += N[w, z]
            H[w // 2] -= fy[w, z]
            out[13, w] += Fxi[w, z]
            out[14, w] += Feta[w, z]
            pen = max(pen, penetration[w, z])
            if N[w, z] > 0.0:
                n_loaded += 1
        out[0, w], out[1, w] = Q, Y
        out[2, w] = Y / Q if Q > 1.0 else 0.0
        out[3, w] = (static_load - Q) / static_load
        out[4, w], out[5, w] = s_rail[w, main], delta[w, main]
        out[6, w] = 1.0 if Nw <= 0.0 else 0.0
        out[7, w], out[8, w], out[9, w] = e_wheel[w, main], Nw, radius[w, main]
        out[10, w], out[11, w], out[12, w] = xi[w, main], eta[w, main], spin[w, main]
        out[15, w] = 1.0 if n_loaded > 1 else 0.0
        out[16, w] = pen
        out[17, w] = a_irr[w]
        if other >= 0:                              # the second contact: its vertical force, angle, place
            out[18, w], out[19, w], out[20, w] = -fz[w, other], delta[w, other], s_rail[w, other]
    return out, H
