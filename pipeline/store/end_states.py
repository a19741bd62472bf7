"""Saved end states of a study's members (``data/<study>/end_states/``), so that a longer
``simulation.t_end`` continues every member from where it stopped instead of starting over.

With ``execution.keep_end_states: true`` the simulate stage writes one file per results part,
``states-FIRST-LAST.npz``: for each kernel call of the part (one per time step and stepping), the
kernel's lane buffers, sub-window accumulators and recorded trajectory rows
(:class:`pipeline.model.solver.ContinuationState`), and a JSON document that says what they
continue: the *lineage* (the design hash with the horizon taken out), the horizon, the kernel
fingerprint and the simulation section they were run with. A file is usable for a later run
whose lineage and kernel are the same and whose horizon is longer; the continued members then
equal a single run to the longer horizon bit for bit (tests/test_continuation.py).
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from .atomic import atomic_path
from .files import _jsonable, design_hash

STATE_NAME = re.compile(r"states-(\d{7})-(\d{7})\.npz")

#: The simulation keys a longer horizon may change: the horizon itself, and the sub-window count
#: that keeps the sub-window length (``burn_in`` enters the lineage as the window start it gives).
HORIZON_KEYS = ("t_end", "sub_windows", "burn_in")

#: Format of the end-state files; a file of another format is not continued.
END_STATE_FORMAT = 1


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
        for name in ("positions", "lanes", "segments", "trajectories"):
            arrays[f"g{k}_{name}"] = np.asarray(group[name])
        described.append({"dt": float(group["dt"]), "stepping": str(group["stepping"]),
                          "retire_at": str(group.get("retire_at", "never"))})
    document = {**document, "kind": "end_states", "format": END_STATE_FORMAT, "groups": described}
    arrays["document"] = np.frombuffer(json.dumps(_jsonable(document)).encode(), dtype=np.uint8)
    with atomic_path(path, fsync=True) as temporary, open(temporary, "wb") as handle:
        np.savez_compressed(handle, **arrays)  # a handle: given a path, numpy would add ".npz"


def read_end_state_document(path: Path) -> dict:
    """The JSON document of an end-state file (ValueError when it is not one)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            document = json.loads(bytes(data["document"]).decode())
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, UnicodeDecodeError) as exc:
        raise ValueError(f"is not a readable end-state file ({type(exc).__name__})") from None
    if not isinstance(document, dict) or document.get("kind") != "end_states":
        raise ValueError("is not an end-state file")
    return document


def read_end_states(path: Path) -> tuple[dict, list[dict]]:
    """The document and the groups of an end-state file, every array read and CRC-checked."""
    document = read_end_state_document(path)
    groups = []
    try:
        with np.load(io.BytesIO(Path(path).read_bytes()), allow_pickle=False) as data:
            for k, described in enumerate(document["groups"]):
                group = dict(described)
                for name in ("positions", "lanes", "segments", "trajectories"):
                    group[name] = data[f"g{k}_{name}"]
                groups.append(group)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"is not a readable end-state file ({type(exc).__name__})") from None
    return document, groups
