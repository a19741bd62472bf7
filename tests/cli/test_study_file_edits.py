"""``bha extend`` edits a user's study file as the user keeps it.

What these protect: the edit follows a symbolic link (the file it points to gets the new horizon,
the link stays a link); a read-only file is refused before any round runs, even for root; the
file keeps its mode and its line endings (a CRLF file changes in one line only); a key spelled in
valid YAML that no line pattern expects (quoted, a space before the colon) is found through the
YAML nodes and replaced, not added a second time; and the dry run refuses whatever the real edit
would break, so nothing runs on a file the rounds could not edit.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
import yaml

from pipeline.cli.commands import main
from pipeline.cli.extend import set_simulation_keys
from pipeline.model.config_input import ConfigError
from pipeline.study.load import load_study
from tests.helpers import one_line_error
from tests.cli.test_extend import STUDY, TEXT

NEW = {"t_end": 16.0, "sub_windows": 24}


def _edited_tree(path: Path) -> dict:
    return yaml.safe_load(path.read_text())


def test_a_symbolic_link_keeps_pointing_at_the_edited_file(tmp_path):
    target = tmp_path / "kept" / "study.yaml"
    target.parent.mkdir()
    target.write_text(TEXT)
    link = tmp_path / "study.yaml"
    link.symlink_to(target)
    set_simulation_keys(link, NEW)
    assert link.is_symlink() and Path(os.readlink(link)) == target
    assert _edited_tree(target)["simulation"]["t_end"] == 16.0


def test_a_read_only_file_is_refused_and_left_alone(tmp_path):
    path = tmp_path / "study.yaml"
    path.write_text(TEXT)
    path.chmod(0o444)
    with pytest.raises(ConfigError, match=r"is read-only \(mode 0444\)"):
        set_simulation_keys(path, NEW, dry_run=True)  # the check the command makes before any round
    assert path.read_text() == TEXT and stat.S_IMODE(path.stat().st_mode) == 0o444


def test_the_file_keeps_its_mode(tmp_path):
    path = tmp_path / "study.yaml"
    path.write_text(TEXT)
    path.chmod(0o640)
    set_simulation_keys(path, NEW)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640


def test_crlf_line_endings_stay_and_only_the_edited_line_changes(tmp_path):
    path = tmp_path / "study.yaml"
    original = TEXT.replace("\n", "\r\n").encode()
    path.write_bytes(original)
    set_simulation_keys(path, NEW)
    after = path.read_bytes()
    assert after.count(b"\r\n") == after.count(b"\n")  # every line still ends in CRLF
    assert b"  sub_windows: 24\r\n" in after  # the added key has the file's line ending
    before_lines = original.split(b"\r\n")
    after_lines = [line for line in after.split(b"\r\n") if line != b"  sub_windows: 24"]
    changed = [(a, b) for a, b in zip(before_lines, after_lines) if a != b]
    assert len(before_lines) == len(after_lines)
    assert changed == [(b"  t_end: 8.0   # s, the horizon", b"  t_end: 16.0   # s, the horizon")]


@pytest.mark.parametrize("spelling", ['  "t_end": 8.0   # s, the horizon', "  t_end : 8.0   # s, the horizon",
                                      "  't_end':    8.0"])
def test_a_key_spelled_otherwise_is_found_through_the_yaml_nodes(tmp_path, spelling):
    path = tmp_path / "study.yaml"
    path.write_text(TEXT.replace("  t_end: 8.0   # s, the horizon", spelling))
    set_simulation_keys(path, NEW)
    text = path.read_text()
    assert text.count("t_end") == 1, text  # replaced, not appended a second time
    assert _edited_tree(path)["simulation"] == {"t_end": 16.0, "dt": 1e-4, "burn_in": 2.0, "sub_windows": 24}


def test_the_dry_run_refuses_what_the_real_edit_would_break(tmp_path):
    # an alias of the edited value: replacing the anchored value would leave the alias dangling
    path = tmp_path / "study.yaml"
    text = TEXT.replace("t_end: 8.0", "t_end: &horizon 8.0").replace("burn_in: 2.0", "burn_in: *horizon")
    path.write_text(text)
    with pytest.raises(ConfigError, match="set them by hand"):
        set_simulation_keys(path, NEW, dry_run=True)
    assert path.read_text() == text


def test_extend_refuses_a_read_only_study_before_anything_runs(extend_project, capsys):
    text = Path(STUDY).read_text()
    Path(STUDY).chmod(0o444)
    assert main(["extend", "--study", STUDY, "--max-t-end", "16"]) == 2
    err = one_line_error(capsys)
    assert "is read-only" in err, err
    assert not Path("data").exists() and Path(STUDY).read_text() == text


def test_an_extended_quoted_key_still_loads_as_a_study(extend_project):
    path = Path(STUDY)
    text = path.read_text()
    assert "  t_end: " in text
    path.write_text(text.replace("  t_end: ", '  "t_end" : ', 1))
    before = load_study(STUDY).simulation.t_end
    set_simulation_keys(path, {"t_end": 2 * before, "sub_windows": 2 * load_study(STUDY).simulation.sub_windows})
    assert load_study(STUDY).simulation.t_end == 2 * before  # no duplicate key: the study loader accepts it


def test_extend_while_a_stage_of_the_same_study_runs_is_refused_and_edits_nothing(extend_project, capsys):
    """`dvc repro` (a stage holding the study's lock) and `bha extend` of one study at once: the
    extension's first round is refused by the lock, naming the stage, before the file is edited."""
    from pipeline.store import StudyStore

    text = Path(STUDY).read_text()
    store = StudyStore(load_study(STUDY), STUDY)
    with store.lock("bha simulate (dvc repro)", log=lambda *_: None):
        assert main(["extend", "--study", STUDY, "--max-t-end", "16", "--no-progress"]) == 2
        err = one_line_error(capsys)
        assert "bha simulate (dvc repro)" in err, err
    assert Path(STUDY).read_text() == text
