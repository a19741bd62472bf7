"""The ensemble RK4 kernel: all numba code of the project, float64 arrays and scalars only.

It advances a whole ensemble of realizations of the Cartesian form of eqs. (34)-(35)
(docs/model.md section 3), each member with its own parameters and its own phase-angle sequence, and
accumulates the per-realization quantities of docs/model.md section 7 on the fly, so memory does not
grow with the number of steps. Readable wrappers live in :mod:`pipeline.model.solver`.

This module is long because all numba code lives in one place, as in ROSS: the row layout of
the lane buffer, the force evaluation, the observation of a state and the time loop must be
read (and changed) together, since LLVM vectorizes only what it sees as one piece.

Layout, chosen for speed (issue 3; ``bha bench`` measures it): members are processed in blocks
of ``BLOCK_WIDTH`` lanes, one block after the other (the kernels are serial; the solver runs one
per thread on its own members). Inside a block the time loop is
outermost and every inner loop runs over the block's lanes with struct-of-arrays state, so LLVM
vectorizes across members. What makes that possible, and what it costs to keep:

- ``error_model="numpy"``: no Python ZeroDivisionError checks, whose branches stop vectorization
  (divisors here are positive by construction);
- all per-lane arrays are rows of one buffer, so LLVM sees every access as one base plus a
  constant offset and needs no runtime alias checks (with separate arrays it gives up);
- branch-free force evaluation: restoring and contact terms are computed for every lane and
  selected by masks; blocks are full, so there is no scalar remainder loop;
- the step is bound by square roots and divisions, so it does as few as the physics allows:
  ``r cos(alpha) = sqrt(r^2 - (h sin beta)^2)`` (eq. 19) instead of ``cos(alpha)`` and a second
  projection, one division per evaluation, the mass folded into the force constants, and the
  state's ``r`` and speed computed once per step for both the observation of the state and
  the first RK4 stage; one set of accumulators serves both the whole run and the analysis
  window (saved and reset at the window's start);
- no transcendental functions in the step: the eccentric forcing's ``sin/cos(Omega t)`` advance
  by a rotation recurrence, resynchronized exactly every ``RESYNC_STEPS`` steps, and the whirl
  angle is accumulated by counting crossings of the branch cut of ``atan2`` instead of calling
  it every step.

No ``fastmath``: every lane does the same IEEE operations in the same order (no contraction into
FMAs, which would differ between machines), so a member's result does not depend on its lane,
its block, the ensemble size, the thread count or the worker it runs on.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange  # prange: a plain range in these serial (non-parallel) kernels

# ---- rows of the member-parameter array ``member_params`` (shape (N_PARAM_ROWS, n_members)) ----
# Forces enter per unit modal mass m, so that no step multiplies by 1/m.
ROW_STIFFNESS = 0  # K_b / m, 1/s^2 (eq. 12)
ROW_PAPER_GAP = 1  # s_0 for the paper's k = K_b r/(r - s_0) = K_b (1 + s_0/(r - s_0)) (eq. 13), 0 for k = K_b
ROW_GYROSCOPIC = 2  # G / m, 1/s (eq. 29)
ROW_ECCENTRIC_FORCE = 3  # F_e / m, m/s^2
ROW_DAMPING = 4  # c_f / m, 1/m (eqs. 26-27)
ROW_STABILIZER_CLEARANCE = 5  # s_0, m
ROW_COLLAR_CLEARANCE = 6  # c_0, m
ROW_SURFACE_SPEED = 7  # R_o Omega, m/s: the collar surface speed in eq. (23)
ROW_HERTZ = 8  # k_h / m, 1/(s^2 m^0.5) (eq. 22)
ROW_FRICTION = 9  # mu_h (eq. 23)
ROW_OMEGA = 10  # Omega, rad/s
ROW_COLLISION_FREQUENCY = 11  # f, Hz (eq. 36)
ROW_MASS = 12  # m, kg: only to report the contact force in N
ROW_SIN2_BETA = 13  # sin^2(beta): decides whether the series for cos(alpha) is exact
N_PARAM_ROWS = 14

# ---- rows of the output array ``quantities`` (shape (N_QUANTITY_ROWS, n_members)) ----
# "States" are the N + 1 states at t = 0, dt, ..., N dt; the analysis window holds the states at
# and after step n_burn.
Q_R_MAX = 0  # max r over all states, m
Q_X_MAX = 1  # max |x|, m
Q_Y_MAX = 2  # max |y|, m
Q_V_MAX = 3  # max lateral speed, m/s
Q_CONTACT_STATES = 4  # number of states with r > c_0
Q_IMPACTS = 5  # onsets of r > c_0 (a state in contact after one that is not)
Q_FIRST_CONTACT = 6  # time of the first state with r > c_0, s (-1: none)
Q_PEAK_FORCE = 7  # max Hertz normal force, N
Q_R_MAX_WINDOW = 8  # the same five over the analysis window
Q_CONTACT_STATES_WINDOW = 9
Q_IMPACTS_WINDOW = 10
Q_FIRST_CONTACT_WINDOW = 11
Q_PEAK_FORCE_WINDOW = 12
Q_WHIRL_ANGLE = 13  # unwrapped change of theta over the analysis window, rad
Q_STATUS = 14  # STATUS_*
Q_FAILURE_TIME = 15  # time of the state at which the member failed, s (-1: never)
Q_FINAL_X = 16  # final state (m, m/s); zero for failed members
Q_FINAL_Y = 17
Q_FINAL_VX = 18
Q_FINAL_VY = 19
N_QUANTITY_ROWS = 20

# ---- rows of the output array ``segments`` (shape (N_SEGMENT_ROWS, n_sub_windows, n_members)) ----
# The run [0, T] is cut into sub-windows; a state belongs to the sub-window that holds its time
# (the state at T to the last one). They let the analysis test whether the contact and whirl
# statistics are stationary and measure rates after any sub-window boundary (issue 22).
S_CONTACT = 0  # states with r > c_0 (fixed kernel), or time on the wall, s (adaptive, left-point rule)
S_IMPACTS = 1  # onsets of r > c_0
S_FIRST_CONTACT = 2  # time of the first state with r > c_0 in the sub-window, s (-1: none)
S_BACKWARD = 3  # states (fixed) or time (adaptive, s) in sustained backward whirl
S_FIRST_BACKWARD = 4  # time of the first state in sustained backward whirl in the sub-window, s (-1: none)
N_SEGMENT_ROWS = 5

STATUS_OK = 0
STATUS_NON_FINITE = 1
STATUS_PENETRATION = 2

# Trajectory record columns: x, y, vx, vy (SI) and the index k of the phase angle in force.
N_RECORD_COLUMNS = 5

#: Lanes per block. A multiple of every vector width (4 for AVX2, 8 for AVX-512) so blocks run
#: entirely in the vectorized loop body; 32 keeps the block's working set (~20 kB) in L1.
BLOCK_WIDTH = 32

#: Steps between exact evaluations of sin/cos(Omega t). The rotation recurrence loses about one
#: rounding error per step, so 1024 steps keep the forcing phase within ~1e-13 rad of exact.
RESYNC_STEPS = 1024

#: Largest sin^2(beta) for which sqrt(1 - u) = 1 - u/2 - u^2/8 - u^3/16 is exact in double
#: precision for all u <= sin^2(beta): the first omitted term, 5 u^4 / 128, stays below 2^-53 for
#: u < 2.3e-4. 2e-4 is beta <= 0.81 degrees; the paper's 0.5 degrees gives u <= 7.6e-5.
SERIES_MAX_SIN2 = 2e-4

#: Added to ``n dt f`` before flooring to the phase index: a step that starts exactly at k/f must
#: get phase k even when ``n * dt * f`` rounds to just below k. It moves a switch by 1e-9/f s.
PHASE_INDEX_GUARD = 1e-9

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

#: A run of consecutive states whirling backward (d theta / dt < 0, on or off the wall) that has
#: touched the wall counts as *sustained backward whirl* once it has lasted this long, s. A
#: backward-whirling collar bounces along the wall (at 50-55 rpm in air: 4-80 % of the time in
#: contact, the whirl rate negative at every state for tens of seconds), while a forward-whirling
#: one off the wall has backward-rate spells of at most 0.5 s (45 rpm, 3 members x 40 s). 2 s is
#: four times that and four backward revolutions at the paper's 13 rad/s.
SUSTAINED_BACKWARD_WHIRL = 2.0

#: A stage state counts as possibly touching the wall when r^2 > c_0^2 (1 - CONTACT_TEST_MARGIN):
#: the margin absorbs the rounding of r^2 and c_0^2 (~1e-16 each), so a stage that skips the
#: contact terms never skips a nonzero force.
CONTACT_TEST_MARGIN = 1e-12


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


@njit(inline="always")
def _phase_index(n, dt, frequency, n_phases):
    """Index of the phase in force during step n: phase k holds on [k/f, (k+1)/f) (eq. 36)."""
    return min(int(n * dt * frequency + PHASE_INDEX_GUARD), n_phases - 1)


@njit(inline="always")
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


@njit(inline="always")
def _hertz_force(L, j, penetration):
    """Hertz normal force k_h delta^1.5 (eq. 22) in N, for the largest penetration delta."""
    return L[ROW_HERTZ, j] * L[ROW_MASS, j] * penetration * math.sqrt(penetration)


@njit(inline="always")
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


@njit(inline="always")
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


@njit(inline="always")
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
    ``X + dt/6 (k1 + 2 k2 + 2 k3 + k4)``. ``last``, ``series`` and ``contact`` are literals.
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
        if last:
            nx = L[L_X, j] + sixth * (L[L_SUM_X, j] + vx)
            ny = L[L_Y, j] + sixth * (L[L_SUM_Y, j] + vy)
            nvx = L[L_VX, j] + sixth * (L[L_SUM_VX, j] + ax)
            nvy = L[L_VY, j] + sixth * (L[L_SUM_VY, j] + ay)
            L[L_X, j] = nx; L[L_Y, j] = ny; L[L_VX, j] = nvx; L[L_VY, j] = nvy
        else:
            L[L_SUM_X, j] += weight * vx; L[L_SUM_Y, j] += weight * vy
            L[L_SUM_VX, j] += weight * ax; L[L_SUM_VY, j] += weight * ay
            nx = L[L_X, j] + step * vx
            ny = L[L_Y, j] + step * vy
            nvx = L[L_VX, j] + step * ax
            nvy = L[L_VY, j] + step * ay
        L[L_SX, j] = nx; L[L_SY, j] = ny; L[L_SVX, j] = nvx; L[L_SVY, j] = nvy
        r2 = nx * nx + ny * ny
        L[L_SR, j] = math.sqrt(r2)
        L[L_SSPEED, j] = math.sqrt(nvx * nvx + nvy * nvy)
        c_0 = L[ROW_COLLAR_CLEARANCE, j]
        touching += 1 if r2 > c_0 * c_0 * (1.0 - CONTACT_TEST_MARGIN) else 0
    return touching


@njit(inline="always", error_model="numpy")
def _run_stage(L, step, weight, sixth, last, series, contact):
    """:func:`_stage` with ``series`` and ``contact`` turned into literals (block-uniform)."""
    if series:
        if contact:
            return _stage(L, step, weight, sixth, last, True, True)
        return _stage(L, step, weight, sixth, last, True, False)
    if contact:
        return _stage(L, step, weight, sixth, last, False, True)
    return _stage(L, step, weight, sixth, last, False, False)


@njit(inline="always")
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
    n_members = member_params.shape[1]
    n_segments = segment_starts.shape[0]
    n_phases = phase_h_sin_beta.shape[0]
    W = BLOCK_WIDTH
    sixth = dt / 6.0
    for block in prange(n_members // W):
        lo = block * W
        L = np.zeros((N_LANE_ROWS, W))
        recording = False
        series = True
        for j in range(W):
            series = series and member_params[ROW_SIN2_BETA, lo + j] <= SERIES_MAX_SIN2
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
            # ---- RK4: stages 1-3 (t, t + dt/2, t + dt/2), then stage 4 (t + dt) and the update ----
            for stage in range(3):
                if stage == 1:
                    for j in range(W):
                        L[L_SIN_STAGE, j] = L[L_SIN_MID, j]; L[L_COS_STAGE, j] = L[L_COS_MID, j]
                step = dt if stage == 2 else 0.5 * dt
                weight = 1.0 if stage == 0 else 2.0
                touching = _run_stage(L, step, weight, sixth, False, series, touching > 0)
            for j in range(W):
                L[L_SIN_STAGE, j] = L[L_SIN_END, j]; L[L_COS_STAGE, j] = L[L_COS_END, j]
                L[L_SIN, j] = L[L_SIN_END, j]; L[L_COS, j] = L[L_COS_END, j]
            touching = _run_stage(L, dt, 1.0, sixth, True, series, touching > 0)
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


@njit(inline="always")
def _record(trajectories, record_slot, lo, row, L):
    for j in range(L.shape[1]):
        slot = record_slot[lo + j]
        if slot >= 0:
            trajectories[slot, row, 0] = L[L_X, j]
            trajectories[slot, row, 1] = L[L_Y, j]
            trajectories[slot, row, 2] = L[L_VX, j]
            trajectories[slot, row, 3] = L[L_VY, j]
            trajectories[slot, row, 4] = L[L_PHASE, j]


#: The kernels are serial and release the GIL: :func:`pipeline.model.solver.simulate_ensemble`
#: runs one per thread on its own group of members (numba's ``parallel=True`` build ran at half
#: the speed per core of the serial one on this project's machines, so threads did not scale).
integrate_ensemble_serial = integrate_ensemble


# =============================================================================================
# Adaptive stepping (issue 13): classical RK4, each member on its own clock with its own step
# =============================================================================================
# Off the wall the motion has time scales of 0.4-1.3 s (docs/model.md section 4.1), which RK4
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

# extra rows of the output ``quantities`` written by the adaptive kernel only (zeros otherwise)
Q_CONTACT_TIME = 20  # time with r > c_0 over [0, T], s (left-point rule: a step counts when it starts in contact)
Q_CONTACT_TIME_WINDOW = 21  # the same over the analysis window
Q_STEPS = 22  # accepted steps
Q_FINE_STEPS = 23  # accepted steps of length dt or shorter than a long step for another reason than an event
Q_REJECTED_STEPS = 24  # long steps redone with dt
# rows written by both kernels
Q_WHIRL_IN_CONTACT = 25  # whirl rate summed over the window in contact: per state (fixed, rad/s), times h (adaptive, rad)
Q_SUSTAINED_BACKWARD = 26  # start of the first sustained backward-whirl run (SUSTAINED_BACKWARD_WHIRL), s (-1: none)
N_QUANTITY_ROWS = 27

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
N_ADAPTIVE_ROWS = _A + 96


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
        if index == 0:
            L[A_AX0, j] = ax; L[A_AY0, j] = ay
        if last:
            L[A_AX3, j] = ax; L[A_AY3, j] = ay
            sixth = L[A_SIXTH, j]
            nx = L[A_X, j] + sixth * (L[A_SUM_X, j] + vx)
            ny = L[A_Y, j] + sixth * (L[A_SUM_Y, j] + vy)
            nvx = L[A_VX, j] + sixth * (L[A_SUM_VX, j] + ax)
            nvy = L[A_VY, j] + sixth * (L[A_SUM_VY, j] + ay)
            L[A_X, j] = nx; L[A_Y, j] = ny; L[A_VX, j] = nvx; L[A_VY, j] = nvy
        else:
            weight = 1.0 if index == 0 else 2.0
            L[A_SUM_X, j] += weight * vx; L[A_SUM_Y, j] += weight * vy
            L[A_SUM_VX, j] += weight * ax; L[A_SUM_VY, j] += weight * ay
            step = L[A_H, j] if index == 2 else L[A_HALF, j]
            nx = L[A_X, j] + step * vx
            ny = L[A_Y, j] + step * vy
            nvx = L[A_VX, j] + step * ax
            nvy = L[A_VY, j] + step * ay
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
    """:func:`_adaptive_stage` with ``last``, ``series`` and ``contact`` as literals."""
    if last:
        if series:
            if contact:
                return _adaptive_stage(L, index, True, True, True)
            return _adaptive_stage(L, index, True, True, False)
        if contact:
            return _adaptive_stage(L, index, True, False, True)
        return _adaptive_stage(L, index, True, False, False)
    if series:
        if contact:
            return _adaptive_stage(L, index, False, True, True)
        return _adaptive_stage(L, index, False, True, False)
    if contact:
        return _adaptive_stage(L, index, False, False, True)
    return _adaptive_stage(L, index, False, False, False)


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
    return 1 if fails | (active & (t >= t_end)) else 0


@njit(inline="always")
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


@njit(inline="always")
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


@njit(inline="always")
def _adaptive_enter_segment(L, j, segment_starts):
    """Set lane ``j``'s sub-window to the one that holds its time ``A_T`` and its end time."""
    segment = int(L[A_SEG_INDEX, j])
    n_segments = segment_starts.shape[0]
    while segment + 1 < n_segments and L[A_T, j] >= segment_starts[segment + 1]:
        segment += 1
    L[A_SEG_INDEX, j] = segment
    L[A_SEG_END, j] = segment_starts[segment + 1] if segment + 1 < n_segments else math.inf


