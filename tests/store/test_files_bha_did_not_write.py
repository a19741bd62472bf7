"""Files in a study's folders that bha did not write: left alone, or refused by name, never
deleted, opened or waited on.

What these protect: a user's backup of a part (``part-0000000-0000015.backup.parquet``), a
``part-summary.parquet`` of their own, their own table in ``analysis/`` and CSV in ``plots/``
stay byte for byte through simulate and analyze, and simulate names each; a named pipe or a link
to an endless device where bha reads (a part, an end state, the study's lock, the run log, the
design) is refused in one line naming it, in seconds, instead of hanging or reading until memory
runs out; a lock file that is a link is refused before the link's target is truncated; an end
state crafted to expand to more than bha reads is refused before it is expanded.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.helpers import data_columns, read_results

STUDY = "configs/study-tiny.yaml"
DATA = Path("data/tiny")


def _stage(stage: str, seconds: float = 120) -> subprocess.CompletedProcess:
    """``bha <stage>`` of the tiny study in a process of its own, killed after ``seconds``: a stage
    that waits on a pipe fails the test instead of hanging the suite."""
    return subprocess.run([sys.executable, "-m", "pipeline", stage, "--study", STUDY, "--no-progress"]
                          if stage == "simulate" else [sys.executable, "-m", "pipeline", stage, "--study", STUDY],
                          capture_output=True, text=True, timeout=seconds)


def test_files_of_the_users_beside_bhas_stay_byte_for_byte(tiny_copy):
    reference = data_columns(read_results(STUDY))
    first = sorted((DATA / "results").glob("part-*.parquet"))[0]
    mine = {
        DATA / "results" / f"{first.stem}.backup.parquet": first.read_bytes(),  # bha's metadata, not its name
        DATA / "results" / "part-summary.parquet": None,
        DATA / "results" / "notes.txt": b"what I changed\n",
        DATA / "analysis" / "my-table.parquet": None,
        DATA / "plots" / "my-plot.csv": b"x,y\n1,2\n",
    }
    for path, content in mine.items():
        if content is None:
            pd.DataFrame({"a": [1, 2]}).to_parquet(path)
            mine[path] = path.read_bytes()
        else:
            path.write_bytes(content)
    shutil.rmtree(DATA / "results")  # the held parts go: simulate recomputes them beside the user's files
    (DATA / "results").mkdir()
    for path, content in mine.items():
        path.write_bytes(content)
    done = _stage("simulate")
    assert done.returncode == 0, done.stderr
    for name in (f"{first.stem}.backup.parquet", "part-summary.parquet", "notes.txt"):
        assert f"leaving data/tiny/results/{name} alone" in done.stdout, done.stdout
    assert _stage("analyze").returncode == 0
    for path, content in mine.items():
        assert path.read_bytes() == content, path
    assert data_columns(read_results(STUDY)).equals(reference)


def _first_part() -> Path:
    return sorted((DATA / "results").glob("part-*.parquet"))[0]


def _pipe(path: Path) -> None:
    path.unlink(missing_ok=True)
    os.mkfifo(path)


def _zero(path: Path) -> None:
    path.unlink(missing_ok=True)
    os.symlink("/dev/zero", path)


@pytest.mark.parametrize("where, make, stage, words", [
    ("part", _pipe, "analyze", "is a named pipe, not a regular file"),
    ("part", _zero, "analyze", "is a character device, not a regular file (a link to it)"),
    ("part", _pipe, "simulate", "is a named pipe, not a regular file"),
    ("design", _zero, "simulate", "is a character device, not a regular file (a link to it)"),
    ("end state", _pipe, "simulate", "is a named pipe, not a regular file"),
    ("lock", _pipe, "analyze", "is a named pipe, not the lock file bha writes"),
    ("run log", _pipe, "simulate", "is a named pipe, not a regular file"),
])
def test_a_pipe_or_a_device_where_bha_reads_is_refused_by_name_without_waiting(tiny_copy, where, make, stage, words):
    path = {"part": _first_part(), "design": DATA / "design.parquet", "lock": DATA / ".lock",
            "run log": DATA / "runs.jsonl", "end state": DATA / "end_states" / "states-0000000-0000015.npz"}[where]
    path.parent.mkdir(exist_ok=True)
    make(path)
    done = _stage(stage, seconds=60)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert str(path) in done.stderr and words in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_lock_file_that_is_a_link_is_refused_and_its_target_kept(tiny_copy):
    target = Path("my-notes.txt")
    target.write_text("keep me\n")
    os.symlink(Path("../..") / target, DATA / ".lock")
    done = _stage("analyze", seconds=60)
    assert done.returncode == 2 and "data/tiny/.lock: is a link, not the lock file bha writes" in done.stderr, done.stderr
    assert target.read_text() == "keep me\n"  # taking the lock would have truncated it


def test_an_end_state_that_expands_beyond_the_bound_is_refused_before_it_is_expanded(tiny_copy, monkeypatch):
    """A zip whose one member claims more bytes than an end-state file may hold (4 MiB of zeros
    written under a bound of 1 MiB), as a crafted file would claim gigabytes."""
    from pipeline.store import end_states

    monkeypatch.setattr(end_states, "MAX_END_STATE_BYTES", 1 << 20)
    path = DATA / "end_states" / "states-0000000-0000015.npz"
    path.parent.mkdir(exist_ok=True)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("document.npy", np.zeros(1 << 19).tobytes())  # 4 MiB, a few kB compressed
    path.write_bytes(buffer.getvalue())
    with pytest.raises(ValueError, match=r"expands to 4,194,304 bytes, more than the 1,048,576"):
        end_states.read_end_state_document(path)
