"""S1002 / UIC60 1:40 contact geometry (PHYSICS.md §3): symmetric tread contact, flange jump, 3-D search."""
import numpy as np
import pytest

from vehicle_track_fmu.config import ConfigError, models_dir
from vehicle_track_fmu.physics.contact_geometry import ContactGeometry, ContactTable
from vehicle_track_fmu.physics.profiles import conical_wheel, read_profile


@pytest.fixture(scope="module")
def geometry():
    w = read_profile(models_dir() / "profiles" / "MBench_S1002_v3.prw")
    r = read_profile(models_dir() / "profiles" / "MBench_UIC60_v3.prr")
    return ContactGeometry(w, r, 0.43, 0.75, 1.435)


@pytest.fixture(scope="module")
def table(geometry):
    return ContactTable(geometry)


def test_simpack_profiles_read_in_metres_and_oriented():
    w = read_profile(models_dir() / "profiles" / "MBench_S1002_v3.prw")
    r = read_profile(models_dir() / "profiles" / "MBench_UIC60_v3.prr")
    assert w.kind == "wheel" and r.kind == "rail"
    assert w.z.max() == pytest.approx(0.028, abs=2e-4)            # S1002 flange height 28 mm
    assert w.e[np.argmax(w.z)] > 0                                 # flange towards the track centre
    assert 0.07 < r.e.max() - r.e.min() < 0.08                    # UIC60 head ~72 mm (+ cant)
    with pytest.raises(ConfigError, match="rail profile"):
        read_profile(models_dir() / "profiles" / "MBench_S1002_v3.prw", "rail")


def test_malformed_profile_file(tmp_path):
    p = tmp_path / "x.prr"
    p.write_text("header.begin\n type = 0\nheader.end\npoint.begin\n1.0 abc\npoint.end\n")
    with pytest.raises(ConfigError, match="malformed profile point"):
        read_profile(p)


def test_centred_wheelset_contacts_tread_near_tape_circle(table):
    pts, _ = table.lookup(np.array([0.0]))
    assert pts.gap[0, 0] == pytest.approx(0.0, abs=1e-9)
    # expected for new S1002 on UIC60 1:40: tread contact a few mm from the tape circle, on the rail crown,
    # contact angle close to the 1:40 cant, rolling radius within 0.1 mm of nominal
    assert -6e-3 < pts.e_wheel[0, 0] < 0
    assert 0.018 < pts.delta[0, 0] < 0.032
    assert abs(pts.radius[0, 0] - 0.43) < 1e-4
    assert pts.gap[0, 1:].min() > 1e-3                             # flange root and face far from contact


def test_left_and_right_are_mirror_images(geometry):
    """In the side frame both wheels share one geometry: a shift +d on one side is -d on the other."""
    d = np.array([0.003, -0.003])
    p = geometry.search(d)
    assert p.e_wheel[0, 0] != p.e_wheel[1, 0]                     # the two sides see different contacts
    q = geometry.search(-d)
    assert q.e_wheel[1, 0] == pytest.approx(p.e_wheel[0, 0])


def test_contact_jumps_to_flange_with_outward_shift(table):
    jump = table.flange_contact_shift()
    # S1002/UIC60 1:40 at 1435/1360 mm: flange-root contact from ≈ 5 mm, full flange (≈ 70°) by ≈ 7 mm
    assert 0.004 < jump < 0.007
    pts, _ = table.lookup(np.array([-0.0075]))
    assert pts.gap[0, 2] < min(pts.gap[0, 0], pts.gap[0, 1])       # the flange face carries the contact
    assert np.degrees(pts.delta[0, 2]) == pytest.approx(70, abs=5)


