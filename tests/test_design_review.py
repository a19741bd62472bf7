"""A design review for real on the tiny review study (tests/data/study-tiny-review.yaml): common
random numbers in the design, results and tables independent of chunking and scheduler, the
sequential plan's replay contract, interrupted and concurrent runs, hostile study files, and the
invariants of the comparison, envelope and precision tables.

The reference is the shared finished review (``review_finished``, its own settings: chunks of 32,
synchronous), read-only; a test that changes it works on ``review_copy``, and a test of another
run starts from a scratch project (``review``)."""

from __future__ import annotations

import json
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis.review.tables import COMPARISON_EVENTS, comparison_tables
from pipeline.analysis.envelope.search import look_schedule
from pipeline.analysis.review.stopping_rule import precision_looks
from pipeline.analysis.probabilities import wilson_interval
from pipeline.analysis.review.sequential import plan_realizations, results_plan
from pipeline.model.params import ConfigError, load_params
from pipeline.study.sampling import build_design
from pipeline.stages import simulate as simulate_stage
from pipeline.execution.worker import ChunkTask
from pipeline.stages.simulate import run_simulate
from pipeline.store import StudyStore
from pipeline.study.load import load_study
from tests.helpers import (REPO, edit_study, one_line_error, quiet, run_stage, run_stages, scratch_project, setting,
                           stamps, task_parts, write_study)

STUDY = "configs/study-tiny-review.yaml"
DATA = Path("data/tiny-review")
CANDIDATES = ("paper-bha", "stabilizer-310")
WOBS = (10000.0, 20000.0)
SIMULATE_REMEDY = "run `bha simulate --study configs/study-tiny-review.yaml`"


# ---- a project with the tiny review, and what a finished run of it holds ---------------------
review = scratch_project("study-tiny-review.yaml", "A scratch project holding the tiny review (nothing run), as the current directory.")


def variant(name: str, edit) -> str:
    """The tiny review changed by ``edit``, written beside it as configs/<name>.yaml (study name
    ``name``) in the current project."""
    return write_study(Path.cwd(), "study-tiny-review.yaml", name=name, edit=edit)


@dataclass
class Run:
    """What a finished run of the tiny review holds, read back through the store."""

    study: object
    design: pd.DataFrame
    held: pd.DataFrame  # every realization the verified parts hold, sorted by realization
    results: pd.DataFrame  # what analyze reads (the store with the sequential plan)
    tables: dict[str, pd.DataFrame]  # data/<name>/analysis/*.parquet
    runs: list[dict]  # runs.jsonl
    parts: list[str]


def collect() -> Run:
    """Read the run of the project in the current directory."""
    study = load_study(STUDY)
    store = StudyStore(study, STUDY)
    design, meta = store.design.read()
    held = store.results.read_held(design, meta["design_hash"])
    results = store.results.read(design, meta["design_hash"], results_plan(study, design)).frame
    analysis = DATA / "analysis"
    tables = {p.stem: pd.read_parquet(p) for p in sorted(analysis.glob("*.parquet"))} if analysis.is_dir() else {}
    runs = [json.loads(line) for line in (DATA / "runs.jsonl").read_text().splitlines()]
    parts = sorted(p.name for p in (DATA / "results").glob("part-*.parquet"))
    return Run(study, design, held, results.sort_values("realization").reset_index(drop=True), tables, runs, parts)


@pytest.fixture(scope="module")
def reference(review_finished):
    """The shared finished tiny review (run with the study's own execution settings, chunks of 32,
    synchronous), read back: the reference every other run must reproduce bit for bit."""
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(review_finished)  # read only
        return collect()


def assert_bit_identical(left: pd.DataFrame, right: pd.DataFrame, what: str = "") -> None:
    """Same columns, dtypes and values; floats compared by their bits (NaN == NaN, -0.0 != 0.0)."""
    assert list(left.columns) == list(right.columns), what
    assert len(left) == len(right), what
    for column in left.columns:
        a, b = left[column], right[column]
        assert a.dtype == b.dtype, f"{what} {column}: {a.dtype} != {b.dtype}"
        if a.dtype.kind == "f":
            assert np.array_equal(a.to_numpy().view(np.uint64), b.to_numpy().view(np.uint64)), f"{what} {column}"
        else:
            pd.testing.assert_series_equal(a.reset_index(drop=True), b.reset_index(drop=True), check_exact=True,
                                           obj=f"{what} {column}")


