"""What a dask worker runs: a chunk of design rows (:func:`compute_chunk`) or a batch of explicit
collision sequences for a rare-event estimate (:func:`compute_margins`). A task is plain data that
names no file; the worker rebuilds its members' parameters from the rows and the base BHA
parameters, checks that it runs the client's code, runs the kernel on one thread and returns
tables. Nothing here reads or writes a file.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .cluster import ClusterError, code_identity, worker_address
from ..model.params import DEFAULT_MAX_STEP, MEDIUM_PRESETS, BhaParams, params_from_tree, with_overrides
from ..model.continuation import NotTheSavedRun, continue_ensemble, phase_digest, rebuild_state
from ..model.solver import RunSettings, simulate_ensemble
from ..study.sampling import DESIGN_COLUMNS, phases_from_seed


@dataclass(frozen=True)
class ChunkTask:
    """What one task needs, as plain data (it pickles to any worker and names no file)."""

    first: int  # first realization, inclusive
    last: int  # last realization, inclusive
    rows: pd.DataFrame  # the design rows first..last
    base_params: dict  # BHA dotted keys of the base configuration
    simulation: dict  # the study's simulation section
    # the client's (version, kernel fingerprint): a worker of other code refuses the task, so a
    # worker that joins the cluster after the check is refused too (None: no check)
    expected_code: tuple[str, str] | None = None
    keep_state: bool = False  # return the members' end states (execution.keep_end_states)
    # continue the members from these end states instead of starting at t = 0: the simulation
    # section they were saved under and their groups (pipeline.store.end_states)
    resume: dict | None = None
    # {design group: the onset its members retire at} (Study.retire_at); other groups run to t_end
    retire_at: dict | None = None


@dataclass
class ChunkOutput:
    """What a task returns: the part's table, its trajectories and the kernel time."""

    first: int
    last: int
    table: pd.DataFrame
    trajectories: pd.DataFrame | None
    kernel_seconds: float
    end_states: list[dict] | None = None  # per kernel call, as pipeline.store.end_states writes them
    continued_from: float | None = None  # the horizon the members continued from, s
    started_over: str | None = None  # why saved end states were not continued (their members ran from t = 0)


def simulation_at(simulation: dict, horizon: float, reported_sub_windows: int) -> dict:
    """A study's simulation section for members run to ``horizon`` (s): the sub-window count that
    keeps the sub-window length, and the sub-window columns every part of the study has."""
    length = float(simulation["t_end"]) / int(simulation["sub_windows"])
    return {**simulation, "t_end": float(horizon), "sub_windows": int(round(float(horizon) / length)),
            "reported_sub_windows": int(reported_sub_windows)}


def run_settings(simulation: dict, dt: float | None = None, stepping: str | None = None,
                 retire_at: str = "never") -> RunSettings:
    """The kernel settings of a study's simulation section (as :func:`simulation_at` gives it for a
    horizon), at step ``dt`` with ``stepping`` (default its own), its members retiring at
    ``retire_at``.

    The trajectory decimation is kept in time, not in steps, when a scenario runs at another
    step (the time-step audit).
    """
    step = simulation["dt"] if dt is None else float(dt)
    every = max(1, int(round(simulation["record_every"] * simulation["dt"] / step)))
    burn_in = simulation["burn_in"]
    return RunSettings(t_end=simulation["t_end"], dt=step, burn_in=None if burn_in == "auto" else burn_in,
                       max_penetration=simulation["max_penetration"], record_every=every,
                       stepping=stepping or simulation.get("stepping", "fixed"),
                       max_step=simulation.get("max_step", DEFAULT_MAX_STEP),
                       sub_windows=simulation.get("sub_windows", 1), retire_at=retire_at,
                       reported_sub_windows=simulation.get("reported_sub_windows"))


def member_params(base: BhaParams, row: pd.Series, parameter_columns: list[str]) -> BhaParams:
    """A design row's parameters: base config, then its medium preset, then its own values."""
    overrides = dict(MEDIUM_PRESETS[row["medium"]])
    overrides.update({key: row[key] for key in parameter_columns})
    return with_overrides(base, overrides, source=f"design row {row['realization']}")


