"""Rate members through the real stages (tests/data/study-tiny-rates.yaml): a design review whose
cases' onset rates and whose envelope are read where their hazards have settled.

What these protect: a case's rate members run to the horizons their rule asks for (here the
baseline's to 64 s, its parts run again to it), every part holds one horizon and says so, and a
row's sub-windows after its horizon hold nothing; the verdicts read the rate members, the envelope
its edges with intervals and the ranges between them; the same answer comes back bit for bit
with end states kept (continued instead of run again), with other chunks, and after a run killed
while it reran parts to a longer horizon (no finished member lost); a part edited to claim another
horizon is refused by name and recomputed; an analyze while simulate holds the study is refused.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from pipeline.cli.commands import main
from pipeline.model.solver import sub_window_column
from pipeline.store.files import read_metadata
from tests.conftest import finished_project
from tests.helpers import (
    command,
    copy_project,
    data_columns,
    edit_study,
    one_line_error,
    read_results,
    run_stages,
    setting,
)

BASE = "study-tiny-rates.yaml"
STUDY = f"configs/{BASE}"
RESULTS = Path("data/tiny-rates/results")


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    folder, _ = finished_project(tmp_path_factory, "tiny-rates", base=BASE, stages=("sample", "simulate", "analyze"))
    return folder


@pytest.fixture
def rates_copy(finished, tmp_path, monkeypatch):
    project = copy_project(finished, tmp_path / "project")
    monkeypatch.chdir(project)
    return project


def _tables(folder: Path) -> dict[str, pd.DataFrame]:
    return {p.stem: pd.read_parquet(p) for p in (folder / "data/tiny-rates/analysis").glob("*.parquet")}


def test_rate_members_run_to_the_horizons_their_rules_ask_for(finished):
    results = pd.read_parquet(finished / RESULTS)
    rate = results[results["kind"].astype(str) == "rate"]
    assert set(rate["horizon"]) == {16.0, 64.0}  # the baseline's case did not settle by 16 or 32 s
    assert set(results.loc[results["kind"].astype(str) == "scenario", "horizon"]) == {8.0}  # full runs at t_end
    for path in sorted((finished / RESULTS).glob("part-*.parquet")):
        part = pd.read_parquet(path)
        assert part["horizon"].nunique() == 1 and read_metadata(path)["horizon"] == part["horizon"].iloc[0]
    # after its horizon a member observed nothing: the sub-window columns there are empty
    short = rate[rate["horizon"] == 16.0]
    for k in range(8, 32):
        assert short[sub_window_column(k, "first_contact_time")].isna().all()
        assert (short[sub_window_column(k, "impacts")] == 0).all()


def test_the_verdicts_read_the_rate_members_and_the_envelope_its_edges(finished):
    tables = _tables(finished)
    rates, precision = tables["rates"], tables["precision"]
    case = rates[(rates["scenario"] == "paper-bha/fast") & (rates["event"] == "contact")].iloc[0]
    row = precision[precision["candidate"] == "paper-bha"].iloc[0]
    assert case["t_end_s"] == 64.0 and row["rate_horizon_s"] == 64.0 and "then" in row["rate_path"]
    assert case["burn_in_s"] == case["t_end_s"] / 2  # the late half of the horizon it was read at
    assert "settled at 64 s after" in case["note"]
    verdicts = tables["verdicts"]
    contact = verdicts[verdicts["event"] == "contact"].set_index("candidate")
    assert contact.loc["stabilizer-310", "verdict"] == "safer"
    assert "settled at 64 s after" in contact.loc["paper-bha", "note"]  # the path its rate took, said
    edges, bands = tables["envelope_edges"], tables["envelope_bands"]
    assert len(edges) >= 1 and (edges["edge_low"] <= edges["edge_rpm"]).all()
    assert (edges["edge_rpm"] <= edges["edge_high"]).all()
    for candidate, rows in bands.groupby("candidate"):
        safe = rows[rows["kind"] == "safe"].iloc[0]
        edge = edges[edges["candidate"] == candidate].sort_values("edge_rpm").iloc[0]
        assert (safe["rpm_to"], safe["to_low"], safe["to_high"]) == (edge["edge_rpm"], edge["edge_low"],
                                                                      edge["edge_high"])
    metrics = json.loads((finished / "data/tiny-rates/metrics.json").read_text())
    assert set(metrics["edge_rpm"]) == {f"{c}_wob20000" for c in edges["candidate"]}


@pytest.mark.slow
def test_kept_end_states_and_other_chunks_give_the_same_members_bit_for_bit(rates_copy):
    reference = data_columns(read_results(STUDY))
    for change in ({"keep_end_states": True}, {"chunk_size": 7}):
        edit_study(STUDY, lambda tree, c=change: tree["execution"].update(c))
        shutil.rmtree(RESULTS)
        shutil.rmtree("data/tiny-rates/end_states", ignore_errors=True)
        run_stages(STUDY, "sample", "simulate")
        assert data_columns(read_results(STUDY)).equals(reference), change
        if "keep_end_states" in change:  # the baseline's parts were continued from them, not run again
            assert any(Path("data/tiny-rates/end_states").glob("states-*.npz"))
            log = [json.loads(line) for line in Path("data/tiny-rates/runs.jsonl").read_text().splitlines()]
            assert log[-1]["realizations_run_longer"] > 0
        edit_study(STUDY, lambda tree, c=change: [tree["execution"].pop(k) for k in c])


@pytest.mark.slow
def test_a_run_killed_while_it_reruns_parts_to_a_longer_horizon_resumes_to_the_same_members(rates_copy):
    reference = data_columns(read_results(STUDY))
    shutil.rmtree(RESULTS)
    simulate = [*command("bha"), "simulate", "--study", STUDY, "--no-progress"]
    process = subprocess.Popen(simulate, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    for line in process.stdout:  # the first round that runs held members again to a longer horizon
        if "to run to a longer horizon" in line:
            time.sleep(0.3)
            break
    process.kill()
    process.wait(timeout=60)
    kept = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in RESULTS.glob("part-*.parquet")}
    assert kept, "the kill must land after some parts were written"
    resumed = subprocess.run(simulate, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert data_columns(read_results(STUDY)).equals(reference)
    untouched = [name for name, stamp in kept.items() if (RESULTS / name).exists()
                 and ((RESULTS / name).stat().st_ino, (RESULTS / name).stat().st_mtime_ns) == stamp]
    assert untouched, "the parts finished before the kill are kept, not recomputed"


def test_a_part_that_claims_another_horizon_is_refused_and_recomputed(rates_copy):
    reference = data_columns(read_results(STUDY))
    results = pd.read_parquet(RESULTS)
    path = next(p for p in sorted(RESULTS.glob("part-*.parquet"))
                if (pd.read_parquet(p)["kind"].astype(str) == "rate").all())
    part = pd.read_parquet(path)
    part["horizon"] = 24.0  # not a rate horizon of the study
    from pipeline.store.files import write_table
    write_table(part, path, read_metadata(path) | {"horizon": 24.0})
    messages = []
    from pipeline.stages.simulate import run_simulate
    from pipeline.study.load import load_study
    run_simulate(load_study(STUDY), STUDY, progress=False, log=messages.append)
    assert any(path.name in m and "integrated to 24 s, which is none of the rate horizons" in m for m in messages)
    assert data_columns(read_results(STUDY)).equals(reference)
    assert len(results) == len(pd.read_parquet(RESULTS))


HOLD_LOCK = """
import sys, time
from pipeline.store import StudyStore
from pipeline.study.load import load_study
store = StudyStore(load_study(sys.argv[1]), sys.argv[1])
with store.lock("bha simulate", log=lambda m: None):
    print("held", flush=True)
    time.sleep(120)
