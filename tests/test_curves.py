"""Curved track: the layout, the track-following frames and steady curving, against closed forms.

Expected values come from geometry and curving theory (PHYSICS.md §11), never from the model: the
centre line's versine κ d²/2 and the clothoid's κ' d³/6, the car body chord offset lc²/2R + lt²/2R, the
pure-rolling offset r0 b0/(λ R), the non-compensated acceleration V²κ cos φ − g sin φ.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from vehicle_track_fmu.config import (ConfigError, G_ACC, TrackLayoutParams, models_dir, read_layout_csv, read_toml,
                                      scenario_from_dict)
from vehicle_track_fmu.physics.curving import TrackFollowingFrame
from vehicle_track_fmu.physics.track_layout import TrackLayout
from vehicle_track_fmu.physics.vehicle import N_DOF, Vehicle, dof
from vehicle_track_fmu.simulator import Simulator, simulate

SCENARIOS = models_dir() / "scenarios"
RAIL_SPACING = 2 * 0.7525          # m, the zhai-ballasted track's rail centre lines


def _curve_scenario(overrides: dict | None = None, segments: list | None = None, layout_start: float = 30.0):
    d = read_toml(SCENARIOS / "curve_r2800.toml")
    d.update(overrides or {})
    d["layout"] = {"start_x": layout_start, "segments": segments or [dict(s) for s in d["layout"]["segments"]]}
    return scenario_from_dict(d, "test", SCENARIOS)


# ---- layout ---------------------------------------------------------------------------------

def test_segments_give_breakpoints_with_the_signs_of_the_readme():
    sc = _curve_scenario(segments=[{"kind": "tangent", "length": 10.0}, {"kind": "transition", "length": 50.0},
                                   {"kind": "curve", "radius": -800.0, "cant": 0.08, "length": 100.0}])
    lay = sc.layout
    assert lay.x == (30.0, 40.0, 90.0, 190.0)
    assert lay.curvature == (0.0, 0.0, -1 / 800, -1 / 800)       # left-hand curve: negative
    assert lay.cant == (0.0, 0.0, -0.08, -0.08)                  # its high rail is the right one


@pytest.mark.parametrize("segments, message", [
    ([{"kind": "tangent", "length": 10.0}, {"kind": "curve", "radius": 600.0, "length": 50.0}], "put a transition"),
    ([{"kind": "curve", "radius": 600.0, "cant": 0.1, "length": 50.0},
      {"kind": "curve", "radius": 600.0, "cant": 0.12, "length": 50.0}], "jump in curvature or cant"),
    ([{"kind": "transition", "length": 10.0}, {"kind": "transition", "length": 10.0}], "not another transition"),
    ([{"kind": "curve", "radius": 50.0, "length": 50.0}], "must be >= 100"),
    ([{"kind": "curve", "radius": 600.0, "cant": 150.0, "length": 50.0}], "exceeds 0.2 m"),
    ([{"kind": "tangent", "length": -1.0}], "must be > 0"),
    ([{"kind": "spiral", "length": 1.0}], "must be one of"),
    ([{"kind": "tangent", "length": 1.0, "radius": 300.0}], "unknown key 'layout.segments[0].radius'"),
])
def test_bad_layouts_are_refused_with_the_reason(segments, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        _curve_scenario(segments=segments)


def test_layout_csv_is_read_and_checked(tmp_path):
    good = tmp_path / "layout.csv"
    good.write_text("# track database export\ncant,x,curvature\n0,0,0\n0.1,100,0.001\n0.1,300,0.001\n")
    lay = read_layout_csv(good)
    assert lay.x == (0.0, 100.0, 300.0) and lay.curvature == (0.0, 0.001, 0.001) and lay.cant == (0.0, 0.1, 0.1)
    cases = {"x,curvature\n0,0\n": "missing ['cant']",
             "x,curvature,cant\n0,0,0\n0,0.001,0\n": "does not increase",
             "x,curvature,cant\n0,0,0\n1,abc,0\n": "curvature 'abc' is not a number",
             "x,curvature,cant\n0,0,0\n1,0.02,0\n": "radius under 100",
             "x,curvature,cant\n0,0,0\n1,0,150\n": "cant 150 m exceeds",
             "x,curvature,cant\n0,0,nan\n1,0,0\n": "must be finite",
             "x,curvature,cant\n0,0,0\n": "at least two rows",
             "x,curvature,cant\n0,0,0\n1,0\n": "2 values, the header has 3"}
    for text, message in cases.items():
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(ConfigError, match=re.escape(message)):
            read_layout_csv(bad)
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00x")
    with pytest.raises(ConfigError, match="UTF-8"):
        read_layout_csv(tmp_path / "bin.csv")


def test_heading_and_offset_are_the_closed_forms_of_circle_and_clothoid():
    L, R = 80.0, 1000.0
    lay = TrackLayout(TrackLayoutParams((0.0, L, L + 500.0), (0.0, 1 / R, 1 / R), (0.0, 0.1, 0.1)), RAIL_SPACING)
    d = np.linspace(0.0, L, 81)
    # clothoid from its start: κ = d/(R L), ψ = d²/(2 R L), lateral offset d³/(6 R L) (first order in ψ)
    assert np.allclose(lay.heading(d), d ** 2 / (2 * R * L), rtol=1e-12, atol=1e-15)
    assert np.allclose(lay.lateral_offset(d, 0.0), d ** 3 / (6 * R * L), rtol=1e-12, atol=1e-15)
    # in the circle, seen from any of its points: the versine d²/2R ahead and behind
    x0 = L + 200.0
    for dd in np.linspace(-100.0, 100.0, 41):
        assert lay.lateral_offset(x0 + dd, x0) == pytest.approx(dd * dd / (2 * R), rel=1e-9, abs=1e-12)
    # beyond the ends the end values hold; cant angle asin(h/s)
    assert lay.curvature(-50.0) == 0.0 and lay.curvature(1e4) == pytest.approx(1 / R)
    assert lay.cant_angle(1e4) == pytest.approx(math.asin(0.1 / RAIL_SPACING))
    assert lay.cant(L / 2) == pytest.approx(0.05)


def test_one_position_gives_what_an_array_of_positions_gives():
    """The outputs evaluate the layout at one position per step (a scalar path without array calls): on a fine
    grid through every joint of curve_r2800's layout, and at the joints themselves, it equals the array
    path bit for bit."""
    from vehicle_track_fmu import load_scenario
    lay = TrackLayout(load_scenario("curve_r2800").layout, RAIL_SPACING)
    xs = np.concatenate([np.linspace(-50.0, 600.0, 20001), lay.bounds[1:-1]])
    for f in (lay.curvature, lay.cant, lay.heading, lay.heading_integral, lay.curvature_slope, lay.cant_slope):
        assert np.array_equal(f(xs), [f(float(x)) for x in xs]), f.__name__


# ---- the frames' loads -----------------------------------------------------------------------

def _frame(speed, cant, R=1000.0, gyroscopic=False):
    sc = _curve_scenario()
    lay = TrackLayout(TrackLayoutParams((-1e3, 1e3), (1 / R, 1 / R), (cant, cant)), RAIL_SPACING)
    vehicle = Vehicle(sc.vehicle)
    return vehicle, TrackFollowingFrame(vehicle, lay, speed, gyroscopic)


def test_at_the_balance_speed_no_body_feels_a_lateral_load():
    R, V = 1000.0, 30.0
    phi = math.atan(V * V / (R * G_ACC))                    # tan φ = V² / (g R)
    vehicle, frame = _frame(V, RAIL_SPACING * math.sin(phi), R)
    frame.k[:] = frame.c[:] = 0.0                             # inertial loads only
    F = frame.loads(np.array([0.0]), 2e-3)[0]
    assert np.abs(F[0::5]).max() < 1e-9 * 4e4 * 9.81
    # off balance: the lateral load is m (g sin φ − V² κ cos φ) on every body
    vehicle, frame = _frame(V, 0.0, R)
    frame.k[:] = frame.c[:] = 0.0
    F = frame.loads(np.array([0.0]), 2e-3)[0]
    assert np.allclose(F[0::5], -frame.mass * V * V / R, rtol=1e-12)


def test_the_suspension_geometry_puts_the_car_body_on_the_chord():
    """A straight car body over two bogies in a circle sits inside the centre line by the versines
    lc²/2R (car body over the bogie centres) + lt²/2R (bogie over its wheelsets): wheelsets held on the
    centre line, the suspension's static deflection solved with its own stiffness."""
    R = 600.0
    vehicle, frame = _frame(0.0, 0.0, R)
    F = frame.loads(np.array([0.0]), 2e-3)[0]
    assert abs(F[0::5].sum()) < 1e-6                        # internal forces: no net lateral load
    free = np.arange(15)                                     # car body and bogies; wheelsets fixed
    q = np.linalg.solve(vehicle.K[np.ix_(free, free)], F[free])
    lc, lt = vehicle.p.bogie_half_spacing, vehicle.p.half_wheelbase
    assert q[dof("carbody", "y")] == pytest.approx(lc ** 2 / (2 * R) + lt ** 2 / (2 * R), rel=1e-6)
    assert q[dof("bogie1", "y")] == pytest.approx(lt ** 2 / (2 * R), rel=1e-6)
    assert abs(q[dof("carbody", "yaw")]) < 1e-12            # symmetric: the car body stays tangent


