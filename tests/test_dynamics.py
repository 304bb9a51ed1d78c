"""Coupled Hertz model: static equilibrium, sleeper passing, local defects (PHYSICS.md §8)."""
import math

import numpy as np
import pytest

from vehicle_track_fmu.config import load_scenario
from vehicle_track_fmu.simulator import Simulator

WHEELS = [f"ws{j}.{s}" for j in range(1, 5) for s in "LR"]


def test_static_equilibrium_at_rest(smooth_static):
    sim, first, q0 = smooth_static
    P0 = sim.model.static_load
    assert P0 == pytest.approx(61.7e3, rel=2e-3)          # (Mc + 2 Mt + 4 Mw) g / 8 of the CRH-type car
    out = sim.outputs()
    for w in WHEELS:
        assert out[f"{w}.Q"] == pytest.approx(P0, rel=1e-3), w     # every Q within 0.1 %
        assert first[f"{w}.Q"] == pytest.approx(P0, rel=1e-3)
        assert out[f"{w}.jump"] == 0
    # no drift: the vehicle stays at rest relative to the track (µm, µrad)
    assert np.abs(sim.model.q - q0).max() < 1e-6
    # lateral outputs zero by symmetry; Y of left and right wheels mirror each other
    for j in range(1, 5):
        assert abs(out[f"ws{j}.H"]) < 1e-6
        assert out[f"ws{j}.L.Y"] == pytest.approx(out[f"ws{j}.R.Y"], rel=1e-9)
    assert abs(out["carbody.ay"]) < 1e-9


def _q_history(overrides, steps, wheel=0):
    sim = Simulator(load_scenario("smooth", overrides))
    m = sim.model
    q = np.empty(steps)
    for i in range(steps):
        m.step()
        q[i] = m.last["wheel"]["Q"][wheel]
    return q, m


@pytest.mark.parametrize("kmh", [160, 250])
def test_sleeper_passing_frequency_is_the_dominant_line_of_Q(kmh):
    q, m = _q_history([f"speed_kmh={kmh}", "distance_m=40"], 4000)
    q = q[1000:] - q[1000:].mean()
    spec = np.abs(np.fft.rfft(q * np.hanning(q.size)))
    f = np.fft.rfftfreq(q.size, m.dt)
    sel = (f > 10) & (f < 1000)
    f_peak = f[sel][np.argmax(spec[sel])]
    f_sleeper = kmh / 3.6 / m.sc.track.sleeper_spacing          # 74.1 and 115.7 Hz
    assert abs(f_peak - f_sleeper) <= f[1]                      # within one frequency bin (3.3 Hz)


def test_mean_load_at_speed_equals_static_load():
    q, m = _q_history(["speed_kmh=200", "distance_m=40"], 3240)   # 30 sleeper periods after the start-up
    tail = q[540:]                                                  # 25 whole sleeper periods
    assert tail.mean() == pytest.approx(m.static_load, rel=1e-3)


def test_cosine_pit_raises_the_dynamic_force():
    pit = 'irregularity.defects=[{kind="cosine-pit", x=3.0, length=0.5, depth=0.0003}]'
    q, m = _q_history(["distance_m=10", pit], int(4.5 / (200 / 3.6) / 1e-4))
    P0 = m.static_load
    assert q.min() < 0.85 * P0          # unloading as the wheel drops into the pit
    assert q.max() > 1.25 * P0          # impact on the way out


def test_dipped_joint_p2_force_against_british_rail_formula():
    """P2 = P0 + 2α v √(Mu/(Mu+Mt)) [1 − Ct π / (4 √(Kt (Mu+Mt)))] √(Kt Mu) (Jenkins et al. 1974).

    The formula is evaluated with BR's track mass and damping (Mt = 245 kg, Ct = 55.1 kN s/m) and with
    this track's own vertical stiffness under a wheel (Kt = P0 / static rail deflection, ≈ 90 MN/m)
    instead of BR's 150 MN/m. 2α = 10 mrad, 100 km/h, ramps of 2 m so the entry kink has died out.
    """
    alpha, L, kmh = 0.005, 2.0, 100.0
    joint = f'irregularity.defects=[{{kind="dipped-joint", x=6.0, length={L}, depth={alpha * L}}}]'
    v = kmh / 3.6
    sim = Simulator(load_scenario("smooth", [f"speed_kmh={kmh}", "distance_m=20", joint]))
    m = sim.model
    w_static = m.last["rail_w_ws1_L"]
    t, q = [], []
    while m.t < (6.0 + 1.0) / v:
        m.step()
        t.append(m.t)
        q.append(m.last["wheel"]["Q"][0])
    t, q = np.array(t), np.array(q)
    P0 = m.static_load
    after = t > 6.0 / v
    k = int(0.002 / m.dt)                                          # 2 ms moving mean: P2, not P1
    P2_sim = np.convolve(q, np.ones(k) / k, mode="same")[after].max()
    Mu, Mt, Ct = m.sc.vehicle.wheelset.mass / 2, 245.0, 55.1e3
    Kt = P0 / w_static
    assert 70e6 < Kt < 110e6
    P2 = P0 + 2 * alpha * v * math.sqrt(Mu / (Mu + Mt)) * (1 - Ct * math.pi / (4 * math.sqrt(Kt * (Mu + Mt)))) \
        * math.sqrt(Kt * Mu)
    assert (P2_sim - P0) == pytest.approx(P2 - P0, rel=0.25)
