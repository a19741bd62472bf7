"""The store's rooms one by one, without running a stage: the paths and names (layout), the
design, the verified reads, the results' stored rows, the end states' window start and scan, the
rare-event files, the run log, the analysis files and metrics, the report, and the removal of a
file proven unusable. Each room is tried on a scratch project (``project``: the tiny study's
files, nothing run) or read-only on the finished tiny project; what a room refuses is refused by
name, and what it must leave alone (a file bha did not write) is left alone."""

from __future__ import annotations

import json
import os
import stat
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.model.params import load_params
from pipeline.model.solver import DEFAULT_BURN_IN, RunSettings, resolved_burn_in
from pipeline.report.figures import trajectory_annotations
from pipeline.store import StoreError, write_table
from pipeline.store.end_states import STATE_NAME
from pipeline.store.files import remove_unusable
from pipeline.store.rare_events import RARE_NAME
from pipeline.store.results import PART_NAME, TRAJECTORY_NAME, part_name, trajectory_name
from pipeline.study.load import load_study
from pipeline.study.sampling import build_design
from tests.helpers import edit_study, setting, store_of

STUDY = "configs/study-tiny.yaml"


# ---- the store and its layout ------------------------------------------------------------------
def test_every_room_shares_the_one_layout_and_names_its_own_files(project):
    store = store_of(STUDY)
    rooms = (store.design, store.results, store.end_states, store.rare_events, store.run_log, store.analysis,
             store.report)
    assert all(room.layout is store.layout for room in rooms)
    data = Path.cwd().resolve() / "data" / "tiny"
    assert store.layout.data_dir == data and store.layout.results_dir == data / "results"
    assert store.layout.report_path == Path.cwd().resolve() / "reports" / "tiny.html"
    assert part_name(0, 15) == "part-0000000-0000015.parquet" and PART_NAME.fullmatch(part_name(0, 15))
    assert trajectory_name(3, 4) == "trajectories-0000003-0000004.parquet"
    assert TRAJECTORY_NAME.fullmatch(trajectory_name(3, 4))
    assert store.end_states.path(16, 31) == data / "end_states" / "states-0000016-0000031.npz"
    assert STATE_NAME.fullmatch(store.end_states.path(16, 31).name)
    rare = store.rare_events.path("envelope/x/wob=20000/rpm=45", 2)
    assert rare.parent == data / "rare_events" and RARE_NAME.fullmatch(rare.name) and rare.name.endswith("-r02.parquet")
    assert store.layout.command("simulate") == "run `bha simulate --study configs/study-tiny.yaml`"


# ---- the design --------------------------------------------------------------------------------
def test_the_design_room_reads_back_what_it_wrote_and_names_a_changed_key(project):
    study = load_study(STUDY)
    base = load_params(study.bha_path)
    design = build_design(study, base)
    digest = store_of(STUDY).design.write(design, base.to_dict())
    read, meta = store_of(STUDY).design.read()
    assert np.array_equal(read["seed"], design["seed"]) and meta["design_hash"] == digest
    assert meta["study_hash"] == store_of(STUDY).design.study_hash()
    edit_study(STUDY, setting(("seed",), 99))
    with pytest.raises(StoreError, match=r"configs/study-tiny.yaml: changed since `bha sample` drew "
                                         r"data/tiny/design.parquet \(seed\)"):
        store_of(STUDY).design.read()


# ---- verified reads ----------------------------------------------------------------------------
def test_a_file_is_read_once_per_identity_and_again_when_it_changes(tmp_path, monkeypatch):
    import pipeline.store.verified as verified

    path = tmp_path / "table.parquet"
    write_table(pd.DataFrame({"x": [1.0, 2.0]}), path, {"kind": "mine"})
    reads = []
    real = verified.read_table
    monkeypatch.setattr(verified, "read_table", lambda *a, **k: reads.append(a[0]) or real(*a, **k))
    cache = verified.VerifiedReads()
    first, _ = cache.read(path, "mine")
    again, _ = cache.read(path, "mine")
    assert again is first and len(reads) == 1
    time.sleep(0.01)  # another modification time
    write_table(pd.DataFrame({"x": [3.0, 4.0]}), path, {"kind": "mine"})
    assert cache.read(path, "mine")[0]["x"].tolist() == [3.0, 4.0] and len(reads) == 2
    assert cache.identity(tmp_path / "gone.parquet", "mine") is None


