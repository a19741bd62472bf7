"""A study's horizon raised (issue 22): with ``execution.keep_end_states`` the simulate stage keeps
every member's end state, and a later run with a longer ``simulation.t_end`` continues each member
from it. The continued results equal a study run to the longer horizon from the start, bit for bit,
also after an interrupted continuation. End states that cannot be continued (another sub-window
length, a longer horizon than the study's, a damaged file, other parameters) are removed with the
reason, and their members start over."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest
import yaml

from pipeline.cli import main
from pipeline.store.layout import StudyStore

STUDY = "configs/study-tiny.yaml"


def _edit(path: str, **simulation):
    tree = yaml.safe_load(Path(path).read_text())
    tree["execution"]["keep_end_states"] = simulation.pop("keep", True)
    # the window from t = 0: a 2 s run's window must hold a rotation period (1.7 s at 35 rpm)
    tree["simulation"].update({"burn_in": 0.0, **simulation})
    Path(path).write_text(yaml.safe_dump(tree, sort_keys=False))


def _run(capsys) -> str:
    capsys.readouterr()
    assert main(["sample", "--study", STUDY]) == 0
    assert main(["simulate", "--study", STUDY]) == 0
    return capsys.readouterr().out


def _results(root: Path) -> pd.DataFrame:
    frames = [pd.read_parquet(p) for p in sorted((root / "data" / "tiny" / "results").glob("part-*.parquet"))]
    return pd.concat(frames, ignore_index=True).sort_values("realization").reset_index(drop=True)


def _states(root: Path) -> list[str]:
    folder = root / "data" / "tiny" / "end_states"
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny study run to 3 s from the start (12 sub-windows of 0.25 s)."""
    root = tmp_path_factory.mktemp("reference")
    (root / "configs").mkdir()
    repo = Path(__file__).resolve().parents[1]
    shutil.copy(repo / "configs" / "bha.yaml", root / "configs" / "bha.yaml")
    shutil.copy(repo / "tests" / "data" / "study-tiny.yaml", root / "configs" / "study-tiny.yaml")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(root)
        _edit(STUDY, t_end=3.0, sub_windows=12, keep=False)
        assert main(["sample", "--study", STUDY]) == 0
        assert main(["simulate", "--study", STUDY]) == 0
        assert _states(root) == []  # keep_end_states: false keeps none
    return _results(root)


def test_a_raised_horizon_continues_every_member_and_equals_the_long_study(project, capsys, reference):
    _edit(STUDY, t_end=2.0, sub_windows=8)
    _run(capsys)
    states = _states(project)
    assert states and all(name.startswith("states-") for name in states)
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    n = len(reference)
    assert f"{n} realizations continue from their end states at 2 s to 3 s" in out, out
    assert "0 to run" in out, out
    pd.testing.assert_frame_equal(_results(project), reference, check_exact=True)
    assert _states(project) == states  # the continued parts keep their (new) end states
    # and once more, from the continued run's end states
    _edit(STUDY, t_end=4.0, sub_windows=16)
    out = _run(capsys)
    assert f"{n} realizations continue from their end states at 3 s to 4 s" in out, out


def test_an_interrupted_continuation_resumes_and_still_equals_the_long_study(project, capsys, reference, monkeypatch):
    _edit(STUDY, t_end=2.0, sub_windows=8)
    _run(capsys)
    _edit(STUDY, t_end=3.0, sub_windows=12)
    assert main(["sample", "--study", STUDY]) == 0
    written = []
    original = StudyStore.write_part

    def interrupted(self, *args, **kwargs):
        if len(written) == 3:
            raise KeyboardInterrupt
        written.append(args[1])
        return original(self, *args, **kwargs)

    monkeypatch.setattr(StudyStore, "write_part", interrupted)
    assert main(["simulate", "--study", STUDY]) != 0
    monkeypatch.setattr(StudyStore, "write_part", original)
    capsys.readouterr()
    assert main(["simulate", "--study", STUDY]) == 0
    out = capsys.readouterr().out
    assert "realizations continue from their end states at 2 s to 3 s" in out and "0 to run" in out, out
    pd.testing.assert_frame_equal(_results(project), reference, check_exact=True)


@pytest.mark.parametrize("change, reason", [
    (dict(t_end=3.0, sub_windows=8), "has sub-windows of 0.25 s, the study 0.375 s"),
    (dict(t_end=1.75, sub_windows=7), "ends at 2.0 s, after the study's horizon 1.75 s"),
    (dict(t_end=3.0, sub_windows=12, dt=5e-5), "belongs to another design"),
    (dict(t_end=3.0, sub_windows=12, burn_in=0.5), "has its window from 0 s, the study from 0.5 s"),
])
def test_end_states_that_cannot_be_continued_are_removed_and_their_members_start_over(project, capsys, change,
                                                                                      reason):
    _edit(STUDY, t_end=2.0, sub_windows=8)
    _run(capsys)
    _edit(STUDY, **change)
    out = _run(capsys)
    assert reason in out, out
    assert "removing data/tiny/end_states/states-" in out
    assert "realizations continue" not in out
    started_over = _results(project)
    assert len(started_over) > 0 and (started_over["status"] == "ok").all()
    assert len(_states(project)) > 0  # the new run's own end states


def test_a_damaged_end_state_file_starts_its_members_over_and_the_others_continue(project, capsys, reference):
    _edit(STUDY, t_end=2.0, sub_windows=8)
    _run(capsys)
    folder = project / "data" / "tiny" / "end_states"
    damaged = sorted(folder.iterdir())[0]
    damaged.write_bytes(damaged.read_bytes()[:100])
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    assert f"removing data/tiny/end_states/{damaged.name}: is not a readable end-state file" in out, out
    assert "realizations continue from their end states" in out
    pd.testing.assert_frame_equal(_results(project), reference, check_exact=True)


@pytest.mark.parametrize("value", ["yes", 1, None])
def test_keep_end_states_must_be_a_boolean(project, capsys, value):
    from tests.test_bad_input import refused

    tree = yaml.safe_load(Path(STUDY).read_text())
    tree["execution"]["keep_end_states"] = value
    Path(STUDY).write_text(yaml.safe_dump(tree, sort_keys=False))
    refused(capsys, ["sample", "--study", STUDY], "execution.keep_end_states")


def test_files_in_end_states_that_bha_did_not_write_are_left_alone(project, capsys):
    _edit(STUDY, t_end=2.0, sub_windows=8)
    _run(capsys)
    notes = project / "data" / "tiny" / "end_states" / "notes.txt"
    notes.write_text("mine")
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    assert "realizations continue" in out and notes.read_text() == "mine"


def test_a_continuation_on_a_real_local_cluster_equals_the_long_study(project, capsys, reference):
    """The end states travel to dask workers in the tasks and come back in the outputs."""
    _edit(STUDY, t_end=2.0, sub_windows=8)
    _run(capsys)
    _edit(STUDY, t_end=3.0, sub_windows=12)
    tree = yaml.safe_load(Path(STUDY).read_text())
    tree["execution"]["scheduler"] = None
    Path(STUDY).write_text(yaml.safe_dump(tree, sort_keys=False))
    capsys.readouterr()
    assert main(["sample", "--study", STUDY]) == 0
    assert main(["simulate", "--study", STUDY, "--workers", "2", "--no-progress"]) == 0
    assert "realizations continue from their end states at 2 s to 3 s" in capsys.readouterr().out
    pd.testing.assert_frame_equal(_results(project), reference, check_exact=True)
