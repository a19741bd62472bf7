"""A real dask cluster whose workers do not share the client's disk: a separate ``dask scheduler``
and ``dask worker`` processes started from another, empty working directory, each under a mount
namespace whose view of the client's ``data/`` is an empty tmpfs where this machine allows one
(``unshare --mount``). Every part lands on the client, bit-identical to a LocalCluster run; a
worker killed in the middle of the study is survived; a worker of other simulation code is
refused with exit 2 naming it, before the run and when it joins during one."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline.execution.cluster import SCHEDULER_VARIABLE, code_identity, scheduler_address
from pipeline.model.params import ConfigError
from pipeline.stages.simulate import run_simulate
from pipeline.study.load import load_study
from tests.helpers import REPO, command, data_columns, edit_study, quiet, read_results, run_stage, store_of

STUDY = "configs/study-tiny.yaml"
START_TIMEOUT = 60.0  # s: a scheduler or worker process that is not up by then is a failure


def _unshare_works() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "--mount", "sh", "-c", "mount -t tmpfs tmpfs /mnt"], capture_output=True)
    return probe.returncode == 0


UNSHARE = _unshare_works()


def _wait(predicate, what: str, timeout: float = START_TIMEOUT):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"{what} did not happen within {timeout:g} s")


class Cluster:
    """A ``dask scheduler`` and its ``dask worker`` processes, each a process of its own."""

    def __init__(self, root: Path, project: Path):
        self.root, self.project = root, project
        self.processes: list[subprocess.Popen] = []
        self.workers: dict[str, subprocess.Popen] = {}
        scheduler_file = root / "scheduler.json"
        self.scheduler = self._spawn([*command("dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                      "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file)],
                                     root, "scheduler")
        self.address = _wait(lambda: scheduler_file.exists() and json.loads(scheduler_file.read_text() or "{}")
                             .get("address"), "the scheduler's start")

    def _spawn(self, command: list[str], cwd: Path, name: str, env: dict | None = None, private_data: bool = False):
        if private_data and UNSHARE:  # this process's view of the client's data/ is an empty tmpfs
            (self.project / "data").mkdir(exist_ok=True)
            command = ["unshare", "--mount", "sh", "-c",
                       f"mount -t tmpfs tmpfs '{self.project / 'data'}' && exec \"$@\"", "sh", *command]
        log = open(self.root / f"{name}.log", "wb")
        process = subprocess.Popen(command, cwd=cwd, stdout=log, stderr=subprocess.STDOUT,
                                   env={**os.environ, **(env or {})}, start_new_session=True)
        self.processes.append(process)
        return process

    def add_worker(self, name: str, env: dict | None = None) -> None:
        """A worker from its own empty working directory (no configs, no data)."""
        home = self.root / name
        home.mkdir()
        before = set(self.worker_addresses())
        self.workers[name] = self._spawn(
            [*command("dask"), "worker", self.address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
             "--local-directory", str(home / "scratch"), "--name", name], home, name, env, private_data=True)
        _wait(lambda: set(self.worker_addresses()) - before, f"worker {name} joining")

    def worker_addresses(self) -> list[str]:
        from dask.distributed import Client

        with Client(self.address, timeout=10) as client:
            return list(client.scheduler_info()["workers"])

    def kill(self, name: str) -> None:
        os.killpg(self.workers[name].pid, signal.SIGKILL)

    def close(self) -> None:
        for process in self.processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
        for process in self.processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)


@pytest.fixture
def cluster(project, tmp_path_factory):
    made = Cluster(tmp_path_factory.mktemp("cluster"), project)
    yield made
    made.close()


def _longer_study(t_end: float = 12.0, chunk_size: int = 8) -> None:
    """The tiny study with longer runs and smaller chunks, on no scheduler of its own."""
    def edit(tree):
        tree["simulation"]["t_end"] = t_end
        tree["execution"].update(chunk_size=chunk_size, scheduler=None)

    edit_study(STUDY, edit)


@pytest.mark.slow  # separate dask processes and a LocalCluster
def test_workers_without_the_clients_disk_return_every_part(project, cluster, monkeypatch):
    _longer_study()
    cluster.add_worker("worker-a")
    cluster.add_worker("worker-b")
    assert run_stage("sample", STUDY) == 0
    run_simulate(load_study(STUDY), STUDY, workers=2, progress=False, log=quiet)  # a LocalCluster
    reference = data_columns(read_results(STUDY))
    shutil.rmtree(store_of(STUDY).layout.results_dir)
    shutil.rmtree(store_of(STUDY).layout.trajectories_dir)

    # the scheduler from the environment (the study file names none); a worker dies mid-study
    monkeypatch.setenv(SCHEDULER_VARIABLE, cluster.address)
    store = store_of(STUDY)
    killed = []

    def log(message: str) -> None:
        if not killed and store.layout.results_dir.is_dir() and len(list(store.layout.results_dir.glob("part-*.parquet"))) >= 2:
            cluster.kill("worker-a")
            killed.append(message)

    run = run_simulate(load_study(STUDY), STUDY, progress=True, log=log)
    assert killed, "the study ended before a worker could be killed"
    assert run["scheduler"] == cluster.address and run["finished"]
    parts = sorted(store.layout.results_dir.glob("part-*.parquet"))
    assert len(parts) == run["chunks_run"] == -(-len(reference) // 8)  # every chunk on the client
    assert data_columns(read_results(STUDY)).equals(reference)
    trajectories = sorted(store.layout.trajectories_dir.glob("*.parquet"))
    assert trajectories, "the recorded members' trajectories came back too"
    if UNSHARE:  # the workers saw an empty data/: nothing of theirs is on the client's disk
        assert not list((cluster.root / "worker-a").rglob("*.parquet"))


@pytest.mark.slow  # separate dask processes
def test_a_worker_of_other_code_is_refused_before_and_during_a_run(project, cluster, tmp_path, capsys):
    _longer_study(t_end=6.0, chunk_size=4)
    # a copy of the package whose kernel differs by one statement: another kernel fingerprint
    other = tmp_path / "other-code"
    shutil.copytree(REPO / "pipeline", other / "pipeline", ignore=shutil.ignore_patterns("__pycache__"))
    kernel = other / "pipeline" / "model" / "kernel" / "forces.py"
    kernel.write_text(kernel.read_text() + "\nOTHER_CODE = 1\n")
    other_env = {"PYTHONPATH": str(other)}
    assert run_stage("sample", STUDY) == 0

    cluster.add_worker("good")
    cluster.add_worker("stale", env=other_env)
    status = run_stage("simulate", STUDY, "--scheduler", cluster.address)
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1
    assert "1 of 2 dask workers run other code" in err and code_identity()[1] in err
    assert not list(store_of(STUDY).layout.results_dir.glob("part-*.parquet"))  # refused before any task

    # the stale worker leaves; the run starts on the good one and a stale worker joins mid-run
    cluster.kill("stale")
    _wait(lambda: len(cluster.worker_addresses()) == 1, "the stale worker leaving")
    joined = []

    def log(message: str) -> None:
        if not joined and "simulated" in message:
            cluster.add_worker("late", env=other_env)
            cluster.kill("good")  # only the late worker is left to take the remaining tasks
            joined.append(message)

    study = load_study(STUDY)
    with pytest.raises(Exception) as caught:
        run_simulate(study, STUDY, scheduler=cluster.address, progress=True, log=log)
    assert type(caught.value).__name__ == "ClusterError" and "runs bha" in str(caught.value)
    assert "late" in str(caught.value) or "tcp://" in str(caught.value)
    # what the good worker finished is on the client, verified; nothing of the stale code is
    scan = store_of(STUDY).results.scan(*_design(study))
    assert not scan.rejected


def _design(study):
    store = store_of(STUDY)
    design, meta = store.design.read()
    return design, meta["design_hash"]


def test_the_scheduler_address_comes_from_the_command_line_the_study_file_or_the_environment(monkeypatch):
    monkeypatch.setenv(SCHEDULER_VARIABLE, "tcp://10.0.0.1:8786")
    assert scheduler_address("tcp://a:1", "tcp://b:2") == ("tcp://a:1", "--scheduler")
    assert scheduler_address(None, "tcp://b:2") == ("tcp://b:2", "execution.scheduler")
    assert scheduler_address(None, None) == ("tcp://10.0.0.1:8786", SCHEDULER_VARIABLE)
    monkeypatch.setenv(SCHEDULER_VARIABLE, "  ")
    assert scheduler_address(None, None) == (None, "execution.scheduler")
    monkeypatch.setenv(SCHEDULER_VARIABLE, "not an address")
    with pytest.raises(ConfigError) as caught:
        scheduler_address(None, None)
    assert caught.value.key == SCHEDULER_VARIABLE and "tcp://host:8786" in caught.value.rule


def test_an_unreachable_scheduler_from_the_environment_is_one_line(project, monkeypatch, capsys):
    _longer_study(t_end=3.0)
    assert run_stage("sample", STUDY) == 0
    monkeypatch.setenv(SCHEDULER_VARIABLE, "tcp://127.0.0.1:9")  # the discard port: nothing answers
    status = run_stage("simulate", STUDY, "--scheduler-timeout", "2")
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1
    assert SCHEDULER_VARIABLE in err and "tcp://127.0.0.1:9" in err
    assert np.size(list(store_of(STUDY).layout.results_dir.glob("part-*"))) == 0
