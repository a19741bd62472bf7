"""The results of `bha simulate` do not depend on how they were computed: the same bits from other
chunk sizes, worker counts and schedulers (threads, a real dask LocalCluster reached by its
address), from a run killed by SIGKILL and resumed; damaged and foreign parts are recomputed, and
analyze refuses results of another design.

The reference is the shared finished tiny project (its own settings: synchronous, chunks of 16);
each test works on a private copy of it."""

import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.stages.simulate import run_simulate
from pipeline.study.load import load_study
from tests.helpers import command, data_columns, edit_study, quiet, read_results, run_stage, store_of

STUDY = "configs/study-tiny.yaml"


def test_results_identical_across_chunking_and_workers(tiny_copy):
    """The finished project's results (synchronous, chunks of 16) again from threads, at other
    chunk sizes and worker counts; another seed draws other collision sequences."""
    store = store_of(STUDY)
    reference = data_columns(read_results(STUDY))
    assert load_study(STUDY).execution.chunk_size == 16 and load_study(STUDY).execution.scheduler == "synchronous"
    study = load_study(STUDY)
    for label, kwargs in {
        "threads, 2 workers, chunks of 7": dict(scheduler="threads", workers=2, chunk_size=7),
        "threads, 1 worker, chunks of 50": dict(scheduler="threads", workers=1, chunk_size=50),
    }.items():
        shutil.rmtree(store.layout.results_dir)
        run_simulate(study, STUDY, progress=False, log=quiet, **kwargs)
        assert data_columns(read_results(STUDY)).equals(reference), label
    # a different seed draws different collision sequences
    other = load_study(STUDY).model_copy(update={"seed": 8})
    from pipeline.model.params import load_params
    from pipeline.study.sampling import build_design

    assert not np.array_equal(build_design(other, load_params(other.bha_path)).seed, store.design.read()[0].seed)


@pytest.mark.slow
def test_results_on_a_local_cluster_by_address_are_the_same(tiny_copy):
    """A dask LocalCluster of 2 worker processes, reached by its address, chunks of 32."""
    from dask.distributed import LocalCluster

    store = store_of(STUDY)
    reference = data_columns(read_results(STUDY))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        shutil.rmtree(store.layout.results_dir)
        run_simulate(load_study(STUDY), STUDY, scheduler=cluster.scheduler_address, chunk_size=32, progress=False,
                     log=quiet)
    assert data_columns(read_results(STUDY)).equals(reference), "LocalCluster by address, 2 workers, chunks of 32"


@pytest.mark.slow
def test_resume_after_sigkill(project):
    """Kill `bha simulate` with SIGKILL after some parts are written; the rerun keeps them
    (same inode and mtime) and the final results equal an uninterrupted run's."""
    def longer(tree):
        tree["simulation"]["t_end"] = 40.0
        tree["execution"]["chunk_size"] = 8

    edit_study(STUDY, longer)
    assert run_stage("sample", STUDY) == 0
    results_dir = Path("data/tiny/results")
    simulate = [*command("bha"), "simulate", "--study", STUDY, "--scheduler", "synchronous", "--no-progress"]
    process = subprocess.Popen(simulate, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(results_dir.glob("part-*.parquet"))) < 2:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    finished = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in results_dir.glob("part-*.parquet")}
    n_chunks = -(-len(pd.read_parquet("data/tiny/design.parquet")) // 8)
    assert 2 <= len(finished) < n_chunks, "the kill must land part-way"

    resumed_run = subprocess.run(simulate, capture_output=True, text=True)
    assert resumed_run.returncode == 0, resumed_run.stderr
    assert "taking over the lock" in resumed_run.stdout  # the killed run left its lock file
    for name, stamp in finished.items():
        path = results_dir / name
        assert (path.stat().st_ino, path.stat().st_mtime_ns) == stamp, f"{name} was recomputed"
    resumed = data_columns(read_results(STUDY))
    shutil.rmtree(results_dir)
    run_simulate(load_study(STUDY), STUDY, scheduler="threads", progress=False, log=quiet)
    assert resumed.equals(data_columns(read_results(STUDY)))


def test_corrupt_and_foreign_parts_are_recomputed(tiny_copy):
    store = store_of(STUDY)
    reference = data_columns(read_results(STUDY))
    parts = sorted(store.layout.results_dir.glob("part-*.parquet"))
    parts[1].write_bytes(parts[1].read_bytes()[:500])  # truncated
    pd.DataFrame({"a": [1]}).to_parquet(parts[2])  # foreign: not written by bha
    messages = []
    run_simulate(load_study(STUDY), STUDY, progress=False, log=messages.append)
    assert any(parts[1].name in m and "unreadable" in m for m in messages), messages
    assert any(parts[2].name in m and "not a results file" in m for m in messages), messages
    assert data_columns(read_results(STUDY)).equals(reference)


def test_analyze_refuses_results_of_another_design(tiny_copy, capsys):
    """The finished results, then the design sampled again with another seed: analyze refuses."""
    edit_study(STUDY, lambda tree: tree.update(seed=9))
    assert run_stage("sample", STUDY) == 0
    capsys.readouterr()
    assert run_stage("analyze", STUDY) == 2
    assert "design" in capsys.readouterr().err
