"""Tangential contact: Kalker's linear theory, Shen–Hedrick–Elkins saturation, FASTSIM.

Sign convention (Kalker): creepages are (velocity of the wheel at the contact minus that of the rail) /
V, in the contact plane: ``xi`` longitudinal, ``eta`` lateral, ``phi`` spin [1/m]. Forces are those the
rail exerts on the wheel: ``Fx = -G c^2 C11 xi``, ``Fy = -G c^2 C22 eta - G c^3 C23 phi``,
``Mz = G c^3 C23 eta - G c^4 C33 phi``, with c = sqrt(a b) and a the semi-axis in rolling direction.
"""
from __future__ import annotations

import math

import numpy as np

from .compiled import float_arrays, kernel

# Kalker (1990), Three-dimensional elastic bodies in rolling contact, Table E.3 (via PHYSICS.md §5).
# Rows: a/b = 0.1 ... 1.0, then b/a = 0.9 ... 0.1. Columns per coefficient: nu = 0, 0.25, 0.5.
_G_ROWS = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0,
                    2 - 0.9, 2 - 0.8, 2 - 0.7, 2 - 0.6, 2 - 0.5, 2 - 0.4, 2 - 0.3, 2 - 0.2, 2 - 0.1])
KALKER_NU = np.array([0.0, 0.25, 0.5])
KALKER_TABLE = {
    "C11": np.array([[2.51, 3.31, 4.85], [2.59, 3.37, 4.81], [2.68, 3.44, 4.80], [2.78, 3.53, 4.82],
                     [2.88, 3.62, 4.83], [2.98, 3.72, 4.91], [3.09, 3.81, 4.97], [3.19, 3.91, 5.05],
                     [3.29, 4.01, 5.12], [3.40, 4.12, 5.20], [3.51, 4.22, 5.30], [3.65, 4.36, 5.42],
                     [3.82, 4.54, 5.58], [4.06, 4.78, 5.80], [4.37, 5.10, 6.11], [4.84, 5.57, 6.57],
                     [5.57, 6.34, 7.34], [6.96, 7.78, 8.82], [10.7, 11.7, 12.9]]),
    "C22": np.array([[2.51, 2.52, 2.53], [2.59, 2.63, 2.66], [2.68, 2.75, 2.81], [2.78, 2.88, 2.98],
                     [2.88, 3.01, 3.14], [2.98, 3.14, 3.31], [3.09, 3.28, 3.48], [3.19, 3.41, 3.65],
                     [3.29, 3.54, 3.82], [3.40, 3.67, 3.98], [3.51, 3.81, 4.16], [3.65, 3.99, 4.39],
                     [3.82, 4.21, 4.67], [4.06, 4.50, 5.04], [4.37, 4.90, 5.56], [4.84, 5.48, 6.31],
                     [5.57, 6.40, 7.51], [6.96, 8.14, 9.79], [10.7, 12.8, 16.0]]),
    "C23": np.array([[0.334, 0.473, 0.731], [0.483, 0.603, 0.809], [0.607, 0.715, 0.889],
                     [0.720, 0.823, 0.977], [0.827, 0.929, 1.07], [0.930, 1.03, 1.18], [1.03, 1.14, 1.29],
                     [1.13, 1.25, 1.40], [1.23, 1.36, 1.51], [1.33, 1.47, 1.63], [1.44, 1.59, 1.77],
                     [1.58, 1.75, 1.94], [1.76, 1.95, 2.18], [2.01, 2.23, 2.50], [2.35, 2.62, 2.96],
                     [2.88, 3.24, 3.70], [3.79, 4.32, 5.01], [5.72, 6.63, 7.89], [12.2, 14.6, 18.0]]),
    "C33": np.array([[6.42, 8.28, 11.7], [3.46, 4.27, 5.66], [2.49, 2.96, 3.72], [2.02, 2.32, 2.77],
                     [1.74, 1.93, 2.22], [1.56, 1.68, 1.86], [1.43, 1.50, 1.60], [1.34, 1.37, 1.42],
                     [1.27, 1.27, 1.27], [1.21, 1.19, 1.16], [1.16, 1.11, 1.06], [1.10, 1.04, 0.954],
                     [1.05, 0.965, 0.852], [1.01, 0.892, 0.751], [0.958, 0.819, 0.650],
                     [0.912, 0.747, 0.549], [0.868, 0.674, 0.446], [0.828, 0.601, 0.341],
                     [0.795, 0.526, 0.228]]),
}


