"""The one atomic-write helper every writer of the project's files goes through: a reader sees the
old file or the whole new one, never part of one; a write that fails, is interrupted or races
another leaves no temporary behind and the old file as it was."""

import multiprocessing
import os
import threading

import pytest

from pipeline.store.atomic import TEMPORARY_MARK, atomic_path, write_atomic


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if TEMPORARY_MARK in p.name)


def test_text_is_utf8_bytes_are_bytes_and_the_mode_is_set(tmp_path):
    write_atomic(tmp_path / "a.txt", "Ω = 45 rpm\n", mode=0o640)
    assert (tmp_path / "a.txt").read_bytes() == "Ω = 45 rpm\n".encode()
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
    write_atomic(tmp_path / "b.bin", b"\x00\xff", fsync=False)
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\xff"
    assert leftovers(tmp_path) == []


def test_a_writer_that_raises_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "metrics.json"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="disk full"):
        with atomic_path(target, fsync=True) as temporary:
            temporary.write_text("half of the new")
            raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert leftovers(tmp_path) == []


def test_an_interrupt_mid_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "study.yaml"
    target.write_text("t_end: 60\n")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target, fsync=False) as temporary:
            temporary.write_text("t_end: 1")
            raise KeyboardInterrupt
    assert target.read_text() == "t_end: 60\n"
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("bad", ["a folder", "under a file"])
def test_a_target_that_cannot_be_a_file_is_refused_and_nothing_is_left(tmp_path, bad):
    target = tmp_path / "out"
    if bad == "a folder":
        target.mkdir()
        (target / "kept").write_text("x")
    else:
        target.write_text("a file")
        target = target / "inside.txt"
    with pytest.raises(OSError):
        write_atomic(target, "new")
    assert leftovers(tmp_path) == []
    if bad == "a folder":
        assert (tmp_path / "out" / "kept").read_text() == "x"
    else:
        assert (tmp_path / "out").read_text() == "a file"


def test_two_threads_writing_one_file_never_mix_their_bytes(tmp_path):
    # two writers in one process (two pages written at once by one command) must not share a
    # temporary: with one name per process, one thread's rename takes the other's half-written file
    target = tmp_path / "page.html"
    versions = {name: (name * 200_000).encode() for name in ("a", "b")}
    errors, readings = [], []

    def writer(name):
        try:
            for _ in range(20):
                write_atomic(target, versions[name], fsync=False)
        except Exception as error:  # reported below, whatever it is
            errors.append(error)

    threads = [threading.Thread(target=writer, args=(n,)) for n in versions]
    for thread in threads:
        thread.start()
    while any(t.is_alive() for t in threads):
        if target.exists():
            readings.append(target.read_bytes())
    for thread in threads:
        thread.join()
    assert not errors
    assert all(r in versions.values() for r in readings + [target.read_bytes()]), "a reader saw a mixed file"
    assert leftovers(tmp_path) == []


def _write_many(target, text, count):
    for _ in range(count):
        write_atomic(target, text * 100_000, fsync=False)


def test_two_processes_writing_one_file_leave_one_whole_version(tmp_path):
    target = tmp_path / "compare.html"
    context = multiprocessing.get_context("fork")
    processes = [context.Process(target=_write_many, args=(target, letter, 30)) for letter in "xy"]
    for process in processes:
        process.start()
    readings = []
    while any(p.is_alive() for p in processes):
        try:
            readings.append(target.read_text())
        except FileNotFoundError:
            pass
    for process in processes:
        process.join()
        assert process.exitcode == 0
    readings.append(target.read_text())
    assert all(r in ("x" * 100_000, "y" * 100_000) for r in readings), "a reader saw a mixed file"
    assert leftovers(tmp_path) == []
    assert os.listdir(tmp_path) == ["compare.html"]
