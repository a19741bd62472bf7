"""The paper's polar equations (34)-(35) against the kernel's Cartesian form, state by state."""

import math

import numpy as np
import pytest

from pipeline.model import equations_of_motion, load_params
from pipeline.model.equations import generalized_forces
from pipeline.model.kernel import _accelerations
from pipeline.model.solver import member_param_column
from pipeline.model import kernel as K


def kernel_polar_accelerations(params, t, r, theta, r_dot, theta_dot, phi, series):
    """Evaluate the kernel's Cartesian accelerations and project them on e_r, e_theta."""
    x, y = r * math.sin(theta), r * math.cos(theta)
    e_r = np.array([math.sin(theta), math.cos(theta)])
    e_theta = np.array([math.cos(theta), -math.sin(theta)])
    vx, vy = r_dot * e_r + r * theta_dot * e_theta
    c = member_param_column(params)
    d = params.derived
    h = d.stabilizer_clearance * (1 + math.cos(phi)) / 2
    omega = d.omega
    ax, ay = _accelerations(
        x, y, vx, vy, math.hypot(x, y), math.hypot(vx, vy), math.sin(omega * t), math.cos(omega * t),
        h * math.sin(d.friction_angle), h * math.cos(d.friction_angle),
        c[K.ROW_STIFFNESS], c[K.ROW_PAPER_GAP], c[K.ROW_GYROSCOPIC], c[K.ROW_ECCENTRIC_FORCE],
        c[K.ROW_DAMPING], c[K.ROW_STABILIZER_CLEARANCE], c[K.ROW_COLLAR_CLEARANCE],
        c[K.ROW_SURFACE_SPEED], c[K.ROW_HERTZ], c[K.ROW_FRICTION], c[K.ROW_SIN2_BETA], series, True,
    )
    a = np.array([ax, ay])
    # a = (r'' - r theta'^2) e_r + (r theta'' + 2 r' theta') e_theta
    r_ddot = a @ e_r + r * theta_dot**2
    theta_ddot = (a @ e_theta - 2 * r_dot * theta_dot) / r
    return r_ddot, theta_ddot


@pytest.mark.parametrize("medium", ["air", "mud"])
@pytest.mark.parametrize("law", ["bending", "paper"])
@pytest.mark.parametrize("branch", ["inside_s0", "stabilizers", "wall"])
@pytest.mark.parametrize("beta_deg, series", [(0.5, True), (0.5, False), (5.0, False)])
def test_polar_equals_cartesian(medium, law, branch, beta_deg, series):
    """Both forms of r cos(alpha) in the kernel: the series (small beta) and the square root."""
    params = load_params(medium=medium, overrides={"model.restoring_law": law, "contact.friction_angle_deg": beta_deg})
    d = params.derived
    rng = np.random.default_rng(12345)
    bounds = {
        "inside_s0": (1e-5, d.stabilizer_clearance),
        "stabilizers": (d.stabilizer_clearance * 1.01, d.collar_clearance),
        "wall": (d.collar_clearance * (1 + 1e-7), d.collar_clearance + 2e-4),
    }[branch]
    for _ in range(200):
        t = rng.uniform(0, 100)
        r = rng.uniform(*bounds)
        theta = rng.uniform(-math.pi, math.pi)
        r_dot = rng.normal(0, 0.3)
        theta_dot = rng.normal(0, 15)
        phi = rng.uniform(0, math.pi)
        polar = equations_of_motion(params, t, r, theta, r_dot, theta_dot, phi)
        cartesian = kernel_polar_accelerations(params, t, r, theta, r_dot, theta_dot, phi, series)
        # both are sums of forces of up to ~1e7 N (Hertz) over m ~ 3e3 kg evaluated in a different
        # order: agreement to 1e-9 relative of the largest term is round-off, not physics (a sign
        # error in the gyroscopic term, the smallest, would show as ~1e-4 m/s^2)
        scale_r = 1 + abs(polar[0])
        scale_theta = 1 + abs(polar[1])
        assert cartesian[0] == pytest.approx(polar[0], rel=1e-9, abs=1e-9 * scale_r)
        assert cartesian[1] == pytest.approx(polar[1], rel=1e-9, abs=1e-9 * scale_theta)