def _nu_weights(nu: float) -> np.ndarray:
    """Lagrange weights of the quadratic through nu = 0, 0.25, 0.5 (applied to 1/C)."""
    x = KALKER_NU
    return np.array([np.prod([(nu - x[j]) / (x[i] - x[j]) for j in range(3) if j != i]) for i in range(3)])


class KalkerCoefficients:
    """C11, C22, C23, C33 for one Poisson ratio, interpolated linearly in the ellipse shape."""

    def __init__(self, poisson: float):
        w = _nu_weights(poisson)
        # quadratic in nu on 1/C (PHYSICS.md §5); the table's nodes are reproduced exactly
        self.columns = {k: 1.0 / ((1.0 / t) @ w) for k, t in KALKER_TABLE.items()}
        self.stack = np.stack([self.columns[k] for k in ("C11", "C22", "C23", "C33")], axis=1)

    @staticmethod
    def shape_parameter(a, b):
        """a/b for a <= b, else 2 - b/a: a monotone coordinate through the table's two halves."""
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        return np.clip(np.where(a <= b, a / b, 2 - b / a), 0.1, 1.9)

    def __call__(self, a, b):
        """(C11, C22, C23, C33) arrays for semi-axes a (rolling direction), b."""
        a, b = float_arrays(a, b)
        c = _kalker_interpolate(a.ravel(), b.ravel(), self.stack)
        return tuple(v.reshape(a.shape) for v in c)


@kernel
def _kalker_interpolate(a, b, stack):
    """Kalker's coefficients (4, n) at the shape parameter a/b (a ≤ b) or 2 − b/a, clipped to
    [0.1, 1.9], linear between the table's rows 0.1 apart."""
    out = np.empty((4, a.size))
    for k in range(a.size):
        g = a[k] / b[k] if a[k] <= b[k] else 2.0 - b[k] / a[k]
        g = min(max(g, 0.1), 1.9)
        u = (g - 0.1) / 0.1
        i = min(max(int(math.floor(u + 1e-9)), 0), 17)
        w = u - i
        for j in range(4):
            out[j, k] = stack[i, j] * (1.0 - w) + stack[i + 1, j] * w
    return out


def kalker_linear(xi, eta, spin, a, b, G, coeffs: KalkerCoefficients, values=None):
    """Kalker linear creep forces (Fx, Fy, Mz) [N, N, N m]; ``values`` = coeffs(a, b) if known."""
    C11, C22, C23, C33 = coeffs(a, b) if values is None else values
    c2 = a * b
    c = np.sqrt(c2)
    Fx = -G * c2 * C11 * xi
    Fy = -G * c2 * C22 * eta - G * c2 * c * C23 * spin
    Mz = G * c2 * c * C23 * eta - G * c2 * c2 * C33 * spin
    return Fx, Fy, Mz


def shen_hedrick_elkins(Fx, Fy, Mz, normal_force, friction):
    """Saturate linear creep forces (Shen, Hedrick & Elkins, VSD 12 (1983)): scale by F'/F."""
    F = np.hypot(Fx, Fy)
    limit = friction * np.asarray(normal_force, float)
    u = np.where(limit > 0, F / np.where(limit > 0, limit, 1.0), 0.0)
    Fs = np.where(u < 3, limit * (u - u ** 2 / 3 + u ** 3 / 27), limit)
    eps = np.where(F > 0, Fs / np.where(F > 0, F, 1.0), 1.0)
    eps = np.where(limit > 0, eps, 0.0)
    return Fx * eps, Fy * eps, Mz * eps


