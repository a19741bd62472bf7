"""``bha extend``: the horizon doubled until every rate is stationary. The next horizon
keeps the sub-window length and respects --max-t-end and the kernel's sub-window limit; the study
file is edited in place with its comments; each round continues every member from its end state;
the rule stops at once when the rates are stationary, and says so when --max-t-end is too short;
an interrupted round resumes; bad input is refused before anything runs. The rounds start from a
private copy of the tiny study finished at 4 s once per session (``finished_at_4s``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest
import yaml

from pipeline.cli.commands import main
from pipeline.cli.extend import next_horizon, not_stationary, set_simulation_keys
from pipeline.model.config_input import ConfigError
from pipeline.model.solver import MAX_SUB_WINDOWS
from pipeline.store.results import ResultParts
from tests.conftest import build_once
from tests.cli.projects import write_extend_study
from tests.helpers import REPO, copy_project, edit_study, one_line_error, run_stages

STUDY = "configs/study-tiny.yaml"


# ---- the next horizon ----------------------------------------------------------------------
@pytest.mark.parametrize("t_end, sub_windows, most, expected", [
    (4.0, 6, 32.0, (8.0, 12)),  # doubled
    (16.0, 24, 32.0, (32.0, 48)),  # doubled, exactly at the limit
    (32.0, 48, 32.0, None),  # at the limit: nothing fits
    (4.0, 8, 7.0, (7.0, 14)),  # as many 0.5 s sub-windows as fit under 7 s (fewer than twice 8)
    (4.0, 6, 4.5, None),  # not one more 2/3 s sub-window fits
    (4.0, 6, 7.0, (6.0, 9)),  # 10 of 2/3 s would end at 6.666... s, whose tenth is not 4/6 to the bit
    (60.0, 60, 1000.0, (99.0, MAX_SUB_WINDOWS)),  # the kernel's most sub-windows
    (120.0, 12, 240.0, (240.0, 24)),  # the design review's horizon doubled
])
def test_the_next_horizon_keeps_the_sub_window_length(t_end, sub_windows, most, expected):
    got = next_horizon(t_end, sub_windows, most)
    assert got == expected
    if got is not None:
        assert got[0] / got[1] == t_end / sub_windows  # to the bit: the end states continue only so


# ---- the in-place edit -----------------------------------------------------------------------
TEXT = """# a study
name: demo
simulation:
  t_end: 8.0   # s, the horizon
  dt: 1.0e-4
  # a comment inside the block
  burn_in: 2.0
execution:
  chunk_size: 16
