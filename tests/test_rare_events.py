"""Rare events in the pipeline on a tiny study (tests/data/study-tiny-rare.yaml): the estimate is
a pure function of the seed and its options (the same bits by another scheduler and chunk size),
a rerun keeps it, a damaged or stale estimate is recomputed by simulate and refused by analyze,
the limit state is the kernel's margin (checked against plain runs of the same phases), and bad
options are refused by name.

The tests share the finished tiny rare-event study (``rare_finished``, all four stages, run with
the study's own settings): one that changes it works on a private copy (``rare_copy``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats

from pipeline.model.params import ConfigError, load_params, with_overrides
from pipeline.model.solver import RunSettings, simulate_ensemble
from pipeline.stages.simulate import run_simulate
from pipeline.study.load import load_study
from pipeline.execution.worker import MarginTask, compute_margins
from tests.helpers import copy_project, edit_study, quiet, run_stage, scratch_project, store_of

STUDY = "configs/study-tiny-rare.yaml"


rare = scratch_project("study-tiny-rare.yaml", "A scratch project holding the tiny rare-event study (nothing run), as the current directory.")


@pytest.fixture
def rare_copy(rare_finished, tmp_path, monkeypatch):
    """A private copy of the finished tiny rare-event study, as the current directory."""
    copy_project(rare_finished, tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _estimate(study) -> tuple[pd.DataFrame, dict]:
    store = store_of(STUDY)
    design, meta = store.design.read()
    spec = next(s for s in study.expanded_scenarios() if s.rare_event is not None)
    return store.rare_events.read(meta["design_hash"], spec.name, spec.rare_event.estimator_options(), 0)


def test_the_estimate_is_a_function_of_the_seed_and_survives_a_rerun(rare_copy):
    """The finished study's estimate (synchronous, the study's chunk size) is kept by a rerun, and
    computed again by another scheduler and chunk size to the same bits."""
    study = load_study(STUDY)
    levels, meta = _estimate(study)
    path = store_of(STUDY).rare_events.path("ds-309")
    stamp = (path.stat().st_ino, path.stat().st_mtime_ns)
    # a rerun keeps the verified estimate
    again = run_simulate(study, STUDY, progress=False, log=quiet)
    assert again["rare_event_realizations"] == 0 and (path.stat().st_ino, path.stat().st_mtime_ns) == stamp
    # another scheduler and chunk size give the same bits
    path.unlink()
    run = run_simulate(study, STUDY, scheduler="threads", workers=2, chunk_size=7, progress=False, log=quiet)
    assert run["rare_event_realizations"] > 0
    levels2, meta2 = _estimate(study)
    assert levels2.equals(levels) and meta2["summary"] == meta["summary"]
    summary = meta["summary"]
    assert summary["evaluations"] == 100 + (summary["levels"] - 1) * 90  # N, then N p0 chains of 1/p0 - 1 steps
    # analyze puts it beside the plain estimate of the same scenario
    assert run_stage("analyze", STUDY) == 0
    table = pd.read_parquet("data/tiny-rare/analysis/rare_events.parquet")
    row = table.iloc[0]
    assert row.repeat_min <= summary["probability"] <= row.repeat_max and row.plain_trials == 400
    assert row.ci_low <= row.probability <= row.ci_high


def test_a_damaged_or_stale_estimate_is_recomputed_by_simulate_and_refused_by_analyze(rare_copy, capsys):
    study = load_study(STUDY)
    path = store_of(STUDY).rare_events.path("ds-309")
    reference = path.read_bytes()
    path.write_bytes(reference[:300])  # truncated
    shutil.rmtree("data/tiny-rare/analysis")  # simulated, not yet analyzed
    capsys.readouterr()
    assert run_stage("analyze", STUDY) == 2
    err = capsys.readouterr().err
    assert path.name in err and "bha simulate" in err
    assert not Path("data/tiny-rare/analysis/manifest.json").exists()
    run_simulate(study, STUDY, progress=False, log=quiet)
    assert path.read_bytes() == reference  # recomputed, the same bits
    # an estimate of other options is not this one's
    store = store_of(STUDY)
    design, meta = store.design.read()
    assert store.rare_events.read(meta["design_hash"], "ds-309", {"p0": 0.2}, refuse=False) is None
    with pytest.raises(Exception) as caught:
        store.rare_events.read("another-design", "ds-309", study.scenarios.cases["ds-309"].rare_event.estimator_options())
    assert "design" in str(caught.value)


def test_the_limit_state_is_the_kernels_margin_to_the_wall(rare_finished, monkeypatch):
    """compute_margins on explicit phases equals c_0 - r_max_after_burn_in of plain runs of the
    same phases, pi Phi(z)."""
    monkeypatch.chdir(rare_finished)  # reads the design only
    study = load_study(STUDY)
    design, _ = store_of(STUDY).design.read()
    row = design.iloc[[0]]
    z = np.random.default_rng(5).standard_normal((6, 9))
    phases = np.pi * stats.norm.cdf(z)
    simulation = study.model_dump(mode="json")["simulation"]
    base = load_params(study.bha_path).to_dict()
    out = compute_margins(MarginTask(0, 5, row, base, simulation, phases, "r_max_after_burn_in"))
    params = with_overrides(load_params(study.bha_path), study.scenarios.cases["ds-309"].set)
    q = simulate_ensemble([params] * 6, list(phases), RunSettings(t_end=8.0, dt=1e-4, burn_in=2.0,
                                                                  stepping="adaptive")).quantities
    assert np.array_equal(out.margins, params.derived.collar_clearance - q.r_max_after_burn_in.to_numpy())


@pytest.mark.parametrize("options, key, words", [
    ({"p0": 0.3}, "rare_event", "1 / p0"),  # 1/p0 is not a chain length
    ({"p0": 0.1, "samples_per_level": 105}, "rare_event", "whole number of chains"),
    ({"event": "rolling"}, "event", "no margin"),
    ({"event": "contact_after_burnin"}, "event", "contact_after_burn_in"),  # a typo, with the suggestion
    ({"method": "importance"}, "method", "subset"),
    ({"max_levels": 0}, "max_levels", "greater than or equal to 1"),
    ({"samples_per_level": True}, "samples_per_level", "not a boolean"),
    ({"p0": 1.0}, "p0", "less than 1"),
    # repeats and their relative target
    ({"repeats": 1}, "repeats", "greater than or equal to 2"),  # no spread from one run
    ({"repeats": 2.5}, "repeats", "integer"),
    ({"repeats": "many"}, "repeats", "integer"),
    ({"repeats": 100}, "repeats", "less than or equal to 64"),
    ({"target_cov": 0}, "target_cov", "greater than 0"),
    ({"target_cov": float("nan")}, "target_cov", "finite"),
    ({"target_cov": 2.0}, "target_cov", "less than or equal to 1"),
    ({"target_cov": "tight"}, "target_cov", "number"),
])
def test_bad_rare_event_options_are_refused_by_name(rare, options, key, words):
    tree = yaml.safe_load(Path(STUDY).read_text())
    tree["scenarios"]["cases"]["ds-309"]["rare_event"].update(options)
    Path("configs/bad.yaml").write_text(yaml.safe_dump(tree, sort_keys=False))
    with pytest.raises(ConfigError) as caught:
        load_study("configs/bad.yaml")
    assert key in caught.value.key and words in str(caught.value), str(caught.value)
    assert run_stage("sample", "configs/bad.yaml") == 2


def test_an_interrupted_rare_event_leaves_no_estimate_and_the_rerun_gives_the_same(rare_copy, monkeypatch):
    study = load_study(STUDY)
    reference = store_of(STUDY).rare_events.path("ds-309").read_bytes()
    store_of(STUDY).rare_events.path("ds-309").unlink()
    calls = []

    def interrupted(task):
        calls.append(task)
        if len(calls) == 3:  # inside the first step of the three repeats in lockstep
            raise KeyboardInterrupt
        return compute_margins(task)

    monkeypatch.setattr("pipeline.execution.rare_events.compute_margins", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_simulate(study, STUDY, scheduler="synchronous", progress=False, log=quiet)
    assert not store_of(STUDY).rare_events.path("ds-309").exists()
    monkeypatch.setattr("pipeline.execution.rare_events.compute_margins", compute_margins)  # (undo() would also undo the chdir)
    run_simulate(study, STUDY, scheduler="synchronous", progress=False, log=quiet)
    assert store_of(STUDY).rare_events.path("ds-309").read_bytes() == reference


def _rare_row(**changes) -> dict:
    row = {"scenario": "s", "event": "contact_after_burn_in", "method": "subset", "p0": 0.1,
           "samples_per_level": 1000, "probability": 1e-4, "cov": 0.3, "ci_low": 5e-5, "ci_high": 2e-4,
           "levels": 4, "evaluations": 3700, "reached": True, "bias_note": "", "plain_successes": 0,
           "plain_trials": 0, "plain_probability": float("nan"), "plain_ci_low": float("nan"),
           "plain_ci_high": float("nan"), "plain_needed_for_same_cov": 1.1e5, "realizations_ratio": 30.0,
           "ideal_realizations_ratio": 75.1}
    row.update(changes)
    return row


def test_the_report_shows_the_ideal_ratio_and_copes_without_it():
    """The rare-event table shows the ideal ratio beside the measured one; a NaN (an estimate
    that did not reach the event) is a dash, and a table from before the column still renders."""
    from pipeline.report.rare_sections import rare_section
    from pipeline.reference.vocabulary import DASH

    def cells(frame):
        section = rare_section({"rare_events": frame})
        return [str(cell) for row in section["table"].rows for cell in row]

    shown = cells(pd.DataFrame([_rare_row(), _rare_row(scenario="t", reached=False, realizations_ratio=float("nan"),
                                                       ideal_realizations_ratio=float("nan"))]))
    # the real and the ideal saving share a cell ("75.1x / 30.0x")
    assert any("30.0x" in c and "75.1x" in c for c in shown)
    assert sum(str(c).count(DASH) for c in shown) >= 2  # the unreached row: no ratio of either kind
    old = pd.DataFrame([_rare_row()]).drop(columns="ideal_realizations_ratio")
    assert any("30.0x" in c for c in cells(old))


def _repeat_paths(n=3):
    return [store_of(STUDY).rare_events.path("ds-309", k) for k in range(n)]


def test_repeats_are_independent_and_pooled_by_analyze(rare_copy):
    """Three repeats with seeds of their own (repeat 0's is the seed of the estimate before
    repeats existed); analyze's estimate is their mean, and the same bits come from threads."""
    from pipeline.study.sampling import realization_seed

    study = load_study(STUDY)
    store = store_of(STUDY)
    digest = store.design.read()[1]["design_hash"]
    spec = next(s for s in study.expanded_scenarios() if s.rare_event is not None)
    repeats = store.rare_events.read_repeats(digest, spec)
    seeds = [meta["summary"]["seed"] for _, meta in repeats]
    assert seeds[0] == realization_seed(study.seed, "rare", "ds-309", -1, 0) and len(set(seeds)) == 3
    references = [path.read_bytes() for path in _repeat_paths()]
    for path in _repeat_paths():
        path.unlink()
    # every repeat computed again: its kernel evaluations are the repeats' own, and its bits the same
    run = run_simulate(study, STUDY, scheduler="threads", workers=2, chunk_size=7, progress=False, log=quiet)
    assert run["rare_event_realizations"] == sum(meta["summary"]["evaluations"] for _, meta in repeats)
    assert [path.read_bytes() for path in _repeat_paths()] == references
    assert run_stage("analyze", STUDY) == 0
    row = pd.read_parquet("data/tiny-rare/analysis/rare_events.parquet").iloc[0]
    assert row.probability == np.mean([meta["summary"]["probability"] for _, meta in repeats])
    assert row.repeats == 3 and row.evaluations == run["rare_event_realizations"]


