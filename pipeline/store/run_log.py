"""The run log of a study, ``data/<name>/runs.jsonl``: one JSON line per ``bha simulate`` run
(its timings and counts).

:class:`RunLog` appends a run's record, says before a run whether the log can be appended to,
and gives back the runs of a design for the report's run section. It is a log, not an input:
no stage depends on it, and a line it cannot read is skipped.
"""

from __future__ import annotations

import json
import math
import os

from .errors import StoreError
from .files import _jsonable, file_problem


class RunLog:
    """The logged simulate runs of one study.

    Parameters
    ----------
    layout : the study's paths (:class:`~pipeline.store.layout.StudyLayout`).
    """

    def __init__(self, layout):
        self.layout = layout

    def append(self, record: dict) -> None:
        """Append one simulate run's record (timings, counts) to ``runs.jsonl``: a log that no
        stage depends on."""
        self.layout.data_dir.mkdir(parents=True, exist_ok=True)
        problem = self.problem()
        if problem is not None:
            raise StoreError(self.layout.run_log_path, problem, "remove it (bha writes the run log itself)")
        with open(self.layout.run_log_path, "a") as handle:
            handle.write(json.dumps(_jsonable(record)) + "\n")

    def problem(self) -> str | None:
        """Why the run log cannot be appended to (a named pipe, a folder, a link), or None: the
        simulate stage asks before it runs anything."""
        path = self.layout.run_log_path
        if os.path.islink(path):
            return "is a link, not the run log bha writes"
        return file_problem(path) if os.path.lexists(path) else None

    def runs(self, design_digest: str) -> list[dict]:
        """The logged simulate runs of the current design (unreadable lines, and records whose
        timings are not finite non-negative numbers, are skipped: it is a log, not an input)."""
        if not self.layout.run_log_path.is_file():
            return []
        runs = []
        for line in self.layout.run_log_path.read_text(errors="replace").splitlines():
            try:
                record = json.loads(line)
            except ValueError:
                continue
            if isinstance(record, dict) and record.get("design_hash") == design_digest and all(
                    _is_duration(record.get(key, 0.0)) for key in ("wall_seconds", "kernel_seconds")):
                runs.append(record)
        return runs


def _is_duration(value) -> bool:
    """A finite, non-negative number of seconds (a boolean is not one)."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            and value >= 0)
