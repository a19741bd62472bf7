"""pipeline.execution.forking: the pieces of a stage on every core, in forked processes. The results are
the pieces' own, in order; an exception (a KeyboardInterrupt too) comes back as it was raised; a
process that dies is an error, not a wait without end (multiprocessing.Pool hung on both)."""

import os
import signal
from concurrent.futures.process import BrokenProcessPool

import numpy as np
import pytest

from pipeline.execution import forking


@pytest.fixture(autouse=True)
def two_processes(monkeypatch):
    monkeypatch.setattr(forking, "cores", lambda: 2)  # forked processes, even on one core


def test_results_come_back_in_order_and_equal_a_run_in_this_process():
    frames = [np.random.default_rng(seed).normal(size=1000) for seed in range(5)]
    pieces = [lambda f=f: (os.getpid(), float(np.sort(f).sum()), f.tobytes()) for f in frames]
    forked = forking.fork_map(pieces)
    here = [piece() for piece in pieces]
    assert [r[1:] for r in forked] == [r[1:] for r in here]
    assert {r[0] for r in forked} - {os.getpid()}, "the pieces ran in other processes"


def test_an_exception_in_a_piece_is_raised_here():
    def fails():
        raise ValueError("no such scenario")

    with pytest.raises(ValueError, match="no such scenario"):
        forking.fork_map([lambda: 1, fails, lambda: 3])


def test_a_keyboard_interrupt_in_a_piece_is_an_interrupt_here_not_a_hang():
    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        forking.fork_map([interrupted, lambda: 2])


def test_a_piece_whose_process_dies_is_an_error_not_a_hang():
    def killed():
        os.kill(os.getpid(), signal.SIGKILL)

    with pytest.raises(BrokenProcessPool):
        forking.fork_map([killed, lambda: 2])


def test_one_process_or_a_cap_runs_the_pieces_here(monkeypatch):
    monkeypatch.undo()  # the real cores(), capped by the environment
    monkeypatch.setenv(forking.PROCESSES_VARIABLE, "1")
    assert forking.cores() == 1
    assert forking.fork_map([os.getpid, os.getpid]) == [os.getpid()] * 2
    for bad in ("0", "-3", "two", ""):
        monkeypatch.setenv(forking.PROCESSES_VARIABLE, bad)
        assert forking.cores() >= 1  # ignored: every core


def test_a_piece_that_maps_pieces_runs_them_in_its_own_process():
    def nested():
        return {os.getpid()} == set(forking.fork_map([os.getpid, os.getpid]))

    assert forking.fork_map([nested, nested]) == [True, True]


def test_the_analysis_tables_are_the_same_in_one_process_and_on_two(tiny_finished, monkeypatch):
    """analyze_tables runs its groups on every core: the tables, their order and their dtypes are
    those of a run in one process (the shipped studies were checked the same way: `BHA_PROCESSES=1
    bha analyze` leaves `dvc status` clean). On the shared finished tiny project's results."""
    from pipeline.analysis.study_tables import analyze_tables
    from pipeline.model.params import load_params
    from pipeline.store import StudyStore
    from pipeline.study.load import load_study

    monkeypatch.chdir(tiny_finished)  # reads only: the tables are compared in memory
    study_file = "configs/study-tiny.yaml"
    study = load_study(study_file)
    store = StudyStore(study, study_file)
    design, meta = store.design.read()
    results = store.results.read(design, meta["design_hash"]).frame
    base = load_params(study.bha_path)
    forked = analyze_tables(study, results, base, design, {}, study_file)
    monkeypatch.setattr(forking, "cores", lambda: 1)
    alone = analyze_tables(study, results, base, design, {}, study_file)
    assert list(forked) == list(alone) and len(alone) > 10
    for name in alone:
        assert forked[name].equals(alone[name]) and (forked[name].dtypes == alone[name].dtypes).all(), name
