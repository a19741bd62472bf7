"""The fixed-step kernel: every member of a block of BLOCK_WIDTH lanes advances with the same
step dt, the time loop outermost and every inner loop over the lanes.

This module is long because the lane buffer's rows, the observation of a state and the time
loop must be read (and changed) together: LLVM vectorizes the lane loops only as long as every
one of them stays branch-free and reads one buffer."""

import math

import numpy as np
from numba import njit

from .forces import _accelerations, _hertz_force
from .layout import (
    BLOCK_WIDTH,
    CONTACT_TEST_MARGIN,
    N_PARAM_ROWS,
    PHASE_INDEX_GUARD,
    Q_CONTACT_STATES,
    Q_CONTACT_STATES_WINDOW,
    Q_FAILURE_TIME,
    Q_FINAL_VX,
    Q_FINAL_VY,
    Q_FINAL_X,
    Q_FINAL_Y,
    Q_FIRST_CONTACT,
    Q_FIRST_CONTACT_WINDOW,
    Q_IMPACTS,
    Q_IMPACTS_WINDOW,
    Q_PEAK_FORCE,
    Q_PEAK_FORCE_WINDOW,
    Q_R_MAX,
    Q_R_MAX_WINDOW,
    Q_STATUS,
    Q_SUSTAINED_BACKWARD,
    Q_V_MAX,
    Q_WHIRL_ANGLE,
    Q_WHIRL_IN_CONTACT,
    Q_X_MAX,
    Q_Y_MAX,
    RESYNC_STEPS,
    ROW_COLLAR_CLEARANCE,
    ROW_COLLISION_FREQUENCY,
    ROW_DAMPING,
    ROW_ECCENTRIC_FORCE,
    ROW_FRICTION,
    ROW_GYROSCOPIC,
    ROW_HERTZ,
    ROW_OMEGA,
    ROW_PAPER_GAP,
    ROW_SIN2_BETA,
    ROW_STABILIZER_CLEARANCE,
    ROW_STIFFNESS,
    ROW_SURFACE_SPEED,
    STATUS_NON_FINITE,
    STATUS_PENETRATION,
    SUSTAINED_BACKWARD_WHIRL,
    S_BACKWARD,
    S_CONTACT,
    S_FIRST_BACKWARD,
    S_FIRST_CONTACT,
    S_IMPACTS,
)

# ---- rows of the per-block lane buffer (shape (N_LANE_ROWS, BLOCK_WIDTH)) ----
_L = N_PARAM_ROWS
L_X, L_Y, L_VX, L_VY = _L, _L + 1, _L + 2, _L + 3  # state
L_SX, L_SY, L_SVX, L_SVY = _L + 4, _L + 5, _L + 6, _L + 7  # RK4 stage state
L_SUM_X, L_SUM_Y, L_SUM_VX, L_SUM_VY = _L + 8, _L + 9, _L + 10, _L + 11  # k1 + 2 k2 + 2 k3 + k4
L_SIN, L_COS, L_SIN_MID, L_COS_MID = _L + 12, _L + 13, _L + 14, _L + 15  # sin/cos(Omega t)
L_HALF_COS, L_HALF_SIN = _L + 16, _L + 17  # rotation by Omega dt / 2
L_H_SIN, L_H_COS, L_PHASE = _L + 18, _L + 19, _L + 20  # phase in force (eqs. 18-19, 36)
L_PREV_X, L_PREV_Y = _L + 21, _L + 22  # previous state's position (winding count)
L_IN_CONTACT, L_ALIVE = _L + 23, _L + 24
L_R_MAX, L_X_MAX, L_Y_MAX, L_V_MAX = _L + 25, _L + 26, _L + 27, _L + 28  # accumulators
L_CONTACTS, L_IMPACTS, L_FIRST, L_PEAK = _L + 29, _L + 30, _L + 31, _L + 32  # L_PEAK: penetration
L_CROSSINGS, L_STATUS, L_FAILURE = _L + 33, _L + 34, _L + 35
L_SAVED_R_MAX, L_SAVED_CONTACTS, L_SAVED_IMPACTS = _L + 36, _L + 37, _L + 38  # before the window
L_SAVED_FIRST, L_SAVED_PEAK, L_SAVED_CROSSINGS, L_THETA_START = _L + 39, _L + 40, _L + 41, _L + 42
L_SIN_END, L_COS_END, L_SIN_STAGE, L_COS_STAGE = _L + 43, _L + 44, _L + 45, _L + 46
L_SR, L_SSPEED = _L + 47, _L + 48  # r and speed of the stage state
L_WHIRL_IN_CONTACT = _L + 49  # sum of the whirl rate over the window's states in contact, rad/s
L_RUN_START, L_SUSTAINED = _L + 50, _L + 51  # start of the current backward-whirl run; start of the first sustained one
L_RUN_TOUCHED = _L + 52  # 1 once the current backward-whirl run has touched the wall
# the current sub-window's accumulators (rows S_* of the output ``segments``), flushed and reset
# at every sub-window boundary
L_SEG_CONTACTS, L_SEG_IMPACTS, L_SEG_FIRST = _L + 53, _L + 54, _L + 55
L_SEG_BACKWARD, L_SEG_FIRST_BACKWARD = _L + 56, _L + 57
# the block's count of lanes that may touch the wall (the same in every lane): kept in the saved
# end state, so that a continued run takes the branches the single long run takes
L_BLOCK_TOUCHING = _L + 58
N_LANE_ROWS = _L + 59


