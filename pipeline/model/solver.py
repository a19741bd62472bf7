"""Readable wrappers around the kernel: run settings, ensemble in, tables out.

This module is long because the settings, the packing of the kernel's input arrays and the
unpacking of its outputs must agree row for row (rows ``kernel.ROW_*``, ``Q_*``, ``S_*``), and
they are read and changed together.

:func:`simulate_ensemble` takes validated parameters (one :class:`BhaParams` per member, or one
for all), the members' phase-angle sequences and a :class:`RunSettings`, packs them into the
kernel's float64 arrays, runs :func:`pipeline.model.kernel.integrate_ensemble` and returns an
:class:`EnsembleResult`: a DataFrame of the per-realization quantities of docs/model.md section 7 and
the decimated trajectories of the members asked for. With ``keep_state=True`` the result also
holds a :class:`~pipeline.model.continuation.ContinuationState`, from which
:func:`~pipeline.model.continuation.continue_ensemble` raises the horizon without starting over.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Iterator, Sequence

import numba
import numpy as np
import pandas as pd

from . import kernel as K
from .params import DEFAULT_MAX_STEP, STEPPING_SCHEMES, BhaParams

#: The kernel's status codes and their words. The physics floor defines them; the vocabulary's
#: ``Status`` names the same words for every floor above (a test keeps the two equal), so that a
#: change of a label elsewhere never touches the simulation.
STATUS_NAMES = {K.STATUS_OK: "ok", K.STATUS_NON_FINITE: "non_finite", K.STATUS_PENETRATION: "penetration"}

#: Most sub-windows of a run: two digits in the column names ``swNN_*``, and more than a few
#: dozen leave too few events in each for the stationarity tests to mean anything.
MAX_SUB_WINDOWS = 99

#: The per-sub-window columns of a result table, ``swNN_<name>`` for sub-window NN (docs/model.md
#: section 7): shares of the sub-window's time, counts, and first-event times (NaN: none).
SUB_WINDOW_COLUMNS = ("contact_share", "impacts", "first_contact_time", "backward_whirl_share",
                      "first_backward_whirl_time")


def sub_window_column(k: int, name: str) -> str:
    """The result column of quantity ``name`` (one of :data:`SUB_WINDOW_COLUMNS`) in sub-window k."""
    return f"sw{k:02d}_{name}"


#: What a member may retire at, and the kernel's code for it (:mod:`pipeline.model.kernel.layout`).
RETIRE_EVENTS = {"never": K.RETIRE_NEVER, "contact": K.RETIRE_CONTACT, "backward_whirl": K.RETIRE_BACKWARD_WHIRL}

#: The float columns a retired member cannot give (they would need the run after its onset): NaN
#: for it. Its counts (``impact_count*``, ``swNN_impacts``) and flags cover [0, retired_time] only;
#: its sub-windows after the one that holds retired_time are empty (not observed).
INCOMPLETE_WHEN_RETIRED = ("r_max", "x_max", "y_max", "v_max", "contact_time_fraction", "peak_contact_force",
                           "r_max_after_burn_in", "contact_time_fraction_after_burn_in",
                           "peak_contact_force_after_burn_in", "mean_whirl_speed", "contact_whirl_speed")

#: Default burn-in (docs/model.md section 7): from rest at the centre the first beats of the free
#: vibration reach nearly twice the steady orbit; measured, none touch the wall after 20 s.
DEFAULT_BURN_IN = 20.0


def resolved_burn_in(t_end: float, burn_in: float | None) -> float:
    """The analysis window's start, s: ``burn_in``, or for None (``auto``) min(DEFAULT_BURN_IN, t_end / 2)."""
    return min(DEFAULT_BURN_IN, t_end / 2) if burn_in is None else float(burn_in)


