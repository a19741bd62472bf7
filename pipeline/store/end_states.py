"""Saved end states of a study's members (``data/<study>/end_states/``), so that a longer
``simulation.t_end`` continues every member from where it stopped instead of starting over.

With ``execution.keep_end_states: true`` the simulate stage writes one file per results part,
``states-FIRST-LAST.npz``: for each kernel call of the part (one per time step and stepping), the
kernel's lane buffers, sub-window accumulators and recorded trajectory rows
(:class:`pipeline.model.solver.ContinuationState`), and a JSON document that says what they
continue: the *lineage* (the design hash with the horizon taken out), the horizon, the kernel
fingerprint and the simulation section they were run with. A file is usable for a later run
whose lineage and kernel are the same and whose horizon is longer; the continued members then
equal a single run to the longer horizon bit for bit (tests/model/test_continuation.py).

:class:`EndStates` is the store's room for them: the window start and lineage a study's files
record, where a part's file lives, writing one, and which files a longer horizon continues and
which are stale (:meth:`EndStates.scan`).
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from ..reference.quantities import in_mm
from ..model.kernel import adaptive as A, fixed as F
from ..model.kernel.layout import ROW_COLLAR_CLEARANCE
from .atomic import TEMPORARY_MARK, atomic_path
from .files import _jsonable, design_hash, file_problem
from .provenance import code_fingerprint

STATE_NAME = re.compile(r"states-(\d{7})-(\d{7})\.npz")

#: The simulation keys a longer horizon may change: the horizon itself, and the sub-window count
#: that keeps the sub-window length (``burn_in`` enters the lineage as the window start it gives).
HORIZON_KEYS = ("t_end", "sub_windows", "burn_in")

#: Format of the end-state files; a file of another format is not continued. Format 3 holds, in
#: its document, one digest of the document itself and of its arrays (format 2: of the arrays only,
#: so a document edited to name other members passed), and each kernel call's phase digest.
END_STATE_FORMAT = 3

#: The arrays of each kernel call that an end-state file keeps.
ARRAY_NAMES = ("positions", "lanes", "segments", "trajectories")

#: The most bytes an end-state file may have, compressed and as its arrays expand: a member keeps
#: about 1 kB, a recorded one its trajectory rows (tens of MB at most), so 2 GiB is far beyond a
#: part's, and a file crafted to expand without end is refused before it is expanded.
MAX_END_STATE_BYTES = 2 << 30

#: The document key that holds :func:`content_digest`.
DIGEST_KEY = "content_digest"


def content_digest(document: dict, groups: list[dict]) -> str:
    """A digest of the document (every key but :data:`DIGEST_KEY`) and of every array of
    ``groups`` (names, dtypes, shapes and bytes, in order): kept in the document, it ties the
    arrays to the members and the run the document names, so that a file edited afterwards (its
    arrays, even in a zip rewritten with valid checksums, or its document, to name another part's
    members) is refused instead of continued."""
    import hashlib

    digest = hashlib.sha256()
    described = {key: value for key, value in document.items() if key != DIGEST_KEY}
    digest.update(json.dumps(_jsonable(described), sort_keys=True).encode())
    for k, group in enumerate(groups):
        for name in ARRAY_NAMES:
            array = np.ascontiguousarray(group[name])
            digest.update(f"g{k}_{name}:{array.dtype.str}:{array.shape}".encode())
            digest.update(array.tobytes())
    return digest.hexdigest()


def state_name(first: int, last: int) -> str:
    return f"states-{first:07d}-{last:07d}.npz"


def lineage_hash(design: pd.DataFrame, simulation: dict, window_start: float, base_params: dict) -> str:
    """The design hash with the horizon taken out: the design rows, the base parameters and the
    simulation section without :data:`HORIZON_KEYS`, with the window start (s) and the sub-window
    length (s) instead. Two studies of one lineage differ only in how long they run."""
    kept = {key: value for key, value in simulation.items() if key not in HORIZON_KEYS}
    kept["window_start"] = float(window_start)
    kept["sub_window_length"] = float(simulation["t_end"]) / int(simulation["sub_windows"])
    return design_hash(design, kept, base_params)


def write_end_states(path: Path, document: dict, groups: list[dict]) -> None:
    """Write one part's end states atomically: ``groups`` holds, per kernel call, its ``dt``,
    ``stepping``, ``positions`` (the members' rows in the part) and the arrays ``lanes``,
    ``segments`` and ``trajectories``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {}
    described = []
    for k, group in enumerate(groups):
        for name in ARRAY_NAMES:
            arrays[f"g{k}_{name}"] = np.asarray(group[name])
        described.append({"dt": float(group["dt"]), "stepping": str(group["stepping"]),
                          "retire_at": str(group.get("retire_at", "never")),
                          "phase_digest": str(group.get("phase_digest", ""))})
    document = _jsonable({**document, "kind": "end_states", "format": END_STATE_FORMAT, "groups": described})
    document[DIGEST_KEY] = content_digest(document, groups)
    arrays["document"] = np.frombuffer(json.dumps(document).encode(), dtype=np.uint8)
    with atomic_path(path, fsync=True) as temporary, open(temporary, "wb") as handle:
        np.savez_compressed(handle, **arrays)  # a handle: given a path, numpy would add ".npz"


def read_end_state_document(path: Path) -> dict:
    """The JSON document of an end-state file (ValueError when it is not one: also a named pipe,
    a device or a file that is or expands larger than :data:`MAX_END_STATE_BYTES`, before it is
    read)."""
    problem = file_problem(path, MAX_END_STATE_BYTES)
    if problem is not None:
        raise ValueError(problem)
    try:
        with zipfile.ZipFile(path) as archive:
            expanded = sum(entry.file_size for entry in archive.infolist())
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"is not a readable end-state file ({type(exc).__name__})") from None
    if expanded > MAX_END_STATE_BYTES:
        raise ValueError(f"expands to {expanded:,} bytes, more than the {MAX_END_STATE_BYTES:,} an end-state file "
                         "may hold")
    try:
        with np.load(path, allow_pickle=False) as data:
            document = json.loads(bytes(data["document"]).decode())
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, UnicodeDecodeError) as exc:
        raise ValueError(f"is not a readable end-state file ({type(exc).__name__})") from None
    if not isinstance(document, dict) or document.get("kind") != "end_states":
        raise ValueError("is not an end-state file")
    return document