@njit(inline="always", error_model="numpy")
def _observe(L, j, t, max_penetration):
    """Fold the state of lane ``j`` at time ``t`` (r and speed in rows ``L_SR, L_SSPEED``) into
    its accumulators; return (r, speed), zero for a failed lane.

    Branch-free, so the lane loop stays vectorized. A state that is non-finite or deeper than
    ``max_penetration`` into the wall fails its member: the time and the reason are kept, and
    from then on the member is frozen. Its accumulators stop at the failing state (a finite
    failing state, i.e. a penetration, is folded in: it is a contact), and its state is held at
    rest at the centre so that its arithmetic stays finite; nothing it does after the failure
    reaches an accumulator, because a lane that is no longer alive is never healthy again.
    """
    x = L[L_X, j]
    y = L[L_Y, j]
    vx = L[L_VX, j]
    vy = L[L_VY, j]
    c_0 = L[ROW_COLLAR_CLEARANCE, j]
    r = L[L_SR, j]  # computed with the state, by the last RK4 stage
    speed = L[L_SSPEED, j]
    alive = L[L_ALIVE, j] > 0.0
    finite = (r < math.inf) & (speed < math.inf)  # NaN fails both comparisons
    healthy = alive & finite & (r - c_0 <= max_penetration)
    newly_failed = alive & (not healthy)
    # the states this member's accumulators see: every healthy one and a finite failing one
    folded = alive & finite
    L[L_STATUS, j] = (STATUS_PENETRATION if finite else STATUS_NON_FINITE) if newly_failed else L[L_STATUS, j]
    L[L_FAILURE, j] = t if newly_failed else L[L_FAILURE, j]
    L[L_ALIVE, j] = 1.0 if healthy else 0.0
    x = x if folded else 0.0
    y = y if folded else 0.0
    r = r if folded else 0.0
    speed = speed if folded else 0.0
    penetration = r - c_0
    touching = folded & (penetration > 0.0)
    # whirl rate d/dt atan2(x, y) (docs/model.md section 1): summed over the states in contact,
    # and its runs of backward whirl (see SUSTAINED_BACKWARD_WHIRL)
    rate = (y * vx - x * vy) / (r * r) if r > 0.0 else 0.0
    L[L_WHIRL_IN_CONTACT, j] += rate if touching else 0.0
    backward = folded & (rate < 0.0)
    run_start = (t if L[L_RUN_START, j] < 0.0 else L[L_RUN_START, j]) if backward else -1.0
    L[L_RUN_START, j] = run_start
    L[L_RUN_TOUCHED, j] = (1.0 if touching else L[L_RUN_TOUCHED, j]) if backward else 0.0
    # in sustained backward whirl: a backward run that has touched the wall and lasted long enough
    qualifies = backward & (L[L_RUN_TOUCHED, j] > 0.0) & (t - run_start >= SUSTAINED_BACKWARD_WHIRL)
    sustained = qualifies & (L[L_SUSTAINED, j] < 0.0)
    L[L_SUSTAINED, j] = run_start if sustained else L[L_SUSTAINED, j]
    impact = touching & (L[L_IN_CONTACT, j] == 0.0)
    L[L_SEG_CONTACTS, j] += 1.0 if touching else 0.0
    L[L_SEG_IMPACTS, j] += 1.0 if impact else 0.0
    L[L_SEG_FIRST, j] = t if touching & (L[L_SEG_FIRST, j] < 0.0) else L[L_SEG_FIRST, j]
    L[L_SEG_BACKWARD, j] += 1.0 if qualifies else 0.0
    L[L_SEG_FIRST_BACKWARD, j] = t if qualifies & (L[L_SEG_FIRST_BACKWARD, j] < 0.0) else L[L_SEG_FIRST_BACKWARD, j]
    L[L_R_MAX, j] = max(L[L_R_MAX, j], r)
    L[L_X_MAX, j] = max(L[L_X_MAX, j], abs(x))
    L[L_Y_MAX, j] = max(L[L_Y_MAX, j], abs(y))
    L[L_V_MAX, j] = max(L[L_V_MAX, j], speed)
    L[L_CONTACTS, j] += 1.0 if touching else 0.0
    L[L_IMPACTS, j] += 1.0 if impact else 0.0
    L[L_FIRST, j] = t if touching & (L[L_FIRST, j] < 0.0) else L[L_FIRST, j]
    L[L_PEAK, j] = max(L[L_PEAK, j], penetration)  # the Hertz force grows with it (eq. 22)
    # theta = atan2(x, y) jumps by -2 pi where the orbit crosses the negative y axis clockwise
    # (x from + to -, y < 0): count those crossings instead of unwrapping atan2 every step
    below = folded & (L[L_PREV_Y, j] + y < 0.0)
    clockwise = below & (L[L_PREV_X, j] >= 0.0) & (x < 0.0)
    anticlockwise = below & (L[L_PREV_X, j] < 0.0) & (x >= 0.0)
    L[L_CROSSINGS, j] += 1.0 if clockwise else (-1.0 if anticlockwise else 0.0)
    L[L_IN_CONTACT, j] = 1.0 if touching else 0.0
    L[L_PREV_X, j] = x
    L[L_PREV_Y, j] = y
    # a failed member rests at the centre from here on: finite arithmetic, zero in every
    # accumulator (the rest state is not folded: ``alive`` is now false)
    x = x if healthy else 0.0
    y = y if healthy else 0.0
    L[L_X, j] = x
    L[L_Y, j] = y
    L[L_VX, j] = vx if healthy else 0.0
    L[L_VY, j] = vy if healthy else 0.0
    r = r if healthy else 0.0
    speed = speed if healthy else 0.0
    return r, speed