@dataclass(frozen=True)
class RunSettings:
    """How one ensemble is integrated and summarized (lifetime: one run).

    Parameters
    ----------
    t_end : horizon T, s.
    dt : RK4 step, s.
    burn_in : start of the analysis window [t_burn, T], s; ``None`` means
        ``min(DEFAULT_BURN_IN, t_end / 2)`` (:func:`resolved_burn_in`). Contact quantities are
        reported over [0, T] and over the window; the mean whirl speed over the window only.
    max_penetration : penetration beyond the wall, m, that marks a member as failed. 2 mm is
        the Hertz penetration of a head-on impact at 5.7 m/s (``delta = (5 m v^2 /
        (4 k_h))^(2/5)`` with m = 3014 kg, k_h = 6.78e11), several times any lateral speed the
        model produces: deeper means the integration, not the collar, has gone wrong.
    record_every : decimation of recorded trajectories, steps.
    rolling_tolerance : relative distance of the mean whirl speed from -Omega R_o / c_0 within
        which a member in contact counts as rolling.
    rolling_contact_fraction : share of the analysis window a rolling member spends on the wall.
    stepping : ``"fixed"`` or ``"adaptive"`` (:data:`STEPPING_SCHEMES`); with ``adaptive``, ``dt``
        is the step near the wall and ``max_step`` the step off it.
    max_step : longest adaptive step, s (at least ``dt``).
    retire_at : ``"never"``, or the onset at which every member stops once the analysis window is
        open (:data:`RETIRE_EVENTS`, adaptive stepping only): ``"contact"`` (the first state on the
        wall at or after the burn-in) or ``"backward_whirl"`` (the first state of sustained
        backward whirl there, which comes after a contact). A retired member's onsets, its time
        at risk and its window's ``contacted_after_burn_in`` are those of a full run, bit for
        bit; what would need the rest of the run is missing (:data:`INCOMPLETE_WHEN_RETIRED`).
    sub_windows : number K of equal sub-windows of [0, T] over which the kernel also counts
        contacts, impacts and sustained backward whirl (:attr:`sub_window_bounds`; the analysis
        tests stationarity on them and measures rates after any of their boundaries).
    reported_sub_windows : the sub-window columns of the result table (None: ``sub_windows``):
        a study whose rate members run to longer horizons than others keeps one set of columns
        for all; the sub-windows after T hold what a sub-window nobody observed holds (shares and
        first times NaN, no impacts), as those after a retired member's onset do.
    """

    t_end: float
    dt: float
    burn_in: float | None = None
    max_penetration: float = 2e-3
    record_every: int = 10
    rolling_tolerance: float = 0.05
    rolling_contact_fraction: float = 0.9
    stepping: str = "fixed"
    max_step: float = DEFAULT_MAX_STEP
    sub_windows: int = 1
    retire_at: str = "never"
    reported_sub_windows: int | None = None

    def __post_init__(self) -> None:
        if self.stepping not in STEPPING_SCHEMES:
            raise ValueError(f"stepping must be one of {', '.join(STEPPING_SCHEMES)}, got {self.stepping!r}")
        if self.retire_at not in RETIRE_EVENTS:
            raise ValueError(f"retire_at must be one of {', '.join(RETIRE_EVENTS)}, got {self.retire_at!r}")
        if self.retire_at != "never" and self.stepping != "adaptive":
            raise ValueError(f"retire_at = {self.retire_at!r} needs adaptive stepping: the fixed kernel runs "
                             "every member of a block to T")
        for name in ("t_end", "dt", "max_penetration", "rolling_tolerance", "rolling_contact_fraction", "max_step"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if self.dt > self.t_end:
            raise ValueError(f"dt = {self.dt} s is longer than t_end = {self.t_end} s")
        if self.burn_in is not None and not (0 <= self.burn_in < self.t_end):
            raise ValueError(f"burn_in must lie in [0, t_end), got {self.burn_in!r} with t_end = {self.t_end}")
        if int(self.record_every) != self.record_every or self.record_every < 1:
            raise ValueError(f"record_every must be a positive integer, got {self.record_every!r}")
        if self.stepping == "adaptive" and self.max_step < self.dt:
            raise ValueError(f"max_step = {self.max_step} s is shorter than dt = {self.dt} s")
        if (isinstance(self.sub_windows, bool) or int(self.sub_windows) != self.sub_windows
                or not 1 <= self.sub_windows <= min(MAX_SUB_WINDOWS, self.n_steps)):
            raise ValueError(f"sub_windows must be an integer in 1..{min(MAX_SUB_WINDOWS, self.n_steps)}, "
                             f"got {self.sub_windows!r}")
        reported = self.reported_sub_windows
        if reported is not None and (isinstance(reported, bool) or int(reported) != reported
                                     or not self.sub_windows <= reported <= MAX_SUB_WINDOWS):
            raise ValueError(f"reported_sub_windows must be an integer in {self.sub_windows}..{MAX_SUB_WINDOWS}, "
                             f"got {reported!r}")

    @property
    def adaptive(self) -> bool:
        return self.stepping == "adaptive"

    @property
    def record_interval(self) -> float:
        """Time between recorded trajectory rows, s."""
        return self.record_every * self.dt

    @property
    def n_records(self) -> int:
        """Rows of a recorded trajectory (t = 0 included)."""
        return self.n_steps // int(self.record_every) + 1

    @property
    def n_steps(self) -> int:
        return int(round(self.t_end / self.dt))

    @property
    def burn_in_time(self) -> float:
        return resolved_burn_in(self.t_end, self.burn_in)

    @property
    def n_burn(self) -> int:
        return int(round(self.burn_in_time / self.dt))

    @property
    def sub_window_start_steps(self) -> np.ndarray:
        """(K,) int64: the first state (step index) of each sub-window of the fixed kernel."""
        k = np.arange(int(self.sub_windows), dtype=np.int64)
        return (k * self.n_steps) // int(self.sub_windows)

    @property
    def sub_window_bounds(self) -> np.ndarray:
        """(K + 1,) float64: the sub-windows' bounds in s, 0 first and T last. Fixed stepping puts
        them on the nearest earlier step (a state belongs to the sub-window that holds its time)."""
        K = int(self.sub_windows)
        if self.adaptive:
            return np.arange(K + 1, dtype=np.float64) * (self.t_end / K)
        return np.append(self.sub_window_start_steps * self.dt, self.n_steps * self.dt)


@dataclass
class EnsembleResult:
    """Output of :func:`simulate_ensemble`.

    ``quantities``: one row per member (docs/model.md section 7 names, SI). ``trajectories``:
    ``{member index: DataFrame}`` with columns t, x, y, vx, vy, r, theta, whirl_speed, phi.
    ``final_state``: (n, 4) array x, y, vx, vy at T (zeros for failed members).
    """

    quantities: pd.DataFrame
    trajectories: dict[int, pd.DataFrame] = field(default_factory=dict)
    final_state: np.ndarray | None = None
    #: per member: accepted steps, fine steps (dt near the wall), rejected long steps; for fixed
    #: stepping every step is a fine one
    steps: pd.DataFrame | None = None
    #: what :func:`pipeline.model.continuation.continue_ensemble` needs to raise the horizon
    #: (``keep_state=True`` only)
    state: ContinuationState | None = None


@dataclass(frozen=True)
class ContinuationState:
    """Everything a run leaves for its continuation (lifetime: between one run and the next).

    ``lanes`` is each member's whole kernel buffer (state, time, phase index, every accumulator;
    rows ``kernel.L_*`` or ``kernel.A_*``) where the run stopped depending on its horizon: at
    step N before the final state is observed (fixed stepping), or at the start of the first step
    that the horizon shortened (adaptive). ``segments`` and ``trajectories`` are the kernel's raw
    outputs, which the continued run extends. The other fields identify the run, so that a
    continuation with other members, phases or settings is refused.
    """

    settings: RunSettings
    members: tuple[BhaParams, ...]
    member_params: np.ndarray  # (N_PARAM_ROWS, padded)
    phase_h_sin: np.ndarray  # (n_phases, padded)
    phase_h_cos: np.ndarray
    record: tuple[int, ...]
    lanes: np.ndarray  # (N_LANE_ROWS or N_ADAPTIVE_ROWS, padded)
    segments: np.ndarray  # (N_SEGMENT_ROWS, K, padded)
    trajectories: np.ndarray  # (n_recorded, n_records, N_RECORD_COLUMNS)

    @property
    def t_end(self) -> float:
        return self.settings.t_end


def member_param_column(params: BhaParams) -> np.ndarray:
    """One member's column of the kernel's ``member_params`` array (rows ``kernel.ROW_*``)."""
    d = params.derived
    column = np.empty(K.N_PARAM_ROWS)
    column[K.ROW_STIFFNESS] = d.bending_stiffness / d.mass
    column[K.ROW_PAPER_GAP] = d.stabilizer_clearance if params.model_restoring_law == "paper" else 0.0
    column[K.ROW_GYROSCOPIC] = d.gyroscopic / d.mass
    column[K.ROW_ECCENTRIC_FORCE] = d.eccentric_force / d.mass
    column[K.ROW_DAMPING] = d.damping / d.mass
    column[K.ROW_STABILIZER_CLEARANCE] = d.stabilizer_clearance
    column[K.ROW_COLLAR_CLEARANCE] = d.collar_clearance
    column[K.ROW_SURFACE_SPEED] = d.outer_radius * d.omega
    column[K.ROW_HERTZ] = params.contact_hertz_coefficient / d.mass
    column[K.ROW_FRICTION] = params.contact_friction_coefficient
    column[K.ROW_OMEGA] = d.omega
    column[K.ROW_COLLISION_FREQUENCY] = params.excitation_collision_frequency
    column[K.ROW_MASS] = d.mass
    column[K.ROW_SIN2_BETA] = math.sin(d.friction_angle) ** 2
    return column


@contextmanager
def numba_threads(threads: int | None) -> Iterator[int]:
    """Run the kernel on ``threads`` threads (``None``: all numba has)."""
    previous = numba.get_num_threads()
    wanted = numba.config.NUMBA_NUM_THREADS if threads is None else int(threads)
    if not 1 <= wanted <= numba.config.NUMBA_NUM_THREADS:
        raise ValueError(f"threads must be in 1..{numba.config.NUMBA_NUM_THREADS}, got {threads}")
    numba.set_num_threads(wanted)
    try:
        yield wanted
    finally:
        numba.set_num_threads(previous)


def simulate_ensemble(
    params: BhaParams | Sequence[BhaParams],
    phases: Sequence[np.ndarray],
    settings: RunSettings,
    record: Sequence[int] = (),
    initial_state: np.ndarray | None = None,
    threads: int | None = None,
    keep_state: bool = False,
) -> EnsembleResult:
    """Integrate an ensemble and summarize each member.

    Parameters
    ----------
    params : one :class:`BhaParams` for all members or one per member.
    phases : per member, phase angles phi_k (rad); phi_k holds on [k/f, (k+1)/f) and the last
        value holds to the end (so a one-value sequence is a fixed phase).
    settings : horizon, step and summary options.
    record : member indices whose decimated trajectory to return.
    initial_state : (n, 4) x, y, vx, vy; default each member's ``initial.*`` keys.
    threads : numba threads (default all); 1 runs the serial build of the same kernel, which
        is safe to call from several threads at once.
    keep_state : also return the :class:`~pipeline.model.continuation.ContinuationState` that
        :func:`~pipeline.model.continuation.continue_ensemble` continues from (``result.state``).
    """
    n = len(phases)
    if n == 0:
        raise ValueError("an ensemble needs at least one member")
    members = [params] * n if isinstance(params, BhaParams) else list(params)
    if len(members) != n:
        raise ValueError(f"{len(members)} parameter sets for {n} phase sequences")
    if settings.adaptive:
        fastest = max(p.derived.omega for p in members)
        if fastest * settings.max_step / 2 > K.MAX_HALF_ANGLE:
            raise ValueError(f"max_step = {settings.max_step:g} s is too long for Omega = {fastest:.4g} rad/s: "
                             f"at most {2 * K.MAX_HALF_ANGLE / fastest:.3g} s")
    record = sorted(set(int(i) for i in record))
    if any(not 0 <= i < n for i in record):
        raise ValueError(f"record indices must lie in 0..{n - 1}")

    width = K.BLOCK_WIDTH
    padded = -(-n // width) * width  # pad to whole blocks with copies of the last member
    source = np.minimum(np.arange(padded), n - 1)

    columns = [member_param_column(p) for p in members]
    member_params = np.ascontiguousarray(np.stack(columns, axis=1)[:, source])

    if initial_state is None:
        initial = np.array([p.initial_state for p in members], dtype=np.float64)
    else:
        initial = np.asarray(initial_state, dtype=np.float64).reshape(n, 4)
    initial = np.ascontiguousarray(initial[source].T)

    h_sin, h_cos = _phase_arrays(members, phases, source)
    return _integrate(members, phases, settings, record, member_params, initial, h_sin, h_cos, threads,
                      keep_state, resume=None)


def _phase_arrays(members: Sequence[BhaParams], phases: Sequence[np.ndarray], source: np.ndarray):
    """The kernel's ``h_k sin(beta)``, ``h_k cos(beta)`` arrays (n_phases, padded) (eqs. 17-19)."""
    n = len(phases)
    n_phases = max(len(phi) for phi in phases)
    h_sin = np.empty((n_phases, n))
    h_cos = np.empty((n_phases, n))
    for i, (p, phi) in enumerate(zip(members, phases)):
        phi = np.asarray(phi, dtype=np.float64)
        held = np.concatenate([phi, np.full(n_phases - len(phi), phi[-1])])
        h = p.derived.stabilizer_clearance * (1.0 + np.cos(held)) / 2.0  # eqs. (17)-(19)
        h_sin[:, i] = h * math.sin(p.derived.friction_angle)
        h_cos[:, i] = h * math.cos(p.derived.friction_angle)
    return np.ascontiguousarray(h_sin[:, source]), np.ascontiguousarray(h_cos[:, source])


def _integrate(members, phases, settings: RunSettings, record, member_params, initial, h_sin, h_cos,
               threads, keep_state: bool, resume=None) -> EnsembleResult:
    """Run the kernel on packed arrays (from t = 0, or from ``resume``) and build the result."""
    n = len(members)
    padded = member_params.shape[1]
    every = int(settings.record_every)
    record_slot = np.full(padded, -1, dtype=np.int64)
    record_slot[record] = np.arange(len(record))
    trajectories = np.zeros((len(record), settings.n_records, K.N_RECORD_COLUMNS))
    quantities = np.zeros((K.N_QUANTITY_ROWS, padded))
    segments = np.zeros((K.N_SEGMENT_ROWS, int(settings.sub_windows), padded))
    segments[[K.S_FIRST_CONTACT, K.S_FIRST_BACKWARD]] = -1.0  # an empty sub-window: no first event
    lane_rows = K.N_ADAPTIVE_ROWS if settings.adaptive else K.N_LANE_ROWS
    if resume is not None:  # the earlier run's sub-windows and trajectory rows, extended here
        k_old = resume.segments.shape[1]
        segments[:, :k_old] = resume.segments
        trajectories[:, :resume.trajectories.shape[1]] = resume.trajectories
        resume_lanes = resume.lanes
        start_step = resume.settings.n_steps
        initial = np.zeros((4, padded))
    else:
        resume_lanes = np.zeros((lane_rows, 0))
        start_step = 0
    end_lanes = np.zeros((lane_rows, padded if keep_state else 0))
    _run_kernel(settings, threads, member_params, initial, h_sin, h_cos, record_slot, quantities, trajectories,
                segments, start_step, resume_lanes, end_lanes)

    state = None
    if keep_state:
        state = ContinuationState(settings=settings, members=tuple(members), member_params=member_params,
                                  phase_h_sin=h_sin, phase_h_cos=h_cos, record=tuple(record), lanes=end_lanes,
                                  segments=segments.copy(), trajectories=trajectories.copy())
    quantities = quantities[:, :n]
    summary = summarize(quantities, members, settings)
    retired_time = summary["retired_time"].to_numpy()
    table = pd.concat([summary, summarize_sub_windows(segments[:, :, :n], settings,
                                                      retired_time if np.isfinite(retired_time).any() else None)],
                      axis=1)
    final = quantities[[K.Q_FINAL_X, K.Q_FINAL_Y, K.Q_FINAL_VX, K.Q_FINAL_VY]].T.copy()
    traj = {}
    for slot, i in enumerate(record):
        rows = trajectories[slot]
        failed_at = quantities[K.Q_FAILURE_TIME, i]
        retired_at = quantities[K.Q_RETIRED_TIME, i] if settings.adaptive else -1.0
        failed_at = retired_at if retired_at >= 0.0 else failed_at  # a retired one: none after its onset
        if failed_at >= 0.0:  # a failed member is frozen: no rows after its failing state
            if settings.adaptive:
                rows = rows[: int(math.floor(failed_at / settings.record_interval * (1 + 1e-12))) + 1]
            else:
                rows = rows[: int(round(failed_at / settings.dt)) // every + 1]
        traj[i] = trajectory_frame(rows, phases[i], settings.record_interval)
    if settings.adaptive:
        steps = pd.DataFrame({"steps": quantities[K.Q_STEPS], "fine_steps": quantities[K.Q_FINE_STEPS],
                              "rejected_steps": quantities[K.Q_REJECTED_STEPS]}).astype(np.int64)
    else:
        steps = pd.DataFrame({"steps": np.full(n, settings.n_steps), "fine_steps": np.full(n, settings.n_steps),
                              "rejected_steps": np.zeros(n, dtype=np.int64)})
    return EnsembleResult(quantities=table, trajectories=traj, final_state=final, steps=steps, state=state)


def _run_kernel(settings: RunSettings, threads: int | None, member_params, initial, h_sin, h_cos,
                record_slot, quantities, trajectories, segments, start_step=0, resume_lanes=None,
                end_lanes=None) -> None:
    """Run the kernel of ``settings.stepping`` on ``threads`` threads (default all cores).

    The members are cut into one contiguous group of whole blocks per thread and each group runs
    the serial kernel (which releases the GIL) in its own thread: the members' arithmetic does
    not depend on the group, so the bits are those of one thread. Numba's own thread pool
    (``parallel=True``) is not used: its build runs slower per core than the serial one, which
    left nothing to gain from a second thread (docs/performance.md).
    """
    lane_rows = K.N_ADAPTIVE_ROWS if settings.adaptive else K.N_LANE_ROWS
    resume_lanes = np.zeros((lane_rows, 0)) if resume_lanes is None else resume_lanes
    end_lanes = np.zeros((lane_rows, 0)) if end_lanes is None else end_lanes
    available = numba.config.NUMBA_NUM_THREADS
    wanted = available if threads is None else int(threads)
    if not 1 <= wanted <= available:
        raise ValueError(f"threads must be in 1..{available}, got {threads}")
    width = K.BLOCK_WIDTH
    blocks = member_params.shape[1] // width
    groups = max(1, min(wanted, blocks))
    # the series of r cos(alpha) when every member allows it: the same bits either way
    kernel = K.entry_point(settings.adaptive, bool(np.all(member_params[K.ROW_SIN2_BETA] <= K.SERIES_MAX_SIN2)))
    bounds = [width * (blocks * g // groups) for g in range(groups + 1)]

    def run(g: int) -> None:
        lo, hi = bounds[g], bounds[g + 1]
        local_slot = record_slot[lo:hi]
        recorded = np.flatnonzero(local_slot >= 0)
        slots = local_slot[recorded]
        part_slot = np.full(hi - lo, -1, dtype=np.int64)
        part_slot[recorded] = np.arange(len(recorded))
        part_trajectories = trajectories[slots]  # a copy: zeros, or the rows of the run continued
        part_quantities = np.zeros((quantities.shape[0], hi - lo))
        part_segments = np.ascontiguousarray(segments[:, :, lo:hi])
        part_resume = np.ascontiguousarray(resume_lanes[:, lo:hi]) if resume_lanes.shape[1] else resume_lanes
        part_end = np.zeros((end_lanes.shape[0], hi - lo if end_lanes.shape[1] else 0))
        arrays = (np.ascontiguousarray(member_params[:, lo:hi]), np.ascontiguousarray(initial[:, lo:hi]),
                  np.ascontiguousarray(h_sin[:, lo:hi]), np.ascontiguousarray(h_cos[:, lo:hi]))
        if settings.adaptive:
            kernel(*arrays, float(settings.dt), float(settings.max_step), float(settings.t_end),
                   float(settings.burn_in_time), float(settings.max_penetration), float(settings.record_interval),
                   part_slot, part_quantities, part_trajectories, np.ascontiguousarray(settings.sub_window_bounds[:-1]),
                   part_segments, part_resume, part_end, np.int64(RETIRE_EVENTS[settings.retire_at]))
        else:
            kernel(*arrays, float(settings.dt), settings.n_steps, settings.n_burn, float(settings.max_penetration),
                   int(settings.record_every), part_slot, part_quantities, part_trajectories,
                   settings.sub_window_start_steps, part_segments, int(start_step), part_resume, part_end)
        quantities[:, lo:hi] = part_quantities
        segments[:, :, lo:hi] = part_segments
        if end_lanes.shape[1]:
            end_lanes[:, lo:hi] = part_end
        trajectories[slots] = part_trajectories

    if groups == 1:
        run(0)
    else:
        with ThreadPoolExecutor(groups) as pool:
            list(pool.map(run, range(groups)))


def summarize(quantities: np.ndarray, members: Sequence[BhaParams], settings: RunSettings) -> pd.DataFrame:
    """Turn the kernel's raw accumulators into the per-realization quantities of docs/model.md section 7."""
    q = quantities
    n_steps, n_burn = settings.n_steps, settings.n_burn
    if settings.adaptive:  # exact window [t_burn, T]; contact shares weighted by time
        window = settings.t_end - settings.burn_in_time
        # a sum of step lengths: capped at 1 against its rounding (1e-11 over 1e5 steps)
        fraction = np.minimum(q[K.Q_CONTACT_TIME] / settings.t_end, 1.0)
        fraction_after = np.minimum(q[K.Q_CONTACT_TIME_WINDOW] / window, 1.0)
    else:  # contact fractions count states: N + 1 in the run, N - n_burn + 1 in the window
        window = (n_steps - n_burn) * settings.dt
        fraction = q[K.Q_CONTACT_STATES] / (n_steps + 1)
        fraction_after = q[K.Q_CONTACT_STATES_WINDOW] / (n_steps - n_burn + 1)
    status_code = q[K.Q_STATUS].astype(int)
    failed = status_code != K.STATUS_OK
    first = np.where(q[K.Q_FIRST_CONTACT] >= 0, q[K.Q_FIRST_CONTACT], np.nan)
    first_after = np.where(q[K.Q_FIRST_CONTACT_WINDOW] >= 0, q[K.Q_FIRST_CONTACT_WINDOW], np.nan)
    mean_whirl = np.where(failed, np.nan, q[K.Q_WHIRL_ANGLE] / window)
    # the time average of the whirl rate over the window's time in contact (NaN without contact)
    in_contact = q[K.Q_CONTACT_TIME_WINDOW] if settings.adaptive else q[K.Q_CONTACT_STATES_WINDOW]
    with np.errstate(divide="ignore", invalid="ignore"):
        contact_whirl = np.where(failed | (in_contact <= 0), np.nan, q[K.Q_WHIRL_IN_CONTACT] / in_contact)
    sustained = np.where(q[K.Q_SUSTAINED_BACKWARD] >= 0, q[K.Q_SUSTAINED_BACKWARD], np.nan)
    rolling_speed = np.array([p.derived.rolling_whirl_speed for p in members])
    rolling = (
        (fraction_after >= settings.rolling_contact_fraction)
        & (np.abs(mean_whirl - rolling_speed) <= settings.rolling_tolerance * np.abs(rolling_speed))
    )
    table = pd.DataFrame(
        {
            "r_max": q[K.Q_R_MAX],
            "x_max": q[K.Q_X_MAX],
            "y_max": q[K.Q_Y_MAX],
            "v_max": q[K.Q_V_MAX],
            "contacted": q[K.Q_CONTACT_STATES] > 0,
            "contact_time_fraction": fraction,
            "impact_count": q[K.Q_IMPACTS].astype(np.int64),
            "first_contact_time": first,
            "peak_contact_force": q[K.Q_PEAK_FORCE],
            "r_max_after_burn_in": q[K.Q_R_MAX_WINDOW],
            "contacted_after_burn_in": q[K.Q_CONTACT_STATES_WINDOW] > 0,
            "contact_time_fraction_after_burn_in": fraction_after,
            "impact_count_after_burn_in": q[K.Q_IMPACTS_WINDOW].astype(np.int64),
            "first_contact_time_after_burn_in": first_after,
            "peak_contact_force_after_burn_in": q[K.Q_PEAK_FORCE_WINDOW],
            "mean_whirl_speed": mean_whirl,
            "backward_whirl": mean_whirl < 0,
            "rolling": rolling,
            "status": pd.Categorical([STATUS_NAMES[c] for c in status_code], categories=list(STATUS_NAMES.values())),
            "failure_time": np.where(q[K.Q_FAILURE_TIME] >= 0, q[K.Q_FAILURE_TIME], np.nan),
            "contact_whirl_speed": contact_whirl,
            "sustained_backward_whirl_time": sustained,
            "retired_time": (np.where(q[K.Q_RETIRED_TIME] >= 0, q[K.Q_RETIRED_TIME], np.nan) if settings.adaptive
                             else np.full(q.shape[1], np.nan)),
            "horizon": np.full(q.shape[1], float(settings.t_end)),
        }
    )
    retired = table["retired_time"].notna().to_numpy()
    if retired.any():  # missing, not guessed: the rest of the run was not integrated
        table.loc[retired, list(INCOMPLETE_WHEN_RETIRED)] = np.nan
        table.loc[retired, "backward_whirl"] = False
        table.loc[retired, "rolling"] = False
    return table


def summarize_sub_windows(segments: np.ndarray, settings: RunSettings,
                          retired_time: np.ndarray | None = None) -> pd.DataFrame:
    """The kernel's sub-window accumulators ``segments`` (N_SEGMENT_ROWS, K, n) as the columns
    ``swNN_*`` of :data:`SUB_WINDOW_COLUMNS`: time shares of each sub-window (fixed stepping:
    states over the sub-window's states, the state at T in the last; adaptive: time over its
    length), impact counts, and first-event times in s (NaN: none in that sub-window).
    ``retired_time`` (n,) s, NaN where a member was not retired: its shares of the sub-windows
    that end after it are NaN."""
    K_windows = int(settings.sub_windows)
    if settings.adaptive:
        length = np.diff(settings.sub_window_bounds)
    else:
        starts = settings.sub_window_start_steps
        length = np.diff(np.append(starts, settings.n_steps + 1)).astype(np.float64)  # states
    columns = {}
    # a retired member's shares of the sub-windows it did not see to their end: NaN
    complete = (np.ones((K_windows, segments.shape[2]), dtype=bool) if retired_time is None
                else ~(settings.sub_window_bounds[1:, None] > retired_time[None, :]))
    for k in range(K_windows):
        contact = np.minimum(segments[K.S_CONTACT, k] / length[k], 1.0)  # a sum of steps: rounding
        backward = np.minimum(segments[K.S_BACKWARD, k] / length[k], 1.0)
        contact = np.where(complete[k], contact, np.nan)
        backward = np.where(complete[k], backward, np.nan)
        first = segments[K.S_FIRST_CONTACT, k]
        first_backward = segments[K.S_FIRST_BACKWARD, k]
        columns[sub_window_column(k, "contact_share")] = contact
        columns[sub_window_column(k, "impacts")] = segments[K.S_IMPACTS, k].astype(np.int64)
        columns[sub_window_column(k, "first_contact_time")] = np.where(first >= 0, first, np.nan)
        columns[sub_window_column(k, "backward_whirl_share")] = backward
        columns[sub_window_column(k, "first_backward_whirl_time")] = np.where(first_backward >= 0, first_backward,
                                                                              np.nan)
    n = segments.shape[2]
    for k in range(K_windows, int(settings.reported_sub_windows or K_windows)):  # after T: not observed
        columns[sub_window_column(k, "contact_share")] = np.full(n, np.nan)
        columns[sub_window_column(k, "impacts")] = np.zeros(n, dtype=np.int64)
        columns[sub_window_column(k, "first_contact_time")] = np.full(n, np.nan)
        columns[sub_window_column(k, "backward_whirl_share")] = np.full(n, np.nan)
        columns[sub_window_column(k, "first_backward_whirl_time")] = np.full(n, np.nan)
    return pd.DataFrame(columns)


def trajectory_frame(record: np.ndarray, phases: np.ndarray, interval: float) -> pd.DataFrame:
    """A recorded trajectory as the table of ``bha trajectory``.

    ``theta`` is the unwrapped whirl angle (rad, continuous), ``whirl_speed`` is
    ``theta_dot = (vx y - vy x) / r^2`` (rad/s, docs/model.md section 1), ``phi`` the phase angle in
    force during the step that ends at ``t``.
    """
    x, y, vx, vy = record[:, 0], record[:, 1], record[:, 2], record[:, 3]
    r = np.hypot(x, y)
    with np.errstate(divide="ignore", invalid="ignore"):
        whirl_speed = np.where(r > 0, (vx * y - vy * x) / (r * r), 0.0)
    phase_index = record[:, 4].astype(np.int64)
    phases = np.asarray(phases, dtype=np.float64)
    return pd.DataFrame(
        {
            "t": np.arange(len(x)) * interval,
            "x": x,
            "y": y,
            "vx": vx,
            "vy": vy,
            "r": r,
            "theta": np.unwrap(np.arctan2(x, y)),
            "whirl_speed": whirl_speed,
            "phi": phases[np.minimum(phase_index, len(phases) - 1)],
        }
    )