def read_end_states(path: Path) -> tuple[dict, list[dict]]:
    """The document and the groups of an end-state file, every array read, CRC-checked and
    checked against the digest its document holds, and each kernel call's lane buffers checked
    for what a run can leave (:func:`saved_state_problem`)."""
    document = read_end_state_document(path)
    groups = []
    try:
        with np.load(io.BytesIO(Path(path).read_bytes()), allow_pickle=False) as data:
            for k, described in enumerate(document["groups"]):
                group = dict(described)
                for name in ARRAY_NAMES:
                    group[name] = data[f"g{k}_{name}"]
                groups.append(group)
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"is not a readable end-state file ({type(exc).__name__})") from None
    if document.get(DIGEST_KEY) != content_digest(document, groups):
        raise ValueError("holds a document or arrays that do not match its digest (changed after bha wrote it)")
    simulation = document.get("simulation") or {}
    for group in groups:
        try:
            problem = saved_state_problem(group["lanes"], str(group["stepping"]), float(document["t_end"]),
                                          float(simulation["max_penetration"]))
        except (KeyError, TypeError, ValueError) as exc:
            problem = f"an unreadable description ({type(exc).__name__})"
        if problem is not None:
            raise ValueError(f"holds no state a run can leave: {problem}")
    return document, groups


def saved_state_problem(lanes: np.ndarray, stepping: str, t_end: float, max_penetration: float) -> str | None:
    """What makes saved lane buffers impossible for a run to ``t_end`` (s), in words, or None.

    Checked per member, with the kernel's own rows: the member index of each column; for a member
    that has not failed, a finite state, its clock (adaptive) inside [0, t_end], and its position
    no deeper beyond the wall than ``max_penetration`` (the kernel fails a member there). A digest
    proves the file unchanged since it was written; these prove the arrays could come from a run.
    """
    lanes = np.asarray(lanes, dtype=np.float64)
    adaptive = stepping == "adaptive"
    rows = A.N_ADAPTIVE_ROWS if adaptive else F.N_LANE_ROWS
    if lanes.ndim != 2 or lanes.shape[0] != rows:
        return f"lane buffers of shape {lanes.shape}, the {stepping} kernel keeps {rows} rows per member"
    x_row, y_row, alive_row = (A.A_X, A.A_Y, A.A_ALIVE) if adaptive else (F.L_X, F.L_Y, F.L_ALIVE)
    alive = lanes[alive_row] > 0.0
    state = lanes[x_row:x_row + 4]
    if not np.isfinite(state[:, alive]).all():
        return "a non-finite state in a member that had not failed"
    if adaptive:
        if not np.array_equal(lanes[A.A_MEMBER], np.arange(lanes.shape[1])):  # each column its own member
            return "lane buffers out of member order"
        clock = lanes[A.A_T]
        if not ((clock >= 0.0) & (clock <= t_end)).all():
            bad = int(np.argmax(~((clock >= 0.0) & (clock <= t_end))))
            return f"member {bad}'s clock at {float(clock[bad]):g} s, outside the earlier run's [0, {t_end:g}] s"
    radius = np.hypot(lanes[x_row], lanes[y_row])
    depth = radius - lanes[ROW_COLLAR_CLEARANCE]
    if (depth[alive] > max_penetration).any():
        bad = int(np.flatnonzero(alive & (depth > max_penetration))[0])
        return (f"member {bad} {in_mm(depth[bad]):.3g} mm beyond the wall without having failed (the kernel fails "
                f"a member at {in_mm(max_penetration):g} mm)")
    return None


