"""The report stage: analysis tables, results and recorded trajectories -> reports/<study>.html."""

from __future__ import annotations

import pandas as pd

from ..model.params import ConfigError, load_params
from ..study import study_as_dict


def run_report(study):
    """Read what the analyze and simulate stages wrote and render the self-contained report."""
    from ..simulate import read_results, read_trajectories
    from .html import render_report

    folder = study.analysis_dir
    if not folder.exists():
        raise ConfigError(str(folder), "does not exist: run `bha analyze` first", "report")
    tables = {path.stem: pd.read_parquet(path) for path in sorted(folder.glob("*.parquet"))}
    results = read_results(study)
    trajectories = read_trajectories(study)
    info = study_as_dict(study)
    info["derived_collar_clearance"] = load_params(study.bha_path).derived.collar_clearance
    return render_report(info, tables, results, trajectories, study.report_path)
