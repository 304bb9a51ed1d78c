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

One exception keeps the creep coupling stable: the lateral creep force acts on the rail head as a
damper of f22/V ≈ 1e5–1e6 N s/m on a rail section of a few kg, far beyond what an explicit force can
damp at 1e-4 s (and, saturated, it chatters at the Nyquist frequency). The rail's share of it is solved
implicitly: per contact, the rail head velocity along the contact tangent after the step is affine in
the creep force (local columns of K_eff⁻¹, exact to ~1e-5 beyond 4 bays), so the creep law becomes a
scalar monotone equation, solved by bracketed regula falsi; the wheel receives the same force (Newton's
third law holds exactly). The wheel's own creep damping stays explicit (wheelset masses are large).
"""
from __future__ import annotations

import math
import time

import numpy as np

from .compiled import kernel
from ..config import Scenario
from .contact_geometry import N_ZONES
from .coupled_system import (VehicleTrackSystem, WheelOffContactTable, _ellipse_axes, _rail_load, _rail_outputs,
                             _rail_prediction, _table_contact, run_empty_record, run_record, run_samples_hold,
                             run_step_inputs)
from .normal_contact import hertz_force, zhai_coefficient
from .creep import LAW_CODES, lateral_creep_implicit
from .track import NODE_DOF, GeneralizedAlphaTrack, _envelope_solve, _newmark_rates, _shape_functions, _track_rhs
from .vehicle import N_DOF
from .wheel_rail import (SIGMA, ContactForces, WheelKinematics, _wheelset_generalised_forces, rail_point_row,
                         resolve_forces, wheelset_generalised_forces)


class HertzCoupledModel(VehicleTrackSystem):
    """Zhai's vehicle–track coupled model, steppable one Δt at a time."""

    REACH_BAYS = 4          # local K_eff⁻¹ columns kept ± this many bays (decay < 1e-5 beyond)

    RHO_INF = 0.8    # generalized-α's spectral radius at ωΔt → ∞ for the track (the scenario's rho_inf overrides)

    def __init__(self, scenario: Scenario, profile: bool = False, rho_inf: float | None = None):
        if rho_inf is None:
            rho_inf = self.RHO_INF if scenario.rho_inf is None else scenario.rho_inf
        super().__init__(scenario, profile)
        self.track_stepper = GeneralizedAlphaTrack(self.track, self.dt, rho_inf)
        self.Minv = 1.0 / self.vehicle.M
        self.K, self.C = self.vehicle.K, self.vehicle.damping_matrix(self.V, scenario.gyroscopic)
        self.q = np.zeros(N_DOF)
        self.qd = np.zeros(N_DOF)
        self.qdd = np.zeros(N_DOF)
        self.qdd_prev = np.zeros(N_DOF)
        n = self.track.n
        self.u, self.v, self.acc = np.zeros(n), np.zeros(n), np.zeros(n)
        self.first = True
        self._prepare_local_compliance()
        self._static_equilibrium()

    # ---- state (get_state / set_state of the base class) -----------------------------------
    STATE = ("q", "qd", "qdd", "qdd_prev", "u", "v", "acc", "first")

    # ---- contact ---------------------------------------------------------------------------
    def _contact(self, q, qd, ui, vi, interp):
        """Everything from state to forces, at the gathered rail DOFs ui = u[idx], vi = v[idx]."""
        t0 = time.perf_counter() if self.profile else 0.0
        irr = self.irregularity_at_wheels()
        if self.table_contact_ready:
            # one compiled call for what follows (_hertz_table_contact; the same steps)
            _, Nw, Nv, Nphi = interp
            frame_yaw_rate = self.curve_terms()[1]
            (k, de, de_max, values, gap, dy, J, J_omega, xi, eta, spin, N, pen, a, b, fx, fy, fz) = _hertz_table_contact(
                q, qd, self.z_static, self.wheel_dofs, Nw, Nv, Nphi, ui, vi, irr["r"], irr["y"], irr["y_x"],
                irr["y_rate_in"], irr["r_x"], irr["r_rate_in"], frame_yaw_rate, *self.table_contact_arguments(),
                self.sc.normal_contact == "hertz-zhai", self.conical)
            self.check_derailment(de, de_max)
            geo = self.table_geometry(values, J, J_omega)
            kin = WheelKinematics(*k, speed=self.V, frame_yaw_rate=frame_yaw_rate)
            no_creep = np.zeros_like(N)                       # creep: _advance_track
            f = ContactForces(N=N, Fxi=no_creep, Feta=no_creep, Ms=no_creep, fx=fx, fy=fy, fz=fz, xi=xi, eta=eta,
                              spin=spin, a=a, b=b, penetration=pen)
            if self.profile:
                self.timing["contact_geometry"] += time.perf_counter() - t0
            return f, geo, dy, kin, irr
        kin = self.wheel_kinematics(q, qd, self.z_static, ui, vi, interp)
        geo, gap, dy = self.contact_geometry(kin, irr)
        t1 = time.perf_counter() if self.profile else 0.0
        G = self.hertz_coefficient(geo)
        pen = np.maximum(-gap, 0.0) * np.cos(geo.delta)        # normal penetration ≈ vertical × cos δ
        N = hertz_force(pen, G)
        f = self.normal_contact_forces(kin, geo, N, irr, dy)   # creep: _advance_track
        f.penetration = pen
        if self.profile:
            t2 = time.perf_counter()
            self.timing["contact_geometry"] += t1 - t0
            self.timing["normal_and_creep"] += t2 - t1
        return f, geo, dy, kin, irr

    def _static_equilibrium(self):
        """Rest state on the perfect track under the static wheel loads, Hertz approach included.

        Computed on the perfect track, so that F0 (gravity and suspension preload, constant) is exactly
        symmetric; irregularities fade in from the leading wheelset's start (zero under every wheel at
        t = 0). External irregularity inputs that are nonzero at t = 0 start with a transient.
        """
        self.perfect_track = True
        u, load, _, interp = self.static_rest(lambda N, geo: (N ** (2 / 3)) * self.hertz_coefficient(geo))
        idx = interp[0]
        self.u = u
        self.track_stepper.f_prev = load
        f, geo, dy, kin, irr = self._contact(self.q, self.qd, u[idx], np.zeros(idx.shape), interp)
        self.F0 = -self.vehicle_load(f, geo)      # gravity + suspension preload
        self.perfect_track = False
        self.qdd[:] = 0.0
        self.record(f, geo, irr, self.rail_outputs(interp, kin.rail_w[0]))

    # ---------------------------------------------------------------------------------------
    def _prepare_local_compliance(self):
        tr = self.track
        bay = tr.n_bays // 2
        G_local, G_cc = [], []
        for rail in (0, 1):
            for k in range(tr.epb):
                node = bay * tr.epb + k
                first = np.concatenate([tr.node_dof(rail, node, 0) + np.arange(5),
                                        tr.node_dof(rail, node + 1, 0) + np.arange(5)])
                row0, G = self.track_stepper.local_compliance(first, self.REACH_BAYS)
                G_local.append(G)
                G_cc.append(G[first - bay * tr.block - row0])
                self.G_row0 = row0
        self.G_local_stack = np.stack(G_local)                # (types, rows, 10)
        self.G_cc_stack = np.stack(G_cc)                      # (types, 10, 10)

    def step(self):
        if self.table_contact_ready and not self.profile:
            self._table_step()
            return
        dt = self.dt
        prof = self.profile
        t0 = time.perf_counter() if prof else 0.0
        self.q, self.qd = _explicit_vehicle_update(self.q, self.qd, self.qdd, self.qdd_prev, dt, self.first)
        self.first = False
        self.n_steps += 1
        self.t = self.n_steps * dt
        self.x_c = self.x_c0 + self.V * self.t
        self.shift_window()
        interp = self.rail_interpolation()
        idx = interp[0]
        # explicit Taylor predictor of the rail at t_{n+1}, used by the wheel–rail forces
        u_i, v_i, a_i, u_pred, v_pred = self.rail_prediction(idx)
        t1 = time.perf_counter() if prof else 0.0
        f, geo, dy, kin, irr = self._contact(self.q, self.qd, u_pred, v_pred, interp)
        t2 = time.perf_counter() if prof else 0.0
        self._advance_track(f, geo, dy, interp, v_pred, u_i, v_i, a_i)
        t3 = time.perf_counter() if prof else 0.0
        gen = wheelset_generalised_forces(f, geo.jacobian, geo.delta)
        self.qdd_prev = self.qdd
        self.qdd = _vehicle_accelerations(self.vehicle_preload(), gen.ravel(), self.ws_dofs, self.act_map,
                                          self.inputs.actuator, self.C, self.K, self.q, self.qd, self.Minv)
        t4 = time.perf_counter() if prof else 0.0
        self.record(f, geo, irr, self.rail_outputs(interp, kin.rail_w[0]))
        if prof:
            self.timing["other"] += (t1 - t0) + (time.perf_counter() - t4)
            self.timing["track"] += t3 - t2
            self.timing["vehicle"] += t4 - t3

    def _table_step(self):
        """step() where the contacts come from the contact table: the whole step in one compiled call
        (_hertz_table_step: the same steps as below, with the vehicle's matrix products as loops)."""
        self.n_steps += 1
        self.t = self.n_steps * self.dt
        self.x_c = self.x_c0 + self.V * self.t
        ga = self.track_stepper
        self.shift_window()
        irr = self.irregularity_at_wheels()
        try:
            (q1, qd1, qdd1, u1, v1, a1, load, values, J, J_omega, contact, pen, rail) = _hertz_table_step(
                (self.q, self.qd, self.qdd, self.qdd_prev), (self.u, self.v, self.acc, ga.f_prev), self.first, self.x_c,
                self.x_w0, (irr["r"], irr["y"], irr["y_x"], irr["y_rate_in"], irr["r_x"], irr["r_rate_in"]), self.dt,
                *self._step_groups())
        except WheelOffContactTable:
            # again, to name the wheel and its shift (Derailment), from the state as step() leaves it then
            self.q, self.qd = _explicit_vehicle_update(self.q, self.qd, self.qdd, self.qdd_prev, self.dt, self.first)
            self.first = False
            interp = self.rail_interpolation()
            _, _, _, u_pred, v_pred = self.rail_prediction(interp[0])
            self._contact(self.q, self.qd, u_pred, v_pred, interp)
            raise
        self.first = False
        self.q, self.qd, self.qdd_prev, self.qdd = q1, qd1, self.qdd, qdd1
        self.u, self.v, self.acc, ga.f_prev = u1, v1, a1, load
        self.record_table(values, J, J_omega, contact, pen, rail, self.V ** 2 * irr["r_xx"])

    @property
    def compiled_run_ready(self) -> bool:
        """Whether run_recorded takes its steps in one compiled call (_hertz_table_run): contacts from the
        table, tangent track (no frames), no profiling."""
        return self.table_contact_ready and self.frame is None and not self.profile

    def run_recorded(self, targets: np.ndarray, wheel_table: np.ndarray, H: np.ndarray, rail: np.ndarray,
                     motion: np.ndarray, x_c: np.ndarray) -> int:
        """step() to each step count ``targets[k]`` in one compiled call, each target's outputs recorded in
        row k (as ConstraintCoupledModel.run_recorded: the same buffers, the same rule where it stops short —
        a derailment, q not finite, the irregularity's samples' end — and step() takes over from the state of
        the last step taken). Only where compiled_run_ready."""
        run = self.run_arguments()
        if run is None:
            return 0
        reached, n_steps, x_w0, window, vehicle, first, last = _hertz_table_run(
            targets, *run, (self.q, self.qd, self.qdd, self.qdd_prev), self.first, *self._step_groups(), self.static_load,
            self._output_table_fields, wheel_table, H, rail, motion, x_c)
        if n_steps > self.n_steps:
            self.commit_run(n_steps, x_w0, window)
            self.q, self.qd, self.qdd, self.qdd_prev = vehicle
            self.first = first
            values, J, J_omega, contact, pen, rail_last, a_irr = last
            self.record_table(values, J, J_omega, contact, pen, rail_last, a_irr)
        return reached

    def _step_groups(self) -> tuple:
        """_hertz_table_step's arguments besides state, window position and irregularity, in its groups."""
        rail_shape, contact_tail, track, creep = self._fixed_step_groups()
        return ((self.Minv, self.C, self.K, self.vehicle_preload(), self.act_map, self.inputs.actuator, self.z_static,
                 self.wheel_dofs, self.ws_dofs), rail_shape, (self.curve_terms()[1], *contact_tail), track, creep)

    def _fixed_step_groups(self) -> tuple:
        """What of _step_groups cannot change after set-up, built once: the rail interpolation's constants, the
        contacts' (but the frame's yaw rate), and the track step's and creep solve's (_track_step_constants)."""
        fixed = getattr(self, "_fixed_groups", None)
        if fixed is None:
            fixed = self._fixed_groups = (
                self.rail_shape_constants(),
                (*self.table_contact_arguments(), self.sc.normal_contact == "hertz-zhai", self.conical, self.de_limit),
                *self._track_step_constants())
        return fixed

    def _track_step_constants(self) -> tuple:
        """_hertz_track_step's constants, built once: the track's (factor, envelope, inverted diagonal,
        right-hand-side pattern, αf, β, γ, c0, the rail's local K_eff⁻¹ blocks) and the creep solve's (law,
        G, μ, FASTSIM's cells, Newton's and the bracket's iterations, the creepages' reference speed)."""
        constants = getattr(self, "_track_constants", None)
        if constants is None:
            ga, law = self.track_stepper, self.creep.law
            constants = self._track_constants = (
                (ga.chol, ga.envelope, ga.diag_inverse, *ga.rhs_pattern, ga.af, ga.beta, ga.gamma, ga.c0,
                 self.G_cc_stack, self.G_local_stack, self.G_row0),
                (LAW_CODES[law], self.creep.shear_modulus, self.creep.friction, self.creep.FASTSIM_CELLS,
                 0 if law.startswith("fastsim") else self.NEWTON_ITERATIONS, self.CREEP_ITERATIONS, self.V_creep))
        return constants

    CREEP_ITERATIONS = 12
    NEWTON_ITERATIONS = 3

    def _advance_track(self, f, geo, dy, interp, v_pred, u_i, v_i, a_i):
        """Generalized-α step of the track; the lateral creep force is solved implicitly with the rail.

        The rail head's velocity along each contact's tangent t after the step is affine in the creep
        force Fη on it: v_t = v_t* − m Fη, with m = (1 − αf) γΔt c0 · bᵀ K_eff⁻¹ b from the local
        K_eff⁻¹ columns. Fη = creep law(η(v_t)) is then a scalar, monotone equation per contact, solved
        by Newton's method; the track solution is corrected locally (no second factorised solve). This
        is what keeps the stiff creep coupling (f22/V ≈ 1e5–1e6 N s/m on a rail section of a few kg)
        stable, including in saturation, where any linearisation left explicit chatters. Corrects f in
        place; wheel and rail receive equal and opposite forces.
        """
        idx, Nw, Nv, Nphi = interp
        tr = self.track
        track, creep = self._track_step_constants()
        (self.u, self.v, self.acc, self.track_stepper.f_prev, f.Fxi, f.Feta, f.Ms, f.eta, f.fx, f.fy,
         f.fz) = _hertz_track_step(f.N, f.xi, f.eta, f.spin, f.a, f.b, f.fy, f.fz, geo.delta, dy, *geo.const_tuple, Nw,
                                   Nv, Nphi, idx, self.rail_index, tr.epb, tr.block, tr.rail_block,
                                   self.sc.track.head_height, u_i, v_i, a_i, v_pred, self.u, self.v, self.acc,
                                   self.track_stepper.f_prev, self.dt, track, creep)