"""


def test_the_edit_keeps_every_other_line_and_comment(tmp_path):
    path = tmp_path / "study.yaml"
    path.write_text(TEXT)
    set_simulation_keys(path, {"t_end": 16.0, "sub_windows": 24})
    text = path.read_text()
    assert "  t_end: 16.0   # s, the horizon\n" in text and "  sub_windows: 24\n" in text
    assert text.replace("  t_end: 16.0   # s, the horizon\n", "  t_end: 8.0   # s, the horizon\n").replace(
        "  sub_windows: 24\n", "") == TEXT
    tree = yaml.safe_load(text)
    assert tree["simulation"] == {"t_end": 16.0, "dt": 1e-4, "burn_in": 2.0, "sub_windows": 24}
    assert tree["execution"] == {"chunk_size": 16}
    set_simulation_keys(path, {"sub_windows": 48})  # a key that is there now: replaced, not added twice
    assert path.read_text().count("sub_windows") == 1 and yaml.safe_load(path.read_text())["simulation"]["sub_windows"] == 48
    assert [p.name for p in tmp_path.iterdir()] == ["study.yaml"], "no temporary file is left behind"


@pytest.mark.parametrize("text, message", [
    ("name: demo\nsimulation: {t_end: 8.0, dt: 1.0e-4}\n", "block 'simulation:'"),
    ("name: demo\nsimulation:\n", "no keys to edit"),
    ("name: demo\nexecution:\n  chunk_size: 4\n", "block 'simulation:'"),
    ("name: demo\nsimulation:\n  t_end: &h 8.0\n  burn_in: *h\n", "set them by hand"),  # an anchor: refused
    # a merge: the merged t_end would stay beside the one written
    ("name: demo\nbase: &b {t_end: 8.0}\nsimulation:\n  <<: *b\n  dt: 1.0e-4\n", "merges another mapping"),
])
def test_a_file_the_edit_cannot_handle_is_refused_and_left_alone(tmp_path, text, message):
    path = tmp_path / "study.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        set_simulation_keys(path, {"t_end": 16.0, "sub_windows": 24})
    assert path.read_text() == text


def test_not_stationary_reads_only_the_notes_a_longer_horizon_helps():
    rates = pd.DataFrame({"scenario": ["a", "a", "b"], "event": ["contact", "impact", "contact"],
                          "note": ["not stationary by t_end: the hazard still changes", "",
                                   "fewer than two members ok: no spread"]})
    assert not_stationary(rates) == ("a: contact",)


# ---- for real, on the tiny study -----------------------------------------------------------


@pytest.fixture(scope="session")
def finished_at_4s(tmp_path_factory) -> Path:
    """The extend study sampled, simulated and analyzed at 4 s, once per session (read-only)."""
    def build(folder: Path) -> None:
        write_extend_study(folder)
        run_stages(STUDY, "sample", "simulate", "analyze")

    return build_once(tmp_path_factory, "extend-tiny-4s", build)[0]


@pytest.fixture
def extend_copy(finished_at_4s, tmp_path, monkeypatch):
    """A private copy of the study finished at 4 s, as the current directory."""
    copy_project(finished_at_4s, tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _results() -> pd.DataFrame:
    frames = [pd.read_parquet(p) for p in sorted(Path("data/tiny/results").glob("part-*.parquet"))]
    return pd.concat(frames, ignore_index=True).sort_values("realization").reset_index(drop=True)


def test_extend_doubles_until_the_limit_continuing_every_member(extend_copy, capsys):
    """4 s -> 8 s -> 16 s under --max-t-end 16: every round after the first continues all 104
    members from their end states, the file ends at 16 s with 24 sub-windows and its comments,
    and the exit status says whether the rates became stationary, as the rates table does."""
    before = Path(STUDY).read_text()
    code = main(["extend", "--study", STUDY, "--max-t-end", "16", "--no-progress"])
    captured = capsys.readouterr()
    tree = yaml.safe_load(Path(STUDY).read_text())
    assert (tree["simulation"]["t_end"], tree["simulation"]["sub_windows"]) == (16.0, 24)
    after = Path(STUDY).read_text()
    assert after.splitlines()[:2] == before.splitlines()[:2]  # the header comments stay
    assert "104 realizations continue from their end states at 4 s to 8 s" in captured.out
    assert "104 realizations continue from their end states at 8 s to 16 s" in captured.out
    assert "raising simulation.t_end to 8 s and sub_windows to 12" in captured.out
    rates = pd.read_parquet("data/tiny/analysis/rates.parquet")
    assert (rates["t_end_s"] == 16.0).all()
    stuck = not_stationary(rates)
    if stuck:
        assert code == 1 and "not stationary by 16 s after 4 s -> 8 s -> 16 s" in captured.err
    else:
        assert code == 0 and "stationary after 4 s -> 8 s" in captured.out
    assert len(_results()) == 104 and (_results()["status"] == "ok").all()


def test_a_limit_between_sub_windows_stops_at_a_horizon_that_continues(extend_copy, capsys):
    """--max-t-end 7 s with 2/3 s sub-windows: the last round runs to 6 s in 9 (not to 6.666667 s,
    whose sub-windows differ in the last bit and discarded every end state), continuing them all."""
    main(["extend", "--study", STUDY, "--max-t-end", "7", "--no-progress"])
    out = capsys.readouterr().out
    assert "raising simulation.t_end to 6 s and sub_windows to 9" in out, out
    assert "104 realizations continue from their end states at 4 s to 6 s" in out, out
    assert "removing data/tiny/end_states" not in out, out


def test_extend_stops_at_once_and_leaves_the_file_alone_where_the_rates_are_stationary(extend_project, capsys):
    """Where the first round finds nothing that a longer run would help, the file is untouched:
    the mud case alone (no contact at 45 rpm in mud, so nothing that still changes). The study
    is run from nothing: extend's first round samples and simulates it."""
    edit_study(STUDY, lambda tree: tree["scenarios"]["cases"].pop("air-50rpm"))
    text = Path(STUDY).read_text()
    capsys.readouterr()
    assert main(["extend", "--study", STUDY, "--max-t-end", "64", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "every rate is stationary by t_end = 4 s" in out and "stationary after 4 s;" in out
    assert Path(STUDY).read_text() == text
    rates = pd.read_parquet("data/tiny/analysis/rates.parquet")
    assert len(rates) == 3 and not not_stationary(rates)


def test_an_interrupted_round_resumes_to_the_same_results(extend_copy, capsys, monkeypatch):
    """Interrupted in its second round (after one part of the continuation), a rerun of the same
    command ends where an uninterrupted one does: the file already names the longer horizon, the
    parts written are kept, and the rest continue from their end states."""
    original = ResultParts.write_part
    written = []

    def interrupted(self, *args, **kwargs):
        if self.study.simulation.t_end == 8.0 and len(written) == 1:
            raise KeyboardInterrupt
        if self.study.simulation.t_end == 8.0:
            written.append(args[1])
        return original(self, *args, **kwargs)

    monkeypatch.setattr(ResultParts, "write_part", interrupted)
    assert main(["extend", "--study", STUDY, "--max-t-end", "8", "--no-progress"]) == 130  # EXIT_INTERRUPTED
    assert len(written) == 1
    monkeypatch.setattr(ResultParts, "write_part", original)
    assert yaml.safe_load(Path(STUDY).read_text())["simulation"]["t_end"] == 8.0
    capsys.readouterr()
    main(["extend", "--study", STUDY, "--max-t-end", "8", "--no-progress"])
    out = capsys.readouterr().out
    assert "continue from their end states at 4 s to 8 s" in out
    resumed = _results()
    # the same study run to 8 s from the start
    shutil.rmtree("data")
    edit_study(STUDY, lambda tree: tree["execution"].update(keep_end_states=False))
    run_stages(STUDY, "sample", "simulate")
    pd.testing.assert_frame_equal(resumed, _results(), check_exact=True)


@pytest.mark.parametrize("argv, key, rule", [
    (["--max-t-end", "2"], "--max-t-end", "below the study's simulation.t_end = 4 s"),
    (["--max-t-end", "0"], "--max-t-end", ""),
    (["--max-t-end", "nan"], "--max-t-end", ""),
    (["--max-t-end", "ten"], "--max-t-end", ""),
    ([], "--max-t-end", "required"),
])
def test_bad_input_is_refused_before_anything_runs(extend_project, capsys, argv, key, rule):
    text = Path(STUDY).read_text()
    assert main(["extend", "--study", STUDY, *argv]) == 2
    err = one_line_error(capsys)
    assert key in err and rule in err, err
    assert not Path("data").exists() and Path(STUDY).read_text() == text


def test_a_flow_style_simulation_is_refused_before_anything_runs(extend_project, capsys):
    tree = yaml.safe_load(Path(STUDY).read_text())
    rest = {key: value for key, value in tree.items() if key != "simulation"}
    flow = yaml.safe_dump({"simulation": tree["simulation"]}, default_flow_style=True).strip()[1:-1]
    text = yaml.safe_dump(rest, sort_keys=False) + flow + "\n"  # simulation: {t_end: 4.0, ...}
    Path(STUDY).write_text(text)
    assert yaml.safe_load(text)["simulation"] == tree["simulation"]
    assert main(["extend", "--study", STUDY, "--max-t-end", "16"]) == 2
    assert "block 'simulation:'" in one_line_error(capsys)
    assert not Path("data").exists() and Path(STUDY).read_text() == text


def test_a_second_extend_of_the_same_study_is_refused_while_one_runs(extend_project, capsys):
    """Two `bha extend` at once would both edit the file between rounds: the second is refused,
    naming the first, and changes nothing."""
    from pipeline.cli.extend import EXTEND_LOCK
    from pipeline.store.lock import study_lock

    text = Path(STUDY).read_text()
    data = Path("data/tiny")
    with study_lock(data, data / EXTEND_LOCK, "bha extend (the first)", log=lambda *_: None):
        assert main(["extend", "--study", STUDY, "--max-t-end", "16", "--no-progress"]) == 2
        err = one_line_error(capsys)
        assert "in use by `bha extend (the first)`" in err, err
    assert Path(STUDY).read_text() == text and not Path("data/tiny/design.parquet").exists()


@pytest.mark.slow
def test_the_rates_guides_example_runs_as_written(tmp_path, monkeypatch, capsys):
    """docs/guide/rates.md's `bha extend` line, read from the page, on a copy of the quick study:
    every full-run rate is stationary by its t_end, so it stops after one round, exit 0, the file
    byte for byte as it was (the guide says so)."""
    import re
    import shlex

    page = (REPO / "docs" / "guide" / "rates.md").read_text(encoding="utf-8")
    (line,) = re.findall(r"`(bha extend --study configs/study-quick\.yaml[^`]*)`", page)
    (tmp_path / "configs").mkdir()
    for name in ("bha.yaml", "study-quick.yaml"):
        shutil.copy(REPO / "configs" / name, tmp_path / "configs" / name)
    before = (tmp_path / "configs" / "study-quick.yaml").read_bytes()
    monkeypatch.chdir(tmp_path)
    assert main(shlex.split(line)[1:]) == 0
    assert "every rate is stationary by t_end = 200 s" in capsys.readouterr().out
    assert (tmp_path / "configs" / "study-quick.yaml").read_bytes() == before
