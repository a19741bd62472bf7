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


@njit(cache=True)
def _force(x, y, vx, vy, t, phi, p):
    """Total force / m at one state, eqs. (34)-(35) in Cartesian form, written plainly."""
    m = 1.0 / p[K.ROW_INV_MASS]
    s_0 = p[K.ROW_STABILIZER_CLEARANCE]
    c_0 = p[K.ROW_COLLAR_CLEARANCE]
    omega = p[K.ROW_OMEGA]
    beta = p[13]
    r = math.sqrt(x * x + y * y)
    F_1 = 0.0
    F_2 = 0.0
    if r > s_0:
        h = s_0 * (1.0 + math.cos(phi)) / 2.0
        sin_alpha = h * math.sin(beta) / r
        cos_alpha = math.sqrt(1.0 - sin_alpha * sin_alpha)
        if p[K.ROW_PAPER_LAW] > 0.5:
            k = p[K.ROW_BENDING_STIFFNESS] * r / (r - s_0)
        else:
            k = p[K.ROW_BENDING_STIFFNESS]
        bracket = k * (r * cos_alpha - h * math.cos(beta))
        F_1 = -bracket * cos_alpha
        F_2 = -bracket * sin_alpha
        if r > c_0:
            normal = p[K.ROW_HERTZ] * (r - c_0) ** 1.5
            slip = (vx * y - vy * x) / r + p[K.ROW_OUTER_RADIUS] * omega
            F_1 -= normal
            if slip > 0:
                F_2 -= p[K.ROW_FRICTION] * normal
            elif slip < 0:
                F_2 += p[K.ROW_FRICTION] * normal
    fx = 0.0
    fy = 0.0
    if r > 0:
        fx = (F_1 * x + F_2 * y) / r
        fy = (F_1 * y - F_2 * x) / r
    speed = math.sqrt(vx * vx + vy * vy)
    fx += p[K.ROW_ECCENTRIC_FORCE] * math.sin(omega * t) - p[K.ROW_DAMPING] * speed * vx + p[K.ROW_GYROSCOPIC] * vy
    fy += p[K.ROW_ECCENTRIC_FORCE] * math.cos(omega * t) - p[K.ROW_DAMPING] * speed * vy - p[K.ROW_GYROSCOPIC] * vx
    return fx / m, fy / m


