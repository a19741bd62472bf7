"""The report stage: analysis tables, results and recorded trajectories -> reports/<name>.html.

Before rendering it verifies the whole chain through the store: the design against the study
file, the results against the design (complete and verified), the analysis manifest against
those results and the study's analysis options. So the report can only show the analysis of
the current design; a stale link is refused with the command that brings it up to date. The
report records the digests it was made from (in its header and its ``<meta name="bha:...">``
tags).
"""

from __future__ import annotations

import subprocess
import time
from importlib import metadata
from pathlib import Path

import pandas as pd

from ..analysis.review.sequential import results_plan
from ..report.render import render_report
from ..store import StudyStore


def run_report(study, study_file, log=print):
    """Verify the chain and write the self-contained report; returns its path."""
    store = StudyStore(study, study_file)
    with store.lock("bha report", log=log):
        design, meta = store.design.read()
        digest = meta["design_hash"]
        results = store.results.read(design, digest, results_plan(study, design))
        tables, manifest = store.analysis.read(digest, results.digest)
        trajectories = store.results.read_trajectories(results.parts)
        runs = store.run_log.runs(digest)
        if runs:
            tables["run"] = pd.DataFrame([{
                "wall_seconds": sum(r.get("wall_seconds", 0.0) for r in runs),
                "kernel_seconds": sum(r.get("kernel_seconds", 0.0) for r in runs),
                "realizations": int(len(results.frame)),
                "chunks": len(results.parts),
                "workers": runs[-1].get("workers"),
            }])
        info = study.model_dump(mode="json")
        info["provenance"] = {"design_hash": digest, "results_hash": results.digest,
                              "analysis_digest": manifest["digest"], "study_hash": meta["study_hash"],
                              "generated": time.strftime("%Y-%m-%d %H:%M %Z"), "version": package_version(),
                              "commit": git_commit(store.layout.root),
                              "command": f"bha report --study {store.layout.study_file}"}
        return store.report.write(render_report(info, tables, results.frame, trajectories))


def package_version() -> str:
    """The installed version of the project (``unknown`` when run from an uninstalled checkout)."""
    try:
        return metadata.version("bha-vibration")
    except metadata.PackageNotFoundError:
        return "unknown"


def git_commit(root: Path) -> str:
    """The project's git commit (short), ``+changes`` when the working tree differs from it;
    empty outside a git checkout."""
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=10)
        if commit.returncode != 0:
            return ""
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
        return commit.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return ""