def distinct(a: float, b: float) -> tuple[str, str]:
    """``a`` and ``b`` with as few digits as show them different (6 where they are the same):
    0.666667 and 0.666667 are 0.6666666666666666 and 0.6666666666875."""
    for digits in range(6, 18):
        shown = f"{a:.{digits}g}", f"{b:.{digits}g}"
        if shown[0] != shown[1] or a == b:
            return shown
    return repr(a), repr(b)


class EndStates:
    """The end-state files of one study, one per results part: the window start and lineage they
    record, where a part's file lives, writing one, and which files a longer horizon continues.

    Parameters
    ----------
    study : the validated study.
    layout : its paths (:class:`~pipeline.store.layout.StudyLayout`).
    design_file : its design (:class:`~pipeline.store.design.DesignFile`), whose simulation
        section the lineage covers.
    """

    def __init__(self, study, layout, design_file):
        self.study = study
        self.layout = layout
        self.design_file = design_file

    def window_start(self) -> float:
        """The start of the study's analysis window, s (``burn_in: auto`` resolved by the solver's
        rule, :func:`pipeline.model.solver.resolved_burn_in`)."""
        from ..model.solver import resolved_burn_in

        return resolved_burn_in(float(self.study.simulation.t_end), self.study.simulation.window_start)

    def lineage(self, design: pd.DataFrame, base_params: dict) -> str:
        """The design hash of this study with its horizon taken out (:func:`lineage_hash`)."""
        return lineage_hash(design, self.design_file.hashed_simulation(), self.window_start(), base_params)

    def path(self, first: int, last: int) -> Path:
        return self.layout.end_states_dir / state_name(first, last)

    def write(self, first: int, last: int, groups: list[dict], *, lineage: str, design_digest: str,
              simulation: dict) -> None:
        """Write the end states of part first..last (:func:`write_end_states`): ``groups`` as the
        worker returned them, ``simulation`` the section its task ran (its horizon and sub-windows),
        ``lineage`` :meth:`lineage`."""
        write_end_states(self.path(first, last), {"first": first, "last": last, "lineage": lineage,
                                                  "t_end": simulation["t_end"], "design_hash": design_digest,
                                                  "kernel": code_fingerprint(), "simulation": simulation,
                                                  "window_start": self.window_start(),
                                                  "sub_window_length": simulation["t_end"] / simulation["sub_windows"]},
                         groups)

    def scan(self, design: pd.DataFrame, lineage: str, held_horizon: np.ndarray
             ) -> tuple[list[tuple[int, int, Path, dict]], list[tuple[Path, str]]]:
        """Judge every end-state file against the current study: (continuable, stale).

        ``held_horizon``: the horizon each realization's part holds it at (NaN: not held,
        :meth:`~pipeline.store.results.ResultsScan.held_horizons`). A file whose part is held at
        the horizon the file was saved at is current and kept (neither list): a rule may ask to
        continue it (a rate member's longer horizon). Continuable: of this lineage and kernel, a
        shorter horizon than the study's t_end, a range of the design that no current part holds
        and no other continuable file overlaps (the study's t_end was raised). Anything else is
        stale, with the reason."""
        continuable, stale = [], []
        if not self.layout.end_states_dir.is_dir():
            return continuable, stale
        t_end = float(self.study.simulation.t_end)
        held = np.isfinite(held_horizon)
        taken = held.copy()
        for path in sorted(self.layout.end_states_dir.iterdir()):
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
