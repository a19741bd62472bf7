"""The design of a study, ``data/<name>/design.parquet``, and the study content it is drawn from.

:class:`DesignFile` writes the design with its *study hash* (a digest of the study's sampling
keys and of the BHA files' bytes) and its *design hash* (:func:`~pipeline.store.files.design_hash`),
and reads it back verified and checked against the study file as it is now: a study changed
since ``bha sample`` in a key that decides the design is refused, naming the keys. These are the
first links of the provenance chain: every part records the design hash, the analysis manifest
the study hash, and the end states' lineage the simulation section the design hash covers
(:meth:`DesignFile.hashed_simulation`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .errors import StoreError, display_path
from .files import design_hash, file_digest, json_digest, read_table, write_table

#: The study keys that decide the design (and, through it, the results).
SAMPLING_KEYS = ("seed", "simulation", "scenarios", "sweeps", "grids", "audit", "sensitivity", "candidates", "envelope")


class DesignFile:
    """The design of one study: its study hash, written and read verified.

    Parameters
    ----------
    study : the validated study.
    layout : its paths (:class:`~pipeline.store.layout.StudyLayout`).
    """

    def __init__(self, study, layout):
        self.study = study
        self.layout = layout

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

    def hashed_simulation(self) -> dict:
        """What of the study decides how its members run: the simulation section, and the groups
        whose members retire at an onset (``envelope.rates_only``; absent when none do, so that a
        study without it keeps its design hash)."""
        simulation = self.study.model_dump(mode="json")["simulation"]
        retire = self.study.retire_at()
        return {**simulation, "retire_at": retire} if retire else simulation

    # ---- the file ----
    def write(self, design: pd.DataFrame, base_params: dict) -> str:
        """Write the design with its study hash and design hash; returns the design hash."""
        digest = design_hash(design, self.hashed_simulation(), base_params)
        write_table(design, self.layout.design_path, {
            "kind": "design", "design_hash": digest, "study_hash": self.study_hash(),
            "sampling": self.sampling_content(), "study": self.study.model_dump(mode="json")})
        return digest

    def read(self) -> tuple[pd.DataFrame, dict]:
        """The design, verified and checked against the current study file."""
        remedy = self.layout.command("sample")
        design, meta = read_table(self.layout.design_path, "design", remedy)
        if "realization" not in design or not np.array_equal(design["realization"].to_numpy(), np.arange(len(design))):
            raise StoreError(self.layout.design_path, "does not number its realizations 0..n-1", remedy)
        if meta.get("study_hash") != self.study_hash():
            changed = self._changed_keys(meta.get("sampling") or {})
            raise StoreError(self.layout.study_file, f"changed since `bha sample` drew "
                             f"{display_path(self.layout.design_path)} "
                             f"({', '.join(changed) or 'sampling content'})", remedy)
        return design, meta

    def _changed_keys(self, recorded: dict) -> list[str]:
        now = self.sampling_content()
        names = {"bha_file": f"the BHA file {self.study.bha}"}
        return [names.get(key, key) for key in now if json_digest(now.get(key)) != json_digest(recorded.get(key))]