@njit
def _phase_index(n, dt, frequency, n_phases):
    """Index of the phase in force during step n: phase k holds on [k/f, (k+1)/f) (eq. 36)."""
    return min(int(n * dt * frequency + PHASE_INDEX_GUARD), n_phases - 1)


@njit
def _next_switch(n, k, dt, frequency, n_phases, n_steps):
    """First step after n whose phase index differs from k (n_steps + 1 if none): the same rule
    as :func:`_phase_index`, so the lookup can skip every step in between."""
    if k >= n_phases - 1:
        return n_steps + 1
    m = max(int((k + 1 - PHASE_INDEX_GUARD) / (frequency * dt)), n + 1)
    while _phase_index(m, dt, frequency, n_phases) <= k:
        m += 1
    while m - 1 > n and _phase_index(m - 1, dt, frequency, n_phases) > k:
        m -= 1
    return m


@njit
def _open_window(L):
    """At the window's start: keep the run's accumulators so far and restart the window's."""
    for j in range(L.shape[1]):
        L[L_SAVED_R_MAX, j] = L[L_R_MAX, j]
        L[L_SAVED_CONTACTS, j] = L[L_CONTACTS, j]
        L[L_SAVED_IMPACTS, j] = L[L_IMPACTS, j]
        L[L_SAVED_FIRST, j] = L[L_FIRST, j]
        L[L_SAVED_PEAK, j] = L[L_PEAK, j]
        L[L_R_MAX, j] = 0.0
        L[L_CONTACTS, j] = 0.0
        L[L_IMPACTS, j] = 0.0
        L[L_FIRST, j] = -1.0
        L[L_PEAK, j] = 0.0
        L[L_WHIRL_IN_CONTACT, j] = 0.0


