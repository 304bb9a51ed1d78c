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
    """Saturate linear creep forces (Shen, Hedrick & Elkins, VSD 12 (1983)): scale by F'/F (she_ratio)."""
    Fx, Fy, Mz, N = float_arrays(Fx, Fy, Mz, normal_force)
    eps = _she_scale(Fx.ravel(), Fy.ravel(), N.ravel(), friction).reshape(Fx.shape)
    return Fx * eps, Fy * eps, Mz * eps


def fastsim(xi, eta, spin, a, b, normal_force, G, friction, coeffs: KalkerCoefficients,
            n_x: int = 40, n_y: int = 40, bound: str = "parabolic"):
    """Kalker's FASTSIM (VSD 11 (1982) 1–13) for every contact (arrays of one shape, or scalars);
    returns (Fx, Fy, Mz). The per-contact algorithm is :func:`fastsim_contact`."""
    if bound not in ("parabolic", "elliptic"):
        raise ValueError(f"FASTSIM traction bound must be 'parabolic' or 'elliptic', got {bound!r}")
    xi, eta, spin, a, b, N = float_arrays(*(np.atleast_1d(v) for v in (xi, eta, spin, a, b, normal_force)))
    C = coeffs(a, b)
    law = LAW_FASTSIM_ELLIPTIC if bound == "elliptic" else LAW_FASTSIM_PARABOLIC
    out = creep_forces_contacts(law, *(v.ravel() for v in (xi, eta, spin, a, b, N)), *(c.ravel() for c in C), G,
                                friction, n_x, n_y)
    return tuple(v.reshape(a.shape) for v in out)


# ---- compiled per-contact kernels (numba when installed, see compiled.py) ------------------------
@kernel
def she_ratio(u):
    """Shen–Hedrick–Elkins F'/F at u = F_linear / μN: 1 − u/3 + u²/27 below u = 3, 1/u above."""
    return 1.0 - u / 3.0 + u * u / 27.0 if u < 3.0 else 1.0 / u


@kernel
def _she_scale(Fx, Fy, normal_force, friction):
    """F'/F per contact for the linear forces (Fx, Fy); 0 where μN ≤ 0."""
    eps = np.empty(Fx.size)
    for i in range(Fx.size):
        limit = friction * normal_force[i]
        eps[i] = she_ratio(math.hypot(Fx[i], Fy[i]) / limit) if limit > 0.0 else 0.0
    return eps


@kernel
def creep_forces_contacts(law, xi, eta, spin, a, b, normal_force, C11, C22, C23, C33, G, friction, n_x, n_y):
    """(Fξ, Fη, Ms) of every contact by the creep law ``law`` (LAW_CODES); flat arrays; 0 where N ≤ 0."""
    n = xi.size
    Fx, Fy, Mz = np.zeros(n), np.zeros(n), np.zeros(n)
    for i in range(n):
        if normal_force[i] > 0.0:
            r = creep_forces_contact(law, xi[i], eta[i], spin[i], a[i], b[i], normal_force[i], C11[i], C22[i], C23[i],
                                     C33[i], G, friction, n_x, n_y)
            Fx[i], Fy[i], Mz[i] = r[0], r[1], r[2]
    return Fx, Fy, Mz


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
def fastsim_contact(xi, eta, spin, a, b, normal_force, C11, C22, C23, G, friction, n_x, n_y, elliptic):
    """Kalker's FASTSIM (VSD 11 (1982) 1–13) for one contact: (Fx, Fy, Mz) [N, N, N m].

    Strips across y (n_y, uniform), each marched from its leading edge x = a(y) to −a(y) in n_x cells.
    Flexibilities L1 = 8a/(3 C11 G), L2 = 8a/(3 C22 G), L3 = π a √(a/b)/(4 C23 G). Traction bound μ p_z,
    p_z parabolic (Kalker's original, 2N/(π a b)(1 − x²/a² − y²/b²)) or, with ``elliptic``, Hertz's
    3N/(2π a b) √(1 − x²/a² − y²/b²). Slip tractions are scaled back onto the bound. Zero for N ≤ 0.
    """
    if normal_force <= 0.0:
        return 0.0, 0.0, 0.0
    L1 = 8.0 * a / (3.0 * C11 * G)
    L2 = 8.0 * a / (3.0 * C22 * G)
    L3 = math.pi * a * math.sqrt(a / b) / (4.0 * C23 * G)
    p_scale = (3.0 / (2.0 * math.pi) if elliptic else 2.0 / math.pi) * normal_force / (a * b)
    dy = 2.0 * b / n_y
    Fx, Fy, Mz = 0.0, 0.0, 0.0
    for k in range(n_y):
        yb = (k + 0.5) / n_y * 2.0 - 1.0                       # strip centre, y/b in (−1, 1)
        y = yb * b
        ay = a * math.sqrt(1.0 - yb * yb)                      # half-length of the strip
        dx = 2.0 * ay / n_x
        px, py = 0.0, 0.0
        for j in range(n_x):
            x = ay - (j + 0.5) * dx                            # cell centre, marching rearwards
            step = dx if j else 0.5 * dx                       # leading edge → first centre: half a cell
            x_mid = x + 0.5 * step                             # midpoint rule: exact in the linear limit
            px -= step * (xi / L1 - spin * y / L3)
            py -= step * (eta / L2 + spin * x_mid / L3)
            rho = max(1.0 - (x / a) ** 2 - (y / b) ** 2, 0.0)
            limit = friction * p_scale * (math.sqrt(rho) if elliptic else rho)
            p = math.hypot(px, py)
            if p > limit:                                      # slip: back onto the traction bound
                px *= limit / p
                py *= limit / p
            dA = dx * dy
            Fx += px * dA
            Fy += py * dA
            Mz += (x * py - y * px) * dA
    return Fx, Fy, Mz


