"""The baseline for ``bha bench``: a straightforward scalar RK4 kernel, the way one writes it first.

One realization per thread (``prange`` over members), the equations written plainly with
branches, ``sin/cos(Omega t)`` at every stage, ``atan2`` every step to unwrap the whirl angle,
no layout or math tricks. Same physics and the same quantities as the production kernel
(:mod:`pipeline.model.kernel`), so the two can be compared number by number; it exists only to
measure the production kernel against.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from pipeline.model import kernel as K

# rows of the baseline's parameter array: the physical constants as the paper names them
B_MASS, B_STIFFNESS, B_PAPER_LAW, B_GYROSCOPIC, B_ECCENTRIC_FORCE, B_DAMPING = 0, 1, 2, 3, 4, 5
B_S0, B_C0, B_OUTER_RADIUS, B_HERTZ, B_FRICTION, B_OMEGA, B_FREQUENCY, B_BETA = 6, 7, 8, 9, 10, 11, 12, 13
N_B_ROWS = 14


@njit(cache=True)
def _force(x, y, vx, vy, t, phi, p):
    """Total force / m at one state, eqs. (34)-(35) in Cartesian form, written plainly."""
    m = p[B_MASS]
    s_0 = p[B_S0]
    c_0 = p[B_C0]
    omega = p[B_OMEGA]
    beta = p[B_BETA]
    r = math.sqrt(x * x + y * y)
    F_1 = 0.0
    F_2 = 0.0
    if r > s_0:
        h = s_0 * (1.0 + math.cos(phi)) / 2.0
        sin_alpha = h * math.sin(beta) / r
        cos_alpha = math.sqrt(1.0 - sin_alpha * sin_alpha)
        if p[B_PAPER_LAW] > 0.5:
            k = p[B_STIFFNESS] * r / (r - s_0)
        else:
            k = p[B_STIFFNESS]
        bracket = k * (r * cos_alpha - h * math.cos(beta))
        F_1 = -bracket * cos_alpha
        F_2 = -bracket * sin_alpha
        if r > c_0:
            normal = p[B_HERTZ] * (r - c_0) ** 1.5
            slip = (vx * y - vy * x) / r + p[B_OUTER_RADIUS] * omega
            F_1 -= normal
            if slip > 0:
                F_2 -= p[B_FRICTION] * normal
            elif slip < 0:
                F_2 += p[B_FRICTION] * normal
    fx = 0.0
    fy = 0.0
    if r > 0:
        fx = (F_1 * x + F_2 * y) / r
        fy = (F_1 * y - F_2 * x) / r
    speed = math.sqrt(vx * vx + vy * vy)
    fx += p[B_ECCENTRIC_FORCE] * math.sin(omega * t) - p[B_DAMPING] * speed * vx + p[B_GYROSCOPIC] * vy
    fy += p[B_ECCENTRIC_FORCE] * math.cos(omega * t) - p[B_DAMPING] * speed * vy - p[B_GYROSCOPIC] * vx
    return fx / m, fy / m


@njit(cache=True)
def _member(p, state0, phases, dt, n_steps, n_burn, max_penetration, out):
    """Integrate one realization; write the same raw quantities as the production kernel."""
    x, y, vx, vy = state0[0], state0[1], state0[2], state0[3]
    f = p[B_FREQUENCY]
    c_0 = p[B_C0]
    r_max = 0.0
    x_max = 0.0
    y_max = 0.0
    v_max = 0.0
    contact_states = 0.0
    impacts = 0.0
    first_contact = -1.0
    peak = 0.0
    r_max_window = 0.0
    contact_window = 0.0
    impacts_window = 0.0
    first_window = -1.0
    peak_window = 0.0
    touching_before = False
    theta = math.atan2(x, y)
    theta_unwrapped = theta
    theta_start = theta
    status = 0.0
    failure_time = -1.0
    for n in range(n_steps + 1):
        t = n * dt
        # observe the state at t (states 0..N, the window from state n_burn on)
        r = math.sqrt(x * x + y * y)
        speed = math.sqrt(vx * vx + vy * vy)
        if not (math.isfinite(r) and math.isfinite(speed)):
            status = 1.0
            failure_time = t
            x = y = vx = vy = 0.0
            break
        if r - c_0 > max_penetration:
            status = 2.0
            failure_time = t
            x = y = vx = vy = 0.0
            break
        new_theta = math.atan2(x, y)
        step = new_theta - theta
        if step > math.pi:
            step -= 2.0 * math.pi
        elif step < -math.pi:
            step += 2.0 * math.pi
        theta_unwrapped += step
        theta = new_theta
        if n == n_burn:
            theta_start = theta_unwrapped
        r_max = max(r_max, r)
        x_max = max(x_max, abs(x))
        y_max = max(y_max, abs(y))
        v_max = max(v_max, speed)
        touching = r > c_0
        force = p[B_HERTZ] * (r - c_0) ** 1.5 if touching else 0.0
        if touching:
            contact_states += 1.0
            peak = max(peak, force)
            if first_contact < 0:
                first_contact = t
            if not touching_before:
                impacts += 1.0
        if n >= n_burn:  # the window's accumulators repeat the run's on purpose: the baseline is plain
            r_max_window = max(r_max_window, r)
            if touching:
                contact_window += 1.0
                peak_window = max(peak_window, force)
                if first_window < 0:
                    first_window = t
                if not touching_before:
                    impacts_window += 1.0
        touching_before = touching
        if n == n_steps:
            break
        # one RK4 step, the phase angle of eq. (36) held over it
        k = int(t * f + K.PHASE_INDEX_GUARD)
        if k > phases.shape[0] - 1:
            k = phases.shape[0] - 1
        phi = phases[k]
        a1x, a1y = _force(x, y, vx, vy, t, phi, p)
        v2x = vx + 0.5 * dt * a1x
        v2y = vy + 0.5 * dt * a1y
        a2x, a2y = _force(x + 0.5 * dt * vx, y + 0.5 * dt * vy, v2x, v2y, t + 0.5 * dt, phi, p)
        v3x = vx + 0.5 * dt * a2x
        v3y = vy + 0.5 * dt * a2y
        a3x, a3y = _force(x + 0.5 * dt * v2x, y + 0.5 * dt * v2y, v3x, v3y, t + 0.5 * dt, phi, p)
        v4x = vx + dt * a3x
        v4y = vy + dt * a3y
        a4x, a4y = _force(x + dt * v3x, y + dt * v3y, v4x, v4y, t + dt, phi, p)
        x += dt / 6.0 * (vx + 2.0 * v2x + 2.0 * v3x + v4x)
        y += dt / 6.0 * (vy + 2.0 * v2y + 2.0 * v3y + v4y)
        vx += dt / 6.0 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x)
        vy += dt / 6.0 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y)
    out[K.Q_R_MAX] = r_max
    out[K.Q_X_MAX] = x_max
    out[K.Q_Y_MAX] = y_max
    out[K.Q_V_MAX] = v_max
    out[K.Q_CONTACT_STATES] = contact_states
    out[K.Q_IMPACTS] = impacts
    out[K.Q_FIRST_CONTACT] = first_contact
    out[K.Q_PEAK_FORCE] = peak
    out[K.Q_R_MAX_WINDOW] = r_max_window
    out[K.Q_CONTACT_STATES_WINDOW] = contact_window
    out[K.Q_IMPACTS_WINDOW] = impacts_window
    out[K.Q_FIRST_CONTACT_WINDOW] = first_window
    out[K.Q_PEAK_FORCE_WINDOW] = peak_window
    out[K.Q_WHIRL_ANGLE] = theta_unwrapped - theta_start
    out[K.Q_STATUS] = status
    out[K.Q_FAILURE_TIME] = failure_time
    out[K.Q_FINAL_X] = x
    out[K.Q_FINAL_Y] = y
    out[K.Q_FINAL_VX] = vx
    out[K.Q_FINAL_VY] = vy


@njit(cache=True, parallel=True)
def baseline_ensemble(member_params, initial_state, phases, dt, n_steps, n_burn, max_penetration, quantities):
    """One realization per thread. ``member_params``: (N_B_ROWS, n), rows ``B_*``;
    ``phases``: (n, n_phases) phase angles (rad); fills ``quantities`` rows ``kernel.Q_*``."""
    for i in prange(member_params.shape[1]):
        _member(member_params[:, i].copy(), initial_state[:, i].copy(), phases[i], dt, n_steps, n_burn,
                max_penetration, quantities[:, i])


def baseline_param_column(params) -> np.ndarray:
    """The physical constants of one member, in the baseline's rows ``B_*``."""
    d = params.derived
    column = np.empty(N_B_ROWS)
    column[B_MASS] = d.mass
    column[B_STIFFNESS] = d.bending_stiffness
    column[B_PAPER_LAW] = 1.0 if params.model_restoring_law == "paper" else 0.0
    column[B_GYROSCOPIC] = d.gyroscopic
    column[B_ECCENTRIC_FORCE] = d.eccentric_force
    column[B_DAMPING] = d.damping
    column[B_S0] = d.stabilizer_clearance
    column[B_C0] = d.collar_clearance
    column[B_OUTER_RADIUS] = d.outer_radius
    column[B_HERTZ] = params.contact_hertz_coefficient
    column[B_FRICTION] = params.contact_friction_coefficient
    column[B_OMEGA] = d.omega
    column[B_FREQUENCY] = params.excitation_collision_frequency
    column[B_BETA] = d.friction_angle
    return column


def run_baseline(params_list, phases_list, settings, initial_state=None) -> np.ndarray:
    """Pack like :func:`pipeline.model.simulate_ensemble` and run the baseline; returns the
    (N_QUANTITY_ROWS, n) raw quantities of :mod:`pipeline.model.kernel`."""
    n = len(phases_list)
    member_params = np.ascontiguousarray(np.stack([baseline_param_column(p) for p in params_list], axis=1))
    if initial_state is None:
        initial = np.array([p.initial_state for p in params_list], dtype=np.float64)
    else:
        initial = np.asarray(initial_state, dtype=np.float64).reshape(n, 4)
    n_phases = max(len(ph) for ph in phases_list)
    phases = np.empty((n, n_phases))
    for i, ph in enumerate(phases_list):
        phases[i, : len(ph)] = ph
        phases[i, len(ph):] = ph[-1]
    quantities = np.zeros((K.N_QUANTITY_ROWS, n))
    baseline_ensemble(member_params, np.ascontiguousarray(initial.T), phases, float(settings.dt),
                      settings.n_steps, settings.n_burn, float(settings.max_penetration), quantities)
    return quantities