@njit
def _flush_segment(L, segments, segment, lo):
    """At the end of sub-window ``segment``: write the block's sub-window accumulators into
    ``segments[:, segment, lo:lo + W]`` and restart them."""
    for j in range(L.shape[1]):
        segments[S_CONTACT, segment, lo + j] = L[L_SEG_CONTACTS, j]
        segments[S_IMPACTS, segment, lo + j] = L[L_SEG_IMPACTS, j]
        segments[S_FIRST_CONTACT, segment, lo + j] = L[L_SEG_FIRST, j]
        segments[S_BACKWARD, segment, lo + j] = L[L_SEG_BACKWARD, j]
        segments[S_FIRST_BACKWARD, segment, lo + j] = L[L_SEG_FIRST_BACKWARD, j]
        L[L_SEG_CONTACTS, j] = 0.0
        L[L_SEG_IMPACTS, j] = 0.0
        L[L_SEG_FIRST, j] = -1.0
        L[L_SEG_BACKWARD, j] = 0.0
        L[L_SEG_FIRST_BACKWARD, j] = -1.0


@njit
def _start_whirl_angle(L):
    """Right after observing the window's first state: the whirl angle starts here."""
    for j in range(L.shape[1]):
        L[L_SAVED_CROSSINGS, j] = L[L_CROSSINGS, j]
        L[L_THETA_START, j] = math.atan2(L[L_X, j], L[L_Y, j])


@njit(inline="always", error_model="numpy")
def _stage(L, step, weight, sixth, last, series, contact):
    """One RK4 stage for every lane of a block; returns how many lanes' next state may touch.

    The stage state (rows ``L_S*``, its r and speed in ``L_SR, L_SSPEED``, the forcing phase in
    ``L_SIN_STAGE, L_COS_STAGE``) gives k = (v, a); ``weight * k`` joins the RK4 sum, and the
    next stage state is ``X + step * k`` or, for the ``last`` stage, the new state
    ``X + dt/6 (k1 + 2 k2 + 2 k3 + k4)``. ``series`` and ``contact`` are literals, ``last`` is not.
    """
    touching = 0
    for j in range(BLOCK_WIDTH):
        x = L[L_SX, j]; y = L[L_SY, j]; vx = L[L_SVX, j]; vy = L[L_SVY, j]
        ax, ay = _accelerations(
            x, y, vx, vy, L[L_SR, j], L[L_SSPEED, j], L[L_SIN_STAGE, j], L[L_COS_STAGE, j],
            L[L_H_SIN, j], L[L_H_COS, j], L[ROW_STIFFNESS, j], L[ROW_PAPER_GAP, j],
            L[ROW_GYROSCOPIC, j], L[ROW_ECCENTRIC_FORCE, j], L[ROW_DAMPING, j],
            L[ROW_STABILIZER_CLEARANCE, j], L[ROW_COLLAR_CLEARANCE, j], L[ROW_SURFACE_SPEED, j],
            L[ROW_HERTZ, j], L[ROW_FRICTION, j], L[ROW_SIN2_BETA, j], series, contact)
        # the last stage combines the RK4 sum into the new state, the others add to the sum; as
        # selects, not branches (``last`` is not a literal): every store is unconditional, so
        # the loop stays vectorized
        sum_x = L[L_SUM_X, j]; sum_y = L[L_SUM_Y, j]; sum_vx = L[L_SUM_VX, j]; sum_vy = L[L_SUM_VY, j]
        nx = L[L_X, j] + (sixth * (sum_x + vx) if last else step * vx)
        ny = L[L_Y, j] + (sixth * (sum_y + vy) if last else step * vy)
        nvx = L[L_VX, j] + (sixth * (sum_vx + ax) if last else step * ax)
        nvy = L[L_VY, j] + (sixth * (sum_vy + ay) if last else step * ay)
        L[L_SUM_X, j] = sum_x if last else sum_x + weight * vx
        L[L_SUM_Y, j] = sum_y if last else sum_y + weight * vy
        L[L_SUM_VX, j] = sum_vx if last else sum_vx + weight * ax
        L[L_SUM_VY, j] = sum_vy if last else sum_vy + weight * ay
        L[L_X, j] = nx if last else L[L_X, j]
        L[L_Y, j] = ny if last else L[L_Y, j]
        L[L_VX, j] = nvx if last else L[L_VX, j]
        L[L_VY, j] = nvy if last else L[L_VY, j]
        L[L_SX, j] = nx; L[L_SY, j] = ny; L[L_SVX, j] = nvx; L[L_SVY, j] = nvy
        r2 = nx * nx + ny * ny
        L[L_SR, j] = math.sqrt(r2)
        L[L_SSPEED, j] = math.sqrt(nvx * nvx + nvy * nvy)
        c_0 = L[ROW_COLLAR_CLEARANCE, j]
        touching += 1 if r2 > c_0 * c_0 * (1.0 - CONTACT_TEST_MARGIN) else 0
    return touching