# ---- 1. common random numbers ---------------------------------------------------------------
def test_replicate_k_of_a_case_sees_the_same_dice_under_every_candidate(reference):
    design = reference.design
    cases = design[design["kind"] == "scenario"]
    assert set(cases["scenario"]) == {f"{c}/fast" for c in CANDIDATES}
    seeds = {c: cases[cases["scenario"] == f"{c}/fast"].sort_values("replicate") for c in CANDIDATES}
    for candidate, rows in seeds.items():
        assert rows["replicate"].tolist() == list(range(96))  # precision.max_replicates drawn in full
        assert rows["seed"].nunique() == 96, "the replicates of one case must differ"
        assert (rows["candidate"] == candidate).all() and (rows["sequence"] == f"precision/{candidate}/fast").all()
    assert np.array_equal(seeds["paper-bha"]["seed"].to_numpy(), seeds["stabilizer-310"]["seed"].to_numpy())
    # the candidates differ by their BHA, and only there
    assert (seeds["paper-bha"]["stabilizer.diameter"] == 0.308).all()
    assert (seeds["stabilizer-310"]["stabilizer.diameter"] == 0.310).all()


def test_envelope_rows_of_one_weight_on_bit_share_seeds_across_speeds_and_candidates(reference):
    design = reference.design
    envelope = design[design["kind"] == "envelope"]
    assert len(envelope) == len(CANDIDATES) * len(WOBS) * 9 * 32  # 9 lattice speeds, max_replicates 32
    assert sorted(envelope["operation.rpm"].unique()) == [40.0 + 2 * i for i in range(9)]
    by_wob = {}
    for wob in WOBS:
        rows = envelope[envelope["operation.weight_on_bit"] == wob]
        per_replicate = rows.groupby("replicate")["seed"]
        assert (per_replicate.size() == len(CANDIDATES) * 9).all()
        assert (per_replicate.nunique() == 1).all(), "replicate k must have one seed at every speed and candidate"
        by_wob[wob] = per_replicate.first()
        assert by_wob[wob].nunique() == 32
        for candidate in CANDIDATES:
            assert set(rows[rows["candidate"] == candidate]["sequence"]) == {f"envelope/{candidate}/wob={wob:g}"}
    # other weights on bit and the cases draw other sequences
    assert not set(by_wob[WOBS[0]]) & set(by_wob[WOBS[1]])
    assert not set(envelope["seed"]) & set(design[design["kind"] == "scenario"]["seed"])


def test_a_candidate_bha_file_is_the_same_design_as_its_overrides(review):
    """``bha: configs/<file>`` enters as the values that differ from the study's BHA: the same
    design, row for row, as ``set:`` of those values."""
    text = Path("configs/bha.yaml").read_text()
    assert "diameter: 0.308" in text
    Path("configs/bha-310.yaml").write_text(text.replace("diameter: 0.308", "diameter: 0.310"))
    # the same study name: only the way the candidate's BHA is given differs
    with_file = variant("tiny-review", lambda tree: tree["candidates"]["designs"].update(
        {"stabilizer-310": {"bha": "configs/bha-310.yaml"}}))
    by_set, by_file = load_study(STUDY), load_study(with_file)
    base = load_params(by_set.bha_path)
    assert_bit_identical(build_design(by_set, base), build_design(by_file, base), "by file")


# ---- 2. determinism independent of chunking, scheduler and rounds --------------------------------
@pytest.mark.slow  # a whole review run again (about 10 s)
def test_results_and_tables_are_identical_across_chunk_sizes_and_schedulers(review, reference):
    assert run_stage("sample", STUDY) == 0
    assert run_stage("simulate", STUDY, "--chunk-size", "7", "--scheduler", "threads", "--workers", "2") == 0
    assert run_stage("analyze", STUDY) == 0
    other = collect()
    # the runs did split differently (else the comparison proves nothing)
    assert other.runs[-1]["chunk_size"] == 7 and other.runs[-1]["scheduler"] == "threads"
    assert reference.runs[-1]["chunk_size"] == 32 and reference.runs[-1]["scheduler"] == "synchronous"
    assert other.parts != reference.parts
    assert other.runs[-1]["chunks_run"] > reference.runs[-1]["chunks_run"]

    assert_bit_identical(other.design, reference.design, "design")
    assert set(other.held["realization"]) == set(reference.held["realization"])
    assert_bit_identical(other.held, reference.held, "held results")
    assert_bit_identical(other.results, reference.results, "results")
    assert set(other.tables) == set(reference.tables)
    for name in ("envelope_curve", "envelope_bands", "precision", "comparison", "comparison_medians"):
        assert name in reference.tables, name
    for name, table in reference.tables.items():
        assert_bit_identical(other.tables[name], table, f"analysis/{name}")