@njit(cache=True)
def _member(p, state0, phases, dt, n_steps, n_burn, max_penetration, out):
    x, y, vx, vy = state0[0], state0[1], state0[2], state0[3]
    f = p[K.ROW_COLLISION_FREQUENCY]
    c_0 = p[K.ROW_COLLAR_CLEARANCE]
    r_max = math.sqrt(x * x + y * y)
    x_max = abs(x)
    y_max = abs(y)
    v_max = math.sqrt(vx * vx + vy * vy)
    contact_steps = 0.0
    impacts = 0.0
    first_contact = -1.0
    peak = 0.0
    contact_after = 0.0
    touching_before = r_max > c_0
    theta = math.atan2(x, y)
    theta_unwrapped = theta
    theta_start = theta
    status = 0.0
    failure_time = -1.0
    for n in range(n_steps):
        t = n * dt
        k = int(t * f + K.PHASE_INDEX_GUARD)
        if k > phases.shape[0] - 1:
            k = phases.shape[0] - 1
        phi = phases[k]
        a1x, a1y = _force(x, y, vx, vy, t, phi, p)
        a2x, a2y = _force(x + 0.5 * dt * vx, y + 0.5 * dt * vy, vx + 0.5 * dt * a1x, vy + 0.5 * dt * a1y, t + 0.5 * dt, phi, p)
        v2x = vx + 0.5 * dt * a1x
        v2y = vy + 0.5 * dt * a1y
        a3x, a3y = _force(x + 0.5 * dt * v2x, y + 0.5 * dt * v2y, vx + 0.5 * dt * a2x, vy + 0.5 * dt * a2y, t + 0.5 * dt, phi, p)
        v3x = vx + 0.5 * dt * a2x
        v3y = vy + 0.5 * dt * a2y
        a4x, a4y = _force(x + dt * v3x, y + dt * v3y, vx + dt * a3x, vy + dt * a3y, t + dt, phi, p)
        v4x = vx + dt * a3x
        v4y = vy + dt * a3y
        x += dt / 6.0 * (vx + 2.0 * v2x + 2.0 * v3x + v4x)
        y += dt / 6.0 * (vy + 2.0 * v2y + 2.0 * v3y + v4y)
        vx += dt / 6.0 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x)
        vy += dt / 6.0 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y)
        r = math.sqrt(x * x + y * y)
        speed = math.sqrt(vx * vx + vy * vy)
        if not (math.isfinite(r) and math.isfinite(speed)):
            status = 1.0
            failure_time = (n + 1) * dt
            break
        if r - c_0 > max_penetration:
            status = 2.0
            failure_time = (n + 1) * dt
            break
        r_max = max(r_max, r)
        x_max = max(x_max, abs(x))
        y_max = max(y_max, abs(y))
        v_max = max(v_max, speed)
        touching = r > c_0
        if touching:
            contact_steps += 1.0
            peak = max(peak, p[K.ROW_HERTZ] * (r - c_0) ** 1.5)
            if first_contact < 0:
                first_contact = (n + 1) * dt
            if not touching_before:
                impacts += 1.0
            if n + 1 > n_burn:
                contact_after += 1.0
        touching_before = touching
        new_theta = math.atan2(x, y)
        step = new_theta - theta
        if step > math.pi:
            step -= 2.0 * math.pi
        elif step < -math.pi:
            step += 2.0 * math.pi
        theta_unwrapped += step
        theta = new_theta
        if n + 1 == n_burn:
            theta_start = theta_unwrapped
    out[K.Q_R_MAX] = r_max
    out[K.Q_X_MAX] = x_max
    out[K.Q_Y_MAX] = y_max
    out[K.Q_V_MAX] = v_max
    out[K.Q_CONTACT_STEPS] = contact_steps
    out[K.Q_IMPACTS] = impacts
    out[K.Q_FIRST_CONTACT] = first_contact
    out[K.Q_PEAK_FORCE] = peak
    out[K.Q_CONTACT_STEPS_AFTER] = contact_after
    out[K.Q_WHIRL_ANGLE] = theta_unwrapped - theta_start
    out[K.Q_STATUS] = status
    out[K.Q_FAILURE_TIME] = failure_time
    out[K.Q_FINAL_X] = x
    out[K.Q_FINAL_Y] = y
    out[K.Q_FINAL_VX] = vx
    out[K.Q_FINAL_VY] = vy


@njit(cache=True, parallel=True)
def baseline_ensemble(member_params, initial_state, phases, dt, n_steps, n_burn, max_penetration, quantities):
    """One realization per thread. ``member_params``: (N_PARAM_ROWS + 1, n), the extra last row
    is the friction angle beta (rad); ``phases``: (n, n_phases) phase angles; outputs rows ``Q_*``
    of ``quantities`` (n quantities that the production kernel also has)."""
    for i in prange(member_params.shape[1]):
        _member(member_params[:, i].copy(), initial_state[:, i].copy(), phases[i], dt, n_steps, n_burn,
                max_penetration, quantities[:, i])


def run_baseline(params_list, phases_list, settings, initial_state=None):
    """Pack like :func:`pipeline.model.simulate_ensemble` and run the baseline; returns the
    (N_QUANTITY_ROWS, n) raw quantities."""
    from pipeline.model.solver import member_param_column

    n = len(phases_list)
    columns = [np.append(member_param_column(p), p.derived.friction_angle) for p in params_list]
    member_params = np.ascontiguousarray(np.stack(columns, axis=1))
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
