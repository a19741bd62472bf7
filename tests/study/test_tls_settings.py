"""``execution.tls`` checked where a connection is made, by its key.

What these protect: files that are missing, not PEM (a CA, a certificate, a key, or a key of
another certificate) or an encrypted key are refused by simulate on a tls:// scheduler with the
key's name before it connects (instead of "no dask scheduler answered", or OpenSSL's passphrase
prompt), while sample, analyze and report, which connect to nothing, run on a machine without the
files; TLS files with a tcp:// scheduler or a LocalCluster (no tls:// address from the study or
--scheduler) are refused by simulate before it connects or runs anything; valid files pass.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.cli.commands import main
from tests.helpers import edit_study, one_line_error, run_stage

STUDY = "configs/study-tiny.yaml"


@pytest.fixture(scope="module")
def pems(tmp_path_factory):
    """Two throw-away TLS identities (distributed.Security.temporary) as PEM files."""
    from distributed import Security

    folder = tmp_path_factory.mktemp("pems")
    out = {}
    for who in ("a", "b"):
        security = Security.temporary()
        for name, pem in (("ca", security.tls_ca_file), ("cert", security.tls_client_cert),
                          ("key", security.tls_client_key)):
            path = folder / f"{who}-{name}.pem"
            path.write_text(pem)
            out[f"{who}-{name}"] = str(path)
    junk = folder / "junk.pem"
    junk.write_text("this is not a certificate\n")
    out["junk"] = str(junk)
    from cryptography.hazmat.primitives import serialization

    key = serialization.load_pem_private_key(Path(out["a-key"]).read_bytes(), password=None)
    encrypted = folder / "a-key-encrypted.pem"
    encrypted.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                            serialization.BestAvailableEncryption(b"secret")))
    out["a-key-encrypted"] = str(encrypted)
    out["missing"] = str(folder / "no-such.pem")
    return out


def _tls(pems, ca="a-ca", cert="a-cert", key="a-key", scheduler=None):
    def edit(tree):
        tree["execution"].update(tls={"ca_file": pems[ca], "cert": pems[cert], "key": pems[key]},
                                 scheduler=scheduler)
    return edit


@pytest.mark.parametrize("files, key, words", [
    (dict(ca="junk"), "execution.tls.ca_file", "is not a PEM certificate authority"),
    (dict(cert="junk"), "execution.tls.key", "are not a PEM certificate and its private key"),
    (dict(key="junk"), "execution.tls.key", "are not a PEM certificate and its private key"),
    (dict(key="b-key"), "execution.tls.key", "KEY_VALUES_MISMATCH"),
    (dict(key="a-key-encrypted"), "execution.tls.key", "is an encrypted private key"),
    (dict(ca="missing"), "execution.tls.ca_file", "no such file"),
])
def test_bad_files_are_refused_by_key_where_a_connection_is_made(project, capsys, pems, files, key, words):
    edit_study(STUDY, _tls(pems, **files))
    assert main(["sample", "--study", STUDY]) == 0  # sample connects to nothing
    capsys.readouterr()
    # a closed port: the check comes before any connection (and no prompt: stdin is not read)
    assert main(["simulate", "--study", STUDY, "--scheduler", "tls://127.0.0.1:1", "--no-progress"]) == 2
    err = one_line_error(capsys)
    assert key in err and words in err and STUDY in err, err
    assert not list(Path("data/tiny").glob("results/part-*"))


def test_tls_with_a_tcp_scheduler_is_refused_before_connecting(project, capsys, pems):
    # the scheduler may come from --scheduler, so the run decides; it refuses before any connection
    edit_study(STUDY, _tls(pems, scheduler="tcp://127.0.0.1:1"))
    assert run_stage("sample", STUDY) == 0
    capsys.readouterr()
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 2
    err = one_line_error(capsys)
    assert "execution.tls" in err and "the scheduler tcp://127.0.0.1:1" in err and "tls://" in err, err
    assert "not a dask scheduler" not in err and "answered" not in err


def test_tls_with_a_local_cluster_is_refused_by_simulate_before_it_runs(project, capsys, pems):
    edit_study(STUDY, _tls(pems))
    assert run_stage("sample", STUDY) == 0  # valid files load
    capsys.readouterr()
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 2
    err = one_line_error(capsys)
    assert "execution.tls" in err and "LocalCluster" in err, err
    assert not list(Path("data/tiny").glob("results/part-*"))
    assert main(["simulate", "--study", STUDY, "--scheduler", "tcp://127.0.0.1:1", "--no-progress"]) == 2
    assert "the scheduler tcp://127.0.0.1:1" in one_line_error(capsys)