# ---- steady curving ---------------------------------------------------------------------------

def _pure_rolling_offset_of_the_model(sc, R, roll_of=lambda y: 0.0):
    """The wheelset offset where the model's longitudinal creepages of the unyawed wheelset on the undeflected
    track differ by nothing between its wheels, ξ_L − ξ_R = 0 (their common part is what the wheelset's
    spin takes up), by bisection on y (``roll_of(y)``: the wheelset's roll there)."""
    sim = Simulator(sc)
    m = sim.model
    m.n_steps = 0
    m._curve_cache = None
    m.x_c = m.x_c0 = 1000.0                                  # well inside the curve
    interp = m.rail_interpolation()
    zero = np.zeros(interp[0].shape)

    def xi_difference(y):
        q = np.zeros(N_DOF)
        q[m.i_y] = y
        q[m.i_roll] = roll_of(y)
        kin = m.wheel_kinematics(q, np.zeros(N_DOF), m.z_static, zero, zero, interp)
        irr = m.irregularity_at_wheels()
        geo, _, dy = m.contact_geometry(kin, irr)
        _, _, xi, _, _ = m.ellipse_and_creepages(kin, geo, np.full((8, 2), 6e4), irr, dy)
        main = np.argmin(geo.gap[:2], axis=1)
        return xi[0, main[0]] - xi[1, main[1]], geo

    lo, hi = -8e-3, 0.0                                      # outwards (left) in a right-hand curve
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if xi_difference(mid)[0] > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi), m, xi_difference


