"""Independent pieces of one stage run on every core, in forked processes.

The analyze stage computes its tables in independent groups and the report stage draws its
figures one by one; each piece is plain Python and numpy that holds the GIL, so threads would
not help. :func:`fork_map` runs them in processes forked from this one: a forked process holds
the pieces already (the frames they read, open figures), so nothing is pickled on the way in
and only each piece's result comes back. The pieces run exactly the code they run here, so
every number is the one a run on one core gives (the analysis tables are compared bit for bit
by ``dvc repro``; tests/report/test_html.py compares the figures).

One core, a platform without ``fork`` (Windows, macOS's default), a daemonic process (which may
not have children) or ``BHA_PROCESSES=1`` in the environment run the pieces here, in order.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Sequence

#: The environment variable that caps the processes (``1``: everything in this process).
PROCESSES_VARIABLE = "BHA_PROCESSES"

#: The pieces of the running :func:`fork_map` (a forked process reads them by index).
_PIECES: Sequence[Callable[[], object]] = ()


def cores() -> int:
    """The processes :func:`fork_map` uses at most: the cores this process may run on, capped by
    ``BHA_PROCESSES`` when it is set to a positive whole number."""
    try:
        available = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        available = os.cpu_count() or 1
    cap = os.environ.get(PROCESSES_VARIABLE, "").strip()
    if cap.isdigit() and int(cap) >= 1:
        available = min(available, int(cap))
    return max(available, 1)


#: True in a process that runs a piece: a piece that calls :func:`fork_map` runs its own pieces
#: in order (the cores are taken already).
_IN_PIECE = False


def _run(index: int) -> object:
    global _IN_PIECE
    _IN_PIECE = True
    return _PIECES[index]()


def _can_fork() -> bool:
    return ("fork" in multiprocessing.get_all_start_methods() and not _IN_PIECE
            and not multiprocessing.current_process().daemon)


def fork_map(pieces: Sequence[Callable[[], object]], processes: int | None = None) -> list:
    """The results of calling every piece, in order.

    Parameters
    ----------
    pieces : functions of no argument; each result must pickle (frames, strings, numbers).
    processes : at most this many processes (default :func:`cores`); the pieces are handed out
        one at a time, so a long piece does not hold up the short ones behind it.

    A piece that raises (a KeyboardInterrupt too) makes this raise the same exception, as a run
    in this process would, and a process that dies raises
    ``concurrent.futures.process.BrokenProcessPool``; the other pieces' results are then dropped.
    """
    global _PIECES
    pieces = list(pieces)
    processes = min(len(pieces), cores() if processes is None else max(int(processes), 1))
    if processes <= 1 or not _can_fork():
        return [piece() for piece in pieces]
    outer, _PIECES = _PIECES, pieces
    try:
        # concurrent.futures, not multiprocessing.Pool: its workers send back any exception, a
        # KeyboardInterrupt included, and a worker that dies (killed, out of memory) raises
        # BrokenProcessPool here; Pool.map waits forever in both cases
        with ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context("fork")) as pool:
            return list(pool.map(_run, range(len(pieces))))
    finally:
        _PIECES = outer