# ---- the results' stored rows ------------------------------------------------------------------
def test_a_stored_row_is_the_row_the_results_hold(tiny_finished, monkeypatch):
    monkeypatch.chdir(tiny_finished)  # read only
    store = store_of(STUDY)
    design, meta = store.design.read()
    frame = store.results.read(design, meta["design_hash"]).frame
    row = store.results.stored_row(37)
    assert row["realization"] == 37 and row["r_max"] == frame.loc[frame.realization == 37, "r_max"].item()
    assert store.results.stored_row(len(design)) is None


def test_no_stored_row_before_simulate(project):
    assert store_of(STUDY).results.stored_row(0) is None


# ---- the end states ----------------------------------------------------------------------------
@pytest.mark.parametrize("t_end", [4.0, 7.0, 40.0, 41.0, 100.0])
@pytest.mark.parametrize("burn_in", ["auto", 2.0])
def test_one_burn_in_rule_for_the_kernel_the_end_states_and_the_figures(project, t_end, burn_in):
    """The window start the end states record, the kernel's window and a trajectory figure's
    burn-in marker come from one function; ``burn_in: auto`` is min(20 s, t_end / 2)."""
    edit_study(STUDY, lambda tree: tree["simulation"].update(t_end=t_end, burn_in=burn_in))
    study = load_study(STUDY)
    fixed = None if burn_in == "auto" else burn_in
    expected = min(DEFAULT_BURN_IN, t_end / 2) if fixed is None else fixed
    kernel = RunSettings(t_end=study.simulation.t_end, dt=1e-4, burn_in=study.simulation.window_start).burn_in_time
    figure = trajectory_annotations({"settings": {"t_end": t_end, "burn_in": fixed}})["burn_in"]
    assert store_of(STUDY).end_states.window_start() == kernel == figure == resolved_burn_in(t_end, fixed) == expected


def test_the_end_state_scan_knows_only_its_own_files(project):
    store = store_of(STUDY)
    design = pd.DataFrame({"realization": np.arange(4)})
    assert store.end_states.scan(design, "lineage", np.full(4, np.nan)) == ([], [])  # no folder yet
    folder = store.layout.end_states_dir
    folder.mkdir(parents=True)
    (folder / "notes.txt").write_text("mine")
    (folder / ".states-0000000-0000001.npz.tmp-1-2").write_bytes(b"half")
    (folder / "states-0000000-0000001.npz").write_bytes(b"not a zip")
    continuable, stale = store.end_states.scan(design, "lineage", np.full(4, np.nan))
    reasons = {path.name: reason for path, reason in stale}
    assert continuable == [] and "notes.txt" not in reasons
    assert reasons[".states-0000000-0000001.npz.tmp-1-2"] == "an interrupted write"
    assert "is not a readable end-state file" in reasons["states-0000000-0000001.npz"]


# ---- rare-event files --------------------------------------------------------------------------
def test_a_rare_event_file_is_read_back_only_for_what_it_was_computed_for(project):
    files = store_of(STUDY).rare_events
    levels = pd.DataFrame({"level": [0, 1], "threshold": [0.5, 0.1]})
    files.write("design-a", "ds-309", {"p0": 0.1}, levels, {"probability": 1e-3}, repeat=1)
    frame, meta = files.read("design-a", "ds-309", {"p0": 0.1}, 1)
    assert frame.equals(levels) and meta["summary"] == {"probability": 1e-3}
    assert files.read("design-a", "ds-309", {"p0": 0.2}, 1, refuse=False) is None
    with pytest.raises(StoreError, match="another scenario, other rare-event options or another repeat"):
        files.read("design-a", "ds-309", {"p0": 0.2}, 1)
    with pytest.raises(StoreError, match="was computed for design design-a"):
        files.read("design-b", "ds-309", {"p0": 0.1}, 1)
    assert files.read("design-a", "ds-309", {"p0": 0.1}, 0, refuse=False) is None  # never written


def test_stale_rare_event_files_are_removed_and_a_foreign_one_is_kept(project):
    files = store_of(STUDY).rare_events
    levels = pd.DataFrame({"level": [0]})
    for k in range(3):
        files.write("d", "ds-309", {}, levels, {}, repeat=k)
    foreign = files.path("other", 0)
    pd.DataFrame({"level": [0]}).to_parquet(foreign)  # named like bha's, not written by bha
    removed = files.remove_stale({files.path("ds-309", 0)})
    assert removed == sorted([files.path("ds-309", 1), files.path("ds-309", 2)])
    assert files.path("ds-309", 0).exists() and foreign.exists()


