"""Stepping simulator: ``Simulator(scenario).advance_to(t, inputs)``; ``simulate(scenario)`` for runs.

The internal step Δt is the scenario's ``dt`` and independent of the caller's step: ``advance_to(t)``
takes internal steps up to the last internal grid point at or before t (so any communication step,
regular or not, works; outputs are those of that grid point, at most Δt behind t; a rigid-contact step
never uses inputs extrapolated beyond the host's last communication step). External inputs are held
sampled at each call (a communication point) and applied as a first-order hold over the call: value
plus rate × elapsed time, the rate being the backward difference to the previous call. That is how an
irregularity supplied by another FMU gets its time derivative (FMI binaries of pythonfmu cannot take
input derivatives), and it keeps a displacement input continuous inside a step.
"""
from __future__ import annotations

import math
import sys
import time
import warnings
from typing import Mapping

import numpy as np

from .config import MAX_CANT, MIN_RADIUS, ConfigError, Scenario, load_scenario
from .physics.compiled import kernel
from .physics.coupled_system import ExternalInputs, ModelBreakdown
from .physics.constraint_coupling import ConstraintCoupledModel
from .physics.hertz_coupling import HertzCoupledModel
from .outputs import OUTPUT_NAMES, PER_WHEEL_KEYS
from .physics.vehicle import dof
from .physics.wheel_rail import WHEEL_NAMES, WHEEL_OUTPUT_KEYS

INPUT_NAMES = ([f"{w}.irr_z" for w in WHEEL_NAMES] + [f"{w}.irr_y" for w in WHEEL_NAMES]
               + [f"bogie{b}.{s}.F_act" for b in (1, 2) for s in ("L", "R")] + ["track.curvature", "track.cant"])
_I_ACT = slice(2 * len(WHEEL_NAMES), 2 * len(WHEEL_NAMES) + 4)
_I_CURVATURE, _I_CANT = len(INPUT_NAMES) - 2, len(INPUT_NAMES) - 1


class SimulationError(RuntimeError):
    """The model cannot continue (diverged, left its irregularity range, invalid input)."""


def build_model(scenario: Scenario, profile: bool = False):
    if scenario.contact_model == "hertz":
        return HertzCoupledModel(scenario, profile)
    if scenario.contact_model == "constraint":
        return ConstraintCoupledModel(scenario, profile)
    raise ConfigError(f"{scenario.source}: contact_model '{scenario.contact_model}' is not available")


class CreepRegularisationWarning(UserWarning):
    """The run is slower than the scenario's creep_speed_floor: creepages are referred to the floor."""


class ContactChatterWarning(UserWarning):
    """A rigid contact's vertical force alternated from step to step by more than the static wheel load:
    the step under-resolves an impact (flange, landing), and the raw peaks there depend on Δt."""


CHATTER_ALTERNATIONS = 3    # alternations of a wheel's Q per run from which simulate() warns


def contact_chatter(result: np.ndarray, static_load: float) -> dict[str, tuple[int, float, float]]:
    """Wheels whose vertical force Q [N] alternates from sample to sample: per wheel name, (alternations,
    time of the first [s], largest Q [N]). An alternation at sample k: Q changes by more than
    ``static_load`` [N] from k − 1 to k and back by more than that from k to k + 1 (a rigid contact closing,
    opening, closing — or its force swinging between two contact points). Recorded every step, the
    constraint model shows none on example1–4, the default and curve_r600 at 2 ms, 5–21 in a lateral
    kick into the flange, 3 in the deepest pit jumps of example 3's map (README, Known behaviour)."""
    out = {}
    t = result["time"]
    for wheel in WHEEL_NAMES:
        Q = result[f"{wheel}.Q"]
        d = np.diff(Q)
        alternating = (d[1:] * d[:-1] < 0.0) & (np.minimum(np.abs(d[1:]), np.abs(d[:-1])) > static_load)
        n = int(np.count_nonzero(alternating))
        if n:
            out[wheel] = (n, float(t[1 + int(np.argmax(alternating))]), float(Q.max()))
    return out