# ---- 3. the plan's contract --------------------------------------------------------------------
def replay_rounds(study, design, held):
    """The rounds a simulate run takes, replayed from the finished results alone: round k+1
    holds what the plan asks for on round k's results."""
    index = held.set_index("realization", drop=False)
    needed = plan_realizations(study, design, None).needed
    rounds = []
    while True:
        wanted = np.flatnonzero(needed)
        assert np.isin(wanted, index.index).all(), "the plan asks for a realization the finished run lacks"
        subset = index.loc[wanted].reset_index(drop=True)
        rounds.append(subset)
        plan = plan_realizations(study, design, subset)
        if plan.done:
            return rounds, plan
        assert len(rounds) < 50, "the plan never finishes"
        assert np.flatnonzero(plan.needed).size > wanted.size, "an unfinished plan must ask for more"
        needed = plan.needed


def test_the_plan_on_the_held_results_is_done_and_needs_exactly_them(reference):
    study, design, held = reference.study, reference.design, reference.held
    plan = plan_realizations(study, design, held)
    assert plan.done
    assert set(np.flatnonzero(plan.needed)) == set(held["realization"])
    assert len(reference.results) == len(held)  # analyze reads every held realization, no other
    kinds = {(s.kind, s.candidate) for s in plan.sequences}
    assert kinds == {(k, c) for k in ("precision", "envelope") for c in CANDIDATES}
    assert len(plan.sequences) == len(CANDIDATES) * (1 + len(WOBS))


def test_the_plan_decided_on_every_core_is_the_plan_decided_alone(reference, monkeypatch):
    """The analyze and report stages decide the sequences in forked processes
    (plan_realizations(parallel=True)); the decisions come back pickled. They must be the same
    decisions, and give the same design-review tables bit for bit, as one process deciding in
    order."""
    import pickle

    from pipeline.execution import forking
    from pipeline.analysis.review.tables import design_review_tables

    monkeypatch.setattr(forking, "cores", lambda: 2)  # forked processes, even on one core
    study, design, held = reference.study, reference.design, reference.held
    forked = plan_realizations(study, design, held, parallel=True)
    alone = plan_realizations(study, design, held)
    assert np.array_equal(forked.needed, alone.needed)
    assert [repr(s) for s in forked.sequences] == [repr(s) for s in alone.sequences]
    from_forks = design_review_tables(study, design, reference.results, forked)
    in_order = design_review_tables(study, design, reference.results, alone)
    assert list(from_forks) == list(in_order) and from_forks
    for name in in_order:
        assert_bit_identical(from_forks[name].reset_index(drop=True), in_order[name].reset_index(drop=True), name)
    # what went wrong first: a severity measure that crossed a process was a copy, and the code
    # asked `is PROBABILITY`, so a copied probability measure took a target of 2 as a rate
    from pipeline.analysis.envelope.rate_curve import PROBABILITY, RATE

    copied = pickle.loads(pickle.dumps(PROBABILITY))
    assert copied is not PROBABILITY and copied == PROBABILITY and copied != RATE
    with pytest.raises(ValueError, match="probability"):
        copied.check_target(2.0)


def test_the_rounds_replay_from_the_results_and_a_prefix_asks_for_a_superset(reference):
    study, design, held = reference.study, reference.design, reference.held
    rounds, final = replay_rounds(study, design, held)
    assert len(rounds) == reference.runs[-1]["rounds"]  # the run took the same rounds
    assert set(rounds[-1]["realization"]) == set(held["realization"])
    # drop the last round's rows: not done, and it asks for everything held before and more
    prefix = rounds[-2]
    plan = plan_realizations(study, design, prefix)
    assert not plan.done
    asked = set(np.flatnonzero(plan.needed))
    assert asked > set(prefix["realization"])
    assert asked == set(held["realization"])
    # every earlier prefix, too
    for before in rounds[:-1]:
        partial = plan_realizations(study, design, before)
        assert not partial.done and set(np.flatnonzero(partial.needed)) > set(before["realization"])


def test_more_outcomes_than_needed_change_no_decision(reference):
    """Every realization of the design simulated in one chunk: the plan still needs exactly the
    reference's realizations, the decisions are the same, and those rows equal the reference's
    bits (computed in chunks of 32 over 9 rounds)."""
    study, design = reference.study, reference.design
    base = load_params(REPO / "configs" / "bha.yaml").to_dict()
    simulation = study.model_dump(mode="json")["simulation"]
    everything = simulate_stage.compute_chunk(ChunkTask(0, len(design) - 1, design, base, simulation)).table
    plan = plan_realizations(study, design, everything)
    assert plan.done
    assert set(np.flatnonzero(plan.needed)) == set(reference.held["realization"])
    # (reprs: a decision holds NaN fields, which compare unequal to themselves)
    assert [repr(s) for s in plan.sequences] == [repr(s) for s in
                                                 plan_realizations(study, design, reference.held).sequences]
    subset = everything[plan.needed].reset_index(drop=True)
    held = reference.held.drop(columns="design_hash")
    assert_bit_identical(subset[held.columns], held, "one chunk against chunks of 32")


