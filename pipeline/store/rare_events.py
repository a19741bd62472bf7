"""The rare-event files of a study: one subset-simulation estimate per scenario and repeat,
``rare_events/rare-<scenario>-<digest>-rNN.parquet`` (the levels as rows, the estimate in the
metadata).

:class:`RareEventFiles` names each file, writes it atomically with what it was computed from
(the design hash, the code fingerprint, the scenario, the estimator options and the repeat),
reads it back verified against all of those, and removes the files bha wrote that the study
no longer asks for (a file bha did not write is left alone).
"""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from .errors import StoreError
from .files import json_digest, read_table, write_table, written_by_bha
from .provenance import code_fingerprint

#: The name of a rare-event file bha writes (:meth:`RareEventFiles.path`).
RARE_NAME = re.compile(r"rare-[A-Za-z0-9_.-]+-[0-9a-f]{8}-r\d{2}\.parquet")


class RareEventFiles:
    """The rare-event estimates of one study, one file per scenario and repeat.

    Parameters
    ----------
    layout : the study's paths (:class:`~pipeline.store.layout.StudyLayout`).
    """

    def __init__(self, layout):
        self.layout = layout

    def path(self, scenario: str, repeat: int = 0) -> Path:
        slug = re.sub(r"[^A-Za-z0-9_.-]", "_", scenario)
        return self.layout.rare_events_dir / f"rare-{slug}-{json_digest(scenario)[:8]}-r{int(repeat):02d}.parquet"

    def write(self, design_digest: str, scenario: str, options: dict, levels: pd.DataFrame,
              summary: dict, repeat: int = 0) -> str:
        """Write one repeat of one scenario's subset simulation (levels and estimate), atomically."""
        return write_table(levels, self.path(scenario, repeat),
                           {"kind": "rare_event", "design_hash": design_digest, "kernel": code_fingerprint(),
                            "scenario": scenario, "repeat": int(repeat), "options": options, "summary": summary})

    def read(self, design_digest: str, scenario: str, options: dict, repeat: int = 0,
             refuse: bool = True) -> tuple[pd.DataFrame, dict] | None:
        """One repeat's verified estimate: of this design, this simulation code, these estimator
        options and this repeat. ``refuse``: raise StoreError naming the file (analyze, report);
        else None (simulate then recomputes it)."""
        path = self.path(scenario, repeat)
        remedy = self.layout.command("simulate")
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

    def read_repeats(self, design_digest: str, spec) -> list[tuple[pd.DataFrame, dict]]:
        """Every repeat of a scenario's rare event (``spec`` an expanded scenario), verified."""
        options = spec.rare_event.estimator_options()
        return [self.read(design_digest, spec.name, options, k) for k in range(spec.rare_event.repeats)]

    def remove_stale(self, keep: set[Path]) -> list[Path]:
        """Delete rare-event files the study no longer asks for (a repeat beyond ``repeats``, a
        scenario gone, a file from before repeats); returns what was removed."""
        if not self.layout.rare_events_dir.is_dir():
            return []
        stale = [p for p in sorted(self.layout.rare_events_dir.glob("rare-*.parquet"))
                 if p not in keep and RARE_NAME.fullmatch(p.name) and p.is_file() and not p.is_symlink()
                 and written_by_bha(p, "rare_event")]
        for path in stale:  # a file bha did not write (another name, no bha metadata) is left alone
            path.unlink()
        return stale
