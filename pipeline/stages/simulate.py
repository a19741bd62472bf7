"""The simulate stage: design -> kernel -> ``results/`` parts and ``trajectories/``, through dask.

The realizations the results do not hold yet are cut into chunks of consecutive realizations
(``--chunk-size``), one Parquet part each. Consecutive chunks go to one task, up to
:data:`BATCH_REALIZATIONS` realizations (:func:`batch_ranges`), so that their members share a
kernel call: the kernel's queue of lanes idles while its last members finish, and a call of 128
members of the full study kept 61 % of its lanes busy against 87 % at 512. Each task carries
everything it needs (its design rows, the base BHA parameters, the simulation settings) and names
no file: a worker rebuilds its members' parameters and collision sequences from the rows (nothing
random is drawn here that the design does not fix), runs the kernel on one thread and returns the
tables. The client, the study's one writer (it holds the study lock), verifies each returned
part and writes it and its trajectory file atomically as it arrives, so an interruption loses at
most the parts of the tasks in flight.

A rerun reuses every realization a verified part already holds, whatever the chunk size then
and now, and computes only the rest; a part is deleted only when the store proves it unusable
(unreadable, of another design, overlapping), and the message names it. A member's numbers do
not depend on its chunk, the chunk size, the worker or the scheduler, so the results are the
same bit for bit however the study is split. Where a sequential rule asks for held rate members
at a longer horizon, their parts run again to it (continued from their end states where those
are kept) and are replaced whole.

The module is long because the rounds, the parts they run again to a longer horizon and the
executor that runs them must agree on which part holds which realizations at which horizon.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time

import numpy as np
import pandas as pd

from ..execution.cluster import ClusterError, check_workers, code_identity, connect, scheduler_address
from ..model.params import load_params
from ..model.compilation import compile_kernels, series_allowed
from ..model.continuation import check_continuable
from ..store.provenance import code_fingerprint
from ..execution.worker import ChunkOutput, ChunkTask, compute_chunk, run_settings, simulation_at
from ..execution.batches import BatchTask, batch_ranges, realizations_of, split_output
from ..store import StoreError, StudyStore, display_path
from ..store.end_states import read_end_states
from ..store.files import joined, remove_unusable
from ..store.result_schema import ResultShape, result_problem
from ..study.scheduler import check_tls
from ..model.config_input import ConfigError

def plan_ranges(missing: np.ndarray, chunk_size: int, keys: np.ndarray | None = None) -> list[tuple[int, int]]:
    """Cut sorted realization numbers into runs of consecutive numbers (that share a ``keys``
    value, one per design row, when given), each in pieces of at most ``chunk_size``: the
    (first, last) ranges of the parts to compute."""
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size}")
    ranges = []
    if missing.size == 0:
        return ranges
    apart = np.diff(missing) != 1
    if keys is not None:
        apart |= keys[missing[1:]] != keys[missing[:-1]]
    breaks = np.flatnonzero(apart) + 1
    for run in np.split(missing, breaks):
        for start in range(0, run.size, chunk_size):
            piece = run[start:start + chunk_size]
            ranges.append((int(piece[0]), int(piece[-1])))
    return ranges


def part_keys(design: pd.DataFrame, horizon: np.ndarray, rate_groups: set[str]) -> np.ndarray:
    """What no part may mix (:func:`plan_ranges`' ``keys``): the horizon its members run to, and
    for a rate member its scenario, so that a rule that asks one speed or case for a longer
    horizon continues (or reruns) the parts of that one alone."""
    rate = design["group"].astype(str).isin(sorted(rate_groups)).to_numpy()
    scenario = np.where(rate, design["scenario"].astype(str).to_numpy(), "")
    return np.char.add(np.char.add(np.char.mod("%.17g", np.nan_to_num(horizon, nan=-1.0)), "|"),
                       scenario.astype(str))


def run_simulate(study, study_file, *, scheduler: str | None = None, workers: int | None = None,
                 chunk_size: int | None = None, progress: bool = True, log=print,
                 scheduler_timeout: float = 10.0) -> dict:
    """Simulate every realization of the design that the results do not hold (at the horizon
    its rule asks for); returns the run summary.

    ``scheduler``: None (the study's ``execution.scheduler``, else a dask LocalCluster on all
    cores), the address of a running dask.distributed scheduler (``tcp://host:8786``),
    ``"threads"`` (a thread pool in this process; the kernel releases the GIL) or
    ``"synchronous"`` (one chunk after the other, for debugging). A scheduler given by address
    that does not answer within ``scheduler_timeout`` seconds is a ConfigError naming it.
    """
    for name, value in (("workers", workers), ("chunk_size", chunk_size)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    store = StudyStore(study, study_file)
    chosen, _ = scheduler_address(scheduler, study.execution.scheduler)
    if study.execution.tls is not None and not str(chosen or "").startswith("tls://"):
        where = f"the scheduler {chosen}" if chosen else "a LocalCluster on this machine"
        raise ConfigError("execution.tls", f"is set, but this run uses {where}: the TLS files apply to a tls:// "
                          "scheduler only; pass --scheduler tls://host:port, or remove execution.tls", str(study_file))
    if study.execution.tls is not None:  # before the lock and any work: the files the connection will load
        check_tls(study.execution.tls, str(study_file))
    with store.lock("bha simulate", log=log):
        if (problem := store.run_log.problem()) is not None:  # before any work: the run's record goes there
            raise StoreError(store.layout.run_log_path, problem, "remove it (bha writes the run log itself)")
        design, meta = store.design.read()
        digest = meta["design_hash"]
        scheduler, named_by = scheduler_address(scheduler, study.execution.scheduler)
        workers = workers if workers is not None else study.execution.workers
        chunk_size = chunk_size if chunk_size is not None else study.execution.chunk_size

        # the folders exist after a run, even when nothing is recorded (DVC tracks them)
        for folder in (store.layout.results_dir, store.layout.trajectories_dir, store.layout.rare_events_dir):
            folder.mkdir(parents=True, exist_ok=True)
        scan = store.results.scan(design, digest)
        for path in scan.leftovers:  # writes interrupted before their rename (we hold the lock)
            remove_unusable(path)
        for path, reason in scan.rejected:
            log(f"removing {display_path(path)}: {reason}")
            remove_unusable(path)
        for path in scan.ignored:
            log(f"leaving {display_path(path)} alone: not named like a file bha writes there")
        held_horizon = scan.held_horizons(len(design))
        parts = {part.first: part.last for part in scan.parts}  # the current parts' ranges
        base = load_params(study.bha_path).to_dict()
        shape = ResultShape.of(study)
        simulation = study.model_dump(mode="json")["simulation"]
        t_end = float(simulation["t_end"])
        keep_states = bool(study.execution.keep_end_states)
        retire = study.retire_at()  # {design group: onset}: the envelope's and the cases' rate members
        lineage = store.end_states.lineage(design, base)
        continuations, stale = store.end_states.scan(design, lineage, held_horizon)
        continuations, unfit = _fit_continuations(continuations, design, simulation)
        for path, reason in stale + unfit:
            log(f"removing {display_path(path)}: {reason}")
            remove_unusable(path)
        continuing = np.zeros(len(design), dtype=bool)
        for first, last, _, _ in continuations:
            continuing[first:last + 1] = True
        if continuations:
            horizons = sorted({document["t_end"] for *_, document in continuations})
            log(f"{int(continuing.sum())} realizations continue from their end states at "
                f"{', '.join(f'{h:g}' for h in horizons)} s to {t_end:g} s ({len(continuations)} parts)")
        sequential = bool((design["sequence"].astype(str) != "").any())
        results = store.results.read_held(design, digest) if sequential else None
        needed, horizon = (_needed(study, design, results) if sequential
                           else (np.ones(len(design), dtype=bool), np.full(len(design), t_end)))
        keys = part_keys(design, horizon, shape.rate_groups)
        missing = needed & ~np.isfinite(held_horizon) & ~continuing
        ranges = _with_horizon(plan_ranges(np.flatnonzero(missing), chunk_size, keys), horizon)
        longer = _longer(parts, needed, horizon, held_horizon)
        log(f"{len(design)} realizations: {int(np.isfinite(held_horizon).sum())} held by {len(scan.parts)} parts, "
            f"{int(missing.sum())} to run in {len(ranges)} chunks of up to {chunk_size}"
            + (f", {sum(b - a + 1 for a, b, _ in longer)} to run to a longer horizon" if longer else "")
            + (" (a sequential design: more follow as its rules ask)" if sequential else ""))

        start = time.perf_counter()
        kernel_seconds, written, again, rounds, chunks, tasks_run, rare = 0.0, 0, 0, 0, 0, 0, 0
        arrived: list[pd.DataFrame] = []

        batched: dict[tuple[int, int], tuple] = {}  # (first, last) of a batch in flight -> its parts
        sent: dict[tuple[int, int], dict] = {}  # (first, last) of a part in flight -> its simulation section

        def accept(output: ChunkOutput) -> None:
            nonlocal kernel_seconds, written, again
            pieces = split_output(output, batched.pop((output.first, output.last), None))
            for part in pieces:  # checked on receipt, every part before any is written
                problem = result_problem(part.table, design.iloc[part.first:part.last + 1], shape)
                if problem is not None:
                    raise ClusterError(f"the results a worker returned for realizations {part.first}..{part.last} "
                                       f"{problem} (pipeline/store/result_schema.py); nothing of it is written")
            for part in pieces:
                table = part.table.copy()
                table["design_hash"] = digest
                ran = sent.pop((part.first, part.last))
                store.results.write_part(digest, part.first, part.last, table, part.trajectories)
                state_path = store.end_states.path(part.first, part.last)
                if part.end_states is not None:  # after the part: a state never outlives its part's write
                    store.end_states.write(part.first, part.last, part.end_states, lineage=lineage,
                                           design_digest=digest, simulation=ran)
                elif state_path.exists():  # continued or rerun without its end states kept: the old ones are spent
                    remove_unusable(state_path)
                if part.started_over is not None:
                    log(f"not continuing {display_path(state_path)}: {part.started_over}; realizations "
                        f"{part.first}..{part.last} started over")
                if np.isfinite(held_horizon[part.first:part.last + 1]).any():
                    again += part.last - part.first + 1
                held_horizon[part.first:part.last + 1] = float(ran["t_end"])
                parts[part.first] = part.last
                if sequential:
                    arrived.append(table)
                written += part.last - part.first + 1
            kernel_seconds += output.kernel_seconds

        identity = f"{digest[:16]}-{code_fingerprint()}"  # in every task key: no two studies or codes share one

        def at(horizon_s: float) -> dict:
            return simulation_at(simulation, horizon_s, shape.reported_sub_windows)

        def tasks_for(ranges):
            """Fresh tasks for ``(first, last, horizon)`` ranges: per horizon, consecutive parts
            gathered into shared kernel calls."""
            tasks = []
            groups: dict[float, list] = {}
            for first, last, horizon_s in ranges:
                groups.setdefault(float(horizon_s), []).append((first, last))
            for horizon_s, group in groups.items():
                section = at(horizon_s)
                for first, last in group:
                    sent[(first, last)] = section
                if keep_states:  # one end-state file per part: a task per part
                    tasks += [ChunkTask(first, last, design.iloc[first:last + 1], base, section, code_identity(),
                                        keep_state=True, retire_at=retire) for first, last in group]
                    continue
                # synchronous runs one task at a time: nothing waits on a batch, so it may reach the target
                parallel = 1 if scheduler == "synchronous" else workers or os.cpu_count() or 1
                for batch in batch_ranges(group, parallel):
                    first, last = batch[0][0], batch[-1][1]
                    if len(batch) == 1:
                        tasks.append(ChunkTask(first, last, design.iloc[first:last + 1], base, section,
                                               code_identity(), retire_at=retire))
                        continue
                    positions = np.concatenate([np.arange(a, b + 1) for a, b in batch])
                    tasks.append(BatchTask(first, last, design.iloc[positions], base, section, code_identity(),
                                           retire_at=retire, parts=tuple(batch)))
                    batched[(first, last)] = tuple(batch)
            return tasks

        def longer_tasks(longer):
            """Held parts a rule asks to run longer: continued from their end states where they are
            kept (exact), else run again from t = 0 to the longer horizon (the same numbers)."""
            tasks, fresh = [], []
            for first, last, horizon_s in longer:
                resumed = _resume(store, first, last, design, float(held_horizon[first]), horizon_s, at)
                if resumed is None:
                    fresh.append((first, last, horizon_s))
                    continue
                section = at(horizon_s)
                sent[(first, last)] = section
                tasks.append(ChunkTask(first, last, design.iloc[first:last + 1], base, section, code_identity(),
                                       keep_state=keep_states, resume=resumed, retire_at=retire))
            return tasks + tasks_for(fresh)

        finished = False
        try:
            with _Executor(scheduler, workers, progress, scheduler_timeout, named_by, log, identity,
                           study.execution.security()) as execute:
                first_round = _continuation_tasks(continuations, design, base, at(t_end), keep_states, retire)
                for first, last, _, _ in continuations:
                    sent[(first, last)] = at(t_end)
                while ranges or longer or first_round:
                    rounds += 1
                    round_tasks = first_round + longer_tasks(longer) + tasks_for(ranges)
                    chunks += len(ranges) + len(first_round) + len(longer)
                    tasks_run += len(round_tasks)
                    execute(round_tasks, accept)
                    first_round = []
                    if not sequential:
                        break
                    results = joined([_current(results, arrived)])
                    arrived.clear()
                    needed, horizon = _needed(study, design, results)
                    keys = part_keys(design, horizon, shape.rate_groups)
                    missing = needed & ~np.isfinite(held_horizon)
                    ranges = _with_horizon(plan_ranges(np.flatnonzero(missing), chunk_size, keys), horizon)
                    longer = _longer(parts, needed, horizon, held_horizon)
                    if ranges or longer:
                        log(f"round {rounds} done: the sequential rules ask for {int(missing.sum())} more "
                            "realizations" + (f" and {sum(b - a + 1 for a, b, _ in longer)} to run to a longer "
                                              "horizon" if longer else ""))
                from ..execution.rare_events import run_rare_events

                rare = run_rare_events(study, store.rare_events, design, digest, execute, base, at(t_end),
                                       chunk_size, log)
            finished = True
        finally:
            run = {
                "design_hash": digest,
                "realizations": int(len(design)),
                "realizations_needed": int(needed.sum()),
                "realizations_run": int(written),
                "realizations_run_longer": int(again),  # of them, held before and run again to a longer horizon
                "rare_event_realizations": int(rare),
                "chunks_run": chunks,
                "tasks_run": tasks_run,  # chunks gathered into shared kernel calls (pipeline/execution/batches.py)
                "rounds": rounds,
                "chunk_size": int(chunk_size),
                "wall_seconds": time.perf_counter() - start,
                "kernel_seconds": kernel_seconds,
                "scheduler": scheduler or "LocalCluster",
                "workers": workers or os.cpu_count(),
                "finished": finished,
                "at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            }
            if rounds or rare:
                store.run_log.append(run)
        # never report complete what the disk does not hold
        store.results.complete_parts(design, digest, needed, horizon if sequential else None)
    return run


def _with_horizon(ranges: list[tuple[int, int]], horizon: np.ndarray) -> list[tuple[int, int, float]]:
    """Each range with the horizon its rows run to (one per range: :func:`part_keys`)."""
    return [(first, last, float(horizon[first])) for first, last in ranges]


def _longer(parts: dict[int, int], needed: np.ndarray, horizon: np.ndarray,
            held_horizon: np.ndarray) -> list[tuple[int, int, float]]:
    """The held parts (first, last, the horizon to run them to) that hold a needed realization at a
    shorter horizon than its rule asks for."""
    short = needed & np.isfinite(held_horizon) & (held_horizon < horizon * (1 - 1e-9))
    out = []
    for first in sorted(parts):
        last = parts[first]
        if short[first:last + 1].any():
            out.append((first, last, float(np.nanmax(np.where(needed[first:last + 1], horizon[first:last + 1],
                                                               np.nan)))))
    return out


def _current(results: pd.DataFrame | None, arrived: list[pd.DataFrame]) -> pd.DataFrame:
    """The held results with the parts that arrived replacing the rows they rewrote (a part run
    to a longer horizon replaces its earlier rows)."""
    if not arrived:
        return results if results is not None else pd.DataFrame(columns=["realization"])
    new = pd.concat(arrived, ignore_index=True)
    if results is None or not len(results):
        return new
    kept = results[~results["realization"].isin(new["realization"])]
    return pd.concat([kept, new], ignore_index=True).sort_values("realization", kind="stable").reset_index(drop=True)


def _resume(store, first: int, last: int, design: pd.DataFrame, held: float, horizon: float, at) -> dict | None:
    """What continues part first..last from its kept end states to ``horizon`` (s), or None when
    it has none that fit (then it runs again from t = 0)."""
    path = store.end_states.path(first, last)
    if not path.exists():
        return None
    try:
        document, groups = read_end_states(path)
        if float(document["t_end"]) != held:
            return None
        rows = design.iloc[first:last + 1]
        for dt, stepping in sorted(set(zip(rows["dt"].tolist(), rows["stepping"].astype(str).tolist()))):
            check_continuable(run_settings(document["simulation"], dt, stepping), run_settings(at(horizon), dt, stepping))
    except (ValueError, KeyError, TypeError):
        return None
    return {"simulation": document["simulation"], "groups": groups}


def _fit_continuations(continuations: list, design: pd.DataFrame, simulation: dict) -> tuple[list, list]:
    """Split the end-state files of a shorter horizon into those every kernel call of which a
    continuation to the study's settings can equal, and the others with the reason."""
    fit, unfit = [], []
    for first, last, path, document in continuations:
        rows = design.iloc[first:last + 1]
        try:
            _, groups = read_end_states(path)  # every array against its digest, and the states
        except ValueError as exc:
            unfit.append((path, str(exc)))
            continue
        try:
            for dt, stepping in sorted(set(zip(rows["dt"].tolist(), rows["stepping"].astype(str).tolist()))):
                check_continuable(run_settings(document["simulation"], dt, stepping),
                                  run_settings(simulation, dt, stepping))
        except (ValueError, KeyError, TypeError) as exc:
            unfit.append((path, f"cannot be continued ({exc})"))
            continue
        fit.append((first, last, path, {**document, "groups_read": groups}))
    return fit, unfit


def _continuation_tasks(continuations: list, design: pd.DataFrame, base: dict, simulation: dict,
                        keep_states: bool, retire: dict | None = None) -> list[ChunkTask]:
    """One task per end-state file: its members continue from their saved states."""
    tasks = []
    for first, last, _, document in continuations:
        groups = document["groups_read"]  # read and checked by _fit_continuations
        tasks.append(ChunkTask(first, last, design.iloc[first:last + 1], base, simulation, code_identity(),
                               keep_state=keep_states, resume={"simulation": document["simulation"], "groups": groups},
                               retire_at=retire))
    return tasks


#: The design column (or base key) of the friction angle, which decides a kernel's entry point.
FRICTION_ANGLE_KEY = "contact.friction_angle_deg"


def kernels_needed(tasks: list) -> set[tuple[str, bool]]:
    """The ``(stepping, series)`` kernels the tasks' kernel calls will use: one call per stepping
    of a chunk (:func:`pipeline.execution.worker.compute_chunk`), the series when every member of the call
    allows it. A rare-event batch, which carries no design rows, runs its study's stepping."""
    needed = set()
    for task in tasks:
        rows = getattr(task, "rows", getattr(task, "row", None))  # a chunk's rows, a margin batch's row
        simulation = getattr(task, "simulation", {}) or {}
        base_params = getattr(task, "base_params", {}) or {}
        base_angle = base_params.get(FRICTION_ANGLE_KEY, 0.5)
        if rows is None or "stepping" not in getattr(rows, "columns", ()):
            needed.add((simulation.get("stepping", "fixed"), series_allowed(base_angle)))
            continue
        angles = rows[FRICTION_ANGLE_KEY] if FRICTION_ANGLE_KEY in rows.columns else pd.Series(base_angle, index=rows.index)
        allowed = {angle: series_allowed(angle) for angle in set(angles.tolist())}
        for stepping, group in angles.groupby(rows["stepping"].astype(str)):
            needed.add((stepping, all(allowed[a] for a in group.tolist())))
    return needed


def _warm_up(tasks: list) -> None:
    """Compile the kernels the tasks need (or load them from numba's cache) once here, before
    workers start, so that they load the cached machine code instead of each compiling it; two
    or more compile in parallel processes (:func:`pipeline.model.compilation.compile_kernels`)."""
    compile_kernels(kernels_needed(tasks))


class Progress:
    """How far a run is: tqdm's bar on a terminal; elsewhere (``dvc repro``, a batch job, a log
    file) one line every ``step`` of the work or every ``every_seconds``, with the rate and the time
    left, so a long run never goes silent. ``enabled=False`` prints nothing."""

    def __init__(self, total: int, enabled: bool = True, log=print, step: float = 0.05, every_seconds: float = 60.0,
                 stream=None):
        import time as _time

        self.total, self.done, self.log, self.step, self.every = total, 0, log, step, every_seconds
        self.start = self.last = _time.perf_counter()
        self.next_fraction = step
        self.bar = None
        stream = sys.stderr if stream is None else stream
        self.enabled = enabled and total > 0
        if self.enabled and stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc="realizations", unit="realization", file=stream)
        elif self.enabled:
            self.log(f"simulating {total} realizations")

    def update(self, count: int) -> None:
        import time as _time

        self.done += count
        if self.bar is not None:
            self.bar.update(count)
            return
        if not self.enabled:
            return
        now = _time.perf_counter()
        fraction = self.done / self.total
        if fraction + 1e-12 >= self.next_fraction or now - self.last >= self.every or self.done == self.total:
            elapsed = now - self.start
            rate = self.done / elapsed if elapsed > 0 else float("inf")
            left = (self.total - self.done) / rate if rate > 0 else float("nan")
            self.log(f"simulated {fraction:.0%} ({self.done} of {self.total} realizations), "
                     f"{rate:.3g} realizations/s, {_duration(left)} left")
            self.last = now
            while self.next_fraction <= fraction + 1e-12:
                self.next_fraction += self.step

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "unknown time"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _needed(study, design: pd.DataFrame, results: pd.DataFrame | None) -> tuple[np.ndarray, np.ndarray]:
    """The design rows a sequential design needs now, and the horizon each must be held at
    (pipeline/analysis/review/sequential.py)."""
    from ..analysis.review.sequential import plan_realizations

    plan = plan_realizations(study, design, results)
    return plan.needed, plan.horizon


def task_key(identity: str, task: ChunkTask) -> str:
    """The dask key of a chunk: ``chunk-<design hash>-<code fingerprint>-<first>-<last>-<run>``,
    where the run is ``fresh`` or ``from<T>`` (continued from horizon T), ``+states`` when it
    returns its end states, and ``<n>parts<digest of their ranges>-`` comes before it for a task
    of several parts. A scheduler hands a client the result it holds under a key, so the
    key names everything the result depends on."""
    run = "fresh" if task.resume is None else f"from{float(task.resume['simulation']['t_end']):g}"
    if isinstance(task, BatchTask):  # several parts: which ones, by a digest of their ranges
        ranges = hashlib.sha256(json.dumps(task.parts).encode()).hexdigest()[:16]
        run = f"{len(task.parts)}parts{ranges}-{run}"
    return f"chunk-{identity}-{task.first}-{task.last}-{run}{'+states' if task.keep_state else ''}"


class _Executor:
    """Runs lists of tasks and hands each output to ``accept`` (in this thread) as it arrives.

    Entered once per ``bha simulate``: a sequential design's rounds share one dask client (and
    LocalCluster), which is connected on the first round that has tasks.
    """

    def __init__(self, scheduler: str | None, workers: int | None, progress: bool, scheduler_timeout: float = 10.0,
                 named_by: str = "--scheduler", log=print, identity: str = "", security=None):
        self.scheduler, self.workers, self.progress = scheduler, workers, progress
        # the study's design hash and code fingerprint: part of every task key, so that two studies
        # (or two codes) on one scheduler never share a key and so never each other's results
        self.identity = identity
        self.security = security  # a distributed.Security for a tls:// scheduler, or None
        self.timeout, self.named_by, self.log = scheduler_timeout, named_by, log
        self.client = self.cluster = None

    def __enter__(self):
        return self.run

    def __exit__(self, *exc):
        if self.client:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False

    def run(self, tasks: list, accept, function=None) -> None:
        """Run ``function`` (default :func:`compute_chunk`) on every task, handing each output to
        ``accept`` as it arrives."""
        function = function or compute_chunk
        if not tasks:
            return
        scheduler, workers = self.scheduler, self.workers
        if self.client is None:  # the first round with tasks
            _warm_up(tasks)
            if scheduler not in ("synchronous", "threads"):  # connect first: an unreachable scheduler is one line
                self.client, self.cluster = connect(scheduler, workers, self.timeout, self.named_by, self.security)
                link = getattr(self.client, "dashboard_link", None)
                if self.progress and link:
                    self.log(f"dask dashboard: {link}")
                if scheduler:  # a cluster by address: its workers must run this code
                    checked = check_workers(self.client, code_identity())
                    self.log(f"dask scheduler {scheduler}: {checked} workers run bha {code_identity()[0]} "
                             f"with kernel {code_identity()[1]}")
                    if not checked:
                        self.log(f"dask scheduler {scheduler} has no workers yet: the run waits until one joins "
                                 f"(dask worker {scheduler}); each is checked as it takes a task")
            elif scheduler == "synchronous":
                self.client = False  # warmed up; no client to close
        total = sum(realizations_of(task) for task in tasks)
        # a rare-event level's batches are short and many: the level is logged instead
        bar = Progress(total, enabled=self.progress and function is compute_chunk, log=self.log)
        try:
            if scheduler == "synchronous":
                for task in tasks:
                    accept(function(task))
                    bar.update(realizations_of(task))
                return
            if scheduler == "threads":
                from concurrent.futures import ThreadPoolExecutor, as_completed

                with ThreadPoolExecutor(max_workers=workers or os.cpu_count()) as pool:
                    futures = [pool.submit(function, task) for task in tasks]
                    try:
                        for future in as_completed(futures):
                            output = future.result()
                            accept(output)
                            bar.update(realizations_of(output))
                    finally:
                        for future in futures:
                            future.cancel()
                return
            from dask.distributed import as_completed as dask_completed

            # a part's key names its study (design hash, code), realizations and kind of run; a
            # rare-event batch gets a fresh key from dask
            futures = [self.client.submit(function, task, pure=False, retries=3,
                                          **({"key": task_key(self.identity, task)}
                                             if function is compute_chunk else {})) for task in tasks]
            try:
                for future in dask_completed(futures):
                    output = future.result()
                    accept(output)
                    bar.update(realizations_of(output))
                    future.release()  # the client keeps no result it has written
            finally:
                for future in futures:
                    future.cancel()
        finally:
            bar.close()