def _warn_on_contact_chatter(result: np.ndarray, static_load: float) -> None:
    chatter = {w: c for w, c in contact_chatter(result, static_load).items() if c[0] >= CHATTER_ALTERNATIONS}
    if chatter:
        worst = max(chatter, key=lambda w: chatter[w][0])
        n, t0, q_max = chatter[worst]
        others = ", ".join(w for w in chatter if w != worst)
        warnings.warn(f"{worst}: the rigid contact's vertical force alternated from step to step by more than the "
                      f"static wheel load {n} times from t = {t0:.3f} s (Q up to {q_max / 1e3:.0f} kN)"
                      + (f"; also {others}" if others else "") + ": the step under-resolves an impact (a flange "
                      "impact, a landing after a wheel jump), so raw peaks of Q and Y there depend on dt (README, "
                      "Known behaviour: in a flange impact the 2 m-filtered Y held within ~3 % of the Hertz model "
                      "at dt <= 0.5 ms, 12-45 % above it at 2 ms)",
                      ContactChatterWarning, stacklevel=3)


class Simulator:
    """A vehicle–track model advanced from outside, with named inputs and outputs."""

    def __init__(self, scenario: Scenario, profile: bool = False):
        if scenario.speed < scenario.creep_speed_floor:
            warnings.warn(f"speed {scenario.speed:.3g} m/s is below creep_speed_floor = {scenario.creep_speed_floor:g} "
                          "m/s: the creepages are divided by the floor, not by the speed (creep theory has no "
                          "standstill), so they are smaller than the kinematic ones by V/floor",
                          CreepRegularisationWarning, stacklevel=2)
        self.scenario = scenario
        self.model = build_model(scenario, profile)
        self.dt = scenario.dt
        self._inputs = np.zeros(len(INPUT_NAMES))
        self._inputs_prev = np.zeros(len(INPUT_NAMES))
        self._t_inputs_prev = 0.0
        self._inputs_held = False              # the model holds _inputs_prev with zero rate
        self._inputs_changed = False           # set_inputs was called since the inputs were last applied
        self._t_host = 0.0          # the caller's current communication point (last target time)

    @property
    def time(self) -> float:
        return self.model.t

    def set_inputs(self, values: Mapping[str, float]) -> None:
        for k, v in values.items():
            if k not in _INPUT_INDEX:
                raise ConfigError(f"unknown input '{k}'")
            if not math.isfinite(v):
                raise SimulationError(f"input '{k}' is not finite ({v})")
            if k == "track.curvature" and abs(v) > 1.0 / MIN_RADIUS:
                raise SimulationError(f"input 'track.curvature' = {v:g} 1/m is a radius under {MIN_RADIUS:g} m")
            if k == "track.cant" and abs(v) > MAX_CANT:
                raise SimulationError(f"input 'track.cant' = {v:g} m exceeds ±{MAX_CANT:g} m (in metres: 150 mm is 0.150)")
        for k, v in values.items():
            self._inputs[_INPUT_INDEX[k]] = float(v)
        self._inputs_changed = True

    def _apply_inputs(self):
        """Inputs set at the caller's communication point t_k hold over [t_k, t_k+1) as first-order
        holds: the value plus the backward-difference rate (u_k − u_{k−1}) / (t_k − t_{k−1}) times the
        time elapsed since t_k (the caller's time, not the internal grid's: with Δt larger than the
        communication step, the grid point reached may lie up to Δt/2 from it)."""
        t_k = self._t_host
        h = t_k - self._t_inputs_prev
        changed = self._inputs_changed and not np.array_equal(self._inputs, self._inputs_prev)
        self._inputs_changed = False
        if self._inputs_held and not changed:
            return                             # unchanged, and held with zero rate: nothing to update
        rate = (self._inputs - self._inputs_prev) / h if h > 0 else np.zeros_like(self._inputs)
        self._inputs_held = not rate.any()
        n = len(WHEEL_NAMES)
        self.model.inputs = ExternalInputs(irr_z=self._inputs[:n].copy(), irr_y=self._inputs[n:2 * n].copy(),
                                           irr_z_rate=rate[:n], irr_y_rate=rate[n:2 * n],
                                           actuator=self._inputs[_I_ACT].copy(), t_ref=t_k)
        # track geometry under the leading wheelset at t_k, held to first order along the track
        V = self.scenario.speed
        per_m = 1.0 / V if V > 0 else 0.0
        self.model.drive_track_geometry(self.scenario.start_x + V * t_k, self._inputs[_I_CURVATURE],
                                        self._inputs[_I_CANT], rate[_I_CURVATURE] * per_m, rate[_I_CANT] * per_m)

    def advance_to(self, t: float, inputs: Mapping[str, float] | None = None) -> None:
        """Advance to the last internal grid point at or before t [s], inputs held over the interval."""
        if not math.isfinite(t):
            raise SimulationError(f"target time {t} is not finite")
        if inputs:
            self.set_inputs(inputs)
        # the last grid point at or before t (to rounding: 1e-6 Δt, so that hosts whose time sums differ
        # in the last bits step identically): a step to t_{n+1} is taken once the host has reached it,
        # so inputs are never extrapolated more than one communication step
        n_target = int(math.floor(t / self.dt + 1e-6))
        if n_target < self.model.n_steps:
            raise SimulationError(f"cannot go back in time: at t = {self.time} s, asked for {t} s")
        self._communication_point()
        try:
            if n_target - self.model.n_steps > 1 and getattr(self.model, "compiled_run_ready", False):
                self._run_compiled_to(n_target)
            while self.model.n_steps < n_target:       # all of them, or what the compiled run left
                self.model.step()
        except ModelBreakdown as exc:
            raise SimulationError(str(exc)) from None
        self._t_host = max(self._t_host, float(t))
        if not math.isfinite(float(np.add.reduce(self.model.q))):      # NaN or inf anywhere in q
            raise SimulationError(f"the model diverged at t = {self.time:.6f} s (dt = {self.dt} s too large "
                                  f"for the {self.scenario.contact_model} model?)")

    RECORD_CHUNK = 500     # targets per compiled call of record_outputs (its buffers' rows)

    def record_outputs(self, times: np.ndarray, rows: np.ndarray, progress: Progress | None = None) -> None:
        """For each k: advance_to(times[k]), then rows[k] = output_vector() — how simulate() records a run.
        Where the model can (its run_recorded: table contacts on tangent track; for the constraint model
        Kalker's law) and the inputs are held, many steps and their outputs are one compiled call, with the same
        results to the bit; a target that call cannot reach (an error, the irregularity's samples' end)
        goes through advance_to, which then raises as it would have."""
        k, n = 0, len(times)
        if n and self.model.n_steps == 0:
            self._communication_point()          # the first, as advance_to: the inputs applied, then held
        while k < n:
            chunk = np.asarray(times[k:k + self.RECORD_CHUNK], dtype=float)
            compiled = self._compiled_recording(chunk)
            reached = self._record_compiled(chunk, rows[k:k + chunk.size]) if compiled else 0
            k += reached
            if reached < chunk.size:
                # target by target: the one the compiled call could not reach, or the chunk it could not take
                for _ in range(1 if compiled else chunk.size):
                    self.advance_to(times[k])
                    rows[k] = self.output_vector()
                    k += 1
            if progress is not None:
                progress.update(float(times[k - 1]))

    def _compiled_recording(self, times: np.ndarray) -> bool:
        """Whether targets ``times`` can be recorded in compiled calls: the model can, its inputs are
        applied and held (no set_inputs since), and the times are finite and rise beyond the host's time."""
        m = self.model
        return (getattr(m, "compiled_run_ready", False) and self._inputs_held
                and not self._inputs_changed and bool(np.isfinite(times).all()) and times[0] > self._t_host
                and bool((np.diff(times) > 0.0).all()))

    def _record_compiled(self, times: np.ndarray, rows: np.ndarray) -> int:
        m = self.model
        c = times.size
        targets = np.floor(times / self.dt + 1e-6).astype(np.int64)          # as advance_to's grid point
        wheel_table, H = np.empty((c, len(WHEEL_OUTPUT_KEYS), len(WHEEL_NAMES))), np.empty((c, 4))
        rail, motion, x_c = np.empty((c, 3)), np.empty((c, 3, m.q.size)), np.empty(c)
        reached = m.run_recorded(targets, wheel_table, H, rail, motion, x_c)
        if reached:
            _output_vectors(wheel_table, H, rail, motion, x_c, m.half_span, _PER_WHEEL_FLAT, m.carbody_sec_map,
                            m.carbody_bogie_point_map, m.i_y, m.i_yaw, _I_CARBODY_Z, _I_CARBODY_Y, rows, reached)
            # _communication_point's bookkeeping at each target (the inputs held: nothing else changes)
            self._t_inputs_prev = float(times[reached - 2]) if reached > 1 else self._t_host
            self._inputs_prev = self._inputs.copy()
            self._t_host = float(times[reached - 1])
        return reached

    def _run_compiled_to(self, n_target: int) -> None:
        """The steps of a communication step longer than Δt in one compiled call (run_recorded, one target; what
        it records there is not kept: output_vector reads the model's record of its last step). Where it
        stops short, advance_to's step() takes the rest."""
        buffers = getattr(self, "_one_target", None)
        if buffers is None:
            buffers = self._one_target = (np.empty((1, len(WHEEL_OUTPUT_KEYS), len(WHEEL_NAMES))), np.empty((1, 4)),
                                          np.empty((1, 3)), np.empty((1, 3, self.model.q.size)), np.empty(1))
        self.model.run_recorded(np.array([n_target], dtype=np.int64), *buffers)

    def _communication_point(self) -> None:
        """Every advance_to is a communication point: all inputs are sampled now (unchanged ones again)."""
        if self._t_host > self._t_inputs_prev or self.model.n_steps == 0:
            self._apply_inputs()
            self._inputs_prev = self._inputs.copy()
            self._t_inputs_prev = self._t_host

    def get_state(self) -> dict:
        """Everything needed to continue bit-identically (model state and input history)."""
        return {"model": self.model.get_state(), "inputs": self._inputs.copy(),
                "inputs_prev": self._inputs_prev.copy(), "t_inputs_prev": self._t_inputs_prev,
                "t_host": self._t_host}

    def set_state(self, st: dict) -> None:
        self.model.set_state(st["model"])
        self._inputs = st["inputs"].copy()
        self._inputs_prev = st["inputs_prev"].copy()
        self._t_inputs_prev = st["t_inputs_prev"]
        self._inputs_held = False
        self._t_host = st["t_host"]

    def checkpoint(self):
        """A cheap snapshot to undo an advance that failed (the model's state by reference, the input
        history by copy); unlike :meth:`get_state`, it is only valid for :meth:`restore` on this instance."""
        return (self.model.checkpoint(), self._inputs.copy(), self._inputs_prev.copy(), self._t_inputs_prev,
                self._inputs_held, self._inputs_changed, self._t_host)

    def restore(self, cp) -> None:
        model, inputs, prev, self._t_inputs_prev, self._inputs_held, self._inputs_changed, self._t_host = cp
        self.model.restore(model)
        self._inputs, self._inputs_prev = inputs.copy(), prev.copy()

    def outputs(self) -> dict[str, float]:
        return dict(zip(OUTPUT_NAMES, self.output_vector().tolist()))

    def output_vector(self) -> np.ndarray:
        """All outputs in the order of OUTPUT_NAMES (per wheel, then wheelsets, then the rest)."""
        m = self.model
        table, H, rail = m.output_rows()
        x_vehicle = m.x_c + m.half_span
        curvature, cant = m.track_geometry_at(x_vehicle)
        return _output_vector(table, _PER_WHEEL_FLAT, H, rail, m.q, m.qd, m.qdd, m.carbody_sec_map,
                              m.carbody_bogie_point_map, m.i_y, m.i_yaw, _I_CARBODY_Z, _I_CARBODY_Y, x_vehicle,
                              m.track_plane_acceleration(), float(curvature), float(cant), len(OUTPUT_NAMES))


