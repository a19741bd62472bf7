"""The adaptive kernel: each member on its own clock with its own step.

This module is long because the kernel's lane buffer, its choice of step, its observation of a
state, its events and its queue of members must be read (and changed) together: each lane's
decisions read only its own rows, and that is what keeps a member's bits independent of its
neighbours. The force evaluation is shared with the fixed kernel (:mod:`.forces`)."""

import math

import numpy as np
from numba import njit

from .forces import _accelerations, _hertz_force
from .layout import (
    BLOCK_WIDTH,
    CONTACT_TEST_MARGIN,
    N_PARAM_ROWS,
    Q_CONTACT_STATES,
    Q_CONTACT_STATES_WINDOW,
    Q_CONTACT_TIME,
    Q_CONTACT_TIME_WINDOW,
    Q_FAILURE_TIME,
    Q_FINAL_VX,
    Q_FINAL_VY,
    Q_FINAL_X,
    Q_FINAL_Y,
    Q_FINE_STEPS,
    Q_FIRST_CONTACT,
    Q_FIRST_CONTACT_WINDOW,
    Q_IMPACTS,
    Q_IMPACTS_WINDOW,
    Q_PEAK_FORCE,
    Q_PEAK_FORCE_WINDOW,
    Q_REJECTED_STEPS,
    Q_R_MAX,
    Q_R_MAX_WINDOW,
    Q_RETIRED_TIME,
    Q_STATUS,
    Q_STEPS,
    Q_SUSTAINED_BACKWARD,
    Q_V_MAX,
    Q_WHIRL_ANGLE,
    Q_WHIRL_IN_CONTACT,
    Q_X_MAX,
    Q_Y_MAX,
    RESYNC_STEPS,
    RETIRE_BACKWARD_WHIRL,
    RETIRE_CONTACT,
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

# =============================================================================================
# Adaptive stepping: classical RK4, each member on its own clock with its own step
# =============================================================================================
# Off the wall the motion has time scales of 0.4-1.3 s (docs/model.md section 5), which RK4
# resolves with steps of milliseconds; only near the wall does the Hertz contact need the fine
# step ``dt``. So every member chooses its step from its own state before each step:
#
# - ``dt`` (the study's fine step) when its position could reach the wall within a long step,
#   ``r + 2 |v| H + NEAR_WALL_MARGIN > c_0``, or could cross the stabilizer clearance, where the
#   restoring force jumps (``|r - s_0| < 2 |v| H + NEAR_WALL_MARGIN``); the long step ``H``
#   (``max_step``) otherwise;
# - shortened so that it ends exactly on the next phase switch (k + 1)/f, the start of the
#   analysis window or the horizon: the force is discontinuous at a switch, and every event then
#   falls on a step end;
# - a long step whose stage states touch the wall or cross s_0 is rejected and redone with
#   ``dt``, so long steps only ever integrate a smooth force.
#
# The ensemble is a queue: a block of BLOCK_WIDTH lanes takes the next member whenever one of
# its lanes finishes (or fails), so a member that needs 30x more steps than its neighbours does
# not hold 31 idle lanes. Every decision reads only the lane's own rows, so a member's bits do not
# depend on its lane, its neighbours, the queue or the thread that runs it. Recorded trajectories
# are sampled by cubic Hermite interpolation inside the steps (dense output), so recording a
# member does not change its steps or its numbers.

#: Added to the reach ``2 |v| H`` of a long step before comparing with the wall or the stabilizer
#: clearance. It covers the acceleration term ``a H^2 / 2`` of the reach (|a| < 4 m/s^2 off the
#: wall for every sampled design: K_b/m c_0 + F_e/m is about 2.3 m/s^2 at the defaults) at
#: H = 5 ms: 4 * (5e-3)^2 / 2 = 50 um. A misjudged step is rejected anyway; this keeps it rare.
NEAR_WALL_MARGIN = 5e-5

#: The acceleration bound A of the radial reach ``2 |v_r| h + (|v|^2 / r + A) h^2``, m/s^2: r(t + h)
#: <= r + h |v_r| + h^2 |v|^2 / (2 r) + |a| h^2 / 2 for any motion with |a| <= |a|max, and off the
#: wall |a| < 4 m/s^2 (see NEAR_WALL_MARGIN); the factors 2 cover the RK4 stage states. Between
#: two impacts a collar hovers microns from the wall with little radial speed: this bound lets it
#: take steps of ~0.5 ms there instead of dt. A misjudged step is rejected as any long step.
REACH_ACCELERATION = 4.0

#: A step that would end within this fraction of its length before an event is stretched to the
#: event: accumulated rounding of t (1e-16 per step) must not leave a step of 1e-14 s behind.
EVENT_SLACK = 1e-6

#: Largest Omega h / 2 of an adaptive step: the kernel's Taylor series of cos and sin (to the
#: 12th and 13th power) are exact in double precision below it (next terms < 0.5^14/14! = 7e-16).
#: The solver refuses a ``max_step`` that would exceed it (Omega < 200 rad/s at 5 ms).
MAX_HALF_ANGLE = 0.5

# ---- rows of the adaptive kernel's lane buffer (after the parameter rows) ----
_A = N_PARAM_ROWS
A_X, A_Y, A_VX, A_VY = _A, _A + 1, _A + 2, _A + 3  # state at the lane's time
A_SX, A_SY, A_SVX, A_SVY = _A + 4, _A + 5, _A + 6, _A + 7  # RK4 stage state
A_SUM_X, A_SUM_Y, A_SUM_VX, A_SUM_VY = _A + 8, _A + 9, _A + 10, _A + 11
A_OX, A_OY, A_OVX, A_OVY = _A + 12, _A + 13, _A + 14, _A + 15  # state at the step's start
A_AX0, A_AY0, A_AX3, A_AY3 = _A + 16, _A + 17, _A + 18, _A + 19  # first and last stage accelerations
A_SIN, A_COS, A_SIN_MID, A_COS_MID = _A + 20, _A + 21, _A + 22, _A + 23  # sin/cos(Omega t)
A_SIN_END, A_COS_END, A_SIN_STAGE, A_COS_STAGE = _A + 24, _A + 25, _A + 26, _A + 27
A_ROT_C, A_ROT_S = _A + 28, _A + 29  # cos/sin(Omega h / 2) of this step
A_WHIRL_IN_CONTACT = _A + 30  # sum of h d(theta)/dt over the window's steps that start in contact, rad
A_RUN_START, A_SUSTAINED, A_RUN_TOUCHED = _A + 31, _A + 32, _A + 33  # as L_RUN_START, L_SUSTAINED, L_RUN_TOUCHED
A_H, A_HALF, A_SIXTH = _A + 34, _A + 35, _A + 36  # this step: h, h/2, h/6
A_T, A_T_NEXT, A_EVENT, A_SWITCH = _A + 37, _A + 38, _A + 39, _A + 40  # times, s
A_H_SIN, A_H_COS, A_PHASE = _A + 41, _A + 42, _A + 43
A_PREV_X, A_PREV_Y, A_IN_CONTACT, A_ALIVE = _A + 44, _A + 45, _A + 46, _A + 47
A_R_MAX, A_X_MAX, A_Y_MAX, A_V_MAX = _A + 48, _A + 49, _A + 50, _A + 51
A_CONTACTS, A_IMPACTS, A_FIRST, A_PEAK = _A + 52, _A + 53, _A + 54, _A + 55
A_CROSSINGS, A_CONTACT_TIME, A_STATUS, A_FAILURE = _A + 56, _A + 57, _A + 58, _A + 59
A_SAVED_R_MAX, A_SAVED_CONTACTS, A_SAVED_IMPACTS, A_SAVED_FIRST = _A + 60, _A + 61, _A + 62, _A + 63
A_SAVED_PEAK, A_SAVED_CROSSINGS, A_SAVED_CONTACT_TIME, A_THETA_START = _A + 64, _A + 65, _A + 66, _A + 67
A_SR, A_SSPEED, A_START_SIDE, A_BAD = _A + 68, _A + 69, _A + 70, _A + 71
A_LONG, A_FORCE_FINE, A_EVENT_STEP, A_STEPS = _A + 72, _A + 73, _A + 74, _A + 75
A_FINE_STEPS, A_REJECTED, A_STEP_COUNT, A_WINDOW_OPEN = _A + 76, _A + 77, _A + 78, _A + 79
A_MEMBER, A_NEXT_RECORD, A_DONE, A_RECORDED = _A + 80, _A + 81, _A + 82, _A + 83
A_T_START, A_OPENED = _A + 84, _A + 85  # the step's start time; 1 when the window opened at its end
# the current sub-window's accumulators (as L_SEG_*; contact and backward-whirl time in s), whether
# the last observed state was in sustained backward whirl, the sub-window's index and end time
A_SEG_CONTACT_TIME, A_SEG_IMPACTS, A_SEG_FIRST = _A + 86, _A + 87, _A + 88
A_SEG_BACKWARD_TIME, A_SEG_FIRST_BACKWARD, A_IN_SUSTAINED = _A + 89, _A + 90, _A + 91
A_SEG_INDEX, A_SEG_END = _A + 92, _A + 93
# continuation: 1 once the lane's buffer was saved for a continued run; 1 in the step that saves it
A_END_SAVED, A_SAVE_NOW = _A + 94, _A + 95
# retirement at an onset: the member's RETIRE_* code; the time it retired, s (-1: not retired)
A_RETIRE_EVENT, A_RETIRED = _A + 96, _A + 97
N_ADAPTIVE_ROWS = _A + 98


@njit(inline="always", error_model="numpy")
def _adaptive_stage(L, index, last, series, contact):
    """One RK4 stage (``index`` 0..3) for every lane, each with its own step (rows ``A_H``,
    ``A_HALF``, ``A_SIXTH``); returns how many lanes' next stage state may touch the wall.

    A lane's ``A_BAD`` is raised when a stage state of a long step may touch the wall or lies on
    the other side of s_0 than the step's start (the step is then redone with ``dt``).
    """
    touching = 0
    for j in range(BLOCK_WIDTH):
        x = L[A_SX, j]; y = L[A_SY, j]; vx = L[A_SVX, j]; vy = L[A_SVY, j]
        ax, ay = _accelerations(
            x, y, vx, vy, L[A_SR, j], L[A_SSPEED, j], L[A_SIN_STAGE, j], L[A_COS_STAGE, j],
            L[A_H_SIN, j], L[A_H_COS, j], L[ROW_STIFFNESS, j], L[ROW_PAPER_GAP, j],
            L[ROW_GYROSCOPIC, j], L[ROW_ECCENTRIC_FORCE, j], L[ROW_DAMPING, j],
            L[ROW_STABILIZER_CLEARANCE, j], L[ROW_COLLAR_CLEARANCE, j], L[ROW_SURFACE_SPEED, j],
            L[ROW_HERTZ, j], L[ROW_FRICTION, j], L[ROW_SIN2_BETA, j], series, contact)
        # as in the fixed kernel's stage: selects, not branches, so that every store is
        # unconditional and the loop stays vectorized (``index`` and ``last`` are not literals)
        first = index == 0
        L[A_AX0, j] = ax if first else L[A_AX0, j]
        L[A_AY0, j] = ay if first else L[A_AY0, j]
        L[A_AX3, j] = ax if last else L[A_AX3, j]
        L[A_AY3, j] = ay if last else L[A_AY3, j]
        sixth = L[A_SIXTH, j]
        weight = 1.0 if first else 2.0
        step = L[A_H, j] if index == 2 else L[A_HALF, j]
        sum_x = L[A_SUM_X, j]; sum_y = L[A_SUM_Y, j]; sum_vx = L[A_SUM_VX, j]; sum_vy = L[A_SUM_VY, j]
        nx = L[A_X, j] + (sixth * (sum_x + vx) if last else step * vx)
        ny = L[A_Y, j] + (sixth * (sum_y + vy) if last else step * vy)
        nvx = L[A_VX, j] + (sixth * (sum_vx + ax) if last else step * ax)
        nvy = L[A_VY, j] + (sixth * (sum_vy + ay) if last else step * ay)
        L[A_SUM_X, j] = sum_x if last else sum_x + weight * vx
        L[A_SUM_Y, j] = sum_y if last else sum_y + weight * vy
        L[A_SUM_VX, j] = sum_vx if last else sum_vx + weight * ax
        L[A_SUM_VY, j] = sum_vy if last else sum_vy + weight * ay
        L[A_X, j] = nx if last else L[A_X, j]
        L[A_Y, j] = ny if last else L[A_Y, j]
        L[A_VX, j] = nvx if last else L[A_VX, j]
        L[A_VY, j] = nvy if last else L[A_VY, j]
        L[A_SX, j] = nx; L[A_SY, j] = ny; L[A_SVX, j] = nvx; L[A_SVY, j] = nvy
        r2 = nx * nx + ny * ny
        r = math.sqrt(r2)
        L[A_SR, j] = r
        L[A_SSPEED, j] = math.sqrt(nvx * nvx + nvy * nvy)
        c_0 = L[ROW_COLLAR_CLEARANCE, j]
        near = r2 > c_0 * c_0 * (1.0 - CONTACT_TEST_MARGIN)
        touching += 1 if near else 0
        side = 1.0 if r > L[ROW_STABILIZER_CLEARANCE, j] else 0.0
        bad = (L[A_LONG, j] > 0.0) & (near | (side != L[A_START_SIDE, j]))
        L[A_BAD, j] = 1.0 if bad else L[A_BAD, j]
    return touching


@njit(inline="always", error_model="numpy")
def _run_adaptive_stage(L, index, last, series, contact):
    """:func:`_adaptive_stage` with ``contact`` (decided at run time for the whole block) turned
    into a literal; ``series`` is one already, ``index`` and ``last`` are not (so that the four
    stages share one compiled body)."""
    if contact:
        return _adaptive_stage(L, index, last, series, True)
    return _adaptive_stage(L, index, last, series, False)


@njit(inline="always", error_model="numpy")
def _adaptive_observe(L, j, t_end, max_penetration):
    """Fold lane ``j``'s state at the end of an accepted step (time ``A_T``; r and speed in
    ``A_SR, A_SSPEED``) into its accumulators, as :func:`_observe` does; returns 1 when the
    member is now finished (failed, or at ``t_end``), else 0.

    Branch-free, so the lane loop stays vectorized: lanes whose step was rejected or that are
    idle change nothing. A member whose state is non-finite or deeper than ``max_penetration``
    fails here and is done (``A_DONE``): nothing after its failure is integrated.
    """
    active = (L[A_BAD, j] == 0.0) & (L[A_DONE, j] == 0.0)
    t = L[A_T, j]
    x = L[A_X, j]; y = L[A_Y, j]
    c_0 = L[ROW_COLLAR_CLEARANCE, j]
    r = L[A_SR, j]
    speed = L[A_SSPEED, j]
    finite = (r < math.inf) & (speed < math.inf)  # NaN fails both comparisons
    healthy = finite & (r - c_0 <= max_penetration)
    fails = active & (not healthy)
    L[A_STATUS, j] = (STATUS_PENETRATION if finite else STATUS_NON_FINITE) if fails else L[A_STATUS, j]
    L[A_FAILURE, j] = t if fails else L[A_FAILURE, j]
    L[A_ALIVE, j] = 0.0 if fails else L[A_ALIVE, j]
    L[A_DONE, j] = 1.0 if fails else L[A_DONE, j]
    # the states the accumulators see: accepted ones, a finite failing one (a penetration) too
    folded = active & finite
    x = x if folded else 0.0
    y = y if folded else 0.0
    r = r if folded else 0.0
    speed = speed if folded else 0.0
    penetration = r - c_0
    touching = folded & (penetration > 0.0)
    # backward-whirl runs, as in :func:`_observe` (on the accepted step ends)
    # the whirl rate (y vx - x vy) / r^2 is negative exactly when its numerator is
    backward = folded & (r > 0.0) & (y * L[A_VX, j] - x * L[A_VY, j] < 0.0)
    run_start = (t if L[A_RUN_START, j] < 0.0 else L[A_RUN_START, j]) if backward else -1.0
    L[A_RUN_START, j] = run_start if folded else L[A_RUN_START, j]
    touched = (1.0 if touching else L[A_RUN_TOUCHED, j]) if backward else 0.0
    L[A_RUN_TOUCHED, j] = touched if folded else L[A_RUN_TOUCHED, j]
    qualifies = backward & (L[A_RUN_TOUCHED, j] > 0.0) & (t - run_start >= SUSTAINED_BACKWARD_WHIRL)
    sustained = qualifies & (L[A_SUSTAINED, j] < 0.0)
    L[A_SUSTAINED, j] = run_start if sustained else L[A_SUSTAINED, j]
    L[A_IN_SUSTAINED, j] = (1.0 if qualifies else 0.0) if folded else L[A_IN_SUSTAINED, j]
    impact = touching & (L[A_IN_CONTACT, j] == 0.0)
    L[A_SEG_IMPACTS, j] += 1.0 if impact else 0.0
    L[A_SEG_FIRST, j] = t if touching & (L[A_SEG_FIRST, j] < 0.0) else L[A_SEG_FIRST, j]
    L[A_SEG_FIRST_BACKWARD, j] = t if qualifies & (L[A_SEG_FIRST_BACKWARD, j] < 0.0) else L[A_SEG_FIRST_BACKWARD, j]
    L[A_R_MAX, j] = max(L[A_R_MAX, j], r)
    L[A_X_MAX, j] = max(L[A_X_MAX, j], abs(x))
    L[A_Y_MAX, j] = max(L[A_Y_MAX, j], abs(y))
    L[A_V_MAX, j] = max(L[A_V_MAX, j], speed)
    L[A_CONTACTS, j] += 1.0 if touching else 0.0
    L[A_IMPACTS, j] += 1.0 if impact else 0.0
    L[A_FIRST, j] = t if touching & (L[A_FIRST, j] < 0.0) else L[A_FIRST, j]
    L[A_PEAK, j] = max(L[A_PEAK, j], penetration)  # r = 0 when not folded: no change
    below = folded & (L[A_PREV_Y, j] + y < 0.0)  # winding count, as in :func:`_observe`
    clockwise = below & (L[A_PREV_X, j] >= 0.0) & (x < 0.0)
    anticlockwise = below & (L[A_PREV_X, j] < 0.0) & (x >= 0.0)
    L[A_CROSSINGS, j] += 1.0 if clockwise else (-1.0 if anticlockwise else 0.0)
    L[A_IN_CONTACT, j] = (1.0 if touching else 0.0) if folded else L[A_IN_CONTACT, j]
    L[A_PREV_X, j] = x if folded else L[A_PREV_X, j]
    L[A_PREV_Y, j] = y if folded else L[A_PREV_Y, j]
    # retirement at the first onset in the window (RETIRE_*): the member is done at this state.
    # At sustained backward whirl only once it has touched the wall in the window (A_FIRST, reset
    # when the window opens): a whirl that began before the window qualifies on every later state,
    # and retiring there would lose the window's first contact. A failing state never retires:
    # the failure is what the member reports.
    code = L[A_RETIRE_EVENT, j]
    onset = (touching & (code == RETIRE_CONTACT)) | (
        qualifies & (code == RETIRE_BACKWARD_WHIRL) & (L[A_FIRST, j] >= 0.0))
    retires = onset & (L[A_WINDOW_OPEN, j] > 0.0) & (t < t_end) & (not fails)
    L[A_RETIRED, j] = t if retires else L[A_RETIRED, j]
    L[A_DONE, j] = 1.0 if retires else L[A_DONE, j]
    return 1 if fails | retires | (active & (t >= t_end)) else 0


#: :func:`_adaptive_observe` as a call, for the one observation of a member's start: inlined
#: there too, it would add a second copy of the observation to the compiled kernel.
_observe_once = njit(error_model="numpy")(_adaptive_observe.py_func)


@njit
def _adaptive_open_window(L, j):
    """Lane ``j`` reaches the window's start: keep the run's accumulators, restart the window's."""
    L[A_SAVED_R_MAX, j] = L[A_R_MAX, j]
    L[A_SAVED_CONTACTS, j] = L[A_CONTACTS, j]
    L[A_SAVED_IMPACTS, j] = L[A_IMPACTS, j]
    L[A_SAVED_FIRST, j] = L[A_FIRST, j]
    L[A_SAVED_PEAK, j] = L[A_PEAK, j]
    L[A_SAVED_CONTACT_TIME, j] = L[A_CONTACT_TIME, j]
    L[A_R_MAX, j] = 0.0
    L[A_CONTACTS, j] = 0.0
    L[A_IMPACTS, j] = 0.0
    L[A_FIRST, j] = -1.0
    L[A_PEAK, j] = 0.0
    L[A_CONTACT_TIME, j] = 0.0
    L[A_WHIRL_IN_CONTACT, j] = 0.0
    L[A_WINDOW_OPEN, j] = 1.0


@njit
def _adaptive_flush_segment(L, j, segments, segment_starts):
    """Lane ``j``'s state at ``A_T`` lies at or after its sub-window's end (or its member is
    finished): write the sub-window's accumulators, restart them, and move to the sub-window that
    holds ``A_T`` (one a single step jumped over keeps the wrapper's empty values)."""
    i = int(L[A_MEMBER, j])
    segment = int(L[A_SEG_INDEX, j])
    segments[S_CONTACT, segment, i] = L[A_SEG_CONTACT_TIME, j]
    segments[S_IMPACTS, segment, i] = L[A_SEG_IMPACTS, j]
    segments[S_FIRST_CONTACT, segment, i] = L[A_SEG_FIRST, j]
    segments[S_BACKWARD, segment, i] = L[A_SEG_BACKWARD_TIME, j]
    segments[S_FIRST_BACKWARD, segment, i] = L[A_SEG_FIRST_BACKWARD, j]
    L[A_SEG_CONTACT_TIME, j] = 0.0
    L[A_SEG_IMPACTS, j] = 0.0
    L[A_SEG_FIRST, j] = -1.0
    L[A_SEG_BACKWARD_TIME, j] = 0.0
    L[A_SEG_FIRST_BACKWARD, j] = -1.0
    _adaptive_enter_segment(L, j, segment_starts)


@njit
def _adaptive_enter_segment(L, j, segment_starts):
    """Set lane ``j``'s sub-window to the one that holds its time ``A_T`` and its end time."""
    segment = int(L[A_SEG_INDEX, j])
    n_segments = segment_starts.shape[0]
    while segment + 1 < n_segments and L[A_T, j] >= segment_starts[segment + 1]:
        segment += 1
    L[A_SEG_INDEX, j] = segment
    L[A_SEG_END, j] = segment_starts[segment + 1] if segment + 1 < n_segments else math.inf


@njit
def _adaptive_next_event(L, j, t_burn, t_end):
    """The next time lane ``j``'s step must end on: a phase switch, the window's start, T."""
    event = min(L[A_SWITCH, j], t_end)
    if L[A_WINDOW_OPEN, j] == 0.0:
        event = min(event, t_burn)
    L[A_EVENT, j] = event


@njit
def _adaptive_switch_phase(L, j, k, phase_h_sin_beta, phase_h_cos_beta, i):
    """Put phase ``k`` of member ``i`` in force in lane ``j`` and set the time of the next switch."""
    n_phases = phase_h_sin_beta.shape[0]
    h_sin = phase_h_sin_beta[k, i]
    h_cos = phase_h_cos_beta[k, i]
    L[A_H_SIN, j] = h_sin
    L[A_H_COS, j] = h_cos
    L[A_PHASE, j] = k
    # phase k holds on [k/f, (k + 1)/f) (eq. 36), the last one to the end; a following phase with
    # the same value is no switch (the force does not change, so no step needs to end there)
    last = k
    while last < n_phases - 1 and phase_h_sin_beta[last + 1, i] == h_sin and phase_h_cos_beta[last + 1, i] == h_cos:
        last += 1
    L[A_SWITCH, j] = (last + 1) / L[ROW_COLLISION_FREQUENCY, j] if last < n_phases - 1 else math.inf


@njit
def _adaptive_record(trajectories, slot, row, L, j, s):
    """Row ``row`` of a recorded member's trajectory at the fraction ``s`` of the step just taken:
    cubic Hermite interpolation of position (from x, v at both ends) and velocity (from v and
    the first and last stage accelerations), accurate to O(h^4) and O(h^3)."""
    h = L[A_H, j]
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = (s3 - 2.0 * s2 + s) * h
    h01 = 3.0 * s2 - 2.0 * s3
    h11 = (s3 - s2) * h
    trajectories[slot, row, 0] = h00 * L[A_OX, j] + h10 * L[A_OVX, j] + h01 * L[A_X, j] + h11 * L[A_VX, j]
    trajectories[slot, row, 1] = h00 * L[A_OY, j] + h10 * L[A_OVY, j] + h01 * L[A_Y, j] + h11 * L[A_VY, j]
    trajectories[slot, row, 2] = h00 * L[A_OVX, j] + h10 * L[A_AX0, j] + h01 * L[A_VX, j] + h11 * L[A_AX3, j]
    trajectories[slot, row, 3] = h00 * L[A_OVY, j] + h10 * L[A_AY0, j] + h01 * L[A_VY, j] + h11 * L[A_AY3, j]
    trajectories[slot, row, 4] = L[A_PHASE, j]


@njit
def _adaptive_load(L, j, i, member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta,
                   dt, max_step, t_burn, t_end, max_penetration, record_slot, trajectories,
                   segment_starts, retire_event):
    """Start member ``i`` in lane ``j`` at t = 0: parameters, state, phase 0, the accumulators,
    what it retires at, the state at t = 0 observed (and recorded)."""
    for row in range(N_PARAM_ROWS):
        L[row, j] = member_params[row, i]
    for row in range(N_PARAM_ROWS, N_ADAPTIVE_ROWS):
        L[row, j] = 0.0
    x = initial_state[0, i]; y = initial_state[1, i]
    vx = initial_state[2, i]; vy = initial_state[3, i]
    L[A_X, j] = x; L[A_Y, j] = y; L[A_VX, j] = vx; L[A_VY, j] = vy
    L[A_COS, j] = 1.0  # cos(Omega t) at t = 0
    L[A_ALIVE, j] = 1.0
    L[A_FIRST, j] = -1.0
    L[A_FAILURE, j] = -1.0
    L[A_RUN_START, j] = -1.0
    L[A_SUSTAINED, j] = -1.0
    L[A_SEG_FIRST, j] = -1.0
    L[A_SEG_FIRST_BACKWARD, j] = -1.0
    L[A_RETIRE_EVENT, j] = retire_event
    L[A_RETIRED, j] = -1.0
    _adaptive_enter_segment(L, j, segment_starts)  # A_T = 0 and A_SEG_INDEX = 0: the first one
    L[A_PREV_X, j] = x
    L[A_PREV_Y, j] = y
    L[A_MEMBER, j] = i
    _adaptive_switch_phase(L, j, np.int64(0), phase_h_sin_beta, phase_h_cos_beta, i)
    L[A_SR, j] = math.sqrt(x * x + y * y)
    L[A_SSPEED, j] = math.sqrt(vx * vx + vy * vy)
    if t_burn <= 0.0:
        _adaptive_open_window(L, j)
    _observe_once(L, j, t_end, max_penetration)
    if t_burn <= 0.0:
        L[A_SAVED_CROSSINGS, j] = L[A_CROSSINGS, j]
        L[A_THETA_START, j] = math.atan2(x, y)
    _adaptive_next_event(L, j, t_burn, t_end)
    slot = record_slot[i]
    if slot >= 0:
        trajectories[slot, 0, 0] = x
        trajectories[slot, 0, 1] = y
        trajectories[slot, 0, 2] = vx
        trajectories[slot, 0, 3] = vy
        trajectories[slot, 0, 4] = 0.0
        L[A_NEXT_RECORD, j] = 1.0
        L[A_RECORDED, j] = 1.0


@njit
def _adaptive_resume(L, j, i, resume_lanes, phase_h_sin_beta, phase_h_cos_beta, t_burn, t_end,
                     segment_starts):
    """Continue member ``i`` in lane ``j`` from its saved buffer: the next phase switch, the
    next event and the sub-window's end as the longer run sees them. A member that failed in the
    earlier run is finished at once (``A_DONE``)."""
    for row in range(N_ADAPTIVE_ROWS):
        L[row, j] = resume_lanes[row, i]
    L[A_MEMBER, j] = i
    if L[A_ALIVE, j] == 0.0 or L[A_RETIRED, j] >= 0.0:  # failed or retired: nothing more to run
        L[A_DONE, j] = 1.0
        return
    _adaptive_switch_phase(L, j, int(L[A_PHASE, j]), phase_h_sin_beta, phase_h_cos_beta, i)
    _adaptive_enter_segment(L, j, segment_starts)
    _adaptive_next_event(L, j, t_burn, t_end)


@njit
def _adaptive_save(L, j, end_lanes):
    """Keep lane ``j``'s buffer as its member's end state (once; none when ``end_lanes`` is empty)."""
    if end_lanes.shape[1] > 0 and L[A_END_SAVED, j] == 0.0:
        i = int(L[A_MEMBER, j])
        for row in range(N_ADAPTIVE_ROWS):
            end_lanes[row, i] = L[row, j]
        L[A_END_SAVED, j] = 1.0


@njit
def _adaptive_finish(L, j, quantities, t_burn, t_end, segments, segment_starts, end_lanes):
    """Write lane ``j``'s member into ``quantities`` (rows ``Q_*``), as the fixed kernel does, and
    its last sub-window into ``segments``; keep its buffer in ``end_lanes`` unless the step that
    reached ``t_end`` kept it already (a member that failed: its state at the failure)."""
    _adaptive_save(L, j, end_lanes)
    _adaptive_flush_segment(L, j, segments, segment_starts)
    i = int(L[A_MEMBER, j])
    if L[A_WINDOW_OPEN, j] == 0.0:  # failed before the window opened: the window saw nothing
        _adaptive_open_window(L, j)
        L[A_SAVED_CROSSINGS, j] = L[A_CROSSINGS, j]
        L[A_THETA_START, j] = math.atan2(L[A_X, j], L[A_Y, j])
    quantities[Q_R_MAX, i] = max(L[A_SAVED_R_MAX, j], L[A_R_MAX, j])
    quantities[Q_CONTACT_STATES, i] = L[A_SAVED_CONTACTS, j] + L[A_CONTACTS, j]
    quantities[Q_IMPACTS, i] = L[A_SAVED_IMPACTS, j] + L[A_IMPACTS, j]
    quantities[Q_FIRST_CONTACT, i] = L[A_SAVED_FIRST, j] if L[A_SAVED_FIRST, j] >= 0.0 else L[A_FIRST, j]
    quantities[Q_PEAK_FORCE, i] = _hertz_force(L, j, max(L[A_SAVED_PEAK, j], L[A_PEAK, j]))
    quantities[Q_X_MAX, i] = L[A_X_MAX, j]
    quantities[Q_Y_MAX, i] = L[A_Y_MAX, j]
    quantities[Q_V_MAX, i] = L[A_V_MAX, j]
    quantities[Q_R_MAX_WINDOW, i] = L[A_R_MAX, j]
    quantities[Q_CONTACT_STATES_WINDOW, i] = L[A_CONTACTS, j]
    quantities[Q_IMPACTS_WINDOW, i] = L[A_IMPACTS, j]
    quantities[Q_FIRST_CONTACT_WINDOW, i] = L[A_FIRST, j]
    quantities[Q_PEAK_FORCE_WINDOW, i] = _hertz_force(L, j, L[A_PEAK, j])
    theta_end = math.atan2(L[A_X, j], L[A_Y, j])
    crossings = L[A_CROSSINGS, j] - L[A_SAVED_CROSSINGS, j]
    quantities[Q_WHIRL_ANGLE, i] = theta_end - L[A_THETA_START, j] + 2.0 * math.pi * crossings
    quantities[Q_STATUS, i] = L[A_STATUS, j]
    quantities[Q_FAILURE_TIME, i] = L[A_FAILURE, j]
    healthy = L[A_ALIVE, j] > 0.0
    quantities[Q_FINAL_X, i] = L[A_X, j] if healthy else 0.0
    quantities[Q_FINAL_Y, i] = L[A_Y, j] if healthy else 0.0
    quantities[Q_FINAL_VX, i] = L[A_VX, j] if healthy else 0.0
    quantities[Q_FINAL_VY, i] = L[A_VY, j] if healthy else 0.0
    quantities[Q_CONTACT_TIME, i] = L[A_SAVED_CONTACT_TIME, j] + L[A_CONTACT_TIME, j]
    quantities[Q_CONTACT_TIME_WINDOW, i] = L[A_CONTACT_TIME, j]
    quantities[Q_STEPS, i] = L[A_STEPS, j]
    quantities[Q_FINE_STEPS, i] = L[A_FINE_STEPS, j]
    quantities[Q_REJECTED_STEPS, i] = L[A_REJECTED, j]
    quantities[Q_WHIRL_IN_CONTACT, i] = L[A_WHIRL_IN_CONTACT, j]
    quantities[Q_SUSTAINED_BACKWARD, i] = L[A_SUSTAINED, j]
    quantities[Q_RETIRED_TIME, i] = L[A_RETIRED, j]


@njit(error_model="numpy")
def _integrate(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta, dt, max_step,
               t_end, t_burn, max_penetration, record_interval, record_slot, quantities,
               trajectories, segment_starts, segments, resume_lanes, end_lanes, retire_event, series):
    """:func:`integrate_ensemble_adaptive`; ``series`` as for the fixed kernel's ``_integrate``."""
    n_members = member_params.shape[1]
    n_records = trajectories.shape[1]
    W = BLOCK_WIDTH
    L = np.zeros((N_ADAPTIVE_ROWS, W))
    resuming = resume_lanes.shape[1] > 0
    saving = end_lanes.shape[1] > 0
    # the next member to start; np.int64(0), not 0: numba would type a bare constant as a literal
    # and compile the helpers that receive it twice (once for the literal, once for int64)
    queued = np.int64(0)
    active = 0
    for j in range(W):
        L[A_DONE, j] = 1.0
        L[A_MEMBER, j] = -1.0
    # fill the lanes; a member that fails at t = 0 is finished at once
    for j in range(W):
        while queued < n_members and L[A_MEMBER, j] < 0.0:
            if resuming:
                _adaptive_resume(L, j, queued, resume_lanes, phase_h_sin_beta, phase_h_cos_beta,
                                 t_burn, t_end, segment_starts)
            else:
                _adaptive_load(L, j, queued, member_params, initial_state, phase_h_sin_beta,
                               phase_h_cos_beta, dt, max_step, t_burn, t_end, max_penetration,
                               record_slot, trajectories, segment_starts, retire_event)
            queued += 1
            if L[A_DONE, j] > 0.0:
                _adaptive_finish(L, j, quantities, t_burn, t_end, segments, segment_starts, end_lanes)
                L[A_MEMBER, j] = -1.0
            else:
                active += 1
    touching = 0
    for j in range(W):
        c_0 = L[ROW_COLLAR_CLEARANCE, j]
        touching += 1 if L[A_SR, j] * L[A_SR, j] > c_0 * c_0 * (1.0 - CONTACT_TEST_MARGIN) else 0

    while active > 0:
        # ---- each lane chooses its step from its own state ----
        saves = 0
        for j in range(W):
            r = L[A_SR, j]
            speed = L[A_SSPEED, j]
            # the longest step whose reach stays clear of the wall and of the stabilizer
            # clearance s_0; dt where that is shorter, or after a rejection. The reach 2 |v| h
            # + NEAR_WALL_MARGIN bounds both; for the wall alone also 2 |v_r| h + (|v|^2 / r + A)
            # h^2 (a member moving along the wall has little radial speed), and the longer step
            # of the two counts (not for s_0: the paper law's stiffness grows without bound there)
            wall_gap = L[ROW_COLLAR_CLEARANCE, j] - r
            s0_clear = abs(r - L[ROW_STABILIZER_CLEARANCE, j]) - NEAR_WALL_MARGIN
            h_speed = (min(wall_gap - NEAR_WALL_MARGIN, s0_clear)) / (2.0 * speed)  # x / 0 = inf: at rest
            inverse_r = 1.0 / max(r, 1e-300)
            radial = abs(L[A_X, j] * L[A_VX, j] + L[A_Y, j] * L[A_VY, j]) * inverse_r
            curvature = speed * speed * inverse_r + REACH_ACCELERATION
            # the positive root of curvature h^2 + 2 radial h = wall_gap; <= 0 (or NaN, which
            # max() drops as its second argument) on or beyond the wall, where h_speed < 0 decides
            h_radial = wall_gap / (radial + math.sqrt(max(radial * radial + curvature * wall_gap, 0.0)))
            h_radial = min(h_radial, s0_clear / (2.0 * speed))
            h = min(max(h_speed, h_radial), max_step)
            fine = (not (h > dt)) | (L[A_FORCE_FINE, j] > 0.0)  # NaN (0 / 0 at rest on s_0): dt
            h = dt if fine else h
            t = L[A_T, j]
            remaining = L[A_EVENT, j] - t
            # a step ends on the event when it would reach it, or pass it by less than EVENT_SLACK
            # of a step (rather than leave a sliver of a step after it)
            event_step = remaining <= h * (1.0 + EVENT_SLACK)
            h = remaining if event_step else h
            idle = L[A_DONE, j] > 0.0
            # the first attempt of the first step that the horizon shortens: the end state to keep
            # (a retry after a rejection has A_FORCE_FINE set; a later step is too late)
            save = (event_step & (not idle) & (L[A_EVENT, j] == t_end) & (L[A_FORCE_FINE, j] == 0.0)
                    & (L[A_END_SAVED, j] == 0.0))
            L[A_SAVE_NOW, j] = 1.0 if save else 0.0
            saves += 1 if save else 0
            h = 0.0 if idle else h
            L[A_H, j] = h
            L[A_HALF, j] = 0.5 * h
            L[A_SIXTH, j] = h * (1.0 / 6.0)
            L[A_T_NEXT, j] = L[A_EVENT, j] if event_step else t + h
            L[A_EVENT_STEP, j] = 1.0 if event_step else 0.0
            L[A_LONG, j] = 0.0 if fine | idle else 1.0
            # cos/sin(Omega h / 2) by their Taylor series: Omega h / 2 <= MAX_HALF_ANGLE, where
            # the first omitted terms are below 1e-16
            a = L[ROW_OMEGA, j] * (0.5 * h)
            a2 = a * a
            L[A_ROT_C, j] = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 * (
                1.0 / 40320.0 - a2 * (1.0 / 3628800.0 - a2 * (1.0 / 479001600.0))))))
            L[A_ROT_S, j] = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 * (
                1.0 / 362880.0 - a2 * (1.0 / 39916800.0 - a2 * (1.0 / 6227020800.0)))))))
            # the step's start: kept for a rejection and for the dense output
            L[A_OX, j] = L[A_X, j]; L[A_OY, j] = L[A_Y, j]
            L[A_OVX, j] = L[A_VX, j]; L[A_OVY, j] = L[A_VY, j]
            L[A_START_SIDE, j] = 1.0 if r > L[ROW_STABILIZER_CLEARANCE, j] else 0.0
            L[A_BAD, j] = 0.0
            L[A_SX, j] = L[A_X, j]; L[A_SY, j] = L[A_Y, j]
            L[A_SVX, j] = L[A_VX, j]; L[A_SVY, j] = L[A_VY, j]
            L[A_SUM_X, j] = 0.0; L[A_SUM_Y, j] = 0.0; L[A_SUM_VX, j] = 0.0; L[A_SUM_VY, j] = 0.0
        if saving and saves > 0:  # the buffer as the step starts (its scratch rows are rewritten
            for j in range(W):  # before they are read when a continued run takes this step)
                if L[A_SAVE_NOW, j] > 0.0:
                    _adaptive_save(L, j, end_lanes)
        # ---- forcing phase sin/cos(Omega t) at t + h/2 and t + h by rotation ----
        for j in range(W):
            sin_mid = L[A_SIN, j] * L[A_ROT_C, j] + L[A_COS, j] * L[A_ROT_S, j]
            cos_mid = L[A_COS, j] * L[A_ROT_C, j] - L[A_SIN, j] * L[A_ROT_S, j]
            L[A_SIN_MID, j] = sin_mid
            L[A_COS_MID, j] = cos_mid
            L[A_SIN_END, j] = sin_mid * L[A_ROT_C, j] + cos_mid * L[A_ROT_S, j]
            L[A_COS_END, j] = cos_mid * L[A_ROT_C, j] - sin_mid * L[A_ROT_S, j]
            L[A_SIN_STAGE, j] = L[A_SIN, j]; L[A_COS_STAGE, j] = L[A_COS, j]
        # ---- RK4: stages at t, t + h/2, t + h/2, t + h ----
        # (one call site, ``last`` decided at run time: see the fixed kernel's time loop)
        for index in range(4):
            if index == 1:
                for j in range(W):
                    L[A_SIN_STAGE, j] = L[A_SIN_MID, j]; L[A_COS_STAGE, j] = L[A_COS_MID, j]
            elif index == 3:
                for j in range(W):
                    L[A_SIN_STAGE, j] = L[A_SIN_END, j]; L[A_COS_STAGE, j] = L[A_COS_END, j]
            touching = _run_adaptive_stage(L, index, index == 3, series, touching > 0)
        # ---- accept, or reject a long step that met the wall or s_0 ----
        rejected = 0
        for j in range(W):
            rejected += 1 if L[A_BAD, j] > 0.0 else 0
        if rejected > 0:
            for j in range(W):
                if L[A_BAD, j] > 0.0:
                    L[A_X, j] = L[A_OX, j]; L[A_Y, j] = L[A_OY, j]
                    L[A_VX, j] = L[A_OVX, j]; L[A_VY, j] = L[A_OVY, j]
                    x = L[A_X, j]; y = L[A_Y, j]
                    L[A_SR, j] = math.sqrt(x * x + y * y)
                    L[A_SSPEED, j] = math.sqrt(L[A_VX, j] * L[A_VX, j] + L[A_VY, j] * L[A_VY, j])
                    L[A_FORCE_FINE, j] = 1.0
                    L[A_REJECTED, j] += 1.0
            touching = 0
            for j in range(W):
                c_0 = L[ROW_COLLAR_CLEARANCE, j]
                touching += 1 if L[A_SR, j] * L[A_SR, j] > c_0 * c_0 * (1.0 - CONTACT_TEST_MARGIN) else 0
        # ---- the accepted steps: time, contact time, forcing phase ----
        events = 0
        crossed = 0  # lanes whose new state opens a new sub-window
        for j in range(W):
            accepted = (L[A_BAD, j] == 0.0) & (L[A_DONE, j] == 0.0)
            h = L[A_H, j] if accepted else 0.0
            in_contact = L[A_IN_CONTACT, j] > 0.0  # the step's start state (left-point rule)
            L[A_CONTACT_TIME, j] += h if in_contact else 0.0
            L[A_SEG_CONTACT_TIME, j] += h if in_contact else 0.0  # the start's sub-window
            L[A_SEG_BACKWARD_TIME, j] += h if L[A_IN_SUSTAINED, j] > 0.0 else 0.0
            ox = L[A_OX, j]; oy = L[A_OY, j]
            start_rate = (oy * L[A_OVX, j] - ox * L[A_OVY, j]) / (ox * ox + oy * oy) if in_contact else 0.0
            L[A_WHIRL_IN_CONTACT, j] += h * start_rate
            L[A_STEPS, j] += 1.0 if accepted else 0.0
            L[A_FINE_STEPS, j] += 1.0 if accepted & (L[A_LONG, j] == 0.0) else 0.0
            L[A_FORCE_FINE, j] = 0.0 if accepted else L[A_FORCE_FINE, j]
            L[A_T_START, j] = L[A_T, j]
            L[A_T, j] = L[A_T_NEXT, j] if accepted else L[A_T, j]
            crossed += 1 if accepted & (L[A_T, j] >= L[A_SEG_END, j]) else 0
            L[A_STEP_COUNT, j] += 1.0 if accepted else 0.0
            L[A_SIN, j] = L[A_SIN_END, j] if accepted else L[A_SIN, j]
            L[A_COS, j] = L[A_COS_END, j] if accepted else L[A_COS, j]
            event = accepted & ((L[A_EVENT_STEP, j] > 0.0) | (L[A_STEP_COUNT, j] >= RESYNC_STEPS)
                                | (L[A_RECORDED, j] > 0.0))
            L[A_EVENT_STEP, j] = 1.0 if event else 0.0
            events += 1 if event else 0
        if events > 0:  # before the observation: exact forcing phase, the window opens
            for j in range(W):
                if L[A_EVENT_STEP, j] > 0.0:
                    t = L[A_T, j]
                    if L[A_STEP_COUNT, j] >= RESYNC_STEPS or t == L[A_EVENT, j]:
                        # exact sin/cos(Omega t) every RESYNC_STEPS steps and on every event
                        L[A_SIN, j] = math.sin(L[ROW_OMEGA, j] * t)
                        L[A_COS, j] = math.cos(L[ROW_OMEGA, j] * t)
                        L[A_STEP_COUNT, j] = 0.0
                    if t >= t_burn and L[A_WINDOW_OPEN, j] == 0.0:
                        _adaptive_open_window(L, j)
                        L[A_OPENED, j] = 1.0
        if crossed > 0:  # before the observation: the new state belongs to the next sub-window
            for j in range(W):
                if (L[A_BAD, j] == 0.0) & (L[A_DONE, j] == 0.0) & (L[A_T, j] >= L[A_SEG_END, j]):
                    _adaptive_flush_segment(L, j, segments, segment_starts)
        # ---- observe the new states (a failing member is done) ----
        finished = 0
        for j in range(W):
            finished += _adaptive_observe(L, j, t_end, max_penetration)
        if events == 0 and finished == 0:
            continue
        # ---- after the observation: whirl angle start, records, phase switch, finish ----
        for j in range(W):
            if L[A_MEMBER, j] < 0.0 or L[A_BAD, j] > 0.0:
                continue
            t = L[A_T, j]
            done = (L[A_DONE, j] > 0.0) | (t >= t_end)
            if L[A_EVENT_STEP, j] == 0.0 and not done:
                continue
            i = int(L[A_MEMBER, j])
            if L[A_OPENED, j] > 0.0:  # the window's first state was just observed
                L[A_SAVED_CROSSINGS, j] = L[A_CROSSINGS, j]
                L[A_THETA_START, j] = math.atan2(L[A_X, j], L[A_Y, j])
                L[A_OPENED, j] = 0.0
            if L[A_RECORDED, j] > 0.0:
                slot = record_slot[i]
                m = int(L[A_NEXT_RECORD, j])
                t_start = L[A_T_START, j]
                h = t - t_start
                # the rows whose times fall in (t_start, t] (a relative 1e-12 of slack so that
                # a row on the step's end is taken now, not after the next step)
                while m < n_records and m * record_interval <= t + 1e-12 * max(t, 1.0):
                    s = (m * record_interval - t_start) / h
                    _adaptive_record(trajectories, slot, m, L, j, min(max(s, 0.0), 1.0))
                    m += 1
                L[A_NEXT_RECORD, j] = m
            if t == L[A_SWITCH, j]:  # the phase that starts at this switch time
                k = int(round(t * L[ROW_COLLISION_FREQUENCY, j]))
                _adaptive_switch_phase(L, j, max(k, int(L[A_PHASE, j]) + 1), phase_h_sin_beta,
                                       phase_h_cos_beta, i)
            if done:
                L[A_DONE, j] = 1.0
                _adaptive_finish(L, j, quantities, t_burn, t_end, segments, segment_starts, end_lanes)
                L[A_MEMBER, j] = -1.0
                active -= 1
                while queued < n_members and L[A_MEMBER, j] < 0.0:
                    if resuming:
                        _adaptive_resume(L, j, queued, resume_lanes, phase_h_sin_beta,
                                         phase_h_cos_beta, t_burn, t_end, segment_starts)
                    else:
                        _adaptive_load(L, j, queued, member_params, initial_state, phase_h_sin_beta,
                                       phase_h_cos_beta, dt, max_step, t_burn, t_end,
                                       max_penetration, record_slot, trajectories, segment_starts, retire_event)
                    queued += 1
                    if L[A_DONE, j] > 0.0:
                        _adaptive_finish(L, j, quantities, t_burn, t_end, segments, segment_starts,
                                         end_lanes)
                        L[A_MEMBER, j] = -1.0
                    else:
                        active += 1
                if L[A_MEMBER, j] < 0.0:  # nothing left to start: an idle lane at rest
                    for row in range(A_X, A_VY + 1):
                        L[row, j] = 0.0
                    L[A_SR, j] = 0.0
                    L[A_SSPEED, j] = 0.0
                touching = W  # a new member may start on the wall
            else:
                _adaptive_next_event(L, j, t_burn, t_end)


