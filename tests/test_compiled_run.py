"""simulate() records a run in compiled calls of many steps (the models' run_recorded, Simulator.record_outputs);
each must give what advance_to + output_vector give target by target, to the bit, and stop where the
step-by-step path stops, with its error.

The reference is the step-by-step path of the same code (record_outputs with the compiled run switched off),
so these tests show that the compiled loop repeats step()'s bookkeeping exactly — window shifts, the
irregularity's sample windows, the host's inputs, the communication points, errors mid-run — not that the
physics is right (the other tests do that through either path).
"""
import numpy as np
import pytest

from vehicle_track_fmu import Simulator, load_scenario, simulate
from vehicle_track_fmu.outputs import OUTPUT_NAMES
from vehicle_track_fmu.physics.constraint_coupling import ConstraintCoupledModel
from vehicle_track_fmu.simulator import Simulator as SimulatorClass


def _record(scenario, times, compiled: bool, monkeypatch, before=None):
    """Rows of record_outputs at ``times`` (and the simulator), the compiled run on or off."""
    with monkeypatch.context() as mp:
        if not compiled:
            mp.setattr(SimulatorClass, "_compiled_recording", lambda self, t: False)
        sim = Simulator(scenario)
        if before is not None:
            before(sim)
        rows = np.full((len(times), len(OUTPUT_NAMES)), np.nan)
        error = None
        try:
            sim.record_outputs(times, rows)
        except Exception as exc:                # the step-by-step path's error, whichever it is
            error = f"{type(exc).__name__}: {exc}"
        return rows, sim, error


def _state(sim):
    m = sim.model
    own = ((m.Fv_prev, m.lam, m.active, m.active_set_passes, m.active_set_fallbacks) if hasattr(m, "lam")
           else (m.qdd_prev, m.first))                                     # the constraint model's, the Hertz model's
    return (m.n_steps, m.x_w0, m.q, m.qd, m.qdd, m.u, m.v, m.acc, m.track_stepper.f_prev, *own, sim._t_host,
            sim._t_inputs_prev)


def _assert_same(a, b):
    rows_a, sim_a, err_a = a
    rows_b, sim_b, err_b = b
    np.testing.assert_array_equal(rows_a, rows_b)
    assert err_a == err_b
    for x, y in zip(_state(sim_a), _state(sim_b)):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(sim_a.output_vector(), sim_b.output_vector())


def test_the_compiled_run_is_used_and_equals_the_step_by_step_path(monkeypatch):
    """example1 over 1.2 s with small sample windows (IRR_CHUNK 150 steps) and buffers (RECORD_CHUNK 64
    targets): the runs cross irregularity windows, record chunks and window shifts (every 0.6 m) inside
    the compiled calls; rows, final state and host bookkeeping identical."""
    monkeypatch.setattr(ConstraintCoupledModel, "IRR_CHUNK", 150)
    monkeypatch.setattr(SimulatorClass, "RECORD_CHUNK", 64)
    calls = []
    original = ConstraintCoupledModel.run_recorded

    def counting(self, targets, *args):
        reached = original(self, targets, *args)
        calls.append((targets.size, reached))
        return reached

    monkeypatch.setattr(ConstraintCoupledModel, "run_recorded", counting)
    sc = load_scenario("example1", ["distance_m=120"])
    times = 0.002 * np.arange(1, 601)
    compiled = _record(sc, times, True, monkeypatch)
    assert sum(r for _, r in calls) > 550 and len(calls) > 10       # the compiled run took almost all
    calls.clear()
    _assert_same(compiled, _record(sc, times, False, monkeypatch))
    assert not calls


def test_outputs_between_steps_and_held_host_inputs(monkeypatch):
    """Output times off the step grid (every 5 ms at Δt = 2 ms: one or two steps per target, advance_to's
    grid point) and a host input set once, then held (its first-order hold's sample, zero rate): the
    compiled run takes the host's irregularity and actuator forces as step() does."""
    sc = load_scenario("example1", ["distance_m=120"])

    def inputs(sim):
        sim.set_inputs({"ws2.R.irr_z": 2e-4, "ws3.L.irr_y": -1e-4, "bogie1.L.F_act": 500.0})
        sim.advance_to(0.002)
        sim.advance_to(0.004)                    # the rate back to zero: the inputs are held from here

    times = 0.006 + 0.005 * np.arange(120)
    compiled = _record(sc, times, True, monkeypatch, inputs)
    assert compiled[1]._compiled_recording(times[-2:] + 1.0)
    _assert_same(compiled, _record(sc, times, False, monkeypatch, inputs))