def check_code(expected: tuple[str, str] | None) -> None:
    """Refuse a task of a client that runs other code (this worker would compute other numbers)."""
    if expected is not None and code_identity() != tuple(expected):
        version, kernel = code_identity()
        raise ClusterError(f"dask worker {worker_address()} runs bha {version} with kernel {kernel}, the client "
                           f"bha {expected[0]} with kernel {expected[1]}: install this checkout on it and restart it")


def base_params_from_dict(base_params: dict) -> BhaParams:
    tree: dict[str, dict] = {}
    for key, value in base_params.items():
        section, name = key.split(".")
        tree.setdefault(section, {})[name] = value
    return params_from_tree(tree, "base configuration")


def compute_chunk(task: ChunkTask) -> ChunkOutput:
    """Simulate one chunk (runs on a worker; reads and writes no file)."""
    check_code(task.expected_code)
    base = base_params_from_dict(task.base_params)
    rows = task.rows.reset_index(drop=True)
    parameter_columns = [c for c in rows.columns if c not in DESIGN_COLUMNS]
    cache: dict[tuple, BhaParams] = {}
    members, phases = [], []
    t_end = task.simulation["t_end"]
    for _, row in rows.iterrows():
        key = (row["medium"], *(row[c] for c in parameter_columns))
        if key not in cache:
            cache[key] = member_params(base, row, parameter_columns)
        params = cache[key]
        members.append(params)
        phases.append(phases_from_seed(row["seed"], t_end, params.excitation_collision_frequency))
    record = np.flatnonzero(rows["record"].to_numpy())
    dts = rows["dt"].to_numpy()
    steppings = rows["stepping"].astype(str).to_numpy()
    retiring = task.retire_at or {}
    retire = np.array([retiring.get(group, "never") for group in rows["group"].astype(str)], dtype=object)
    pieces, trajectories = [], {}
    started_over = None
    start = time.perf_counter()
    recorded_positions = set(record.tolist())
    saved = {}
    if task.resume is not None:
        saved = {(float(g["dt"]), str(g["stepping"]), str(g.get("retire_at", "never"))): g
                 for g in task.resume["groups"]}
    end_states = [] if task.keep_state else None
    # one kernel call per time step, stepping scheme (only the time-step audit mixes them) and
    # onset of retirement (a chunk that straddles the envelope's first points)
    for dt, stepping, retire_at in sorted(set(zip(dts.tolist(), steppings.tolist(), retire.tolist()))):
        index = np.flatnonzero((dts == dt) & (steppings == stepping) & (retire == retire_at))
        local_record = [k for k, i in enumerate(index) if int(i) in recorded_positions]
        group_members = [members[i] for i in index]
        settings = run_settings(task.simulation, dt, stepping, retire_at)
        if task.resume is None:
            result = simulate_ensemble(group_members, [phases[i] for i in index], settings, record=local_record,
                                       threads=1, keep_state=task.keep_state)
        else:
            try:
                result = _continue_group(task, saved, dt, stepping, retire_at, index, rows, group_members,
                                         local_record, [phases[i] for i in index], settings)
            except NotTheSavedRun as exc:  # the saved run is not of these members: start them over
                started_over = str(exc)
                result = simulate_ensemble(group_members, [phases[i] for i in index], settings, record=local_record,
                                           threads=1, keep_state=task.keep_state)
        if end_states is not None:
            end_states.append({"dt": dt, "stepping": stepping, "retire_at": retire_at, "positions": index,
                               "phase_digest": phase_digest(result.state.phase_h_sin, result.state.phase_h_cos),
                               "lanes": result.state.lanes,
                               "segments": result.state.segments, "trajectories": result.state.trajectories})
        pieces.append(result.quantities.set_axis(index))
        for k in local_record:
            trajectories[int(index[k])] = result.trajectories[k]
    kernel_seconds = time.perf_counter() - start

    quantities = pd.concat(pieces).sort_index().reset_index(drop=True)
    table = pd.concat([rows, quantities], axis=1)
    recorded = None
    if len(record):
        frames = []
        for position in record:
            frame = trajectories[int(position)].copy()
            for column in ("replicate", "scenario", "realization"):
                frame.insert(0, column, rows.iloc[position][column])
            frames.append(frame)
        recorded = pd.concat(frames, ignore_index=True)
    continued_from = None if task.resume is None else float(task.resume["simulation"]["t_end"])
    return ChunkOutput(task.first, task.last, table, recorded, kernel_seconds, end_states, continued_from,
                       started_over)


