"""The track centre line: curvature, cant and the heading and lateral offset they integrate to.

A layout is piecewise-linear curvature κ(x) [1/m] (right-hand +) and signed cant h(x) [m] (+ raises the
left rail) along the track position x [m] (:class:`config.TrackLayoutParams`): a clothoid transition is a
linear ramp of both. Integrated exactly per piece: the heading ψ(x) = ∫κ dx [rad] (yaw of the tangent,
nose to the right +) and its integral Ψ(x) = ∫ψ dx [m], from which the centre line's lateral position in
the tangent frame at x_B follows, y_B(x) = Ψ(x) − Ψ(x_B) − ψ(x_B)(x − x_B) (+ to the right). The cant
angle of the track plane is φ_t = asin(h / s), s the distance of the rail centre lines (PHYSICS.md §11):
φ_t > 0 turns the track plane right side down, as the vehicle's roll.
"""
from __future__ import annotations

import bisect

import numpy as np

from ..config import TrackLayoutParams


class _LayoutGeometry:
    """What follows from curvature, cant and heading alone (shared by every kind of layout)."""

    rail_spacing: float

    def cant_angle(self, x):
        """φ_t = asin(h / s) [rad], right side down +."""
        return np.arcsin(self.cant(x) / self.rail_spacing)

    def cant_angle_slope(self, x):
        """dφ_t/dx [rad/m]."""
        h = self.cant(x)
        return self.cant_slope(x) / np.sqrt(self.rail_spacing ** 2 - h * h)

    def lateral_offset(self, x, x_ref):
        """Lateral position [m, right +] of the centre line at x in the tangent frame of the centre line at
        x_ref: Ψ(x) − Ψ(x_ref) − ψ(x_ref)(x − x_ref) (exact for the piecewise-linear curvature)."""
        return self.heading_integral(x) - self.heading_integral(x_ref) - self.heading(x_ref) * (x - x_ref)


class TrackLayout(_LayoutGeometry):
    """Evaluate a layout at track positions (arrays or scalars)."""

    def __init__(self, params: TrackLayoutParams | None, rail_spacing: float):
        self.rail_spacing = rail_spacing          # s [m], distance of the rail centre lines
        if params is None:
            params = TrackLayoutParams((0.0, 1.0), (0.0, 0.0), (0.0, 0.0))
        self.is_tangent = params.is_tangent
        x = np.asarray(params.x, float)
        k = np.asarray(params.curvature, float)
        h = np.asarray(params.cant, float)
        # pieces: (−∞, x1), [x1, x2), … [xn, ∞); beyond the breakpoints the end values hold. Each piece is
        # evaluated from a reference point (its left end; the first from x1) where κ, h, ψ, Ψ are kept.
        self.bounds = np.concatenate([[-np.inf], x, [np.inf]])
        self.x_ref = np.concatenate([[x[0]], x])
        self._bounds_list, self._x_ref_list = self.bounds.tolist(), self.x_ref.tolist()
        self.k = np.concatenate([[k[0]], k])
        self.h = np.concatenate([[h[0]], h])
        dx = np.diff(x)
        self.k_slope = np.concatenate([[0.0], np.diff(k) / dx, [0.0]])    # κ' per piece [1/m²]
        self.h_slope = np.concatenate([[0.0], np.diff(h) / dx, [0.0]])    # h' per piece [m/m]
        # ψ, Ψ at the reference points (0 at x1), accumulated piece by piece over [x1, xn]
        kk, ks = self.k[1:-1], self.k_slope[1:-1]
        psi = np.concatenate([[0.0, 0.0], np.cumsum(kk * dx + 0.5 * ks * dx * dx)])
        big = np.concatenate([[0.0, 0.0], np.cumsum(psi[1:-1] * dx + 0.5 * kk * dx * dx + ks * dx ** 3 / 6.0)])
        self.psi, self.big = psi, big

    def _piece(self, x):
        if isinstance(x, float):          # one position (the outputs' per step): no array calls
            i = min(max(bisect.bisect_right(self._bounds_list, x) - 1, 0), self.x_ref.size - 1)
            return i, x - self._x_ref_list[i]
        x = np.asarray(x, float)
        i = np.searchsorted(self.bounds, x, side="right") - 1
        i = np.clip(i, 0, self.x_ref.size - 1)
        return i, x - self.x_ref[i]

    def curvature(self, x):
        i, d = self._piece(x)
        return self.k[i] + self.k_slope[i] * d

    def curvature_slope(self, x):
        """dκ/dx [1/m²] (piecewise constant)."""
        return self.k_slope[self._piece(x)[0]]

    def cant(self, x):
        i, d = self._piece(x)
        return self.h[i] + self.h_slope[i] * d

    def cant_slope(self, x):
        """dh/dx [m/m] (piecewise constant)."""
        return self.h_slope[self._piece(x)[0]]

    def heading(self, x):
        """ψ(x) = ∫κ dx [rad] from the first breakpoint."""
        i, d = self._piece(x)
        return self.psi[i] + self.k[i] * d + 0.5 * self.k_slope[i] * d * d

    def heading_integral(self, x):
        """Ψ(x) = ∫ψ dx [m] from the first breakpoint."""
        i, d = self._piece(x)
        return self.big[i] + self.psi[i] * d + 0.5 * self.k[i] * d * d + self.k_slope[i] * d ** 3 / 6.0


class CombinedLayout(_LayoutGeometry):
    """The sum of two layouts (the scenario's and the one an input builds): curvature, cant and heading add."""

    def __init__(self, a: TrackLayout, b: TrackLayout):
        self.a, self.b, self.rail_spacing = a, b, a.rail_spacing
        self.is_tangent = a.is_tangent and b.is_tangent

    def curvature(self, x):
        return self.a.curvature(x) + self.b.curvature(x)

    def curvature_slope(self, x):
        return self.a.curvature_slope(x) + self.b.curvature_slope(x)

    def cant(self, x):
        return self.a.cant(x) + self.b.cant(x)

    def cant_slope(self, x):
        return self.a.cant_slope(x) + self.b.cant_slope(x)

    def heading(self, x):
        return self.a.heading(x) + self.b.heading(x)

    def heading_integral(self, x):
        return self.a.heading_integral(x) + self.b.heading_integral(x)


def sampled_layout(samples: np.ndarray, rail_spacing: float, slopes=(0.0, 0.0), ahead: float = 1e3) -> TrackLayout:
    """The layout of samples (n, 3) of (x [m], curvature [1/m], cant [m]) taken under a moving wheelset:
    linear between samples, and beyond the last one extrapolated ``ahead`` metres with ``slopes``
    (dκ/dx, dh/dx: the first-order hold of the last sample)."""
    x, k, h = samples[:, 0], samples[:, 1], samples[:, 2]
    x = np.append(x, x[-1] + ahead)
    k = np.append(k, k[-1] + slopes[0] * ahead)
    h = np.append(h, h[-1] + slopes[1] * ahead)
    return TrackLayout(TrackLayoutParams(tuple(x), tuple(k), tuple(h)), rail_spacing)
