"""The ensemble RK4 kernel: all numba code of the project, float64 arrays and scalars only.

It advances a whole ensemble of realizations of the Cartesian form of eqs. (34)-(35)
(MODEL.md section 3), each member with its own parameters and its own phase-angle sequence, and
accumulates the per-realization quantities of MODEL.md section 6 on the fly, so memory does not
grow with the number of steps. Readable wrappers live in :mod:`pipeline.model.solver`.

Layout, chosen for speed (issue 3): members are processed in blocks of ``BLOCK_WIDTH`` lanes,
one block per thread (``prange``); inside a block the time loop is outermost and every inner
loop runs over the block's lanes with struct-of-arrays state, branch-free force evaluation
(contact and restoring terms as selects) and no transcendental functions in the step: the
eccentric forcing's ``sin/cos(Omega t)`` advance by a rotation recurrence, resynchronized
exactly every ``RESYNC_STEPS`` steps, and the whirl angle is accumulated by counting crossings of
the branch cut of ``atan2`` instead of calling it. No ``fastmath``: every lane does the same
IEEE operations in the same order, so a member's result does not depend on its lane, its block,
the ensemble size or the thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# ---- rows of the member-parameter array ``member_params`` (shape (N_PARAM_ROWS, n_members)) ----
ROW_INV_MASS = 0  # 1/m, 1/kg
ROW_BENDING_STIFFNESS = 1  # K_b, N/m
ROW_PAPER_LAW = 2  # 1.0 for the paper's k = K_b r/(r - s_0) (eq. 13), 0.0 for k = K_b
ROW_GYROSCOPIC = 3  # G, kg/s (eq. 29)
ROW_ECCENTRIC_FORCE = 4  # F_e, N
ROW_DAMPING = 5  # c_f, kg/m (eqs. 26-27)
ROW_STABILIZER_CLEARANCE = 6  # s_0, m
ROW_COLLAR_CLEARANCE = 7  # c_0, m
ROW_OUTER_RADIUS = 8  # R_o, m
ROW_HERTZ = 9  # k_h, N/m^1.5 (eq. 22)
ROW_FRICTION = 10  # mu_h (eq. 23)
ROW_OMEGA = 11  # Omega, rad/s
ROW_COLLISION_FREQUENCY = 12  # f, Hz (eq. 36)
N_PARAM_ROWS = 13

# ---- rows of the output array ``quantities`` (shape (N_QUANTITY_ROWS, n_members)) ----
Q_R_MAX = 0  # max r over [0, T], m
Q_X_MAX = 1  # max |x|, m
Q_Y_MAX = 2  # max |y|, m
Q_V_MAX = 3  # max lateral speed, m/s
Q_CONTACT_STEPS = 4  # number of step ends with r > c_0
Q_IMPACTS = 5  # onsets of r > c_0
Q_FIRST_CONTACT = 6  # first step-end time with r > c_0, s (-1: none)
Q_PEAK_FORCE = 7  # max Hertz normal force, N
Q_R_MAX_AFTER = 8  # the same five over the analysis window (t_burn, T]
Q_CONTACT_STEPS_AFTER = 9
Q_IMPACTS_AFTER = 10
Q_FIRST_CONTACT_AFTER = 11
Q_PEAK_FORCE_AFTER = 12
Q_WHIRL_ANGLE = 13  # unwrapped change of theta over the analysis window, rad
Q_STATUS = 14  # 0 ok, 1 non-finite state, 2 penetration beyond max_penetration
Q_FAILURE_TIME = 15  # time the member failed, s (-1: never)
Q_FINAL_X = 16  # final state (m, m/s); zero for failed members
Q_FINAL_Y = 17
Q_FINAL_VX = 18
Q_FINAL_VY = 19
N_QUANTITY_ROWS = 20

STATUS_OK = 0
STATUS_NON_FINITE = 1
STATUS_PENETRATION = 2

# Trajectory record columns: x, y, vx, vy (SI) and the index k of the phase angle in force.
N_RECORD_COLUMNS = 5

#: Lanes per block. 32 float64 lanes fill AVX2/AVX-512 registers several times over, so LLVM's
#: vectorized loop body carries the whole block; blocks are the unit of thread parallelism.
BLOCK_WIDTH = 32

#: Steps between exact evaluations of sin/cos(Omega t). The rotation recurrence loses about one
#: rounding error per step, so 1024 steps keep the forcing phase within ~1e-13 rad of exact.
RESYNC_STEPS = 1024

#: Added to ``n dt f`` before flooring to the phase index: a step that starts exactly at k/f must
#: get phase k even when ``n * dt * f`` rounds to just below k. It moves a switch by 1e-9/f s.
PHASE_INDEX_GUARD = 1e-9


@njit(inline="always")
def _accelerations(x, y, vx, vy, sin_t, cos_t, h_sin_beta, h_cos_beta, inv_mass, stiffness,
                   paper_law, gyroscopic, eccentric_force, damping, s_0, c_0, outer_radius,
                   hertz, friction, omega):
    """Cartesian accelerations of MODEL.md section 3 at one state, branch-free.

    ``h_sin_beta, h_cos_beta`` are ``h sin(beta)`` and ``h cos(beta)`` with
    ``h = s_0 (1 + cos(phi))/2`` (eqs. 18-19). Returns ``(ax, ay)`` in m/s^2.
    """
    r = math.sqrt(x * x + y * y)
    # r = 0 only matters to the unit vectors; every radial force vanishes there (r <= s_0).
    inv_r = 1.0 / max(r, 1e-300)
    stabilizers_loaded = r > s_0
    # eq. (19): sin(alpha) = h sin(beta)/r <= sin(beta) whenever the term is active (r > s_0 >= h)
    sin_alpha = h_sin_beta * inv_r
    cos_alpha = math.sqrt(max(1.0 - sin_alpha * sin_alpha, 0.0))
    gap = r - s_0 if stabilizers_loaded else 1.0  # any positive value: the lane is masked below
    k = stiffness * (1.0 + paper_law * s_0 / gap)  # eq. (13) when paper_law = 1, else K_b
    bracket = k * (r * cos_alpha - h_cos_beta)  # eq. (18)
    F_1 = -bracket * cos_alpha if stabilizers_loaded else 0.0  # eq. (20)
    F_2 = -bracket * sin_alpha if stabilizers_loaded else 0.0  # eq. (21)
    # Wall contact, eqs. (22)-(23): Hertz normal force and Coulomb friction on e_theta.
    penetration = max(r - c_0, 0.0)
    normal = hertz * penetration * math.sqrt(penetration)
    slip = (vx * y - vy * x) * inv_r + outer_radius * omega  # r theta_dot + R_o Omega
    sign = 1.0 if slip > 0.0 else (-1.0 if slip < 0.0 else 0.0)
    F_1 -= normal
    F_2 -= sign * friction * normal
    # e_r = (x, y)/r, e_theta = (y, -x)/r
    speed = math.sqrt(vx * vx + vy * vy)
    fx = (F_1 * x + F_2 * y) * inv_r + eccentric_force * sin_t - damping * speed * vx + gyroscopic * vy
    fy = (F_1 * y - F_2 * x) * inv_r + eccentric_force * cos_t - damping * speed * vy - gyroscopic * vx
    return fx * inv_mass, fy * inv_mass


@njit(cache=True, nogil=True, parallel=True)
def integrate_ensemble(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta, dt,
                       n_steps, n_burn, max_penetration, record_every, record_slot, quantities,
                       trajectories):
    """Advance every member from t = 0 to ``n_steps * dt`` with classical RK4.

    Parameters
    ----------
    member_params : (N_PARAM_ROWS, n) float64, rows ``ROW_*``. ``n`` must be a multiple of
        ``BLOCK_WIDTH`` (the wrapper pads).
    initial_state : (4, n) float64, rows x, y, vx, vy (m, m/s).
    phase_h_sin_beta, phase_h_cos_beta : (n_phases, n) float64, ``h_k sin(beta)`` and
        ``h_k cos(beta)`` of phase k; phase k holds on [k/f, (k+1)/f), the last one to the end.
        The phase of a step is the one in force at the step's start.
    dt : step, s.  n_steps : number of steps.  n_burn : steps before the analysis window.
    max_penetration : penetration beyond c_0 (m) that marks a member as failed.
    record_every : trajectory decimation, steps.
    record_slot : (n,) int64, row of ``trajectories`` for recorded members, -1 for the others.
    quantities : (N_QUANTITY_ROWS, n) float64 output, rows ``Q_*``.
    trajectories : (n_recorded, n_steps // record_every + 1, N_RECORD_COLUMNS) float64 output.
    """
    n_members = member_params.shape[1]
    n_phases = phase_h_sin_beta.shape[0]
    n_blocks = n_members // BLOCK_WIDTH
    two_pi = 2.0 * math.pi
    for block in prange(n_blocks):
        lo = block * BLOCK_WIDTH
        W = BLOCK_WIDTH
        # ---- per-lane constants (contiguous copies so the lane loops vectorize) ----
        inv_mass = member_params[ROW_INV_MASS, lo:lo + W].copy()
        stiffness = member_params[ROW_BENDING_STIFFNESS, lo:lo + W].copy()
        paper_law = member_params[ROW_PAPER_LAW, lo:lo + W].copy()
        gyroscopic = member_params[ROW_GYROSCOPIC, lo:lo + W].copy()
        eccentric_force = member_params[ROW_ECCENTRIC_FORCE, lo:lo + W].copy()
        damping = member_params[ROW_DAMPING, lo:lo + W].copy()
        s_0 = member_params[ROW_STABILIZER_CLEARANCE, lo:lo + W].copy()
        c_0 = member_params[ROW_COLLAR_CLEARANCE, lo:lo + W].copy()
        outer_radius = member_params[ROW_OUTER_RADIUS, lo:lo + W].copy()
        hertz = member_params[ROW_HERTZ, lo:lo + W].copy()
        friction = member_params[ROW_FRICTION, lo:lo + W].copy()
        omega = member_params[ROW_OMEGA, lo:lo + W].copy()
        frequency = member_params[ROW_COLLISION_FREQUENCY, lo:lo + W].copy()
        half_cos = np.cos(omega * (0.5 * dt))
        half_sin = np.sin(omega * (0.5 * dt))
        # ---- state and RK4 work arrays ----
        x = initial_state[0, lo:lo + W].copy()
        y = initial_state[1, lo:lo + W].copy()
        vx = initial_state[2, lo:lo + W].copy()
        vy = initial_state[3, lo:lo + W].copy()
        sx = np.empty(W); sy = np.empty(W); svx = np.empty(W); svy = np.empty(W)
        acc_x = np.empty(W); acc_y = np.empty(W); acc_vx = np.empty(W); acc_vy = np.empty(W)
        sin_t = np.sin(omega * 0.0); cos_t = np.cos(omega * 0.0)
        sin_mid = np.empty(W); cos_mid = np.empty(W)
        hs = np.empty(W); hc = np.empty(W); phase_index = np.empty(W)
        # ---- accumulators ----
        r_max = np.zeros(W); x_max = np.zeros(W); y_max = np.zeros(W); v_max = np.zeros(W)
        contact_steps = np.zeros(W); impacts = np.zeros(W)
        first_contact = np.full(W, -1.0); peak_force = np.zeros(W)
        r_max_after = np.zeros(W); contact_steps_after = np.zeros(W)
        impacts_after = np.zeros(W); first_contact_after = np.full(W, -1.0)
        peak_force_after = np.zeros(W)
        crossings = np.zeros(W)  # net clockwise crossings of the negative y axis in the window
        theta_start = np.zeros(W)
        in_contact = np.zeros(W)
        status = np.zeros(W); failure_time = np.full(W, -1.0); alive = np.ones(W)
        for j in range(W):
            r0 = math.sqrt(x[j] * x[j] + y[j] * y[j])
            in_contact[j] = 1.0 if r0 > c_0[j] else 0.0
            r_max[j] = r0; x_max[j] = abs(x[j]); y_max[j] = abs(y[j])
            v_max[j] = math.sqrt(vx[j] * vx[j] + vy[j] * vy[j])
            if n_burn == 0:
                theta_start[j] = math.atan2(x[j], y[j])
                r_max_after[j] = r0
        slot_any = False
        for j in range(W):
            if record_slot[lo + j] >= 0:
                slot_any = True
        if slot_any:
            _record(trajectories, record_slot, lo, 0, x, y, vx, vy, np.zeros(W))

        for n in range(n_steps):
            t = n * dt
            # ---- phase angle in force during this step (eq. 36) ----
            for j in range(W):
                k = min(int(t * frequency[j] + PHASE_INDEX_GUARD), n_phases - 1)
                hs[j] = phase_h_sin_beta[k, lo + j]
                hc[j] = phase_h_cos_beta[k, lo + j]
                phase_index[j] = k
            # ---- forcing phase at t + dt/2 by rotation ----
            for j in range(W):
                sin_mid[j] = sin_t[j] * half_cos[j] + cos_t[j] * half_sin[j]
                cos_mid[j] = cos_t[j] * half_cos[j] - sin_t[j] * half_sin[j]
            # ---- RK4 stage 1 (t) ----
            for j in range(W):
                ax, ay = _accelerations(x[j], y[j], vx[j], vy[j], sin_t[j], cos_t[j], hs[j], hc[j],
                                        inv_mass[j], stiffness[j], paper_law[j], gyroscopic[j],
                                        eccentric_force[j], damping[j], s_0[j], c_0[j],
                                        outer_radius[j], hertz[j], friction[j], omega[j])
                acc_x[j] = vx[j]; acc_y[j] = vy[j]; acc_vx[j] = ax; acc_vy[j] = ay
                sx[j] = x[j] + 0.5 * dt * vx[j]; sy[j] = y[j] + 0.5 * dt * vy[j]
                svx[j] = vx[j] + 0.5 * dt * ax; svy[j] = vy[j] + 0.5 * dt * ay
            # ---- stage 2 (t + dt/2) ----
            for j in range(W):
                ax, ay = _accelerations(sx[j], sy[j], svx[j], svy[j], sin_mid[j], cos_mid[j], hs[j],
                                        hc[j], inv_mass[j], stiffness[j], paper_law[j],
                                        gyroscopic[j], eccentric_force[j], damping[j], s_0[j],
                                        c_0[j], outer_radius[j], hertz[j], friction[j], omega[j])
                acc_x[j] += 2.0 * svx[j]; acc_y[j] += 2.0 * svy[j]
                acc_vx[j] += 2.0 * ax; acc_vy[j] += 2.0 * ay
                px = svx[j]; py = svy[j]
                svx[j] = vx[j] + 0.5 * dt * ax; svy[j] = vy[j] + 0.5 * dt * ay
                sx[j] = x[j] + 0.5 * dt * px; sy[j] = y[j] + 0.5 * dt * py
            # ---- stage 3 (t + dt/2) ----
            for j in range(W):
                ax, ay = _accelerations(sx[j], sy[j], svx[j], svy[j], sin_mid[j], cos_mid[j], hs[j],
                                        hc[j], inv_mass[j], stiffness[j], paper_law[j],
                                        gyroscopic[j], eccentric_force[j], damping[j], s_0[j],
                                        c_0[j], outer_radius[j], hertz[j], friction[j], omega[j])
                acc_x[j] += 2.0 * svx[j]; acc_y[j] += 2.0 * svy[j]
                acc_vx[j] += 2.0 * ax; acc_vy[j] += 2.0 * ay
                px = svx[j]; py = svy[j]
                svx[j] = vx[j] + dt * ax; svy[j] = vy[j] + dt * ay
                sx[j] = x[j] + dt * px; sy[j] = y[j] + dt * py
            # ---- forcing phase at t + dt: exact every RESYNC_STEPS, else one more rotation ----
            if (n + 1) % RESYNC_STEPS == 0:
                for j in range(W):
                    sin_t[j] = math.sin(omega[j] * ((n + 1) * dt))
                    cos_t[j] = math.cos(omega[j] * ((n + 1) * dt))
            else:
                for j in range(W):
                    sin_t[j] = sin_mid[j] * half_cos[j] + cos_mid[j] * half_sin[j]
                    cos_t[j] = cos_mid[j] * half_cos[j] - sin_mid[j] * half_sin[j]
            # ---- stage 4 (t + dt) and the update ----
            for j in range(W):
                ax, ay = _accelerations(sx[j], sy[j], svx[j], svy[j], sin_t[j], cos_t[j], hs[j],
                                        hc[j], inv_mass[j], stiffness[j], paper_law[j],
                                        gyroscopic[j], eccentric_force[j], damping[j], s_0[j],
                                        c_0[j], outer_radius[j], hertz[j], friction[j], omega[j])
                sixth = dt / 6.0
                x_old = x[j]
                y_old = y[j]
                x[j] = x[j] + sixth * (acc_x[j] + svx[j])
                y[j] = y[j] + sixth * (acc_y[j] + svy[j])
                vx[j] = vx[j] + sixth * (acc_vx[j] + ax)
                vy[j] = vy[j] + sixth * (acc_vy[j] + ay)
                sx[j] = x_old  # keep the previous position for the winding count below
                sy[j] = y_old
            # ---- on-the-fly quantities at t + dt ----
            t_end_step = (n + 1) * dt
            after = n + 1 > n_burn
            for j in range(W):
                r = math.sqrt(x[j] * x[j] + y[j] * y[j])
                speed = math.sqrt(vx[j] * vx[j] + vy[j] * vy[j])
                penetration = r - c_0[j]
                # NaN fails both comparisons, so non-finite states land here too
                finite = r < math.inf and speed < math.inf
                healthy = finite and penetration <= max_penetration
                live = alive[j] > 0.0
                if live and not healthy:
                    status[j] = STATUS_PENETRATION if finite else STATUS_NON_FINITE
                    failure_time[j] = t_end_step
                    alive[j] = 0.0
                    live = False
                if not live:
                    # frozen at the centre, at rest: keeps the lane's arithmetic finite
                    x[j] = 0.0; y[j] = 0.0; vx[j] = 0.0; vy[j] = 0.0
                    continue
                touching = penetration > 0.0
                onset = touching and in_contact[j] == 0.0
                force = hertz[j] * penetration * math.sqrt(penetration) if touching else 0.0
                r_max[j] = max(r_max[j], r)
                x_max[j] = max(x_max[j], abs(x[j]))
                y_max[j] = max(y_max[j], abs(y[j]))
                v_max[j] = max(v_max[j], speed)
                contact_steps[j] += 1.0 if touching else 0.0
                impacts[j] += 1.0 if onset else 0.0
                if touching and first_contact[j] < 0.0:
                    first_contact[j] = t_end_step
                peak_force[j] = max(peak_force[j], force)
                if after:
                    r_max_after[j] = max(r_max_after[j], r)
                    contact_steps_after[j] += 1.0 if touching else 0.0
                    impacts_after[j] += 1.0 if onset else 0.0
                    if touching and first_contact_after[j] < 0.0:
                        first_contact_after[j] = t_end_step
                    peak_force_after[j] = max(peak_force_after[j], force)
                    # theta = atan2(x, y) jumps by -2 pi where the orbit crosses the negative y
                    # axis clockwise (x from + to -); count those crossings instead of unwrapping
                    below = sy[j] + y[j] < 0.0
                    if below and sx[j] >= 0.0 and x[j] < 0.0:
                        crossings[j] += 1.0
                    elif below and sx[j] < 0.0 and x[j] >= 0.0:
                        crossings[j] -= 1.0
                elif n + 1 == n_burn:
                    theta_start[j] = math.atan2(x[j], y[j])
                    r_max_after[j] = r
                in_contact[j] = 1.0 if touching else 0.0
            if slot_any and (n + 1) % record_every == 0:
                _record(trajectories, record_slot, lo, (n + 1) // record_every, x, y, vx, vy,
                        phase_index)

        for j in range(W):
            i = lo + j
            quantities[Q_R_MAX, i] = r_max[j]
            quantities[Q_X_MAX, i] = x_max[j]
            quantities[Q_Y_MAX, i] = y_max[j]
            quantities[Q_V_MAX, i] = v_max[j]
            quantities[Q_CONTACT_STEPS, i] = contact_steps[j]
            quantities[Q_IMPACTS, i] = impacts[j]
            quantities[Q_FIRST_CONTACT, i] = first_contact[j]
            quantities[Q_PEAK_FORCE, i] = peak_force[j]
            quantities[Q_R_MAX_AFTER, i] = r_max_after[j]
            quantities[Q_CONTACT_STEPS_AFTER, i] = contact_steps_after[j]
            quantities[Q_IMPACTS_AFTER, i] = impacts_after[j]
            quantities[Q_FIRST_CONTACT_AFTER, i] = first_contact_after[j]
            quantities[Q_PEAK_FORCE_AFTER, i] = peak_force_after[j]
            theta_end = math.atan2(x[j], y[j])
            quantities[Q_WHIRL_ANGLE, i] = theta_end - theta_start[j] + two_pi * crossings[j]
            quantities[Q_STATUS, i] = status[j]
            quantities[Q_FAILURE_TIME, i] = failure_time[j]
            quantities[Q_FINAL_X, i] = x[j]
            quantities[Q_FINAL_Y, i] = y[j]
            quantities[Q_FINAL_VX, i] = vx[j]
            quantities[Q_FINAL_VY, i] = vy[j]


@njit(inline="always")
def _record(trajectories, record_slot, lo, row, x, y, vx, vy, phase_index):
    for j in range(x.shape[0]):
        slot = record_slot[lo + j]
        if slot >= 0:
            trajectories[slot, row, 0] = x[j]
            trajectories[slot, row, 1] = y[j]
            trajectories[slot, row, 2] = vx[j]
            trajectories[slot, row, 3] = vy[j]
            trajectories[slot, row, 4] = phase_index[j]
