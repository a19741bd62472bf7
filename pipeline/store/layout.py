"""Where the files of one study live: its folders and files under ``data/<name>/``, its report
under ``reports/``, and the command that brings a file up to date.

:class:`StudyLayout` names paths and reads or writes nothing. Each room of the store
(:class:`~pipeline.store.study_store.StudyStore`) takes the paths it holds from it, and names
the files inside its own folders itself: a results part and its trajectory file
(:mod:`.results`), an end-state file (:mod:`.end_states`), a rare-event file (:mod:`.rare_events`).
"""

from __future__ import annotations

from pathlib import Path

from .errors import display_path


class StudyLayout:
    """The paths of one study.

    Parameters
    ----------
    study : the validated :class:`~pipeline.study.schema.Study`.
    study_file : the study file as the user named it, for the commands in messages.
    root : the project root (default: the current directory).
    """

    def __init__(self, study, study_file: str | Path, root: str | Path | None = None):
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
        self.metrics_path = self.data_dir / "metrics.json"
        self.plots_dir = self.data_dir / "plots"
        self.run_log_path = self.data_dir / "runs.jsonl"
        self.lock_path = self.data_dir / ".lock"
        self.report_path = self.root / "reports" / f"{study.name}.html"

    def command(self, stage: str) -> str:
        """The command that brings a file of ``stage`` up to date: the remedy of a refusal."""
        return f"run `bha {stage} --study {self.study_file}`"