@njit(inline="always")
def _adaptive_next_event(L, j, t_burn, t_end):
    """The next time lane ``j``'s step must end on: a phase switch, the window's start, T."""
    event = min(L[A_SWITCH, j], t_end)
    if L[A_WINDOW_OPEN, j] == 0.0:
        event = min(event, t_burn)
    L[A_EVENT, j] = event


@njit(inline="always")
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


@njit(inline="always")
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


@njit(inline="always")
def _adaptive_load(L, j, i, member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta,
                   dt, max_step, t_burn, t_end, max_penetration, record_slot, trajectories,
                   segment_starts):
    """Start member ``i`` in lane ``j`` at t = 0: parameters, state, phase 0, the accumulators,
    the state at t = 0 observed (and recorded)."""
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
    _adaptive_enter_segment(L, j, segment_starts)  # A_T = 0 and A_SEG_INDEX = 0: the first one
    L[A_PREV_X, j] = x
    L[A_PREV_Y, j] = y
    L[A_MEMBER, j] = i
    _adaptive_switch_phase(L, j, 0, phase_h_sin_beta, phase_h_cos_beta, i)
    L[A_SR, j] = math.sqrt(x * x + y * y)
    L[A_SSPEED, j] = math.sqrt(vx * vx + vy * vy)
    if t_burn <= 0.0:
        _adaptive_open_window(L, j)
    _adaptive_observe(L, j, t_end, max_penetration)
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