def test_search_matches_table_and_sees_perturbation(geometry, table):
    de = np.linspace(-0.004, 0.004, 9)
    full = geometry.search(de)
    tab, _ = table.lookup(de)
    assert np.allclose(full.gap[:, 0], tab.gap[:, 0], atol=2e-7)
    assert np.allclose(full.e_wheel[:, 0], tab.e_wheel[:, 0], atol=2e-4)
    # a uniform upward rail perturbation r lowers the gap by r exactly
    up = geometry.search(de, rail_perturbation=np.full(geometry.n_rail, 1e-4))
    assert np.allclose(up.gap[:, 0], full.gap[:, 0] - 1e-4, atol=1e-12)
    # a narrow bump on the gauge side moves the centred contact onto it (3-D irregularity)
    s = geometry.rail_grid()
    bump = 3e-4 * np.exp(-((s - 0.020) ** 2) / (2 * 0.002 ** 2))
    moved = geometry.search(np.zeros(1), rail_perturbation=bump)
    assert moved.s_rail[0, 0] == pytest.approx(0.020, abs=2e-3)


def test_roll_and_yaw_change_the_contact(geometry):
    base = geometry.search(np.zeros(1))
    rolled = geometry.search(np.zeros(1), phi=np.array([2e-3]))
    assert rolled.gap[0, 0] > base.gap[0, 0]                      # the inner side going down lifts this wheel
    yawed = geometry.search(np.array([-0.008]), psi=np.array([5e-3]))
    assert abs(yawed.x_lead[0, 2]) > 1e-3                         # flange contact leads/lags the axle (mm)


def test_conical_profile_geometry():
    w = conical_wheel(1 / 40)
    r = read_profile(models_dir() / "profiles" / "MBench_UIC60_v3.prr")
    g = ContactGeometry(w, r, 0.43, 0.75, 1.435)
    t = ContactTable(g)
    p, _ = t.lookup(np.array([0.002, -0.002]))
    # a cone: rolling radius changes by conicity × shift
    assert (p.radius[1, 0] - p.radius[0, 0]) == pytest.approx(0.004 / 40, rel=0.05)


def test_the_cone_has_s1002s_flange_clearance():
    """The conical wheel's flange face crosses 10 mm above the tape circle where the S1002 file's does (37.5 mm
    from the tape circle, 32.5 mm from the flange back: EN 13715's nominal flange thickness), so on UIC60 1:40 at
    1435 / 1360 mm the cone stays on its tread with Δr = 2 λe y out to 5.5 mm of shift (the cone with its
    flange 4 mm too thick met the gauge corner at 1.9 mm)."""
    from vehicle_track_fmu.physics.wheelset_geometry import characteristic_functions

    def face_at_10mm(profile):
        top = int(np.argmax(profile.z))
        return float(np.interp(0.010, profile.z[:top + 1], profile.e[:top + 1]))

    s1002 = read_profile(models_dir() / "profiles" / "MBench_S1002_v3.prw")
    cone = conical_wheel(1 / 40)
    assert face_at_10mm(cone) == pytest.approx(face_at_10mm(s1002), abs=5e-5)
    assert face_at_10mm(s1002) == pytest.approx(0.0375, abs=5e-5)
    rail = read_profile(models_dir() / "profiles" / "MBench_UIC60_v3.prr")
    ys = np.arange(0.5, 5.50001, 0.05) * 1e-3
    ch = characteristic_functions(ContactGeometry(cone, rail, 0.43, 0.75, 1.435), ys)
    slope = ch["delta_r"] / (2 * ys)
    assert np.ptp(slope) < 5e-3 * np.abs(slope).mean()
    assert not ch["two_point_L"].any() and not ch["two_point_R"].any()


def test_separable_perturbation_equals_the_explicit_grid(geometry):
    """uniform + amplitude · shape, evaluated inside the search, gives the contacts of the same
    perturbation written out per wheel on the rail grid."""
    s = geometry.rail_grid()
    shape = np.exp(-(s - 7e-3) ** 2 / (2 * 8e-3 ** 2))
    de = np.array([-4e-3, 0.0, 3e-3, 6e-3])
    uniform, amplitude = np.array([1e-4, -2e-4, 0.0, 3e-4]), np.array([2e-3, -1e-3, 5e-4, 0.0])
    a = geometry.search(de, rail_perturbation=shape, uniform=uniform, amplitude=amplitude)
    b = geometry.search(de, rail_perturbation=uniform[:, None] + amplitude[:, None] * shape[None, :])
    for f in ("gap", "e_wheel", "s_rail", "delta", "radius"):
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-12), f
    assert np.ptp(a.s_rail[:, 0]) > 1e-3                              # the wheels sit at different points