@njit(cache=True, nogil=True, error_model="numpy")
def integrate_ensemble_adaptive(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta,
                                dt, max_step, t_end, t_burn, max_penetration, record_interval,
                                record_slot, quantities, trajectories, segment_starts, segments,
                                resume_lanes, end_lanes, retire_event):
    """Advance every member from t = 0 (or from its saved state) to ``t_end`` with classical RK4
    on its own clock.

    Parameters
    ----------
    member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta : as for
        :func:`integrate_ensemble` (any number of members; no padding needed).
    dt : fine step near the wall, s.  max_step : long step off the wall, s (>= dt).
    t_end : horizon T, s.  t_burn : start of the analysis window, s.
    max_penetration : penetration beyond c_0 (m) that marks a member as failed.
    record_interval : time between recorded trajectory rows, s.
    record_slot : (n,) int64, row of ``trajectories`` for recorded members, -1 for the others.
    quantities : (N_QUANTITY_ROWS, n) float64 output, rows ``Q_*`` (contact times in
        ``Q_CONTACT_TIME*``, step counts in ``Q_*STEPS``).
    trajectories : (n_recorded, n_records, N_RECORD_COLUMNS) float64 output, row m at
        t = m * record_interval (rows after a failure are left as they are).
    segment_starts : (K,) float64, the start time of each sub-window, s: 0 first, increasing.
    segments : (N_SEGMENT_ROWS, K, n) float64 output, rows ``S_*`` per sub-window (the wrapper
        fills it with the values of an empty sub-window first).
    resume_lanes : (N_ADAPTIVE_ROWS, n) float64, an earlier run's ``end_lanes`` to continue from,
        or an (N_ADAPTIVE_ROWS, 0) array for a run from t = 0. A continued run needs the earlier
        run's trajectory rows and sub-windows in ``trajectories`` and ``segments``, and
        ``segment_starts`` that begin with the earlier run's and hold no new start before its
        horizon.
    end_lanes : (N_ADAPTIVE_ROWS, n) float64 output (or (N_ADAPTIVE_ROWS, 0) to skip), each
        member's buffer at the start of the first step whose length the horizon ``t_end``
        decided: up to there the single longer run takes the same steps, so a continuation from
        it repeats that run's arithmetic exactly. A member that failed keeps its failing state.
    retire_event : int, RETIRE_* (:mod:`.layout`): the onset at which every member stops, once the
        analysis window is open (its time in ``Q_RETIRED_TIME``); RETIRE_NEVER runs all to T.
    """
    _integrate(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta, dt, max_step,
               t_end, t_burn, max_penetration, record_interval, record_slot, quantities,
               trajectories, segment_starts, segments, resume_lanes, end_lanes, retire_event, False)


@njit(cache=True, nogil=True, error_model="numpy")
def integrate_ensemble_adaptive_series(member_params, initial_state, phase_h_sin_beta,
                                       phase_h_cos_beta, dt, max_step, t_end, t_burn,
                                       max_penetration, record_interval, record_slot, quantities,
                                       trajectories, segment_starts, segments, resume_lanes,
                                       end_lanes, retire_event):
    """:func:`integrate_ensemble_adaptive` for an ensemble whose every member has sin^2(beta) <=
    ``SERIES_MAX_SIN2`` (see :func:`pipeline.model.kernel.fixed.integrate_ensemble_series`)."""
    _integrate(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta, dt, max_step,
               t_end, t_burn, max_penetration, record_interval, record_slot, quantities,
               trajectories, segment_starts, segments, resume_lanes, end_lanes, retire_event, True)