def test_an_interrupted_second_repeat_keeps_the_first_and_analyze_waits(rare_copy, monkeypatch, capsys):
    """One repeat in flight at a time (rare.LOCKSTEP_SEARCHES = 1), Ctrl-C inside repeat 1: repeat
    0 is kept, analyze refuses naming the missing repeat, and the rerun computes repeats 1 and 2
    only, to the bits of the uninterrupted run, which ran all three in lockstep (one batch of
    kernel runs per chain step of the three): a repeat's estimate does not depend on the
    repeats run beside it."""
    import pipeline.execution.rare_events as rare_events

    study = load_study(STUDY)
    references = [path.read_bytes() for path in _repeat_paths()]
    for path in _repeat_paths():
        path.unlink()
    monkeypatch.setattr(rare_events, "LOCKSTEP_SEARCHES", 1)
    written, write = [], rare_events._write

    def counted(*args, **kwargs):
        write(*args, **kwargs)
        written.append(args[2].repeat)

    def interrupted(task):
        if written:  # repeat 0 is written: the first batch of repeat 1
            raise KeyboardInterrupt
        return compute_margins(task)

    monkeypatch.setattr(rare_events, "_write", counted)
    monkeypatch.setattr(rare_events, "compute_margins", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_simulate(study, STUDY, scheduler="synchronous", progress=False, log=quiet)
    monkeypatch.setattr(rare_events, "compute_margins", compute_margins)
    assert written == [0]
    assert [path.exists() for path in _repeat_paths()] == [True, False, False]
    assert _repeat_paths()[0].read_bytes() == references[0]
    capsys.readouterr()
    assert run_stage("analyze", STUDY) == 2
    err = capsys.readouterr().err
    assert _repeat_paths()[1].name in err and "bha simulate" in err
    again = run_simulate(study, STUDY, scheduler="synchronous", progress=False, log=quiet)
    assert [path.read_bytes() for path in _repeat_paths()] == references
    evaluations = [store_of(STUDY).rare_events.read(store_of(STUDY).design.read()[1]["design_hash"], "ds-309",
                                                   study.scenarios.cases["ds-309"].rare_event.estimator_options(),
                                                   k)[1]["summary"]["evaluations"] for k in (1, 2)]
    assert again["rare_event_realizations"] == sum(evaluations)


def test_fewer_repeats_remove_the_extra_files_and_keep_the_others(rare_copy):
    kept = [(p.stat().st_ino, p.stat().st_mtime_ns) for p in _repeat_paths(2)]
    edit_study(STUDY, lambda tree: tree["scenarios"]["cases"]["ds-309"]["rare_event"].update(repeats=2))
    assert run_stage("sample", STUDY) == 0  # the design does not change
    again = run_simulate(load_study(STUDY), STUDY, progress=False, log=quiet)
    assert again["rare_event_realizations"] == 0
    assert [(p.stat().st_ino, p.stat().st_mtime_ns) for p in _repeat_paths(2)] == kept
    assert not _repeat_paths()[2].exists()
    assert run_stage("analyze", STUDY) == 0
    assert len(pd.read_parquet("data/tiny-rare/analysis/rare_event_repeats.parquet")) == 2


def test_files_in_rare_events_that_bha_did_not_write_are_left_alone(rare_copy):
    # the README's promise: bha removes only files it wrote; a user's notes there survive a rerun,
    # also one named like a repeat, while bha's own stale repeat is still removed
    folder = Path("data/tiny-rare/rare_events")
    mine = [folder / "rare-notes.parquet", folder / "rare-ds-309-0123abcd-r07.parquet", folder / "rare-x.txt"]
    pd.DataFrame({"a": [1]}).to_parquet(mine[0])
    pd.DataFrame({"a": [2]}).to_parquet(mine[1])  # a repeat's name, but no bha metadata
    mine[2].write_text("mine")
    edit_study(STUDY, lambda tree: tree["scenarios"]["cases"]["ds-309"]["rare_event"].update(repeats=2))
    assert run_stage("sample", STUDY) == 0
    run_simulate(load_study(STUDY), STUDY, progress=False, log=quiet)
    assert all(path.exists() for path in mine)
    assert not _repeat_paths()[2].exists()  # bha's third repeat, no longer asked for
