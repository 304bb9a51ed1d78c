"""The contact kinematics (wheel_rail.contact_point_jacobian) against rigid-body motion by finite differences.

A wheelset is put on S1002/UIC60 at a lateral shift and yaw with the roll at which both wheels touch
(wheelset_geometry), then moved as a rigid body — centre c(t) = (V t, y + ẏ t, z + ż t), rotation
R_z(ψ + ψ̇ t) R_x(φ + φ̇ t) R_y(β(t)), β̇ = β̇' − V/R0 — and the material point that sits at each contact
at t = 0 is followed: its velocity and the wheel's angular velocity by central differences of positions
and rotation matrices. The creepages of the model must equal these velocities, projected on the contact
frame and divided by V, within 1e-6 — at tread and at flange contact, both wheels.
"""
import numpy as np
import pytest

from vehicle_track_fmu.config import models_dir
from vehicle_track_fmu.physics.contact_geometry import ContactGeometry
from vehicle_track_fmu.physics.profiles import read_profile
from vehicle_track_fmu.physics.wheel_rail import SIGMA, Y_SIDE, WheelKinematics, contact_point_jacobian, creepages
from vehicle_track_fmu.physics.wheelset_geometry import wheelset_contact

R0, B0, V = 0.43, 0.75, 200 / 3.6
RATES = dict(yd=0.01, zd=0.005, rolld=0.02, spind=0.1, yawd=0.03)


@pytest.fixture(scope="module")
def geometry():
    w = read_profile(models_dir() / "profiles" / "MBench_S1002_v3.prw")
    r = read_profile(models_dir() / "profiles" / "MBench_UIC60_v3.prr")
    return ContactGeometry(w, r, R0, B0, 1.435)


def _rot(axis, a):
    c, s = np.cos(a), np.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _pose(t, roll, yaw, rates):
    spin = (rates["spind"] - V / R0) * t
    R = _rot("z", yaw + rates["yawd"] * t) @ _rot("x", roll + rates["rolld"] * t) @ _rot("y", spin)
    c = np.array([V * t, rates["yd"] * t, rates["zd"] * t])
    return c, R


def _finite_difference_creepages(p_wheel, delta, sigma, roll, yaw, rates, h=1e-6):
    """(ξ, η, spin) of the material point at p_wheel (wheelset axes at t = 0) by central differences."""
    (c1, R1), (c0, R0_), (cm, Rm) = (_pose(t, roll, yaw, rates) for t in (h, 0.0, -h))
    v = ((c1 + R1 @ p_wheel) - (cm + Rm @ p_wheel)) / (2 * h)
    W = (R1 - Rm) / (2 * h) @ R0_.T                      # ω× = Ṙ Rᵀ
    omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
    sd, cd = np.sin(delta), np.cos(delta)
    t_dir, n_k = np.array([0, sigma * cd, sd]), np.array([0, -sd, sigma * cd])
    return v[0] / V, v @ t_dir / V, omega @ n_k / V


def _model_creepages(c, rates):
    """The model's creepages for the two wheels of a WheelsetContact (rail at rest, no irregularity)."""
    n = 2
    pts = c.points
    arm_signed = Y_SIDE[:n, None] * pts.arm
    roll, yaw = np.full(n, c.roll), np.full(n, c.yaw)
    zeros = np.zeros(n)
    kin = WheelKinematics(y=zeros, yd=np.full(n, rates["yd"]), z=zeros, zd=np.full(n, rates["zd"]), roll=roll,
                          rolld=np.full(n, rates["rolld"]), spind=np.full(n, rates["spind"]), yaw=yaw,
                          yawd=np.full(n, rates["yawd"]), rail_w=zeros, rail_wd=zeros, rail_v=zeros, rail_vd=zeros,
                          rail_phi=zeros, rail_phid=zeros, speed=V)
    jac = contact_point_jacobian(pts.radius, arm_signed, pts.x_lead, roll, yaw)
    xi, eta, spin = creepages(kin, jac, pts.delta, R0, np.zeros_like(pts.delta), 0.0, zeros, zeros)
    return xi, eta, spin, arm_signed


@pytest.mark.parametrize("y_mm,zone", [(3.0, 0), (8.0, 2)], ids=["tread", "flange"])
def test_creepages_equal_the_relative_velocity_of_material_points(geometry, y_mm, zone):
    y = y_mm * 1e-3
    c = wheelset_contact(geometry, y, 2.4 * y)          # 2.4 mrad of yaw per mm of shift
    assert c.zone[1] == zone                             # the right wheel at tread / flange (face) contact
    xi, eta, spin, arm_signed = _model_creepages(c, RATES)
    for wheel in range(2):
        z = c.zone[wheel]
        r, xc = c.points.radius[wheel, z], c.points.x_lead[wheel, z]
        p = np.array([xc, arm_signed[wheel, z], np.sqrt(r * r - xc * xc)])
        ref = _finite_difference_creepages(p, c.points.delta[wheel, z], SIGMA[wheel], c.roll, c.yaw, RATES)
        got = (xi[wheel, z], eta[wheel, z], spin[wheel, z])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6, err_msg=f"wheel {'LR'[wheel]}")
    assert abs(c.points.x_lead[1, zone]) > (1e-3 if zone else 1e-5)     # the contact does lie off the axle


def test_lateral_creepage_of_a_yawed_wheelset_at_flange_contact_scales_as_yaw_over_cos_delta(geometry):
    """Pure rolling, yaw ψ, right wheel on its flange (δ ≈ 0.9–1.0 rad): |η| = (r/R0) ψ / cos δ to first
    order in ψ (the spin term Ω x_c at x_c ≈ r tan δ ψ adds ψ sin δ tan δ to the ψ cos δ of the axle's
    yaw: ψ (cos²δ + sin²δ) / cos δ)."""
    still = dict(yd=0.0, zd=0.0, rolld=0.0, spind=0.0, yawd=0.0)
    for psi in (2e-3, 5e-3):
        c = wheelset_contact(geometry, 8e-3, psi)
        assert c.zone[1] == 2                            # the flange face
        _, eta, _, _ = _model_creepages(c, still)
        d, r = c.points.delta[1, 2], c.points.radius[1, 2]
        expected = (r / R0) * psi / np.cos(d)
        assert abs(eta[1, 2]) == pytest.approx(expected, rel=0.02)
        assert abs(eta[1, 2]) > 2.5 * psi * np.cos(d)        # not the ψ cos δ of a contact under the axle