def test_rolled_table_follows_the_search_across_a_contact_point_jump(geometry, table):
    """The table's roll axis: read at de − R0 φ it gives the search of the rolled wheel, also where the
    tread contact jumps across the head; the unrolled table rolled afterwards (gap + arm φ) does not."""
    e = table.fields["e_wheel"][:, 0]
    jumps = np.nonzero(np.abs(np.diff(e)) > 3e-3)[0]
    assert jumps.size > 0                                          # S1002 / UIC60 has them
    phi = 5e-3
    i = jumps[np.argmin(np.abs(table.de[jumps]))]                  # the jump nearest the centre
    de = np.linspace(table.de[i] - 3 * table.step, table.de[i] + 4 * table.step, 141) + geometry.R0 * phi
    rolled = geometry.search(de, np.full(de.size, phi))
    tab, _ = table.lookup(de - geometry.R0 * phi, np.full(de.size, phi))
    unrolled, _ = table.lookup(de - geometry.R0 * phi)
    old = unrolled.gap[:, 0] + unrolled.arm[:, 0] * phi
    assert np.abs(tab.gap[:, 0] - rolled.gap[:, 0]).max() < 3e-7        # measured 6e-8
    assert np.abs(old - rolled.gap[:, 0]).max() > 1e-5                   # measured 5.2e-5 (Δarm φ)


@pytest.mark.parametrize("roll", [0.0, -0.004, 0.0037])
def test_table_lookup_never_mixes_an_open_zone_into_a_gap(table, roll):
    """A fine scan (1 µm of shift) across the table: a zone is either open (OFF_RAIL_GAP) or has a gap of
    profile size (< 50 mm), never an interpolation of the two; and the wheel's gap (the smaller of its two
    zones) is continuous — it changes per µm by at most the contact slope (tan δ ≤ tan 70° = 2.75). Interpolating an
    open corner into a real one gave gaps of 20–900 mm, then sudden penetrations of 0.1–1 mm: a 556 kN
    one-sample flange-root force of the Hertz model (example 1's track, German high, 200 km/h)."""
    de = np.arange(-0.012, 0.012, 1e-6)
    pts, _ = table.lookup(de, np.full(de.size, roll))
    g = pts.gap
    assert not ((g > 0.05) & (g < 0.5)).any()
    gmin = g.min(axis=1)
    assert np.abs(np.diff(gmin)).max() < 3.0 * 1e-6            # the flange's 70°: tan 2.75


