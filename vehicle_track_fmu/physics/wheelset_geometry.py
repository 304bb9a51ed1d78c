"""Contact geometry of a rigid wheelset on its two rails: the roll that makes both wheels touch.

For a wheelset shifted laterally by ``y`` (track frame, + to the right) and yawed by ``psi`` (+ nose to
the right) over unperturbed rails, the wheelset's roll φ (+ right side down) and its rise are those at
which both wheels touch their rails: min gap(left) = min gap(right) = the wheelset's vertical position.
Each side is searched in its own side frame (:mod:`contact_geometry`: e towards the track centre), the
left wheel at (de, φ, ψ) = (y, φ, ψ), the right one at (−y, −φ, −ψ), as the coupled model does.

These are the wheelset's kinematic "characteristic functions" every MBS tool plots (Δr(y), tan δ(y),
φ(y), the contact points): the quasi-static input of Klingel's kinematic oscillation and of the
equivalent conicity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .contact_geometry import ContactGeometry, ContactPoints

ROLL_BRACKET = 0.05     # rad, the roll is searched within ±ROLL_BRACKET
TWO_POINT_GAP = 1e-6    # m: a second zone within this gap of the closest one touches too (quasi-statically)


@dataclass
class WheelsetContact:
    """Both wheels' contacts at one (y, ψ): arrays (2, N_ZONES) are [wheel L, R] × [zone tread, flange root,
    flange face]."""
    y: float                   # lateral shift of the wheelset, + right, m
    yaw: float                 # yaw, rad
    roll: float                # the roll at which both wheels touch, + right side down, rad
    rise: float                # minimum gap of either wheel at that roll (the wheelset's lift), m
    points: ContactPoints      # per wheel and zone, in the side frame (contact_geometry's conventions)
    touching: np.ndarray       # (2, N_ZONES) bool: zones within TWO_POINT_GAP of their wheel's closest one

    @property
    def zone(self) -> np.ndarray:
        """(2,) the zone of each wheel's closest contact (0 tread, 1 flange root, 2 flange face)."""
        return np.argmin(self.points.gap, axis=1)

    def at_contact(self, field: str) -> np.ndarray:
        """(2,) a ContactPoints field at each wheel's closest contact."""
        return getattr(self.points, field)[np.arange(2), self.zone]

    @property
    def two_point(self) -> np.ndarray:
        """(2,) bool: two zones (or more) of the wheel touch."""
        return self.touching.sum(axis=1) >= 2

    @property
    def delta_r(self) -> float:
        """Rolling radius difference r_R − r_L at the closest contacts, m (> 0 for y > 0)."""
        r = self.at_contact("radius")
        return float(r[1] - r[0])


def _side_search(geometry: ContactGeometry, y: float, roll: float, yaw: float) -> ContactPoints:
    return geometry.search(np.array([y, -y]), np.array([roll, -roll]), np.array([yaw, -yaw]))


def wheelset_contact(geometry: ContactGeometry, y: float, yaw: float = 0.0) -> WheelsetContact:
    """Solve the roll of a wheelset at lateral shift y [m] and yaw [rad] so that both wheels touch.

    Roll + (right side down) lifts the left wheel's gap and lowers the right one's; the difference of
    the two minimum gaps changes sign once in ±ROLL_BRACKET, where Brent's method finds it.
    """
    def gap_difference(roll):
        g = _side_search(geometry, y, roll, yaw).gap.min(axis=1)
        return float(g[0] - g[1])

    lo, hi = gap_difference(-ROLL_BRACKET), gap_difference(ROLL_BRACKET)
    if not lo < 0.0 < hi:
        raise ValueError(f"wheelset at y = {y * 1e3:.2f} mm, yaw = {yaw * 1e3:.2f} mrad: no roll within "
                         f"±{ROLL_BRACKET} rad puts both wheels on their rails (off the profiles?)")
    roll = brentq(gap_difference, -ROLL_BRACKET, ROLL_BRACKET, xtol=1e-13, rtol=4 * np.finfo(float).eps)
    pts = _side_search(geometry, y, roll, yaw)
    closest = pts.gap.min(axis=1, keepdims=True)
    return WheelsetContact(y=float(y), yaw=float(yaw), roll=float(roll), rise=float(closest.mean()), points=pts,
                           touching=pts.gap <= closest + TWO_POINT_GAP)


