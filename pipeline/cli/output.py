"""What the ``bha`` commands share for their output: where an output file may go (checked before any
work) and how a realization's summary is printed. A module of its own so that the command line
(:mod:`pipeline.cli.commands`) and the replay (:mod:`pipeline.execution.replay`) use one copy without importing each
other.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from ..model.params import ConfigError, short_repr
from ..store import display_path
from ..store.atomic import name_problem


def output_path(text: Path, flag: str, folders: tuple[str, ...], suffixes: tuple[str, ...]) -> Path:
    """An output file named on the command line, checked before any work: inside one of the
    project's ``folders``, with one of ``suffixes``, not a folder, in a place we can write."""
    from ..study.paths import project_root

    if "\0" in str(text):
        raise ConfigError(flag, "the path holds a null byte", "command line")
    root = project_root()
    path = (root / text).resolve()
    if path.is_dir():
        raise ConfigError(flag, f"{display_path(path)} is a folder, not a file", "command line")
    allowed = [(root / folder).resolve() for folder in folders]
    if not any(folder in path.parents for folder in allowed):
        raise ConfigError(flag, f"must name a file inside {' or '.join(f + '/' for f in folders)} of the project, "
                          f"got {short_repr(str(text))}", "command line")
    if path.suffix.lower() not in suffixes:
        raise ConfigError(flag, f"must end in {' or '.join(suffixes)}, got {short_repr(str(text))}", "command line")
    too_long = name_problem(path)
    if too_long is not None:
        raise ConfigError(flag, f"{short_repr(str(text))} {too_long}", "command line")
    existing = next(parent for parent in path.parents if parent.exists())
    if not existing.is_dir() or not os.access(existing, os.W_OK):
        raise ConfigError(flag, f"{display_path(existing)} cannot be written", "command line")
    return path


#: Most memory a recorded trajectory may take, bytes: its rows (t_end / dt / every) times the
#: kernel's record (5 floats) and the table's 9 columns, with a copy (about 200 bytes a row).
MAX_TRAJECTORY_BYTES = 2 << 30
TRAJECTORY_ROW_BYTES = 8 * (5 + 2 * 9 + 2)


def check_recording(rows: int, every: int) -> None:
    """Refuse (ConfigError naming ``--every``) a recording of ``rows`` rows, one every ``every``
    steps, that would take more than :data:`MAX_TRAJECTORY_BYTES`, before anything runs."""
    if rows * TRAJECTORY_ROW_BYTES > MAX_TRAJECTORY_BYTES:
        need = rows * TRAJECTORY_ROW_BYTES / 2**30
        raise ConfigError("--every", f"recording {rows:.3g} rows needs about {need:.3g} GiB, more than "
                          f"{MAX_TRAJECTORY_BYTES >> 30} GiB: record every {math.ceil(every * need / 2)} steps "
                          "or fewer seconds", "command line")


def print_summary(summary: dict, params) -> None:
    """The realization's quantities, each with its SI unit (the vocabulary's)."""
    from ..reference.vocabulary import QUANTITIES

    width = max(len(k) for k in summary)
    for key, value in summary.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        unit = QUANTITIES[key].unit if key in QUANTITIES else ""
        unit = "" if unit in ("-", "bool", "count") else unit
        print(f"  {key:<{width}}  {text} {unit}".rstrip())
    print(f"  {'c_0 (collar-wall clearance)':<{width}}  {params.derived.collar_clearance:.6g} m")
    print(f"  {'rolling whirl speed':<{width}}  {params.derived.rolling_whirl_speed:.6g} rad/s")