# ---- 4. interrupted and concurrent runs ---------------------------------------------------------
def interrupt_after(monkeypatch, chunks: int) -> list:
    original, calls = simulate_stage.compute_chunk, []

    def interrupted(task):
        calls.append(task_parts(task))
        if len(calls) > chunks:
            raise KeyboardInterrupt
        return original(task)

    monkeypatch.setattr(simulate_stage, "compute_chunk", interrupted)
    return calls


def test_an_interrupted_simulate_is_refused_by_analyze_and_resumed_to_the_same_bits(review, reference, capsys,
                                                                                    monkeypatch):
    assert run_stage("sample", STUDY) == 0
    with monkeypatch.context() as patch, pytest.raises(KeyboardInterrupt):
        # round 1's 640 realizations (38 parts) run as 2 tasks of 320 (one worker: batch_ranges
        # asks for at least 640 / 2 a task); the run stops in round 2, in its first task
        calls = interrupt_after(patch, 2)
        run_simulate(load_study(STUDY), STUDY, scheduler="synchronous", progress=False, log=quiet)
    assert len(calls) == 3
    assert [sum(last - first + 1 for first, last in parts) for parts in calls[:2]] == [320, 320]
    assert not (DATA / ".lock").exists()
    kept = stamps(DATA / "results")
    assert len(kept) == sum(len(parts) for parts in calls[:2]) == 38
    held_before = 640

    # (b) a partially simulated sequential design is refused, and no table is written
    for stage in ("analyze", "report"):
        capsys.readouterr()
        assert run_stage(stage, STUDY) == 2, stage
        err = one_line_error(capsys)
        assert "data/tiny-review/results" in err and SIMULATE_REMEDY in err, err
    assert not (DATA / "analysis").exists() or not list((DATA / "analysis").glob("*.parquet"))
    assert not (DATA / "metrics.json").exists() and not Path("reports/tiny-review.html").exists()

    # (a) the rerun, at another chunk size, keeps every part and completes to the reference's bits
    run = run_simulate(load_study(STUDY), STUDY, chunk_size=9, scheduler="synchronous", progress=False, log=quiet)
    assert run["finished"] and run["realizations_run"] == len(reference.held) - held_before
    after = stamps(DATA / "results")
    assert all(after[name] == stamp for name, stamp in kept.items()), "a finished part was rewritten"
    runs = [json.loads(line) for line in (DATA / "runs.jsonl").read_text().splitlines()]
    assert [r["finished"] for r in runs] == [False, True]
    assert run_stage("analyze", STUDY) == 0
    resumed = collect()
    assert_bit_identical(resumed.held, reference.held, "resumed results")
    for name, table in reference.tables.items():
        assert_bit_identical(resumed.tables[name], table, f"resumed analysis/{name}")


def test_analyze_refuses_a_finished_review_that_lost_a_part(review_copy, capsys):
    """A part of the first round deleted after a complete run: the plan's replay has a gap and
    the store refuses, leaving the earlier analysis in place."""
    manifest = (DATA / "analysis" / "manifest.json").stat().st_mtime_ns
    tables = stamps(DATA / "analysis")
    (DATA / "results" / "part-0000000-0000031.parquet").unlink()
    capsys.readouterr()
    assert run_stage("analyze", STUDY) == 2
    err = one_line_error(capsys)
    assert "data/tiny-review/results: holds" in err and "sequential rules" in err and SIMULATE_REMEDY in err, err
    assert (DATA / "analysis" / "manifest.json").stat().st_mtime_ns == manifest
    assert stamps(DATA / "analysis") == tables
    assert run_stage("report", STUDY) == 2
    assert SIMULATE_REMEDY in one_line_error(capsys)


