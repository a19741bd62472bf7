"""The simulate stage: design chunks -> kernel -> one Parquet part per chunk, through dask.

Chunk k holds design rows [k c, (k + 1) c) for chunk size c. Each chunk is one dask task that
rebuilds its members' parameters and collision sequences from the design (nothing random is
drawn here that the design does not fix), runs the kernel on one thread, and writes
``results/part-0000k.parquet`` (design columns + per-realization quantities + status) and, for
recorded members, ``trajectories/trajectories-0000k.parquet``, each atomically (temporary name, then
rename). A rerun skips every part that is complete and valid (readable, same design hash, same
realizations) and recomputes the rest, so an interrupted study resumes without losing finished
work. A member's numbers do not depend on its chunk, the chunk size, the worker or the
scheduler, so the results are the same bit for bit however the study is split.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from .io import read_metadata, write_parquet
from .model.params import MEDIUM_PRESETS, BhaParams, load_params, with_overrides
from .model.solver import RunSettings, simulate_ensemble
from .sampling import DESIGN_COLUMNS, phases_from_seed

PART_PATTERN = "part-{:05d}.parquet"
TRAJECTORY_PATTERN = "trajectories-{:05d}.parquet"


def design_hash(design: pd.DataFrame, study_dict: dict, base_params: BhaParams) -> str:
    """A digest of everything that decides the results: the design rows, the simulation
    settings and the base BHA parameters (not the execution or analysis options)."""
    digest = hashlib.sha256()
    digest.update(pd.util.hash_pandas_object(design, index=False).to_numpy().tobytes())
    digest.update(json.dumps(study_dict["simulation"], sort_keys=True).encode())
    digest.update(json.dumps(base_params.to_dict(), sort_keys=True, default=str).encode())
    return digest.hexdigest()[:16]


def run_settings(study_dict: dict) -> RunSettings:
    sim = study_dict["simulation"]
    return RunSettings(t_end=sim["t_end"], dt=sim["dt"], burn_in=sim["burn_in"],
                       max_penetration=sim["max_penetration"], record_every=sim["record_every"])


@dataclass(frozen=True)
class ChunkTask:
    """What one dask task needs: plain data only, so it pickles to any worker."""

    index: int
    rows: pd.DataFrame
    study: dict
    base_params: dict  # BHA dotted keys of the base configuration
    out_dir: str
    trajectories_dir: str
    design_hash: str


def member_params(base: BhaParams, row: pd.Series, parameter_columns: list[str]) -> BhaParams:
    """A design row's parameters: base config, then its medium preset, then its own values."""
    overrides = dict(MEDIUM_PRESETS[row["medium"]])
    overrides.update({key: row[key] for key in parameter_columns})
    return with_overrides(base, overrides, source=f"design row {row['realization']}")


def run_chunk(task: ChunkTask) -> dict:
    """Simulate one chunk and write its parts; returns timing and counts (runs on a worker)."""
    from .model.params import params_from_tree

    tree: dict[str, dict] = {}
    for key, value in task.base_params.items():
        section, name = key.split(".")
        tree.setdefault(section, {})[name] = value
    base = params_from_tree(tree, "base configuration")
    rows = task.rows
    parameter_columns = [c for c in rows.columns if c not in DESIGN_COLUMNS]
    cache: dict[tuple, BhaParams] = {}
    members, phases = [], []
    settings = run_settings(task.study)
    for _, row in rows.iterrows():
        key = (row["medium"], *(row[c] for c in parameter_columns))
        if key not in cache:
            cache[key] = member_params(base, row, parameter_columns)
        params = cache[key]
        members.append(params)
        phases.append(phases_from_seed(row["seed"], settings.t_end, params.excitation_collision_frequency))
    record = np.flatnonzero(rows["record"].to_numpy())
    dts = rows["dt"].to_numpy()
    pieces = []
    trajectories = {}
    start = time.perf_counter()
    for dt in np.unique(dts):  # one kernel call per time step (only the dt audit mixes them)
        index = np.flatnonzero(dts == dt)
        step_settings = RunSettings(t_end=settings.t_end, dt=float(dt), burn_in=settings.burn_in,
                                    max_penetration=settings.max_penetration,
                                    record_every=max(1, int(round(settings.record_every * settings.dt / dt))))
        recorded = set(int(i) for i in record)
        local_record = [k for k, i in enumerate(index) if int(i) in recorded]
        result = simulate_ensemble([members[i] for i in index], [phases[i] for i in index], step_settings,
                                   record=local_record, threads=1)
        pieces.append(result.quantities.set_axis(index))
        for k in local_record:
            trajectories[int(index[k])] = result.trajectories[k]
    kernel_seconds = time.perf_counter() - start

    quantities = pd.concat(pieces).sort_index().reset_index(drop=True)
    table = pd.concat([rows.reset_index(drop=True), quantities], axis=1)
    table["chunk"] = np.int64(task.index)
    table["design_hash"] = task.design_hash
    metadata = {"kind": "results", "design_hash": task.design_hash, "chunk": task.index,
                "realizations": [int(r) for r in rows["realization"]], "kernel_seconds": kernel_seconds}
    out_dir = Path(task.out_dir)
    if len(record):
        frames = []
        for position in record:
            frame = trajectories[int(position)].copy()
            for column in ("realization", "scenario", "replicate"):
                frame.insert(0, column, rows.iloc[position][column])
            frames.append(frame)
        write_parquet(pd.concat(frames, ignore_index=True), Path(task.trajectories_dir) / TRAJECTORY_PATTERN.format(task.index),
                      {"kind": "trajectories", "design_hash": task.design_hash, "chunk": task.index})
    # the part is written last: its presence marks the chunk complete
    write_parquet(table, out_dir / PART_PATTERN.format(task.index), metadata)
    return {"chunk": task.index, "rows": len(rows), "kernel_seconds": kernel_seconds}


