"""The test suite's own machinery, tried as a hostile user would: a finished project is built once
however many ask at once, a build that failed or was interrupted is never read as finished, a
test's copy leaves the shared original alone, the commands the tests start need no PATH, and the
installed numerical packages are the pinned ones the stored reference values were made with."""

from __future__ import annotations

import os
import re
import subprocess
import threading
from importlib.metadata import version
from pathlib import Path

import pytest

from tests.conftest import build_once
from tests.helpers import REPO, command, copy_project, run_stage, stamps, write_study


@pytest.fixture
def factory(tmp_path):
    """A stand-in for pytest's tmp_path_factory whose base folder is ``tmp_path``."""

    class Factory:
        def getbasetemp(self):
            return tmp_path

    return Factory()


def test_two_at_once_build_once_and_both_read_the_same_folder(factory):
    builds, seen = [], []
    started = threading.Barrier(2)

    def build(folder: Path) -> dict:
        builds.append(folder)
        (folder / "made").write_text("once")
        return {"builder": threading.current_thread().name}

    def ask():
        started.wait()
        seen.append(build_once(factory, "twice", build))

    threads = [threading.Thread(target=ask, name=f"asker-{i}") for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(builds) == 1
    assert seen[0] == seen[1] and (seen[0][0] / "made").read_text() == "once"


def test_a_failed_build_is_not_read_as_finished_and_the_next_ask_builds_again(factory):
    def broken(folder: Path) -> None:
        (folder / "half").write_text("half a project")
        raise RuntimeError("the stage failed")

    with pytest.raises(RuntimeError, match="the stage failed"):
        build_once(factory, "broken", broken)

    def good(folder: Path) -> dict:
        assert not (folder / "half").exists(), "the failed build's files were kept"
        (folder / "whole").touch()
        return {"ok": True}

    folder, info = build_once(factory, "broken", good)
    assert info == {"ok": True} and (folder / "whole").exists()


def test_an_interrupted_build_is_built_again_from_nothing(factory):
    def interrupted(folder: Path) -> None:
        (folder / "half").touch()
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_once(factory, "interrupted", interrupted)
    folder, _ = build_once(factory, "interrupted", lambda folder: (folder / "whole").touch())
    assert sorted(p.name for p in folder.iterdir()) == ["whole"]


def test_a_copy_is_private_to_its_test(tiny_finished, tmp_path, monkeypatch):
    before = stamps(tiny_finished / "data" / "tiny" / "results")
    copy = copy_project(tiny_finished, tmp_path / "copy")
    monkeypatch.chdir(copy)
    for part in sorted((copy / "data" / "tiny" / "results").glob("part-*.parquet"))[:2]:
        part.unlink()
    assert run_stage("simulate", "configs/study-tiny.yaml") == 0
    assert stamps(tiny_finished / "data" / "tiny" / "results") == before


def test_write_study_copies_an_unedited_study_byte_for_byte_and_edits_a_named_one(tmp_path):
    plain = write_study(tmp_path)
    assert (tmp_path / plain).read_bytes() == (REPO / "tests" / "data" / "study-tiny.yaml").read_bytes()
    edited = write_study(tmp_path, name="tinyseed", edit=lambda tree: tree.update(seed=99))
    assert edited == "configs/tinyseed.yaml"
    text = (tmp_path / edited).read_text()
    assert "name: tinyseed" in text and "seed: 99" in text


@pytest.mark.parametrize("tool, arguments, answer", [("dvc", ["--version"], r"^\d+\.\d+"),
                                                      ("dask", ["--help"], "Usage"),
                                                      ("bha", ["--help"], "usage: bha")])
def test_the_commands_a_test_starts_need_no_path(tool, arguments, answer):
    """The environment's python called by its path, the environment not activated: every tool
    is found from the interpreter, not from PATH (empty here)."""
    done = subprocess.run(command(tool) + arguments, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PATH": ""})
    assert done.returncode == 0, done.stderr
    assert re.search(answer, done.stdout, re.MULTILINE)


def test_an_unknown_tool_is_refused_by_name():
    with pytest.raises(KeyError, match="chromium"):
        command("chromium")


#: The packages whose versions decide a number of a study (the fingerprint's numpy, numba and
#: llvmlite; the design's mpmath and SALib; the analysis's scipy; the tables' pandas and pyarrow).
NUMERICAL = ("numpy", "numba", "llvmlite", "mpmath", "scipy", "SALib", "pandas", "pyarrow")


def _pins() -> dict[str, str]:
    pins = {}
    for line in (REPO / "constraints.txt").read_text().splitlines():
        name, _, pinned = line.partition("==")
        if pinned:
            pins[name.strip().lower()] = pinned.strip()
    return pins


def test_constraints_pin_every_numerical_package_exactly():
    pins = _pins()
    assert all(name.lower() in pins for name in NUMERICAL), sorted(set(n.lower() for n in NUMERICAL) - set(pins))
    assert all(re.fullmatch(r"\d+(\.\d+)*(\.post\d+)?", pins[name.lower()]) for name in NUMERICAL)


def test_the_installed_numerical_packages_are_the_pinned_ones():
    """The stored reference values and the committed dvc.lock were made with the pinned set: an
    environment installed without constraints.txt fails here, naming the package."""
    pins = _pins()
    assert {name: version(name) for name in NUMERICAL} == {name: pins[name.lower()] for name in NUMERICAL}
