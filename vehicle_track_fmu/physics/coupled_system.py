"""The vehicle–track system both coupling strategies share: bodies, track window, profiles, irregularity.

A coupling strategy (Hertz spring + explicit scheme in :mod:`hertz_coupling`; rigid constraint +
implicit scheme to come) subclasses :class:`VehicleTrackSystem` and implements ``step()``. This class
owns the state layout, the moving track window, the static equilibrium, the contact evaluation
(geometry → Hertz normal force → creep) and the outputs, so that the strategies differ only in how
the normal force is obtained and how time advances.

Positions along the track are absolute [m]; ``start_x`` is the position of the leading wheelset at
t = 0. The car body centre is at ``x_c = start_x - (lc + lt) + V t``.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import setup_cache
from .compiled import float_arrays, kernel
from ..config import G_ACC, Scenario
from .contact_geometry import (ContactConstants, ContactGeometry, ContactPoints, ContactTable, _interpolate_table,
                               trace_line)
from .creep import KalkerCoefficients
from .curving import TrackFollowingFrame
from .irregularity import RailIrregularity, _periodic_sample
from .normal_contact import hertz_ellipse, relative_curvatures, zhai_coefficient
from .profiles import load_wheel_profile, read_profile
from .track import Track
from .track_layout import CombinedLayout, TrackLayout, sampled_layout
from .vehicle import N_DOF, Vehicle, dof
from .wheel_rail import (IS_LEFT, N_WHEELS, SIGMA, WHEEL_NAMES, WHEELSET_OF_WHEEL, Y_SIDE, ContactForces, CreepModel,
                         WHEEL_OUTPUT_KEYS, WheelKinematics, _creepages, contact_point_jacobian, creepages,
                         resolve_forces, table_wheel_outputs, wheel_outputs, wheelset_generalised_forces)

TAPE_TO_BACK = 0.070        # m, tape circle to wheel back face (S1002, EN 13715)
FLANGE_BACK_SPACING = 1.360  # m, back-to-back distance of the wheels (Manchester benchmark vehicle)


class WheelOffContactTable(Exception):
    """Raised by a compiled table step where a wheel's shift across its rail head leaves the contact table
    (the step then names the wheel: Derailment)."""


@dataclass
class ExternalInputs:
    """Inputs from outside (another FMU): per wheel (8,) added irregularity and per bogie side force."""
    irr_z: np.ndarray = field(default_factory=lambda: np.zeros(N_WHEELS))     # m, up +
    irr_y: np.ndarray = field(default_factory=lambda: np.zeros(N_WHEELS))     # m, right +
    irr_z_rate: np.ndarray = field(default_factory=lambda: np.zeros(N_WHEELS))  # m/s
    irr_y_rate: np.ndarray = field(default_factory=lambda: np.zeros(N_WHEELS))  # m/s
    actuator: np.ndarray = field(default_factory=lambda: np.zeros(4))         # N: b1.L, b1.R, b2.L, b2.R
    t_ref: float = 0.0     # s, time at which irr_z, irr_y were sampled; extrapolated with their rates
    zero_irregularity: bool = field(init=False)    # irr_z, irr_y and their rates are all zero

    def __post_init__(self):
        self.zero_irregularity = not (self.irr_z.any() or self.irr_y.any() or self.irr_z_rate.any()
                                      or self.irr_y_rate.any())


def scenario_irregularity(scenario: Scenario) -> RailIrregularity:
    """The irregularity a scenario's run covers: from behind the trailing wheelset at the start to
    beyond the leading one at the end (shared with the TrackIrregularity FMU, so both see one track)."""
    half_span = scenario.vehicle.bogie_half_spacing + scenario.vehicle.half_wheelbase
    x_c0 = scenario.start_x - half_span
    x_lo = x_c0 - half_span - 5.0
    x_hi = x_c0 + half_span + max(scenario.distance_m, 1.0) + 5.0
    return RailIrregularity(scenario.irregularity, x_lo, x_hi, fade_start=scenario.start_x,
                            required=(scenario.start_x, scenario.start_x + scenario.distance_m))


def contact_constants(geo, youngs_modulus: float, poisson: float, kalker: KalkerCoefficients) -> ContactConstants:
    """Load-independent Hertz ellipse (at N = 1 N), exact Hertz coefficient and Kalker coefficients."""
    A, B = relative_curvatures(geo.radius, geo.delta, geo.kappa_wheel, geo.kappa_rail)
    a1, b1, d1, _ = hertz_ellipse(np.ones_like(A), A, B, youngs_modulus, poisson)
    C11, C22, C23, C33 = kalker(a1, b1)                  # a/b, hence C_ij, do not depend on N
    return ContactConstants(a_unit=a1, b_unit=b1, G_exact=d1, C11=C11, C22=C22, C23=C23, C33=C33)


# Model set-up that depends only on parameters, shared by the models of one process (the cases of a
# sweep, the instances of an FMU): read only after construction.
@lru_cache(maxsize=8)
def _shared_track(params, vehicle_span: float) -> Track:
    return Track(params, vehicle_span)


_CONTACT_TABLES: dict = {}


def _profile_key(spec: str):
    """What identifies a profile: a file by its contents (an FMU unpacks its profiles into a new folder
    per instance, and an edited file must not hit the old table), anything else by its name."""
    path = Path(spec)
    if path.is_file():
        return hashlib.sha256(path.read_bytes()).hexdigest()
    return spec


def _shared_contact_table(wheel_profile: str, rail_profile: str, R0: float, b0: float, gauge: float,
                          youngs_modulus: float, poisson: float):
    """(ContactGeometry, ContactTable with the contact constants, conical?) of a wheel/rail pair."""
    key = (_profile_key(wheel_profile), _profile_key(rail_profile), R0, b0, gauge, youngs_modulus, poisson)
    hit = _CONTACT_TABLES.get(key)
    if hit is None:
        wheel = load_wheel_profile(wheel_profile)
        rail = read_profile(rail_profile, "rail")
        # the table on disk from an earlier process, keyed by all it is computed from (setup_cache)
        disk_key = setup_cache.key("contact table", *key)
        cached = setup_cache.load("contact-tables", disk_key)
        geometry = ContactGeometry(wheel, rail, R0, b0, gauge,
                                   gap_ref=None if cached is None else float(cached["gap_ref"]))
        kalker = KalkerCoefficients(poisson)
        table = ContactTable(geometry, constants=lambda pts: contact_constants(pts, youngs_modulus, poisson, kalker),
                             stack=None if cached is None else cached["stack"])
        if cached is None:
            setup_cache.store("contact-tables", disk_key, {"stack": table.stack, "gap_ref": np.array(geometry.gap_ref)})
        hit = geometry, table, wheel.name.startswith("conical")
        if len(_CONTACT_TABLES) >= 8:
            _CONTACT_TABLES.clear()
        _CONTACT_TABLES[key] = hit
    return hit


def clear_shared_setup() -> None:
    """Forget the shared set-up (the next model builds its own, as the first one of a process does)."""
    _shared_track.cache_clear()
    _CONTACT_TABLES.clear()
    _periodic_sample.cache_clear()


def wheel_offsets(scenario: Scenario) -> np.ndarray:
    """x of each wheel (8) relative to the leading wheelset [m] (the leading wheelset is at start_x + V t)."""
    lc, lt = scenario.vehicle.bogie_half_spacing, scenario.vehicle.half_wheelbase
    return np.repeat(np.array([lc + lt, lc - lt, -lc + lt, -lc - lt]) - (lc + lt), 2)


class ModelBreakdown(RuntimeError):
    """The model has left the range where it is valid; the run cannot continue (the message says why)."""


class Derailment(ModelBreakdown):
    """A wheel has moved further across the rail than the contact geometry covers (it climbs or drops
    off the rail): the model is outside its validity; the run cannot continue."""


class VehicleTrackSystem:
    """Shared model data and contact evaluation; subclasses implement ``step()``."""

    def __init__(self, scenario: Scenario, profile: bool = False):
        self.sc = scenario
        vp, tp = scenario.vehicle, scenario.track
        self.vehicle = Vehicle(vp)
        self.R0 = vp.wheel_radius
        self.half_span = vp.bogie_half_spacing + vp.half_wheelbase
        self.track = _shared_track(tp, 2 * self.half_span)
        b0 = FLANGE_BACK_SPACING / 2 + TAPE_TO_BACK
        self.b0 = b0
        self.creep = CreepModel(scenario.creep_law, scenario.friction,
                                scenario.youngs_modulus / (2 * (1 + scenario.poisson)),
                                scenario.youngs_modulus, scenario.poisson, scenario.speed)
        self.geometry, self.table, self.conical = _shared_contact_table(
            str(scenario.wheel_profile), str(scenario.rail_profile), self.R0, b0, tp.gauge,
            scenario.youngs_modulus, scenario.poisson)
        self.de_limit = -self.table.de0 - 1e-3            # m: lateral wheel–rail shift the table covers
        # rolling radius of the centred wheelset: the reference of the spin Ω = −V / r_roll, so that a
        # wheelset rolling centred on perfect track has zero longitudinal creepage
        self.r_roll = float(self.table.lookup(np.zeros(1))[0].radius[0, 0])
        self.V = scenario.speed
        self.V_creep = max(self.V, scenario.creep_speed_floor)   # the creepages' reference speed [m/s]
        self.dt = scenario.dt
        self.static_load = vp.static_wheel_load
        # geometry of wheels in the vehicle
        self.x_wheel_rel = np.repeat(self.vehicle.wheelset_x, 2)         # wheel x relative to car body centre
        self.i_y = np.array([dof(f"ws{j}", "y") for j in range(1, 5)])
        self.i_z = self.i_y + 1
        self.i_roll = self.i_y + 2
        self.i_spin = self.i_y + 3
        self.i_yaw = self.i_y + 4
        self.ws_dofs = np.concatenate([np.arange(i, i + 5) for i in self.i_y])
        self.wheel_dofs = self.ws_dofs.reshape(4, 5)[WHEELSET_OF_WHEEL]
        # secondary actuator force maps (relative vertical displacement car body − bogie)
        self.act_map = np.stack([self.vehicle.secondary_jacobian(b, s) for b in (1, 2) for s in (-1.0, 1.0)])
        # vertical displacement of the car body at the four secondary suspension points (for skyhook)
        sec = self.vehicle.p.secondary
        self.carbody_sec_map = np.stack([
            self.vehicle.carbody_point_jacobian(self.vehicle.x_body[f"bogie{b}"], s * sec.lateral_half_spacing,
                                                -sec.height)[2] for b in (1, 2) for s in (-1.0, 1.0)])
        # car body accelerations above the bogie centres (at the centre of gravity's height): rows az_b1,
        # ay_b1, az_b2, ay_b2 of the car body point map
        rows = []
        for b in (1, 2):
            J = self.vehicle.carbody_point_jacobian(self.vehicle.x_body[f"bogie{b}"], 0.0, -vp.carbody.cg_height)
            rows += [J[2], J[1]]
        self.carbody_bogie_point_map = np.stack(rows)
        # track window and irregularity range
        self.a = tp.sleeper_spacing
        self.L_window = self.track.n_bays * self.a
        self.x_c0 = scenario.start_x - self.half_span
        self.x_c = self.x_c0
        self.x_w0 = math.floor((self.x_c - self.L_window / 2) / self.a) * self.a
        self.irregularity = scenario_irregularity(scenario)
        # horizontal alignment: the scenario's layout, plus what the track-geometry inputs build (samples
        # of x, curvature, cant under the leading wheelset); the bodies' frames on it (None on tangent track)
        self.layout = TrackLayout(scenario.layout, 2 * tp.rail_half_spacing)
        self.layout_samples = np.zeros((0, 3))
        self.layout_slopes = np.zeros(2)
        self._zero_load = np.zeros(N_DOF)
        self._build_frames()
        self.cross_w_grid = self.irregularity.cross_weight(self.geometry.rail_grid())
        self.is_3d = self.irregularity.is_3d
        # a 3-D irregularity taken as a displacement at the unperturbed head's contact point: no search
        self.cross_nominal = self.is_3d and scenario.irregularity.cross_sampling == "nominal"
        self.rail_index = np.where(IS_LEFT, 0, 1)
        self.inputs = ExternalInputs()
        self._zeros8 = np.zeros(N_WHEELS)
        self._zero_irregularity_row = np.zeros((8, 1, N_WHEELS))      # irregularity_window's rows, all zero
        self.perfect_track = False   # True while the static equilibrium is computed
        self._irr_cache, self._irr_start = None, 0
        self._last, self._rows, self._raw_store = {}, None, None
        self.t = 0.0
        self.n_steps = 0
        self.profile = profile
        self.timing = {k: 0.0 for k in ("contact_geometry", "normal_and_creep", "vehicle", "track", "other")}
        self.last = {}

    # ---- state ---------------------------------------------------------------------------
    STATE: tuple = ()     # what evolves besides time, window and track loads: arrays (copied) or None/flags

    def get_state(self) -> dict:
        """A deep copy of everything that evolves (restoring it continues bit-identically)."""
        st = {k: _copied(getattr(self, k)) for k in self.STATE}
        st.update(t=self.t, n_steps=self.n_steps, x_c=self.x_c, x_w0=self.x_w0,
                  f_prev=self.track_stepper.f_prev.copy(), last=_copy_last(self.last), inputs=self.inputs,
                  layout_samples=self.layout_samples.copy(), layout_slopes=self.layout_slopes.copy())
        return st

    def set_state(self, st: dict) -> None:
        for k in self.STATE:
            setattr(self, k, _copied(st[k]))
        self.t, self.n_steps, self.x_c, self.x_w0 = st["t"], st["n_steps"], st["x_c"], st["x_w0"]
        self.track_stepper.f_prev = st["f_prev"].copy()
        self.last = _copy_last(st["last"])
        self.inputs = st["inputs"]
        self._restore_layout(st["layout_samples"].copy(), st["layout_slopes"].copy())

    def _restore_layout(self, samples, slopes):
        if samples is not self.layout_samples or slopes is not self.layout_slopes:
            self.layout_samples, self.layout_slopes = samples, slopes
            self._build_frames()

    # ---- window ----------------------------------------------------------------------------
    def shift_window(self) -> None:
        """Move the track window (u, u̇, ü, f_prev) one bay forward for each sleeper spacing the vehicle has
        advanced since the last shift (run_window: new arrays; the state is never changed in place, so a
        checkpoint of references stays valid — see :meth:`checkpoint`)."""
        shift_at = self.L_window / 2 + self.a
        if self.x_c - self.x_w0 >= shift_at:
            ga = self.track_stepper
            self.u, self.v, self.acc, ga.f_prev, self.x_w0 = run_window(self.u, self.v, self.acc, ga.f_prev, self.x_c,
                                                                       self.x_w0, shift_at, self.a, self.track.block)

    def checkpoint(self) -> dict:
        """What :meth:`restore` needs to undo the steps taken since, without copying: the model replaces
        its state arrays at every step (and a window shift makes new ones), it never writes into them."""
        return {"state": {k: getattr(self, k) for k in self.STATE}, "scalars": (self.t, self.n_steps, self.x_c, self.x_w0),
                "f_prev": self.track_stepper.f_prev, "outputs": (self._raw_store, self._rows, self._last),
                "inputs": self.inputs, "layout": (self.layout_samples, self.layout_slopes)}

    def restore(self, cp: dict) -> None:
        for k, v in cp["state"].items():
            setattr(self, k, v)
        self.t, self.n_steps, self.x_c, self.x_w0 = cp["scalars"]
        self.track_stepper.f_prev = cp["f_prev"]
        self._raw_store, self._rows, self._last = cp["outputs"]
        self.inputs = cp["inputs"]
        self._restore_layout(*cp["layout"])

    def carbody_secondary_velocity(self) -> np.ndarray:
        """Car body vertical velocity at the secondary points b1L, b1R, b2L, b2R [m/s, down +]."""
        return self.carbody_sec_map @ self.qd

    def wheel_x(self) -> np.ndarray:
        return self.x_c + self.x_wheel_rel

    # ---- contact evaluation -------------------------------------------------------------------
    def rail_interpolation(self):
        """Interpolation (idx, Nw, Nv, Nphi) of the rail element under each of the eight wheels."""
        return self.track.rail_interpolation(self.wheel_x() - self.x_w0, self.rail_index)

    def rail_shape_constants(self) -> tuple:
        """What a compiled step needs besides x_c and x_w0 to interpolate the rail under the wheels itself (as
        rail_interpolation does): the wheels' x from the car body centre, their rails, and
        track._shape_functions' constants."""
        tr = self.track
        return (self.x_wheel_rel, self.rail_index, tr.h, tr.nodes_per_rail, tr.epb, tr.block, tr.rail_block,
                tr._shape_coefficients)

    def rail_prediction(self, idx):
        """The rail DOFs under the wheels u[idx], u̇[idx], ü[idx] (8, 10) at t_n and their Taylor
        prediction to t_{n+1}: u + Δt u̇ + Δt²/2 ü and u̇ + Δt ü."""
        return _rail_prediction(self.u, self.v, self.acc, idx, self.dt)

    def wheel_kinematics(self, q, qd, z_offset, ui, vi, interp) -> WheelKinematics:
        """Each wheel's wheelset motion [y, z, φ, β, ψ] from the vehicle state (q, q̇) and the rail
        centre line (w, v, φ and rates) at its contact section from the gathered rail DOFs ui = u[idx],
        vi = u̇[idx]; z_offset (4,): the wheelsets' heights at rest."""
        _, Nw, Nv, Nphi = interp
        k = _wheel_motion(q, qd, z_offset, self.wheel_dofs, Nw, Nv, Nphi, ui, vi)
        return WheelKinematics(*k, speed=self.V, frame_yaw_rate=self.curve_terms()[1])

    def contact_constants(self, geo) -> ContactConstants:
        """Load-independent Hertz ellipse, exact Hertz coefficient and Kalker coefficients of contacts."""
        return contact_constants(geo, self.sc.youngs_modulus, self.sc.poisson, self.creep.coeffs)

    def contact_geometry(self, kin: WheelKinematics, irr):
        """Contact points per wheel and zone (with the contact kinematics ``geo.jacobian`` at them), the
        vertical gap including all motions and the contacts' offsets Δy from the rail centre lines [m]."""
        tp = self.sc.track
        de, phi_loc, de_table, de_max = _lateral_shift(kin.y, kin.roll, kin.rail_v, kin.rail_phi, irr["y"],
                                                       tp.head_height, self.R0)
        self.check_derailment(de, de_max)
        yaw_side = _yaw_to_rail(kin.yaw, *float_arrays(irr["y_x"], irr["y_rate_in"], shape=kin.yaw.shape), self.V)
        if self.is_3d and not self.cross_nominal:
            # the head moves as a whole with the uniform part r − c, and deforms with c w(s)
            geo = self.geometry.search(de, phi_loc, yaw_side, self.cross_w_grid, uniform=irr["r"] - irr["c"],
                                       amplitude=irr["c"])
            const = self.contact_constants(geo)
        else:
            geo, const = self.table.lookup(de_table, phi_loc)    # the rolled wheel, as the search has it
            geo.x_lead, geo.gap = trace_line(geo.gap, geo.delta, geo.radius, phi_loc, yaw_side)
            if self.cross_nominal:
                # r(x, s) = (r − c) + c w(s) at the unperturbed head's contact point s: a displacement there
                # (the contact point, angle and curvatures stay the smooth head's)
                w_s = self.irregularity.cross_weight(geo.s_rail)
                geo.gap = geo.gap - ((irr["r"] - irr["c"])[:, None] + irr["c"][:, None] * w_s)
        # the table's gap is over the unperturbed rail: its irregularity added (unless done above); the
        # rail's roll added to the gap as a rotation about its centre line (Δy φ_rail)
        gap, dy, arm_signed = _contact_gap(geo.gap, geo.arm, geo.e_wheel, irr["r"], not self.is_3d, kin.z,
                                           kin.rail_w, kin.rail_phi, self.b0, tp.rail_half_spacing)
        geo.const = const
        geo.const_tuple = (const.C11, const.C22, const.C23, const.C33)
        geo.jacobian = contact_point_jacobian(geo.radius, arm_signed, geo.x_lead, kin.roll, kin.yaw)
        return geo, gap, dy

    def hertz_coefficient(self, geo):
        """G [m/N^(2/3)] of each contact: Zhai's empirical law or exact Hertz from the curvatures."""
        if self.sc.normal_contact == "hertz-zhai":
            return zhai_coefficient(geo.radius, self.conical)
        return geo.const.G_exact

    def ellipse_and_creepages(self, kin, geo, N, irr, dy, given=None):
        """Contact ellipse semi-axes a, b at the normal forces N, and the creepages (ξ, η, φ) (or the
        ``given`` ones, from contacts_at)."""
        c = geo.const
        a, b = _ellipse_axes(c.a_unit, c.b_unit, np.asarray(N, float))
        if given is not None:
            return (a, b, *given)
        xi, eta, spin = creepages(kin, geo.jacobian, geo.delta, self.r_roll, dy, self.sc.track.head_height,
                                  irr["r_x"], irr["r_rate_in"], self.sc.creep_speed_floor)
        return a, b, xi, eta, spin

    # the fields of the contact table that _table_contact reads (ContactPoints, then ContactConstants)
    TABLE_FIELDS = ("gap", "arm", "e_wheel", "delta", "radius", "x_lead", "a_unit", "b_unit")

    @property
    def table_contact_ready(self) -> bool:
        """Whether the contacts come from the table alone (no 3-D irregularity across the head): then one
        compiled call (_table_contact) gives what wheel_kinematics, contact_geometry and
        ellipse_and_creepages give one by one."""
        return not self.is_3d and self.table.has_constants

    def table_contact_arguments(self):
        """The constant arguments of _table_contact: the table and its field indices, track and wheel
        geometry, speeds (built once; the order of the kernel's signature)."""
        if getattr(self, "_table_args", None) is None:
            tb, tp = self.table, self.sc.track
            names = tb.names + tuple(ContactConstants.__dataclass_fields__)
            fields = np.array([names.index(k) for k in self.TABLE_FIELDS], dtype=np.int64)
            self._table_args = (tb.stack, tb.de0, tb.step, tb.roll0, tb.roll_step, fields, tp.head_height,
                                self.R0, self.b0, tp.rail_half_spacing, self.V, self.V_creep, self.r_roll)
        return self._table_args

    def table_geometry(self, values, J, J_omega):
        """ContactPoints of the contacts (with their ContactConstants and kinematics attached, as
        contact_geometry gives them) from the interpolated table values (field, 8, 3) of _table_contact."""
        n_geo = self.table.n_geo
        geo = ContactPoints(*values[:n_geo])
        const = ContactConstants(*values[n_geo:])
        geo.const = const
        geo.const_tuple = (const.C11, const.C22, const.C23, const.C33)
        geo.jacobian = (J, J_omega)
        return geo

    def contacts_at(self, q, qd, z_offset, ui, vi, interp, irr):
        """The wheels' kinematics, the contacts (ContactPoints with constants and kinematics), the gap and Δy at
        a state — and the creepages (ξ, η, φ) where they come with it, else None: one compiled call
        (_table_contact) where the contact table gives the contacts, else wheel_kinematics and contact_geometry
        (the same steps). The set-up's static solutions use it: the step kernels fuse the same code, so the
        set-up then loads one compiled library where it loaded six."""
        if not self.table_contact_ready:
            kin = self.wheel_kinematics(q, qd, z_offset, ui, vi, interp)
            geo, gap, dy = self.contact_geometry(kin, irr)
            return kin, geo, gap, dy, None
        _, Nw, Nv, Nphi = interp
        frame_yaw_rate = self.curve_terms()[1]
        k, de, de_max, values, gap, dy, J, J_omega, xi, eta, spin = _table_contact(
            q, qd, z_offset, self.wheel_dofs, Nw, Nv, Nphi, ui, vi, irr["r"], irr["y"], irr["y_x"], irr["y_rate_in"],
            irr["r_x"], irr["r_rate_in"], frame_yaw_rate, *self.table_contact_arguments())
        self.check_derailment(de, de_max)
        kin = WheelKinematics(*k, speed=self.V, frame_yaw_rate=frame_yaw_rate)
        return kin, self.table_geometry(values, J, J_omega), gap, dy, (xi, eta, spin)

    def check_derailment(self, de, de_max):
        """Derailment if a wheel's shift across its rail head de (8,) [m] leaves the contact table."""
        if de_max > self.de_limit:
            w = int(np.argmax(np.abs(de)))
            raise Derailment(f"at t = {self.t:.4f} s wheel {WHEEL_NAMES[w]} is {de[w] * 1e3:+.1f} mm across the rail "
                             f"(contact geometry covers ±{self.de_limit * 1e3:.0f} mm): it climbs or leaves the "
                             "rail — derailment; the model cannot continue")

    def normal_contact_forces(self, kin, geo, N, irr, dy, creepages_given=None):
        """Contact forces with the normal forces N only, and the creepages and ellipses the strategy
        needs to solve the creep forces itself (both do so implicitly)."""
        a, b, xi, eta, spin = self.ellipse_and_creepages(kin, geo, N, irr, dy, creepages_given)
        Fxi = Feta = Ms = np.zeros_like(N)
        fx, fy, fz = resolve_forces(N, Fxi, Feta, Ms, geo.delta)
        return ContactForces(N=N, Fxi=Fxi, Feta=Feta, Ms=Ms, fx=fx, fy=fy, fz=fz, xi=xi, eta=eta, spin=spin,
                             a=a, b=b, penetration=np.zeros_like(N))

    IRR_CHUNK = 2000     # internal steps of irregularity evaluated at once (wheel paths are known)

    def _build_frames(self):
        """The track-following frames on the scenario's layout plus the sampled one (if any)."""
        lay = self.layout
        if self.layout_samples.shape[0]:
            lay = CombinedLayout(lay, sampled_layout(self.layout_samples, lay.rail_spacing, self.layout_slopes))
        self.frame = None if lay.is_tangent else TrackFollowingFrame(self.vehicle, lay, self.V, self.sc.gyroscopic)
        self._curve_cache, self._curve_start = None, 0
        # a layout that grows with the inputs is evaluated step by step, the scenario's in chunks
        self._curve_chunk = 1 if self.layout_samples.shape[0] else self.IRR_CHUNK

    SAMPLES_BEHIND = 10.0    # m: track-geometry samples kept behind the trailing wheelset

    def drive_track_geometry(self, x: float, curvature: float, cant: float, curvature_slope: float,
                             cant_slope: float) -> None:
        """Track geometry from inputs: curvature [1/m] and cant [m] under the leading wheelset at track
        position x [m], held to first order ahead of it with their slopes [1/m², m/m]. Every body meets
        them when it passes x (delayed by its distance behind the leading wheelset); they add to the
        scenario's layout. Nothing is recorded while they are zero and none has been."""
        s = self.layout_samples
        if not s.shape[0] and curvature == 0.0 and cant == 0.0 and curvature_slope == 0.0 and cant_slope == 0.0:
            return
        row = np.array([[x, curvature, cant]])
        if s.shape[0] and x <= s[-1, 0] + 1e-9:
            s = np.vstack([s[:-1], row])                      # standing still: the latest sample replaces
        else:
            s = np.vstack([s, row])
        behind = self.x_c - self.half_span - self.SAMPLES_BEHIND
        first = max(int(np.searchsorted(s[:, 0], behind)) - 1, 0)
        self.layout_samples = s[first:]
        self.layout_slopes = np.array([curvature_slope, cant_slope])
        self._build_frames()

    def curve_terms(self):
        """The track-following frames' loads (N_DOF,) on the vehicle and the frame yaw rate V κ at each
        wheel (8,) [rad/s] at the current step (curving.TrackFollowingFrame); zeros on tangent track.
        Evaluated IRR_CHUNK steps at a time: the bodies' positions are known in advance."""
        if self.frame is None:
            return self._zero_load, self._zeros8
        k = self.n_steps - self._curve_start
        if self._curve_cache is None or not 0 <= k < self._curve_chunk:
            self._curve_start, k = self.n_steps, 0
            x_c = self.x_c0 + self.V * ((self.n_steps + np.arange(self._curve_chunk)) * self.dt)
            self._curve_cache = (self.frame.loads(x_c, self.dt), self.frame.wheel_yaw_rate(x_c, self.x_wheel_rel))
        return self._curve_cache[0][k], self._curve_cache[1][k]

    def track_plane_acceleration(self) -> float:
        """What the car body's frame adds to its relative lateral acceleration to make the non-compensated
        acceleration in the track plane, V² κ cos φ_t − g sin φ_t [m/s², right +], at its centre.

        Left out: the frame's roll acceleration H φ̈_t. A linear cant ramp's ends are kinks where the frame's
        roll rate jumps; the relative acceleration takes that impulse within one or two steps (a spike of
        ~20 m/s² at 2 ms, whose integral is the jump of H φ̇_t) and adding the step-averaged H φ̈_t does not
        cancel it under the generalized-α scheme's acceleration weighting. A 10 Hz low-pass (EN 12299,
        EN 14363 processing) removes it; see docs/MODEL.md, Curves."""
        if self.frame is None:
            return 0.0
        lay = self.frame.layout
        kappa, phi = float(lay.curvature(self.x_c)), float(lay.cant_angle(self.x_c))
        return self.V ** 2 * kappa * math.cos(phi) - G_ACC * math.sin(phi)

    def track_geometry_at(self, x):
        """Curvature [1/m] and cant [m] of the layout at track positions x."""
        if self.frame is None:
            return 0.0, 0.0
        return self.frame.layout.curvature(x), self.frame.layout.cant(x)

    def vehicle_preload(self) -> np.ndarray:
        """F0 (gravity and suspension preload) plus, on curved track, the frames' loads of this step."""
        return self.F0 if self.frame is None else self.F0 + self.curve_terms()[0]

    def irregularity_window(self, n: int) -> int:
        """The row of step ``n`` in the irregularity at the wheels, sampled IRR_CHUNK steps at a time
        (``_irr_cache``: r, r_x, r_xx, y, y_x, c, c_x, c_xx × (IRR_CHUNK, 8) from step ``_irr_start``; the
        wheels' paths are known), sampled anew from step n where the samples do not hold it. Rows from
        ``_irr_first_outside`` on have a wheel past the irregularity's range."""
        k = n - self._irr_start
        if self._irr_cache is None or not 0 <= k < self.IRR_CHUNK:
            self._irr_start = n
            steps = n + np.arange(self.IRR_CHUNK)
            x_c = self.x_c0 + self.V * (steps * self.dt)
            x = (x_c[:, None] + self.x_wheel_rel[None, :]).ravel()
            spl = self.irregularity.spline
            outside = ((x < spl.x_min) | (x > spl.x_max)).reshape(self.IRR_CHUNK, N_WHEELS).any(1)
            self._irr_first_outside = int(np.argmax(outside)) if outside.any() else self.IRR_CHUNK
            x = np.minimum(x, spl.x_max) if self.V > 0 else x
            smp = self.irregularity.sample(x, np.tile(IS_LEFT, self.IRR_CHUNK))
            self._irr_cache = np.stack([a.reshape(self.IRR_CHUNK, N_WHEELS) for a in
                                        (smp.r, smp.r_x, smp.r_xx, smp.y, smp.y_x, smp.c, smp.c_x, smp.c_xx)])
            k = 0
        return k

    # ---- compiled runs of many steps (the models' run_recorded) ---------------------------------
    def run_arguments(self):
        """The first arguments of a model's compiled run after its targets — step count, x_w0, the window's
        arrays (u, u̇, ü, f_prev), (x_c0, V, Δt, the window's shift point and step) and the irregularity's
        samples (run_samples) — or None where the run cannot start (the next step's irregularity row lies past
        the samples' range: step() raises there)."""
        if not (self.irregularity.is_zero or self.perfect_track):
            if self.irregularity_window(self.n_steps + 1) >= self._irr_first_outside:
                return None
        ga = self.track_stepper
        return (self.n_steps, self.x_w0, (self.u, self.v, self.acc, ga.f_prev),
                (self.x_c0, self.V, self.dt, self.L_window / 2 + self.a, self.a), self.run_samples())

    def run_samples(self) -> tuple:
        """A compiled run's irregularity (run_step_inputs'): the samples from irregularity_window, their first
        step and the first step past them (the chunk's end, or the first with a wheel past the range), whether
        they are held (all zero: row 0), and the host's inputs."""
        inp = self.inputs
        zero_irr = self.irregularity.is_zero or self.perfect_track
        if zero_irr:
            rows, start, end = self._zero_irregularity_row, 0, 0
        else:
            rows, start = self._irr_cache, self._irr_start
            end = start + min(self.IRR_CHUNK, self._irr_first_outside)
        return (rows, start, end, zero_irr, inp.zero_irregularity, inp.irr_z, inp.irr_y, inp.irr_z_rate,
                inp.irr_y_rate, inp.t_ref)

    def commit_run(self, n_steps: int, x_w0: float, window: tuple) -> None:
        """The time, window and track state a compiled run reached (as step() leaves them)."""
        self.n_steps, self.x_w0 = n_steps, x_w0
        self.t = n_steps * self.dt
        self.x_c = self.x_c0 + self.V * self.t
        self.u, self.v, self.acc, self.track_stepper.f_prev = window

    def irregularity_at_wheels(self):
        inp = self.inputs
        if self.irregularity.is_zero or self.perfect_track:
            z = self._zeros8
            s_r = s_rx = s_rxx = s_y = s_yx = s_c = s_cx = s_cxx = z
        else:
            k = self.irregularity_window(self.n_steps)
            if k >= self._irr_first_outside:             # a wheel has run past the irregularity's range
                self.irregularity.check_range(self.wheel_x())
            s_r, s_rx, s_rxx, s_y, s_yx, s_c, s_cx, s_cxx = self._irr_cache[:, k]
        # inputs: first-order hold (sample + rate × elapsed time), so that a displacement input changes
        # continuously inside a communication step — a held (staircase) input would kick the stiff contact
        if not inp.zero_irregularity:
            tau = self.t - inp.t_ref
            s_r = s_r + inp.irr_z + inp.irr_z_rate * tau
            s_y = s_y + inp.irr_y + inp.irr_y_rate * tau
        return {"r": s_r, "r_x": s_rx, "r_xx": s_rxx, "c": s_c, "c_x": s_cx, "c_xx": s_cxx, "y": s_y, "y_x": s_yx,
                "r_rate_in": inp.irr_z_rate, "y_rate_in": inp.irr_y_rate}

    def rail_forces(self, f: ContactForces, interp, dy) -> np.ndarray:
        """Generalised track load vector from the forces the wheels exert on the rails."""
        idx, Nw, Nv, Nphi = interp
        return _rail_load(f.fy, f.fz, dy, self.sc.track.head_height, idx, Nw, Nv, Nphi, self.track.n)

    def vehicle_load(self, f: ContactForces, geo) -> np.ndarray:
        gen = wheelset_generalised_forces(f, geo.jacobian, geo.delta)
        F = np.zeros(N_DOF)
        F[self.ws_dofs] = gen.ravel()
        F += self.act_map.T @ (-self.inputs.actuator)       # actuator pushes car body up (−z), bogie down
        return F

    def static_rest(self, approach):
        """Track deflection and wheel heights at rest under the static wheel loads (fixed point).

        ``approach(N, geo)``: normal approach of a contact loaded by N [m] (Hertz: G N^(2/3); a rigid
        contact: 0). Sets ``z_static`` (wheelset heights at rest, (4,)); returns the track deflection u,
        its load vector, the static normal forces N (8, 3) and the rail interpolation. Call with
        ``perfect_track`` set: the irregularity fades in after the start.
        """
        self.z_static = np.zeros(4)
        solver = self.track.static_solver()
        u = np.zeros(self.track.n)
        interp = self.rail_interpolation()
        idx = interp[0]
        zero = np.zeros(idx.shape)
        for _ in range(4):
            irr = self.irregularity_at_wheels()
            kin, geo, gap, dy, _ = self.contacts_at(np.zeros(N_DOF), np.zeros(N_DOF), np.zeros(4), u[idx], zero, interp,
                                                    irr)
            active = gap <= gap.min(axis=1, keepdims=True) + 1e-12
            cosd = np.cos(geo.delta)
            N = np.where(active, self.static_load / cosd, 0.0)
            pen = approach(N, geo)
            z_wheel = np.where(active, gap + pen / cosd, np.inf).min(axis=1)
            self.z_static = 0.5 * (z_wheel[0::2] + z_wheel[1::2])
            zeros = np.zeros_like(N)
            fx, fy, fz = resolve_forces(N, zeros, zeros, zeros, geo.delta)
            f = ContactForces(N=N, Fxi=zeros, Feta=zeros, Ms=zeros, fx=fx, fy=fy, fz=fz, xi=zeros, eta=zeros,
                              spin=zeros, a=zeros, b=zeros, penetration=zeros)
            load = self.rail_forces(f, interp, dy)
            u = solver.solve(load)
        return u, load, N, interp

    RAIL_OUTPUT_KEYS = ("rail_az_ws1_L", "rail_ay_ws1_L", "rail_w_ws1_L")

    def rail_outputs(self, interp, rail_w_ws1_L: float) -> np.ndarray:
        """Rail outputs under wheelset 1, left (RAIL_OUTPUT_KEYS): vertical and lateral acceleration (of
        the current track state) and the given vertical displacement there [m/s², m]."""
        idx, Nw, Nv, _ = interp
        return _rail_outputs(Nw, Nv, idx, self.acc, rail_w_ws1_L)

    # ---- outputs ---------------------------------------------------------------------------
    def record(self, f, geo, irr, rail, a_irr=None):
        """Keep what the outputs need; they are computed only when read (see ``output_rows``, ``last``).

        ``rail``: the rail outputs (rail_outputs); ``a_irr`` (8,): the irregularity acceleration at the
        contact points, d²r/dt² [m/s², up +]; by default V² r_xx (a 2-D irregularity under a contact
        point that keeps its place on the head).
        """
        self._raw_store = (f, geo, self.V ** 2 * irr["r_xx"] if a_irr is None else a_irr, rail)
        self._rows = self._last = None

    def record_table(self, values, J, J_omega, contact, penetration, rail, a_irr):
        """``record`` for a step whose contacts came from the table in one compiled call: its arrays as
        they are — the table values (field, 8, 3), J, Jω, the contact outputs (12, 8, 3) in the order of
        ContactForces' fields but the penetration (8, 3) — so that reading the outputs takes rows of them
        and the ContactForces and ContactPoints objects are built only where something asks for them
        (``_raw``)."""
        self._raw_store = ("table", values, J, J_omega, contact, penetration, a_irr, rail)
        self._rows = self._last = None

    @property
    def _raw(self):
        """(ContactForces, ContactPoints, a_irr, rail outputs) of the last step, or None."""
        st = self._raw_store
        if st is not None and st[0] == "table":
            _, values, J, J_omega, contact, penetration, a_irr, rail = st
            f = ContactForces(*contact, penetration=penetration)
            st = self._raw_store = (f, self.table_geometry(values, J, J_omega), a_irr, rail)
        return st

    def output_rows(self):
        """Outputs of the last step as arrays: per-wheel rows (21, 8) in the order of WHEEL_OUTPUT_KEYS,
        H per wheelset (4,), the rail outputs (3,) (RAIL_OUTPUT_KEYS)."""
        if self._rows is None:
            st = self._raw_store
            if st[0] == "table":
                _, values, _, _, c, penetration, a_irr, rail = st
                table, H = table_wheel_outputs(c, values, self._output_table_fields, penetration, self.static_load,
                                               a_irr)
            else:
                f, geo, a_irr, rail = st
                table, H = wheel_outputs(f, geo, self.static_load, a_irr)
            self._rows = (table, H, rail)
        return self._rows

    @property
    def _output_table_fields(self):
        """The table's field indices of e_wheel, s_rail, δ and the rolling radius (the outputs' geometry)."""
        fields = getattr(self, "_output_fields", None)
        if fields is None:
            names = self.table.names
            fields = self._output_fields = tuple(names.index(k) for k in ("e_wheel", "s_rail", "delta", "radius"))
        return fields

    @property
    def last(self) -> dict:
        """Outputs of the last step by name: "wheel" {key: (8,)} (WHEEL_OUTPUT_KEYS), "H" (4,), the rail
        outputs (RAIL_OUTPUT_KEYS), and "wheel_table" (21, 8), the per-wheel values as rows."""
        if self._last is None:
            table, H, rail = self.output_rows()
            self._last = {"wheel": dict(zip(WHEEL_OUTPUT_KEYS, table)), "H": H, "wheel_table": table,
                          **dict(zip(self.RAIL_OUTPUT_KEYS, rail.tolist()))}
        return self._last

    @last.setter
    def last(self, value: dict):
        self._last = value
        self._rows = ((value["wheel_table"], value["H"], np.array([value[k] for k in self.RAIL_OUTPUT_KEYS]))
                      if "wheel_table" in value else None)


