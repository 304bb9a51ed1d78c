"""Coulomb's bound on the constraint model's tangential contact forces: |(Fξ, Fη)| ≤ μ N at every contact
and step, equal to μ N when a wheelset slides, and creep from the first step of a landing."""
import numpy as np
import pytest

from vehicle_track_fmu.config import load_scenario
from vehicle_track_fmu.physics.constraint_coupling import N, T, X, ConstraintCoupledModel
from vehicle_track_fmu.physics.contact_geometry import N_ZONES
from vehicle_track_fmu.physics.vehicle import dof

MU = 0.3


def _tangential_and_normal(m):
    lam = m.lam.reshape(-1, 4)
    return np.hypot(lam[:, X], lam[:, T]), lam[:, N]


def _braked(law, torque, seconds=0.4):
    """ws1 under a constant braking torque [N m] about its axle (the wheel spins at −V/R0 about +y, so a
    positive torque brakes), smooth track; (|F_t|, N) of its two tread contacts per step."""
    m = ConstraintCoupledModel(load_scenario("smooth", [f'creep_law="{law}"', f"friction={MU}", "distance_m=40", "dt=2e-3", "output_interval=2e-3", 'contact_model="constraint"']))
    m.F0 = m.F0.copy()
    m.F0[dof("ws1", "pitch")] += torque
    ft, fn = [], []
    for _ in range(int(round(seconds / m.dt))):
        m.step()
        a, b = _tangential_and_normal(m)
        ft.append(a[[0, N_ZONES]])                   # ws1.L, ws1.R tread zones
        fn.append(b[[0, N_ZONES]])
    return np.array(ft), np.array(fn), m


@pytest.mark.parametrize("law", ["kalker-she", "kalker-linear"])
def test_braking_beyond_adhesion_slides_at_mu_n_and_never_above(law):
    adhesion = 2 * MU * 62e3 * 0.43                   # N m: both wheels at μ Q r0 (Q ≈ 62 kN)
    ft, fn, m = _braked(law, 2.0 * adhesion)
    assert np.all(ft <= MU * fn * (1 + 1e-9) + 1e-6)  # never above the cone, at any step
    late = slice(len(ft) // 2, None)                  # sliding by then: the spin has run away
    assert np.allclose(ft[late], MU * fn[late], rtol=0.01)
    spin_rate = m.qd[dof("ws1", "pitch")]
    assert spin_rate > 1.0                            # the wheel is being braked towards a lock


def test_below_adhesion_the_creep_law_holds_and_the_bound_is_inactive():
    ft, fn, m = _braked("kalker-she", 0.3 * 2 * MU * 62e3 * 0.43, seconds=0.2)
    late = slice(len(ft) // 2, None)
    assert np.all(ft[late] < 0.5 * MU * fn[late])     # partial slip, well inside the cone
    assert abs(m.qd[dof("ws1", "pitch")]) < 1.0       # rolls on


def test_tangential_forces_within_the_cone_over_example1_and_a_pit_jump():
    for scenario, over, seconds in (("example1", ["distance_m=120"], 2.0),
                                    ("smooth", ["distance_m=12", "dt=2e-3", "output_interval=2e-3", 'contact_model="constraint"', 'irregularity.defects=[{kind="cosine-pit", '
                                                'x=3.0, length=1.0, depth=0.002, rail="left"}]'], 0.16)):
        m = ConstraintCoupledModel(load_scenario(scenario, over))
        worst, jumped = 0.0, False
        for _ in range(int(round(seconds / m.dt))):
            m.step()
            ft, fn = _tangential_and_normal(m)
            closed = fn > 0
            worst = max(worst, float(np.max(ft[closed] / (MU * fn[closed]), initial=0.0)))
            assert np.all(ft[~closed] == 0.0)
            jumped |= bool(m.last["wheel"]["jump"][0])
        assert worst <= 1 + 1e-9, (scenario, worst)
        if scenario == "smooth":
            assert jumped                                     # the pit made ws1.L fly


def test_a_landing_wheel_carries_creep_in_its_first_closed_step():
    m = ConstraintCoupledModel(load_scenario("smooth", ["distance_m=12", "dt=2e-3", "output_interval=2e-3", 'contact_model="constraint"', 'irregularity.defects=[{kind="cosine-pit", '
                                                          'x=3.0, length=1.0, depth=0.002, rail="left"}]']))
    was_open, landings = False, 0
    for _ in range(80):
        m.step()
        N_now = m.lam[0, 0, N]
        if was_open and N_now > 0:
            landings += 1
            assert np.hypot(m.lam[0, 0, X], m.lam[0, 0, T]) > 0.0     # creep on the landing step
        was_open = N_now == 0
    assert landings >= 1


def test_a_sliding_contact_pushes_where_the_creep_law_points_after_the_step():
    """Where the creep force is saturated the force is μ N along the direction of the creep law's force at the
    contact's creepages (Kalker's linear law: −G a b (C11 ξ, C22 η + √(ab) C23 φ); SHE scales its size
    only). The flange-root contact of curve_r600 slides (|F_t| = μ N) on the light rail head at 2 ms; its
    force at the end of each step is checked against that direction, computed here from the step's
    creepages, ellipse and Kalker's coefficients. Before the sliding direction was linearised in the solve
    (it came from the prediction), 98 % of such contact-steps pushed against it (> 90°) — the direction
    flipped from step to step and the run derailed at 5.8 s. Now 2 of ~1700 do (0.1 %): a sliding contact
    turns at most MAX_SLIDING_TURNS times a step, and in two-point contact the turns of one zone can undo
    the other's."""
    from vehicle_track_fmu.physics.creep import KalkerCoefficients
    m = ConstraintCoupledModel(load_scenario("curve_r600", ["distance_m=200", "dt=2e-3"]))
    kalker = KalkerCoefficients(m.sc.poisson)
    cosines = []
    for _ in range(int(round(6.0 / m.dt))):              # the leading wheelset 55 m into the circle
        m.step()
        f = m._raw[0]
        saturated = (f.N > 0) & (np.hypot(f.Fxi, f.Feta) >= m.creep.friction * f.N * (1 - 1e-6))
        if saturated.any():
            C11, C22, C23, _ = kalker(f.a, f.b)
            law_x = -f.a * f.b * C11 * f.xi
            law_y = -f.a * f.b * (C22 * f.eta + np.sqrt(f.a * f.b) * C23 * f.spin)
            cos = (f.Fxi * law_x + f.Feta * law_y) / (np.hypot(f.Fxi, f.Feta) * np.hypot(law_x, law_y))
            cosines.extend(cos[saturated])
    cosines = np.array(cosines)
    assert cosines.size > 500                            # it does slide (measured ~1700 contact-steps)
    assert np.mean(cosines <= 0.0) < 0.005               # against the law's direction: measured 0.1 %
    assert np.median(cosines) > np.cos(np.radians(6.0))  # mostly within the solve's 6°
