"""What a user would write by hand: ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8) on the
Cartesian form of eqs. (34)-(35), law ``bending``, one phase interval of eq. (36) at a time (the
phase angle jumps between intervals, so each is integrated separately). Used by
``bha bench --scipy K`` for the ratio to the production kernel."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def right_hand_side(params):
    d = params.derived
    m, K_b, G, F_e, c_f = d.mass, d.bending_stiffness, d.gyroscopic, d.eccentric_force, d.damping
    s_0, c_0, R_o, omega = d.stabilizer_clearance, d.collar_clearance, d.outer_radius, d.omega
    k_h, mu, beta = params.contact_hertz_coefficient, params.contact_friction_coefficient, d.friction_angle

    def rhs(t, state, phi):
        x, y, vx, vy = state
        r = math.hypot(x, y)
        F_1 = F_2 = 0.0
        if r > s_0:
            h = s_0 * (1 + math.cos(phi)) / 2
            sin_a = h * math.sin(beta) / r
            cos_a = math.sqrt(1 - sin_a**2)
            bracket = K_b * (r * cos_a - h * math.cos(beta))
            F_1, F_2 = -bracket * cos_a, -bracket * sin_a
            if r > c_0:
                normal = k_h * (r - c_0) ** 1.5
                slip = (vx * y - vy * x) / r + R_o * omega
                F_1 -= normal
                F_2 -= np.sign(slip) * mu * normal
        fx = fy = 0.0
        if r > 0:
            fx, fy = (F_1 * x + F_2 * y) / r, (F_1 * y - F_2 * x) / r
        speed = math.hypot(vx, vy)
        fx += F_e * math.sin(omega * t) - c_f * speed * vx + G * vy
        fy += F_e * math.cos(omega * t) - c_f * speed * vy - G * vx
        return [vx, vy, fx / m, fy / m]

    return rhs


def solve_with_scipy(params, phases, t_end: float) -> dict:
    """Integrate one realization; returns r_max and the final state."""
    rhs = right_hand_side(params)
    f = params.excitation_collision_frequency
    state = np.array(params.initial_state, dtype=float)
    r_max = math.hypot(state[0], state[1])
    k = 0
    while k / f < t_end:
        t0, t1 = k / f, min((k + 1) / f, t_end)
        phi = phases[min(k, len(phases) - 1)]
        solution = solve_ivp(rhs, (t0, t1), state, method="RK45", rtol=1e-8, atol=1e-12, args=(phi,))
        r_max = max(r_max, float(np.max(np.hypot(solution.y[0], solution.y[1]))))
        state = solution.y[:, -1]
        k += 1
    return {"r_max": r_max, "final_state": state}
