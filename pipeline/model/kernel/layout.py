"""The kernels' array layouts and the constants both kernels share: rows of the member
parameters, of the output quantities and sub-windows, member statuses, the block width.

Plain Python integers and floats: numba reads them as compile-time constants.
"""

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
# rows written by the adaptive kernel only (zeros from the fixed one)
Q_CONTACT_TIME = 20  # time with r > c_0 over [0, T], s (left-point rule: a step counts when it starts in contact)
Q_CONTACT_TIME_WINDOW = 21  # the same over the analysis window
Q_STEPS = 22  # accepted steps
Q_FINE_STEPS = 23  # accepted steps of length dt or shorter than a long step for another reason than an event
Q_REJECTED_STEPS = 24  # long steps redone with dt
# rows written by both kernels
Q_WHIRL_IN_CONTACT = 25  # whirl rate summed over the window in contact: per state (fixed, rad/s), times h (adaptive, rad)
Q_SUSTAINED_BACKWARD = 26  # start of the first sustained backward-whirl run (SUSTAINED_BACKWARD_WHIRL), s (-1: none)
Q_RETIRED_TIME = 27  # adaptive: time the member retired at its onset (RETIRE_*), s (-1: it ran to T or failed)
N_QUANTITY_ROWS = 28

# ---- what a member may retire at (the adaptive kernel's ``retire_event``) ----
# A member asked only for its first onsets stops at the first one after the analysis window opens
# (t >= t_burn): its onset times, its time at risk and the window's "contacted" are then complete,
# and nothing after the onset is integrated. Sustained backward whirl needs a run that touched the
# wall, so its onset comes after the first contact: retiring at it keeps both onsets.
RETIRE_NEVER = 0
RETIRE_CONTACT = 1  # at the first state in contact (r > c_0) in the window
RETIRE_BACKWARD_WHIRL = 2  # at the first state of sustained backward whirl in the window

# ---- rows of the output array ``segments`` (shape (N_SEGMENT_ROWS, n_sub_windows, n_members)) ----
# The run [0, T] is cut into sub-windows; a state belongs to the sub-window that holds its time
# (the state at T to the last one). They let the analysis test whether the contact and whirl
# statistics are stationary and measure rates after any sub-window boundary.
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