@njit(inline="always")
def _adaptive_resume(L, j, i, resume_lanes, phase_h_sin_beta, phase_h_cos_beta, t_burn, t_end,
                     segment_starts):
    """Continue member ``i`` in lane ``j`` from its saved buffer: the next phase switch, the
    next event and the sub-window's end as the longer run sees them. A member that failed in the
    earlier run is finished at once (``A_DONE``)."""
    for row in range(N_ADAPTIVE_ROWS):
        L[row, j] = resume_lanes[row, i]
    L[A_MEMBER, j] = i
    if L[A_ALIVE, j] == 0.0:
        L[A_DONE, j] = 1.0
        return
    _adaptive_switch_phase(L, j, int(L[A_PHASE, j]), phase_h_sin_beta, phase_h_cos_beta, i)
    _adaptive_enter_segment(L, j, segment_starts)
    _adaptive_next_event(L, j, t_burn, t_end)


@njit(inline="always")
def _adaptive_save(L, j, end_lanes):
    """Keep lane ``j``'s buffer as its member's end state (once; none when ``end_lanes`` is empty)."""
    if end_lanes.shape[1] > 0 and L[A_END_SAVED, j] == 0.0:
        i = int(L[A_MEMBER, j])
        for row in range(N_ADAPTIVE_ROWS):
            end_lanes[row, i] = L[row, j]
        L[A_END_SAVED, j] = 1.0


