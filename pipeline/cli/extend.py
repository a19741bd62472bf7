"""Raise a study's horizon until its rates are stationary: ``bha extend``.

What this is for: a rate per hour is reported only where the trend test finds the stationary part
of the run (``burn_in: auto``); near a critical speed the start-up transient can outlast the
horizon, and the rate then reads "not stationary by t_end" with no number. This rule runs the
study (sample, simulate, analyze), and while some rate is not stationary it doubles
``simulation.t_end`` and ``simulation.sub_windows`` in the study file (the sub-window length, and
so every earlier bound, stays the same), and runs again, up to ``--max-t-end``. With
``execution.keep_end_states: true`` each round continues every member from its end state
(docs/model.md section 5.2), so a round costs only the added time, and its results equal a run to
the longer horizon from the start, bit for bit.

The study file stays the record of what the results are: the rule edits exactly the two keys, in
place, found through the YAML nodes, keeping every other byte (comments, line endings), the file's
mode and a symbolic link to it, and checks the edit by reading the file back. A file it cannot
edit (read-only, flow style, an anchored value) is refused before the first round. An
interrupted round leaves a consistent file (written whole, by rename) and results the next
``bha extend`` or ``bha simulate`` goes on from.
"""

from __future__ import annotations

import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import yaml

from ..analysis.rates.tables import NOT_STATIONARY_NOTE
from ..model.config_input import ConfigError
from ..model.solver import DEFAULT_BURN_IN, MAX_SUB_WINDOWS
from ..store import StudyStore
from ..store.atomic import write_atomic
from ..store.lock import study_lock
from ..study.load import load_study

#: The lock file of a running ``bha extend`` in the study's data folder (beside the stages' .lock).
EXTEND_LOCK = ".extend.lock"

#: The tag YAML gives a merge key (``<<: *defaults``).
MERGE_TAG = "tag:yaml.org,2002:merge"

#: Relative slack when counting whole sub-windows under --max-t-end (binary residue of t_end / K).
_WINDOW_SLACK = 1e-9


@dataclass(frozen=True)
class ExtensionRound:
    """One run of the study: its horizon, and the rates not stationary by it ("scenario: event")."""

    t_end: float  # s
    sub_windows: int
    not_stationary: tuple[str, ...]


def next_horizon(t_end: float, sub_windows: int, max_t_end: float,
                 continues: Callable[[float, int], bool] | None = None) -> tuple[float, int] | None:
    """The next horizon (s) and sub-window count: twice the sub-windows of the same length, or the
    most that fit under ``max_t_end`` and MAX_SUB_WINDOWS; None when not one more fits. Only a
    count whose horizon gives the sub-window length to the last bit is taken, and one that
    ``continues(horizon, count)`` accepts (the end states of a horizon continue only where the
    longer run's sub-windows begin with the earlier ones, :func:`check_continuable`): 2/3 s
    sub-windows of 8 s run to 12 s in 18, not to 10.666667 s in 16."""
    window = t_end / sub_windows
    fitting = math.floor(max_t_end / window * (1.0 + _WINDOW_SLACK))
    for count in range(min(2 * sub_windows, fitting, MAX_SUB_WINDOWS), sub_windows, -1):
        horizon = t_end * count / sub_windows
        if horizon / count != window or horizon > max_t_end * (1.0 + _WINDOW_SLACK):
            continue
        if continues is None or continues(float(horizon), int(count)):
            return float(horizon), int(count)
    return None


def _continues(study) -> Callable[[float, int], bool]:
    """Whether the study's members at its step and stepping continue from ``t_end`` to a horizon
    of ``count`` sub-windows (:func:`pipeline.model.continuation.check_continuable`)."""
    from ..execution.worker import run_settings
    from ..model.continuation import check_continuable

    simulation = study.model_dump(mode="json")["simulation"]
    earlier = run_settings(simulation)

    def continues(horizon: float, count: int) -> bool:
        try:
            # the window start is the earlier one: where burn_in: auto moves it, every member starts
            # over whatever the sub-windows (the rounds say so), so only the sub-windows are asked here
            check_continuable(earlier, run_settings({**simulation, "t_end": horizon, "sub_windows": count,
                                                     "burn_in": earlier.burn_in_time}))
        except ValueError:
            return False
        return True

    return continues


def _scalar(value) -> str:
    """A YAML scalar as safe_dump writes it (16.0, 24), so that it reads back as the same number."""
    return yaml.safe_dump(value).splitlines()[0]


