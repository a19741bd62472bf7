"""The pipeline for real on a tiny study: every stage, resume after a SIGKILL, bit-identical
results across chunk sizes, worker counts and schedulers (a real dask LocalCluster reached by
its address), and `dvc repro` of the project's own dvc.yaml."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from pipeline.cli import main
from pipeline.stages.simulate import run_simulate
from pipeline.study import load_study
from tests.helpers import data_columns, quiet, read_results, store_of

REPO = Path(__file__).resolve().parents[1]
STUDY = "configs/study-tiny.yaml"


def test_every_stage_and_the_readme_example(project, capsys):
    assert main(["sample", "--study", STUDY]) == 0
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 0
    assert main(["analyze", "--study", STUDY]) == 0
    assert main(["report", "--study", STUDY]) == 0

    design = pd.read_parquet("data/tiny/design.parquet")
    assert len(design) == 2 * 12 + 8 * (3 + 2) * 2
    assert {"operation.rpm", "collar.length", "excitation.collision_frequency", "seed"} <= set(design.columns)
    # the README's pandas example: the results folder as one table, one probability
    results = pd.read_parquet("data/tiny/results")
    results = results[results.status == "ok"]
    p_contact = results[results.scenario == "air-50rpm"].contacted_after_burn_in.mean()
    assert 0 <= p_contact <= 1 and len(results) == len(design)
    assert (results.status == "ok").all()

    tables = {p.stem: pd.read_parquet(p) for p in Path("data/tiny/analysis").glob("*.parquet")}
    assert {"probabilities", "quantiles", "sobol", "convergence_probability", "targets", "failures"} <= set(tables)
    probabilities = tables["probabilities"]
    row = probabilities[(probabilities.scenario == "air-50rpm") & (probabilities.event == "contact_after_burn_in")].iloc[0]
    assert row.estimate == pytest.approx(p_contact)
    assert row.ci_low <= row.estimate <= row.ci_high
    # mud at 45 rpm stays off the wall (docs/model.md section 6.4)
    mud = probabilities[(probabilities.scenario == "mud-45rpm") & (probabilities.event == "contact")].iloc[0]
    assert mud.successes == 0
    metrics = json.loads(Path("data/tiny/metrics.json").read_text())
    # the numbers dvc compares are those of the analysis tables
    assert metrics["P_contact_after_burn_in"]["air-50rpm"] == pytest.approx(p_contact, abs=5e-5)
    assert metrics["realizations"] == len(results) and metrics["failed_fraction"] == 0
    assert metrics["targets"] == len(tables["targets"]) and metrics["targets_met"] == int(tables["targets"].meets_target.sum())
    sobol = tables["sobol"]
    assert metrics["ST_r_max"] == {r.parameter: pytest.approx(r.ST, abs=5e-4) for r in sobol[sobol.quantity == "r_max"].itertuples()}
    html = Path("reports/tiny.html").read_text()
    assert html.count("<img src=\"data:image/") >= 4
    assert "http://" not in html and "https://" not in html


def test_results_identical_across_chunking_workers_and_schedulers(project):
    from dask.distributed import LocalCluster

    assert main(["sample", "--study", STUDY]) == 0
    study = load_study(STUDY)
    store = store_of(STUDY)
    runs = {}
    for label, kwargs in {
        "synchronous, chunks of 16": dict(scheduler="synchronous", chunk_size=16),
        "threads, 2 workers, chunks of 7": dict(scheduler="threads", workers=2, chunk_size=7),
        "threads, 1 worker, chunks of 50": dict(scheduler="threads", workers=1, chunk_size=50),
    }.items():
        shutil.rmtree(store.results_dir, ignore_errors=True)
        run_simulate(study, STUDY, progress=False, log=quiet, **kwargs)
        runs[label] = data_columns(read_results(STUDY))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        shutil.rmtree(store.results_dir, ignore_errors=True)
        run_simulate(study, STUDY, scheduler=cluster.scheduler_address, chunk_size=32, progress=False, log=quiet)
        runs["LocalCluster by address, 2 workers, chunks of 32"] = data_columns(read_results(STUDY))
    reference = runs.pop("synchronous, chunks of 16")
    for label, frame in runs.items():
        assert frame.equals(reference), label
    # a different seed draws different collision sequences
    other = load_study(STUDY).model_copy(update={"seed": 8})
    from pipeline.model.params import load_params
    from pipeline.sampling import build_design

    assert not np.array_equal(build_design(other, load_params(other.bha_path)).seed, store.read_design()[0].seed)


def test_resume_after_sigkill(project):
    """Kill `bha simulate` with SIGKILL after some parts are written; the rerun keeps them
    (same inode and mtime) and the final results equal an uninterrupted run's."""
    text = Path(STUDY).read_text().replace("t_end: 3.0", "t_end: 40.0").replace("chunk_size: 16", "chunk_size: 8")
    Path(STUDY).write_text(text)
    assert main(["sample", "--study", STUDY]) == 0
    results_dir = Path("data/tiny/results")
    command = [sys.executable, "-m", "pipeline", "simulate", "--study", STUDY, "--scheduler", "synchronous", "--no-progress"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(results_dir.glob("part-*.parquet"))) < 2:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    finished = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in results_dir.glob("part-*.parquet")}
    n_chunks = -(-len(pd.read_parquet("data/tiny/design.parquet")) // 8)
    assert 2 <= len(finished) < n_chunks, "the kill must land part-way"

    resumed_run = subprocess.run(command, capture_output=True, text=True)
    assert resumed_run.returncode == 0, resumed_run.stderr
    assert "taking over the lock" in resumed_run.stdout  # the killed run left its lock file
    for name, stamp in finished.items():
        path = results_dir / name
        assert (path.stat().st_ino, path.stat().st_mtime_ns) == stamp, f"{name} was recomputed"
    resumed = data_columns(read_results(STUDY))
    shutil.rmtree(results_dir)
    run_simulate(load_study(STUDY), STUDY, scheduler="threads", progress=False, log=quiet)
    assert resumed.equals(data_columns(read_results(STUDY)))


def test_corrupt_and_foreign_parts_are_recomputed(project):
    assert main(["sample", "--study", STUDY]) == 0
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 0
    store = store_of(STUDY)
    reference = data_columns(read_results(STUDY))
    parts = sorted(store.results_dir.glob("part-*.parquet"))
    parts[1].write_bytes(parts[1].read_bytes()[:500])  # truncated
    pd.DataFrame({"a": [1]}).to_parquet(parts[2])  # foreign: not written by bha
    messages = []
    run_simulate(load_study(STUDY), STUDY, progress=False, log=messages.append)
    assert any(parts[1].name in m and "unreadable" in m for m in messages), messages
    assert any(parts[2].name in m and "not a results file" in m for m in messages), messages
    assert data_columns(read_results(STUDY)).equals(reference)


def test_analyze_refuses_results_of_another_design(project, capsys):
    assert main(["sample", "--study", STUDY]) == 0
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 0
    Path(STUDY).write_text(Path(STUDY).read_text().replace("seed: 7", "seed: 9"))
    assert main(["sample", "--study", STUDY]) == 0
    assert main(["analyze", "--study", STUDY]) == 2
    assert "design" in capsys.readouterr().err


def dvc_project(study: str = STUDY, key: str = "tiny"):
    """The project's own dvc.yaml restricted to the tiny study (stage key ``key``, its name), its code
    (the stages' deps), its .dvcignore, .gitignore and plot templates, in a fresh git repository with
    DVC initialized."""
    pipeline = yaml.safe_load((REPO / "dvc.yaml").read_text())
    for stage in pipeline["stages"].values():
        stage["foreach"] = {key: {"study": study, "bha": "configs/bha.yaml"}}
    pipeline["metrics"] = [f"data/{key}/metrics.json"]
    pipeline["plots"] = [] if key != "tiny" else [
        {"convergence": {"template": "convergence", "x": "sample_size",
                         "y": {"data/tiny/plots/convergence_probability.csv": "half_width"}}},
        {"sobol": {"template": "sobol", "x": "ST", "y": {"data/tiny/plots/sobol.csv": "label"}}}]
    Path("dvc.yaml").write_text(yaml.safe_dump(pipeline, sort_keys=False))
    shutil.copytree(REPO / "pipeline", "pipeline", ignore=shutil.ignore_patterns("__pycache__"))
    for name in (".gitignore", ".dvcignore"):
        shutil.copy(REPO / name, name)
    env = {**os.environ, "DVC_NO_ANALYTICS": "1", "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}

    def run(*args, ok=True):
        done = subprocess.run(args, capture_output=True, text=True, env=env, timeout=900)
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


@pytest.mark.skipif(shutil.which("dvc") is None, reason="dvc is not installed")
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


@pytest.mark.skipif(shutil.which("dvc") is None, reason="dvc is not installed")
def test_a_candidates_override_is_an_experiment_that_dvc_compares(project):
    """Issue 25: in a fresh repository, ``dvc exp run -S`` on a candidate's nested override reruns the
    review, and ``dvc exp show`` has the review's metrics for the commit and the experiment: the same
    baseline rates, another candidate."""
    shutil.copy(REPO / "tests" / "data" / "study-tiny-review.yaml", "configs/study-tiny-review.yaml")
    review = "configs/study-tiny-review.yaml"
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


def flat(metrics: dict, prefix: str = "") -> dict:
    """``{"a": {"b": 1}}`` as ``{"a.b": 1}``, the way dvc names nested metrics."""
    out = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            out.update(flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_reproduction_study_end_to_end(project):
    """Sweeps, a grid and the time-step audit through every stage: the claims table, the
    crossings, the envelope and the audit come out of the data, and the report shows them."""
    shutil.copy(REPO / "tests" / "data" / "study-tiny-repro.yaml", "configs/study-tiny-repro.yaml")
    study_file = "configs/study-tiny-repro.yaml"
    for stage in ("sample", "simulate", "analyze", "report"):
        assert main([stage, "--study", study_file] + (["--no-progress"] if stage == "simulate" else [])) == 0, stage
    tables = {p.stem: pd.read_parquet(p) for p in Path("data/tinyrepro/analysis").glob("*.parquet")}
    assert {"points", "crossings", "envelope", "audit", "claims", "scenarios"} <= set(tables)
    design = pd.read_parquet("data/tinyrepro/design.parquet")
    # common random numbers: both laws at one point, and one audit case at every dt, share seeds
    point = design[design.group == "frequency"]
    by_law = {law: point[point.scenario.str.contains(f"/{law}/")].sort_values(["medium", "replicate"]) for law in ("bending", "paper")}
    assert np.array_equal(by_law["bending"].seed.to_numpy()[:6], by_law["paper"].seed.to_numpy()[:6])
    audit = design[(design.group == "audit") & design.scenario.str.contains("/bending/")]
    assert audit.groupby("replicate").seed.nunique().max() == 1 and audit.dt.nunique() == 2
    claims = tables["claims"]
    assert set(claims.law) == {"bending", "paper"}
    assert set(claims.verdict) <= {"agrees", "disagrees", "inconclusive", "not testable"}
    html = Path("reports/tinyrepro.html").read_text()
    assert "claims" in html.lower() and "envelope" in html.lower()