def _continue_group(task: ChunkTask, saved: dict, dt: float, stepping: str, retire_at: str, index: np.ndarray,
                    rows: pd.DataFrame, members: list[BhaParams], record: list[int], phases: list[np.ndarray],
                    settings: RunSettings):
    """Continue one kernel call's members from their saved end states to the task's horizon."""
    group = saved.get((float(dt), str(stepping), str(retire_at)))
    if group is None or not np.array_equal(np.asarray(group["positions"]), index):
        raise ValueError(f"the end states of realizations {task.first}..{task.last} hold no kernel call at "
                         f"dt = {dt:g} s, {stepping} stepping, retiring at {retire_at}, for these members")
    earlier = task.resume["simulation"]
    old_settings = run_settings(earlier, dt, stepping, retire_at)
    old_phases = [phases_from_seed(rows.loc[i, "seed"], earlier["t_end"], p.excitation_collision_frequency)
                  for i, p in zip(index, members)]
    state = rebuild_state(old_settings, members, old_phases, record, group["lanes"], group["segments"],
                                      group["trajectories"])
    if phase_digest(state.phase_h_sin, state.phase_h_cos) != group.get("phase_digest"):
        raise NotTheSavedRun("its members were run on other collision phases than their design rows give now (a "
                          "continuation must extend the same sequences)")
    return continue_ensemble(state, phases, settings=settings, threads=1, keep_state=task.keep_state)


@dataclass(frozen=True)
class MarginTask:
    """A batch of explicit collision sequences of one scenario, for a rare-event estimate: the
    scenario's design row, the base parameters, the settings and the phases (plain data)."""

    first: int  # index of the batch's first sample in the level's call
    last: int  # inclusive
    row: pd.DataFrame  # one design row of the scenario (its parameters)
    base_params: dict
    simulation: dict
    phases: np.ndarray  # (n, n_phases) rad
    margin_column: str  # the quantity whose distance to c_0 is the margin (r_max, r_max_after_burn_in)
    expected_code: tuple[str, str] | None = None


@dataclass
class MarginOutput:
    first: int
    last: int
    margins: np.ndarray  # (n,) m: c_0 minus the quantity; <= 0 where the event happened
    kernel_seconds: float


def compute_margins(task: MarginTask) -> MarginOutput:
    """The margins of a batch of collision sequences (runs on a worker; reads and writes no file).

    A member that failed by penetration has touched the wall: its margin is its (negative)
    clearance at the failing state. A non-finite member has no margin and is refused: subset
    simulation cannot place it (law bending has none; the paper law's singular force can)."""
    check_code(task.expected_code)
    row = task.row.reset_index(drop=True).iloc[0]
    parameter_columns = [c for c in task.row.columns if c not in DESIGN_COLUMNS]
    params = member_params(base_params_from_dict(task.base_params), row, parameter_columns)
    start = time.perf_counter()
    settings = run_settings(task.simulation, float(row["dt"]), str(row["stepping"]))
    result = simulate_ensemble([params] * len(task.phases), list(task.phases), settings, threads=1)
    quantities = result.quantities
    if (quantities["status"].astype(str) == "non_finite").any():
        raise ClusterError(f"{int((quantities['status'].astype(str) == 'non_finite').sum())} rare-event samples "
                           f"of scenario {row['scenario']} turned non-finite: subset simulation needs a margin "
                           "for every sample (use the bending law)")
    margins = params.derived.collar_clearance - quantities[task.margin_column].to_numpy(dtype=np.float64)
    return MarginOutput(task.first, task.last, margins, time.perf_counter() - start)