@kernel
def _vehicle_accelerations(F0, gen, ws_dofs, act_map, actuator, C, K, q, qd, Minv):
    """q̈ = M⁻¹ (F0 + the contact loads ``gen`` on the wheelset DOFs ``ws_dofs`` + the actuators' loads
    − C q̇ − K q) (35,); the actuator pushes the car body up (−z), the bogie down."""
    n = q.size
    F = np.zeros(n)
    for j in range(gen.size):
        F[ws_dofs[j]] = gen[j]
    qdd = np.empty(n)
    for i in range(n):
        act = 0.0
        for s in range(actuator.size):
            act += act_map[s, i] * -actuator[s]
        damping, stiffness = 0.0, 0.0
        for j in range(n):
            damping += C[i, j] * qd[j]
            stiffness += K[i, j] * q[j]
        qdd[i] = (F0[i] + (F[i] + act) - damping - stiffness) * Minv[i]
    return qdd


@kernel
def _explicit_vehicle_update(q, qd, qdd, qdd_prev, dt, first):
    """Zhai's explicit two-step formulas (the module's docstring): q, q̇ at t_{n+1} (ψ = φ = 1/2, 0 on the
    first step), term by term as numpy evaluates them."""
    c = 0.0 if first else 0.5
    dt2 = dt ** 2
    q1, qd1 = np.empty(q.size), np.empty(q.size)
    for i in range(q.size):
        q1[i] = q[i] + qd[i] * dt + (0.5 + c) * qdd[i] * dt2 - c * qdd_prev[i] * dt2
        qd1[i] = qd[i] + (1 + c) * qdd[i] * dt - c * qdd_prev[i] * dt
    return q1, qd1


