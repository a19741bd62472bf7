"""Fixtures the command-line tests share (their projects are built by :mod:`tests.cli.projects`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.projects import git, write_extend_study, write_kept_files


@pytest.fixture
def extend_project(tmp_path, monkeypatch):
    """The extend study in a scratch project, as the current directory; nothing run."""
    write_extend_study(tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def history(tmp_path, monkeypatch):
    """A repository with two commits of a study's kept files and a DVC-experiment ref on the second."""
    monkeypatch.chdir(tmp_path)
    git("init", "-q")
    Path("README").write_text("x")
    git("add", "-A")
    git("commit", "-qm", "no data yet")
    write_kept_files({"realizations": 100, "rate_ratio_contact": {"c_op": 0.12}}, 0.12)
    git("add", "-A")
    git("commit", "-qm", "first")
    write_kept_files({"realizations": 100, "rate_ratio_contact": {"c_op": 0.3}}, 0.3)
    git("add", "-A")
    git("commit", "-qm", "second")
    git("update-ref", "refs/exps/ab/cdef0123/tame-kite", "HEAD")
    write_kept_files({"realizations": 200, "rate_ratio_contact": {"c_op": 0.3}}, 0.3)  # the workspace, uncommitted
    return tmp_path
