"""What a user would write by hand: ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8) on the
Cartesian form of eqs. (34)-(35), one phase interval of eq. (36) at a time (the phase angle jumps
between intervals, so each is integrated separately). The right-hand side is the project's
readable reference, :func:`pipeline.model.equations.cartesian_accelerations`, evaluated in plain
Python. Used by ``bha bench --scipy K`` for the ratio to the production kernel."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from pipeline.model.equations import cartesian_accelerations


def solve_with_scipy(params, phases, t_end: float) -> dict:
    """Integrate one realization; returns r_max and the final state."""
    def rhs(t, state, phi):
        x, y, vx, vy = state
        ax, ay = cartesian_accelerations(params, t, x, y, vx, vy, phi)
        return [vx, vy, ax, ay]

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
