"""What the analyze and report stages write: the analysis tables and their manifest, the metrics
and plot CSVs, and the report.

:class:`AnalysisFiles` writes every table of an analysis under ``analysis/`` (each column with
its unit from the data dictionary), removes the tables of an earlier analysis this one does not
produce, and writes ``analysis/manifest.json`` last: the design hash, the results hash, the
options hash (of the study's ``analysis`` and ``operation`` sections), the study hash and each
table's digest. It reads them back only through the manifest, checked against the current
design, results and options. Beside them it writes ``metrics.json`` (``dvc metrics``) and the
plot CSVs under ``plots/`` (``dvc plots``). :class:`ReportFile` writes ``reports/<name>.html``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from .atomic import atomic_path, write_atomic
from .errors import StoreError, display_path
from .files import FORMAT_VERSION, _jsonable, json_digest, read_table, write_table, write_text_atomic, written_by_bha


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


class AnalysisFiles:
    """The analysis of one study: its tables, manifest, metrics and plot CSVs.

    Parameters
    ----------
    study : the validated study (its analysis options).
    layout : its paths (:class:`~pipeline.store.layout.StudyLayout`).
    design_file : its design (:class:`~pipeline.store.design.DesignFile`), whose study hash the
        manifest records.
    """

    def __init__(self, study, layout, design_file):
        self.study = study
        self.layout = layout
        self.design_file = design_file

    def options_hash(self) -> str:
        """The options the analyze stage reads beside the results: ``analysis`` and ``operation``
        (the exposure a rate's P(within the exposure) is for), so that a report never shows
        numbers made for other options."""
        study = self.study.model_dump(mode="json")
        return json_digest({"analysis": study["analysis"], "operation": study["operation"]})

    def begin(self) -> None:
        """Invalidate the current analysis before rewriting it: an interrupted analyze leaves
        no manifest, and the report refuses to run on what it left."""
        self.layout.manifest_path.unlink(missing_ok=True)

    def write(self, tables: dict[str, pd.DataFrame], provenance: dict) -> dict:
        """Write every table, remove the tables this analysis does not produce, then the
        manifest. ``provenance``: design_hash, results_hash (the options and study hashes are
        added here). Returns the manifest."""
        provenance = {**provenance, "options_hash": self.options_hash(), "study_hash": self.design_file.study_hash()}
        digests = {}
        for name, table in tables.items():
            digests[name] = write_table(table, self.layout.analysis_dir / f"{name}.parquet",
                                        {"kind": f"analysis/{name}", **provenance}, column_units(name, table.columns))
        for path in self.layout.analysis_dir.glob("*.parquet"):  # a table of an earlier analysis, not a file of the user's
            if path.stem not in tables and written_by_bha(path, f"analysis/{path.stem}") and not path.is_symlink():
                path.unlink()
        manifest = {"kind": "analysis", "format": FORMAT_VERSION, **provenance, "tables": digests}
        manifest["digest"] = json_digest(manifest)
        write_atomic(self.layout.manifest_path, json.dumps(manifest, indent=2, sort_keys=True), fsync=False)
        return manifest

    def write_metrics(self, metrics: dict, plots: dict[str, pd.DataFrame], plot_names: frozenset[str]) -> None:
        """``metrics.json`` and the plot CSVs, for ``dvc metrics`` and ``dvc plots``. ``plot_names``:
        every plot CSV an analysis may write; one of those this analysis does not write is removed,
        any other CSV in the folder (the user's) is left alone."""
        self.layout.plots_dir.mkdir(parents=True, exist_ok=True)
        for name, frame in plots.items():
            with atomic_path(self.layout.plots_dir / f"{name}.csv", fsync=False) as temporary:
                frame.to_csv(temporary, index=False)
        for path in self.layout.plots_dir.glob("*.csv"):
            if path.stem in plot_names and path.stem not in plots and path.is_file() and not path.is_symlink():
                path.unlink()
        write_atomic(self.layout.metrics_path, json.dumps(_jsonable(metrics), indent=2), fsync=False)

    def read(self, design_digest: str, results_digest: str) -> tuple[dict[str, pd.DataFrame], dict]:
        """The analysis tables the manifest lists, verified to be made from the current
        results with the current options; returns (tables, manifest)."""
        remedy = self.layout.command("analyze")
        analysis_dir, manifest_path = self.layout.analysis_dir, self.layout.manifest_path
        where = display_path(analysis_dir)
        if not manifest_path.is_file():
            raise StoreError(analysis_dir, "holds no complete analysis (never run, or interrupted)", remedy)
        try:
            manifest = json.loads(manifest_path.read_text())
            if not isinstance(manifest, dict) or manifest.get("kind") != "analysis":
                raise ValueError
        except (OSError, ValueError):
            raise StoreError(manifest_path, "is not an analysis manifest written by bha", remedy) from None
        recorded = {k: v for k, v in manifest.items() if k != "digest"}
        if manifest.get("digest") != json_digest(recorded) or manifest.get("format") != FORMAT_VERSION:
            raise StoreError(manifest_path, "does not match its digest (edited, or another version of bha)", remedy)
        if manifest.get("design_hash") != design_digest:
            raise StoreError(analysis_dir, f"is older than {display_path(self.layout.design_path)}", remedy)
        if manifest.get("results_hash") != results_digest:
            raise StoreError(analysis_dir, f"is older than {display_path(self.layout.results_dir)}", remedy)
        if manifest.get("options_hash") != self.options_hash():
            raise StoreError(analysis_dir, f"was made with other analysis options than {self.layout.study_file} "
                             "holds now", remedy)
        tables = {}
        for name, digest in sorted((manifest.get("tables") or {}).items()):
            frame, meta = read_table(analysis_dir / f"{name}.parquet", f"analysis/{name}", remedy)
            if meta.get("digest") != digest or meta.get("results_hash") != results_digest:
                raise StoreError(analysis_dir / f"{name}.parquet", f"is not the table {where}/manifest.json lists",
                                 remedy)
            tables[name] = frame
        return tables, manifest


class ReportFile:
    """The report of one study, ``reports/<name>.html``.

    Parameters
    ----------
    layout : the study's paths (:class:`~pipeline.store.layout.StudyLayout`).
    """

    def __init__(self, layout):
        self.layout = layout

    def write(self, html: str) -> Path:
        """Write ``reports/<name>.html`` atomically (a reader never sees half a report)."""
        return write_text_atomic(self.layout.report_path, html)
