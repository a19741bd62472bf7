"""The design-review loop tried as a hostile user would: inputs the loop was not built
for (a one-sample trajectory, a garbled run log, a scenario with no finished member, a study with
more scenarios than dvc can show) and runs that overlap or stop half-way (a report while another
stage holds the study, a report interrupted while it renders). Each must end in a clear message
or a correct page, and never cost a finished result. The cases that need finished stages work on
a private copy of the finished tiny project (``tiny_copy``) and run only the stage they are about."""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from pipeline.analysis.conclusions import conclusions_table
from pipeline.analysis.study_tables import MAX_METRIC_SCENARIOS, metrics
from pipeline.cli.commands import main
from pipeline.report import render
from pipeline.store import StudyStore
from pipeline.study.load import load_study
from pipeline.reference.vocabulary import DASH
from tests.helpers import one_line_error, run_stages

STUDY = "configs/study-tiny.yaml"


# ---- bad inputs -------------------------------------------------------------------------------
def test_a_one_sample_trajectory_is_refused_with_what_to_do(project, capsys):
    assert main(["trajectory", "--seed", "3", "--t-end", "0.001", "--dt", "1e-4", "--every", "100",
                 "--out", "data/one.parquet"]) == 0
    assert pq.read_table("data/one.parquet").num_rows == 1
    capsys.readouterr()
    assert main(["plot-trajectory", "data/one.parquet", "--out", "reports/one.png"]) == 2
    err = one_line_error(capsys)
    assert "holds 1 recorded sample" in err and "--every" in err
    assert not Path("reports/one.png").exists()


GARBAGE = [
    "not json at all",
    '{"design_hash": "%s", "wall_seconds": "ten", "kernel_seconds": 1.0}',
    '{"design_hash": "%s", "wall_seconds": true, "kernel_seconds": 1.0}',
    '{"design_hash": "%s", "wall_seconds": NaN, "kernel_seconds": 1.0}',
    '{"design_hash": "%s", "wall_seconds": -5, "kernel_seconds": 1.0}',
    '["a", "list"]',
    '{"design_hash": "%s", "wall_sec',  # the line an interrupted write leaves
]


def _append_to_run_log(store, digest, garbage):
    with open(store.layout.run_log_path, "a") as handle:
        handle.write((garbage % digest if "%s" in garbage else garbage) + "\n")


@pytest.mark.parametrize("garbage", GARBAGE)
def test_a_garbled_run_log_line_is_dropped_by_the_store(tiny_copy, garbage):
    """Each kind of bad line alone: the store's runs are the good ones, as if it were not there
    (the report reads the run log only through ``store.run_log.runs``)."""
    store = StudyStore(load_study(STUDY), STUDY)
    digest = store.design.read()[1]["design_hash"]
    good = store.run_log.runs(digest)
    assert len(good) == 1
    _append_to_run_log(store, digest, garbage)
    assert store.run_log.runs(digest) == good


def test_a_garbled_run_log_costs_the_report_only_its_bad_lines(tiny_copy):
    """Every kind of bad line in one log: the report still renders, with the good run's time."""
    store = StudyStore(load_study(STUDY), STUDY)
    digest = store.design.read()[1]["design_hash"]
    good = store.run_log.runs(digest)
    assert len(good) == 1
    for garbage in GARBAGE:
        _append_to_run_log(store, digest, garbage)
        assert store.run_log.runs(digest) == good
    Path("reports/tiny.html").unlink()  # the page read below is this report's, not the copied one
    run_stages(STUDY, "report")
    page = Path("reports/tiny.html").read_text()
    wall = good[0]["wall_seconds"]
    assert "run time" in page and (f"{wall:.1f} s wall" in page or f"{wall:.2f} s wall" in page)


def test_a_scenario_with_no_finished_member_reads_as_no_estimate():
    probabilities = pd.DataFrame([
        {"scenario": "dead", "event": "contact_after_burn_in", "successes": 0, "trials": 0,
         "estimate": np.nan, "ci_low": np.nan, "ci_high": np.nan},
        {"scenario": "alive", "event": "contact_after_burn_in", "successes": 2, "trials": 10,
         "estimate": 0.2, "ci_low": 0.057, "ci_high": 0.51}])
    scenarios = pd.DataFrame({"scenario": ["dead", "alive"], "medium": ["air", "air"], "shown": True})
    failures = pd.DataFrame({"scenario": ["dead", "alive"], "n": [10, 10], "ok": [0, 10], "penetration": [0, 0]})
    table = conclusions_table({"probabilities": probabilities, "scenarios": scenarios, "failures": failures})
    text = " ".join(table.text)
    assert "nan" not in text.lower()
    assert f"dead {DASH};" in text and "alive 0.20 [0.06, 0.51]" in text
    assert "10 of 20 realizations failed" in text


def test_a_study_with_more_scenarios_than_dvc_can_show_keeps_them_out_of_the_metrics():
    n = MAX_METRIC_SCENARIOS + 1
    probabilities = pd.DataFrame({"scenario": [f"s{i}" for i in range(n)], "event": "contact_after_burn_in",
                                  "estimate": 0.5, "ci_low": 0.3, "ci_high": 0.7})
    tables = {"failures": pd.DataFrame({"n": [10] * n, "ok": [10] * n}),
              "targets": pd.DataFrame({"meets_target": [False] * n}), "probabilities": probabilities}
    out = metrics(tables)
    assert out["realizations"] == 10 * n and not any(key.startswith("P_") for key in out)
    out = metrics({**tables, "probabilities": probabilities.iloc[:-1]})
    assert len(out["P_contact_after_burn_in"]) == n - 1


# ---- runs that overlap or stop half-way ------------------------------------------------------
HOLD_LOCK = """
import sys, time
from pipeline.store import StudyStore
from pipeline.study.load import load_study
from pipeline.reference.vocabulary import DASH
store = StudyStore(load_study(sys.argv[1]), sys.argv[1])
with store.lock("bha analyze", log=lambda m: None):
    print("held", flush=True)
    time.sleep(120)
"""


@pytest.mark.slow  # another process holds the study's lock; it is killed (SIGKILL) and its lock taken over
def test_a_report_while_another_stage_holds_the_study_is_refused_and_the_old_report_kept(tiny_copy, capsys):
    before = Path("reports/tiny.html").read_bytes()
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, STUDY], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        capsys.readouterr()
        assert main(["report", "--study", STUDY]) == 2
        assert "is in use by `bha analyze`" in one_line_error(capsys)
    finally:
        holder.kill()
        holder.wait(timeout=30)
    assert Path("reports/tiny.html").read_bytes() == before
    run_stages(STUDY, "report")  # the lock of a killed holder is taken over


def test_a_report_interrupted_while_it_renders_leaves_the_old_one_whole(tiny_copy, monkeypatch):
    before = Path("reports/tiny.html").read_bytes()

    def interrupted(*args, **kwargs):
        time.sleep(0.01)
        raise KeyboardInterrupt

    monkeypatch.setattr("pipeline.stages.report.render_report", interrupted)
    assert main(["report", "--study", STUDY]) == 130
    assert Path("reports/tiny.html").read_bytes() == before
    assert sorted(p.name for p in Path("reports").iterdir()) == ["tiny.html"]  # no temporary left
    assert not Path("data/tiny/.lock").exists()
    monkeypatch.setattr("pipeline.stages.report.render_report", render.render_report)
    run_stages(STUDY, "report")
    assert json.loads(Path("data/tiny/metrics.json").read_text())["realizations"] == 104