def test_a_second_simulate_is_refused_while_one_runs(review, reference, capsys, monkeypatch):
    """A first simulate holds the lock (its first chunk waits); a second one, and an analyze,
    are refused in one line naming the holder; the first then finishes to the reference."""
    assert run_stage("sample", STUDY) == 0
    original = simulate_stage.compute_chunk
    started, release = threading.Event(), threading.Event()

    def waits(task):
        started.set()
        assert release.wait(120)
        return original(task)

    monkeypatch.setattr(simulate_stage, "compute_chunk", waits)
    failures = []

    def first():
        try:
            run_simulate(load_study(STUDY), STUDY, scheduler="synchronous", progress=False, log=quiet)
        except BaseException as exc:  # reported below, whatever it is
            failures.append(exc)

    thread = threading.Thread(target=first)
    thread.start()
    try:
        assert started.wait(120), "the first simulate never started a chunk"
        before = stamps(DATA / "results")
        capsys.readouterr()
        assert run_stage("simulate", STUDY, "--scheduler", "synchronous", "--chunk-size", "3") == 2
        err = one_line_error(capsys)
        assert f"data/tiny-review: is in use by `bha simulate` (pid {os.getpid()} " in err, err
        assert run_stage("analyze", STUDY) == 2
        assert "is in use by `bha simulate`" in one_line_error(capsys)
        assert stamps(DATA / "results") == before
    finally:
        release.set()
        thread.join(300)
    assert not failures, failures
    assert not (DATA / ".lock").exists()
    assert_bit_identical(collect().held, reference.held, "results of the first simulate")


# ---- 5. hostile study files -------------------------------------------------------------------
HOSTILE = {
    "baseline not a design": (setting(["candidates", "baseline"], "paper-bhaa"), "candidates", "baseline 'paper-bhaa'"),
    "unknown BHA key": (setting(["candidates", "designs", "stabilizer-310", "set"], {"stabilizer.diamter": 0.31}),
                        "candidates.designs.stabilizer-310.set.stabilizer.diamter", "unknown BHA key"),
    "restoring law in a candidate": (
        setting(["candidates", "designs", "stabilizer-310", "set"], {"model.restoring_law": "paper"}),
        "candidates.designs.stabilizer-310.set.model.restoring_law", "laws"),
    "batch above max": (setting(["scenarios", "precision", "batch"], 200), "scenarios.precision",
                        "batch = 200 must not exceed max_replicates = 96"),
    "half-width 0.7": (setting(["scenarios", "precision", "half_width"], 0.7), "scenarios.precision.half_width",
                       "less than 0.5"),
    "unknown event": (setting(["scenarios", "precision", "events"], ["nonsense"]), "scenarios.precision.events",
                      "unknown event 'nonsense'"),
    "rpm low above high": (setting(["envelope", "rpm"], {"low": 56.0, "high": 40.0, "resolution": 2.0}),
                           "envelope.rpm", "must be smaller than high"),
    "rpm low equal high": (setting(["envelope", "rpm"], {"low": 40.0, "high": 40.0, "resolution": 2.0}),
                           "envelope.rpm", "must be smaller than high"),
    "resolution not dividing": (setting(["envelope", "rpm", "resolution"], 3.0), "envelope.rpm",
                                "whole number of resolution"),
    "rpm fixed in the envelope": (setting(["envelope", "set"], {"operation.rpm": 50.0}), "envelope.set",
                                  "operation.rpm is an axis of the envelope"),
    "target 1.5": (setting(["envelope", "target"], 1.5), "envelope.target", "less than 1"),
    "bisection of a rate": (lambda tree: tree["envelope"].update(method="bisection",
                                                                 target={"event": "contact", "rate_per_hour": 1.0}),
                            "envelope", "method: bisection needs a probability target"),
    "unknown method": (setting(["envelope", "method"], "golden-section"), "envelope.method", "'curve' or 'bisection'"),
    "rates only of a probability": (setting(["envelope", "rates_only"], True), "envelope",
                                    "rates_only: true needs a rate target"),
    "rates only with fixed steps": (lambda tree: (tree["simulation"].update(stepping="fixed"), tree["envelope"].update(
        rates_only=True, target={"event": "contact", "rate_per_hour": 1.0})), "<study>",
        "envelope.rates_only: true needs simulation.stepping: adaptive"),
    "an empty nested set": (setting(["candidates", "designs", "stabilizer-310", "set"], {"stabilizer": {}}),
                            "candidates.designs.stabilizer-310.set",
                            "'stabilizer' is an empty mapping and sets nothing"),
    "rates only not a boolean": (setting(["envelope", "rates_only"], "sometimes"), "envelope.rates_only",
                                 "valid boolean"),
    "boolean weight on bit": (setting(["envelope", "weight_on_bit"], [True]), "envelope.weight_on_bit.0",
                              "not a boolean"),
    "candidates with nothing to compare on": (
        lambda tree: (tree["scenarios"].update(cases={}), tree.pop("envelope"),
                      tree.update(sensitivity={"n": 8, "replicates": 2, "parameters": {
                          "collar.length": {"distribution": "uniform", "low": 20.0, "high": 22.0}}})),
        "<study>", "candidates are compared on scenarios.cases and the envelope"),
    "candidate BHA outside configs": (setting(["candidates", "designs", "stabilizer-310"], {"bha": "../etc/passwd"}),
                                      "candidates.designs.stabilizer-310.bha", "must name a file inside configs/"),
    "candidate BHA absolute": (setting(["candidates", "designs", "stabilizer-310"], {"bha": "/etc/passwd"}),
                               "candidates.designs.stabilizer-310.bha", "must name a file inside configs/"),
}


