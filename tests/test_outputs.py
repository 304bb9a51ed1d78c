"""Every per-wheel output is the quantity its name says: the compiled output table (rows by position)
checked against the definitions, computed here from the model's contact forces and geometry."""
import numpy as np
import pytest

from vehicle_track_fmu.config import load_scenario
from vehicle_track_fmu.simulator import Simulator
from vehicle_track_fmu.physics.wheel_rail import SIGMA, WHEEL_OUTPUT_KEYS


def _expected(model):
    f, geo, a_irr, _ = model._raw
    main = np.argmax(f.N, axis=1)                   # the zone with the largest normal force (the first on a tie)
    rows = np.arange(f.N.shape[0])
    others = np.where(np.arange(f.N.shape[1]) == main[:, None], -np.inf, f.N)
    other = np.argmax(others, axis=1)               # the zone with the next largest
    Q = -f.fz.sum(1)
    Y = SIGMA * f.fy.sum(1)
    at_main = lambda a: a[rows, main]
    second = f.N[rows, other] > 0                    # a second zone carries load too
    at_second = lambda a: np.where(second, a[rows, other], 0.0)
    return {"Q2": at_second(-f.fz), "delta2": at_second(geo.delta), "s_rail2": at_second(geo.s_rail),"Q": Q, "Y": Y, "YQ": np.where(Q > 1.0, Y / np.where(Q > 1.0, Q, 1.0), 0.0),
            "dQQ": (model.static_load - Q) / model.static_load, "s_rail": at_main(geo.s_rail),
            "delta": at_main(geo.delta), "jump": (f.N.sum(1) <= 0).astype(float), "e_wheel": at_main(geo.e_wheel),
            "N": f.N.sum(1), "radius": at_main(geo.radius), "xi": at_main(f.xi), "eta": at_main(f.eta),
            "spin": at_main(f.spin), "Fx": f.Fxi.sum(1), "Fy": f.Feta.sum(1),
            "two_point": ((f.N > 0).sum(1) > 1).astype(float), "penetration": f.penetration.max(1),
            "a_irr": a_irr}


@pytest.mark.parametrize("overrides", [[], ['contact_model="hertz"', "dt=1e-4"]], ids=["constraint", "hertz"])
def test_per_wheel_outputs_are_their_definitions(overrides):
    sim = Simulator(load_scenario("example2", overrides + ["distance_m=60"]))
    sim.advance_to(0.3)                                  # on the irregularity, contacts loaded unevenly
    wheel = sim.model.last["wheel"]
    expected = _expected(sim.model)
    assert set(wheel) == set(WHEEL_OUTPUT_KEYS) == set(expected)
    for key in WHEEL_OUTPUT_KEYS:
        np.testing.assert_allclose(wheel[key], expected[key], rtol=1e-12, atol=1e-12 * (1 + np.abs(expected[key]).max()),
                                   err_msg=key)
    assert np.ptp(wheel["Q"]) > 1e3 and np.abs(wheel["a_irr"]).max() > 0    # not a trivial state
    H = sim.model.last["H"]
    np.testing.assert_allclose(H, -sim.model._raw[0].fy.reshape(4, 2, -1).sum((1, 2)), rtol=1e-12)


def test_car_body_accelerations_above_the_bogies_follow_its_rigid_motion():
    """At the bogie centres (x = ±lc, centre line, centre-of-gravity height): az_b1 + az_b2 = 2 az and
    ay_b1 − ay_b2 = 2 lc ψ̈ of the car body (rigid-body kinematics)."""
    from vehicle_track_fmu.physics.vehicle import dof
    sim = Simulator(load_scenario("default", ["distance_m=20"]))
    sim.advance_to(0.2)
    o = sim.outputs()
    lc = sim.scenario.vehicle.bogie_half_spacing
    yaw_acc = sim.model.qdd[dof("carbody", "yaw")]
    assert o["carbody.az_b1"] + o["carbody.az_b2"] == pytest.approx(2 * o["carbody.az"], rel=1e-9, abs=1e-12)
    assert o["carbody.ay_b1"] - o["carbody.ay_b2"] == pytest.approx(2 * lc * yaw_acc, rel=1e-9, abs=1e-12)
    assert np.isfinite([o["carbody.ay_b1"], o["carbody.az_b2"]]).all() and yaw_acc != 0.0
