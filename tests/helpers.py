"""Helpers of the tests: where the repository is, the one way to write a study into a scratch
project and the one way to run a stage, the commands a test starts (found from the running
interpreter, never from PATH), a study's store, its results and their data columns."""

from __future__ import annotations

import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from pipeline.store import StudyStore
from pipeline.study.load import load_study

#: The repository root, and the tiny study files the pipeline tests run (tests/data/).
REPO = Path(__file__).resolve().parents[1]
TEST_DATA = REPO / "tests" / "data"

#: The four stages of a study, in order.
STAGES = ("sample", "simulate", "analyze", "report")


# ---- scratch projects ------------------------------------------------------------------------
def scratch_project(base: str, doc: str):
    """A pytest fixture: a scratch project holding the study ``tests/data/<base>`` (:func:`write_study`;
    nothing run) as the current directory, described by ``doc``."""
    import pytest

    @pytest.fixture
    def fixture(tmp_path, monkeypatch):
        write_study(tmp_path, base)
        monkeypatch.chdir(tmp_path)
        return tmp_path

    fixture.__doc__ = doc
    return fixture


def write_study(root: Path, base: str = "study-tiny.yaml", name: str | None = None,
                edit: Callable[[dict], object] | None = None) -> str:
    """Make ``root`` a scratch project: configs/bha.yaml and the study ``tests/data/<base>``,
    renamed ``name`` and changed by ``edit`` (a function of the parsed file) when given.

    Returns the study file relative to ``root`` (``configs/<file>``), as the stages take it.
    An unedited study is copied byte for byte, so its comments and layout reach the stages.
    """
    configs = Path(root) / "configs"
    configs.mkdir(parents=True, exist_ok=True)
    shutil.copy(REPO / "configs" / "bha.yaml", configs / "bha.yaml")
    if edit is None and name is None:
        shutil.copy(TEST_DATA / base, configs / base)
        return f"configs/{base}"
    tree = yaml.safe_load((TEST_DATA / base).read_text())
    if name is not None:
        tree["name"] = name
    if edit is not None:
        edit(tree)
    study_file = f"configs/{name or Path(base).stem}.yaml"
    (Path(root) / study_file).write_text(yaml.safe_dump(tree, sort_keys=False))
    return study_file


def edit_study(study_file: str | Path, edit: Callable[[dict], object]) -> None:
    """Change a study file in place through ``edit`` (a function of the parsed file)."""
    path = Path(study_file)
    tree = yaml.safe_load(path.read_text())
    edit(tree)
    path.write_text(yaml.safe_dump(tree, sort_keys=False))


def setting(path, value) -> Callable[[dict], None]:
    """An edit for :func:`write_study` / :func:`edit_study` that sets the key at ``path`` (a
    sequence of keys, outermost first) to ``value``."""
    def edit(tree):
        node = tree
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


def run_stage(stage: str, study_file: str, *extra: str) -> int:
    """``bha <stage> --study <study_file> [extra]`` in this process (progress bars off), as the
    command line runs it; returns the exit status."""
    from pipeline.cli.commands import main

    quiet_flag = ["--no-progress"] if stage in ("simulate", "extend") and "--no-progress" not in extra else []
    return main([stage, "--study", str(study_file), *quiet_flag, *extra])


def run_stages(study_file: str, *stages: str) -> None:
    """Run ``stages`` (all four when none is given) and assert that each succeeds."""
    for stage in stages or STAGES:
        assert run_stage(stage, study_file) == 0, f"bha {stage} failed for {study_file}"


def copy_project(source: Path, target: Path) -> Path:
    """A copy of the finished project ``source`` at ``target``, for a test that changes it
    (the shared original is read by other tests, on both workers)."""
    shutil.copytree(source, target, symlinks=True, dirs_exist_ok=True)
    return target


# ---- commands a test starts --------------------------------------------------------------------
def command(name: str) -> list[str]:
    """The argv prefix that starts the installed tool ``name`` (dvc, dask, bha) with the
    interpreter running the tests: ``python -m <module>``, so that a test runs wherever the
    package is installed, its environment activated or not."""
    modules = {"dvc": "dvc", "dask": "dask", "bha": "pipeline"}
    return [sys.executable, "-m", modules[name]]

#: Result columns that say how a result was computed, not what it is.
BOOKKEEPING = ["design_hash"]


def store_of(study_file: str) -> StudyStore:
    return StudyStore(load_study(study_file), study_file)


def read_results(study_file: str) -> pd.DataFrame:
    """The complete, verified results of a study (the store refuses anything else); of a
    sequential design, the realizations its rules needed."""
    from pipeline.analysis.review.sequential import results_plan

    store = store_of(study_file)
    design, meta = store.design.read()
    return store.results.read(design, meta["design_hash"], results_plan(store.study, design)).frame


def task_parts(task) -> tuple[tuple[int, int], ...]:
    """The (first, last) ranges of the parts a simulate task computes: a batch's parts, else the
    chunk's own range (how the stage splits a task's output, pipeline.execution.batches.split_output)."""
    return getattr(task, "parts", None) or ((task.first, task.last),)


def data_columns(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=BOOKKEEPING).sort_values("realization").reset_index(drop=True)


def quiet(*args, **kwargs) -> None:
    """A log function that drops the message."""


# ---- the import graph of the pipeline package (for the architecture tests) ----
def pipeline_modules(root):
    """{module name: path} of every module of the package at ``root`` (the folder ``pipeline``)."""
    from pathlib import Path

    root = Path(root)
    modules = {}
    for path in root.rglob("*.py"):
        parts = path.relative_to(root.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = path
    return modules


def direct_imports(path, name, modules):
    """The pipeline modules ``path`` (module ``name``) imports, at module level or in functions."""
    import ast

    from pipeline.store.provenance import imported_names

    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        found |= imported_names(node, package)
    return {t for t in found if t in modules}


def import_closure(start, modules):
    """Every pipeline module importing ``start`` runs: its imports, transitively, and the
    packages above each (importing a.b.c runs a/__init__ and a/b/__init__ first)."""
    seen, stack = set(), [start]
    while stack:
        name = stack.pop()
        if name in seen:
            continue
        seen.add(name)
        parts = name.split(".")
        stack.extend(".".join(parts[:i]) for i in range(1, len(parts)) if ".".join(parts[:i]) in modules)
        stack.extend(direct_imports(modules[name], name, modules))
    return seen


def stamps(folder) -> dict:
    """Each Parquet file of ``folder`` with its inode and mtime: what "not rewritten" means."""
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in Path(folder).glob("*.parquet")}


def one_line_error(capsys) -> str:
    """The command's stderr, asserted to be one line and no traceback."""
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


#: Every refusal is one line of at most this many characters.
MAX_MESSAGE = 400


def refused(capsys, argv, *needles, code=2):
    """Run ``bha argv``; it must exit with ``code`` and print one bounded line holding every needle
    (its whole stderr: no traceback, no usage text). The refusal tests of every folder use it."""
    from pipeline.cli.commands import main

    capsys.readouterr()
    assert main(argv) == code, argv
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert "Traceback" not in captured.err and len(lines) == 1, captured.err
    assert len(lines[0]) <= MAX_MESSAGE, lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def rpm_lattice(low: float, high: float, resolution: float) -> np.ndarray:
    """The study's rpm lattice (``envelope.rpm`` of a study file, :class:`RpmRange`), as the
    envelope's search receives it."""
    from pipeline.study.schema import RpmRange

    return np.array(RpmRange(low=low, high=high, resolution=resolution).points())