@pytest.mark.parametrize("label", list(HOSTILE))
def test_a_hostile_study_is_refused_naming_the_key(review, capsys, label):
    edit, key, rule = HOSTILE[label]
    assert variant("hostile", edit) == "configs/hostile.yaml"
    with pytest.raises(ConfigError) as caught:
        load_study("configs/hostile.yaml")
    assert caught.value.key == key, str(caught.value)
    assert rule in str(caught.value) and "configs/hostile.yaml" in str(caught.value), str(caught.value)
    capsys.readouterr()
    assert run_stage("sample", "configs/hostile.yaml") == 2
    err = one_line_error(capsys)
    assert key in err and rule in err, err
    assert not Path("data").exists()


def test_a_candidate_may_not_fix_an_operating_axis(review):
    variant("hostile", setting(["candidates", "designs", "stabilizer-310", "set", "operation.rpm"], 80.0))
    with pytest.raises(ConfigError) as caught:
        load_study("configs/hostile.yaml")
    assert "operation.rpm" in caught.value.key


def test_a_candidate_bha_file_with_another_law_is_refused(review):
    text = Path("configs/bha.yaml").read_text().replace("restoring_law: bending", "restoring_law: paper")
    assert "restoring_law: paper" in text
    Path("configs/bha-paper.yaml").write_text(text)
    variant("hostile", setting(["candidates", "designs", "stabilizer-310"], {"bha": "configs/bha-paper.yaml"}))
    with pytest.raises(ConfigError) as caught:
        load_study("configs/hostile.yaml")
    assert caught.value.key == "candidates.designs.stabilizer-310.bha" and "restoring_law" in caught.value.rule


def test_a_missing_candidate_bha_file_names_the_key(review):
    variant("hostile", setting(["candidates", "designs", "stabilizer-310"], {"bha": "configs/nope.yaml"}))
    with pytest.raises(ConfigError) as caught:
        load_study("configs/hostile.yaml")
    assert caught.value.key == "candidates.designs.stabilizer-310.bha", str(caught.value)


# ---- 6. the tables ------------------------------------------------------------------------------
def test_the_comparison_table(reference):
    table = reference.tables["comparison"]
    assert len(table) == (len(CANDIDATES) - 1) * 1 * len(COMPARISON_EVENTS)
    assert set(zip(table.candidate, table.scenario, table.event)) == {
        ("stabilizer-310", "fast", e) for e in COMPARISON_EVENTS}
    assert (table.baseline == "paper-bha").all()
    assert set(table.verdict) <= {"safer", "riskier", "indistinguishable", "unknown"}
    assert (table.ci_low <= table.difference).all() and (table.difference <= table.ci_high).all()
    assert np.allclose(table.difference, table.p_candidate - table.p_baseline, atol=1e-12)
    # n_pairs: the replicates both candidates ran (each stopped at its own look)
    precision = reference.tables["precision"].set_index("candidate")["replicates"]
    assert (table.n_pairs == min(precision)).all()
    few = (table.discordant_candidate_only + table.discordant_baseline_only) <= 0.1 * table.n_pairs
    assert few.any()
    paired = table.ci_high - table.ci_low
    independent = table.independent_ci_high - table.independent_ci_low
    assert (paired[few] <= independent[few] + 1e-12).all()
    # the p's are those of the results, replicate k against replicate k
    results = reference.results
    for row in table.itertuples():
        column = {"contact": "contacted", "contact_after_burn_in": "contacted_after_burn_in"}.get(row.event)
        if column is None:
            continue
        a = results[results.scenario == f"{row.candidate}/fast"].sort_values("replicate")[column].to_numpy()
        b = results[results.scenario == f"{row.baseline}/fast"].sort_values("replicate")[column].to_numpy()
        n = row.n_pairs
        assert row.p_candidate == pytest.approx(a[:n].mean()) and row.p_baseline == pytest.approx(b[:n].mean())
        assert row.discordant_candidate_only == int((a[:n] & ~b[:n]).sum())
        assert row.discordant_baseline_only == int((~a[:n] & b[:n]).sum())


