"""Benchmark: the Hertz reference model on default.toml, 1 s of simulated running at Δt = 1e-4 s.

Prints wall time per simulated second (target ≤ 5 s on one core), the DOF count, the track's frequency
content and the time per component — the latter from a profiled run, which takes the step call by call
(the component timers sit between the calls) — and then the same second as the model runs unprofiled:
``step()`` one at a time (one compiled call per step from the contact table) and as ``simulate()``
records it (Simulator.record_outputs, outputs every 2 ms: compiled runs of many steps). The compiled
kernels are loaded by a short run first, timed apart.
Run: python benchmarks/bench_hertz_model.py [--seconds S]
"""
import argparse
import time

from vehicle_track_fmu.config import load_scenario
from vehicle_track_fmu.physics.coupled_system import clear_shared_setup
from vehicle_track_fmu.physics.hertz_coupling import HertzCoupledModel
from vehicle_track_fmu.physics.vehicle import N_DOF


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=1.0, help="simulated time [s]")
    args = ap.parse_args()
    sc = load_scenario("default", ['contact_model="hertz"', "dt=1e-4", f"distance_m={args.seconds * 200 / 3.6 + 5}"])
    # first use in this process: numba loads (on a new machine: compiles) the kernels; timed apart
    t0 = time.perf_counter()
    warm = HertzCoupledModel(sc)
    for _ in range(3):
        warm.step()
    t_first = time.perf_counter() - t0
    clear_shared_setup()                 # set up as the first model of a process does
    t0 = time.perf_counter()
    model = HertzCoupledModel(sc, profile=True)
    t_init = time.perf_counter() - t0
    n = int(round(args.seconds / sc.dt))
    t0 = time.perf_counter()
    for _ in range(n):
        model.step()
    wall = time.perf_counter() - t0
    fc = model.track.frequency_content()
    print(f"scenario default.toml, contact_model hertz, dt = {sc.dt} s, {n} steps")
    print(f"DOFs: vehicle {N_DOF}, track {model.track.n} ({fc['bays']} bays, window {fc['window_length_m']:.1f} m, "
          f"rail elements {fc['element_length_m']} m)")
    print(f"track frequency content: pinned-pinned {fc['pinned_pinned_Hz']:.0f} Hz; 4 elements per wavelength "
          f"resolve vertical bending to {fc['vertical_bending_resolved_to_Hz']:.0f} Hz, lateral to "
          f"{fc['lateral_bending_resolved_to_Hz']:.0f} Hz")
    print(f"first use in this process (kernels loaded or compiled): {t_first:.2f} s; set-up: {t_init:.2f} s")
    print(f"wall time per simulated second: {wall / args.seconds:.2f} s  (target <= 5 s; "
          f"{wall / n * 1e6:.0f} us per step)")
    total = sum(model.timing.values())
    print("  profiled (call by call):")
    for k, v in sorted(model.timing.items(), key=lambda kv: -kv[1]):
        print(f"  {k:18s} {v / n * 1e6:7.1f} us/step  {100 * v / total:5.1f} %")
    plain = HertzCoupledModel(sc)
    for _ in range(3):
        plain.step()
    t0 = time.perf_counter()
    for _ in range(n):
        plain.step()
    wall = time.perf_counter() - t0
    print(f"unprofiled, step() by step: {wall / args.seconds:.2f} s per simulated second ({wall / n * 1e6:.0f} us per step)")
    import numpy as np
    from vehicle_track_fmu.outputs import OUTPUT_NAMES
    from vehicle_track_fmu.simulator import Simulator
    sim = Simulator(sc)
    times = 0.002 * np.arange(1, int(round(args.seconds / 0.002)) + 6)
    rows = np.empty((times.size, len(OUTPUT_NAMES)))
    sim.record_outputs(times[:5], rows[:5])                 # the run's kernels loaded
    n0, t0 = sim.model.n_steps, time.perf_counter()
    sim.record_outputs(times[5:], rows[5:])
    wall = time.perf_counter() - t0
    steps = sim.model.n_steps - n0
    print(f"unprofiled, as simulate() records it (outputs every 2 ms): {wall / (steps * sc.dt):.2f} s per simulated "
          f"second ({wall / steps * 1e6:.0f} us per step)")


if __name__ == "__main__":
    main()