def test_a_conical_wheelset_rolls_purely_at_r0_b0_over_lambda_R():
    R = 20000.0
    sc = _curve_scenario({"wheel_profile": "conical-1:40", "speed_kmh": 20.0},
                         segments=[{"kind": "curve", "radius": R, "cant": 0.0, "length": 1e4}], layout_start=-100.0)
    y, m, xi_difference = _pure_rolling_offset_of_the_model(sc, R)
    _, geo = xi_difference(y)
    b = abs(geo.jacobian[0][0, 0, 0, 4])                     # the contact's lateral arm, ≈ b0 (= 0.75 m)
    y0 = m.r_roll * b / ((1 / 40) * R)
    assert abs(y) == pytest.approx(y0, rel=0.02)
    assert abs(y) == pytest.approx(0.43 * 0.75 / (R / 40), rel=0.02)


def test_s1002_rolls_purely_where_the_rolling_radius_difference_is_2_r0_b0_over_R():
    """R = 900 m puts 2 r0 b0 / R (0.72 mm) on S1002/UIC60's smooth tread branch (Δr jumps to 0.5 mm within
    0.23 mm of centre and to the flange beyond 4.9 mm): the offset read off Δr(y) of the wheelset's
    characteristic functions (the roll solved so that both wheels touch), against the model's."""
    from vehicle_track_fmu.physics.wheelset_geometry import characteristic_functions, wheelset_contact
    R = 900.0
    sc = _curve_scenario({"speed_kmh": 20.0},
                         segments=[{"kind": "curve", "radius": R, "cant": 0.0, "length": 1e4}], layout_start=-100.0)
    geometry = Simulator(sc).model.geometry
    y, m, _ = _pure_rolling_offset_of_the_model(sc, R, lambda y: wheelset_contact(geometry, y).roll)
    ys = -np.linspace(0.5e-3, 4.5e-3, 401)                   # outwards: the left wheel's radius grows
    dr = -characteristic_functions(geometry, ys)["delta_r"]  # r_L − r_R
    target = 2 * m.r_roll * m.b0 / R
    assert dr[0] < target < dr[-1] and np.all(np.diff(dr) > 0)
    y_expected = np.interp(target, dr, ys)
    assert y == pytest.approx(y_expected, rel=0.02)
    assert -4.5e-3 < y < -0.5e-3


