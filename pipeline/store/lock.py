"""The study lock: one process writes (or reads) a study at a time.

The lock is an ``flock`` on ``data/<name>/.lock``, which the kernel releases when its process
dies; the file names the holder (command, pid, host, start time). A second process asking for
the lock is refused with :class:`~pipeline.store.files.StudyLocked` naming the holder; a lock
file left behind by a process that died still names that process and is taken over with a
message.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .files import StoreError, StudyLocked, display_path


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


@contextmanager
def study_lock(data_dir: Path, lock_path: Path, command: str, log=print) -> Iterator[None]:
    """Hold the lock of the study whose folder is ``data_dir`` while ``command`` runs."""
    data_dir.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = _holder_text(fd)
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise StudyLocked(data_dir, f"is in use by {holder or 'another process'}",
                                  "wait for it to finish (one process writes a study at a time)") from None
            raise StoreError(lock_path, f"cannot be locked ({exc.strerror})") from None
        try:  # the holder before us unlinks the file when it finishes: lock the file that is there
            same = os.fstat(fd).st_ino == os.stat(lock_path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        previous = _holder_text(fd)
        if previous:
            log(f"taking over the lock of {display_path(data_dir)} left by {previous}: "
                "that process is no longer running")
        holder = {"command": command, "pid": os.getpid(), "host": socket.gethostname(),
                  "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, json.dumps(holder).encode())
        os.fsync(fd)
        yield
    finally:
        try:
            os.unlink(lock_path)
        except FileNotFoundError:
            pass
        os.close(fd)