@kernel
def _output_vectors(wheel_table, H, rail, motion, x_c, half_span, per_wheel_flat, sec_map, bogie_point_map, i_y,
                    i_yaw, i_carbody_z, i_carbody_y, rows, count):
    """rows[k] = Simulator.output_vector() for the first ``count`` targets a model's run_recorded
    recorded (its per-wheel tables, H, rail outputs, q, q̇, q̈ and x_c; tangent track: no curvature, cant or
    frame acceleration)."""
    for k in range(count):
        rows[k] = _output_vector(wheel_table[k], per_wheel_flat, H[k], rail[k], motion[k, 0], motion[k, 1],
                                 motion[k, 2], sec_map, bogie_point_map, i_y, i_yaw, i_carbody_z, i_carbody_y,
                                 x_c[k] + half_span, 0.0, 0.0, 0.0, rows.shape[1])


@kernel
def _matvec_into(A, x, out, start):
    """out[start:start + rows of A] = A x."""
    for k in range(A.shape[0]):
        v = 0.0
        for j in range(x.size):
            v += A[k, j] * x[j]
        out[start + k] = v


@kernel
def _output_vector(table, per_wheel_flat, H, rail, q, qd, qdd, sec_map, bogie_point_map, i_y, i_yaw, i_carbody_z,
                   i_carbody_y, x_vehicle, ay_frame, curvature, cant, n_out):
    """The outputs in the order of OUTPUT_NAMES: the per-wheel table (21, 8) wheel-major at
    ``per_wheel_flat``, then H, car body az/ay, the car body's vertical velocities at the secondary
    suspension (sec_map q̇), the rail outputs, x_vehicle, the car body's lateral acceleration in the track
    plane (q̈_y + the frame's ay_frame), curvature and cant, the car body accelerations above the bogies
    (bogie_point_map q̈), the wheelsets' y and yaw."""
    out = np.empty(n_out)
    flat = table.ravel()
    n_w = per_wheel_flat.size
    for k in range(n_w):
        out[k] = flat[per_wheel_flat[k]]
    r = n_w
    for k in range(H.size):
        out[r + k] = H[k]
    out[r + 4], out[r + 5] = qdd[i_carbody_z], qdd[i_carbody_y]
    _matvec_into(sec_map, qd, out, r + 6)
    for k in range(3):
        out[r + 10 + k] = rail[k]
    out[r + 13] = x_vehicle
    out[r + 14] = qdd[i_carbody_y] + ay_frame
    out[r + 15], out[r + 16] = curvature, cant
    _matvec_into(bogie_point_map, qdd, out, r + 17)
    for k in range(4):
        out[r + 21 + 2 * k] = q[i_y[k]]
        out[r + 22 + 2 * k] = q[i_yaw[k]]
    return out