def _copied(v):
    return v.copy() if isinstance(v, np.ndarray) else v


def _copy_last(last: dict) -> dict:
    out = {}
    for k, v in last.items():
        out[k] = {kk: vv.copy() for kk, vv in v.items()} if isinstance(v, dict) else _copied(v)
    return out


@kernel
def _rail_prediction(u, v, acc, idx, dt):
    """u[idx], v[idx], acc[idx] and u_pred = u + Δt v + Δt²/2 a, v_pred = v + Δt a there (each (8, 10))."""
    n_w, n_d = idx.shape
    ui, vi, ai = np.empty((n_w, n_d)), np.empty((n_w, n_d)), np.empty((n_w, n_d))
    u_pred, v_pred = np.empty((n_w, n_d)), np.empty((n_w, n_d))
    for w in range(n_w):
        for p in range(n_d):
            j = idx[w, p]
            ui[w, p], vi[w, p], ai[w, p] = u[j], v[j], acc[j]
            u_pred[w, p] = ui[w, p] + dt * vi[w, p] + 0.5 * dt * dt * ai[w, p]
            v_pred[w, p] = vi[w, p] + dt * ai[w, p]
    return ui, vi, ai, u_pred, v_pred


@kernel
def _lateral_shift(y, roll, rail_v, rail_phi, irr_y, head_height, R0):
    """Each wheel's shift de (8,) across its rail head (towards the track centre +), the wheelset roll
    in the wheel's frame φ_loc (8,), the shift of the unrolled wheel de − R0 φ_loc at which a table of
    contact points is read (the roll about the contact point), and max |de|: from the wheelset y, φ and
    the rail head's lateral position (centre line + h φ_rail + alignment irregularity) [m, rad]."""
    n = y.size
    de, phi_loc, de_table = np.empty(n), np.empty(n), np.empty(n)
    de_max = 0.0
    for w in range(n):
        de[w] = SIGMA[w] * (y[w] - (rail_v[w] + head_height * rail_phi[w] + irr_y[w]))
        phi_loc[w] = SIGMA[w] * roll[w]
        de_table[w] = de[w] - R0 * phi_loc[w]
        de_max = max(de_max, abs(de[w]))
    return de, phi_loc, de_table, de_max