@kernel
def _hertz_table_step(vehicle_state, window_state, first, x_c, x_w0, irregularity, dt, vehicle_constants,
                      rail_shape_constants, contact_constants, track_constants, creep_constants):
    """HertzCoupledModel.step() in one compiled call where the contacts come from the table: the vehicle's
    explicit update, the rail interpolation under the wheels and its Taylor prediction, the contacts and
    their Hertz forces there (_hertz_table_contact), the track's generalized-α step under the normal forces
    with the lateral creep solved implicitly with the rail (HertzCoupledModel._advance_track), the forces in
    the track frame, and the vehicle's accelerations q̈ = M⁻¹ (F0 + contact and actuator loads − C q̇ − K q).
    Returns q, q̇, q̈, u, u̇, ü and the track load at t_{n+1}, the table values, J, Jω, the contact outputs
    (12, 8, 3) in ContactForces' order, the penetration (8, 3) and the rail outputs (3,) under wheel 1 L."""
    q, qd, qdd, qdd_prev = vehicle_state
    u, v, acc, f_prev = window_state
    Minv, C, K, F0, act_map, actuator, z_offset, wheel_dofs, ws_dofs = vehicle_constants
    x_wheel, rail_index, h, nodes_per_rail, epb, block, rail_block, coefficients = rail_shape_constants
    irr_r, irr_y, irr_y_x, irr_y_rate, irr_r_x, irr_r_rate = irregularity
    (frame_yaw_rate, stack, de0, de_step, roll0, roll_step, fields, head_height, R0, b0, rail_half_spacing, speed,
     V_ref, r_roll, zhai, conical, de_limit) = contact_constants
    q1, qd1 = _explicit_vehicle_update(q, qd, qdd, qdd_prev, dt, first)
    # the rail under the wheels, and its explicit Taylor predictor for the wheel–rail forces
    x_local = np.empty(x_wheel.size)
    for w in range(x_wheel.size):
        x_local[w] = (x_c + x_wheel[w]) - x_w0
    idx, shape = _shape_functions(x_local, rail_index, h, nodes_per_rail, epb, block, rail_block, coefficients)
    Nw, Nv, Nphi = shape[0], shape[1], shape[2]
    u_i, v_i, a_i, u_pred, v_pred = _rail_prediction(u, v, acc, idx, dt)
    (k, de, de_max, values, gap, dy, J, J_omega, xi, eta, spin, N, pen, a, b, fx, fy, fz) = _hertz_table_contact(
        q1, qd1, z_offset, wheel_dofs, Nw, Nv, Nphi, u_pred, v_pred, irr_r, irr_y, irr_y_x, irr_y_rate, irr_r_x,
        irr_r_rate, frame_yaw_rate, stack, de0, de_step, roll0, roll_step, fields, head_height, R0, b0,
        rail_half_spacing, speed, V_ref, r_roll, zhai, conical)
    if de_max > de_limit:
        raise WheelOffContactTable("a wheel left the contact table")
    delta = values[fields[3]]
    n_w, n_z = delta.shape
    f_c = fields[6] + 3                        # Kalker's C11, C22, C23, C33 after a_unit, b_unit, G_exact
    u1, v1, a1, load, Fxi, Feta, Ms, eta, fx, fy, fz = _hertz_track_step(
        N, xi, eta, spin, a, b, fy, fz, delta, dy, values[f_c], values[f_c + 1], values[f_c + 2], values[f_c + 3],
        Nw, Nv, Nphi, idx, rail_index, epb, block, rail_block, head_height, u_i, v_i, a_i, v_pred, u, v, acc, f_prev,
        dt, track_constants, creep_constants)
    gen = _wheelset_generalised_forces(fx, fy, fz, Ms, J, J_omega, delta).ravel()
    qdd1 = _vehicle_accelerations(F0, gen, ws_dofs, act_map, actuator, C, K, q1, qd1, Minv)
    contact = np.empty((12, n_w, n_z))
    for w in range(n_w):
        for z in range(n_z):
            (contact[0, w, z], contact[1, w, z], contact[2, w, z], contact[3, w, z], contact[4, w, z],
             contact[5, w, z], contact[6, w, z]) = N[w, z], Fxi[w, z], Feta[w, z], Ms[w, z], fx[w, z], fy[w, z], fz[w, z]
            (contact[7, w, z], contact[8, w, z], contact[9, w, z], contact[10, w, z],
             contact[11, w, z]) = xi[w, z], eta[w, z], spin[w, z], a[w, z], b[w, z]
    rail = _rail_outputs(Nw, Nv, idx, a1, k[9][0])
    return q1, qd1, qdd1, u1, v1, a1, load, values, J, J_omega, contact, pen, rail




