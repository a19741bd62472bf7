"""`dvc repro` and `dvc exp run` of the project's own dvc.yaml, restricted to a tiny study, in a
fresh git repository: git keeps the metrics and plot data, an unchanged repro changes nothing,
experiments come back from `dvc exp show` with their params and metrics, and a candidate's
nested override is an experiment DVC compares.

DVC (and the `bha` its stages run) come from the interpreter running the tests: :func:`dvc_project`
runs ``dvc`` as ``python -m dvc`` and puts that interpreter's scripts first on the stages' PATH."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

from tests.helpers import REPO, command, write_study

pytestmark = pytest.mark.slow  # DVC runs and experiments

STUDY = "configs/study-tiny.yaml"


def write_dvc_yaml(study: str = STUDY, key: str = "tiny") -> None:
    """The project's own dvc.yaml with every stage restricted to ``study`` (stage key ``key``,
    its name), its metrics file and (for the tiny study) its two plots."""
    pipeline = yaml.safe_load((REPO / "dvc.yaml").read_text())
    for stage in pipeline["stages"].values():
        stage["foreach"] = {key: {"study": study, "bha": "configs/bha.yaml"}}
    pipeline["metrics"] = [f"data/{key}/metrics.json"]
    pipeline["plots"] = [] if key != "tiny" else [
        {"convergence": {"template": "convergence", "x": "sample_size",
                         "y": {"data/tiny/plots/convergence_probability.csv": "half_width"}}},
        {"sobol": {"template": "sobol", "x": "ST", "y": {"data/tiny/plots/sobol.csv": "label"}}}]
    Path("dvc.yaml").write_text(yaml.safe_dump(pipeline, sort_keys=False))


def dvc_project(study: str = STUDY, key: str = "tiny"):
    """The current directory (a scratch project holding ``study``) made a DVC project: the
    restricted dvc.yaml (:func:`write_dvc_yaml`), the code (the stages' deps), .dvcignore,
    .gitignore and the plot templates, in a fresh git repository with DVC initialized and
    everything committed.

    Returns ``run(*argv, ok=True)``: runs ``argv`` (``"dvc"`` as its first word runs
    ``command("dvc")``), asserts that it succeeded unless ``ok`` is false, and returns it."""
    write_dvc_yaml(study, key)
    shutil.copytree(REPO / "pipeline", "pipeline", ignore=shutil.ignore_patterns("__pycache__"))
    for name in (".gitignore", ".dvcignore"):
        shutil.copy(REPO / name, name)
    # the stages' `bha` is the running interpreter's, whether its environment is activated or not
    path = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])
    env = {**os.environ, "PATH": path, "DVC_NO_ANALYTICS": "1", "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}

    def run(*args, ok=True):
        argv = [*command("dvc"), *args[1:]] if args[0] == "dvc" else list(args)
        done = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=900)
        assert not ok or done.returncode == 0, f"{args}: {done.stdout}{done.stderr}"
        return done

    run("git", "init", "-q")
    run("dvc", "init", "-q")
    shutil.copytree(REPO / ".dvc" / "plots", ".dvc/plots")
    Path("data").mkdir(exist_ok=True)
    Path("data/.gitkeep").touch()
    run("git", "add", "-A")
    run("git", "commit", "-qm", "tiny study")
    return run


def flat(metrics: dict, prefix: str = "") -> dict:
    """``{"a": {"b": 1}}`` as ``{"a.b": 1}``, the way dvc names nested metrics."""
    out = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            out.update(flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_dvc_repro_and_experiments_that_compare(project):
    """dvc repro runs the pipeline; git keeps metrics.json and the plot CSVs; an unchanged
    repro changes nothing and dvc status is clean; two experiments (another seed each) run and
    both rows come back from dvc exp show --json with their params and metrics; dvc metrics
    diff compares the workspace with the commit."""
    run = dvc_project()
    run("dvc", "repro")
    assert Path("reports/tiny.html").exists() and Path("data/tiny/metrics.json").exists()
    tracked = run("git", "status", "--porcelain", "--untracked-files=all").stdout
    assert "data/tiny/metrics.json" in tracked and "data/tiny/plots/" in tracked  # git sees them, not DVC's cache
    assert "design.parquet" not in tracked and "results" not in tracked
    run("git", "add", "-A")
    run("git", "commit", "-qm", "baseline")
    baseline_metrics = json.loads(Path("data/tiny/metrics.json").read_text())
    baseline_report = Path("reports/tiny.html").read_text()
    again = run("dvc", "repro")
    assert "didn't change" in again.stdout or "up to date" in again.stdout.lower(), again.stdout
    assert run("git", "status", "--porcelain").stdout.strip() == ""  # nothing an unchanged repro rewrites
    assert "up to date" in run("dvc", "status").stdout.lower()
    # bytecode and numba's cache files next to the code are not the code (.dvcignore)
    cache = Path("pipeline/model/kernel/__pycache__")
    cache.mkdir(exist_ok=True)
    for name in ("fixed.cpython-311.pyc", "fixed.integrate_ensemble-1.py311.nbi", "fixed.integrate_ensemble-1.py311.1.nbc"):
        (cache / name).write_bytes(b"\0" * 64)
    assert "up to date" in run("dvc", "status").stdout.lower()
    shown = run("dvc", "metrics", "show")
    assert "P_contact_after_burn_in.air-50rpm" in shown.stdout
    # the project's plot templates fill in: one line per scenario, one bar (and interval) per index
    plots = json.loads(run("dvc", "plots", "show", "--json").stdout)
    assert not plots.get("errors"), plots["errors"]
    convergence = plots["data"]["convergence"][0]["content"]
    assert convergence["encoding"]["color"]["field"] == "scenario"
    assert {row["scenario"] for row in convergence["data"]["values"]} == {"air-50rpm", "mud-45rpm"}
    sobol = plots["data"]["sobol"][0]["content"]
    assert [layer["mark"]["type"] for layer in sobol["layer"]] == ["bar", "rule"]
    assert len(sobol["data"]["values"]) == len(pd.read_csv("data/tiny/plots/sobol.csv")) > 0

    for seed in (8, 9):
        run("dvc", "exp", "run", "-S", f"{STUDY}:seed={seed}", "report@tiny")
    table = json.loads(run("dvc", "exp", "show", "--json").stdout)
    experiments = [e for baseline in table for e in (baseline.get("experiments") or [])]
    rows = []
    for experiment in experiments:
        for revision in experiment.get("revs", []):
            data = revision.get("data") or {}
            seed = data["params"][STUDY]["data"]["seed"]
            metrics = data["metrics"]["data/tiny/metrics.json"]["data"]
            rows.append((seed, metrics["P_contact_after_burn_in"]["mud-45rpm"], metrics["realizations"]))
    assert sorted(seed for seed, _, _ in rows) == [8, 9], rows
    assert all(realizations == 104 for _, _, realizations in rows)
    # the last experiment (seed 9) is in the workspace: dvc metrics diff compares it with the commit
    diff = json.loads(run("dvc", "metrics", "diff", "--json").stdout)["data/tiny/metrics.json"]
    now = json.loads(Path("data/tiny/metrics.json").read_text())
    assert diff, "another seed draws another Sobol design: some metric changes"
    for key, change in diff.items():
        assert change["old"] == flat(baseline_metrics)[key] and change["new"] == flat(now)[key], key
    # going back to the commit brings back its report too (the report is in DVC's cache)
    run("git", "checkout", "--", "configs", "dvc.lock", "data")
    run("dvc", "checkout", "--force")
    assert "up to date" in run("dvc", "status").stdout.lower()
    assert Path("reports/tiny.html").read_text() == baseline_report


def test_a_candidates_override_is_an_experiment_that_dvc_compares(project):
    """In a fresh repository, ``dvc exp run -S`` on a candidate's nested override reruns the
    review, and ``dvc exp show`` has the review's metrics for the commit and the experiment: the
    same baseline rates, another candidate."""
    review = write_study(Path.cwd(), "study-tiny-review.yaml")
    run = dvc_project(review, "tiny-review")
    run("dvc", "repro")
    run("git", "add", "-A")
    run("git", "commit", "-qm", "the review")
    run("dvc", "exp", "run", "-S", f"{review}:candidates.designs.stabilizer-310.set.stabilizer.diameter=0.3095",
        "report@tiny-review")
    table = json.loads(run("dvc", "exp", "show", "--json").stdout)
    rows = {}
    for baseline in table:
        for revision in [baseline] + [r for e in (baseline.get("experiments") or []) for r in e.get("revs", [])]:
            data = revision.get("data") or {}
            params = data["params"][review]["data"]
            diameter = params["candidates"]["designs"]["stabilizer-310"]["set"]["stabilizer"]["diameter"]
            rows[diameter] = data["metrics"]["data/tiny-review/metrics.json"]["data"]
    assert sorted(rows) == [0.3095, 0.31], rows.keys()
    before, after = rows[0.31], rows[0.3095]
    for metrics in (before, after):
        assert metrics["realizations"] > 0 and "P_contact_after_burn_in" in metrics
    # the baseline's members are the same realizations in both: its numbers do not move
    assert before["P_contact_after_burn_in"]["paper-bha/fast"] == after["P_contact_after_burn_in"]["paper-bha/fast"]
    diff = json.loads(run("dvc", "metrics", "diff", "--all", "--json").stdout)["data/tiny-review/metrics.json"]
    assert diff["realizations"]["new"] == after["realizations"]