@njit(inline="always")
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


@njit(cache=True, nogil=True, error_model="numpy")
def integrate_ensemble_adaptive(member_params, initial_state, phase_h_sin_beta, phase_h_cos_beta,
                                dt, max_step, t_end, t_burn, max_penetration, record_interval,
                                record_slot, quantities, trajectories, segment_starts, segments,
                                resume_lanes, end_lanes):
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
    """
    n_members = member_params.shape[1]
    n_records = trajectories.shape[1]
    W = BLOCK_WIDTH
    L = np.zeros((N_ADAPTIVE_ROWS, W))
    series = True
    for i in range(n_members):
        series = series and member_params[ROW_SIN2_BETA, i] <= SERIES_MAX_SIN2
    resuming = resume_lanes.shape[1] > 0
    saving = end_lanes.shape[1] > 0
    queued = 0  # next member to start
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
                               record_slot, trajectories, segment_starts)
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
        touching = _run_adaptive_stage(L, 0, False, series, touching > 0)
        for j in range(W):
            L[A_SIN_STAGE, j] = L[A_SIN_MID, j]; L[A_COS_STAGE, j] = L[A_COS_MID, j]
        touching = _run_adaptive_stage(L, 1, False, series, touching > 0)
        touching = _run_adaptive_stage(L, 2, False, series, touching > 0)
        for j in range(W):
            L[A_SIN_STAGE, j] = L[A_SIN_END, j]; L[A_COS_STAGE, j] = L[A_COS_END, j]
        touching = _run_adaptive_stage(L, 3, True, series, touching > 0)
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
                                       max_penetration, record_slot, trajectories, segment_starts)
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