def fastsim(xi, eta, spin, a, b, normal_force, G, friction, coeffs: KalkerCoefficients,
            n_x: int = 40, n_y: int = 40, bound: str = "parabolic"):
    """Kalker's FASTSIM (VSD 11 (1982) 1–13), vectorised over contacts; returns (Fx, Fy, Mz).

    Strips across y (n_y, uniform), each marched from its leading edge x = a(y) to -a(y) in n_x cells.
    Flexibilities L1 = 8a/(3 C11 G), L2 = 8a/(3 C22 G), L3 = pi a sqrt(a/b)/(4 C23 G). Traction bound
    ``mu p_z`` with p_z parabolic (Kalker's original, 2N/(pi a b)(1 - x²/a² - y²/b²)) or elliptic
    (Hertz, 3N/(2 pi a b) sqrt(1 - x²/a² - y²/b²)). Slip tractions are scaled back onto the bound.
    """
    xi, eta, spin, a, b, N = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, float))
                                                   for v in (xi, eta, spin, a, b, normal_force)))
    C11, C22, C23, _ = coeffs(a, b)
    L1 = 8 * a / (3 * C11 * G)
    L2 = 8 * a / (3 * C22 * G)
    L3 = np.pi * a * np.sqrt(a / b) / (4 * C23 * G)
    yb = (np.arange(n_y) + 0.5) / n_y * 2 - 1                 # strip centres, y/b in (-1, 1)
    y = yb[None, :] * b[:, None]                               # (c, n_y)
    ay = a[:, None] * np.sqrt(1 - yb[None, :] ** 2)            # half-length of each strip
    dx = 2 * ay / n_x
    dy = 2 * b[:, None] / n_y
    px = np.zeros_like(y)
    py = np.zeros_like(y)
    Fx = np.zeros(a.shape)
    Fy = np.zeros(a.shape)
    Mz = np.zeros(a.shape)
    for j in range(n_x):
        x = ay - (j + 0.5) * dx                               # cell centre, marching rearwards
        step = dx if j else 0.5 * dx                          # leading edge -> first centre: half a cell
        x_mid = x + 0.5 * step                                # midpoint rule: exact in the linear limit
        px = px - step * (xi[:, None] / L1[:, None] - spin[:, None] * y / L3[:, None])
        py = py - step * (eta[:, None] / L2[:, None] + spin[:, None] * x_mid / L3[:, None])
        rho = np.clip(1 - (x / a[:, None]) ** 2 - (y / b[:, None]) ** 2, 0, None)
        if bound == "parabolic":
            pz = 2 * N[:, None] / (np.pi * a[:, None] * b[:, None]) * rho
        else:
            pz = 3 * N[:, None] / (2 * np.pi * a[:, None] * b[:, None]) * np.sqrt(rho)
        limit = friction * pz
        p = np.hypot(px, py)
        scale = np.where(p > limit, limit / np.where(p > 0, p, 1.0), 1.0)
        px = px * scale
        py = py * scale
        dA = dx * dy
        Fx += (px * dA).sum(1)
        Fy += (py * dA).sum(1)
        Mz += ((x * py - y * px) * dA).sum(1)
    return Fx, Fy, Mz


# ---- compiled per-contact kernels (numba when installed, see compiled.py) ------------------------
@kernel
def she_ratio(u):
    """Shen–Hedrick–Elkins F'/F at u = F_linear / μN: 1 − u/3 + u²/27 below u = 3, 1/u above."""
    return 1.0 - u / 3.0 + u * u / 27.0 if u < 3.0 else 1.0 / u