# ---- the run log -------------------------------------------------------------------------------
def test_the_run_log_gives_back_the_runs_of_a_design_with_sound_timings(project):
    log = store_of(STUDY).run_log
    assert log.problem() is None and log.runs("a") == []
    good = {"design_hash": "a", "wall_seconds": 1.5, "kernel_seconds": 3}
    for record in (good, {"design_hash": "b", "wall_seconds": 1.0}, {"design_hash": "a", "wall_seconds": -1.0},
                   {"design_hash": "a", "kernel_seconds": True}, {"design_hash": "a", "wall_seconds": float("nan")}):
        log.append(record)
    with open(store_of(STUDY).layout.run_log_path, "a") as handle:
        handle.write("{not json\n[1, 2]\n")
    assert log.runs("a") == [good]


@pytest.mark.parametrize("what, words", [("link", "is a link, not the run log bha writes"), ("folder", "is a folder")])
def test_a_run_log_that_is_not_a_file_is_refused_by_name(project, what, words):
    log = store_of(STUDY).run_log
    path = store_of(STUDY).layout.run_log_path
    path.parent.mkdir(parents=True)
    if what == "link":
        Path("notes.txt").write_text("keep me\n")
        os.symlink(Path("../../notes.txt"), path)
    else:
        path.mkdir()
    assert words in log.problem()
    with pytest.raises(StoreError, match="data/tiny/runs.jsonl: " + words):
        log.append({"design_hash": "a"})
    assert what == "folder" or Path("notes.txt").read_text() == "keep me\n"


# ---- the analysis files, metrics, plots and report ---------------------------------------------
def test_the_analysis_is_read_only_through_its_manifest(project):
    analysis = store_of(STUDY).analysis
    table = pd.DataFrame({"scenario": ["a", "b"], "p": [0.25, 0.5]})
    manifest = analysis.write({"mine": table}, {"design_hash": "d", "results_hash": "r"})
    assert manifest["options_hash"] == analysis.options_hash() and set(manifest["tables"]) == {"mine"}
    tables, read = analysis.read("d", "r")
    assert tables["mine"].equals(table) and read == manifest
    with pytest.raises(StoreError, match="data/tiny/analysis: is older than data/tiny/design.parquet"):
        analysis.read("other", "r")
    with pytest.raises(StoreError, match="data/tiny/analysis: is older than data/tiny/results"):
        analysis.read("d", "other")
    analysis.begin()
    with pytest.raises(StoreError, match="holds no complete analysis"):
        analysis.read("d", "r")


def test_a_new_analysis_removes_the_tables_it_no_longer_makes_and_keeps_the_users(project):
    analysis = store_of(STUDY).analysis
    table = pd.DataFrame({"p": [0.5]})
    analysis.write({"old": table, "kept": table}, {"design_hash": "d", "results_hash": "r"})
    folder = store_of(STUDY).layout.analysis_dir
    table.to_parquet(folder / "users.parquet")  # not written by bha
    analysis.write({"kept": table}, {"design_hash": "d", "results_hash": "r"})
    assert sorted(p.name for p in folder.glob("*.parquet")) == ["kept.parquet", "users.parquet"]


def test_metrics_and_plots_remove_only_the_plots_bha_no_longer_writes(project):
    store = store_of(STUDY)
    plots = store.layout.plots_dir
    plots.mkdir(parents=True)
    for name in ("sobol", "mine"):
        (plots / f"{name}.csv").write_text("x\n1\n")
    frame = pd.DataFrame({"n": [1, 2], "p": [0.5, 0.25]})
    store.analysis.write_metrics({"realizations": 104}, {"rates": frame}, frozenset({"rates", "sobol"}))
    assert sorted(p.name for p in plots.glob("*.csv")) == ["mine.csv", "rates.csv"]
    assert pd.read_csv(plots / "rates.csv").equals(frame)
    assert json.loads(store.layout.metrics_path.read_text()) == {"realizations": 104}


def test_the_report_is_written_whole_and_readable_by_all(project):
    store = store_of(STUDY)
    path = store.report.write("<html>report</html>")
    assert path == store.layout.report_path and path.read_text() == "<html>report</html>"
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert not [p for p in path.parent.iterdir() if p != path]  # no temporary left


# ---- removing a file proven unusable -----------------------------------------------------------
def test_only_a_plain_file_is_removed(tmp_path):
    plain = tmp_path / "part.parquet"
    plain.write_bytes(b"x")
    remove_unusable(plain)
    remove_unusable(plain)  # gone already: nothing to do
    assert not plain.exists()
    folder = tmp_path / "folder.parquet"
    folder.mkdir()
    link = tmp_path / "link.parquet"
    link.symlink_to(folder)
    for path, words in ((folder, "is a folder"), (link, "is a link")):
        with pytest.raises(StoreError, match=f"{words}.*, which bha does not remove"):
            remove_unusable(path)
    assert folder.is_dir() and link.is_symlink()