def test_a_derailment_inside_a_compiled_run_stops_where_the_step_by_step_run_stops(monkeypatch):
    """FRA class 1 at 200 km/h derails (~0.58 s): the compiled run stops before the step that raises, step()
    repeats it, and the error, the rows recorded until then and the state are those of the step-by-step run."""
    sc = load_scenario("example1", ['irregularity.spectrum="fra-1"', "distance_m=60"])
    times = 0.002 * np.arange(1, 501)
    compiled = _record(sc, times, True, monkeypatch)
    assert compiled[2] is not None and compiled[2].startswith("SimulationError") and "derailment" in compiled[2]
    _assert_same(compiled, _record(sc, times, False, monkeypatch))


def test_running_past_the_irregularity_stops_with_the_same_error(monkeypatch):
    sc = load_scenario("example1", ["distance_m=10"])
    times = 0.002 * np.arange(1, int(3 * sc.duration / 0.002))             # 30 m on a 10 m (+ 5 m) sample
    compiled = _record(sc, times, True, monkeypatch)
    assert compiled[2] is not None and "irregularity range" in compiled[2]
    _assert_same(compiled, _record(sc, times, False, monkeypatch))


def test_the_hertz_model_s_compiled_run_equals_its_step_by_step_path(monkeypatch):
    """The Hertz model at 1e-4 s, outputs every 2 ms (20 steps a target), small sample windows (IRR_CHUNK 150
    steps: the runs stop inside targets and step() takes the rest), Kalker and FASTSIM: rows and state
    identical."""
    from vehicle_track_fmu.physics.hertz_coupling import HertzCoupledModel
    monkeypatch.setattr(HertzCoupledModel, "IRR_CHUNK", 150)
    calls = []
    original = HertzCoupledModel.run_recorded
    monkeypatch.setattr(HertzCoupledModel, "run_recorded", lambda self, *a: calls.append(1) or original(self, *a))
    times = 0.002 * np.arange(1, 61)
    for law in ("kalker-she", "fastsim-parabolic"):
        sc = load_scenario("example1", ['contact_model="hertz"', "dt=1e-4", "distance_m=60", f'creep_law="{law}"'])
        calls.clear()
        compiled = _record(sc, times, True, monkeypatch)
        assert len(calls) > 5
        _assert_same(compiled, _record(sc, times, False, monkeypatch))


def test_simulate_falls_back_where_the_compiled_run_does_not_apply(monkeypatch):
    """The constraint model with FASTSIM and both models on curved track record step by step (run_recorded is
    never called) and give what they gave."""
    from vehicle_track_fmu.physics.hertz_coupling import HertzCoupledModel
    for cls in (ConstraintCoupledModel, HertzCoupledModel):
        monkeypatch.setattr(cls, "run_recorded", lambda *a: pytest.fail("compiled run used"))
    for name, extra in (("example1", ['creep_law="fastsim-parabolic"']), ("curve_r2800", []),
                        ("curve_r2800", ['contact_model="hertz"', "dt=1e-4"])):
        res = simulate(load_scenario(name, extra), stop_time=0.02, progress=False)
        assert res.size > 5 and np.isfinite(res["ws1.L.Q"]).all()


def test_the_run_interpreted_equals_the_interpreted_step_by_step_path(monkeypatch):
    """With every kernel run as Python (what runs without numba, VTF_DISABLE_NUMBA=1), the compiled run's
    Python loop gives the step-by-step path's rows and state, to the bit."""
    from test_kernels import _interpreted
    assert _interpreted(monkeypatch) > 20
    sc = load_scenario("example1", ["distance_m=120"])
    times = 0.002 * np.arange(1, 13)
    _assert_same(_record(sc, times, True, monkeypatch), _record(sc, times, False, monkeypatch))


def test_a_communication_step_of_several_steps_equals_step_by_step(monkeypatch):
    """advance_to over a 10 ms communication step (five 2 ms steps) takes them in one compiled call; with a host
    irregularity ramping from call to call (the first-order hold's rate inside the call) and an actuator force,
    outputs and state are those of step() one by one."""
    sc = load_scenario("example1", ["distance_m=120"])

    def drive(compiled):
        with monkeypatch.context() as mp:
            if not compiled:
                mp.setattr(SimulatorClass, "_run_compiled_to", lambda self, n: None)
            sim = Simulator(sc)
            rows = []
            for k in range(1, 61):
                sim.set_inputs({"ws1.L.irr_z": 2e-5 * np.sin(0.3 * k), "bogie2.R.F_act": 100.0 * k})
                sim.advance_to(0.01 * k)
                rows.append(sim.output_vector())
            return np.array(rows), sim, None

    calls = []
    original = ConstraintCoupledModel.run_recorded
    monkeypatch.setattr(ConstraintCoupledModel, "run_recorded",
                        lambda self, *a: calls.append(1) or original(self, *a))
    compiled = drive(True)
    assert len(calls) == 60
    _assert_same(compiled, drive(False))
