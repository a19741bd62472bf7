"""One study's results never become another's (issue 23): task keys carry the design hash and the
code fingerprint, so two studies on one dask scheduler keep their own results; whatever a worker
returns is checked on receipt against the results schema (the rows asked for, the columns and
dtypes, the ranges of valid members) and refused before anything is written; a part on disk that
breaks the schema, digest or not, is refused by analyze and recomputed by simulate."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.model.params import load_params
from pipeline.model.solver import RunSettings, simulate_ensemble
from pipeline.stages import simulate as simulate_stage
from pipeline.stages.simulate import ChunkTask, task_key
from pipeline.store import write_table
from pipeline.store.files import read_table
from pipeline.store.result_schema import QUANTITY_KINDS, SUB_WINDOW_KINDS, result_problem
from tests.helpers import data_columns, one_line_error, read_results, store_of

REPO = Path(__file__).resolve().parents[1]
STUDY = "configs/study-tiny.yaml"


def _stages(*names, study=STUDY):
    for name in names:
        assert main([name, "--study", study, *(["--no-progress"] if name == "simulate" else [])]) == 0, name


# ---- the schema agrees with what the solver writes --------------------------------------------
def test_the_schema_names_every_column_the_solver_writes_with_its_kind():
    settings = RunSettings(t_end=0.2, dt=1e-4, stepping="fixed", sub_windows=4)
    table = simulate_ensemble(load_params(), [np.array([0.3, 1.0])] * 2, settings, threads=1).quantities
    sub = {c for c in table.columns if c.startswith("sw")}
    assert [c for c in table.columns if c not in sub] == list(QUANTITY_KINDS)
    for column, kind in QUANTITY_KINDS.items():
        got = "category" if isinstance(table[column].dtype, pd.CategoricalDtype) else table[column].dtype.kind
        assert got == kind, column
    assert sub == {f"sw{k:02d}_{name}" for k in range(4) for name in SUB_WINDOW_KINDS}


# ---- on receipt: a worker's output is checked before it is written ----------------------------
def _tamper(monkeypatch, edit):
    original = simulate_stage.compute_chunk

    def tampered(task):
        output = original(task)
        if task.first == 0:
            output.table = edit(output.table.copy())
        return output

    monkeypatch.setattr(simulate_stage, "compute_chunk", tampered)


def _set(column, value, where=0):
    def edit(table):
        table.loc[where, column] = value
        return table
    return edit


TAMPERED = {
    "another study's seeds": (_set("seed", np.uint64(12345)), "column seed differs from the design rows asked for"),
    "another parameter": (_set("operation.rpm", 51.0), "column operation.rpm differs"),
    "a missing column": (lambda t: t.drop(columns=["r_max"]), "lacks the column r_max"),
    "an extra column": (lambda t: t.assign(secret=1.0), "has columns no part has: secret"),
    "NaN in an ok member": (_set("r_max", np.nan), "non-finite r_max in a member whose status is ok"),
    "a fraction above 1": (_set("contact_time_fraction", 1.5), "contact_time_fraction outside [0, 1]"),
    "a negative count": (_set("impact_count", -3), "negative impact_count"),
    "a time past t_end": (_set("first_contact_time", 99.0), "first_contact_time outside [0, t_end = 3 s]"),
    "a float count": (lambda t: t.assign(impact_count=t["impact_count"].astype(float)), "impact_count is float64"),
    "a sub-window share above 1": (_set("sw03_contact_share", 2.0), "sw03_contact_share outside [0, 1]"),
}


@pytest.mark.parametrize("label", list(TAMPERED))
def test_a_worker_output_that_breaks_the_schema_is_refused_before_it_is_written(project, monkeypatch, capsys, label):
    edit, rule = TAMPERED[label]
    _stages("sample")
    _tamper(monkeypatch, edit)
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 2
    err = one_line_error(capsys)
    assert "realizations 0..15" in err and rule in err, err
    assert not list(Path("data/tiny/results").glob("part-0000000-*.parquet")), "nothing of it is written"


# ---- on read: a part rewritten with its digest is still refused --------------------------------
@pytest.mark.parametrize("label", ["another study's seeds", "a missing column", "NaN in an ok member",
                                   "a fraction above 1"])
def test_a_rewritten_part_is_refused_by_analyze_and_recomputed_by_simulate(project, capsys, label):
    edit, rule = TAMPERED[label]
    _stages("sample", "simulate")
    reference = data_columns(read_results(STUDY))
    part = sorted(Path("data/tiny/results").glob("part-*.parquet"))[0]
    frame, meta = read_table(part, "results")
    write_table(edit(frame), part, {k: v for k, v in meta.items() if k not in ("digest", "format")})
    capsys.readouterr()
    assert main(["analyze", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert part.name in err and rule in err, err
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"removing data/tiny/results/{part.name}" in out and rule in out
    assert data_columns(read_results(STUDY)).equals(reference)


# ---- task keys ----------------------------------------------------------------------------------
def test_task_keys_name_the_design_the_code_and_the_kind_of_run():
    rows = pd.DataFrame({"realization": [0, 1]})
    fresh = ChunkTask(0, 1, rows, {}, {"t_end": 2.0})
    kept = ChunkTask(0, 1, rows, {}, {"t_end": 2.0}, keep_state=True)
    continued = ChunkTask(0, 1, rows, {}, {"t_end": 3.0}, resume={"simulation": {"t_end": 2.0}, "groups": []})
    keys = {task_key("aaaa-code", fresh), task_key("bbbb-code", fresh), task_key("aaaa-other", fresh),
            task_key("aaaa-code", kept), task_key("aaaa-code", continued)}
    assert len(keys) == 5
    assert task_key("aaaa-code", continued) == "chunk-aaaa-code-0-1-from2"


def test_two_studies_on_one_scheduler_keep_their_own_results(tmp_path_factory):
    """Two tiny studies of the same shape and different seeds, simulated at the same time by two
    `bha simulate` processes against one dask scheduler: each holds its own design's seeds and
    the numbers a local run of it gives (before task keys named the design, the second got the
    first's results under the same keys)."""
    from tests.test_cluster import Cluster

    projects = []
    for seed in (7, 8):
        root = tmp_path_factory.mktemp(f"seed{seed}")
        (root / "configs").mkdir()
        shutil.copy(REPO / "configs" / "bha.yaml", root / "configs" / "bha.yaml")
        text = (REPO / "tests" / "data" / "study-tiny.yaml").read_text()
        text = text.replace("seed: 7", f"seed: {seed}").replace("scheduler: synchronous", "scheduler: null")
        (root / STUDY).write_text(text)
        projects.append(root)
    cluster = Cluster(tmp_path_factory.mktemp("cluster"), projects[0])
    try:
        cluster.add_worker("worker-a")
        cluster.add_worker("worker-b")
        for root in projects:
            subprocess.run([sys.executable, "-m", "pipeline", "sample", "--study", STUDY], cwd=root, check=True,
                           capture_output=True)
        runs = [subprocess.Popen([sys.executable, "-m", "pipeline", "simulate", "--study", STUDY, "--no-progress",
                                  "--scheduler", cluster.address, "--chunk-size", "8"], cwd=root,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for root in projects]
        outputs = [run.communicate(timeout=600)[0] for run in runs]
        assert [run.returncode for run in runs] == [0, 0], outputs
    finally:
        cluster.close()
    frames = []
    for root in projects:
        design = pd.read_parquet(root / "data" / "tiny" / "design.parquet")
        results = pd.concat([pd.read_parquet(p) for p in sorted((root / "data" / "tiny" / "results").glob("*.parquet"))])
        results = results.sort_values("realization").reset_index(drop=True)
        assert np.array_equal(results["seed"].to_numpy(), design["seed"].to_numpy()), "another study's results"
        frames.append(results)
    assert not np.array_equal(frames[0]["seed"].to_numpy(), frames[1]["seed"].to_numpy())
    assert not np.array_equal(frames[0]["r_max"].to_numpy(), frames[1]["r_max"].to_numpy())
    # and the numbers are each study's own: a synchronous local run of the second gives the same
    second = projects[1]
    shutil.rmtree(second / "data" / "tiny" / "results")
    subprocess.run([sys.executable, "-m", "pipeline", "simulate", "--study", STUDY, "--no-progress",
                    "--scheduler", "synchronous"], cwd=second, check=True, capture_output=True)
    local = pd.concat([pd.read_parquet(p) for p in sorted((second / "data" / "tiny" / "results").glob("*.parquet"))])
    pd.testing.assert_frame_equal(local.sort_values("realization").reset_index(drop=True), frames[1])


# ---- scheduler addresses that are not dask --------------------------------------------------
def _serve(mode: str):
    """A TCP service on loopback that is not dask: silent, or sending garbage; returns its port."""
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    held = []

    def loop():
        while True:
            try:
                connection, _ = server.accept()
            except OSError:
                return
            held.append(connection)
            if mode == "garbage":
                connection.sendall(b"\xff\xfe not dask \x00\x01" * 100)
            elif mode == "close":
                connection.close()

    threading.Thread(target=loop, daemon=True).start()
    return server.getsockname()[1], server


@pytest.mark.parametrize("mode, rule", [
    ("silent", "sent no dask handshake within 2 s"),
    ("garbage", "the service sent what dask cannot read"),
    ("close", "closed the connection without a dask handshake"),
])
def test_a_service_that_is_not_dask_is_refused_within_the_timeout(project, capsys, mode, rule):
    import time

    port, server = _serve(mode)
    try:
        _stages("sample")
        capsys.readouterr()
        start = time.monotonic()
        code = main(["simulate", "--study", STUDY, "--scheduler", f"tcp://127.0.0.1:{port}",
                     "--scheduler-timeout", "2", "--no-progress"])
        elapsed = time.monotonic() - start
    finally:
        server.close()
    assert code == 2
    err = one_line_error(capsys)
    assert f"--scheduler: tcp://127.0.0.1:{port}: " in err and rule in err and "command line" in err, err
    assert elapsed < 2 + 8, f"refused after {elapsed:.1f} s, --scheduler-timeout 2"
    assert not list(Path("data/tiny/results").glob("part-*.parquet"))


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:notaport", "tcp://[::1", "tcp://host:99999"])
def test_an_address_dask_cannot_parse_is_one_line_naming_where_it_came_from(project, capsys, address):
    _stages("sample")
    capsys.readouterr()
    assert main(["simulate", "--study", STUDY, "--scheduler", address, "--scheduler-timeout", "2"]) == 2
    err = one_line_error(capsys)
    assert f"--scheduler: {address}: " in err and ("cannot parse" in err or "no dask scheduler answered" in err), err


def test_a_scheduler_address_with_a_trailing_newline_is_refused_at_load(project, capsys):
    text = Path(STUDY).read_text().replace("scheduler: synchronous", 'scheduler: "tcp://127.0.0.1:8786\\n"')
    Path(STUDY).write_text(text)
    assert main(["sample", "--study", STUDY]) == 2
    assert "execution.scheduler" in one_line_error(capsys)


# ---- TLS -----------------------------------------------------------------------------------------
def test_a_tls_scheduler_is_used_with_the_studys_certificates_and_refused_without(project, tmp_path, capsys):
    """A TLS scheduler and worker on loopback (distributed.Security.temporary: a throw-away CA and
    certificates): the study's execution.tls connects and the results equal a synchronous run;
    without TLS settings the same address is refused in one line within the timeout."""
    import yaml
    from distributed import LocalCluster, Security

    _stages("sample", "simulate")
    reference = data_columns(read_results(STUDY))
    shutil.rmtree("data/tiny/results")
    shutil.rmtree("data/tiny/trajectories")
    security = Security.temporary()
    files = {}
    for name, pem in (("ca_file", security.tls_ca_file), ("cert", security.tls_client_cert),
                      ("key", security.tls_client_key)):
        files[name] = tmp_path / f"{name}.pem"
        files[name].write_text(pem)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tls://", security=security,
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        assert main(["simulate", "--study", STUDY, "--scheduler", address, "--scheduler-timeout", "3",
                     "--no-progress"]) == 2
        err = one_line_error(capsys)
        assert f"--scheduler: {address}: " in err, err
        tree = yaml.safe_load(Path(STUDY).read_text())
        tree["execution"]["tls"] = {key: str(path) for key, path in files.items()}
        Path(STUDY).write_text(yaml.safe_dump(tree, sort_keys=False))
        assert main(["simulate", "--study", STUDY, "--scheduler", address, "--no-progress"]) == 0
    assert data_columns(read_results(STUDY)).equals(reference)


def test_tls_files_that_do_not_exist_are_refused_at_load(project, capsys):
    import yaml

    tree = yaml.safe_load(Path(STUDY).read_text())
    tree["execution"]["tls"] = {"ca_file": "/nonexistent/ca.pem", "cert": "c.pem", "key": "k.pem"}
    Path(STUDY).write_text(yaml.safe_dump(tree, sort_keys=False))
    assert main(["sample", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert "execution.tls.ca_file" in err and "no such file" in err, err