@kernel
def _contact_gap(gap_geometry, arm, e_wheel, irr_r, from_table, z, rail_w, rail_phi, b0, rail_half_spacing):
    """Vertical gap (8, 3) of each contact including all motions, the contact's offset Δy from the
    rail centre line and its signed arm (track-frame y from the wheelset centre) [m].

    gap = gap_geometry (of the rolled wheel; − r for a table over the unperturbed rail) − z_wheelset
    + w_rail + Δy φ_rail: the rail surface under the contact moves with the centre line and its roll."""
    n_w, n_z = gap_geometry.shape
    gap, dy, arm_signed = np.empty((n_w, n_z)), np.empty((n_w, n_z)), np.empty((n_w, n_z))
    for w in range(n_w):
        for c in range(n_z):
            g = gap_geometry[w, c]
            if from_table:
                g = g - irr_r[w]
            dy[w, c] = Y_SIDE[w] * (b0 - e_wheel[w, c] - rail_half_spacing)
            gap[w, c] = g - z[w] + rail_w[w] + dy[w, c] * rail_phi[w]
            arm_signed[w, c] = Y_SIDE[w] * arm[w, c]
    return gap, dy, arm_signed


@kernel
def _wheel_motion(q, qd, z_offset, wheel_dofs, Nw, Nv, Nphi, ui, vi):
    """Rows (15, 8) of WheelKinematics per wheel: y, ẏ, z (+ z_offset of its wheelset), ż, φ, φ̇, β̇, ψ,
    ψ̇ of its wheelset, then the rail centre line w, ẇ, v, v̇, φ, φ̇ at its contact section (shape-function
    rows (8, 10) times the element DOFs ui, vi (8, 10))."""
    n, n_d = Nw.shape
    k = np.zeros((15, n))
    for w in range(n):
        d = wheel_dofs[w]
        k[0, w], k[1, w] = q[d[0]], qd[d[0]]
        k[2, w], k[3, w] = q[d[1]] + z_offset[w // 2], qd[d[1]]
        k[4, w], k[5, w] = q[d[2]], qd[d[2]]
        k[6, w] = qd[d[3]]
        k[7, w], k[8, w] = q[d[4]], qd[d[4]]
        for j in range(n_d):
            k[9, w] += Nw[w, j] * ui[w, j]
            k[10, w] += Nw[w, j] * vi[w, j]
            k[11, w] += Nv[w, j] * ui[w, j]
            k[12, w] += Nv[w, j] * vi[w, j]
            k[13, w] += Nphi[w, j] * ui[w, j]
            k[14, w] += Nphi[w, j] * vi[w, j]
    return k


@kernel
def _yaw_to_rail(yaw, irr_y_x, irr_y_rate, speed):
    """Each wheel's yaw relative to its rail in the side frame (8,) [rad]: σ (ψ − the rail's plan angle),
    the alignment's slope ∂y/∂x under the wheel plus, for an input irregularity, its rate over V (a track
    geometry the wheel runs over at V; at standstill no angle)."""
    n = yaw.size
    out = np.empty(n)
    for w in range(n):
        rail_angle = irr_y_x[w] + (irr_y_rate[w] / speed if speed > 0.0 else 0.0)
        out[w] = SIGMA[w] * (yaw[w] - rail_angle)
    return out


@kernel
def _table_contact(q, qd, z_offset, wheel_dofs, Nw, Nv, Nphi, ui, vi, irr_r, irr_y, irr_y_x, irr_y_rate, irr_r_x,
                   irr_r_rate, frame_yaw_rate, stack, de0, de_step, roll0, roll_step, fields, head_height, R0, b0,
                   rail_half_spacing, speed, V_ref, r_roll):
    """The contacts of the eight wheels from the contact table in one call — what wheel_kinematics,
    contact_geometry (table path: no 3-D irregularity across the head) and ellipse_and_creepages do one
    by one: wheel motion (_wheel_motion), shift across the head (_lateral_shift), the table read at the
    rolled wheel (_interpolate_table), the contact moved onto the yawed wheel's trace line (trace_line, at
    the yaw relative to the rail: _yaw_to_rail), the gap with all motions (_contact_gap), the contact kinematics
    (contact_point_jacobian) and the creepages (_creepages). ``fields``: the table's indices of
    VehicleTrackSystem.TABLE_FIELDS. Returns the WheelKinematics rows (15, 8), the shifts de (8,) and
    max |de|, the table values (field, 8, 3), gap, Δy, J, Jω, ξ, η, φ."""
    k = _wheel_motion(q, qd, z_offset, wheel_dofs, Nw, Nv, Nphi, ui, vi)
    de, phi_loc, de_table, de_max = _lateral_shift(k[0], k[4], k[11], k[13], irr_y, head_height, R0)
    f_gap, f_arm, f_e, f_delta, f_radius, f_lead = fields[0], fields[1], fields[2], fields[3], fields[4], fields[5]
    values = _interpolate_table(stack, de0, de_step, roll0, roll_step, de_table, phi_loc, f_gap, f_arm, f_delta)
    # the table holds unyawed wheels: the yaw relative to the rail puts the contact on the trace line
    x_lead, gap_yawed = trace_line(values[f_gap], values[f_delta], values[f_radius], phi_loc,
                                   _yaw_to_rail(k[7], irr_y_x, irr_y_rate, speed))
    values[f_lead, :, :] = x_lead
    values[f_gap, :, :] = gap_yawed
    gap, dy, arm_signed = _contact_gap(values[f_gap], values[f_arm], values[f_e], irr_r, True, k[2], k[9], k[13],
                                       b0, rail_half_spacing)
    J, J_omega = contact_point_jacobian(values[f_radius], arm_signed, values[f_lead], k[4], k[7])
    xi, eta, spin = _creepages(speed, V_ref, r_roll, k[0], k[1], k[3], k[5], k[6], k[8], frame_yaw_rate, J, J_omega,
                               values[f_delta], dy, head_height, k[12], k[10], k[14], irr_r_x, irr_r_rate)
    return k, de, de_max, values, gap, dy, J, J_omega, xi, eta, spin


@kernel
def _ellipse_axes(a_unit, b_unit, N):
    """Hertz ellipse semi-axes a, b (8, 3) [m] at the normal forces N [N]: the unit ellipse × N^(1/3)
    (N below 1 N taken as 1 N, so that an open contact keeps a finite ellipse)."""
    n_w, n_z = N.shape
    a, b = np.empty((n_w, n_z)), np.empty((n_w, n_z))
    for w in range(n_w):
        for z in range(n_z):
            scale = np.cbrt(max(N[w, z], 1.0))
            a[w, z], b[w, z] = a_unit[w, z] * scale, b_unit[w, z] * scale
    return a, b


# ---- what a compiled run of many steps does per step besides the model's step (both models' _..._table_run) ----


@kernel
def _shifted(arr, block):
    """arr moved ``block`` entries towards its start, zeros behind (the track window one bay forward)."""
    out = np.zeros(arr.size)
    out[:arr.size - block] = arr[block:]
    return out


@kernel
def run_window(u, v, acc, f_prev, x_c, x_w0, shift_at, a_sleeper, block):
    """VehicleTrackSystem.shift_window's shift (and a compiled run's): the window moved one bay (``a_sleeper`` [m], ``block``
    DOFs) while x_c − x_w0 ≥ ``shift_at`` (new arrays where it moves); returns u, u̇, ü, f_prev and x_w0."""
    while x_c - x_w0 >= shift_at:
        u, v, acc, f_prev = _shifted(u, block), _shifted(v, block), _shifted(acc, block), _shifted(f_prev, block)
        x_w0 += a_sleeper
    return u, v, acc, f_prev, x_w0


@kernel
def run_empty_record(n_w, n_z):
    """A compiled run's record of its last step before it takes one (table values, J, Jω, contact outputs,
    penetration, rail outputs, a_irr; all zero: the caller keeps its own record where no step is taken)."""
    return (np.zeros((1, n_w, n_z)), np.zeros((n_w, n_z, 3, 5)), np.zeros((n_w, 3, 5)), np.zeros((12, n_w, n_z)),
            np.zeros((n_w, n_z)), np.zeros(3), np.zeros(n_w))


@kernel
def run_samples_hold(samples, n):
    """Whether a compiled run's irregularity samples (VehicleTrackSystem.run_samples) hold step n."""
    irr_held, irr_end = samples[3], samples[2]
    return irr_held or n < irr_end


@kernel
def run_step_inputs(n, window, x_w0, timing, samples, block):
    """What a compiled run's step n takes besides the model's state, as step() makes it: x_c = x_c0 + V t at
    t = n Δt (``timing`` = x_c0, V, Δt, the window's shift point and step: VehicleTrackSystem.run_arguments),
    the window (run_window) and the irregularity at the wheels (VehicleTrackSystem.irregularity_at_wheels):
    the samples' row n − irr_start (row 0 where held), plus the host's first-order hold (value + rate ×
    (t − t_ref)) unless its inputs are zero. Returns x_c, the window arrays, x_w0, what a table step takes of
    the irregularity — (r, y, ∂y/∂x, the y input's rate, ∂r/∂x, the r input's rate) — and a_irr = V² ∂²r/∂x² (8,)."""
    x_c0, V, dt, shift_at, a_sleeper = timing
    irr_rows, irr_start, irr_end, irr_held, inputs_zero, irr_z, irr_y, irr_z_rate, irr_y_rate, t_ref = samples
    t = n * dt
    x_c = x_c0 + V * t
    u, v, acc, f_prev = window
    u, v, acc, f_prev, x_w0 = run_window(u, v, acc, f_prev, x_c, x_w0, shift_at, a_sleeper, block)
    irr = irr_rows[:, 0 if irr_held else n - irr_start]
    r, y = irr[0].copy(), irr[3].copy()
    if not inputs_zero:
        tau = t - t_ref
        for w in range(r.size):
            r[w] = r[w] + irr_z[w] + irr_z_rate[w] * tau
            y[w] = y[w] + irr_y[w] + irr_y_rate[w] * tau
    V2 = V ** 2
    a_irr = np.empty(r.size)
    for w in range(r.size):
        a_irr[w] = V2 * irr[2, w]
    return x_c, (u, v, acc, f_prev), x_w0, (r, y, irr[4].copy(), irr_y_rate, irr[1].copy(), irr_z_rate), a_irr


@kernel
def run_record(k, contact, values, output_fields, penetration, static_load, a_irr, rail, q, qd, qdd, x_c, wheel_table,
               H_out, rail_out, motion_out, x_c_out):
    """A compiled run's outputs at target k, in row k: output_rows' per-wheel table and H from the step's record
    (table_wheel_outputs), the rail outputs, q, q̇, q̈ and x_c. Records nothing and returns False where q is not
    finite (advance_to's check: the step-by-step path then raises)."""
    q_sum = 0.0
    for i in range(q.size):
        q_sum += q[i]
    if not math.isfinite(q_sum):
        return False
    table, H = table_wheel_outputs(contact, values, output_fields, penetration, static_load, a_irr)
    wheel_table[k] = table
    H_out[k] = H
    rail_out[k] = rail
    motion_out[k, 0], motion_out[k, 1], motion_out[k, 2] = q, qd, qdd
    x_c_out[k] = x_c
    return True


@kernel
def _rail_outputs(Nw, Nv, idx, acc, rail_w_ws1_L):
    """VehicleTrackSystem.rail_outputs: the rail's vertical and lateral acceleration under wheel 1 L from the
    track accelerations ``acc``, and the given vertical displacement (3,)."""
    rail = np.zeros(3)
    for p in range(idx.shape[1]):
        rail[0] += Nw[0, p] * acc[idx[0, p]]
        rail[1] += Nv[0, p] * acc[idx[0, p]]
    rail[2] = rail_w_ws1_L
    return rail


@kernel
def _rail_load(fy, fz, dy, head_height, idx, Nw, Nv, Nphi, n_dof):
    """Generalised track load (n_dof,) from the forces (fy, fz) (8, 3) the rails exert on the wheels:
    the rail takes −f at the contact, Δy from its centre line and h above it (M_x = Δy F_z − z F_y)."""
    load = np.zeros(n_dof)
    for k in range(fy.shape[0]):
        Fz, Fy, Mx = 0.0, 0.0, 0.0
        for z in range(fy.shape[1]):
            Fz -= fz[k, z]                        # on the rail, down +
            Fy -= fy[k, z]
            Mx -= dy[k, z] * fz[k, z]
        Mx += head_height * Fy
        for j in range(Nw.shape[1]):
            load[idx[k, j]] += Nw[k, j] * Fz + Nv[k, j] * Fy + Nphi[k, j] * Mx
    return load