@kernel
def kalker_she_contact(xi, eta, spin, a, b, normal_force, C11, C22, C23, C33, G, friction, she):
    """One contact: Kalker's linear forces, saturated by Shen–Hedrick–Elkins when ``she``.

    Returns (Fx, Fy, Mz, kη) with kη = −∂Fy/∂η at fixed ξ and spin: SHE's directional tangent (1 − u/3)²
    along the force and the secant F'/F across it (exact for the linear law: G c² C22). Zero for N ≤ 0.
    """
    if normal_force <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    c2 = a * b
    c = math.sqrt(c2)
    f22 = G * c2 * C22
    f23 = G * c2 * c * C23
    Fx = -G * c2 * C11 * xi
    Fy = -f22 * eta - f23 * spin
    Mz = f23 * eta - G * c2 * c2 * C33 * spin
    if not she:
        return Fx, Fy, Mz, f22
    F2 = Fx * Fx + Fy * Fy
    u = math.sqrt(F2) / max(friction * normal_force, 1e-12)
    sec = she_ratio(u)                              # F'/F
    tan = (1.0 - u / 3.0) ** 2 if u < 3.0 else 0.0  # dF'/dF
    cos2 = Fy * Fy / F2 if F2 > 0.0 else 1.0
    return Fx * sec, Fy * sec, Mz * sec, f22 * (tan * cos2 + sec * (1.0 - cos2))


@kernel
def lateral_creep_implicit(xi, spin, normal_force, a, b, C11, C22, C23, C33, G, friction, she,
                           eta0, mobility, newton_iterations, bracket_iterations):
    """Solve Fη = law(η0 + m Fη) per contact (the rail's creep damping taken implicitly).

    ``mobility`` m [1/N] maps the creep force to the lateral creepage it induces through the rail's
    response within the step. g(F) = F − law(η0 + m F) increases with F (g' = 1 + m kη ≥ 1) and changes
    sign within |F| ≤ μN. Newton from the explicit force converges in two or three steps (one for the
    linear law); near saturation (flat law, steep stick) it may not, and then the root is bracketed in
    [−μN, μN] and found by the Illinois variant of regula falsi (Dowell & Jarratt, BIT 11 (1971) 168–174).
    Arrays of one shape over the contacts; returns (Fξ, Fη, Ms, η) at the solution.
    """
    shape = eta0.shape
    Fxi, Feta, Ms, eta = np.zeros(shape), np.zeros(shape), np.zeros(shape), eta0.copy()
    for i in np.ndindex(shape):
        N = normal_force[i]
        if N <= 0.0:
            continue
        ai, bi, c11, c22, c23, c33 = a[i], b[i], C11[i], C22[i], C23[i], C33[i]
        x, s, e0, m = xi[i], spin[i], eta0[i], mobility[i]

        def lateral(e):                        # (Fη, kη) at creepage e
            r = kalker_she_contact(x, e, s, ai, bi, N, c11, c22, c23, c33, G, friction, she)
            return r[1], r[3]

        bound = friction * N * (1.0 + 1e-9) + 1e-6
        F = lateral(e0)[0]
        converged = False
        for _ in range(newton_iterations):
            Fy, k = lateral(e0 + m * F)
            step = (F - Fy) / (1.0 + m * k)
            F -= step
            if abs(step) <= 1e-4 * bound:      # quadratic convergence: the error left is ~1e-6 of this
                converged = True
                break
        if she and not converged:
            tol = 1e-7 * bound + 1e-6
            lo, hi = -bound, bound
            g_lo = lo - lateral(e0 + m * lo)[0]
            g_hi = hi - lateral(e0 + m * hi)[0]
            F = hi
            for _ in range(bracket_iterations):
                den = g_hi - g_lo
                c = hi - g_hi * (hi - lo) / den if den != 0.0 else 0.5 * (lo + hi)
                g_c = c - lateral(e0 + m * c)[0]
                if g_c * g_hi > 0.0:            # root between lo and c: Illinois halves the kept end
                    g_lo *= 0.5
                else:
                    lo, g_lo = hi, g_hi
                hi, g_hi = c, g_c
                F = hi
                if abs(g_hi) <= tol:
                    break
        e = e0 + m * F
        r = kalker_she_contact(x, e, s, ai, bi, N, c11, c22, c23, c33, G, friction, she)
        Fxi[i], Feta[i], Ms[i], eta[i] = r[0], F, r[2], e
    return Fxi, Feta, Ms, eta