def test_pairing_narrows_the_interval_when_the_candidates_mostly_agree(reference):
    """The real results with the contact after burn-in set to a half-and-half pattern shared by
    both candidates, 3 pairs in 32 disagreeing: the paired interval is narrower than the
    independent one and holds the difference; the counts are the ones written."""
    results = reference.results.copy()
    pattern = (results["replicate"] % 2 == 0).to_numpy()
    results["contacted_after_burn_in"] = pattern
    candidate = (results.scenario == "stabilizer-310/fast").to_numpy()
    flip_on = candidate & results["replicate"].isin([1, 3]).to_numpy()
    flip_off = candidate & (results["replicate"] == 0).to_numpy()
    results.loc[flip_on, "contacted_after_burn_in"] = True
    results.loc[flip_off, "contacted_after_burn_in"] = False
    table = comparison_tables(reference.study, results)["comparison"]
    row = table[table.event == "contact_after_burn_in"].iloc[0]
    assert row.n_pairs == 32
    assert (row.discordant_candidate_only, row.discordant_baseline_only) == (2, 1)
    assert row.p_baseline == 0.5 and row.p_candidate == pytest.approx(17 / 32)
    assert row.difference == pytest.approx(1 / 32)
    assert row.ci_low <= row.difference <= row.ci_high
    assert row.ci_high - row.ci_low < row.independent_ci_high - row.independent_ci_low
    assert row.verdict == "indistinguishable"


def _envelope_sequence(results, candidate, wob, rpm):
    """One lattice speed's members of an envelope sequence, in replicate order."""
    sequence = results[results.sequence == f"envelope/{candidate}/wob={wob:g}"]
    return sequence[sequence["operation.rpm"] == rpm].sort_values("replicate")


def test_the_probability_curve_table(reference):
    """The default envelope of a probability target: every lattice speed evaluated (nothing
    assumes P rises with rpm), each point's P and Wilson interval recomputed from the members the
    results hold, its classification read off the interval, and the safe intervals and unsafe
    bands partitioning the lattice with only interval-safe speeds in the safe ones."""
    from pipeline.analysis.review.tables import PROBABILITY_CURVE_TABLE_COLUMNS

    curve, bands = reference.tables["envelope_curve"], reference.tables["envelope_bands"]
    assert "envelope" not in reference.tables and "envelope_points" not in reference.tables
    assert list(curve.columns) == PROBABILITY_CURVE_TABLE_COLUMNS
    assert "target_probability" in bands and "target_per_hour" not in bands
    spec = reference.study.envelope
    assert spec.method == "curve" and spec.target == 0.1
    lattice = spec.rpm.points()
    looks = look_schedule(spec.batch, spec.max_replicates)
    level = 1 - (1 - reference.study.analysis.confidence) / len(looks)  # Bonferroni over the looks
    results = reference.results
    for (candidate, wob), rows in curve.groupby(["candidate", "weight_on_bit"]):
        assert sorted(rows.rpm) == lattice
        assert (rows.event == spec.event).all() and (rows.target_probability == spec.target).all()
        held = results[results.sequence == f"envelope/{candidate}/wob={wob:g}"]
        assert len(held) == rows.replicates.sum(), "the results hold what the curve used, no more"
        for point in rows.itertuples():
            assert point.replicates in looks
            members = _envelope_sequence(results, candidate, wob, point.rpm)
            assert members.replicate.tolist() == list(range(point.replicates))
            # counted: ok members, and those that failed by penetrating the wall (in contact there)
            touched = members.contacted_after_burn_in.astype(bool)
            counted = (members.status == "ok") | ((members.status == "penetration") & touched)
            successes = int((touched & counted).sum())
            assert (point.trials, point.successes) == (int(counted.sum()), successes)
            assert point.p_hat == pytest.approx(successes / point.trials)
            low, high = wilson_interval(successes, point.trials, level)
            assert (point.ci_low, point.ci_high) == pytest.approx((low, high), rel=1e-12)
            if point.basis == "interval":
                assert (high <= spec.target) if point.classification == "safe" else (low > spec.target)
            else:
                assert point.basis == "estimate at max" and point.replicates == looks[-1]
                assert low <= spec.target < high
        mine = bands[(bands.candidate == candidate) & (bands.weight_on_bit == wob)]
        where = {r: [b.kind for b in mine.itertuples() if b.rpm_from <= r <= b.rpm_to] for r in lattice}
        assert all(len(kinds) == 1 for kinds in where.values()), where
        safe_by_interval = set(rows[(rows.classification == "safe") & (rows.basis == "interval")].rpm)
        assert {r for r, kinds in where.items() if kinds == ["safe"]} == safe_by_interval