@njit(inline="always", error_model="numpy")
def _run_stage(L, step, weight, sixth, last, series, contact):
    """:func:`_stage` with ``contact`` (block-uniform, decided at run time) turned into a literal;
    ``series`` is one already (the entry point's)."""
    if contact:
        return _stage(L, step, weight, sixth, last, series, True)
    return _stage(L, step, weight, sixth, last, series, False)


@njit
def _start_block(L, member_params, initial_state, dt, lo):
    """Fill block ``lo``'s lane buffer for a run from t = 0; return (sub-window 0, the count of
    lanes whose state at t = 0 may touch the wall)."""
    W = L.shape[1]
    L[:N_PARAM_ROWS] = member_params[:, lo:lo + W]
    L[L_X:L_X + 4] = initial_state[:, lo:lo + W]
    touching = 0  # lanes whose current stage state may touch the wall
    for j in range(W):
        L[L_HALF_COS, j] = math.cos(L[ROW_OMEGA, j] * (0.5 * dt))
        L[L_HALF_SIN, j] = math.sin(L[ROW_OMEGA, j] * (0.5 * dt))
        L[L_COS, j] = 1.0  # cos(Omega t) at t = 0
        L[L_ALIVE, j] = 1.0
        L[L_FIRST, j] = -1.0
        L[L_FAILURE, j] = -1.0
        L[L_RUN_START, j] = -1.0
        L[L_SUSTAINED, j] = -1.0
        L[L_SEG_FIRST, j] = -1.0
        L[L_SEG_FIRST_BACKWARD, j] = -1.0
        L[L_PREV_X, j] = L[L_X, j]
        L[L_PREV_Y, j] = L[L_Y, j]
        L[L_IN_CONTACT, j] = 0.0  # so that a start on the wall counts as an impact at t = 0
        x = L[L_X, j]; y = L[L_Y, j]
        L[L_SR, j] = math.sqrt(x * x + y * y)
        L[L_SSPEED, j] = math.sqrt(L[L_VX, j] * L[L_VX, j] + L[L_VY, j] * L[L_VY, j])
        c_0 = L[ROW_COLLAR_CLEARANCE, j]
        touching += 1 if x * x + y * y > c_0 * c_0 * (1.0 - CONTACT_TEST_MARGIN) else 0
    return 0, touching


