"""A study's horizon raised: with ``execution.keep_end_states`` the simulate stage keeps every
member's end state, and a later run with a longer ``simulation.t_end`` continues each member from
it. The continued results equal a study run to the longer horizon from the start, bit for bit,
also after an interrupted continuation. End states that cannot be continued (another sub-window
length, a longer horizon than the study's, a damaged file, other parameters) are removed with the
reason, and their members start over.

Two runs of the tiny study are built once per session and shared: the long study (3 s from the
start, read-only) and the first half (2 s, its end states kept), which each test continues on a
private copy."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from pipeline.store.results import ResultParts
from tests.conftest import build_once
from tests.helpers import edit_study, one_line_error, run_stage, run_stages, write_study

STUDY = "configs/study-tiny.yaml"


def _edit(path: str, **simulation):
    def edit(tree):
        tree["execution"]["keep_end_states"] = simulation.pop("keep", True)
        # the window from t = 0: a 2 s run's window must hold a rotation period (1.7 s at 35 rpm)
        tree["simulation"].update({"burn_in": 0.0, **simulation})

    edit_study(path, edit)


def _run(capsys) -> str:
    capsys.readouterr()
    assert run_stage("sample", STUDY) == 0
    assert run_stage("simulate", STUDY) == 0
    return capsys.readouterr().out


def _results(root: Path) -> pd.DataFrame:
    frames = [pd.read_parquet(p) for p in sorted((root / "data" / "tiny" / "results").glob("part-*.parquet"))]
    return pd.concat(frames, ignore_index=True).sort_values("realization").reset_index(drop=True)


def _states(root: Path) -> list[str]:
    folder = root / "data" / "tiny" / "end_states"
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


def _built(tmp_path_factory, key: str, **simulation) -> Path:
    """The tiny study with ``_edit(**simulation)`` through sample and simulate, once per session."""
    def build(folder: Path) -> None:
        write_study(folder)
        _edit(STUDY, **simulation)
        run_stages(STUDY, "sample", "simulate")

    return build_once(tmp_path_factory, key, build)[0]


def test_a_raised_horizon_continues_every_member_and_equals_the_long_study(first_half, capsys, reference):
    states = _states(first_half)
    assert states and all(name.startswith("states-") for name in states)
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    n = len(reference)
    assert f"{n} realizations continue from their end states at 2 s to 3 s" in out, out
    assert "0 to run" in out, out
    pd.testing.assert_frame_equal(_results(first_half), reference, check_exact=True)
    assert _states(first_half) == states  # the continued parts keep their (new) end states
    # and once more, from the continued run's end states
    _edit(STUDY, t_end=4.0, sub_windows=16)
    out = _run(capsys)
    assert f"{n} realizations continue from their end states at 3 s to 4 s" in out, out


def test_an_interrupted_continuation_resumes_and_still_equals_the_long_study(first_half, capsys, reference,
                                                                             monkeypatch):
    _edit(STUDY, t_end=3.0, sub_windows=12)
    assert run_stage("sample", STUDY) == 0
    written = []
    original = ResultParts.write_part

    def interrupted(self, *args, **kwargs):
        if len(written) == 3:
            raise KeyboardInterrupt
        written.append(args[1])
        return original(self, *args, **kwargs)

    monkeypatch.setattr(ResultParts, "write_part", interrupted)
    assert run_stage("simulate", STUDY) != 0
    monkeypatch.setattr(ResultParts, "write_part", original)
    capsys.readouterr()
    assert run_stage("simulate", STUDY) == 0
    out = capsys.readouterr().out
    assert "realizations continue from their end states at 2 s to 3 s" in out and "0 to run" in out, out
    pd.testing.assert_frame_equal(_results(first_half), reference, check_exact=True)


@pytest.mark.parametrize("change, reason", [
    (dict(t_end=3.0, sub_windows=8), "has sub-windows of 0.25 s, the study 0.375 s"),
    (dict(t_end=1.75, sub_windows=7), "ends at 2.0 s, after the study's horizon 1.75 s"),
    (dict(t_end=3.0, sub_windows=12, dt=5e-5), "belongs to another design"),
    (dict(t_end=3.0, sub_windows=12, burn_in=0.5), "has its window from 0 s, the study from 0.5 s"),
])
def test_end_states_that_cannot_be_continued_are_removed_and_their_members_start_over(first_half, capsys, change,
                                                                                      reason):
    _edit(STUDY, **change)
    out = _run(capsys)
    assert reason in out, out
    assert "removing data/tiny/end_states/states-" in out
    assert "realizations continue" not in out
    started_over = _results(first_half)
    assert len(started_over) > 0 and (started_over["status"] == "ok").all()
    assert len(_states(first_half)) > 0  # the new run's own end states


def test_a_damaged_end_state_file_starts_its_members_over_and_the_others_continue(first_half, capsys, reference):
    folder = first_half / "data" / "tiny" / "end_states"
    damaged = sorted(folder.iterdir())[0]
    damaged.write_bytes(damaged.read_bytes()[:100])
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    assert f"removing data/tiny/end_states/{damaged.name}: is not a readable end-state file" in out, out
    assert "realizations continue from their end states" in out
    pd.testing.assert_frame_equal(_results(first_half), reference, check_exact=True)


@pytest.mark.parametrize("value", ["yes", 1, None])
def test_keep_end_states_must_be_a_boolean(project, capsys, value):
    edit_study(STUDY, lambda tree: tree["execution"].update(keep_end_states=value))
    capsys.readouterr()
    assert run_stage("sample", STUDY) == 2
    err = one_line_error(capsys)  # one line, no traceback
    assert "execution.keep_end_states" in err and len(err) <= 400, err


def test_files_in_end_states_that_bha_did_not_write_are_left_alone(first_half, capsys):
    notes = first_half / "data" / "tiny" / "end_states" / "notes.txt"
    notes.write_text("mine")
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    assert "realizations continue" in out and notes.read_text() == "mine"


@pytest.mark.slow  # a dask LocalCluster
def test_a_continuation_on_a_real_local_cluster_equals_the_long_study(first_half, capsys, reference):
    """The end states travel to dask workers in the tasks and come back in the outputs."""
    _edit(STUDY, t_end=3.0, sub_windows=12)
    edit_study(STUDY, lambda tree: tree["execution"].update(scheduler=None))
    capsys.readouterr()
    assert run_stage("sample", STUDY) == 0
    assert run_stage("simulate", STUDY, "--workers", "2") == 0
    assert "realizations continue from their end states at 2 s to 3 s" in capsys.readouterr().out
    pd.testing.assert_frame_equal(_results(first_half), reference, check_exact=True)