"""


@pytest.mark.slow
def test_an_analyze_while_simulate_holds_the_study_is_refused(rates_copy, capsys):
    import sys

    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, STUDY], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        capsys.readouterr()
        assert main(["analyze", "--study", STUDY]) == 2
        assert "is in use by `bha simulate`" in one_line_error(capsys)
    finally:
        holder.kill()
        holder.wait(timeout=30)


@pytest.mark.parametrize("path, value, needle", [
    (("envelope", "edge_resolution"), 0.0, "edge_resolution"),
    (("envelope", "edge_resolution"), 0.01, "is finer than 128 members a speed can give"),
    (("envelope", "edge_max_replicates"), 16, "smaller than the first looks' max_replicates = 32"),
    (("envelope", "edge_events"), ["impact"], "'impact' is not an onset the members record"),
    (("envelope", "target"), 0.1, "edges are read for a rate target"),
    (("simulation", "min_rate_horizon"), 12.0, "whole number of 4 sub-windows"),
    (("simulation", "rate_horizon"), 24.0, "times a power of two"),
    (("simulation", "max_rate_horizon"), 48.0, "times a power of two"),
    (("simulation", "min_rate_horizon"), 32.0, "times a power of two"),
    (("simulation", "max_rate_horizon"), 512.0, "at most 99"),
    (("simulation", "stepping"), "fixed", "needs simulation.stepping: adaptive"),
])
def test_bad_rate_settings_are_refused_in_one_line(tmp_path, monkeypatch, capsys, path, value, needle):
    from tests.helpers import write_study
    from tests.helpers import refused

    monkeypatch.chdir(tmp_path)
    edit = setting(path, value)
    if path == ("envelope", "target"):  # a probability target: the rate-only keys must go with it
        def edit(tree):
            tree["envelope"]["target"] = value
            tree["envelope"].pop("rates_only")
    study_file = write_study(tmp_path, BASE, name="bad", edit=edit)
    refused(capsys, ["sample", "--study", study_file], needle)
