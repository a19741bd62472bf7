"""The study lock: one process writes (or reads) a study at a time.

The lock is a :class:`filelock.FileLock` (an ``flock``) on ``data/<name>/.lock``, which the kernel
releases when its process dies; the file names the holder (command, pid, host, start time),
written into it as soon as the lock is taken. A second process asking for the lock is refused
with :class:`~pipeline.store.errors.StudyLocked` naming the holder; a lock file left behind by a
process that died still names that process and is taken over with a message. The holder
removes the file (while it still holds the lock) when it finishes.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from filelock import FileLock, Timeout

from .errors import StoreError, StudyLocked, display_path
from .files import file_problem

#: Tries to take a free lock whose file the holder before us removed between our opening it and
#: our locking it (filelock then reports the lock as taken): the file there now is tried again.
_TRIES = 3


def _holder_text(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        raw = os.read(fd, 4096).decode(errors="replace")
        holder = json.loads(raw) if raw.strip() else None
    except (OSError, ValueError):
        return "an unknown process (the lock file is not readable)"
    if not isinstance(holder, dict):
        return "" if holder is None else "an unknown process"
    return (f"`{holder.get('command', 'bha')}` (pid {holder.get('pid', '?')} on {holder.get('host', '?')}, "
            f"since {holder.get('since', '?')})")


def _holder_of(lock_path: Path) -> str:
    """The holder named in ``lock_path`` ("" if it names none yet or is gone)."""
    try:
        fd = os.open(lock_path, os.O_RDONLY)
    except OSError:
        return ""
    try:
        return _holder_text(fd)
    finally:
        os.close(fd)


@contextmanager
def study_lock(data_dir: Path, lock_path: Path, command: str, log=print) -> Iterator[None]:
    """Hold the lock of the study whose folder is ``data_dir`` while ``command`` runs."""
    data_dir.mkdir(parents=True, exist_ok=True)
    if os.path.islink(lock_path) or (os.path.lexists(lock_path) and file_problem(lock_path) is not None):
        # a lock file bha did not leave: taking it would truncate what a link points to, or block on a pipe
        what = "is a link" if os.path.islink(lock_path) else file_problem(lock_path).split(",")[0]
        raise StoreError(lock_path, f"{what}, not the lock file bha writes",
                         "remove it (bha writes the study's lock file itself)")
    previous: list[str] = []

    def name_holder(fd: int) -> None:  # runs as soon as filelock has the flock on the file
        previous.append(_holder_text(fd))
        holder = {"command": command, "pid": os.getpid(), "host": socket.gethostname(),
                  "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, json.dumps(holder).encode())
        os.fsync(fd)

    lock = FileLock(lock_path, mode=0o644, thread_local=False, blocking=False, on_acquired=name_holder)
    for attempt in range(_TRIES):
        try:
            lock.acquire()
            break
        except Timeout:
            if lock_path.exists() or attempt == _TRIES - 1:
                raise StudyLocked(data_dir, f"is in use by {_holder_of(lock_path) or 'another process'}",
                                  "wait for it to finish (one process writes a study at a time)") from None
        except OSError as exc:
            raise StoreError(lock_path, f"cannot be locked ({exc.strerror})") from None
    try:
        if previous[-1]:
            log(f"taking over the lock of {display_path(data_dir)} left by {previous[-1]}: "
                "that process is no longer running")
        yield
    finally:
        try:  # before the release: a process waiting on this file then finds it gone and locks the new one
            os.unlink(lock_path)
        except FileNotFoundError:
            pass
        lock.release()
