"""Shared fixtures: default parameters (Table 1/2) in air and mud, scratch projects, and the
finished tiny projects that the pipeline tests share.

A finished project is a tiny study run through the real stages (real numba, the study's own
scheduler) once per test session, whichever xdist worker asks first: the others wait on a file
lock and read the same folder. It is read-only to every test; a test that changes a project
takes a copy (:func:`tests.helpers.copy_project`, the ``*_copy`` fixtures below).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from filelock import FileLock

from pipeline.model import load_params
from tests.helpers import STAGES, copy_project, run_stages, scratch_project, write_study


@pytest.fixture(scope="session")
def air():
    return load_params()


@pytest.fixture(scope="session")
def mud():
    return load_params(medium="mud")


project = scratch_project(
    "study-tiny.yaml", """A scratch project (configs/ with the BHA file and the tiny study) as the current
    directory, so that stages write under tmp_path/data and tmp_path/reports. Nothing is run:
    a refusal that comes before any work is tested here.""")


# ---- finished projects, built once per session ------------------------------------------------
def shared_folder(tmp_path_factory) -> Path:
    """A folder every xdist worker of this session sees (the parent of the workers' own base
    temporary folders; the base folder itself without xdist)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if base.name.startswith("popen-gw") else base


def build_once(tmp_path_factory, key: str, build: Callable[[Path], dict | None]) -> tuple[Path, dict]:
    """The folder ``<shared>/finished/<key>``, made by ``build(folder)`` (run with the folder as
    the current directory) by the first worker that asks, under a file lock; what ``build``
    returns (a JSON-able dict of what only the building process saw) comes back to every worker.

    A build that failed leaves no "done" mark: the next worker to ask builds again, and fails
    with its own message rather than reading half a project.
    """
    root = shared_folder(tmp_path_factory) / "finished"
    root.mkdir(exist_ok=True)
    folder, done = root / key, root / f"{key}.done.json"
    with FileLock(str(root / f"{key}.lock")):
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            with pytest.MonkeyPatch.context() as patch:
                patch.chdir(folder)
                seen = build(folder) or {}
            done.write_text(json.dumps(seen))
        return folder, json.loads(done.read_text())


def finished_project(tmp_path_factory, key: str, base: str = "study-tiny.yaml", edit=None,
                     stages: tuple[str, ...] = STAGES) -> tuple[Path, str]:
    """The study ``tests/data/<base>`` (renamed ``key`` and changed by ``edit`` when an edit is
    given) run through ``stages`` once per session; returns (project folder, study file)."""
    name = key if edit is not None else None
    study_file = f"configs/{key}.yaml" if edit is not None else f"configs/{base}"

    def build(folder: Path) -> dict:
        write_study(folder, base, name=name, edit=edit)
        return run_counting_figures(study_file, stages)

    folder, _ = build_once(tmp_path_factory, f"{key}-{'-'.join(stages)}", build)
    return folder, study_file


def run_counting_figures(study_file: str, stages: tuple[str, ...]) -> dict:
    """Run ``stages``; of the report stage, what only its process sees: how many figures it
    drew (each is queued in :mod:`pipeline.report.cells` and drawn together) and the figures
    it left open (``plt.get_fignums()`` after it, less those open before)."""
    import matplotlib.pyplot as plt

    from pipeline.report import cells

    run_stages(study_file, *[s for s in stages if s != "report"])
    if "report" not in stages:
        return {}
    drawn: list = []
    original = cells._draw_queue

    def counting():
        drawn.extend(make for _, make, _, _ in cells._QUEUE)
        return original()

    already_open = set(plt.get_fignums())  # left by an earlier test of this worker: not the report's
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cells, "_draw_queue", counting)
        run_stages(study_file, "report")
    return {"drawn": len(drawn), "open_figures": [n for n in plt.get_fignums() if n not in already_open]}


def finished_info(tmp_path_factory, key: str, stages: tuple[str, ...] = STAGES) -> dict:
    """What :func:`run_counting_figures` saw when the finished project ``key`` was built."""
    done = shared_folder(tmp_path_factory) / "finished" / f"{key}-{'-'.join(stages)}.done.json"
    return json.loads(done.read_text())


@pytest.fixture(scope="session")
def tiny_finished(tmp_path_factory) -> Path:
    """tests/data/study-tiny.yaml through all four stages (read-only: copy it to change it)."""
    return finished_project(tmp_path_factory, "tiny")[0]


@pytest.fixture(scope="session")
def review_finished(tmp_path_factory) -> Path:
    """tests/data/study-tiny-review.yaml (candidates, precision sampling, an envelope) through
    all four stages (read-only)."""
    return finished_project(tmp_path_factory, "tiny-review", "study-tiny-review.yaml")[0]


@pytest.fixture(scope="session")
def repro_finished(tmp_path_factory) -> Path:
    """tests/data/study-tiny-repro.yaml (sweeps, a regime grid, a time-step audit) through all
    four stages (read-only)."""
    return finished_project(tmp_path_factory, "tinyrepro", "study-tiny-repro.yaml")[0]


@pytest.fixture(scope="session")
def rare_finished(tmp_path_factory) -> Path:
    """tests/data/study-tiny-rare.yaml (subset simulation beside a plain estimate) through all
    four stages (read-only)."""
    return finished_project(tmp_path_factory, "tiny-rare", "study-tiny-rare.yaml")[0]


@pytest.fixture
def tiny_copy(tiny_finished, tmp_path, monkeypatch) -> Path:
    """A private copy of the finished tiny project, as the current directory."""
    copy_project(tiny_finished, tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def review_copy(review_finished, tmp_path, monkeypatch) -> Path:
    """A private copy of the finished tiny review, as the current directory."""
    copy_project(review_finished, tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path
