"""Hertz normal contact (PHYSICS.md §4): m, n from elliptic integrals, the R = 0.43/0.30 m check values."""
import numpy as np
import pytest

from vehicle_track_fmu.physics.normal_contact import hertz_ellipse, hertz_force, hertz_mn, relative_curvatures, zhai_coefficient


@pytest.mark.parametrize("theta, m, n", [(30, 2.731, 0.493), (60, 1.486, 0.717), (90, 1.000, 1.000)])
def test_hertz_m_n(theta, m, n):
    mm, nn = hertz_mn(theta)
    assert mm == pytest.approx(m, rel=1e-3)
    assert nn == pytest.approx(n, rel=1e-3)


def test_check_values_wheel_043_rail_crown_030_at_70_kN():
    A, B = relative_curvatures(0.43, 0.0, 0.0, 1 / 0.30)
    a, b, delta, p0 = hertz_ellipse(np.array([70e3]), A, B, 2.1e11, 0.3)
    assert a[0] == pytest.approx(6.15e-3, rel=0.005)
    assert b[0] == pytest.approx(4.84e-3, rel=0.005)
    assert delta[0] == pytest.approx(83.1e-6, rel=0.005)
    assert p0[0] == pytest.approx(1.12e9, rel=0.005)
    G_exact = delta[0] / 70e3 ** (2 / 3)
    assert G_exact == pytest.approx(4.89e-8, rel=0.005)
    G_zhai = zhai_coefficient(0.43, conical=True)
    assert G_zhai == pytest.approx(5.18e-8, rel=0.005)
    # the two laws are ~6 % apart (PHYSICS.md §4): the test allows that, not 1 %
    assert 0.04 < G_zhai / G_exact - 1 < 0.08


def test_hertz_force_law_and_static_stiffness():
    G = zhai_coefficient(0.43, conical=False)
    P0 = 61.7e3
    delta = G * P0 ** (2 / 3)
    assert hertz_force(delta, G) == pytest.approx(P0, rel=1e-12)
    assert hertz_force(-1e-6, G) == 0.0
    k_lin = 1.5 * P0 / delta
    assert 0.9e9 < k_lin < 1.6e9          # "linearised Hertz stiffness ≈ 1.1e9 N/m"


@pytest.mark.parametrize("moved_in", [0.0051, 0.0055])
def test_two_point_contact_at_rest_carries_the_wheel_load_between_tread_and_flange_root(moved_in):
    """Both rails moved in by 5.1 or 5.5 mm (two signed lateral bumps): each wheel of ws1 rests on tread and
    flange root at once (both normal forces > 0; the flange root carries ~13.5 and ~34 kN of Q) and the two
    contacts' vertical components add up to the static wheel load within 0.5 % (measured 0.03 and 0.04 %)
    at the default 1e-4 s, at rest. Before the two zones' lateral creep was solved together with the rail
    (creep.lateral_creep_implicit) the explicit model vibrated here: +4.6 % and −7.5 % at 1e-4 s, the
    5.5 mm case right only at 1.25e-5 s (README, Known behaviour)."""
    import warnings
    from vehicle_track_fmu import Simulator, load_scenario
    bumps = (f'irregularity.defects=[{{kind="lateral-bump", x=10.0, length=50.0, depth={moved_in}, rail="left"}}, '
             f'{{kind="lateral-bump", x=10.0, length=50.0, depth={-moved_in}, rail="right"}}]')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                      # standstill: the creep floor's warning
        sim = Simulator(load_scenario("default", ['irregularity.spectrum="none"', "distance_m=1", "speed_kmh=0",
                                                  "start_x=35.0", bumps, 'contact_model="hertz"', "dt=1e-4"]))
    Q0 = sim.model.static_load[0] if np.ndim(sim.model.static_load) else sim.model.static_load
    sim.advance_to(0.6)
    o = sim.outputs()
    N = sim.model.last["wheel"]["N"]
    assert o["ws1.L.two_point"] == 1.0 and o["ws1.R.two_point"] == 1.0
    assert o["ws1.L.Q"] + o["ws1.R.Q"] == pytest.approx(2 * Q0, rel=5e-3)
    assert N[0] > 0 and abs(sim.model.qdd[sim.model.ws_dofs[1]]) < 0.01     # at rest, not vibrating
    # the second contact's own outputs: its share of Q, angle and place on the head (at 5.1 mm the flange
    # root carries the smaller share, at 5.5 mm the tread)
    tread_second = moved_in > 0.0053
    assert 0 < o["ws1.L.Q2"] < o["ws1.L.Q"] - o["ws1.L.Q2"]
    assert (o["ws1.L.delta2"] < 0.25) if tread_second else (o["ws1.L.delta2"] > 0.25)
    gauge_side = o["ws1.L.s_rail2"] > o["ws1.L.s_rail"] + 0.005    # nearer the gauge corner than the other
    assert gauge_side != tread_second