_INPUT_INDEX = {name: i for i, name in enumerate(INPUT_NAMES)}
# the per-wheel outputs (wheel-major, PER_WHEEL_KEYS per wheel) as positions in the flat (21, 8) table
_PER_WHEEL_FLAT = np.array([WHEEL_OUTPUT_KEYS.index(k) * len(WHEEL_NAMES) + w
                            for w in range(len(WHEEL_NAMES)) for k in PER_WHEEL_KEYS])
_I_CARBODY_Z, _I_CARBODY_Y = dof("carbody", "z"), dof("carbody", "y")
_REST_NAMES = ([f"ws{j}.H" for j in range(1, 5)] + ["carbody.az", "carbody.ay"]
               + [f"carbody.vz_sec.{t}" for t in ("b1L", "b1R", "b2L", "b2R")]
               + ["rail.L.az_ws1", "rail.L.ay_ws1", "rail.L.w_ws1", "x_vehicle", "carbody.ay_track",
                  "track.curvature_ws1", "track.cant_ws1"]
               + [f"carbody.{a}_b{b}" for b in (1, 2) for a in ("az", "ay")] + [f"ws{j}.{k}" for j in range(1, 5) for k in ("y_rel", "aoa")])
assert OUTPUT_NAMES == [f"{w}.{k}" for w in WHEEL_NAMES for k in PER_WHEEL_KEYS] + _REST_NAMES