def editable_target(path: str | Path) -> Path:
    """The file an edit of ``path`` writes: the file a symbolic link points to (the link stays a
    link), refused (ConfigError) where it is not a regular file, has no write permission in its
    mode (read-only: refused even for root, who could write it), or sits in a folder where no
    file can be renamed into place."""
    source = str(path)
    target = Path(os.path.realpath(path))
    if not target.is_file():
        raise ConfigError("<file>", "is not a regular file bha can edit", source)
    mode = stat.S_IMODE(target.stat().st_mode)
    if not mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH) or not os.access(target, os.W_OK):
        raise ConfigError("<file>", f"is read-only (mode {mode:04o}): bha extend edits simulation.t_end in it; "
                          "make it writable, or raise t_end by hand", source)
    if not os.access(target.parent, os.W_OK | os.X_OK):
        raise ConfigError("<file>", f"lies in {target.parent}, where bha cannot write the edited file (it writes a "
                          "temporary file there and renames it into place)", source)
    return target


def set_simulation_keys(path: str | Path, values: dict[str, object], *, dry_run: bool = False) -> None:
    """Set keys of the top-level ``simulation:`` block of a study file in place.

    The keys are found through the YAML nodes (a key spelled ``"t_end"`` or ``t_end :`` is the
    same key), and only each value's own characters are replaced, so every other byte stays: the
    indentation, trailing comments, the line endings (CRLF stays CRLF). A key that is not there is
    added after the block's last key, with the file's line ending. A symbolic link is followed (the
    file it points to is edited, the link stays) and the file keeps its mode. The file is written
    whole (temporary file, then rename) and read back: the result must parse, without a duplicate
    key, to the old tree with exactly these keys changed, or it is not written. A ``simulation``
    in flow style (``simulation: {t_end: 8}``) is refused. ``dry_run``: make every check the
    edit would make, including the writability of the file, and write nothing.
    """
    source = str(path)
    target = editable_target(path)
    try:
        text = target.read_bytes().decode("utf-8")
        before = yaml.safe_load(text)
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ConfigError("<file>", f"cannot be edited: it is not valid UTF-8 YAML ({type(exc).__name__})",
                          source) from None
    block = _simulation_node(root)
    if block is None:
        raise ConfigError("simulation", "bha extend edits t_end in a block 'simulation:' with one key per line; "
                          "this file has none", source)
    if not isinstance(block, yaml.MappingNode) or not block.value:
        raise ConfigError("simulation", "the simulation block has no keys to edit", source)
    if any(key_node.tag == MERGE_TAG for key_node, _ in block.value):
        # a key of the merged mapping would stay beside the one written here: two horizons in one file
        raise ConfigError("simulation", "merges another mapping (<<:), whose keys bha extend cannot edit in place; "
                          "write the simulation keys out", source)
    newline = "\r\n" if "\r\n" in text else "\n"
    indent = " " * block.value[0][0].start_mark.column
    replacements = []  # (start, end, text), applied from the end
    for key, value in values.items():
        found = [node for key_node, node in block.value if isinstance(key_node, yaml.ScalarNode)
                 and key_node.value == key]
        if found:
            node = found[0]
            if not isinstance(node, yaml.ScalarNode):
                raise ConfigError(f"simulation.{key}", "is not a plain value bha can replace; set it by hand", source)
            replacements.append((node.start_mark.index, node.end_mark.index, _scalar(value)))
        else:  # after the line that holds the end of the block's last value
            end = block.value[-1][1].end_mark.index
            line_end = text.find("\n", end)
            at = len(text) if line_end < 0 else line_end + 1
            lead = newline if line_end < 0 and not text.endswith("\n") else ""
            replacements.append((at, at, f"{lead}{indent}{key}: {_scalar(value)}{newline}"))
    edited = text
    for start, end, piece in sorted(replacements, key=lambda r: (r[0], r[1]), reverse=True):
        edited = edited[:start] + piece + edited[end:]
    expected = {**before, "simulation": {**before["simulation"], **values}}
    if _parsed_without_duplicates(edited) != expected:
        raise ConfigError("simulation", "could not edit t_end and sub_windows in place (is the block written "
                          "one key per line?); set them by hand", source)
    if dry_run:
        return
    write_atomic(target, edited.encode("utf-8"), fsync=False, mode=stat.S_IMODE(target.stat().st_mode))


def _simulation_node(root):
    """The value node of the top-level key ``simulation`` (None when there is none)."""
    if not isinstance(root, yaml.MappingNode):
        return None
    for key_node, value in root.value:
        if isinstance(key_node, yaml.ScalarNode) and key_node.value == "simulation":
            if isinstance(value, yaml.MappingNode) and value.flow_style:
                return None
            return value
    return None


