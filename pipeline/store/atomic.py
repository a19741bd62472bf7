"""One file written whole or not at all, for every writer of the project's files.

The file is written under a temporary name in its own folder, ``.<name>.tmp-<pid>-<thread>`` (the name
the store's scans recognise as an interrupted write), optionally flushed to disk, then renamed
into place (``os.replace``), so a reader sees either the old file or the whole new one; the
temporary is removed when the write fails. No numpy, pandas or pyarrow here: the command line
may import it without the store's machinery.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

#: What the name of a temporary holds (``.<name>.tmp-<pid>-<thread>``: two writers of one file,
#: in two processes or two threads, never share a temporary).
TEMPORARY_MARK = ".tmp-"

#: The characters a temporary's name adds to the file's at most: the dot, the mark, a pid (at most
#: 7 digits: Linux's pid_max is at most 2^22), a dash and a thread id (at most 20 digits: 64 bits).
TEMPORARY_EXTRA = 1 + len(TEMPORARY_MARK) + 7 + 1 + 20


def name_problem(path: str | Path) -> str | None:
    """Why ``path`` cannot be written through :func:`atomic_path` on this file system (a folder
    name or the file name too long, counting the characters its temporary adds), or None; checked
    before any work, so a long ``--out`` is refused in one line instead of failing at the end."""
    path = Path(path)
    existing = next((parent for parent in path.parents if parent.is_dir()), Path("/"))
    try:
        longest = os.pathconf(existing, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255  # the limit of every common Linux file system
    for part in path.parent.parts:
        if len(part.encode()) > longest:
            return f"has a folder name of {len(part.encode())} bytes, longer than the {longest} this file system allows"
    room = longest - TEMPORARY_EXTRA
    if len(path.name.encode()) > room:
        return (f"has a file name of {len(path.name.encode())} bytes: with the {TEMPORARY_EXTRA} its temporary "
                f"adds, longer than the {longest} this file system allows (at most {room})")
    return None


@contextmanager
def atomic_path(path: str | Path, *, fsync: bool, mode: int | None = None) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that takes a path (``pq.write_table``,
    ``savefig``, ``to_csv``). When the block ends normally the temporary is flushed to disk
    (``fsync``), given the permissions ``mode`` (when given) and renamed to ``path``; when it
    raises, the temporary is removed and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}{TEMPORARY_MARK}{os.getpid()}-{threading.get_ident()}")
    try:
        yield temporary
        if fsync:
            with open(temporary, "rb") as handle:
                os.fsync(handle.fileno())
        if mode is not None:
            os.chmod(temporary, mode)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def write_atomic(path: str | Path, data: str | bytes, *, fsync: bool = True, mode: int | None = None) -> Path:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` through :func:`atomic_path`; returns ``path``."""
    with atomic_path(path, fsync=fsync, mode=mode) as temporary:
        if isinstance(data, str):
            temporary.write_text(data, encoding="utf-8")
        else:
            temporary.write_bytes(data)
    return Path(path)