@pytest.mark.parametrize("roll", [0.0, 0.002])
def test_the_tables_trace_line_follows_the_yawed_search(geometry, table, roll):
    """A contact table holds unyawed wheels; trace_line puts a yawed wheel's contact on its trace line from
    the unyawed contact alone (x_c = r sin θ, tan θ = −(tan δ − φ) sin ψ; the gap falls by r (1 − cos θ)).
    Against the search, which re-minimises the gap over every profile point of the yawed wheel's trace
    line (an independent evaluation): a fine scan through tread, flange root and flange (de = −9…+3 mm,
    0.05 mm), yaw ±2 and ±5 mrad. Where the flange carries the contact, x_c is millimetres (the spin term
    of a yawed flange contact, ψ / cos δ); a table without it put every contact under the axle."""
    from vehicle_track_fmu.physics.contact_geometry import N_ZONES, OFF_RAIL_GAP, trace_line
    de = np.round(np.arange(-9.0, 3.00001, 0.05), 2) * 1e-3
    n = de.size
    flange_lead = 0.0
    for psi in (2e-3, -2e-3, 5e-3, -5e-3):
        rolls, yaws = np.full(n, roll), np.full(n, psi)
        unyawed = geometry.search(de, rolls)
        yawed = geometry.search(de, rolls, yaws)
        x_lead, gap = trace_line(unyawed.gap, unyawed.delta, unyawed.radius, rolls, yaws)
        for z in range(N_ZONES):
            closed = (unyawed.gap[:, z] < OFF_RAIL_GAP) & (yawed.gap[:, z] < OFF_RAIL_GAP)
            # the same contact point (yaw moves it by ≤ 0.07 mm here; a jump between minima is not it)
            same = closed & (np.abs(yawed.e_wheel[:, z] - unyawed.e_wheel[:, z]) < 2e-4)
            assert same.sum() > 0.9 * closed.sum()
            # within 0.5 mm of a zone's split the zone's local minimum is just born (the flange face at
            # de = −6.6 mm, unrolled: 4.7 µm above the root's) and shallow, so the yaw moves it along the
            # profile, which the trace line leaves out: there x_c within 8.1 %, the gap's fall 3.2 of 35.7 µm
            splits = np.array([geometry.e_split, geometry.e_face])
            near_split = (np.abs(unyawed.e_wheel[same, z][:, None] - splits[None, :]) < 5e-4).any(axis=1)
            ref = yawed.x_lead[same, z]
            rel = np.abs(x_lead[same, z] - ref) / np.abs(ref)
            # the search takes x_c at the profile grid point of the minimum (0.1 mm steps, quantised where
            # the flange's slope changes fast): measured median 0.2–0.4 %, largest 5.5 % (flange, 5 mrad)
            assert np.median(rel) < 0.01 and rel[~near_split].max() < 0.06, (psi, z)
            assert (rel[near_split] < 0.12).all(), (psi, z)
            drop, drop_ref = unyawed.gap[same, z] - gap[same, z], unyawed.gap[same, z] - yawed.gap[same, z]
            # measured: within 2.4 µm of a 43 µm drop (5 mrad on the flange)
            err = np.abs(drop - drop_ref)
            assert (err[~near_split] <= 0.07 * np.abs(drop_ref[~near_split]) + 5e-8).all(), (psi, z)
            assert (err[near_split] <= 0.12 * np.abs(drop_ref[near_split]) + 5e-8).all(), (psi, z)
            if z >= 1:
                flange_lead = max(flange_lead, np.abs(ref).max())
    assert flange_lead > 5e-3                     # the flange's contact leads the axle by > 5 mm at 5 mrad
    # and the table path reads it: the same trace line on the table's contacts
    tab, _ = table.lookup(de - geometry.R0 * roll, np.full(n, roll))
    x_tab, _ = trace_line(tab.gap, tab.delta, tab.radius, np.full(n, roll), np.full(n, 5e-3))
    assert np.abs(x_tab).max() > 5e-3


def _raw_gaps(geometry, de, roll=0.0):
    """The gap of every wheel-profile point of unyawed wheels rolled by ``roll`` (n, m), straight from the
    profiles (the search's first stage, before any zone is chosen)."""
    n = de.size
    zero = np.zeros(n)
    gap, _, _ = geometry._gaps(de + geometry.R0 * roll, np.full(n, roll), zero, np.zeros((1, 1)), zero, zero, False)
    return gap


TWO_TREAD_MINIMA = pytest.mark.xfail(strict=True, reason=(
    "not built: S1002/UIC60 1:40 has two tread minima 1–20 µm apart at shifts −0.5…+0.3 mm (e ≈ −4…+1 and "
    "+7…+8.5 mm); one tread zone reports the deeper only (issue 12, multi-point contact on the tread)"))