@njit(error_model="numpy")
def _integrate(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta, dt, n_steps, n_burn,
              max_penetration, record_every, record_slot, quantities, trajectories, segment_starts,
              segments, start_step, resume_lanes, end_lanes, series):
    """:func:`integrate_ensemble`; ``series`` (a literal: True only when every member's
    sin^2(beta) <= SERIES_MAX_SIN2) spares the square root of r cos(alpha) in every lane."""
    n_members = member_params.shape[1]
    n_segments = segment_starts.shape[0]
    n_phases = phase_h_sin_beta.shape[0]
    W = BLOCK_WIDTH
    sixth = dt / 6.0
    for block in range(n_members // W):
        lo = block * W
        L = np.zeros((N_LANE_ROWS, W))
        recording = False
        for j in range(W):
            recording = recording or record_slot[lo + j] >= 0
        if start_step > 0:  # continue from the saved buffer
            L[:] = resume_lanes[:, lo:lo + W]
            touching = int(L[L_BLOCK_TOUCHING, 0])
            segment = 0  # the sub-window of the last state before ``start_step``
            while segment + 1 < n_segments and segment_starts[segment + 1] <= start_step - 1:
                segment += 1
        else:
            segment, touching = _start_block(L, member_params, initial_state, dt, lo)
            if recording:
                _record(trajectories, record_slot, lo, 0, L)
        next_switch = 0  # first step at which some lane's phase index changes
        next_segment = segment_starts[segment + 1] if segment + 1 < n_segments else n_steps + 1
        for n in range(start_step, n_steps):
            t = n * dt
            if n == n_burn:
                _open_window(L)
            while n == next_segment:  # the state at step n opens the next sub-window
                _flush_segment(L, segments, segment, lo)
                segment += 1
                next_segment = segment_starts[segment + 1] if segment + 1 < n_segments else n_steps + 1
            # ---- phase angle in force during this step (eq. 36), looked up only when some
            # lane's phase changes ----
            if n >= next_switch:
                next_switch = n_steps + 1
                for j in range(W):
                    f = L[ROW_COLLISION_FREQUENCY, j]
                    k = _phase_index(n, dt, f, n_phases)
                    L[L_H_SIN, j] = phase_h_sin_beta[k, lo + j]
                    L[L_H_COS, j] = phase_h_cos_beta[k, lo + j]
                    L[L_PHASE, j] = k
                    next_switch = min(next_switch, _next_switch(n, k, dt, f, n_phases, n_steps))
            # ---- forcing phase sin/cos(Omega t) at t + dt/2 and t + dt by rotation, exact
            # every RESYNC_STEPS steps ----
            resync = (n + 1) % RESYNC_STEPS == 0
            for j in range(W):
                sin_mid = L[L_SIN, j] * L[L_HALF_COS, j] + L[L_COS, j] * L[L_HALF_SIN, j]
                cos_mid = L[L_COS, j] * L[L_HALF_COS, j] - L[L_SIN, j] * L[L_HALF_SIN, j]
                L[L_SIN_MID, j] = sin_mid
                L[L_COS_MID, j] = cos_mid
                L[L_SIN_END, j] = sin_mid * L[L_HALF_COS, j] + cos_mid * L[L_HALF_SIN, j]
                L[L_COS_END, j] = cos_mid * L[L_HALF_COS, j] - sin_mid * L[L_HALF_SIN, j]
            if resync:
                for j in range(W):
                    L[L_SIN_END, j] = math.sin(L[ROW_OMEGA, j] * ((n + 1) * dt))
                    L[L_COS_END, j] = math.cos(L[ROW_OMEGA, j] * ((n + 1) * dt))
            # ---- observe the state at t; it is the first stage state ----
            for j in range(W):
                r, speed = _observe(L, j, t, max_penetration)
                L[L_SX, j] = L[L_X, j]; L[L_SY, j] = L[L_Y, j]
                L[L_SVX, j] = L[L_VX, j]; L[L_SVY, j] = L[L_VY, j]
                L[L_SR, j] = r; L[L_SSPEED, j] = speed
                L[L_SUM_X, j] = 0.0; L[L_SUM_Y, j] = 0.0; L[L_SUM_VX, j] = 0.0; L[L_SUM_VY, j] = 0.0
                L[L_SIN_STAGE, j] = L[L_SIN, j]; L[L_COS_STAGE, j] = L[L_COS, j]
            if n == n_burn:
                _start_whirl_angle(L)
            # ---- RK4: stages 1-4 at t, t + dt/2, t + dt/2, t + dt; the last one gives the new state.
            # One call site, ``last`` decided at run time: numba compiles the stage once per
            # ``contact`` value, and LLVM turns the loop-invariant ``last`` into selects ----
            for stage in range(4):
                if stage == 1:
                    for j in range(W):
                        L[L_SIN_STAGE, j] = L[L_SIN_MID, j]; L[L_COS_STAGE, j] = L[L_COS_MID, j]
                elif stage == 3:
                    for j in range(W):
                        L[L_SIN_STAGE, j] = L[L_SIN_END, j]; L[L_COS_STAGE, j] = L[L_COS_END, j]
                        L[L_SIN, j] = L[L_SIN_END, j]; L[L_COS, j] = L[L_COS_END, j]
                step = 0.5 * dt if stage < 2 else dt
                weight = 1.0 if stage == 0 or stage == 3 else 2.0
                touching = _run_stage(L, step, weight, sixth, stage == 3, series, touching > 0)
            if recording and (n + 1) % record_every == 0:
                # a failed member's record shows its failing state once, then rest at the
                # centre: the wrapper cuts every row after the failure time
                _record(trajectories, record_slot, lo, (n + 1) // record_every, L)

        if end_lanes.shape[1] > 0:  # the state a continued run starts from
            for j in range(W):
                L[L_BLOCK_TOUCHING, j] = touching
            end_lanes[:, lo:lo + W] = L
        # ---- observe the final state, close the window ----
        if n_steps == n_burn:
            _open_window(L)
        while n_steps == next_segment:  # a sub-window that starts at T (not made by the wrapper)
            _flush_segment(L, segments, segment, lo)
            segment += 1
            next_segment = segment_starts[segment + 1] if segment + 1 < n_segments else n_steps + 1
        for j in range(W):
            _observe(L, j, n_steps * dt, max_penetration)
        _flush_segment(L, segments, segment, lo)
        if n_steps == n_burn:
            _start_whirl_angle(L)
        for j in range(W):
            i = lo + j
            if n_burn == 0:  # the window is the whole run: nothing was saved before it
                quantities[Q_R_MAX, i] = L[L_R_MAX, j]
                quantities[Q_CONTACT_STATES, i] = L[L_CONTACTS, j]
                quantities[Q_IMPACTS, i] = L[L_IMPACTS, j]
                quantities[Q_FIRST_CONTACT, i] = L[L_FIRST, j]
                quantities[Q_PEAK_FORCE, i] = _hertz_force(L, j, L[L_PEAK, j])
            else:
                quantities[Q_R_MAX, i] = max(L[L_SAVED_R_MAX, j], L[L_R_MAX, j])
                quantities[Q_CONTACT_STATES, i] = L[L_SAVED_CONTACTS, j] + L[L_CONTACTS, j]
                quantities[Q_IMPACTS, i] = L[L_SAVED_IMPACTS, j] + L[L_IMPACTS, j]
                quantities[Q_FIRST_CONTACT, i] = L[L_SAVED_FIRST, j] if L[L_SAVED_FIRST, j] >= 0.0 else L[L_FIRST, j]
                quantities[Q_PEAK_FORCE, i] = _hertz_force(L, j, max(L[L_SAVED_PEAK, j], L[L_PEAK, j]))
            # the window's quantities mirror the run's above, deliberately: one set of
            # accumulators serves both, saved at the window's start
            quantities[Q_X_MAX, i] = L[L_X_MAX, j]
            quantities[Q_Y_MAX, i] = L[L_Y_MAX, j]
            quantities[Q_V_MAX, i] = L[L_V_MAX, j]
            quantities[Q_R_MAX_WINDOW, i] = L[L_R_MAX, j]
            quantities[Q_CONTACT_STATES_WINDOW, i] = L[L_CONTACTS, j]
            quantities[Q_IMPACTS_WINDOW, i] = L[L_IMPACTS, j]
            quantities[Q_FIRST_CONTACT_WINDOW, i] = L[L_FIRST, j]
            quantities[Q_PEAK_FORCE_WINDOW, i] = _hertz_force(L, j, L[L_PEAK, j])
            theta_end = math.atan2(L[L_X, j], L[L_Y, j])
            crossings = L[L_CROSSINGS, j] - L[L_SAVED_CROSSINGS, j]
            quantities[Q_WHIRL_ANGLE, i] = theta_end - L[L_THETA_START, j] + 2.0 * math.pi * crossings
            quantities[Q_STATUS, i] = L[L_STATUS, j]
            quantities[Q_FAILURE_TIME, i] = L[L_FAILURE, j]
            quantities[Q_FINAL_X, i] = L[L_X, j]
            quantities[Q_FINAL_Y, i] = L[L_Y, j]
            quantities[Q_FINAL_VX, i] = L[L_VX, j]
            quantities[Q_FINAL_VY, i] = L[L_VY, j]
            quantities[Q_WHIRL_IN_CONTACT, i] = L[L_WHIRL_IN_CONTACT, j]
            quantities[Q_SUSTAINED_BACKWARD, i] = L[L_SUSTAINED, j]


@njit
def _record(trajectories, record_slot, lo, row, L):
    for j in range(L.shape[1]):
        slot = record_slot[lo + j]
        if slot >= 0:
            trajectories[slot, row, 0] = L[L_X, j]
            trajectories[slot, row, 1] = L[L_Y, j]
            trajectories[slot, row, 2] = L[L_VX, j]
            trajectories[slot, row, 3] = L[L_VY, j]
            trajectories[slot, row, 4] = L[L_PHASE, j]


@njit(cache=True, nogil=True, error_model="numpy")
def integrate_ensemble(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta, dt,
                       n_steps, n_burn, max_penetration, record_every, record_slot, quantities,
                       trajectories, segment_starts, segments, start_step, resume_lanes, end_lanes):
    """Advance every member from t = 0 (or from a saved state at step ``start_step``) to
    ``n_steps * dt`` with classical RK4.

    Parameters
    ----------
    member_params : (N_PARAM_ROWS, n) float64, rows ``ROW_*``. ``n`` must be a multiple of
        ``BLOCK_WIDTH`` (the wrapper pads).
    initial_state : (4, n) float64, rows x, y, vx, vy (m, m/s).
    phase_h_sin_beta, phase_h_cos_beta : (n_phases, n) float64, ``h_k sin(beta)`` and
        ``h_k cos(beta)`` of phase k; phase k holds on [k/f, (k+1)/f), the last one to the end.
        The phase of a step is the one in force at the step's start.
    dt : step, s.  n_steps : number of steps N.  n_burn : index of the window's first state.
    max_penetration : penetration beyond c_0 (m) that marks a member as failed.
    record_every : trajectory decimation, steps.
    record_slot : (n,) int64, row of ``trajectories`` for recorded members, -1 for the others.
    quantities : (N_QUANTITY_ROWS, n) float64 output, rows ``Q_*``.
    trajectories : (n_recorded, n_steps // record_every + 1, N_RECORD_COLUMNS) float64 output.
    segment_starts : (K,) int64, the first step (state index) of each sub-window: 0 first, then
        increasing, each at most ``n_steps``.
    segments : (N_SEGMENT_ROWS, K, n) float64 output, rows ``S_*`` per sub-window.
    start_step : 0 for a run from t = 0; otherwise the step at which ``resume_lanes`` was saved
        (the ``n_steps`` of the earlier run, after ``n_burn``). ``trajectories`` and ``segments``
        must then hold the earlier run's rows and sub-windows, and ``segment_starts`` must begin
        with the earlier run's.
    resume_lanes : (N_LANE_ROWS, n) float64, the earlier run's ``end_lanes`` (read only when
        ``start_step > 0``; any (N_LANE_ROWS, 0) array otherwise).
    end_lanes : (N_LANE_ROWS, n) float64 output, every lane's buffer at step ``n_steps`` before
        the final state is observed: what a continued run resumes from. Pass an
        (N_LANE_ROWS, 0) array to skip it.

    A continued run repeats exactly the arithmetic of the single long run: every lane's buffer
    is its whole state (accumulators, forcing phase, winding count, the block's branch flag),
    and nothing before ``start_step`` depends on ``n_steps``.
    """
    _integrate(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta, dt, n_steps, n_burn,
               max_penetration, record_every, record_slot, quantities, trajectories, segment_starts,
               segments, start_step, resume_lanes, end_lanes, False)


@njit(cache=True, nogil=True, error_model="numpy")
def integrate_ensemble_series(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta, dt,
                              n_steps, n_burn, max_penetration, record_every, record_slot, quantities,
                              trajectories, segment_starts, segments, start_step, resume_lanes,
                              end_lanes):
    """:func:`integrate_ensemble` for an ensemble whose every member has sin^2(beta) <=
    ``SERIES_MAX_SIN2``: r cos(alpha) by its series alone. The same bits, one square root fewer
    per force evaluation; a separate entry point so that a study compiles only the one it runs."""
    _integrate(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta, dt, n_steps, n_burn,
               max_penetration, record_every, record_slot, quantities, trajectories, segment_starts,
               segments, start_step, resume_lanes, end_lanes, True)