def part_is_valid(path: Path, realizations: list[int], expected_hash: str, trajectories: Path | None) -> str | None:
    """None if the part at ``path`` is complete and belongs to this design, else the reason."""
    if not path.exists():
        return "missing"
    try:
        meta = read_metadata(path)
        parquet = pq.ParquetFile(path)
        n_rows = parquet.metadata.num_rows
    except Exception as exc:  # truncated, not Parquet at all, unreadable
        return f"unreadable ({type(exc).__name__})"
    if meta.get("kind") != "results":
        return "not a results part"
    if meta.get("design_hash") != expected_hash:
        return f"design hash {meta.get('design_hash')} != {expected_hash}"
    if meta.get("realizations") != realizations or n_rows != len(realizations):
        return "rows do not match the design chunk"
    if trajectories is not None and not trajectories.exists():
        return "trajectories missing"
    return None


def plan_chunks(design: pd.DataFrame, chunk_size: int) -> list[pd.DataFrame]:
    return [design.iloc[start:start + chunk_size] for start in range(0, len(design), chunk_size)]


def _client(scheduler: str | None, workers: int | None):
    """A dask client: an existing cluster by address, or a LocalCluster on this machine."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    n_workers = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster), cluster


def simulate_study(study, design: pd.DataFrame, *, scheduler: str | None = None, workers: int | None = None,
                   chunk_size: int | None = None, progress: bool = True, log=print) -> dict:
    """Run every chunk that is not already complete; returns the run summary.

    ``scheduler``: None (a dask LocalCluster on all cores, or the study's
    ``execution.scheduler``), the address of a running dask.distributed scheduler
    (``tcp://host:8786``), ``"threads"`` (a thread pool in this process; the kernel releases
    the GIL) or ``"synchronous"`` (one chunk after the other, for debugging).
    """
    from .study import study_as_dict

    study_dict = study_as_dict(study)
    base = load_params(study.bha_path)
    expected_hash = design_hash(design, study_dict, base)
    scheduler = scheduler if scheduler is not None else study.execution.scheduler
    workers = workers if workers is not None else study.execution.workers
    chunk_size = chunk_size or study.execution.chunk_size
    out_dir = study.results_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    trajectories_dir = study.trajectories_dir
    trajectories_dir.mkdir(parents=True, exist_ok=True)

    chunks = plan_chunks(design, chunk_size)
    pending, reasons = [], {}
    for index, rows in enumerate(chunks):
        trajectories = trajectories_dir / TRAJECTORY_PATTERN.format(index) if rows["record"].any() else None
        reason = part_is_valid(out_dir / PART_PATTERN.format(index), [int(r) for r in rows["realization"]],
                               expected_hash, trajectories)
        if reason is not None:
            pending.append(index)
            if reason != "missing":
                reasons[index] = reason
    for folder, pattern in ((out_dir, PART_PATTERN), (trajectories_dir, TRAJECTORY_PATTERN)):
        for leftover in folder.glob(".*.tmp-*"):  # a write interrupted before its rename
            leftover.unlink()
        planned = {pattern.format(i) for i in range(len(chunks))}
        for stale in sorted(folder.iterdir()):
            if stale.is_file() and stale.name not in planned:
                log(f"removing {folder.name}/{stale.name}: not part of the current chunking")
                stale.unlink()
    for index, reason in reasons.items():
        log(f"recomputing {PART_PATTERN.format(index)}: {reason}")
        (out_dir / PART_PATTERN.format(index)).unlink(missing_ok=True)
        (trajectories_dir / TRAJECTORY_PATTERN.format(index)).unlink(missing_ok=True)
    log(f"{len(chunks)} chunks of up to {chunk_size} realizations: {len(chunks) - len(pending)} complete, {len(pending)} to run")

    base_dict = base.to_dict()
    tasks = [ChunkTask(i, chunks[i], study_dict, base_dict, str(out_dir), str(trajectories_dir), expected_hash) for i in pending]
    start = time.perf_counter()
    summaries = _execute(tasks, scheduler, workers, progress)
    wall = time.perf_counter() - start
    run = {
        "design_hash": expected_hash,
        "chunks": len(chunks),
        "chunks_run": len(pending),
        "chunk_size": chunk_size,
        "realizations": int(len(design)),
        "realizations_run": int(sum(s["rows"] for s in summaries)),
        "wall_seconds": wall,
        "kernel_seconds": float(sum(s["kernel_seconds"] for s in summaries)),
        "scheduler": scheduler or "LocalCluster",
        "workers": workers or os.cpu_count(),
    }
    (study.data_dir / "simulate.json").write_text(json.dumps(run, indent=2))
    return run


def _warm_up() -> None:
    """Compile the kernel (or load it from numba's cache) once here, before workers start, so
    that they load the cached machine code instead of each compiling it."""
    simulate_ensemble(load_params(), [np.array([1.0])], RunSettings(t_end=1e-3, dt=1e-4), threads=1)


def _execute(tasks: list[ChunkTask], scheduler: str | None, workers: int | None, progress: bool) -> list[dict]:
    if not tasks:
        return []
    from tqdm import tqdm

    _warm_up()
    bar = tqdm(total=len(tasks), desc="chunks", unit="chunk", disable=not progress)
    summaries = []
    if scheduler in ("threads", "synchronous"):
        if scheduler == "synchronous":
            for task in tasks:
                summaries.append(run_chunk(task))
                bar.update()
        else:
            from concurrent.futures import ThreadPoolExecutor, as_completed

            with ThreadPoolExecutor(max_workers=workers or os.cpu_count()) as pool:
                futures = [pool.submit(run_chunk, task) for task in tasks]
                for future in as_completed(futures):
                    summaries.append(future.result())
                    bar.update()
        bar.close()
        return summaries
    from dask.distributed import as_completed

    client, cluster = _client(scheduler, workers)
    try:
        futures = [client.submit(run_chunk, task, pure=False, retries=3, key=f"chunk-{task.index}") for task in tasks]
        for future in as_completed(futures):
            summaries.append(future.result())
            bar.update()
    finally:
        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return summaries


def read_results(study, design: pd.DataFrame | None = None) -> pd.DataFrame:
    """All result parts of a study as one DataFrame; refuses parts from another design."""
    from .model.params import ConfigError

    parts = sorted(study.results_dir.glob("part-*.parquet"))
    if not parts:
        raise ConfigError(str(study.results_dir), "holds no results: run `bha simulate` first", "analysis")
    frames = [pd.read_parquet(path) for path in parts]
    results = pd.concat(frames, ignore_index=True).sort_values("realization").reset_index(drop=True)
    if design is not None:
        hashes = set(results["design_hash"].unique())
        if len(hashes) != 1:
            raise ConfigError(str(study.results_dir), f"mixes results of several designs {sorted(hashes)}", "analysis")
        if len(results) != len(design) or not np.array_equal(results["realization"].to_numpy(), design["realization"].to_numpy()):
            raise ConfigError(str(study.results_dir), f"holds {len(results)} realizations, the design has {len(design)}: run `bha simulate`", "analysis")
    return results


def read_trajectories(study) -> pd.DataFrame:
    parts = sorted(study.trajectories_dir.glob("trajectories-*.parquet"))
    if not parts:
        return pd.DataFrame(columns=["realization", "scenario", "replicate", "t", "x", "y", "vx", "vy", "r", "theta", "whirl_speed", "phi"])
    return pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
