"""The layout of one study under ``data/<name>/`` and the provenance chain between its files.

:class:`StudyStore` knows where every file of a study lives, what each must say about its
origin, and how to read a complete, verified set: the design (checked against the study file),
the parts of the results (each a verified range of realizations of the design), the trajectory
files, the analysis (checked against the results and the analysis options through its
manifest) and the report. Every stage goes through it.

The module is long because it is the one place that knows every file of a study and how each
is checked against the others; splitting it would split the provenance chain it guards.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .atomic import TEMPORARY_MARK, atomic_path, write_atomic
from .files import (
    FORMAT_VERSION,
    StoreError,
    _jsonable,
    design_hash,
    display_path,
    file_digest,
    file_problem,
    json_digest,
    TableSet,
    read_metadata,
    read_table,
    read_tables,
    write_table,
    write_text_atomic,
)
from .provenance import code_fingerprint
from .result_schema import ResultShape, result_problem
from .end_states import END_STATE_FORMAT, STATE_NAME, lineage_hash, read_end_state_document, state_name
from .lock import study_lock


def column_units(table: str, columns) -> dict[str, str]:
    """Each column's unit from the data dictionary (a column it does not know gets none; a test
    keeps the dictionary complete)."""
    from ..reference.data_dictionary import unit

    units = {}
    for name in columns:
        try:
            units[str(name)] = unit(table, str(name))
        except KeyError:
            continue
    return units

#: The study keys that decide the design (and, through it, the results).
SAMPLING_KEYS = ("seed", "simulation", "scenarios", "sweeps", "grids", "audit", "sensitivity", "candidates", "envelope")

PART_NAME = re.compile(r"part-(\d{7})-(\d{7})\.parquet")
TRAJECTORY_NAME = re.compile(r"trajectories-(\d{7})-(\d{7})\.parquet")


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


#: The name of a rare-event file bha writes (:meth:`StudyStore.rare_event_path`).
RARE_NAME = re.compile(r"rare-[A-Za-z0-9_.-]+-[0-9a-f]{8}-r\d{2}\.parquet")


def distinct(a: float, b: float) -> tuple[str, str]:
    """``a`` and ``b`` with as few digits as show them different (6 where they are the same):
    0.666667 and 0.666667 are 0.6666666666666666 and 0.6666666666875."""
    for digits in range(6, 18):
        shown = f"{a:.{digits}g}", f"{b:.{digits}g}"
        if shown[0] != shown[1] or a == b:
            return shown
    return repr(a), repr(b)


def _written_by_bha(path: Path, kind: str) -> bool:
    """Whether ``path`` carries the metadata bha writes for a table of ``kind`` (an unreadable or
    foreign file does not)."""
    try:
        return read_metadata(path).get("kind") == kind
    except Exception:  # noqa: BLE001 - any unreadable file is simply not bha's
        return False


class StudyStore:
    """The files of one study.

    Parameters
    ----------
    study : the validated :class:`~pipeline.study.schema.Study`.
    study_file : the study file as the user named it, for the commands in messages.
    root : the project root (default: the current directory).
    """

    def __init__(self, study, study_file: str | Path, root: str | Path | None = None):
        self.study = study
        self.study_file = display_path(study_file)
        self.root = Path.cwd().resolve() if root is None else Path(root).resolve()
        self.data_dir = self.root / "data" / study.name
        self.design_path = self.data_dir / "design.parquet"
        self.results_dir = self.data_dir / "results"
        self.trajectories_dir = self.data_dir / "trajectories"
        self.rare_events_dir = self.data_dir / "rare_events"
        self.end_states_dir = self.data_dir / "end_states"
        self.analysis_dir = self.data_dir / "analysis"
        self.manifest_path = self.analysis_dir / "manifest.json"
        # verified reads of parts and trajectory files, by file identity: a stage
        # scans the results more than once (a sequential design: held, then complete) and reads
        # each verified file once; a file rewritten since has another identity and is read again
        self._verified: dict[tuple, tuple] = {}
        self._part_checks: dict[tuple, tuple[str | None, str]] = {}
        # the parts read together (read_tables: one frame, one contiguous column each), by the
        # identities of their files, and which set holds each file identity
        self._table_sets: dict[tuple, TableSet] = {}
        self._in_set: dict[tuple, TableSet] = {}
        self._schema_sets: dict[tuple, frozenset] = {}
        self._set_identity: dict[Path, tuple] = {}  # a file's identity when its set was read
        self.metrics_path = self.data_dir / "metrics.json"
        self.plots_dir = self.data_dir / "plots"
        self.run_log_path = self.data_dir / "runs.jsonl"
        self.lock_path = self.data_dir / ".lock"
        self.report_path = self.root / "reports" / f"{study.name}.html"

    # ---- commands that bring a file up to date ----
    def command(self, stage: str) -> str:
        return f"run `bha {stage} --study {self.study_file}`"

    # ---- the study's sampling-relevant content ----
    def sampling_content(self) -> dict:
        """What the design is drawn from: the sampling keys of the study and the BHA file's bytes."""
        study = self.study.model_dump(mode="json")
        content = {key: study.get(key) for key in SAMPLING_KEYS}
        content["bha_file"] = file_digest(self.study.bha_path)
        if self.study.candidates is not None:
            content["candidate_bha_files"] = {name: file_digest(self.study.candidate_bha_path(name))
                                              for name, design in self.study.candidates.designs.items()
                                              if design.bha is not None}
        return content

    def study_hash(self) -> str:
        return json_digest(self.sampling_content())

    # ---- the lock ----
    def lock(self, command: str, log=print):
        """Hold the study's lock while ``command`` runs (:func:`pipeline.store.lock.study_lock`)."""
        return study_lock(self.data_dir, self.lock_path, command, log)

    def hashed_simulation(self) -> dict:
        """What of the study decides how its members run: the simulation section, and the groups
        whose members retire at an onset (``envelope.rates_only``; absent when none do, so that a
        study without it keeps its design hash)."""
        simulation = self.study.model_dump(mode="json")["simulation"]
        retire = self.study.retire_at()
        return {**simulation, "retire_at": retire} if retire else simulation

    # ---- design ----
    def write_design(self, design: pd.DataFrame, base_params: dict) -> str:
        """Write the design with its study hash and design hash; returns the design hash."""
        digest = design_hash(design, self.hashed_simulation(), base_params)
        write_table(design, self.design_path, {
            "kind": "design", "design_hash": digest, "study_hash": self.study_hash(),
            "sampling": self.sampling_content(), "study": self.study.model_dump(mode="json")})
        return digest

    def read_design(self) -> tuple[pd.DataFrame, dict]:
        """The design, verified and checked against the current study file."""
        remedy = self.command("sample")
        design, meta = read_table(self.design_path, "design", remedy)
        if "realization" not in design or not np.array_equal(design["realization"].to_numpy(), np.arange(len(design))):
            raise StoreError(self.design_path, "does not number its realizations 0..n-1", remedy)
        if meta.get("study_hash") != self.study_hash():
            changed = self._changed_keys(meta.get("sampling") or {})
            raise StoreError(self.study_file, f"changed since `bha sample` drew {display_path(self.design_path)} "
                             f"({', '.join(changed) or 'sampling content'})", remedy)
        return design, meta

    def _changed_keys(self, recorded: dict) -> list[str]:
        now = self.sampling_content()
        names = {"bha_file": f"the BHA file {self.study.bha}"}
        return [names.get(key, key) for key in now if json_digest(now.get(key)) != json_digest(recorded.get(key))]

    # ---- results ----
    @staticmethod
    def part_name(first: int, last: int) -> str:
        return f"part-{first:07d}-{last:07d}.parquet"

    @staticmethod
    def trajectory_name(first: int, last: int) -> str:
        return f"trajectories-{first:07d}-{last:07d}.parquet"

    def scan_results(self, design: pd.DataFrame, design_digest: str) -> ResultsScan:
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
        if self.trajectories_dir.is_dir():
            for path in sorted(self.trajectories_dir.iterdir()):
                match = TRAJECTORY_NAME.fullmatch(path.name)
                if path.name.startswith(".") and TEMPORARY_MARK in path.name:
                    scan.leftovers.append(path)
                elif match:
                    trajectory_files[(int(match[1]), int(match[2]))] = path
                else:
                    scan.ignored.append(path)
        schema_kept: frozenset[tuple] = frozenset()
        if self.results_dir.is_dir():
            listing = sorted(self.results_dir.iterdir())
            tables = self._read_set([path for path in listing if PART_NAME.fullmatch(path.name)], "results")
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
                        reason = f"its trajectory file {self.trajectory_name(first, last)} is missing"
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

    @staticmethod
    def _identity(path: Path, kind: str) -> tuple | None:
        """A file's identity (path, kind, inode, size, modification time), or None if it is gone."""
        try:
            stat = Path(path).stat()
        except OSError:
            return None
        return (str(path), kind, stat.st_ino, stat.st_size, stat.st_mtime_ns)

    def _read_set(self, paths: list[Path], kind: str) -> TableSet:
        """:func:`read_tables` of ``paths``, once per set of file identities for the life of
        this store; a file the set leaves out is read alone by :meth:`_read_verified`."""
        identities = [self._identity(path, kind) for path in paths]
        key = tuple(identity for identity in identities if identity is not None)
        if key not in self._table_sets:
            tables, _ = read_tables([identity[0] for identity in key], kind)
            self._table_sets[key] = tables
            for identity in key:
                if Path(identity[0]) in tables.spans:
                    self._in_set[identity] = tables
                    self._set_identity[Path(identity[0])] = identity
        return self._table_sets[key]

    def _read_verified(self, path: Path, kind: str, remedy: str | None = None,
                       key: tuple | None = None) -> tuple[pd.DataFrame, dict]:
        """:func:`read_table`, once per file identity (path, inode, size, modification time) for
        the life of this store, or its rows of a set read together (:meth:`_read_set`); the
        frame returned may be shared: callers copy before they change it. ``key``: the identity
        the caller judged the file by (default: the file's identity now)."""
        key = key if key is not None else self._identity(path, kind)
        if key is None:
            return read_table(path, kind, remedy)  # names the missing file
        if key in self._in_set:
            tables = self._in_set[key]
            return tables.table(Path(path)), tables.metadata[Path(path)]
        if key not in self._verified:
            self._verified[key] = read_table(path, kind, remedy)
        return self._verified[key]

    def _schema_kept(self, tables: TableSet, design: pd.DataFrame, design_digest: str) -> frozenset[tuple]:
        """The file identities of the parts of ``tables`` that hold exactly the design rows their
        names say and keep the results schema, checked on all their rows at once (one
        :func:`result_problem` call instead of one per part). Empty when any of them breaks a
        rule: each part is then judged alone, and the one that breaks it is named. Identities,
        not paths: a part rewritten since its set was read is judged alone."""
        shape = ResultShape.of(self.study)
        key = (tuple(self._identity(path, "results") for path in tables.paths), len(design), design_digest, shape)
        if key in self._schema_sets:
            return self._schema_sets[key]
        kept: list[Path] = []
        rows: list[np.ndarray] = []
        if "realization" in tables.frame:
            held = tables.frame["realization"].to_numpy()
            numbering = design["realization"].to_numpy()  # 0..n-1 (read_design checks it)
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
                outcome = frozenset(self._set_identity[path] for path in kept)
        self._schema_sets[key] = outcome
        return outcome

    def _results_frame(self, parts: list[PartInfo], remedy: str) -> pd.DataFrame:
        """The rows of verified ``parts`` as one frame, sorted by realization: the rows of a set
        read together are taken from its frame in one step (contiguous columns, which the
        analysis indexes fast), any other part is read alone."""
        pieces, taken = [], {}
        for part in parts:
            key = self._identity(part.path, "results")
            if key in self._in_set:
                tables = self._in_set[key]
                taken.setdefault(id(tables), (tables, []))[1].append(np.arange(*tables.spans[part.path]))
            else:
                pieces.append(self._read_verified(part.path, "results", remedy)[0])
        for tables, rows in taken.values():
            take = np.concatenate(rows)
            pieces.insert(0, tables.frame if len(take) == len(tables.frame) else tables.frame.iloc[take])
        if not pieces:
            return pd.DataFrame()
        frame = pieces[0] if len(pieces) == 1 else pd.concat(pieces, ignore_index=True)
        return frame.sort_values("realization").reset_index(drop=True)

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
        identity = self._identity(path, "results")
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
            frame, meta = self._read_verified(path, "results", key=identity)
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
            frame, meta = self._read_verified(path, "trajectories")
        except StoreError as exc:
            return f"its trajectory file {path.name} {exc.problem}"
        if meta.get("design_hash") != design_digest or meta.get("first") != first or meta.get("last") != last:
            return f"its trajectory file {path.name} belongs to another design or range"
        if "realization" not in frame or not np.array_equal(np.unique(frame["realization"].to_numpy()), np.sort(wanted)):
            return f"its trajectory file {path.name} does not hold exactly the recorded members {wanted.tolist()}"
        return None

    # ---- end states (continuation to a longer horizon) ----
    def window_start(self) -> float:
        """The start of the study's analysis window, s (``burn_in: auto`` resolved as the solver
        resolves it: :attr:`pipeline.model.solver.RunSettings.burn_in_time`)."""
        window_start = self.study.simulation.window_start
        if window_start is None:
            from ..model.solver import DEFAULT_BURN_IN

            window_start = min(DEFAULT_BURN_IN, float(self.study.simulation.t_end) / 2)
        return float(window_start)

    def lineage(self, design: pd.DataFrame, base_params: dict) -> str:
        """The design hash of this study with its horizon taken out (:func:`lineage_hash`)."""
        return lineage_hash(design, self.hashed_simulation(), self.window_start(), base_params)

    def end_state_path(self, first: int, last: int) -> Path:
        return self.end_states_dir / state_name(first, last)

    def scan_end_states(self, design: pd.DataFrame, lineage: str, held_horizon: np.ndarray
                        ) -> tuple[list[tuple[int, int, Path, dict]], list[tuple[Path, str]]]:
        """Judge every end-state file against the current study: (continuable, stale).

        ``held_horizon``: the horizon each realization's part holds it at (NaN: not held,
        :meth:`ResultsScan.held_horizons`). A file whose part is held at the horizon the file was
        saved at is current and kept (neither list): a rule may ask to continue it (a rate
        member's longer horizon). Continuable: of this lineage and kernel, a shorter horizon than
        the study's t_end, a range of the design that no current part holds and no other
        continuable file overlaps (the study's t_end was raised). Anything else is stale, with
        the reason."""
        continuable, stale = [], []
        if not self.end_states_dir.is_dir():
            return continuable, stale
        t_end = float(self.study.simulation.t_end)
        held = np.isfinite(held_horizon)
        taken = held.copy()
        for path in sorted(self.end_states_dir.iterdir()):
            if path.name.startswith(".") and TEMPORARY_MARK in path.name:
                stale.append((path, "an interrupted write"))
                continue
            match = STATE_NAME.fullmatch(path.name)
            if not match:
                continue
            first, last = int(match[1]), int(match[2])
            try:
                document = read_end_state_document(path)
            except ValueError as exc:
                stale.append((path, str(exc)))
                continue
            horizon = document.get("t_end")
            in_design = 0 <= first <= last < len(design)
            if not in_design or document.get("first") != first or document.get("last") != last:
                reason = "its range is not in the design"
            elif document.get("format") != END_STATE_FORMAT:
                reason = f"is of end-state format {document.get('format')!r}, this bha writes {END_STATE_FORMAT}"
            elif document.get("lineage") != lineage:
                reason = "belongs to another design (not only another horizon)"
                length = self.study.simulation.sub_window_length
                if document.get("sub_window_length") not in (None, length):
                    saved, now = distinct(document["sub_window_length"], length)
                    reason = (f"has sub-windows of {saved} s, the study {now} s "
                              f"(raise simulation.sub_windows with t_end to continue)")
                elif document.get("window_start") not in (None, self.window_start()):
                    saved, now = distinct(document["window_start"], self.window_start())
                    reason = f"has its window from {saved} s, the study from {now} s"
            elif document.get("kernel") != code_fingerprint():
                reason = "was saved by other simulation code"
            elif not isinstance(horizon, (int, float)):
                reason = f"names no horizon ({horizon!r})"
            elif held[first:last + 1].all():
                if (held_horizon[first:last + 1] == horizon).all():
                    continue  # the end states of a current part
                reason = (f"was saved at {horizon:g} s, its part holds its members at "
                          f"{np.nanmin(held_horizon[first:last + 1]):g} s")
            elif horizon > t_end and horizon not in self.study.simulation.rate_horizons():
                reason = f"ends at {horizon} s, after the study's horizon {t_end:g} s"
            elif horizon >= t_end:
                reason = "its part is gone"
            elif taken[first:last + 1].any():
                reason = "its realizations are held already"
            else:
                taken[first:last + 1] = True
                continuable.append((first, last, path, document))
                continue
            stale.append((path, reason))
        return continuable, stale

    def remove(self, path: Path) -> None:
        """Delete a file the caller has proven unusable (the caller says why). Anything that is
        not a plain file (a folder, say) is never removed: it is refused by name."""
        if path.is_symlink() or (path.exists() and not path.is_file()):
            what = "is a link" if path.is_symlink() else (file_problem(path) or "is not a file")
            raise StoreError(path, f"{what}, which bha does not remove",
                             "remove it (bha removes only files it can prove unusable)")
        path.unlink(missing_ok=True)

    def write_part(self, design_digest: str, first: int, last: int, table: pd.DataFrame,
                   trajectories: pd.DataFrame | None) -> PartInfo:
        """Write one part (and, first, its trajectory file), each atomically."""
        trajectory_path = None
        if trajectories is not None and len(trajectories):
            trajectory_path = self.trajectories_dir / self.trajectory_name(first, last)
            write_table(trajectories, trajectory_path,
                        {"kind": "trajectories", "design_hash": design_digest, "first": first, "last": last})
        # the part is written last: its presence marks the range complete
        path = self.results_dir / self.part_name(first, last)
        horizon = float(table["horizon"].min()) if "horizon" in table and len(table) else math.nan
        digest = write_table(table, path, {"kind": "results", "design_hash": design_digest, "first": first,
                                           "last": last, "rows": len(table), "kernel": code_fingerprint(),
                                           "horizon": horizon})
        return PartInfo(path, first, last, digest, trajectory_path, horizon)

    def complete_parts(self, design: pd.DataFrame, design_digest: str,
                       needed: np.ndarray | None = None, horizon: np.ndarray | None = None) -> list[PartInfo]:
        """The parts, refusing anything but a verified set that holds every realization of the
        design (or every one ``needed`` marks, for a sequential design, each at least at the
        ``horizon`` its rule asks for)."""
        remedy = self.command("simulate")
        if not self.results_dir.is_dir():
            raise StoreError(self.results_dir, "does not exist", remedy)
        scan = self.scan_results(design, design_digest)
        if scan.rejected:
            path, reason = scan.rejected[0]
            more = f" (and {len(scan.rejected) - 1} more)" if len(scan.rejected) > 1 else ""
            raise StoreError(path, reason + more, remedy)
        held = np.zeros(len(design), dtype=bool)
        held[scan.covered()] = True
        wanted = np.ones(len(design), dtype=bool) if needed is None else np.asarray(needed, dtype=bool)
        if (wanted & ~held).any():
            what = "the design's" if needed is None else "the sequential rules' (pipeline/analysis/review/sequential.py)"
            raise StoreError(self.results_dir, f"holds {int((wanted & held).sum())} of {what} "
                             f"{int(wanted.sum())} realizations", remedy)
        if horizon is not None:
            short = wanted & ~(scan.held_horizons(len(design)) >= np.asarray(horizon) * (1 - 1e-9))
            if short.any():
                raise StoreError(self.results_dir, f"holds {int(short.sum())} of the sequential rules' realizations "
                                 "at a shorter horizon than they ask for", remedy)
        return scan.parts

    def read_held_results(self, design: pd.DataFrame, design_digest: str) -> pd.DataFrame:
        """Every realization the verified parts hold, complete or not (a sequential design's
        rounds read them); a part the store cannot verify is refused."""
        if not self.results_dir.is_dir():
            return pd.DataFrame(columns=["realization"])
        scan = self.scan_results(design, design_digest)
        if scan.rejected:
            path, reason = scan.rejected[0]
            raise StoreError(path, reason, self.command("simulate"))
        if not scan.parts:
            return pd.DataFrame(columns=["realization"])
        return self._results_frame(scan.parts, self.command("simulate"))

    def read_results(self, design: pd.DataFrame, design_digest: str, plan=None) -> Results:
        """All results of the design, verified and complete, with their results hash.

        ``plan``: for a sequential design, a function of the held results returning
        ``(needed, horizon, done)`` (one bool per design row, the horizon each needed row must be
        held at, and whether its rules are finished): the results must hold every needed
        realization of finished rules at its horizon, and only those are read.
        """
        remedy = self.command("simulate")
        if plan is None:
            parts = self.complete_parts(design, design_digest)
            return Results(self._results_frame(parts, remedy), results_hash(parts), parts)
        held = self.read_held_results(design, design_digest)
        needed, horizon, done = plan(held)
        parts = self.complete_parts(design, design_digest, needed, horizon)
        if not done:
            raise StoreError(self.results_dir, "holds realizations its sequential rules have not finished with", remedy)
        frame = held[needed[held["realization"].to_numpy(dtype=np.int64)]]
        used = [p for p in parts if needed[p.first:p.last + 1].any()]
        return Results(frame.reset_index(drop=True), results_hash(used), used)

    # ---- rare-event estimates (subset simulation), one file per scenario and repeat ----
    # (RARE_NAME below: the names rare_event_path gives)
    def rare_event_path(self, scenario: str, repeat: int = 0) -> Path:
        slug = re.sub(r"[^A-Za-z0-9_.-]", "_", scenario)
        return self.rare_events_dir / f"rare-{slug}-{json_digest(scenario)[:8]}-r{int(repeat):02d}.parquet"

    def write_rare_event(self, design_digest: str, scenario: str, options: dict, levels: pd.DataFrame,
                         summary: dict, repeat: int = 0) -> str:
        """Write one repeat of one scenario's subset simulation (levels and estimate), atomically."""
        return write_table(levels, self.rare_event_path(scenario, repeat),
                           {"kind": "rare_event", "design_hash": design_digest, "kernel": code_fingerprint(),
                            "scenario": scenario, "repeat": int(repeat), "options": options, "summary": summary})

    def read_rare_event(self, design_digest: str, scenario: str, options: dict, repeat: int = 0,
                        refuse: bool = True) -> tuple[pd.DataFrame, dict] | None:
        """One repeat's verified estimate: of this design, this simulation code, these estimator
        options and this repeat. ``refuse``: raise StoreError naming the file (analyze, report);
        else None (simulate then recomputes it)."""
        path = self.rare_event_path(scenario, repeat)
        remedy = self.command("simulate")
        try:
            frame, meta = read_table(path, "rare_event", remedy)
        except StoreError:
            if refuse:
                raise
            return None
        problem = None
        if meta.get("design_hash") != design_digest:
            problem = f"was computed for design {meta.get('design_hash')}, the current design is {design_digest}"
        elif meta.get("kernel") != code_fingerprint():
            problem = "was computed by other simulation code"
        elif meta.get("scenario") != scenario or meta.get("options") != options or meta.get("repeat") != repeat:
            problem = "was computed for another scenario, other rare-event options or another repeat"
        if problem is None:
            return frame, meta
        if refuse:
            raise StoreError(path, problem, remedy)
        return None

    def read_rare_repeats(self, design_digest: str, spec) -> list[tuple[pd.DataFrame, dict]]:
        """Every repeat of a scenario's rare event (``spec`` an expanded scenario), verified."""
        options = spec.rare_event.estimator_options()
        return [self.read_rare_event(design_digest, spec.name, options, k) for k in range(spec.rare_event.repeats)]

    def remove_stale_rare_events(self, keep: set[Path]) -> list[Path]:
        """Delete rare-event files the study no longer asks for (a repeat beyond ``repeats``, a
        scenario gone, a file from before repeats); returns what was removed."""
        if not self.rare_events_dir.is_dir():
            return []
        stale = [p for p in sorted(self.rare_events_dir.glob("rare-*.parquet"))
                 if p not in keep and RARE_NAME.fullmatch(p.name) and p.is_file() and not p.is_symlink()
                 and _written_by_bha(p, "rare_event")]
        for path in stale:  # a file bha did not write (another name, no bha metadata) is left alone
            path.unlink()
        return stale

    def stored_result(self, realization: int) -> dict | None:
        """The stored result row of one realization (a plain dict), or None when no part holds it.
        Unverified: for comparing a replay with what the simulate stage wrote."""
        if not self.results_dir.is_dir():
            return None
        for path in sorted(self.results_dir.glob("part-*.parquet")):
            match = PART_NAME.fullmatch(path.name)
            if match and int(match.group(1)) <= realization <= int(match.group(2)):
                frame = pd.read_parquet(path, filters=[("realization", "==", realization)])
                return frame.iloc[0].to_dict() if len(frame) else None
        return None

    def read_trajectories(self, parts: list[PartInfo]) -> pd.DataFrame:
        """The recorded trajectories of verified parts, as one long table."""
        remedy = self.command("simulate")
        frames = [self._read_verified(p.trajectories, "trajectories", remedy)[0] for p in parts
                  if p.trajectories is not None]
        if not frames:
            return pd.DataFrame(columns=["realization", "scenario", "replicate", "t", "x", "y", "vx", "vy", "r",
                                         "theta", "whirl_speed", "phi"])
        return pd.concat(frames, ignore_index=True)

    def log_run(self, record: dict) -> None:
        """Append one simulate run's record (timings, counts) to ``runs.jsonl``: a log that no
        stage depends on."""
        self.data_dir.mkdir(parents=True, exist_ok=True)
        problem = self.run_log_problem()
        if problem is not None:
            raise StoreError(self.run_log_path, problem, "remove it (bha writes the run log itself)")
        with open(self.run_log_path, "a") as handle:
            handle.write(json.dumps(_jsonable(record)) + "\n")

    def run_log_problem(self) -> str | None:
        """Why the run log cannot be appended to (a named pipe, a folder, a link), or None: the
        simulate stage asks before it runs anything."""
        path = self.run_log_path
        if os.path.islink(path):
            return "is a link, not the run log bha writes"
        return file_problem(path) if os.path.lexists(path) else None

    def runs(self, design_digest: str) -> list[dict]:
        """The logged simulate runs of the current design (unreadable lines, and records whose
        timings are not finite non-negative numbers, are skipped: it is a log, not an input)."""
        if not self.run_log_path.is_file():
            return []
        runs = []
        for line in self.run_log_path.read_text(errors="replace").splitlines():
            try:
                record = json.loads(line)
            except ValueError:
                continue
            if isinstance(record, dict) and record.get("design_hash") == design_digest and all(
                    _is_duration(record.get(key, 0.0)) for key in ("wall_seconds", "kernel_seconds")):
                runs.append(record)
        return runs

    # ---- analysis ----
    def analysis_options_hash(self) -> str:
        """The options the analyze stage reads beside the results: ``analysis`` and ``operation``
        (the exposure a rate's P(within the exposure) is for), so that a report never shows
        numbers made for other options."""
        study = self.study.model_dump(mode="json")
        return json_digest({"analysis": study["analysis"], "operation": study["operation"]})

    def begin_analysis(self) -> None:
        """Invalidate the current analysis before rewriting it: an interrupted analyze leaves
        no manifest, and the report refuses to run on what it left."""
        self.manifest_path.unlink(missing_ok=True)

    def write_analysis(self, tables: dict[str, pd.DataFrame], provenance: dict) -> dict:
        """Write every table, remove the tables this analysis does not produce, then the
        manifest. ``provenance``: design_hash, results_hash (the options and study hashes are
        added here). Returns the manifest."""
        provenance = {**provenance, "options_hash": self.analysis_options_hash(), "study_hash": self.study_hash()}
        digests = {}
        for name, table in tables.items():
            digests[name] = write_table(table, self.analysis_dir / f"{name}.parquet",
                                        {"kind": f"analysis/{name}", **provenance}, column_units(name, table.columns))
        for path in self.analysis_dir.glob("*.parquet"):  # a table of an earlier analysis, not a file of the user's
            if path.stem not in tables and _written_by_bha(path, f"analysis/{path.stem}") and not path.is_symlink():
                path.unlink()
        manifest = {"kind": "analysis", "format": FORMAT_VERSION, **provenance, "tables": digests}
        manifest["digest"] = json_digest(manifest)
        write_atomic(self.manifest_path, json.dumps(manifest, indent=2, sort_keys=True), fsync=False)
        return manifest

    def write_metrics(self, metrics: dict, plots: dict[str, pd.DataFrame], plot_names: frozenset[str]) -> None:
        """``metrics.json`` and the plot CSVs, for ``dvc metrics`` and ``dvc plots``. ``plot_names``:
        every plot CSV an analysis may write; one of those this analysis does not write is removed,
        any other CSV in the folder (the user's) is left alone."""
        self.plots_dir.mkdir(parents=True, exist_ok=True)
        for name, frame in plots.items():
            with atomic_path(self.plots_dir / f"{name}.csv", fsync=False) as temporary:
                frame.to_csv(temporary, index=False)
        for path in self.plots_dir.glob("*.csv"):
            if path.stem in plot_names and path.stem not in plots and path.is_file() and not path.is_symlink():
                path.unlink()
        write_atomic(self.metrics_path, json.dumps(_jsonable(metrics), indent=2), fsync=False)

    def read_analysis(self, design_digest: str, results_digest: str) -> tuple[dict[str, pd.DataFrame], dict]:
        """The analysis tables the manifest lists, verified to be made from the current
        results with the current options; returns (tables, manifest)."""
        remedy = self.command("analyze")
        where = display_path(self.analysis_dir)
        if not self.manifest_path.is_file():
            raise StoreError(self.analysis_dir, "holds no complete analysis (never run, or interrupted)", remedy)
        try:
            manifest = json.loads(self.manifest_path.read_text())
            if not isinstance(manifest, dict) or manifest.get("kind") != "analysis":
                raise ValueError
        except (OSError, ValueError):
            raise StoreError(self.manifest_path, "is not an analysis manifest written by bha", remedy) from None
        recorded = {k: v for k, v in manifest.items() if k != "digest"}
        if manifest.get("digest") != json_digest(recorded) or manifest.get("format") != FORMAT_VERSION:
            raise StoreError(self.manifest_path, "does not match its digest (edited, or another version of bha)", remedy)
        if manifest.get("design_hash") != design_digest:
            raise StoreError(self.analysis_dir, f"is older than {display_path(self.design_path)}", remedy)
        if manifest.get("results_hash") != results_digest:
            raise StoreError(self.analysis_dir, f"is older than {display_path(self.results_dir)}", remedy)
        if manifest.get("options_hash") != self.analysis_options_hash():
            raise StoreError(self.analysis_dir, f"was made with other analysis options than {self.study_file} "
                             "holds now", remedy)
        tables = {}
        for name, digest in sorted((manifest.get("tables") or {}).items()):
            frame, meta = read_table(self.analysis_dir / f"{name}.parquet", f"analysis/{name}", remedy)
            if meta.get("digest") != digest or meta.get("results_hash") != results_digest:
                raise StoreError(self.analysis_dir / f"{name}.parquet", f"is not the table {where}/manifest.json lists",
                                 remedy)
            tables[name] = frame
        return tables, manifest


    # ---- the report ----
    def write_report(self, html: str) -> Path:
        """Write ``reports/<name>.html`` atomically (a reader never sees half a report)."""
        return write_text_atomic(self.report_path, html)


def _is_duration(value) -> bool:
    """A finite, non-negative number of seconds (a boolean is not one)."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            and value >= 0)
