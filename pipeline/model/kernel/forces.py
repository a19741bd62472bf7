"""The force evaluation both kernels share: the Cartesian accelerations of docs/model.md
section 3 (eqs. 12-29, branch-free) and the Hertz force of the deepest penetration."""

import math

from numba import njit

from .layout import ROW_HERTZ, ROW_MASS, SERIES_MAX_SIN2


@njit(inline="always", error_model="numpy")
def _accelerations(x, y, vx, vy, r, speed, sin_t, cos_t, h_sin_beta, h_cos_beta, stiffness,
                   paper_gap, gyroscopic, eccentric_force, damping, s_0, c_0, surface_speed,
                   hertz, friction, sin2_beta, series, contact):
    """Cartesian accelerations of docs/model.md section 3 at one state, branch-free, m/s^2.

    ``r = |(x, y)|`` and ``speed = |(vx, vy)|`` come from the caller (it needs them anyway).
    ``h_sin_beta, h_cos_beta`` are ``h sin(beta)`` and ``h cos(beta)`` with
    ``h = s_0 (1 + cos(phi))/2`` (eqs. 18-19). Force constants are per unit mass (``ROW_*``).
    ``series`` and ``contact`` are compile-time constants after inlining: ``series`` (see the
    comment on r cos(alpha)); ``contact=False`` leaves out the wall-contact terms, for blocks in
    which no lane's state can touch the wall (the terms are exactly zero there).
    """
    r2 = x * x + y * y
    stabilizers_loaded = r > s_0
    # One division gives both 1/r^2 and 1/(r - s_0). The gap is any positive value (1 m) in
    # lanes where the stabilizer term is masked off, and r^2 is floored at 1e-300 m^2 because at
    # r = 0 only the unit vectors are undefined: every radial force vanishes there (r <= s_0).
    gap = r - s_0 if stabilizers_loaded else 1.0
    inverse = 1.0 / (max(r2, 1e-300) * gap)
    inv_r2 = gap * inverse
    # Restoring force, eqs. (18)-(21). With r sin(alpha) = h sin(beta) (eq. 19),
    # r cos(alpha) = sqrt(r^2 - (h sin beta)^2) and F_1 e_r + F_2 e_theta =
    # -k (r cos(alpha) - h cos(beta)) (r cos(alpha) (x, y) + h sin(beta) (y, -x)) / r^2.
    # r cos(alpha): for sin^2(beta) <= SERIES_MAX_SIN2, u = sin^2(alpha) <= sin^2(beta) wherever
    # the term is active, and the series r (1 - u/2 - u^2/8 - u^3/16) of r sqrt(1 - u) is exact
    # to double precision. Each lane uses the series exactly when its own beta allows it, so its
    # result does not depend on its neighbours; ``series`` (True when every lane of the block
    # allows it) only spares the square root. The clamp keeps masked lanes (r <= s_0) finite.
    u = min(h_sin_beta * h_sin_beta * inv_r2, 1.0)
    r_cos_alpha = r * (1.0 - u * (0.5 + u * (0.125 + u * 0.0625)))
    if not series:
        exact = math.sqrt(max(r2 - h_sin_beta * h_sin_beta, 0.0))
        r_cos_alpha = r_cos_alpha if sin2_beta <= SERIES_MAX_SIN2 else exact
    k = stiffness + stiffness * paper_gap * (r2 * inverse)  # K_b (1 + s_0/(r - s_0)) or K_b
    bracket = k * (r_cos_alpha - h_cos_beta) * inv_r2 if stabilizers_loaded else 0.0
    ax = -bracket * (r_cos_alpha * x + h_sin_beta * y)
    ay = -bracket * (r_cos_alpha * y - h_sin_beta * x)
    if contact:
        # Wall contact, eqs. (22)-(23): -N e_r - sign(slip) mu N e_theta, e_theta = (y, -x)/r;
        # sign(r theta_dot + R_o Omega) = sign((vx y - vy x) + R_o Omega r) as r > 0 in contact.
        penetration = max(r - c_0, 0.0)
        normal = hertz * penetration * math.sqrt(penetration) * (r * inv_r2)
        slip = vx * y - vy * x + surface_speed * r
        sign = 1.0 if slip > 0.0 else (-1.0 if slip < 0.0 else 0.0)
        ax -= normal * (x + sign * friction * y)
        ay -= normal * (y - sign * friction * x)
    # eccentric forcing, quadratic damping (eqs. 26-27), gyroscopic moment (eq. 29)
    ax += eccentric_force * sin_t - damping * speed * vx + gyroscopic * vy
    ay += eccentric_force * cos_t - damping * speed * vy - gyroscopic * vx
    return ax, ay



@njit
def _hertz_force(L, j, penetration):
    """Hertz normal force k_h delta^1.5 (eq. 22) in N, for the largest penetration delta."""
    return L[ROW_HERTZ, j] * L[ROW_MASS, j] * penetration * math.sqrt(penetration)