def test_branches_of_f1_f2(air):
    d = air.derived
    # r <= s_0: no force at all
    assert generalized_forces(air, 0.5 * d.stabilizer_clearance, 3.0, 1.0) == (0.0, 0.0)
    # phi = pi makes h = 0: a pure spring K_b r towards the centre, no tangential part
    F1, F2 = generalized_forces(air, 0.02, 3.0, math.pi)
    assert F1 == pytest.approx(-d.bending_stiffness * 0.02) and F2 == pytest.approx(0.0, abs=1e-12)
    # on the wall: Hertz normal force and friction opposing the slip r theta_dot + R_o Omega
    r = d.collar_clearance + 1e-5
    normal = air.contact_hertz_coefficient * 1e-5**1.5
    F1, F2 = generalized_forces(air, r, 0.0, math.pi)
    assert F1 == pytest.approx(-d.bending_stiffness * r - normal)
    assert F2 == pytest.approx(-air.contact_friction_coefficient * normal)  # slip = R_o Omega > 0
    F1, F2 = generalized_forces(air, r, -50.0, math.pi)  # slipping backwards faster than rolling
    assert F2 == pytest.approx(+air.contact_friction_coefficient * normal)


def test_paper_law_is_eq13(air):
    paper = load_params(overrides={"model.restoring_law": "paper"})
    d = paper.derived
    r = 3 * d.stabilizer_clearance
    F1, _ = generalized_forces(paper, r, 0.0, math.pi)
    assert F1 == pytest.approx(-d.bending_stiffness * r / (r - d.stabilizer_clearance) * r)


def test_polar_form_rejects_r_zero(air):
    with pytest.raises(ValueError):
        equations_of_motion(air, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


@pytest.mark.parametrize("law", ["bending", "paper"])
@pytest.mark.parametrize("branch", ["inside_s0", "stabilizers", "wall"])
def test_cartesian_reference_equals_polar_form(law, branch):
    """``equations.cartesian_accelerations`` (the scipy reference's right-hand side) projected on
    e_r, e_theta gives the paper's polar accelerations in all three branches of F1/F2."""
    from pipeline.model.equations import cartesian_accelerations

    params = load_params(overrides={"model.restoring_law": law})
    d = params.derived
    bounds = {"inside_s0": (1e-5, d.stabilizer_clearance), "stabilizers": (d.stabilizer_clearance * 1.01, d.collar_clearance),
              "wall": (d.collar_clearance * (1 + 1e-7), d.collar_clearance + 2e-4)}[branch]
    rng = np.random.default_rng(7)
    for _ in range(100):
        t, r, theta = rng.uniform(0, 100), rng.uniform(*bounds), rng.uniform(-math.pi, math.pi)
        r_dot, theta_dot, phi = rng.normal(0, 0.3), rng.normal(0, 15), rng.uniform(0, math.pi)
        e_r = np.array([math.sin(theta), math.cos(theta)])
        e_theta = np.array([math.cos(theta), -math.sin(theta)])
        vx, vy = r_dot * e_r + r * theta_dot * e_theta
        a = np.array(cartesian_accelerations(params, t, r * math.sin(theta), r * math.cos(theta), vx, vy, phi))
        polar = equations_of_motion(params, t, r, theta, r_dot, theta_dot, phi)
        assert a @ e_r + r * theta_dot**2 == pytest.approx(polar[0], rel=1e-9, abs=1e-9 * (1 + abs(polar[0])))
        assert (a @ e_theta - 2 * r_dot * theta_dot) / r == pytest.approx(polar[1], rel=1e-9,
                                                                          abs=1e-9 * (1 + abs(polar[1])))
