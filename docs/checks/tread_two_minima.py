"""How often the Hertz model's wheels would touch at a second tread point (docs/MODEL.md: not built).

S1002/UIC60 1:40 has two tread minima of the gap a few µm apart near the centred position; the contact
zones hold one per zone, so the tread reports the deeper. This runs a scenario with the Hertz model and,
every 5 ms, takes each wheel's raw gaps over its tread points (the contact search's first stage at the
wheel's shift and roll) and finds the second separate local minimum (> 1 mm along the profile from the
lowest): how far above the lowest it lies, and the ridge between them, against the wheel's Hertz
approach. Where it lies within the
approach, a second Hertz contact would carry load: its share is estimated as ((approach − gap) /
approach)^1.5 of the first's (the rail's elasticity between the two left out).

Run: python docs/checks/tread_two_minima.py [SCENARIO]   (default example1)
"""
import sys

import numpy as np

from vehicle_track_fmu import Simulator, load_scenario
from vehicle_track_fmu.physics.contact_geometry import OFF_RAIL_GAP
from vehicle_track_fmu.physics.coupled_system import _lateral_shift


def second_tread_minimum(gap, ew, tread):
    """Per wheel: the gap [m] of the second separate tread minimum above the lowest, and of the highest
    point between the two (the ridge a patch would have to cross), both inf if there is none."""
    above, ridge = np.full(gap.shape[0], np.inf), np.full(gap.shape[0], np.inf)
    for a in range(gap.shape[0]):
        g = np.where(tread, gap[a], OFF_RAIL_GAP)
        k = np.where((g[1:-1] < g[:-2]) & (g[1:-1] <= g[2:]) & (g[1:-1] < OFF_RAIL_GAP))[0] + 1
        if k.size < 2:
            continue
        order = k[np.argsort(g[k])]
        second = [j for j in order[1:] if abs(ew[j] - ew[order[0]]) > 1e-3]
        if second:
            lo, hi = sorted((order[0], second[0]))
            above[a] = g[second[0]] - g[order[0]]
            ridge[a] = g[lo:hi + 1].max() - g[order[0]]
    return above, ridge


def main():
    name = sys.argv[1] if len(sys.argv) > 1 else "example1"
    sim = Simulator(load_scenario(name, ['contact_model="hertz"', "dt=1e-4", "output_interval=1e-3"]))
    m = sim.model
    g = m.geometry
    tread = g.ew <= g.e_split
    head = m.sc.track.head_height
    above, ridge, approach = [], [], []
    k = 0
    while (k + 1) * 5e-3 <= m.sc.duration:
        k += 1
        sim.advance_to(k * 5e-3)
        interp = m.rail_interpolation()
        kin = m.wheel_kinematics(m.q, m.qd, m.z_static, m.u[interp[0]], m.v[interp[0]], interp)
        irr = m.irregularity_at_wheels()
        de, roll, _, _ = _lateral_shift(kin.y, kin.roll, kin.rail_v, kin.rail_phi, irr["y"], head, m.R0)
        zero = np.zeros(de.size)
        gap, _, _ = g._gaps(de, roll, zero, np.zeros((1, 1)), zero, zero, False)
        a, r = second_tread_minimum(gap, g.ew, tread)
        above.append(a)
        ridge.append(r)
        approach.append(m.last["wheel"]["penetration"])
    above, ridge, approach = np.concatenate(above), np.concatenate(ridge), np.concatenate(approach)
    exists, touch = np.isfinite(above), above < approach
    share = ((approach[touch] - above[touch]) / approach[touch]) ** 1.5
    print(f"{name}, Hertz model, {above.size} wheel-samples every 5 ms")
    print(f"  a second separate tread minimum: {100 * exists.mean():.1f} % of them; within the Hertz approach "
          f"(a second contact would carry load): {100 * touch.mean():.1f} %")
    if exists.any():
        print(f"  its gap above the lowest: median {1e6 * np.median(above[exists]):.1f} µm; the approach: median "
              f"{1e6 * np.median(approach):.1f} µm")
    if touch.any():
        print(f"  the ridge between the two above the lowest: median {1e6 * np.median(ridge[touch]):.1f} µm; below "
              f"the approach (one patch across both, not two ellipses) in {100 * np.mean(ridge[touch] < approach[touch]):.0f} %"
              " of those samples")
        print(f"  its load relative to the first (Hertz, N ∝ approach^1.5): median {np.median(share):.2f}, "
              f"90th percentile {np.percentile(share, 90):.2f}")


if __name__ == "__main__":
    main()
