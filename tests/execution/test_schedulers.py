"""The scheduler a study runs on: --scheduler takes 'threads', 'synchronous' or a dask address and
lists them when given anything else; an address nobody answers, a service that is not dask, or an
address dask cannot parse is refused in one line within the timeout, naming where it came from,
before any part is written; TLS connects with the study's certificates and is refused without."""

from __future__ import annotations

import shutil
import socket
import threading
import time
from pathlib import Path

import pytest

from pipeline.cli.commands import main
from tests.helpers import data_columns, edit_study, one_line_error, read_results, run_stages
from tests.helpers import refused

STUDY = "configs/study-tiny.yaml"


def test_an_unknown_scheduler_word_lists_the_allowed_ones(project, capsys):
    refused(capsys, ["simulate", "--study", STUDY, "--scheduler", "bogus"], "--scheduler", "threads", "synchronous",
            "tcp://")


def test_an_unreachable_scheduler_is_reported_in_one_line_within_seconds(project, capsys):
    run_stages(STUDY, "sample")
    start = time.perf_counter()
    refused(capsys, ["simulate", "--study", STUDY, "--scheduler", "tcp://127.0.0.1:1", "--scheduler-timeout", "2"],
            "--scheduler", "tcp://127.0.0.1:1", "2 s")
    assert time.perf_counter() - start < 15
    assert not list(Path("data/tiny/results").glob("part-*")) if Path("data/tiny/results").exists() else True


# ---- scheduler addresses that are not dask --------------------------------------------------
def _serve(mode: str):
    """A TCP service on loopback that is not dask: silent, or sending garbage; returns its port."""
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
    port, server = _serve(mode)
    try:
        run_stages(STUDY, "sample")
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
    run_stages(STUDY, "sample")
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
@pytest.mark.slow  # a TLS LocalCluster
def test_a_tls_scheduler_is_used_with_the_studys_certificates_and_refused_without(tiny_copy, capsys):
    """A TLS scheduler and worker on loopback (distributed.Security.temporary: a throw-away CA and
    certificates): the study's execution.tls connects and the results equal a synchronous run;
    without TLS settings the same address is refused in one line within the timeout."""
    from distributed import LocalCluster, Security

    reference = data_columns(read_results(STUDY))
    shutil.rmtree("data/tiny/results")
    shutil.rmtree("data/tiny/trajectories")
    security = Security.temporary()
    files = {}
    for name, pem in (("ca_file", security.tls_ca_file), ("cert", security.tls_client_cert),
                      ("key", security.tls_client_key)):
        files[name] = tiny_copy / f"{name}.pem"
        files[name].write_text(pem)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tls://", security=security,
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        capsys.readouterr()
        assert main(["simulate", "--study", STUDY, "--scheduler", address, "--scheduler-timeout", "3",
                     "--no-progress"]) == 2
        err = one_line_error(capsys)
        assert f"--scheduler: {address}: " in err, err
        edit_study(STUDY, lambda tree: tree["execution"].update(tls={key: str(path) for key, path in files.items()}))
        assert main(["simulate", "--study", STUDY, "--scheduler", address, "--no-progress"]) == 0
    assert data_columns(read_results(STUDY)).equals(reference)


def test_tls_files_missing_here_stop_only_the_stage_that_connects(tiny_copy, capsys):
    """A study made on a cluster, analyzed and reported on a laptop without its TLS files."""
    edit_study(STUDY, lambda tree: tree["execution"].update(
        tls={"ca_file": "/nonexistent/ca.pem", "cert": "c.pem", "key": "k.pem"}))
    for stage in ("sample", "analyze", "report"):
        assert main([stage, "--study", STUDY]) == 0, stage
    capsys.readouterr()
    assert main(["simulate", "--study", STUDY, "--scheduler", "tls://127.0.0.1:1", "--no-progress"]) == 2
    err = one_line_error(capsys)
    assert "execution.tls.ca_file" in err and "no such file" in err, err