TWO_POINT_SWEEPS = 200       # block Gauss–Seidel sweeps over a multi-point wheel's zones (lateral_creep_implicit)

# creep laws of the per-contact solves
LAW_KALKER, LAW_KALKER_SHE, LAW_FASTSIM_PARABOLIC, LAW_FASTSIM_ELLIPTIC = range(4)
LAW_CODES = {"kalker-linear": LAW_KALKER, "kalker-she": LAW_KALKER_SHE, "fastsim-parabolic": LAW_FASTSIM_PARABOLIC,
             "fastsim-elliptic": LAW_FASTSIM_ELLIPTIC}


@kernel
def creep_forces_contact(law, xi, eta, spin, a, b, normal_force, C11, C22, C23, C33, G, friction, n_x, n_y):
    """(Fξ, Fη, Ms, kη) of one contact by the creep law ``law`` (LAW_CODES), FASTSIM on n_y strips of n_x
    cells; kη = −∂Fη/∂η of Kalker's law (with SHE's tangent); for FASTSIM only its linear limit (the
    implicit solve brackets FASTSIM's root instead of using Newton)."""
    if law == LAW_KALKER or law == LAW_KALKER_SHE:
        return kalker_she_contact(xi, eta, spin, a, b, normal_force, C11, C22, C23, C33, G, friction,
                                  law == LAW_KALKER_SHE)
    Fx, Fy, Mz = fastsim_contact(xi, eta, spin, a, b, normal_force, C11, C22, C23, G, friction, n_x, n_y,
                                 law == LAW_FASTSIM_ELLIPTIC)
    return Fx, Fy, Mz, G * a * b * C22


@kernel
def _lateral_root(law, x, s, N, ai, bi, c11, c22, c23, c33, G, friction, n_cells, e0, m, newton_iterations,
                  bracket_iterations):
    """The root F of F = law(e0 + m F) for one contact (see lateral_creep_implicit)."""

    def lateral(e):                            # (Fη, kη) at creepage e
        r = creep_forces_contact(law, x, e, s, ai, bi, N, c11, c22, c23, c33, G, friction, n_cells, n_cells)
        return r[1], r[3]

    bound = friction * N * (1.0 + 1e-9) + 1e-6
    F = lateral(e0)[0]
    for _ in range(newton_iterations):
        Fy, k = lateral(e0 + m * F)
        step = (F - Fy) / (1.0 + m * k)
        F -= step
        if abs(step) <= 1e-4 * bound:          # quadratic convergence: the error left is ~1e-6 of this
            return F
    tol = 1e-7 * bound + 1e-6
    lo, hi = -bound, bound
    g_lo = lo - lateral(e0 + m * lo)[0]
    g_hi = hi - lateral(e0 + m * hi)[0]
    F = hi
    for _ in range(bracket_iterations):
        den = g_hi - g_lo
        c = hi - g_hi * (hi - lo) / den if den != 0.0 else 0.5 * (lo + hi)
        g_c = c - lateral(e0 + m * c)[0]
        if g_c * g_hi > 0.0:                    # root between lo and c: Illinois halves the kept end
            g_lo *= 0.5
        else:
            lo, g_lo = hi, g_hi
        hi, g_hi = c, g_c
        F = hi
        if abs(g_hi) <= tol:
            break
    return F


@kernel
def _zone_cross_creepage(mobility_cross, Feta, Ns, w, z):
    """Σ m_zz' Fz' over the other loaded zones z' of wheel w: the lateral creepage their creep forces
    induce at zone z through the shared rail element (flat arrays Feta, Ns over (n_w, n_z))."""
    n_z = mobility_cross.shape[1]
    c = 0.0
    for o in range(n_z):
        if o != z and Ns[n_z * w + o] > 0.0:
            c += mobility_cross[w, z, o] * Feta[n_z * w + o]
    return c