@pytest.mark.slow  # a whole review run again (about 10 s)
def test_a_bisection_checks_its_assumption_at_first_depth(review):
    """``method: bisection``: every lattice speed is looked at once before the bisection starts
    (all in envelope_points with at least one look), and the envelope row says whether the check
    held; where it held, the bisection's calls are ordered (safe below unsafe) and the limit is
    the largest safe speed below the first unsafe one."""
    edit_study(STUDY, setting(["envelope", "method"], "bisection"))
    run_stages(STUDY)
    run = collect()
    envelope, points = run.tables["envelope"], run.tables["envelope_points"]
    assert "envelope_curve" not in run.tables
    spec = run.study.envelope
    lattice = spec.rpm.points()
    resolution = spec.rpm.resolution
    looks = look_schedule(spec.batch, spec.max_replicates)
    assert len(envelope) == len(CANDIDATES) * len(WOBS)
    for row in envelope.itertuples():
        mine = points[(points.candidate == row.candidate) & (points.weight_on_bit == row.weight_on_bit)]
        assert sorted(mine.rpm) == lattice, "the first depth looks at every speed"
        assert (mine.replicates >= looks[0]).all() and set(mine.replicates) <= set(looks)
        assert row.realizations == mine.replicates.sum()
        sequence = run.results[run.results.sequence == f"envelope/{row.candidate}/wob={row.weight_on_bit:g}"]
        assert len(sequence) == row.realizations, "the results hold what the search used, no more"
        confident = mine[mine.basis == "interval"]
        safe, unsafe = confident[confident.classification == "safe"].rpm, confident[confident.classification == "unsafe"].rpm
        if row.note.startswith("not monotone at first depth"):
            assert np.isnan(row.rpm_limit) and len(unsafe) and len(safe) and unsafe.min() < safe.max()
            continue
        assert "checked at first depth" in row.note
        assert not (len(safe) and len(unsafe)) or safe.max() < unsafe.min()
        probed = mine[mine.basis != "first depth"]
        if np.isfinite(row.rpm_limit) and row.rpm_limit < lattice[-1]:
            calls = probed.set_index("rpm").classification
            assert calls[row.rpm_limit] == "safe" and calls[row.rpm_limit + resolution] == "unsafe", row
        for value in (row.rpm_limit, row.rpm_low, row.rpm_high):
            assert np.isnan(value) or value in lattice, row
    html = (review / "reports" / "tiny-review.html").read_text()
    assert "found by bisection" in html


def test_the_precision_table(reference):
    table = reference.tables["precision"]
    study = reference.study
    precision = study.scenarios.precision
    looks = precision_looks(precision.batch, precision.max_replicates)
    assert len(table) == len(CANDIDATES) and set(table.candidate) == set(CANDIDATES)
    assert (table.scenario == "fast").all()
    results = reference.results
    for row in table.itertuples():
        assert row.replicates in looks and row.replicates == looks[row.look - 1]
        assert row.stopped == "half-width met" or row.stopped.startswith("maximum reached")
        if row.stopped == "half-width met":
            assert row.achieved_half_width <= row.half_width_target
        else:
            assert row.replicates == precision.max_replicates and row.achieved_half_width > row.half_width_target
        members = results[results.scenario == f"{row.candidate}/fast"]
        assert sorted(members.replicate) == list(range(row.replicates)), "the results hold the stopping look"
        k = int(members.contacted_after_burn_in.sum())
        low, high = wilson_interval(k, row.replicates, study.analysis.confidence)
        assert row.achieved_half_width == pytest.approx((high - low) / 2, rel=1e-9)


@pytest.mark.slow  # a whole review run again (about 10 s)
def test_a_rate_precision_target_runs_at_least_the_probability_rule_and_reports_its_stop(review, reference, capsys):
    """``precision: {relative_half_width}`` beside ``half_width``: each case runs at least the
    replicates the probability rule alone ran (the two rules combine by the larger count), the
    precision table says where and why the rate rule stopped, and the report shows it."""
    edit_study(STUDY, setting(["scenarios", "precision"], {"half_width": 0.1, "relative_half_width": 0.5,
                                                         "max_replicates": 96, "batch": 32}))
    run_stages(STUDY)
    run = collect()
    table = run.tables["precision"].set_index(["candidate", "scenario"])
    before = reference.tables["precision"].set_index(["candidate", "scenario"])
    assert (table["replicates"] >= before["replicates"]).all()
    allowed = ("relative half-width met", "maximum reached", "not stationary by t_end", "every member's onset")
    assert all(reason.startswith(allowed) for reason in table["rate_stopped"]), table["rate_stopped"]
    assert (table["relative_half_width_target"] == 0.5).all() and (table["rate_events"] == "contact").all()
    html = (review / "reports" / "tiny-review.html").read_text()
    assert "rates stopped" in html and "target (relative)" in html
