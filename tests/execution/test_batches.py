"""Tasks of several parts (pipeline/execution/batches.py): consecutive chunks share kernel calls, and the
parts they write are the bytes that a task per part writes; a bad part of a task writes none.

The reference bytes (the tiny study with every part its own task) are built once per session."""

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pipeline.execution.batches as batches
import pipeline.stages.simulate as simulate_stage
from pipeline.execution.batches import BatchTask, batch_ranges, split_output
from pipeline.execution.cluster import ClusterError
from pipeline.stages.simulate import task_key
from pipeline.study.load import load_study
from pipeline.execution.worker import ChunkOutput, ChunkTask

from tests.conftest import build_once
from tests.helpers import quiet, run_stage, task_parts, write_study

STUDY = "configs/study-tiny.yaml"


# ---- the grouping -----------------------------------------------------------------------------
def test_one_worker_gathers_small_parts_up_to_the_target():
    ranges = [(64 * k, 64 * k + 63) for k in range(40)]  # 2,560 realizations in parts of 64
    grouped = batch_ranges(ranges, workers=1)
    assert [len(b) for b in grouped] == [8] * 5  # 512 each
    assert [r for b in grouped for r in b] == ranges  # in order, no range split or lost


def test_a_small_round_keeps_two_tasks_per_worker():
    ranges = [(32 * k, 32 * k + 31) for k in range(6)]  # 192 realizations, two workers: >= 48 a task
    assert [len(b) for b in batch_ranges(ranges, workers=2)] == [2, 2, 2]
    # one worker: >= 96 a task
    assert [len(b) for b in batch_ranges(ranges, workers=1)] == [3, 3]


def test_large_parts_stay_alone_and_the_last_task_takes_the_rest():
    assert batch_ranges([(0, 999), (1000, 1999)], workers=1) == [[(0, 999)], [(1000, 1999)]]
    ranges = [(0, 9), (20, 399), (400, 409)]  # gaps between ranges are fine: a sequential round
    assert batch_ranges(ranges, workers=1, target=300) == [[(0, 9), (20, 399)], [(400, 409)]]
    assert batch_ranges(ranges, workers=1, target=1) == [[r] for r in ranges]
    assert batch_ranges([], workers=3) == []


@pytest.mark.parametrize("workers", [0, -2, True, 1.5, "2", None])
def test_bad_worker_counts_are_refused_by_name(workers):
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        batch_ranges([(0, 9)], workers=workers)


@pytest.mark.parametrize("target", [0, -1, False, 2.0])
def test_bad_targets_are_refused_by_name(target):
    with pytest.raises(ValueError, match="target must be a positive integer"):
        batch_ranges([(0, 9)], workers=1, target=target)


def test_a_task_of_several_parts_is_keyed_by_its_ranges():
    rows = pd.DataFrame({"realization": range(10)})
    one = BatchTask(0, 9, rows, {}, {"t_end": 2.0}, parts=((0, 4), (5, 9)))
    other = BatchTask(0, 9, rows, {}, {"t_end": 2.0}, parts=((0, 2), (3, 9)))
    whole = ChunkTask(0, 9, rows, {}, {"t_end": 2.0})
    keys = {task_key("aaaa-code", t) for t in (one, other, whole)}
    assert len(keys) == 3
    assert task_key("aaaa-code", whole) == "chunk-aaaa-code-0-9-fresh"
    assert task_key("aaaa-code", one).startswith("chunk-aaaa-code-0-9-2parts")
    assert task_parts(one) == ((0, 4), (5, 9)) and task_parts(whole) == ((0, 9),)


@pytest.mark.parametrize("options, message", [
    ({"keep_state": True}, "runs fresh and keeps no end states"),
    ({"resume": {"simulation": {"t_end": 1.0}, "groups": []}}, "runs fresh and keeps no end states"),
    ({"parts": ((0, 9),)}, "at least two parts, got 1"),
    ({"parts": ((0, 4), (5, 8))}, "is labelled 0..9"),
    ({"parts": ((0, 4), (6, 9))}, "9 realizations holds 10 rows"),
])
def test_a_batch_that_could_not_be_split_back_is_refused_when_made(options, message):
    rows = pd.DataFrame({"realization": range(10)})
    options = {"parts": ((0, 4), (5, 9)), **options}
    with pytest.raises(ValueError, match=message):
        BatchTask(0, 9, rows, {}, {"t_end": 2.0}, **options)


def test_an_output_whose_rows_are_not_its_parts_is_refused():
    table = pd.DataFrame({"realization": [0, 1, 5, 6]})
    output = ChunkOutput(0, 6, table, None, 1.0)
    parts = ((0, 1), (5, 6))
    assert [(p.first, p.last, len(p.table)) for p in split_output(output, parts)] == [(0, 1, 2), (5, 6, 2)]
    swapped = ChunkOutput(0, 6, table.iloc[[0, 1, 3, 2]], None, 1.0)
    with pytest.raises(ClusterError, match="other rows than realizations 0..1, 5..6"):
        split_output(swapped, parts)
    with pytest.raises(ClusterError, match="other rows than realizations 0..6"):  # not known as a batch
        split_output(output)


