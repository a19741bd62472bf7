"""The results of a study: its parts, ``results/part-FFFFFFF-LLLLLLL.parquet`` (realizations F..L
of the design, inclusive), and their trajectory files, ``trajectories/trajectories-F-L.parquet``
(the recorded members of that part).

:class:`ResultParts` scans both folders against a design (which parts are usable, which are
rejected and why, which files bha did not write, which are leftovers of interrupted writes),
writes a part and its trajectory file, and reads a verified set back: complete, or for a
sequential design the realizations its rules need, with the *results hash* the analysis records
(:func:`results_hash`). A part is usable when it is readable and verified, was written for this
design hash by this simulation code, holds exactly the design rows its name says in the results
schema (:mod:`.result_schema`), and has a verified trajectory file with exactly its recorded
members. Each file is read once per identity (:class:`~pipeline.store.verified.VerifiedReads`);
nothing is deleted here.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .atomic import TEMPORARY_MARK
from .errors import StoreError
from .files import TableSet, json_digest, write_table
from .provenance import code_fingerprint
from .result_schema import ResultShape, result_problem
from .verified import VerifiedReads

PART_NAME = re.compile(r"part-(\d{7})-(\d{7})\.parquet")
TRAJECTORY_NAME = re.compile(r"trajectories-(\d{7})-(\d{7})\.parquet")


def part_name(first: int, last: int) -> str:
    return f"part-{first:07d}-{last:07d}.parquet"


def trajectory_name(first: int, last: int) -> str:
    return f"trajectories-{first:07d}-{last:07d}.parquet"


@dataclass(frozen=True)
class PartInfo:
    """A results part that belongs to the current design."""

    path: Path
    first: int  # first realization, inclusive
    last: int  # last realization, inclusive
    digest: str
    trajectories: Path | None  # its trajectory file, when it has recorded members
    horizon: float = math.nan  # s: the horizon its members were integrated to

    @property
    def size(self) -> int:
        return self.last - self.first + 1


@dataclass
class ResultsScan:
    """What ``results/`` and ``trajectories/`` hold, judged against a design."""

    parts: list[PartInfo] = field(default_factory=list)  # valid, non-overlapping, by first
    rejected: list[tuple[Path, str]] = field(default_factory=list)  # (file, why it is not usable)
    ignored: list[Path] = field(default_factory=list)  # files bha did not write
    leftovers: list[Path] = field(default_factory=list)  # temporary files of interrupted writes

    def covered(self) -> np.ndarray:
        """The realizations held by valid parts, sorted."""
        if not self.parts:
            return np.empty(0, dtype=np.int64)
        return np.concatenate([np.arange(p.first, p.last + 1) for p in self.parts])

    def held_horizons(self, n: int) -> np.ndarray:
        """(n,) s: the horizon each realization is held at (NaN: not held)."""
        held = np.full(n, np.nan)
        for part in self.parts:
            held[part.first:part.last + 1] = part.horizon
        return held


@dataclass(frozen=True)
class Results:
    """The complete results of a design: one row per realization, their digest, their parts."""

    frame: pd.DataFrame
    digest: str
    parts: list[PartInfo]


def results_hash(parts: list[PartInfo]) -> str:
    """Digest of the results: the ranges and content digests of the parts, in order."""
    return json_digest([[p.first, p.last, p.digest] for p in sorted(parts, key=lambda p: p.first)])


class ResultParts:
    """The results parts and trajectory files of one study.

    Parameters
    ----------
    study : the validated study (its results schema: :meth:`ResultShape.of`).
    layout : its paths (:class:`~pipeline.store.layout.StudyLayout`).
    """

    def __init__(self, study, layout):
        self.study = study
        self.layout = layout
        self._reads = VerifiedReads()
        self._part_checks: dict[tuple, tuple[str | None, str]] = {}
        self._schema_sets: dict[tuple, frozenset] = {}

    # ---- judging the folders ----
    def scan(self, design: pd.DataFrame, design_digest: str) -> ResultsScan:
        """Judge every file in ``results/`` and ``trajectories/`` against the design.

        A part is usable when it is readable and verified, was written for this design hash,
        covers a range of realizations of the design with exactly those rows, and (when the
        range holds recorded members) has a verified trajectory file with exactly those
        members. Usable parts that overlap an earlier usable part are rejected (their
        realizations are held already). Nothing is deleted here.
        """
        scan = ResultsScan()
        n = len(design)
        recorded = design["realization"].to_numpy()[design["record"].to_numpy(dtype=bool)]
        candidates: list[PartInfo] = []
        trajectory_files: dict[tuple[int, int], Path] = {}
        if self.layout.trajectories_dir.is_dir():
            for path in sorted(self.layout.trajectories_dir.iterdir()):
                match = TRAJECTORY_NAME.fullmatch(path.name)
                if path.name.startswith(".") and TEMPORARY_MARK in path.name:
                    scan.leftovers.append(path)
                elif match:
                    trajectory_files[(int(match[1]), int(match[2]))] = path
                else:
                    scan.ignored.append(path)
        schema_kept: frozenset[tuple] = frozenset()
        if self.layout.results_dir.is_dir():
            listing = sorted(self.layout.results_dir.iterdir())
            tables = self._reads.read_set([path for path in listing if PART_NAME.fullmatch(path.name)], "results")
            schema_kept = self._schema_kept(tables, design, design_digest)
            for path in listing:
                if path.name.startswith(".") and TEMPORARY_MARK in path.name:
                    scan.leftovers.append(path)
                    continue
                match = PART_NAME.fullmatch(path.name)
                if not match:  # not a name bha gives a part (a backup, a summary): never removed
                    scan.ignored.append(path)
                    continue
                first, last = int(match[1]), int(match[2])
                reason, digest, horizon = self._check_part(path, first, last, n, design, design_digest, schema_kept)
                wanted = recorded[(recorded >= first) & (recorded <= last)]
                trajectory = trajectory_files.get((first, last))
                if reason is None and len(wanted):
                    if trajectory is None:
                        reason = f"its trajectory file {trajectory_name(first, last)} is missing"
                    else:
                        reason = self._check_trajectories(trajectory, first, last, wanted, design_digest)
                if reason is not None:
                    scan.rejected.append((path, reason))
                    continue
                candidates.append(PartInfo(path, first, last, digest, trajectory if len(wanted) else None, horizon))
        taken = np.zeros(n, dtype=bool)
        for part in sorted(candidates, key=lambda p: (p.first, -p.size)):
            if taken[part.first:part.last + 1].any():
                holder = next(p for p in scan.parts if p.first <= part.last and part.first <= p.last)
                scan.rejected.append((part.path, f"its realizations are held by {holder.path.name} already"))
                continue
            taken[part.first:part.last + 1] = True
            scan.parts.append(part)
        kept = {p.trajectories for p in scan.parts}
        for path in trajectory_files.values():
            if path not in kept:
                scan.rejected.append((path, "belongs to no usable part"))
        return scan

    def _schema_kept(self, tables: TableSet, design: pd.DataFrame, design_digest: str) -> frozenset[tuple]:
        """The file identities of the parts of ``tables`` that hold exactly the design rows their
        names say and keep the results schema, checked on all their rows at once (one
        :func:`result_problem` call instead of one per part). Empty when any of them breaks a
        rule: each part is then judged alone, and the one that breaks it is named. Identities,
        not paths: a part rewritten since its set was read is judged alone."""
        shape = ResultShape.of(self.study)
        key = (tuple(self._reads.identity(path, "results") for path in tables.paths), len(design), design_digest,
               shape)
        if key in self._schema_sets:
            return self._schema_sets[key]
        kept: list[Path] = []
        rows: list[np.ndarray] = []
        if "realization" in tables.frame:
            held = tables.frame["realization"].to_numpy()
            numbering = design["realization"].to_numpy()  # 0..n-1 (DesignFile.read checks it)
            for path in tables.paths:
                first, last = (int(group) for group in PART_NAME.fullmatch(path.name).groups())
                start, stop = tables.spans[path]
                if (0 <= first <= last < len(design) and stop - start == last - first + 1
                        and np.array_equal(held[start:stop], numbering[first:last + 1])):
                    kept.append(path)
                    rows.append(np.arange(start, stop))
        outcome: frozenset[tuple] = frozenset()
        if kept:
            take = np.concatenate(rows)
            frame = tables.frame if len(take) == len(tables.frame) else tables.frame.iloc[take]
            asked = design.iloc[tables.frame["realization"].to_numpy()[take]]
            if result_problem(frame, asked, shape, design_digest) is None:
                outcome = frozenset(self._reads.identity_in_set(path) for path in kept)
        self._schema_sets[key] = outcome
        return outcome

    def _check_part(self, path: Path, first: int, last: int, n: int, design: pd.DataFrame,
                    design_digest: str, schema_kept: frozenset = frozenset()) -> tuple[str | None, str, float]:
        try:
            stat = path.stat()
            # the results schema checks against the study's horizons
            key = (str(path), stat.st_ino, stat.st_size, stat.st_mtime_ns, first, last, n, design_digest,
                   ResultShape.of(self.study))
        except OSError:
            key = None
        if key is not None and key in self._part_checks:
            return self._part_checks[key]
        identity = self._reads.identity(path, "results")
        outcome = self._judge_part(path, first, last, n, design, design_digest, identity, identity in schema_kept)
        if key is not None:
            self._part_checks[key] = outcome
        return outcome

    def _judge_part(self, path: Path, first: int, last: int, n: int, design: pd.DataFrame,
                    design_digest: str, identity: tuple | None = None,
                    schema_kept: bool = False) -> tuple[str | None, str, float]:
        """Why the part at ``path`` is not usable, or None, its digest and its horizon (the one
        every member of it reaches, s). ``identity``: the file's identity it is judged by;
        ``schema_kept``: the rows of that identity passed :func:`result_problem` already, checked
        with their set (:meth:`_schema_kept`)."""
        if not (0 <= first <= last < n):
            return f"realizations {first}..{last} are not in the design (0..{n - 1})", "", math.nan
        try:
            frame, meta = self._reads.read(path, "results", key=identity)
        except StoreError as exc:
            return exc.problem, "", math.nan
        if meta.get("design_hash") != design_digest:
            return (f"was computed for design {meta.get('design_hash')}, the current design is {design_digest}", "",
                    math.nan)
        if meta.get("kernel") != code_fingerprint():
            return (f"was computed by other simulation code (kernel {meta.get('kernel')}, this one is "
                    f"{code_fingerprint()})"), "", math.nan
        if meta.get("first") != first or meta.get("last") != last:
            return "its metadata does not match its name", "", math.nan
        expected = design["realization"].to_numpy()[first:last + 1]
        if "realization" not in frame or not np.array_equal(frame["realization"].to_numpy(), expected):
            return f"does not hold exactly realizations {first}..{last}", "", math.nan
        problem = None if schema_kept else result_problem(frame, design.iloc[first:last + 1],
                                                          ResultShape.of(self.study), design_digest)
        if problem is not None:
            return f"{problem} (the results schema, pipeline/store/result_schema.py)", "", math.nan
        return None, meta["digest"], float(frame["horizon"].min())

    def _check_trajectories(self, path: Path, first: int, last: int, wanted: np.ndarray, design_digest: str) -> str | None:
        try:
            frame, meta = self._reads.read(path, "trajectories")
        except StoreError as exc:
            return f"its trajectory file {path.name} {exc.problem}"
        if meta.get("design_hash") != design_digest or meta.get("first") != first or meta.get("last") != last:
            return f"its trajectory file {path.name} belongs to another design or range"
        if "realization" not in frame or not np.array_equal(np.unique(frame["realization"].to_numpy()), np.sort(wanted)):
            return f"its trajectory file {path.name} does not hold exactly the recorded members {wanted.tolist()}"
        return None

    # ---- writing ----
    def write_part(self, design_digest: str, first: int, last: int, table: pd.DataFrame,
                   trajectories: pd.DataFrame | None) -> PartInfo:
        """Write one part (and, first, its trajectory file), each atomically."""
        trajectory_path = None
        if trajectories is not None and len(trajectories):
            trajectory_path = self.layout.trajectories_dir / trajectory_name(first, last)
            write_table(trajectories, trajectory_path,
                        {"kind": "trajectories", "design_hash": design_digest, "first": first, "last": last})
        # the part is written last: its presence marks the range complete
        path = self.layout.results_dir / part_name(first, last)
        horizon = float(table["horizon"].min()) if "horizon" in table and len(table) else math.nan
        digest = write_table(table, path, {"kind": "results", "design_hash": design_digest, "first": first,
                                           "last": last, "rows": len(table), "kernel": code_fingerprint(),
                                           "horizon": horizon})
        return PartInfo(path, first, last, digest, trajectory_path, horizon)

    # ---- reading a verified set ----
    def complete_parts(self, design: pd.DataFrame, design_digest: str,
                       needed: np.ndarray | None = None, horizon: np.ndarray | None = None) -> list[PartInfo]:
        """The parts, refusing anything but a verified set that holds every realization of the
        design (or every one ``needed`` marks, for a sequential design, each at least at the
        ``horizon`` its rule asks for)."""
        remedy = self.layout.command("simulate")
        if not self.layout.results_dir.is_dir():
            raise StoreError(self.layout.results_dir, "does not exist", remedy)
        scan = self.scan(design, design_digest)
        if scan.rejected:
            path, reason = scan.rejected[0]
            more = f" (and {len(scan.rejected) - 1} more)" if len(scan.rejected) > 1 else ""
            raise StoreError(path, reason + more, remedy)
        held = np.zeros(len(design), dtype=bool)
        held[scan.covered()] = True
        wanted = np.ones(len(design), dtype=bool) if needed is None else np.asarray(needed, dtype=bool)
        if (wanted & ~held).any():
            what = "the design's" if needed is None else "the sequential rules' (pipeline/analysis/review/sequential.py)"
            raise StoreError(self.layout.results_dir, f"holds {int((wanted & held).sum())} of {what} "
                             f"{int(wanted.sum())} realizations", remedy)
        if horizon is not None:
            short = wanted & ~(scan.held_horizons(len(design)) >= np.asarray(horizon) * (1 - 1e-9))
            if short.any():
                raise StoreError(self.layout.results_dir, f"holds {int(short.sum())} of the sequential rules' "
                                 "realizations at a shorter horizon than they ask for", remedy)
        return scan.parts

    def read_held(self, design: pd.DataFrame, design_digest: str) -> pd.DataFrame:
        """Every realization the verified parts hold, complete or not (a sequential design's
        rounds read them); a part the store cannot verify is refused."""
        if not self.layout.results_dir.is_dir():
            return pd.DataFrame(columns=["realization"])
        scan = self.scan(design, design_digest)
        if scan.rejected:
            path, reason = scan.rejected[0]
            raise StoreError(path, reason, self.layout.command("simulate"))
        if not scan.parts:
            return pd.DataFrame(columns=["realization"])
        return self._frame(scan.parts, self.layout.command("simulate"))

    def read(self, design: pd.DataFrame, design_digest: str, plan=None) -> Results:
        """All results of the design, verified and complete, with their results hash.

        ``plan``: for a sequential design, a function of the held results returning
        ``(needed, horizon, done)`` (one bool per design row, the horizon each needed row must be
        held at, and whether its rules are finished): the results must hold every needed
        realization of finished rules at its horizon, and only those are read.
        """
        remedy = self.layout.command("simulate")
        if plan is None:
            parts = self.complete_parts(design, design_digest)
            return Results(self._frame(parts, remedy), results_hash(parts), parts)
        held = self.read_held(design, design_digest)
        needed, horizon, done = plan(held)
        parts = self.complete_parts(design, design_digest, needed, horizon)
        if not done:
            raise StoreError(self.layout.results_dir, "holds realizations its sequential rules have not finished with",
                             remedy)
        frame = held[needed[held["realization"].to_numpy(dtype=np.int64)]]
        used = [p for p in parts if needed[p.first:p.last + 1].any()]
        return Results(frame.reset_index(drop=True), results_hash(used), used)

    def _frame(self, parts: list[PartInfo], remedy: str) -> pd.DataFrame:
        """The rows of verified ``parts`` as one frame, sorted by realization: the rows of a set
        read together are taken from its frame in one step (contiguous columns, which the
        analysis indexes fast), any other part is read alone."""
        pieces, taken = [], {}
        for part in parts:
            tables = self._reads.set_holding(self._reads.identity(part.path, "results"))
            if tables is not None:
                taken.setdefault(id(tables), (tables, []))[1].append(np.arange(*tables.spans[part.path]))
            else:
                pieces.append(self._reads.read(part.path, "results", remedy)[0])
        for tables, rows in taken.values():
            take = np.concatenate(rows)
            pieces.insert(0, tables.frame if len(take) == len(tables.frame) else tables.frame.iloc[take])
        if not pieces:
            return pd.DataFrame()
        frame = pieces[0] if len(pieces) == 1 else pd.concat(pieces, ignore_index=True)
        return frame.sort_values("realization").reset_index(drop=True)

    def read_trajectories(self, parts: list[PartInfo]) -> pd.DataFrame:
        """The recorded trajectories of verified parts, as one long table."""
        remedy = self.layout.command("simulate")
        frames = [self._reads.read(p.trajectories, "trajectories", remedy)[0] for p in parts
                  if p.trajectories is not None]
        if not frames:
            return pd.DataFrame(columns=["realization", "scenario", "replicate", "t", "x", "y", "vx", "vy", "r",
                                         "theta", "whirl_speed", "phi"])
        return pd.concat(frames, ignore_index=True)

    def stored_row(self, realization: int) -> dict | None:
        """The stored result row of one realization (a plain dict), or None when no part holds it.
        Unverified: for comparing a replay with what the simulate stage wrote."""
        if not self.layout.results_dir.is_dir():
            return None
        for path in sorted(self.layout.results_dir.glob("part-*.parquet")):
            match = PART_NAME.fullmatch(path.name)
            if match and int(match.group(1)) <= realization <= int(match.group(2)):
                frame = pd.read_parquet(path, filters=[("realization", "==", realization)])
                return frame.iloc[0].to_dict() if len(frame) else None
        return None