CHARACTERISTIC_FIELDS = ("y", "roll", "delta_r", "rise", "tan_delta_L", "tan_delta_R", "s_rail_L", "s_rail_R",
                         "e_wheel_L", "e_wheel_R", "radius_L", "radius_R", "two_point_L", "two_point_R")


def characteristic_functions(geometry: ContactGeometry, y: np.ndarray, yaw_per_m: float = 0.0) -> np.ndarray:
    """The wheelset's characteristic functions over the lateral shifts y [m] (structured array, SI units):
    roll φ(y), Δr(y) = r_R − r_L, the rise, per wheel tan δ, the contact point on the rail (s, rail profile
    frame) and on the wheel (e, from the tape circle), the rolling radius and the two-point flag.
    ``yaw_per_m``: yaw [rad] per metre of shift (0: unyawed)."""
    out = np.zeros(len(y), dtype=[(k, float) for k in CHARACTERISTIC_FIELDS])
    for i, yi in enumerate(np.asarray(y, float)):
        c = wheelset_contact(geometry, yi, yaw_per_m * yi)
        row = (yi, c.roll, c.delta_r, c.rise, *np.tan(c.at_contact("delta")), *c.at_contact("s_rail"),
               *c.at_contact("e_wheel"), *c.at_contact("radius"), *c.two_point.astype(float))
        out[i] = row
    return out


def equivalent_conicity(y: np.ndarray, delta_r: np.ndarray, amplitudes, r0: float, e0: float) -> np.ndarray:
    """Equivalent conicity tan γe at each amplitude ŷ [m] from the Δr function (y, Δr [m], y increasing,
    spanning ±ŷ): the wavelength λ of the free kinematic oscillation of the wheelset,
    y″ = −Δr(y) / (2 e0 r0) from y = ŷ, y′ = 0 (Klingel's motion integrated with the nonlinear Δr, the
    method of EN 15302:2008+A1:2010, Annex B), then tan γe = (2π/λ)² e0 r0 — Klingel's
    λ = 2π √(r0 e0 / tan γe) solved for the cone that has the same wavelength. e0: half the distance
    between the contact points of the centred wheelset; r0: its rolling radius there."""
    y, dr = np.asarray(y, float), np.asarray(delta_r, float)
    out = np.empty(len(amplitudes))
    for k, a in enumerate(amplitudes):
        if not (y[0] <= -a and y[-1] >= a):
            raise ValueError(f"the Δr function spans {y[0] * 1e3:.1f}…{y[-1] * 1e3:.1f} mm, not ±{a * 1e3:.1f} mm")
        def rhs(x, s):
            return (s[1], -np.interp(s[0], y, dr) / (2.0 * e0 * r0))

        # upper turning points: y′ = 0 going from + to − (the start is one); λ = distance between two
        def turning(x, s):
            return s[1]
        turning.direction = -1.0
        x_guess = 2 * math.pi * math.sqrt(e0 * r0 / max(abs(np.interp(a, y, dr)) / (2 * a), 1e-4))
        sol = solve_ivp(rhs, (0.0, 6 * x_guess), [a, 0.0], events=turning, rtol=1e-10, atol=1e-13 * max(a, 1e-3),
                        max_step=x_guess / 200)
        t_ev = sol.t_events[0]
        t_ev = t_ev[t_ev > 1e-6 * x_guess]
        if t_ev.size < 2:
            raise ValueError(f"no kinematic oscillation at ŷ = {a * 1e3:.1f} mm (is Δr restoring there?)")
        wavelength = float(np.mean(np.diff(np.concatenate([[0.0], t_ev[:2]]))))
        out[k] = (2 * math.pi / wavelength) ** 2 * e0 * r0
    return out
