"""Reference model: Hertz-spring normal contact, Kalker/FASTSIM creep, Zhai's explicit scheme.

Zhai, Wang & Cai, VSD 47 (2009) 1349–1376 (the coupled model); time integration: Zhai, IJNME 39 (1996)
4199–4214 — the vehicle's 35 DOFs advance with the explicit two-step formulas

    x_{n+1} = x_n + v_n Δt + (1/2 + ψ) a_n Δt² − ψ a_{n−1} Δt²
    v_{n+1} = v_n + (1 + φ) a_n Δt − φ a_{n−1} Δt,      ψ = φ = 1/2 (0 on the first step)

and the wheel–rail forces are explicit functions of the state at t_{n+1}. The rails here are finite
elements (see :mod:`track`), whose element modes lie far above what an explicit step of 1e-4 s can
hold, so the linear track advances with the unconditionally stable Newmark rule on its constant,
factorised matrices, loaded by the same explicit wheel–rail forces: the rail positions those forces
use are the explicit Taylor predictor ``u + Δt v + Δt²/2 a`` at the contact sections. The wheel–rail
coupling — the stiff Hertz spring between wheel and rail — is therefore explicit, as in Zhai's model,
and carries its stability limit (Δt of the order of 1e-4 s); the track alone does not.

One exception keeps the creep coupling stable: the lateral creep force acts on the rail as a damper
of ``f22/V`` ≈ 1.5e5 N s/m on a rail section of a few kg, far beyond what an explicit force can damp
at 1e-4 s. The rail's share of it is taken implicitly — the damper ``c_t`` along each contact's tangent
enters the Newmark system as a rank-one update per contact, solved with Woodbury's identity and the
local columns of K_eff⁻¹ (precomputed per element type, exact to ~1e-5 beyond 4 bays) — and the
wheel receives the same, corrected creep force (Newton's third law holds exactly).
"""
from __future__ import annotations

import time

import numpy as np

from .config import Scenario
from .coupled_system import VehicleTrackSystem
from .normal_contact import hertz_force
from .track import GeneralizedAlphaTrack
from .vehicle import N_DOF
from .wheel_rail import ContactForces


