"""What goes wrong while a run runs: a killed dask worker changes nothing, diverged members are
counted and fail a study loudly, two trajectories written to one file at once leave a valid file,
and an interrupted trajectory leaves no partial one."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from pipeline.cli.commands import main
from pipeline.stages.simulate import run_simulate
from pipeline.study.load import load_study
from tests.helpers import command, data_columns, edit_study, quiet, read_results, run_stages, store_of

STUDY = "configs/study-tiny.yaml"


@pytest.mark.slow  # a LocalCluster of worker processes, one of them killed
def test_killed_worker_changes_nothing(project):
    """SIGKILL one LocalCluster worker process mid-study, after it finished a chunk the client
    has not gathered yet: dask recomputes what it lost elsewhere and the results equal those of
    an undisturbed run. (No second client in this process: bha simulate is the only one.)"""
    from dask.distributed import LocalCluster

    edit_study(STUDY, lambda tree: (tree["simulation"].update(t_end=20.0), tree["execution"].update(chunk_size=8)))
    run_stages(STUDY, "sample")
    study = load_study(STUDY)
    results_dir = store_of(STUDY).layout.results_dir
    run_simulate(study, STUDY, scheduler="threads", progress=False, log=quiet)
    reference = data_columns(read_results(STUDY))
    shutil.rmtree(results_dir)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        victim = sorted(nanny.process.process.pid for nanny in cluster.workers.values())[0]

        def kill_when_busy():
            deadline = time.time() + 60
            while time.time() < deadline and len(list(results_dir.glob("part-*.parquet"))) < 1:
                time.sleep(0.05)
            os.kill(victim, signal.SIGKILL)

        killer = threading.Thread(target=kill_when_busy)
        killer.start()
        run_simulate(study, STUDY, scheduler=cluster.scheduler_address, progress=False, log=quiet)
        killer.join()
    with pytest.raises(ProcessLookupError):  # it really died
        os.kill(victim, 0)
    assert data_columns(read_results(STUDY)).equals(reference)


def test_diverged_members_are_counted_and_fail_the_study_loudly(project, capsys):
    """With a penetration bound below any real impact, every member that touches the wall
    fails: the failures table counts them by status and time, and analyze exits 1."""
    edit_study(STUDY, lambda tree: tree["simulation"].update(max_penetration=1e-9))
    run_stages(STUDY, "sample", "simulate")
    results = read_results(STUDY)
    failed = results[results.status != "ok"]
    assert len(failed) > 0 and (failed.status == "penetration").all()
    assert failed.failure_time.notna().all() and (failed.failure_time <= 3.0).all()
    capsys.readouterr()
    assert main(["analyze", "--study", STUDY]) == 1
    err = capsys.readouterr().err
    assert "failed" in err and "max_failed_fraction" in err
    failures = pd.read_parquet("data/tiny/analysis/failures.parquet")
    assert failures.penetration.sum() == len(failed)


# ---- trajectories: concurrent writers, an interrupt ----------------------------------------------
def test_two_trajectories_to_one_file_at_once_leave_a_valid_file(project):
    """Concurrent writers of the same --out: each writes atomically, the file is one of them."""
    argv = [*command("bha"), "trajectory", "--t-end", "2", "--dt", "1e-4", "--out", "data/t.parquet"]
    runs = [subprocess.Popen(argv + ["--seed", str(seed)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            for seed in (1, 2)]
    assert [run.wait(timeout=120) for run in runs] == [0, 0]
    frame = pd.read_parquet("data/t.parquet")
    assert len(frame) == 2 / 1e-4 / 10 + 1
    assert not [p for p in Path("data").iterdir() if ".tmp-" in p.name]


def _cpu_seconds(pid: int) -> float:
    """The user and system CPU time of process ``pid`` so far (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime


@pytest.mark.slow  # the kernel's call runs to its end before the interrupt is acted on: 10 s to a minute
def test_an_interrupted_trajectory_leaves_no_partial_file(project):
    # fixed steps over 1,500 s: about 10 s in the kernel here, so the interrupt after 5 s of the
    # child's CPU time (its start takes about 3) lands mid-run (adaptive steps finish a 400 s run
    # in well under a second); the kernel does not see the signal, Python acts on it when the
    # kernel returns, before anything is written. CPU time, not wall time: on a loaded machine
    # 4 s of wall time can end inside the interpreter's start, before bha handles an interrupt.
    argv = [*command("bha"), "trajectory", "--t-end", "1500", "--dt", "1e-4", "--every", "1000",
            "--stepping", "fixed", "--out", "data/long.parquet"]
    # SIGINT at its default in the child: a run started in the background (nohup, &) inherits
    # it ignored, and Python then never raises KeyboardInterrupt
    run = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while _cpu_seconds(run.pid) < 5 and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    run.send_signal(signal.SIGINT)
    err = run.communicate(timeout=180)[1]  # the kernel finishes its call first: ~10 s alone, a minute loaded
    assert run.returncode == 130
    assert "bha: interrupted: finished files are kept" in err, err  # mid-run, not while starting
    assert not Path("data/long.parquet").exists()
    assert not [p for p in Path("data").iterdir() if ".tmp-" in p.name] if Path("data").exists() else True