def _parsed_without_duplicates(text: str):
    """The tree of ``text``, or None where it does not parse or a mapping holds a key twice
    (PyYAML keeps the last; bha's study loader refuses the file)."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:  # the edit broke the file (e.g. removed an anchor a later key names)
        return None
    pending = [root]
    while pending:
        node = pending.pop()
        if isinstance(node, yaml.MappingNode):
            keys = [k.value for k, _ in node.value if isinstance(k, yaml.ScalarNode)]
            if len(keys) != len(set(keys)):
                return None
            pending.extend(v for _, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            pending.extend(node.value)
    return yaml.safe_load(text)


def not_stationary(rates) -> tuple[str, ...]:
    """The rates of a ``rates`` table that a longer horizon would help: "scenario: event"."""
    stuck = rates[rates["note"].astype(str).str.startswith(NOT_STATIONARY_NOTE)]
    return tuple(f"{row.scenario}: {row.event}" for row in stuck.itertuples())


def run_extend(study_file: str | Path, max_t_end: float, run_round: Callable[[object], dict], *,
               log=print) -> list[ExtensionRound]:
    """Run the study, raising its horizon until every rate is stationary or ``max_t_end`` (s) is
    reached; returns the rounds.

    ``run_round(study)`` runs the study's stages (sample, simulate, analyze: the CLI passes them,
    as no module but the CLI imports a stage) and returns the analysis tables.
    """
    if isinstance(max_t_end, bool) or not (math.isfinite(max_t_end) and max_t_end > 0):
        raise ConfigError("--max-t-end", f"must be a positive number of seconds, got {max_t_end!r}", "command line")
    study = load_study(study_file)
    if max_t_end < study.simulation.t_end:
        raise ConfigError("--max-t-end", f"{max_t_end:g} s is below the study's simulation.t_end = "
                          f"{study.simulation.t_end:g} s", "command line")
    # refused before anything runs: a file whose horizon cannot be edited in place
    set_simulation_keys(study_file, {"t_end": 2 * study.simulation.t_end, "sub_windows": 2}, dry_run=True)
    store = StudyStore(study, study_file)
    # one extension of a study at a time: each stage locks the study itself, and this lock keeps a
    # second `bha extend` from editing the file between another's rounds
    with study_lock(store.layout.data_dir, store.layout.data_dir / EXTEND_LOCK, "bha extend", log):
        return _rounds(study, study_file, max_t_end, run_round, log)


def _rounds(study, study_file, max_t_end: float, run_round, log) -> list[ExtensionRound]:
    rounds: list[ExtensionRound] = []
    while True:
        tables = run_round(study)
        if "rates" not in tables:
            raise ConfigError("simulation", "this study reports no rates (no scenario cases or envelope): there "
                              "is nothing to make stationary", str(study_file))
        simulation = study.simulation
        stuck = not_stationary(tables["rates"])
        rounds.append(ExtensionRound(simulation.t_end, simulation.sub_windows, stuck))
        if not stuck:
            log(f"every rate is stationary by t_end = {simulation.t_end:g} s")
            return rounds
        following = next_horizon(simulation.t_end, simulation.sub_windows, max_t_end, _continues(study))
        shown = ", ".join(stuck[:4]) + (f" and {len(stuck) - 4} more" if len(stuck) > 4 else "")
        if following is None:
            log(f"{len(stuck)} rates are still not stationary by t_end = {simulation.t_end:g} s ({shown}), and no "
                f"longer horizon of {simulation.t_end / simulation.sub_windows:g} s sub-windows fits under "
                f"--max-t-end {max_t_end:g} s and {MAX_SUB_WINDOWS} sub-windows")
            return rounds
        t_end, sub_windows = following
        log(f"{len(stuck)} rates not stationary by t_end = {simulation.t_end:g} s ({shown}): raising "
            f"simulation.t_end to {t_end:g} s and sub_windows to {sub_windows}")
        if not study.execution.keep_end_states:
            log("execution.keep_end_states is false: every member starts over from t = 0 (with true, each "
                "continues from its end state)")
        window_start = StudyStore(study, study_file).end_states.window_start()
        set_simulation_keys(study_file, {"t_end": t_end, "sub_windows": sub_windows})
        study = load_study(study_file)
        moved = StudyStore(study, study_file).end_states.window_start()
        if study.execution.keep_end_states and moved != window_start:
            log(f"burn_in: auto starts the window at min({DEFAULT_BURN_IN:g} s, t_end / 2): it moves from "
                f"{window_start:g} s to {moved:g} s, so every member starts over (a fixed burn_in, or "
                f"t_end >= {2 * DEFAULT_BURN_IN:g} s, continues them)")