class HertzCoupledModel(VehicleTrackSystem):
    """Zhai's vehicle–track coupled model, steppable one Δt at a time."""

    def __init__(self, scenario: Scenario, profile: bool = False):
        super().__init__(scenario, profile)
        self.newmark = GeneralizedAlphaTrack(self.track, self.dt)
        self.Minv = 1.0 / self.vehicle.M
        self.K, self.C = self.vehicle.K, self.vehicle.C
        self.q = np.zeros(N_DOF)
        self.qd = np.zeros(N_DOF)
        self.qdd = np.zeros(N_DOF)
        self.qdd_prev = np.zeros(N_DOF)
        n = self.track.n
        self.u, self.v, self.acc = np.zeros(n), np.zeros(n), np.zeros(n)
        self.first = True
        self._prepare_local_compliance()
        self._static_equilibrium()

    # ---------------------------------------------------------------------------------------
    def _contact(self, q, qd, u, v):
        """Everything from state to forces; returns forces, geometry and the rail load vector."""
        t0 = time.perf_counter() if self.profile else 0.0
        rail = self.rail_at_wheels(u, v)
        kin = self.wheel_kinematics(q, qd, self.z_static, rail)
        irr = self.irregularity_at_wheels()
        geo, gap, arm_signed, dy = self.contact_geometry(kin, irr)
        t1 = time.perf_counter() if self.profile else 0.0
        G = self.hertz_coefficient(geo)
        pen = np.maximum(-gap, 0.0) * np.cos(geo.delta)        # normal penetration ≈ vertical × cos δ
        N = hertz_force(pen, G)
        f = self.tangential(kin, geo, N, arm_signed, irr, dy)
        f.penetration = pen
        t2 = time.perf_counter() if self.profile else 0.0
        if self.profile:
            self.timing["contact_geometry"] += t1 - t0
            self.timing["normal_and_creep"] += t2 - t1
        return f, geo, arm_signed, dy, rail, irr

    def _static_equilibrium(self):
        """Track deflection and wheel heights at rest under the static wheel loads (fixed point)."""
        self.z_static = np.zeros(4)
        solver = self.track.static_solver()
        u = np.zeros(self.track.n)
        zero = np.zeros(self.track.n)
        for _ in range(4):
            rail = self.rail_at_wheels(u, zero)
            kin = self.wheel_kinematics(self.q, self.qd, np.zeros(4), rail)
            irr = self.irregularity_at_wheels()
            geo, gap, arm_signed, dy = self.contact_geometry(kin, irr)
            active = gap <= gap.min(axis=1, keepdims=True) + 1e-12
            cosd = np.cos(geo.delta)
            N = np.where(active, self.static_load / cosd, 0.0)
            G = self.hertz_coefficient(geo)
            pen = (N ** (2 / 3)) * G                            # normal approach at the static load
            # wheel centre height so that the active zone has exactly this approach
            z_wheel = np.where(active, gap + pen / cosd, np.inf).min(axis=1)      # per wheel
            self.z_static = 0.5 * (z_wheel[0::2] + z_wheel[1::2])
            f = ContactForces(N=N, Fxi=0 * N, Feta=0 * N, Ms=0 * N, fx=0 * N, fy=None, fz=None, xi=0 * N,
                              eta=0 * N, spin=0 * N, a=0 * N, b=0 * N, penetration=pen)
            from .wheel_rail import resolve_forces
            f.fx, f.fy, f.fz = resolve_forces(N, f.Fxi, f.Feta, f.Ms, geo.delta)
            u = solver.solve(self.rail_forces(f, rail[6], dy))
        self.u = u
        f, geo, arm_signed, dy, rail, irr = self._contact(self.q, self.qd, self.u, self.v)
        self.F0 = -self.vehicle_load(f, geo, arm_signed)      # gravity + suspension preload
        self.qdd[:] = 0.0
        self.record(f, geo, irr, self._extra(rail))

    def _extra(self, rail):
        idx, Nw, Nv, _ = rail[6]
        ai = self.acc[idx[0]]
        return {"rail_az_ws1_L": float((Nw[0] * ai).sum()), "rail_ay_ws1_L": float((Nv[0] * ai).sum()),
                "rail_w_ws1_L": float(rail[0][0])}

    # ---------------------------------------------------------------------------------------
    REACH_BAYS = 4

    def _prepare_local_compliance(self):
        tr = self.track
        bay = tr.n_bays // 2
        self.G_local, self.G_cc, self.G_row0 = {}, {}, None
        for rail in (0, 1):
            for k in range(tr.epb):
                node = bay * tr.epb + k
                first = np.concatenate([tr.node_dof(rail, node, 0) + np.arange(5),
                                        tr.node_dof(rail, node + 1, 0) + np.arange(5)])
                row0, G = self.newmark.local_compliance(first, self.REACH_BAYS)
                self.G_local[(rail, k)] = G
                rel = first - bay * tr.block - row0
                self.G_cc[(rail, k)] = G[rel]
                self.G_row0 = row0
        self.G_local_stack = np.stack([self.G_local[(r, k)] for r in (0, 1) for k in range(tr.epb)])
        self.G_cc_stack = np.stack([self.G_cc[(r, k)] for r in (0, 1) for k in range(tr.epb)])

    def _interface_vectors(self, geo, dy, interp):
        """B (8, 4, 10): displacement of each zone's rail contact point along its normal n (columns
        0, 1) and tangent t (columns 2, 3), as rows over the 10 DOFs of the rail element under it."""
        _, Nw, Nv, Nphi = interp
        h = self.sc.track.head_height
        lat = (Nv + h * Nphi)[:, None, :]                                 # head lateral, right +
        vert = Nw[:, None, :] + dy[:, :, None] * Nphi[:, None, :]         # contact point vertical, down +
        from .wheel_rail import SIGMA
        s, c = np.sin(geo.delta)[:, :, None], np.cos(geo.delta)[:, :, None]
        sig = SIGMA[:, None, None]
        b_n = sig * s * lat - c * vert
        b_t = sig * c * lat + s * vert
        return np.concatenate([b_n, b_t], axis=1)

    def step(self):
        dt = self.dt
        t0 = time.perf_counter() if self.profile else 0.0
        c = 0.0 if self.first else 0.5
        self.q = self.q + self.qd * dt + (0.5 + c) * self.qdd * dt ** 2 - c * self.qdd_prev * dt ** 2
        self.qd = self.qd + (1 + c) * self.qdd * dt - c * self.qdd_prev * dt
        self.first = False
        self.t = (self.n_steps + 1) * dt
        self.n_steps += 1
        self.x_c = self.x_c0 + self.V * self.t
        self.shift_window_if_needed([self.u, self.v, self.acc, self.newmark.f_prev])
        # explicit Taylor predictor of the rail at t_{n+1}, used by the wheel–rail forces
        u_pred = self.u + dt * self.v + 0.5 * dt * dt * self.acc
        v_pred = self.v + dt * self.acc
        t1 = time.perf_counter() if self.profile else 0.0
        f, geo, arm_signed, dy, rail, irr = self._contact(self.q, self.qd, u_pred, v_pred)
        t2 = time.perf_counter() if self.profile else 0.0
        # --- track: generalized-α with the explicit wheel–rail load, plus the rail's share of the two
        # stiff interface terms taken implicitly: the Hertz spring k_n along the normal and the creep
        # damper c_t along the tangent (rank-one per contact zone, Woodbury with local K_eff⁻¹ columns)
        interp = rail[6]
        idx = interp[0]
        ga = self.newmark
        B = self._interface_vectors(geo, dy, interp)                     # (8, 4, 10): n0, n1, t0, t1
        k_n = np.where(f.penetration > 0, 1.5 * f.N / np.where(f.penetration > 0, f.penetration, 1.0), 0.0)
        c_t = np.where(f.N > 0, self.creep.lateral_damping(f.xi, f.eta, f.spin, f.a, f.b, f.Feta, f.Fxi,
                                                           self.V), 0.0)
        u_hat, v_tilde = ga.predictors(self.u, self.v, self.acc)
        gdc = ga.gamma * dt * ga.c0
        Bu_pred = np.einsum("wck,wk->wc", B, u_pred[idx])
        Bv_pred = np.einsum("wck,wk->wc", B, v_pred[idx])
        # force on the rail along each column = known part κ − D' (Bᵀ u_{n+1})
        kappa = np.concatenate([k_n * Bu_pred[:, :2],
                                c_t * (Bv_pred[:, 2:] - np.einsum("wck,wk->wc", B[:, 2:], v_tilde[idx])
                                       + gdc * np.einsum("wck,wk->wc", B[:, 2:], u_hat[idx]))], axis=1)
        Dp = np.concatenate([k_n, c_t * gdc], axis=1)                   # D' (8, 4)
        n = self.track.n
        load = self.rail_forces(f, interp, dy)
        load += np.bincount(idx.ravel(), weights=np.einsum("wck,wc->wk", B, kappa).ravel(), minlength=n)
        u1 = ga.solve(ga.rhs(self.u, self.v, self.acc, load, u_hat, v_tilde))
        # Woodbury: (K + B D Bᵀ)⁻¹ r = u* − G B (I + D S)⁻¹ D Bᵀ u*, D = (1 − αf) D', S = Bᵀ G B
        etype = self.rail_index * self.track.epb + ((idx[:, 0] % self.track.block) % self.track.rail_block) // 5
        S = np.einsum("wck,wkl,wdl->wcd", B, self.G_cc_stack[etype], B)  # (8, 4, 4)
        D = (1 - ga.af) * Dp
        y = np.einsum("wck,wk->wc", B, u1[idx])
        beta = np.linalg.solve(np.eye(4)[None] + D[:, :, None] * S, (D * y)[:, :, None])[:, :, 0]
        corr = np.einsum("wrk,wck,wc->wr", self.G_local_stack[etype], B, beta)
        bay_start = (idx[:, 0] // self.track.block) * self.track.block + self.G_row0
        rows = bay_start[:, None] + np.arange(corr.shape[1])[None, :]
        ok = (rows >= 0) & (rows < n)
        u1 -= np.bincount(rows[ok], weights=corr[ok], minlength=n)
        Bu1 = np.einsum("wck,wk->wc", B, u1[idx])
        load -= np.bincount(idx.ravel(), weights=np.einsum("wck,wc->wk", B, Dp * Bu1).ravel(), minlength=n)
        v1, a1 = ga.finish(u_hat, v_tilde, u1, load)
        Bv1 = np.einsum("wck,wk->wc", B[:, 2:], v1[idx])
        # the wheels receive the same corrected forces (Newton's third law holds exactly)
        f.N = f.N + k_n * (Bu1[:, :2] - Bu_pred[:, :2])
        f.penetration = np.where(k_n > 0, f.penetration + (Bu1[:, :2] - Bu_pred[:, :2]), f.penetration)
        f.Feta = f.Feta + c_t * (Bv1 - Bv_pred[:, 2:])
        from .wheel_rail import resolve_forces
        f.fx, f.fy, f.fz = resolve_forces(f.N, f.Fxi, f.Feta, f.Ms, geo.delta)
        self.u, self.v, self.acc = u1, v1, a1
        t3 = time.perf_counter() if self.profile else 0.0
        F = self.F0 + self.vehicle_load(f, geo, arm_signed) - self.C @ self.qd - self.K @ self.q
        self.qdd_prev = self.qdd
        self.qdd = F * self.Minv
        t4 = time.perf_counter() if self.profile else 0.0
        self.record(f, geo, irr, self._extra(rail))
        if self.profile:
            self.timing["other"] += (t1 - t0) + (time.perf_counter() - t4)
            self.timing["track"] += t3 - t2
            self.timing["vehicle"] += t4 - t3