def _linear_steady_curving(p, R, V, cant_angle, f11, f22, lam, r0, b0):
    """Linear steady-state curving of the whole car on rigid track (Boocock, Proc. IMechE 184 (1969); Wickens,
    Fundamentals of Rail Vehicle Dynamics (2003), ch. 6), written here apart from the model: lateral y and yaw ψ of
    the car body, two bogies and four wheelsets, each relative to the track at its own arc position (y right,
    ψ nose right, right-hand curve κ = 1/R > 0). A suspension link from a parent body to a child s ahead of it
    deflects by Δy = y_p + s ψ_p − κ s²/2 − y_c and Δψ = ψ_p − κ s − ψ_c (the centre line's versine and heading
    change over s). Each wheelset: longitudinal creepage of the outer (left) wheel ξ = b0 κ + λ y / r0 (the
    inner's is −ξ), its yaw moment −2 f11 b0 ξ; lateral creep force +2 f22 ψ (steady, ẏ = 0); gravitational
    stiffness W λ / b0; every body its m a_nc outwards. Spin creep and roll are left out (both wheels alike at
    balance). Returns q = [y_c, ψ_c, y_b1, ψ_b1, y_b2, ψ_b2, y_1, ψ_1, …, y_4, ψ_4]."""
    kap = 1.0 / R
    a_nc = V ** 2 * kap * math.cos(cant_angle) - G_ACC * math.sin(cant_angle)
    K, F = np.zeros((14, 14)), np.zeros(14)

    def link(parent, child, s, k_lateral, k_yaw):
        dy, dy0 = {parent: 1.0, parent + 1: s, child: -1.0}, -kap * s ** 2 / 2
        dpsi, dpsi0 = {parent + 1: 1.0, child + 1: -1.0}, -kap * s
        # forces on the child +k Δ, on the parent −k Δ, and on the parent's yaw the lateral force's moment −s k Δy
        for row, k, lin, const in ((child, k_lateral, dy, dy0), (child + 1, k_yaw, dpsi, dpsi0),
                                   (parent, -k_lateral, dy, dy0), (parent + 1, -k_yaw, dpsi, dpsi0),
                                   (parent + 1, -s * k_lateral, dy, dy0)):
            for col, c in lin.items():
                K[row, col] -= k * c
            F[row] += k * const

    prim, sec = p.primary, p.secondary
    for j, s_bogie in enumerate((p.bogie_half_spacing, -p.bogie_half_spacing)):
        link(0, 2 + 2 * j, s_bogie, 2 * sec.ky, 2 * sec.kx * sec.lateral_half_spacing ** 2)
        for k, s_axle in enumerate((p.half_wheelbase, -p.half_wheelbase)):
            link(2 + 2 * j, 6 + 2 * (2 * j + k), s_axle, 2 * prim.ky, 2 * prim.kx * prim.lateral_half_spacing ** 2)
    axle_load = 2 * p.static_wheel_load
    for i in range(4):
        y, psi = 6 + 2 * i, 7 + 2 * i
        K[psi, y] += 2 * f11 * b0 * lam / r0
        F[psi] -= 2 * f11 * b0 * b0 * kap
        K[y, psi] -= 2 * f22
        K[y, y] += axle_load * lam / b0
    for row, mass in [(0, p.carbody.mass), (2, p.bogie.mass), (4, p.bogie.mass)] + [(6 + 2 * i, p.wheelset.mass)
                                                                                    for i in range(4)]:
        F[row] -= mass * a_nc
    return np.linalg.solve(K, F)


