"""The store of one study: the object every stage opens, which holds the study's lock and its rooms.

Each room holds one kind of file of the study and checks it against the links of the
provenance chain it records (:mod:`pipeline.store`):

- ``layout`` (:class:`~pipeline.store.layout.StudyLayout`): every path of the study, and the
  command that brings a file up to date;
- ``design`` (:class:`~pipeline.store.design.DesignFile`): ``design.parquet``, the study hash
  and the simulation section the design hash covers;
- ``results`` (:class:`~pipeline.store.results.ResultParts`): the parts under ``results/`` and
  their trajectory files, scanned, verified, read and written;
- ``end_states`` (:class:`~pipeline.store.end_states.EndStates`): the kept end states, their
  window start and lineage, which a longer horizon continues and which are stale;
- ``rare_events`` (:class:`~pipeline.store.rare_events.RareEventFiles`): one subset-simulation
  estimate per scenario and repeat;
- ``run_log`` (:class:`~pipeline.store.run_log.RunLog`): ``runs.jsonl``, one line per simulate run;
- ``analysis`` (:class:`~pipeline.store.analysis_outputs.AnalysisFiles`): the analysis tables
  and their manifest, ``metrics.json`` and the plot CSVs;
- ``report`` (:class:`~pipeline.store.analysis_outputs.ReportFile`): ``reports/<name>.html``.
"""

from __future__ import annotations

from pathlib import Path

from .analysis_outputs import AnalysisFiles, ReportFile
from .design import DesignFile
from .end_states import EndStates
from .layout import StudyLayout
from .lock import study_lock
from .rare_events import RareEventFiles
from .results import ResultParts
from .run_log import RunLog


class StudyStore:
    """The files of one study, room by room.

    Parameters
    ----------
    study : the validated :class:`~pipeline.study.schema.Study`.
    study_file : the study file as the user named it, for the commands in messages.
    root : the project root (default: the current directory).
    """

    def __init__(self, study, study_file: str | Path, root: str | Path | None = None):
        self.study = study
        self.layout = StudyLayout(study, study_file, root)
        self.design = DesignFile(study, self.layout)
        self.results = ResultParts(study, self.layout)
        self.end_states = EndStates(study, self.layout, self.design)
        self.rare_events = RareEventFiles(self.layout)
        self.run_log = RunLog(self.layout)
        self.analysis = AnalysisFiles(study, self.layout, self.design)
        self.report = ReportFile(self.layout)

    def lock(self, command: str, log=print):
        """Hold the study's lock while ``command`` runs (:func:`pipeline.store.lock.study_lock`)."""
        return study_lock(self.layout.data_dir, self.layout.lock_path, command, log)