class Progress:
    """A minimal progress bar on stderr (only when stderr is a terminal, or forced)."""

    def __init__(self, total: float, enabled: bool):
        self.total, self.enabled, self.t0, self.last = total, enabled, time.perf_counter(), -1.0

    def update(self, done: float):
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < 0.5 and done < self.total:
            return
        self.last = now
        frac = min(done / self.total, 1.0) if self.total > 0 else 1.0
        el = now - self.t0
        eta = el / frac - el if frac > 0 else float("nan")
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r[{bar:<30}] {100 * frac:5.1f}%  t={done:.3f}/{self.total:.3f} s  "
                         f"elapsed {el:.1f} s  eta {eta:.1f} s")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()


def simulate(scenario: Scenario | str, overrides=None, stop_time: float | None = None,
             progress: bool | None = None) -> np.ndarray:
    """Run a whole scenario; returns a structured array with 'time' and every output (fmpy-style). A
    constraint-model run recorded at every step warns (ContactChatterWarning) where a wheel's Q alternated
    from step to step (contact_chatter)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides)
    sim = Simulator(scenario)
    T = scenario.duration if stop_time is None else stop_time
    h = scenario.output_interval
    n = int(math.floor(T / h + 1e-9))
    rows = np.empty((n + 1, len(OUTPUT_NAMES)))
    times = h * np.arange(n + 1)
    rows[0] = sim.output_vector()
    sim.record_outputs(times[1:], rows[1:], Progress(T, sys.stderr.isatty() if progress is None else progress))
    dtype = [("time", float)] + [(name, float) for name in OUTPUT_NAMES]
    result = np.empty(n + 1, dtype=dtype)
    result["time"] = times
    for i, name in enumerate(OUTPUT_NAMES):
        result[name] = rows[:, i]
    if scenario.contact_model == "constraint" and abs(h - scenario.dt) <= 1e-9 * h:
        _warn_on_contact_chatter(result, float(np.mean(sim.model.static_load)))
    return result