@pytest.mark.parametrize("part", ["flange", pytest.param("tread", marks=TWO_TREAD_MINIMA)])
@pytest.mark.parametrize("roll", [0.0, 0.003])
def test_every_separate_local_minimum_near_contact_is_a_contact(geometry, roll, part):
    """Multi-point contact (issue 12): each separate local minimum of a wheel's gap function that comes
    within 0.1 mm of its closest point is reported by a zone — at its place (0.2 mm) and with its gap
    (the zone's parabola refinement can only lower it, within the parabola's bound). Checked on the raw
    gaps of every profile point over a fine scan of shifts, independent of the zones, for the minima on
    the flange (beyond the tread's split) and on the tread. With one zone for the flange root and face, the
    face's minimum (δ ≈ 1.18 rad) went unreported at −6.60…−6.65 mm while the root's carried (δ ≈ 0.7)."""
    from vehicle_track_fmu.physics.contact_geometry import OFF_RAIL_GAP
    de = np.round(np.arange(-9.0, 3.00001, 0.01), 2) * 1e-3
    raw = _raw_gaps(geometry, de, roll)
    pts = geometry.search(de + geometry.R0 * roll, np.full(de.size, roll))
    step = geometry.step
    ew = geometry.ew
    two_minima = 0
    for a in range(de.size):
        g = raw[a]
        inner = (g[1:-1] < g[:-2]) & (g[1:-1] <= g[2:]) & (g[1:-1] < OFF_RAIL_GAP)
        k = np.where(inner)[0] + 1
        k = k[g[k] <= g.min() + 1e-4]
        k = k[ew[k] > geometry.e_split] if part == "flange" else k[ew[k] <= geometry.e_split]
        # separate minima: more than 1 mm apart along the profile (a flat bottom's twin points are one)
        keep = [k[0]] if k.size else []
        for j in k[1:]:
            if ew[j] - ew[keep[-1]] > 1e-3:
                keep.append(j)
            elif g[j] < g[keep[-1]]:
                keep[-1] = j
        two_minima += len(keep) > 1
        for j in keep:
            near = np.abs(pts.e_wheel[a] - ew[j]) < 2e-4 + step
            assert near.any(), (de[a], ew[j])
            z = np.where(near)[0][np.argmin(np.abs(pts.gap[a, near] - g[j]))]
            # a parabola through the grid minimum and its two neighbours has its vertex within half a step
            # and at most c/8 below the minimum (c = g₋ + g₊ − 2 g₀; ≈ 3 µm on the flange face against the
            # gauge corner): the zone's refined gap lies there
            c = g[j - 1] + g[j + 1] - 2 * g[j]
            assert g[j] - c / 8 - 1e-9 <= pts.gap[a, z] <= g[j] + 1e-9, (de[a], ew[j], z, pts.gap[a, z] - g[j])
    assert two_minima >= 1 or part == "tread"    # the scan does hit the root/face exchange (a band of ~0.01 mm)


@pytest.mark.parametrize("roll", [0.0, 0.0017, -0.004])
def test_a_table_zone_never_lies_below_its_profile_points(geometry, table, roll):
    """No spurious penetration from the table: a closed zone's interpolated gap is never below the lowest
    raw gap of that zone's profile points at the same shift, beyond the parabola refinement of a zone's
    minimum (≤ 3 µm, above) and the bilinear interpolation's error: measured ≤ 3.2 µm (the flange face).
    Where a zone's minimum appears within a table cell, the table holds the closed corner's contact;
    holding its gap constant too put the flange face 106–109 µm too deep (a Hertz contact pressed with a
    penetration it did not have); it is carried along the contact's slope."""
    from vehicle_track_fmu.physics.contact_geometry import OFF_RAIL_GAP
    de = np.arange(-0.0095, 0.004, 2e-6)
    tab, _ = table.lookup(de - geometry.R0 * roll, np.full(de.size, roll))
    raw = _raw_gaps(geometry, de - geometry.R0 * roll, roll)
    zf = geometry.zone_first
    worst = 0.0
    for z in range(zf.size - 1):
        lowest = raw[:, zf[z]:zf[z + 1]].min(axis=1)
        closed = tab.gap[:, z] < OFF_RAIL_GAP
        worst = max(worst, (lowest[closed] - tab.gap[closed, z]).max())
    assert worst < 5e-6, worst