@pytest.mark.slow
@pytest.mark.parametrize("speed_kmh, balanced, distance_m", [(50.0, True, 600.0), (200.0, False, 800.0)])
def test_the_car_in_a_large_curve_settles_where_linear_curving_theory_puts_it(tmp_path, speed_kmh, balanced,
                                                                              distance_m):
    """CRH car, conical 1:40 wheels, Kalker's linear law, through R 15 000 m — at 50 km/h on balance cant, and at
    200 km/h on no cant (a_nc 0.21 m/s², 32 mm deficiency) — on the shipped track made laterally rigid (the
    theory's assumption: fastener and ballast lateral and the pad roll stiffness × 100). Every wheelset's offset
    and angle of attack against the linear steady-curving solution above (measured at balance: y within 0.7 %,
    ψ within 1.2 %, ψ = ±0.077 mrad, the yaw-stiff bogie's wheelsets nearly parallel; at 200 km/h: y within
    0.5 %, ψ within 1.5 %, both wheelsets of a bogie nose in, the trailing one 0.22 mrad).

    Inputs of the theory, none from the run: f11, f22 = G a b C11, C22 at the static wheel load from the Hertz
    ellipse of the cone on UIC60's 300 mm crown (hertz_ellipse and KalkerCoefficients are checked against Hertz's
    and Kalker's published tables in test_hertz / test_creep), and the cone's rolling-radius difference with the
    wheelset's roll φ = Δr / 2b0: the contact moves across the rail head by R_crown φ and across the wheel by r0 φ,
    so Δr = 2 λ (y + (r0 + R_crown) φ), λe = λ / (1 − λ (r0 + R_crown) / b0) = 0.02562 (the model's geometry: 0.02559).
    On the shipped, flexible track the offsets come out 12–13 % smaller (the rails give way ~0.13 mm under the
    steering forces; README, Curved track)."""
    from vehicle_track_fmu.physics.creep import KalkerCoefficients
    from vehicle_track_fmu.physics.normal_contact import hertz_ellipse
    R, V = 15000.0, speed_kmh / 3.6
    text = (models_dir() / "tracks" / "zhai-ballasted.toml").read_text()
    stiff, n = re.subn(r"^(ky|k_roll) = ([0-9.e+]+)", lambda m: f"{m.group(1)} = {float(m.group(2)) * 100:.6g}",
                       text, flags=re.M)
    assert n == 3                                             # fastener ky, k_roll; ballast ky
    (tmp_path / "rigid-lateral.toml").write_text(stiff)
    cant_angle = math.atan(V ** 2 / (G_ACC * R)) if balanced else 0.0
    sc = _curve_scenario({"wheel_profile": "conical-1:40", "speed_kmh": speed_kmh, "creep_law": "kalker-linear",
                          "distance_m": distance_m, "track": str(tmp_path / "rigid-lateral.toml")},
                         segments=[{"kind": "tangent", "length": 20.0}, {"kind": "transition", "length": 100.0},
                                   {"kind": "curve", "radius": R, "cant": RAIL_SPACING * math.sin(cant_angle),
                                    "length": 2000.0}])
    res = simulate(sc)
    p = sc.vehicle
    E, nu, r0, crown, b0, lam = 2.1e11, 0.3, 0.43, 0.300, RAIL_SPACING / 2, 1 / 40
    a, b, _, _ = hertz_ellipse(np.array([p.static_wheel_load]), np.array([1 / (2 * r0)]), np.array([1 / (2 * crown)]),
                               E, nu)
    C11, C22, _, _ = KalkerCoefficients(nu)(a, b)
    Gab = E / (2 * (1 + nu)) * float(a[0] * b[0])
    lam_e = lam / (1 - lam * (r0 + crown) / b0)
    q = _linear_steady_curving(p, R, V, cant_angle, Gab * float(C11[0]), Gab * float(C22[0]), lam_e, r0, b0)
    x = res["x_vehicle"]
    late, settled = x > distance_m - 150.0, (x > distance_m - 300.0) & (x <= distance_m - 150.0)
    for i in range(1, 5):
        y, psi = res[f"ws{i}.y_rel"], res[f"ws{i}.aoa"]
        assert y[late].mean() == pytest.approx(y[settled].mean(), rel=1e-3)          # steady
        assert y[late].mean() == pytest.approx(q[4 + 2 * i], rel=0.02), i
        assert psi[late].mean() == pytest.approx(q[5 + 2 * i], rel=0.02), i
        assert res[f"ws{i}.L.two_point"].max() == 0                                   # on the tread only
    assert q[6] < q[8] < 0 and q[7] < q[9] and q[9] > 0    # leading further out and less nose-in than trailing


# ---- dynamics through a curve -------------------------------------------------------------------

V_200 = 200 / 3.6


def _quasi_static(result, x_from=500.0):
    sel = result["x_vehicle"] > x_from
    return {k: float(result[k][sel].mean()) for k in result.dtype.names}