@kernel
def _hertz_track_step(N, xi, eta, spin, a, b, fy, fz, delta, dy, C11, C22, C23, C33, Nw, Nv, Nphi, idx, rail_index, epb,
                      block, rail_block, head_height, u_i, v_i, a_i, v_pred, u, v, acc, f_prev, dt, track_constants,
                      creep_constants):
    """HertzCoupledModel._advance_track's step of the track (see there): Newmark's known parts at the contact
    DOFs, the free motion u* under the normal forces (fy, fz of N alone), the rail's tangent response, the
    lateral creep solved implicitly with it (lateral_creep_implicit), the rail's local correction by −Fη,
    the Newmark rates, and the forces in the track frame. Returns u, u̇, ü and the track load at t_{n+1},
    Fξ, Fη, Ms, η and fx, fy, fz (8, 3)."""
    (chol, envelope, diag_inverse, indptr, indices, rhs_values, af, beta, gamma, c0, G_cc_stack, G_local_stack,
     G_row0) = track_constants
    law, shear_modulus, friction, n_cells, newton_iterations, bracket_iterations, V_creep = creep_constants
    n_w, n_d = idx.shape
    gdc = gamma * dt * c0
    u_hat, v_tilde = np.empty((n_w, n_d)), np.empty((n_w, n_d))
    for w in range(n_w):
        for p in range(n_d):
            u_hat[w, p] = u_i[w, p] + dt * v_i[w, p] + dt * dt * (0.5 - beta) * a_i[w, p]
            v_tilde[w, p] = v_i[w, p] + dt * (1 - gamma) * a_i[w, p]
    load = _rail_load(fy, fz, dy, head_height, idx, Nw, Nv, Nphi, u.size)     # the normal forces only
    rhs = _track_rhs(indptr, indices, rhs_values, u, v, acc, af, f_prev)
    for i in range(rhs.size):
        rhs[i] += (1 - af) * load[i]
    u_star = _envelope_solve(chol, envelope, diag_inverse, rhs)
    etype, row0 = np.empty(n_w, np.int64), np.empty(n_w, np.int64)
    u_star_i = np.empty((n_w, n_d))
    for w in range(n_w):
        etype[w] = rail_index[w] * epb + ((idx[w, 0] % block) % rail_block) // NODE_DOF
        row0[w] = (idx[w, 0] // block) * block + G_row0
        for p in range(n_d):
            u_star_i[w, p] = u_star[idx[w, p]]
    B, mobility, eta0, mobility_cross = _rail_tangent_response(
        delta, dy, Nw, Nv, Nphi, head_height, G_cc_stack, etype, u_star_i, u_hat, v_tilde, v_pred, eta,
        (1 - af) * gdc, gdc, V_creep)
    Fxi, Feta, Ms, eta = lateral_creep_implicit(law, xi, spin, N, a, b, C11, C22, C23, C33, shear_modulus, friction,
                                                n_cells, eta0, mobility, newton_iterations, bracket_iterations,
                                                mobility_cross)
    u1 = _apply_rail_creep(u_star, load, Feta, B, G_local_stack, etype, row0, idx, 1 - af)   # the rail takes −Fη
    v1, a1 = _newmark_rates(u, v, acc, u1, dt, beta, gamma)
    fx, fy, fz = resolve_forces(N, Fxi, Feta, Ms, delta)
    return u1, v1, a1, load, Fxi, Feta, Ms, eta, fx, fy, fz


@kernel
def _hertz_table_run(targets, n_steps, x_w0, window, timing, samples, vehicle_state, first, vehicle_constants, rail_shape_constants, contact_constants, track_constants, creep_constants,
                     static_load, output_fields, wheel_table, H_out, rail_out, motion_out, x_c_out):
    """HertzCoupledModel.step() to each step count ``targets[k]`` in one compiled call, each target's outputs in
    row k (constraint_coupling._table_run's rules: the window, the irregularity's row and the host's hold per
    step as step(); stops before a step that raises, after a target whose q is not finite, at the samples'
    end). Returns the targets reached, the state (n, x_w0, window arrays, q, q̇, q̈, q̈ of the step before,
    first) and the last step's record (table values, J, Jω, contact outputs, penetration, rail outputs,
    a_irr)."""
    q, qd, qdd, qdd_prev = vehicle_state
    block = rail_shape_constants[5]
    n_w = rail_shape_constants[0].size
    values, J, J_omega, contact, pen, rail, a_irr = run_empty_record(n_w, N_ZONES)
    stopped = False
    reached = 0
    for k in range(targets.size):
        while n_steps < targets[k]:
            if not run_samples_hold(samples, n_steps + 1):
                stopped = True
                break
            x_c, window_n, x_w0_n, irregularity, a_irr_n = run_step_inputs(n_steps + 1, window, x_w0, timing,
                                                                           samples, block)
            failed = False
            try:
                (q1, qd1, qdd1, u1, v1, a1, load, values_n, J_n, J_omega_n, contact_n, pen_n,
                 rail_n) = _hertz_table_step(
                    (q, qd, qdd, qdd_prev), window_n, first, x_c, x_w0_n, irregularity, timing[2], vehicle_constants,
                    rail_shape_constants, contact_constants, track_constants, creep_constants)
            except Exception:
                failed = True
            if failed:
                stopped = True
                break
            n_steps, x_w0, first = n_steps + 1, x_w0_n, False
            q, qd, qdd_prev, qdd = q1, qd1, qdd, qdd1
            window = (u1, v1, a1, load)
            values, J, J_omega, contact, pen, rail, a_irr = values_n, J_n, J_omega_n, contact_n, pen_n, rail_n, a_irr_n
        if stopped or not run_record(k, contact, values, output_fields, pen, static_load, a_irr, rail, q, qd, qdd,
                                     timing[0] + timing[1] * (n_steps * timing[2]), wheel_table, H_out, rail_out,
                                     motion_out, x_c_out):
            break
        reached = k + 1
    return (reached, n_steps, x_w0, window, (q, qd, qdd, qdd_prev), first,
            (values, J, J_omega, contact, pen, rail, a_irr))


@kernel
def _hertz_table_contact(q, qd, z_offset, wheel_dofs, Nw, Nv, Nphi, ui, vi, irr_r, irr_y, irr_y_x, irr_y_rate,
                         irr_r_x, irr_r_rate, frame_yaw_rate, stack, de0, de_step, roll0, roll_step, fields,
                         head_height, R0, b0, rail_half_spacing, speed, V_ref, r_roll, zhai, conical):
    """The contacts from the table (_table_contact) and their Hertz normal forces in one call, what
    _contact does step by step: normal penetration max(−gap, 0) cos δ, N = (penetration / G)^1.5 with
    Zhai's G(r) (``zhai``; normal_contact.zhai_coefficient) or the exact Hertz G of the table, the ellipse
    at N, and the track-frame forces of N alone. Returns the kinematics rows, de, max |de|, the table
    values, gap, Δy, J, Jω, ξ, η, φ, N, penetration, a, b, fx, fy, fz."""
    k, de, de_max, values, gap, dy, J, J_omega, xi, eta, spin = _table_contact(
        q, qd, z_offset, wheel_dofs, Nw, Nv, Nphi, ui, vi, irr_r, irr_y, irr_y_x, irr_y_rate, irr_r_x, irr_r_rate,
        frame_yaw_rate, stack, de0, de_step, roll0, roll_step, fields, head_height, R0, b0, rail_half_spacing,
        speed, V_ref, r_roll)
    delta = values[fields[3]]
    pen = np.maximum(-gap, 0.0) * np.cos(delta)            # normal penetration ≈ vertical × cos δ
    N = hertz_force(pen, zhai_coefficient(values[fields[4]], conical) if zhai else values[fields[6] + 2])
    a, b = _ellipse_axes(values[fields[6]], values[fields[7]], N)
    no_creep = np.zeros(N.shape)
    fx, fy, fz = resolve_forces(N, no_creep, no_creep, no_creep, delta)
    return k, de, de_max, values, gap, dy, J, J_omega, xi, eta, spin, N, pen, a, b, fx, fy, fz


@kernel
def _rail_tangent_response(delta, dy, Nw, Nv, Nphi, head_height, G_cc_stack, etype, u_star, u_hat, v_tilde,
                           v_pred, eta_pred, mobility_factor, gdc, V):
    """Per contact: the rail element row b along the contact tangent t, the creepage mobility and η0.

    b (8, 3, 10) maps the 10 DOFs of the rail element under the wheel to the velocity of the rail contact
    point along t = (0, σ cos δ, sin δ) (head lateral v + h φ, contact vertical w + Δy φ). The rail head
    velocity after the step is affine in the creep force Fη on it: v_t = v_t* − m Fη with
    m = (1 − αf) γΔt c0 · bᵀ K_eff⁻¹ b (element block of K_eff⁻¹); η = η0 + (m / V) Fη with
    η0 = η_pred + (v_t,pred − v_t*) / V; with several zones on the element, the creepage zone z' 's force
    induces at zone z, (1 − αf) γΔt c0 · b_zᵀ K_eff⁻¹ b_z' / V. Returns (b, m / V, η0, that (n_w, n_z, n_z)).
    """
    n_w, n_z = delta.shape
    n_d = Nw.shape[1]
    B = np.empty((n_w, n_z, n_d))
    mobility, eta0 = np.empty((n_w, n_z)), np.empty((n_w, n_z))
    cross = np.zeros((n_w, n_z, n_z))
    for w in range(n_w):
        G = G_cc_stack[etype[w]]
        for z in range(n_z):
            sc, cc = SIGMA[w] * math.cos(delta[w, z]), math.sin(delta[w, z])
            for k in range(n_d):
                B[w, z, k] = rail_point_row(sc, cc, Nw[w, k], Nv[w, k], Nphi[w, k], dy[w, z], head_height)
            S = 0.0
            vt_star = 0.0
            vt_pred = 0.0
            for k in range(n_d):
                Gb = 0.0
                for j in range(n_d):
                    Gb += G[k, j] * B[w, z, j]
                S += B[w, z, k] * Gb
                vt_star += B[w, z, k] * (v_tilde[w, k] + gdc * (u_star[w, k] - u_hat[w, k]))
                vt_pred += B[w, z, k] * v_pred[w, k]
            mobility[w, z] = mobility_factor * S / V
            eta0[w, z] = eta_pred[w, z] + (vt_pred - vt_star) / V
        for z in range(n_z):
            for o in range(z + 1, n_z):
                S01 = 0.0
                for k in range(n_d):
                    for j in range(n_d):
                        S01 += B[w, z, k] * G[k, j] * B[w, o, j]
                cross[w, z, o] = cross[w, o, z] = mobility_factor * S01 / V
    return B, mobility, eta0, cross


@kernel
def _apply_rail_creep(u_star, load, Feta, B, G_local_stack, etype, row0, idx, one_minus_af):
    """The rail's share −Fη b of the creep forces: u1 = u* − (1 − αf) K_eff⁻¹ Σ Fη b from the local
    columns of K_eff⁻¹ (rows row0 … of the element type), and the same forces into ``load`` (both in
    place); returns u1."""
    u1 = u_star
    n = u1.size
    n_w, n_z, n_d = B.shape
    for w in range(n_w):
        G = G_local_stack[etype[w]]
        for j in range(n_d):
            bj = 0.0
            for z in range(n_z):
                bj += Feta[w, z] * B[w, z, j]
            load[idx[w, j]] -= bj
            c = one_minus_af * bj
            for r in range(G.shape[0]):
                row = row0[w] + r
                if 0 <= row < n:
                    u1[row] -= G[r, j] * c
    return u1
