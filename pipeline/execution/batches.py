"""Tasks of several parts: consecutive chunks of a simulate round gathered into one
task, so that their members share the kernel's queue of lanes, and a task's output split back
into the parts it computed, each as a task of that part alone would have returned it.

A member's numbers do not depend on the kernel call it is in, so the parts are the same bytes
however the round is batched (tests/execution/test_batches.py). The worker runs a batch as any chunk
(:func:`pipeline.execution.worker.compute_chunk` runs whatever rows a task holds, one kernel call per
stepping), so the code that decides a result, and with it the code fingerprint of every part, is
the same.
"""

from __future__ import annotations

import numpy as np

from dataclasses import dataclass

from .cluster import ClusterError
from .worker import ChunkOutput, ChunkTask

#: Realizations one task gathers from consecutive chunks into shared kernel calls. The kernel's
#: block of lanes steps until its last member is done; members that meet the wall take tens of
#: times the steps of the others, so a short queue leaves lanes idle at its end. Measured on the
#: full study's design (1,024 members; the queue replayed from each member's steps with
#: benchmarks/adaptive_profile.py's ``lane_utilization``): 47 % of the lane-steps busy in calls of
#: 64 members, 61 % at 128, 79 % at 256, 87 % at 512, 93 % at 1,024. 512 keeps most of the gain
#: while an interrupted task loses at most 512 realizations.
BATCH_REALIZATIONS = 512

#: Tasks per worker a batched round keeps at least, so that no worker idles while another
#: finishes a long task (the batches shrink towards single chunks in a small round).
TASKS_PER_WORKER = 2


def batch_ranges(ranges: list[tuple[int, int]], workers: int,
                 target: int | None = None) -> list[list[tuple[int, int]]]:
    """Group consecutive ``ranges`` (the parts to compute, in order) into tasks of at least
    ``min(target, total / (TASKS_PER_WORKER * workers))`` realizations each (``target``: default
    :data:`BATCH_REALIZATIONS`; 1 gives a task per part), never splitting a range; the last task
    takes what is left."""
    target = BATCH_REALIZATIONS if target is None else target
    if isinstance(target, bool) or not isinstance(target, int) or target < 1:
        raise ValueError(f"target must be a positive integer, got {target!r}")
    if not ranges:
        return []
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    total = sum(last - first + 1 for first, last in ranges)
    least = max(1, min(target, total // (TASKS_PER_WORKER * workers)))
    batches, current, size = [], [], 0
    for first, last in ranges:
        current.append((first, last))
        size += last - first + 1
        if size >= least:
            batches.append(current)
            current, size = [], 0
    if current:
        batches.append(current)
    return batches


@dataclass(frozen=True)
class BatchTask(ChunkTask):
    """The fresh runs of several parts in one task: ``rows`` holds the design rows of ``parts``
    (their (first, last) ranges, in order) one after the other, and ``first``, ``last`` are the
    first part's first realization and the last part's last. A worker runs it as any chunk and
    returns one output for all of its rows."""

    parts: tuple[tuple[int, int], ...] = ()

    def __post_init__(self):
        if len(self.parts) < 2:
            raise ValueError(f"a batch holds at least two parts, got {len(self.parts)}")
        if self.resume is not None or self.keep_state:
            raise ValueError("a task of several parts runs fresh and keeps no end states (one file per part)")
        if (self.first, self.last) != (self.parts[0][0], self.parts[-1][1]):
            raise ValueError(f"a batch of parts {self.parts[0][0]}..{self.parts[-1][1]} is labelled "
                             f"{self.first}..{self.last}")
        if len(self.rows) != sum(last - first + 1 for first, last in self.parts):
            raise ValueError(f"a batch of {sum(b - a + 1 for a, b in self.parts)} realizations holds {len(self.rows)} rows")


def split_output(output: ChunkOutput, parts: tuple[tuple[int, int], ...] | None = None) -> list[ChunkOutput]:
    """A task's output as the outputs of its ``parts`` (None: the one part first..last), each as a
    task of that part alone returns it: its rows (index from 0), its recorded trajectories (None
    when it recorded none); the kernel time stays with the whole. ClusterError when the rows are
    not the parts' realizations."""
    ranges = parts if parts is not None else ((output.first, output.last),)
    expected = np.concatenate([np.arange(first, last + 1) for first, last in ranges])
    if not np.array_equal(output.table["realization"].to_numpy(), expected):
        raise ClusterError(f"a worker returned other rows than realizations "
                           f"{', '.join(f'{a}..{b}' for a, b in ranges)}; nothing of it is written")
    if parts is None:
        return [output]
    pieces, offset = [], 0
    for first, last in parts:
        size = last - first + 1
        table = output.table.iloc[offset:offset + size].reset_index(drop=True)
        trajectories = output.trajectories
        if trajectories is not None:
            trajectories = trajectories[trajectories["realization"].between(first, last)].reset_index(drop=True)
            trajectories = trajectories if len(trajectories) else None
        pieces.append(ChunkOutput(first, last, table, trajectories, 0.0))
        offset += size
    return pieces


def realizations_of(item) -> int:
    """Realizations a task or an output covers: a chunk's or a batch's rows, a rare-event batch's
    samples."""
    rows = getattr(item, "rows", None)
    if rows is None:
        rows = getattr(item, "table", None)
    return len(rows) if rows is not None else item.last - item.first + 1
