"""The pipeline end to end on the shared finished projects (tests/data studies through all four
stages, read-only): what every stage writes for the tiny study, the pandas example of docs/guide/study.md, and
the reproduction study's claims, crossings, envelope and time-step audit, and their report.

How the results are computed (chunking, schedulers, resume) is tested in test_simulate_results.py;
`dvc repro` of the project's own dvc.yaml in test_dvc_pipeline.py."""

import json

import numpy as np
import pandas as pd
import pytest


def test_every_stage_and_the_readme_example(tiny_finished):
    """The tiny study through sample, simulate, analyze and report (each exited 0 when the shared
    project was built): the design, the results, the analysis tables, metrics.json and the report."""
    data = tiny_finished / "data" / "tiny"
    design = pd.read_parquet(data / "design.parquet")
    assert len(design) == 2 * 12 + 8 * (3 + 2) * 2
    assert {"operation.rpm", "collar.length", "excitation.collision_frequency", "seed"} <= set(design.columns)
    # the pandas example of docs/guide/study.md: the results folder as one table, one probability
    results = pd.read_parquet(data / "results")
    results = results[results.status == "ok"]
    p_contact = results[results.scenario == "air-50rpm"].contacted_after_burn_in.mean()
    assert 0 <= p_contact <= 1 and len(results) == len(design)
    assert (results.status == "ok").all()

    tables = {p.stem: pd.read_parquet(p) for p in (data / "analysis").glob("*.parquet")}
    assert {"probabilities", "quantiles", "sobol", "convergence_probability", "targets", "failures"} <= set(tables)
    probabilities = tables["probabilities"]
    row = probabilities[(probabilities.scenario == "air-50rpm") & (probabilities.event == "contact_after_burn_in")].iloc[0]
    assert row.estimate == pytest.approx(p_contact)
    assert row.ci_low <= row.estimate <= row.ci_high
    # mud at 45 rpm stays off the wall (docs/model.md section 6.4)
    mud = probabilities[(probabilities.scenario == "mud-45rpm") & (probabilities.event == "contact")].iloc[0]
    assert mud.successes == 0
    metrics = json.loads((data / "metrics.json").read_text())
    # the numbers dvc compares are those of the analysis tables
    assert metrics["P_contact_after_burn_in"]["air-50rpm"] == pytest.approx(p_contact, abs=5e-5)
    assert metrics["realizations"] == len(results) and metrics["failed_fraction"] == 0
    assert metrics["targets"] == len(tables["targets"]) and metrics["targets_met"] == int(tables["targets"].meets_target.sum())
    sobol = tables["sobol"]
    assert metrics["ST_r_max"] == {r.parameter: pytest.approx(r.ST, abs=5e-4) for r in sobol[sobol.quantity == "r_max"].itertuples()}
    html = (tiny_finished / "reports" / "tiny.html").read_text()
    assert html.count("<img src=\"data:image/") >= 4
    assert "http://" not in html and "https://" not in html


def test_reproduction_study_end_to_end(repro_finished):
    """Sweeps, a grid and the time-step audit through every stage: the claims table, the
    crossings, the envelope and the audit come out of the data, and the report shows them."""
    data = repro_finished / "data" / "tinyrepro"
    tables = {p.stem: pd.read_parquet(p) for p in (data / "analysis").glob("*.parquet")}
    assert {"points", "crossings", "envelope", "audit", "claims", "scenarios"} <= set(tables)
    design = pd.read_parquet(data / "design.parquet")
    # common random numbers: both laws at one point, and one audit case at every dt, share seeds
    point = design[design.group == "frequency"]
    by_law = {law: point[point.scenario.str.contains(f"/{law}/")].sort_values(["medium", "replicate"]) for law in ("bending", "paper")}
    assert np.array_equal(by_law["bending"].seed.to_numpy()[:6], by_law["paper"].seed.to_numpy()[:6])
    audit = design[(design.group == "audit") & design.scenario.str.contains("/bending/")]
    assert audit.groupby("replicate").seed.nunique().max() == 1 and audit.dt.nunique() == 2
    claims = tables["claims"]
    assert set(claims.law) == {"bending", "paper"}
    assert set(claims.verdict) <= {"agrees", "disagrees", "inconclusive", "not testable"}
    html = (repro_finished / "reports" / "tinyrepro.html").read_text()
    assert "claims" in html.lower() and "envelope" in html.lower()