@pytest.fixture(scope="module")
def deficiency_run():
    """curve_r2800 as shipped: 200 km/h, R 2800 m, 100 mm cant; 800 m (the car body settles ~300 m in)."""
    return simulate(_curve_scenario({"distance_m": 800.0}))


def test_balance_speed_leaves_no_lateral_acceleration_and_no_net_lateral_force():
    R = 2800.0
    h_balance = RAIL_SPACING * math.sin(math.atan(V_200 ** 2 / (G_ACC * R)))     # tan φ = V² / (g R)
    segs = [dict(s) for s in read_toml(SCENARIOS / "curve_r2800.toml")["layout"]["segments"]]
    segs[2]["cant"] = h_balance
    qs = _quasi_static(simulate(_curve_scenario({"distance_m": 800.0}, segments=segs)))
    assert abs(qs["carbody.ay_track"]) < 0.01
    axle_load = 2 * _curve_scenario().vehicle.static_wheel_load
    # each bogie's two wheelsets: their steering forces (leading +, trailing −, ~4 kN) cancel
    for a, b in ((1, 2), (3, 4)):
        assert abs(qs[f"ws{a}.H"] + qs[f"ws{b}.H"]) < 0.01 * axle_load


def test_cant_deficiency_gives_the_non_compensated_acceleration(deficiency_run):
    qs = _quasi_static(deficiency_run)
    h, R = 0.100, 2800.0
    first_order = V_200 ** 2 / R - G_ACC * h / RAIL_SPACING                       # PHYSICS.md §11
    assert qs["carbody.ay_track"] == pytest.approx(first_order, rel=0.02)
    assert abs(qs["carbody.ay"]) < 0.005                                          # quasi-static: at rest in its frame
    # outputs in the curve: the layout under the leading wheelset, and the high (left) rail loaded more
    assert qs["track.curvature_ws1"] == pytest.approx(1 / R) and qs["track.cant_ws1"] == pytest.approx(h)
    assert qs["ws1.L.Q"] > qs["ws1.R.Q"] and qs["ws1.y_rel"] < 0


def test_curving_does_not_depend_on_the_step(deficiency_run):
    fine = simulate(_curve_scenario({"distance_m": 800.0, "dt": 5e-4, "output_interval": 5e-4}))
    a, b = _quasi_static(deficiency_run), _quasi_static(fine)
    scale_aoa = max(abs(a[f"ws{j}.aoa"]) for j in range(1, 5))
    for j in range(1, 5):
        assert a[f"ws{j}.aoa"] == pytest.approx(b[f"ws{j}.aoa"], abs=0.02 * scale_aoa)
        for side in "LR":
            key = f"ws{j}.{side}.Y"
            assert a[key] == pytest.approx(b[key], rel=0.02, abs=0.02 * 1e3)
            assert a[f"ws{j}.{side}.Q"] == pytest.approx(b[f"ws{j}.{side}.Q"], rel=1e-3)


def test_an_all_tangent_layout_changes_nothing():
    base = read_toml(SCENARIOS / "example1.toml")
    plain = simulate(scenario_from_dict(dict(base, distance_m=20.0), "plain", SCENARIOS))
    tangent = simulate(scenario_from_dict(dict(base, distance_m=20.0, layout={"segments": [
        {"kind": "tangent", "length": 500.0}]}), "tangent", SCENARIOS))
    for name in plain.dtype.names:
        assert np.array_equal(plain[name], tangent[name]), name


# ---- the layout from inputs (a track geometry source in a co-simulation) ------------------------------

def _driven_run(distance=400.0, h=2e-3, until=None):
    """curve_r2800 with a tangent layout of its own, its layout's curvature and cant fed in as inputs at the
    leading wheelset's position at every communication point (as a layout source FMU would)."""
    ref_sc = _curve_scenario({"distance_m": distance})
    layout = TrackLayout(ref_sc.layout, RAIL_SPACING)
    sc = _curve_scenario({"distance_m": distance}, segments=[{"kind": "tangent", "length": 1.0}])
    sim = Simulator(sc)
    n = int(round((until or sc.duration) / h))
    rows = []
    for k in range(n):
        x = sc.start_x + sc.speed * k * h
        sim.advance_to((k + 1) * h, {"track.curvature": float(layout.curvature(x)),
                                     "track.cant": float(layout.cant(x))})
        rows.append(sim.outputs())
    return ref_sc, sim, rows, (np.arange(n) + 1) * h


