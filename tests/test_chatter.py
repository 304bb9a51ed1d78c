"""The rigid contact's step-to-step alternation (chatter) is detected and named: a flange impact the step
under-resolves warns, ordinary runs do not."""
import warnings

import numpy as np
import pytest

from vehicle_track_fmu.config import load_scenario
from vehicle_track_fmu.outputs import OUTPUT_NAMES
from vehicle_track_fmu.simulator import ContactChatterWarning, contact_chatter, simulate


def _result(q_of_wheel, n):
    r = np.zeros(n, dtype=[("time", float)] + [(name, float) for name in OUTPUT_NAMES])
    r["time"] = 0.002 * np.arange(n)
    for name in OUTPUT_NAMES:
        if name.endswith(".Q"):
            r[name] = 60e3
    for wheel, q in q_of_wheel.items():
        r[f"{wheel}.Q"] = q
    return r


def test_the_detector_counts_alternations_beyond_the_static_load_only():
    n = 40
    q = np.full(n, 60e3)
    q[10:17] = [0.0, 190e3, 0.0, 180e3, 10e3, 60e3, 60e3]     # 60 → 0 (60 kN: less than the load) → 190 →
    #                                                           0 → 180 → 10: alternations at 190, 0, 180
    landing = np.full(n, 60e3)
    landing[20:24] = [0.0, 0.0, 170e3, 70e3]                   # a wheel lands once: one spike, one alternation
    ripple = 60e3 + 30e3 * (-1.0) ** np.arange(n)              # alternating, but by less than the load
    c = contact_chatter(_result({"ws1.R": q, "ws2.L": landing, "ws3.L": ripple}, n), 62e3)
    assert set(c) == {"ws1.R", "ws2.L"}
    count, t_first, q_max = c["ws1.R"]
    assert count == 3 and t_first == pytest.approx(0.002 * 11) and q_max == 190e3
    assert c["ws2.L"][0] == 1            # below simulate()'s CHATTER_ALTERNATIONS: a landing does not warn


def test_a_lateral_kick_into_the_flange_at_2_ms_warns_and_names_the_wheel():
    kick = ('irregularity.defects=[{kind="lateral-bump", x=20.0, length=10.0, depth=0.008, rail="both"}]')
    with pytest.warns(ContactChatterWarning, match=r"^ws1\.R: .* alternated .* times from t = 0\.5"):
        simulate(load_scenario("smooth", [kick, "distance_m=45", 'contact_model="constraint"', "dt=0.002",
                                          "output_interval=0.002"]))


def test_example1_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", ContactChatterWarning)
        r = simulate(load_scenario("example1"))
    assert r["time"][-1] > 9.9
