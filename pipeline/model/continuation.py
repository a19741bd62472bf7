"""Continuation: raise the horizon of a run without starting over.

A run made with ``simulate_ensemble(..., keep_state=True)`` returns a :class:`ContinuationState`:
each member's whole kernel buffer where the run stopped depending on its horizon, and the raw
sub-window and trajectory arrays. :func:`continue_ensemble` runs the members on from there to a
longer horizon. The continued run equals the single long run bit for bit, with fixed and with
adaptive stepping (tests/model/test_continuation.py): the kernels save the buffer before the horizon
changes anything (fixed: at step N before the final state is observed; adaptive: at the start of
the first step that the horizon shortened), and a continuation that could not equal a long run
(another step, window, sub-window length or phase sequence) is refused in one line.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

import numpy as np

from . import kernel as K
from .params import BhaParams
from .solver import (
    ContinuationState,
    EnsembleResult,
    RunSettings,
    _integrate,
    _phase_arrays,
    member_param_column,
)


class NotTheSavedRun(ValueError):
    """Saved arrays that are not of these members: of another shape than their run keeps, or run
    on other parameters or other collision phases than the ones given for them now. A caller
    starts those members over."""


def rebuild_state(settings: RunSettings, members: Sequence[BhaParams], phases: Sequence[np.ndarray],
                  record: Sequence[int], lanes: np.ndarray, segments: np.ndarray,
                  trajectories: np.ndarray) -> ContinuationState:
    """The state of a run from its inputs and its three saved arrays (what a study keeps on
    disk): the members' kernel columns and phase arrays are packed again as the run packed
    them, the arrays' shapes are checked against them, and the parameter rows the saved lanes
    carry (the kernel copies them from ``member_params`` when a member starts, and a continuation
    runs on them) must be the members' own, bit for bit (:class:`NotTheSavedRun` otherwise: the
    lanes of other members, of another candidate, say, which shares their phases)."""
    members = tuple(members)
    n = len(members)
    padded = -(-n // K.BLOCK_WIDTH) * K.BLOCK_WIDTH
    source = np.minimum(np.arange(padded), n - 1)
    member_params = np.ascontiguousarray(np.stack([member_param_column(p) for p in members], axis=1)[:, source])
    h_sin, h_cos = _phase_arrays(members, phases, source)
    record = tuple(sorted(set(int(i) for i in record)))
    rows = K.N_ADAPTIVE_ROWS if settings.adaptive else K.N_LANE_ROWS
    shapes = {"lanes": ((rows, padded), lanes.shape),
              "segments": ((K.N_SEGMENT_ROWS, int(settings.sub_windows), padded), segments.shape),
              "trajectories": ((len(record), settings.n_records, K.N_RECORD_COLUMNS), trajectories.shape)}
    for name, (wanted, got) in shapes.items():
        if tuple(wanted) != tuple(got):
            raise NotTheSavedRun(f"the saved {name} have shape {tuple(got)}, these members' run needs "
                                 f"{tuple(wanted)}: the end states of other members")
    saved = np.ascontiguousarray(lanes[:K.N_PARAM_ROWS], dtype=np.float64)
    differ = (saved.view(np.uint64) != member_params.view(np.uint64)).any(axis=0)
    if differ.any():
        first = int(np.argmax(differ))
        raise NotTheSavedRun(f"the saved lanes of {int(differ[:n].sum())} of {n} members hold other parameters than "
                             f"the design gives them (member {min(first, n - 1)} first): the end states of other "
                             "members")
    return ContinuationState(settings=settings, members=members, member_params=member_params, phase_h_sin=h_sin,
                             phase_h_cos=h_cos, record=record, lanes=np.ascontiguousarray(lanes, dtype=np.float64),
                             segments=np.ascontiguousarray(segments, dtype=np.float64),
                             trajectories=np.ascontiguousarray(trajectories, dtype=np.float64))


def continue_ensemble(state: ContinuationState, phases: Sequence[np.ndarray], t_end: float | None = None,
                      sub_windows: int | None = None, threads: int | None = None,
                      keep_state: bool = False, settings: RunSettings | None = None) -> EnsembleResult:
    """Raise the horizon of a kept run to ``t_end`` without starting over.

    Parameters
    ----------
    state : ``result.state`` of a run made with ``keep_state=True``.
    phases : per member, phase angles long enough for ``t_end``; the phases the earlier run used
        before its horizon must be the same (a seeded draw of more phases from the same seed
        extends the earlier draw).
    t_end : new horizon, s (at least the earlier one).
    sub_windows : number of sub-windows of the longer run (default: the earlier run's count
        scaled with the horizon). The earlier run's sub-windows must be its first ones, so the
        sub-window length must stay the same.
    threads, keep_state : as for :func:`simulate_ensemble`.
    settings : instead of ``t_end`` and ``sub_windows``, the longer run's whole settings: they
        may differ from the earlier run's only in ``t_end``, ``sub_windows`` and the spelling of
        the same window start, and in the summary options.

    Returns the :class:`EnsembleResult` of the single run to ``t_end``: bit for bit the same
    numbers, with either stepping (tests/model/test_continuation.py checks both).
    """
    old = state.settings
    if settings is None:
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end >= old.t_end):
            raise ValueError(f"t_end must be a number at least the earlier horizon {old.t_end:g} s, got {t_end!r}")
        if sub_windows is None:
            sub_windows = int(round(old.sub_windows * t_end / old.t_end))
        settings = replace(old, t_end=float(t_end), sub_windows=int(sub_windows), burn_in=old.burn_in_time)
    check_continuable(old, settings)
    n = len(state.members)
    if len(phases) != n:
        raise ValueError(f"{len(phases)} phase sequences for the {n} members of the earlier run")
    padded = state.lanes.shape[1]
    source = np.minimum(np.arange(padded), n - 1)
    h_sin, h_cos = _phase_arrays(state.members, phases, source)
    _check_phase_prefix(state, h_sin, h_cos)
    return _integrate(list(state.members), phases, settings, list(state.record), state.member_params, None,
                      h_sin, h_cos, threads, keep_state, resume=state)


#: The run settings that decide the arithmetic before the earlier horizon: a continuation must
#: keep them (the summary options ``rolling_*`` may change, they act after the kernel).
CONTINUATION_KEYS = ("dt", "stepping", "max_step", "max_penetration", "record_every", "burn_in_time", "retire_at")


def check_continuable(old: RunSettings, new: RunSettings) -> None:
    """Refuse (ValueError, one line) a longer run that a continuation of ``old`` cannot equal."""
    if not new.t_end >= old.t_end:
        raise ValueError(f"t_end must be a number at least the earlier horizon {old.t_end:g} s, got {new.t_end!r}")
    changed = [key for key in CONTINUATION_KEYS if getattr(old, key) != getattr(new, key)]
    if changed:
        raise ValueError(f"a continuation keeps {', '.join(changed)} (earlier: "
                         f"{', '.join(f'{k} = {getattr(old, k)!r}' for k in changed)})")
    _check_sub_windows(old, new)


def _check_sub_windows(old: RunSettings, new: RunSettings) -> None:
    """The longer run's sub-windows must begin with the earlier run's, and its next one may not
    start before the earlier horizon (otherwise the earlier last sub-window was cut differently)."""
    k_old = int(old.sub_windows)
    if new.adaptive:
        old_starts, new_starts = old.sub_window_bounds[:-1], new.sub_window_bounds[:-1]
        old_end, new_next = old.t_end, new.sub_window_bounds[k_old] if len(new_starts) > k_old else math.inf
    else:
        old_starts, new_starts = old.sub_window_start_steps, new.sub_window_start_steps
        old_end = old.n_steps
        new_next = new_starts[k_old] if len(new_starts) > k_old else math.inf
    if len(new_starts) < k_old or not np.array_equal(new_starts[:k_old], old_starts) or new_next < old_end:
        raise ValueError(f"sub_windows = {new.sub_windows} over {new.t_end:g} s does not extend the earlier "
                         f"{old.sub_windows} over {old.t_end:g} s: keep the sub-window length "
                         f"({old.t_end / old.sub_windows:g} s)")


def _phases_before(settings: RunSettings, frequency: float) -> int:
    """How many phases the kernel puts in force before the horizon (the phase index of the last
    step's start, plus one)."""
    if settings.adaptive:  # phase k starts at k / f exactly
        k = max(int(math.ceil(settings.t_end * frequency)), 1)
        while k > 1 and (k - 1) / frequency >= settings.t_end:
            k -= 1
        while k / frequency < settings.t_end:
            k += 1
        return k
    last_start = (settings.n_steps - 1) * settings.dt
    return int(last_start * frequency + K.PHASE_INDEX_GUARD) + 1


def phase_digest(h_sin: np.ndarray, h_cos: np.ndarray) -> str:
    """A digest of a run's packed phase arrays (``ContinuationState.phase_h_sin``, ``phase_h_cos``):
    kept beside saved end states, it lets a continuation check that the phases it rebuilt from
    the design are the ones the saved run used (rebuilt phases compared with themselves prove
    nothing)."""
    import hashlib

    digest = hashlib.sha256()
    for array in (h_sin, h_cos):
        array = np.ascontiguousarray(array, dtype=np.float64)
        digest.update(repr(array.shape).encode())
        digest.update(array.tobytes())
    return digest.hexdigest()[:32]


def _check_phase_prefix(state: ContinuationState, h_sin: np.ndarray, h_cos: np.ndarray) -> None:
    """Refuse a continuation whose phases differ from the earlier run's before its horizon."""
    old_sin, old_cos = state.phase_h_sin, state.phase_h_cos
    for i, p in enumerate(state.members):
        used = _phases_before(state.settings, p.excitation_collision_frequency)
        rows_old = np.minimum(np.arange(used), old_sin.shape[0] - 1)  # the kernel holds the last phase
        rows_new = np.minimum(np.arange(used), h_sin.shape[0] - 1)
        if not (np.array_equal(old_sin[rows_old, i], h_sin[rows_new, i])
                and np.array_equal(old_cos[rows_old, i], h_cos[rows_new, i])):
            raise ValueError(f"member {i}: its phases before {state.settings.t_end:g} s differ from the earlier "
                             f"run's; a continuation must extend the same sequence")