def test_curvature_and_cant_inputs_reproduce_the_scenario_layout():
    """Coupling error of the first-order hold at a 2 ms communication step (measured: quasi-static Y, Q,
    aoa within 0.1 %; pointwise the transition's lateral wandering differs as much as a 1 mm shift of the
    layout makes it differ, the state being sensitive there)."""
    ref_sc, sim, rows, t = _driven_run()
    ref = simulate(ref_sc)
    sel = t > 4.0
    for key in ("ws1.L.Y", "ws2.L.Y", "ws1.L.Q", "ws1.R.Q", "ws2.aoa", "carbody.ay_track", "track.curvature_ws1"):
        driven = np.array([r[key] for r in rows])[sel]
        expected = np.interp(t[sel], ref["time"], ref[key])
        assert driven.mean() == pytest.approx(expected.mean(), rel=5e-3), key
    # the samples behind the trailing wheelset are dropped: a bounded history
    assert sim.model.layout_samples.shape[0] < 400


def test_a_driven_layout_survives_a_state_round_trip():
    """A state taken while the inputs drive the layout restores the samples as they were: a detour with
    other inputs, restored, continues exactly as a run that never took it."""
    gentle = {"track.curvature": 1e-6, "track.cant": 1e-4}            # a gentle start of a curve
    detour, onward = {"track.curvature": -2e-6, "track.cant": -1e-4}, {"track.curvature": 2e-6, "track.cant": 2e-4}
    _, sim, _, _ = _driven_run(distance=60.0, until=0.4)
    sim.advance_to(0.42, gentle)
    st = sim.get_state()
    sim.advance_to(0.45, detour)
    sim.advance_to(0.47, detour)
    sim.set_state(st)
    sim.advance_to(0.45, onward)
    sim.advance_to(0.47, onward)
    _, straight, _, _ = _driven_run(distance=60.0, until=0.4)
    straight.advance_to(0.42, gentle)
    straight.advance_to(0.45, onward)
    straight.advance_to(0.47, onward)
    assert straight.model.layout_samples.shape[0] >= 2
    assert np.array_equal(sim.model.layout_samples, straight.model.layout_samples)
    assert np.array_equal(sim.output_vector(), straight.output_vector())


@pytest.mark.parametrize("name, value, message", [("track.curvature", 0.02, "radius under 100"),
                                                  ("track.cant", 150.0, "exceeds"),
                                                  ("track.cant", math.nan, "not finite")])
def test_track_geometry_inputs_out_of_range_are_refused(name, value, message):
    from vehicle_track_fmu.simulator import SimulationError
    sim = Simulator(_curve_scenario({"distance_m": 20.0}))
    with pytest.raises(SimulationError, match=message):
        sim.advance_to(0.01, {name: value})


@pytest.mark.slow
def test_flange_root_contact_in_the_tight_curve_constraint_at_2_ms_equals_hertz():
    """curve_r600 (100 km/h, 77 mm deficiency): the leading outer wheel runs on its flange root with its
    creep force saturated. Two normal-contact models written apart — the rigid constraint at the paper's
    2 ms and the Hertz spring at 0.1 ms — give its quasi-static lateral and vertical force within 5 %
    (measured +0.6 % and +0.01 %), and the constraint model's Y there is steady (before the sliding
    contacts' direction was linearised it chattered and derailed at 5.8 s: README, Curved track)."""
    from vehicle_track_fmu import load_scenario
    runs = {}
    for label, extra in (("hertz", ['contact_model="hertz"', "dt=1e-4"]), ("constraint", ["dt=2e-3"])):
        res = simulate(load_scenario("curve_r600", ["distance_m=200", "output_interval=2e-3", *extra]))
        inside = res["x_vehicle"] > 150.0                     # in the circle, settled
        runs[label] = {k: float(res[f"ws1.L.{k}"][inside].mean()) for k in ("Y", "Q", "delta")}
        runs[label]["Y_std"] = float(res["ws1.L.Y"][inside].std())
    assert runs["hertz"]["delta"] > 0.3                       # on the flange root (tread: < 0.1 rad)
    for k in ("Y", "Q"):
        assert runs["constraint"][k] == pytest.approx(runs["hertz"][k], rel=0.05), (k, runs)
    assert runs["constraint"]["Y_std"] < 0.05 * runs["constraint"]["Y"], runs      # steady (measured 1.1 %)