# ---- the parts on disk --------------------------------------------------------------------------
def _project(root: Path) -> Path:
    write_study(root)
    return root


def _digests(root: Path) -> dict:
    """sha256 of every results part and trajectory file, by name."""
    return {f"{folder}/{path.name}": hashlib.sha256(path.read_bytes()).hexdigest()
            for folder in ("results", "trajectories") for path in sorted((root / "data" / "tiny" / folder).glob("*.parquet"))}


def _simulate(root: Path, monkeypatch, **options) -> dict:
    monkeypatch.chdir(root)
    if not (root / "data" / "tiny" / "design.parquet").exists():
        assert run_stage("sample", STUDY) == 0
    return simulate_stage.run_simulate(load_study(STUDY), STUDY, progress=False, log=quiet, **options)


@pytest.fixture(scope="session")
def one_task_per_part(tmp_path_factory) -> dict:
    """The tiny study with every part its own task and kernel call: the digests of its parts
    (the reference bytes), built once per session."""
    def build(root: Path) -> dict:
        _project(root)
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(batches, "BATCH_REALIZATIONS", 1)
            calls = []
            original = simulate_stage.compute_chunk
            patch.setattr(simulate_stage, "compute_chunk", lambda task: calls.append(task) or original(task))
            _simulate(root, patch, scheduler="synchronous")
        assert calls and not any(isinstance(task, BatchTask) for task in calls)
        return _digests(root)

    return build_once(tmp_path_factory, "batches-one-task-per-part", build)[1]


def test_batched_parts_are_the_bytes_of_a_task_per_part(tmp_path, monkeypatch, one_task_per_part):
    calls = []
    original = simulate_stage.compute_chunk
    monkeypatch.setattr(simulate_stage, "compute_chunk", lambda task: calls.append(task_parts(task)) or original(task))
    run = _simulate(_project(tmp_path), monkeypatch, scheduler="synchronous")
    assert len(calls) < len(one_task_per_part) and max(len(parts) for parts in calls) > 1  # really batched
    assert _digests(tmp_path) == one_task_per_part
    assert any(name.startswith("trajectories/") for name in one_task_per_part)  # recorded members split too
    assert run["realizations_run"] == sum(last - first + 1 for parts in calls for first, last in parts)
    assert run["tasks_run"] == len(calls) and run["chunks_run"] == len(one_task_per_part_results(one_task_per_part))


def one_task_per_part_results(digests: dict) -> list:
    return [name for name in digests if name.startswith("results/")]


def test_two_threads_batch_otherwise_and_write_the_same_bytes(tmp_path, monkeypatch, one_task_per_part):
    _simulate(_project(tmp_path), monkeypatch, scheduler="threads", workers=2)
    assert _digests(tmp_path) == one_task_per_part


def test_an_interrupted_batched_run_keeps_whole_tasks_and_resumes_to_the_same_bytes(tmp_path, monkeypatch,
                                                                                   one_task_per_part):
    calls = []
    original = simulate_stage.compute_chunk

    def interrupted(task):
        calls.append(task_parts(task))
        if len(calls) > 1:
            raise KeyboardInterrupt
        return original(task)

    root = _project(tmp_path)
    with monkeypatch.context() as patch:
        patch.setattr(simulate_stage, "compute_chunk", interrupted)
        with pytest.raises(KeyboardInterrupt):
            _simulate(root, patch, scheduler="synchronous")
    kept = _digests(root)
    results = [name for name in kept if name.startswith("results/")]
    assert len(results) == len(calls[0]) > 1  # the first task's parts, each whole
    assert all(one_task_per_part[name] == digest for name, digest in kept.items())
    run = _simulate(root, monkeypatch, scheduler="synchronous")
    assert run["finished"] and _digests(root) == one_task_per_part


def test_a_bad_part_of_a_task_writes_no_part_of_it(tmp_path, monkeypatch):
    original = simulate_stage.compute_chunk

    def tampered(task):
        output = original(task)
        if isinstance(task, BatchTask):  # the second part's first row gets another seed
            table = output.table.copy()
            table.loc[task.parts[0][1] - task.parts[0][0] + 1, "seed"] = np.uint64(12345)
            output.table = table
        return output

    monkeypatch.setattr(simulate_stage, "compute_chunk", tampered)
    root = _project(tmp_path)
    with pytest.raises(ClusterError, match="column seed differs"):
        _simulate(root, monkeypatch, scheduler="synchronous")
    assert not list((root / "data" / "tiny" / "results").glob("*.parquet"))