@kernel
def lateral_creep_implicit(law, xi, spin, normal_force, a, b, C11, C22, C23, C33, G, friction, n_cells,
                           eta0, mobility, newton_iterations, bracket_iterations, mobility_cross):
    """Solve Fη = law(η0 + m Fη) per contact (the rail's creep damping taken implicitly).

    ``mobility`` m [1/N] maps the creep force to the lateral creepage it induces through the rail's
    response within the step. g(F) = F − law(η0 + m F) increases with F (g' = 1 + m kη ≥ 1) and changes
    sign within |F| ≤ μN. Newton from the explicit force converges in two or three steps (one for the
    linear law); near saturation (flat law, steep stick) it may not — nor FASTSIM, whose slope is only
    approximate — and then the root is bracketed in [−μN, μN] and found by the Illinois variant of
    regula falsi (Dowell & Jarratt, BIT 11 (1971) 168–174). ``law``: LAW_CODES; FASTSIM on n_cells²
    cells. Arrays of one shape over the contacts; returns (Fξ, Fη, Ms, η) at the solution.

    ``mobility_cross`` (n_w, n_z, n_z), for arrays (n_w, n_z) of a wheel's zones on one rail element (else
    an empty array): the creepage zone z' 's force induces at zone z, m_zz'. Where several zones carry load
    (multi-point contact) their equations are coupled, ηz = η0z + mzz Fz + Σ m_zz' Fz', and solved
    together: the scalar roots with the other zones' forces, in turn (block Gauss–Seidel; it converges,
    the mobility matrix being symmetric positive definite), until no force changes by more than 1e-6 μN.
    Left explicit, the coupling made the Hertz model vibrate in two-point contact at low speed
    (creepage per force ∝ 1/V).
    """
    shape = eta0.shape
    n = eta0.size
    xs, ss, Ns, As, Bs = xi.ravel(), spin.ravel(), normal_force.ravel(), a.ravel(), b.ravel()
    c11, c22, c23, c33 = C11.ravel(), C22.ravel(), C23.ravel(), C33.ravel()
    e0, m = eta0.ravel(), mobility.ravel()
    Fxi, Feta, Ms, eta = np.zeros(n), np.zeros(n), np.zeros(n), e0.copy()
    for j in range(n):
        if Ns[j] > 0.0:
            Feta[j] = _lateral_root(law, xs[j], ss[j], Ns[j], As[j], Bs[j], c11[j], c22[j], c23[j], c33[j], G,
                                    friction, n_cells, e0[j], m[j], newton_iterations, bracket_iterations)
    n_wc = mobility_cross.shape[0]
    n_z = mobility_cross.shape[1] if n_wc > 0 else 1
    coupled = n_wc > 0 and n == n_wc * n_z                                 # arrays (n_w, n_z)
    cross = np.zeros(n)                          # Σ m_zz' Fz' over the other loaded zones of the wheel
    for w in range(n_wc if coupled else 0):
        loaded, n_min = 0, np.inf
        for z in range(n_z):
            if Ns[n_z * w + z] > 0.0:
                loaded += 1
                n_min = min(n_min, Ns[n_z * w + z])
        if loaded < 2:
            continue
        tol = 1e-6 * friction * n_min + 1e-6
        for _ in range(TWO_POINT_SWEEPS):
            change = 0.0
            for z in range(n_z):
                j = n_z * w + z
                if Ns[j] <= 0.0:
                    continue
                c = _zone_cross_creepage(mobility_cross, Feta, Ns, w, z)
                cross[j] = c
                F = _lateral_root(law, xs[j], ss[j], Ns[j], As[j], Bs[j], c11[j], c22[j], c23[j], c33[j], G,
                                  friction, n_cells, e0[j] + c, m[j], newton_iterations, bracket_iterations)
                change = max(change, abs(F - Feta[j]))
                Feta[j] = F
            if change <= tol:
                break
        for z in range(n_z):
            cross[n_z * w + z] = _zone_cross_creepage(mobility_cross, Feta, Ns, w, z)
    for j in range(n):
        if Ns[j] <= 0.0:
            continue
        e = e0[j] + cross[j] + m[j] * Feta[j]
        r = creep_forces_contact(law, xs[j], e, ss[j], As[j], Bs[j], Ns[j], c11[j], c22[j], c23[j], c33[j], G,
                                 friction, n_cells, n_cells)
        Fxi[j], Ms[j], eta[j] = r[0], r[2], e
    return Fxi.reshape(shape), Feta.reshape(shape), Ms.reshape(shape), eta.reshape(shape)
