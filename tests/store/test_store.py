"""The storage contract, tried as a hostile user would: every stage verifies what it reads,
nothing finished is lost to a flag, one writer per study, every file validated when read, failed
members counted per scenario. Every case works on the real tiny study: most on a private copy of
the finished one (``tiny_copy``), running only the stages the case is about; a refusal that comes
before any work on a scratch project where nothing ran (``project``)."""

import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.cli.commands import main
from pipeline.stages import analyze as analyze_stage
from pipeline.analysis.study_tables import failure_verdicts
from pipeline.stages.simulate import plan_ranges, run_simulate
from pipeline.store import StudyStore, write_table
from pipeline.store.results import ResultParts
from pipeline.study.load import load_study
from tests.helpers import (REPO, command, data_columns, edit_study, one_line_error, quiet, read_results,
                           run_stages, stamps, store_of)

STUDY = "configs/study-tiny.yaml"


# ---- 3. nothing finished is thrown away by a flag --------------------------------------------
@pytest.mark.parametrize("flag, value", [("--chunk-size", "-5"), ("--chunk-size", "0"), ("--chunk-size", "2.5"),
                                         ("--workers", "0"), ("--workers", "-1"), ("--chunk-size", "true")])
def test_counts_must_be_positive_integers_and_nothing_is_deleted(tiny_copy, capsys, flag, value):
    before = stamps("data/tiny/results")
    capsys.readouterr()
    assert main(["simulate", "--study", STUDY, flag, value]) == 2
    err = capsys.readouterr().err
    assert flag in err and "positive integer" in err
    assert stamps("data/tiny/results") == before


def test_a_new_chunk_size_reuses_every_finished_realization(tiny_copy):
    """Parts of chunk size 16 survive a rerun at chunk size 5 (same inode and mtime); only the
    realizations no part holds are computed, in chunks of at most 5, and the data columns equal
    an uninterrupted run's."""
    reference = data_columns(read_results(STUDY))
    parts = sorted(Path("data/tiny/results").glob("part-*.parquet"))
    for lost in (parts[1], parts[4]):  # two chunks of 16 lost (realizations 16-31 and 64-79)
        lost.unlink()
    kept = stamps("data/tiny/results")
    messages = []
    run = run_simulate(load_study(STUDY), STUDY, chunk_size=5, progress=False, log=messages.append)
    assert run["realizations_run"] == 32 and run["chunks_run"] == 8  # 2 x (5 + 5 + 5 + 1)
    after = stamps("data/tiny/results")
    assert all(after[name] == stamp for name, stamp in kept.items()), "a finished part was rewritten"
    assert not any("removing" in m for m in messages)
    assert data_columns(read_results(STUDY)).equals(reference)


def test_parts_of_other_simulation_code_are_recomputed_and_refused_by_analyze(tiny_copy, capsys, monkeypatch):
    """A kernel change under DVC's persisted outputs: the parts of the old code must not be
    reused (they were, before: a rerun said "held by N parts" and analyzed the old numbers)."""
    reference = data_columns(read_results(STUDY))
    import pipeline.stages.simulate as simulate_stage
    from pipeline.store import end_states, rare_events, results
    for room in (results, end_states, rare_events):  # every room that checks the code of what it holds
        monkeypatch.setattr(room, "code_fingerprint", lambda: "0123456789abcdef")
    monkeypatch.setattr(simulate_stage, "code_fingerprint", lambda: "0123456789abcdef")
    capsys.readouterr()
    assert main(["analyze", "--study", STUDY]) != 0
    assert "other simulation code" in capsys.readouterr().err
    messages = []
    run = run_simulate(load_study(STUDY), STUDY, progress=False, log=messages.append)
    assert run["realizations_run"] == len(reference)  # every realization recomputed
    assert any("other simulation code" in m for m in messages)
    assert data_columns(read_results(STUDY)).equals(reference)  # same code underneath: same bits
    assert main(["analyze", "--study", STUDY]) == 0


def test_plan_ranges_cuts_runs_of_consecutive_realizations():
    missing = np.array([0, 1, 2, 3, 4, 5, 6, 10, 11, 20])
    assert plan_ranges(missing, 3) == [(0, 2), (3, 5), (6, 6), (10, 11), (20, 20)]
    assert plan_ranges(np.array([], dtype=int), 4) == []
    with pytest.raises(ValueError):
        plan_ranges(missing, 0)


# ---- 2. the provenance chain ---------------------------------------------------------------
def test_analyze_removes_tables_the_study_no_longer_produces(tiny_copy):
    assert Path("data/tiny/analysis/sobol.parquet").exists()
    edit_study(STUDY, lambda tree: tree.pop("sensitivity"))
    run_stages(STUDY)
    assert not Path("data/tiny/analysis/sobol.parquet").exists()
    assert not Path("data/tiny/analysis/convergence_sobol.parquet").exists()
    html = Path("reports/tiny.html").read_text()
    assert "This study has no sensitivity design" in html and "Sobol indices as numbers" not in html


def test_report_refuses_an_analysis_of_another_design(tiny_copy, capsys):
    edit_study(STUDY, lambda tree: tree.update(seed=99))
    run_stages(STUDY, "sample", "simulate")
    capsys.readouterr()
    assert main(["report", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert "data/tiny/analysis" in err and "is older than data/tiny/design.parquet" in err
    assert "run `bha analyze --study configs/study-tiny.yaml`" in err


def test_report_refuses_incomplete_results(tiny_copy, capsys):
    report = Path("reports/tiny.html").stat().st_mtime_ns
    sorted(Path("data/tiny/results").glob("part-*.parquet"))[3].unlink()
    capsys.readouterr()
    assert main(["report", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert "data/tiny/results: holds 88 of the design's 104 realizations" in err
    assert "run `bha simulate --study configs/study-tiny.yaml`" in err
    assert Path("reports/tiny.html").stat().st_mtime_ns == report  # the old report is not replaced


def test_analysis_made_with_other_options_is_refused(tiny_copy, capsys):
    edit_study(STUDY, lambda tree: tree["analysis"].update(confidence=0.9))
    capsys.readouterr()
    assert main(["report", "--study", STUDY]) == 2
    assert "other analysis options than configs/study-tiny.yaml" in one_line_error(capsys)


def test_the_report_records_what_it_was_made_from(tiny_finished):
    manifest = json.loads((tiny_finished / "data/tiny/analysis/manifest.json").read_text())
    html = (tiny_finished / "reports/tiny.html").read_text()
    for key in ("design_hash", "results_hash"):
        assert f'<meta name="bha:{key}" content="{manifest[key]}">' in html
    assert f'<meta name="bha:analysis_digest" content="{manifest["digest"]}">' in html


@pytest.mark.parametrize("edit, changed", [
    (lambda tree: tree["sensitivity"]["parameters"].pop("collar.length"), "sensitivity"),
    (lambda tree: tree["simulation"].update(t_end=4.0), "simulation"),
    (lambda tree: tree["scenarios"]["cases"]["air-50rpm"]["set"].update({"operation.rpm": 51.0}), "scenarios"),
])
def test_a_study_changed_since_sample_is_refused_by_every_later_stage(tiny_copy, capsys, edit, changed):
    edit_study(STUDY, edit)
    before = stamps("data/tiny/results")
    for stage in ("simulate", "analyze", "report"):
        capsys.readouterr()
        assert main([stage, "--study", STUDY]) == 2, stage
        err = one_line_error(capsys)
        assert "configs/study-tiny.yaml: changed since `bha sample`" in err and changed in err, err
        assert "run `bha sample --study configs/study-tiny.yaml`" in err
    assert stamps("data/tiny/results") == before  # nothing was recomputed or removed


def test_a_changed_bha_file_makes_the_design_stale(project, capsys):
    run_stages(STUDY, "sample")
    Path("configs/bha.yaml").write_text(Path("configs/bha.yaml").read_text().replace("rpm: 45.0", "rpm: 46.0"))
    capsys.readouterr()
    assert main(["simulate", "--study", STUDY]) == 2
    assert "the BHA file configs/bha.yaml" in one_line_error(capsys)


# ---- 4. one writer per study -----------------------------------------------------------------
def slow_study():
    edit_study(STUDY, lambda tree: (tree["simulation"].update(t_end=40.0), tree["execution"].update(chunk_size=8)))


def start_simulate(*extra):
    argv = [*command("bha"), "simulate", "--study", STUDY, "--scheduler", "synchronous", "--no-progress", *extra]
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock = Path("data/tiny/.lock")
    deadline = time.time() + 120
    while time.time() < deadline and not (lock.exists() and lock.read_text().strip()):
        time.sleep(0.02)
    assert lock.exists(), "the first simulate never took the lock"
    return process


@pytest.mark.slow  # a second process simulates 40 s runs, holding the study's lock for seconds
def test_a_second_simulate_is_refused_while_one_runs(project, capsys):
    slow_study()
    run_stages(STUDY, "sample")
    first = start_simulate("--chunk-size", "8")
    try:
        capsys.readouterr()
        assert main(["simulate", "--study", STUDY, "--chunk-size", "16", "--scheduler", "synchronous"]) == 2
        err = one_line_error(capsys)
        assert "data/tiny: is in use by `bha simulate` (pid" in err and f"pid {first.pid} " in err
        assert main(["analyze", "--study", STUDY]) == 2  # no stage reads a study being written
        assert "is in use by `bha simulate`" in one_line_error(capsys)
    finally:
        out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    results = read_results(STUDY)
    assert len(results) == len(pd.read_parquet("data/tiny/design.parquet")) == results.realization.nunique()
    assert not Path("data/tiny/.lock").exists()  # released


@pytest.mark.slow  # SIGKILL of a simulating process, and the run resumed
def test_a_lock_left_by_a_dead_process_is_taken_over(project):
    slow_study()
    run_stages(STUDY, "sample")
    first = start_simulate()
    first.send_signal(signal.SIGKILL)
    first.wait()
    holder = json.loads(Path("data/tiny/.lock").read_text())
    assert holder["pid"] == first.pid and holder["command"] == "bha simulate"
    messages = []
    run_simulate(load_study(STUDY), STUDY, progress=False, log=messages.append)
    assert any("taking over the lock" in m and f"pid {first.pid} " in m for m in messages), messages
    assert len(read_results(STUDY)) == 104


def test_a_garbled_lock_file_is_taken_over(project):
    run_stages(STUDY, "sample")
    Path("data/tiny/.lock").write_bytes(b"\x00\xffnot json")
    messages = []
    run_simulate(load_study(STUDY), STUDY, progress=False, log=messages.append)
    assert any("taking over the lock" in m and "unknown process" in m for m in messages), messages


def test_an_interrupted_simulate_keeps_what_it_wrote_and_releases_the_lock(project, monkeypatch):
    """Ctrl-C in the middle of a run (raised while the client writes the third part)."""
    run_stages(STUDY, "sample")
    original, calls = ResultParts.write_part, []

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    with monkeypatch.context() as patch, pytest.raises(KeyboardInterrupt):
        patch.setattr(ResultParts, "write_part", interrupted)
        run_simulate(load_study(STUDY), STUDY, scheduler="synchronous", progress=False, log=quiet)
    assert not Path("data/tiny/.lock").exists()
    kept = stamps("data/tiny/results")
    assert len(kept) == 2
    run = run_simulate(load_study(STUDY), STUDY, progress=False, log=quiet)
    assert run["realizations_run"] == 104 - 32
    assert all(stamps("data/tiny/results")[name] == stamp for name, stamp in kept.items())
    runs = [json.loads(line) for line in Path("data/tiny/runs.jsonl").read_text().splitlines()]
    assert [r["finished"] for r in runs] == [False, True]


def test_an_interrupted_analyze_leaves_no_analysis_the_report_would_show(tiny_copy, capsys, monkeypatch):
    from pipeline.store import analysis_outputs as store_module

    calls = []

    def dies_after_two(frame, path, metadata, *args, **kwargs):
        calls.append(path)
        if len(calls) > 2:
            raise KeyboardInterrupt
        return write_table(frame, path, metadata, *args, **kwargs)

    with monkeypatch.context() as patch, pytest.raises(KeyboardInterrupt):
        patch.setattr(store_module, "write_table", dies_after_two)
        analyze_stage.run_analyze(load_study(STUDY), STUDY, log=quiet)
    assert len(calls) == 3
    capsys.readouterr()
    assert main(["report", "--study", STUDY]) == 2
    assert "holds no complete analysis" in one_line_error(capsys)


# ---- 5. every file validated when read -------------------------------------------------------
def test_a_truncated_trajectory_file_is_recomputed(tiny_copy):
    trajectories = sorted(Path("data/tiny/trajectories").glob("*.parquet"))[0]
    trajectories.write_bytes(trajectories.read_bytes()[:1000])
    messages = []
    run_simulate(load_study(STUDY), STUDY, progress=False, log=messages.append)
    assert any("part-0000000-0000015" in m and trajectories.name in m and "unreadable" in m for m in messages), messages
    run_stages(STUDY, "analyze", "report")


@pytest.mark.parametrize("victim, named, stage", [
    ("data/tiny/results/part-0000016-0000031.parquet", "data/tiny/results/part-0000016-0000031.parquet", "simulate"),
    ("data/tiny/design.parquet", "data/tiny/design.parquet", "sample"),
])
def test_a_truncated_input_is_named_by_analyze(tiny_copy, capsys, victim, named, stage):
    Path(victim).write_bytes(Path(victim).read_bytes()[:700])
    capsys.readouterr()
    assert main(["analyze", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert f"{named}: is unreadable" in err and f"run `bha {stage} --study" in err


def test_an_edited_part_is_caught_by_its_digest(tiny_copy):
    """A part whose numbers were changed and rewritten with its metadata intact."""
    path = sorted(Path("data/tiny/results").glob("part-*.parquet"))[2]
    table = pd.read_parquet(path)
    table.loc[0, "r_max"] = 1.0
    import pyarrow as pa
    import pyarrow.parquet as pq

    original = pq.read_schema(path).metadata
    pq.write_table(pa.Table.from_pandas(table, preserve_index=False).replace_schema_metadata(original), path)
    messages = []
    run_simulate(load_study(STUDY), STUDY, progress=False, log=messages.append)
    assert any(path.name in m and "content digest" in m for m in messages), messages
    assert read_results(STUDY).loc[32, "r_max"] != 1.0


def test_a_design_replaced_by_another_kind_of_file(tiny_copy, capsys):
    part = sorted(Path("data/tiny/results").glob("part-*.parquet"))[0]
    Path("data/tiny/design.parquet").write_bytes(part.read_bytes())
    capsys.readouterr()
    assert main(["simulate", "--study", STUDY]) == 2
    assert "is not a design file written by bha (it holds results)" in one_line_error(capsys)


def test_a_directory_in_the_way_of_a_part(project, capsys):
    run_stages(STUDY, "sample")
    Path("data/tiny/results/part-0000000-0000015.parquet").mkdir(parents=True)
    capsys.readouterr()
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 2
    err = one_line_error(capsys)
    assert "part-0000000-0000015.parquet: is a folder, not a regular file, which bha does not remove" in err, err
    assert "remove it" in err


@pytest.mark.parametrize("damage", ["garbage", "edited", "table missing"])
def test_a_damaged_analysis_is_refused_by_the_report(tiny_copy, capsys, damage):
    manifest = Path("data/tiny/analysis/manifest.json")
    if damage == "garbage":
        manifest.write_text("{not json")
    elif damage == "edited":
        document = json.loads(manifest.read_text())
        document["results_hash"] = "0" * 16
        manifest.write_text(json.dumps(document))
    else:
        Path("data/tiny/analysis/quantiles.parquet").unlink()
    capsys.readouterr()
    assert main(["report", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert "run `bha analyze --study configs/study-tiny.yaml`" in err


# ---- 6. failed members per scenario ------------------------------------------------------------
def failures_of(counts: dict) -> pd.DataFrame:
    from pipeline.analysis import failure_counts

    rows = []
    for scenario, (n, failed) in counts.items():
        rows += [{"scenario": scenario, "status": "penetration" if i < failed else "ok"} for i in range(n)]
    return failure_counts(pd.DataFrame(rows))


def test_max_failed_fraction_is_checked_per_scenario():
    """1 of 64 failed in one scenario is 1.56 %, above a 1 % limit, although the study as a
    whole (1 of 128) is at 0.78 %."""
    failures = failures_of({"A": (64, 1), "B": (64, 0)})
    assert failure_verdicts(failures, 0.01) == ["A: 1.6% (1 of 64)"]
    assert failure_verdicts(failures, 0.02) == []
    sobol = failures_of({"A": (64, 0), "sensitivity": (80, 1)})
    assert failure_verdicts(sobol, 0.01) == ["sensitivity: 1.2% (1 of 80)"]


def test_a_scenario_over_the_failure_limit_fails_the_study(project, capsys):
    """A bound of 1 nm fails every member that touches: air at 50 rpm touches, mud at 45 rpm
    does not; the message names the scenario over the limit."""
    edit_study(STUDY, lambda tree: (tree["simulation"].update(max_penetration=1e-9), tree.pop("sensitivity")))
    run_stages(STUDY, "sample", "simulate")
    capsys.readouterr()
    assert main(["analyze", "--study", STUDY]) == 1
    err = capsys.readouterr().err
    assert "air-50rpm" in err and "mud-45rpm" not in err
    table = pd.read_parquet("data/tiny/analysis/probabilities.parquet")
    contact = table[(table.scenario == "air-50rpm") & (table.event == "contact")].iloc[0]
    failed = int((read_results(STUDY).query("scenario == 'air-50rpm'").status == "penetration").sum())
    assert failed > 0 and contact.failures_counted == failed and contact.successes >= failed


# ---- 1. one package owns the data on disk (the import rules: tests/test_architecture.py) ----------
PIPELINE = REPO / "pipeline"


#: Modules that name the Parquet API only in text they write for people: docs/data.md shows how to
#: read a column's unit (the generator reads no file and imports no pyarrow, checked below).
DOCUMENTS_PARQUET = ("data_docs.py",)


def test_only_the_store_reads_or_writes_parquet():
    for path in PIPELINE.rglob("*.py"):
        if "store" in path.relative_to(PIPELINE).parts:
            continue
        text = path.read_text()
        if path.name in DOCUMENTS_PARQUET:
            code = [line for line in text.splitlines() if line.lstrip().startswith(("import ", "from "))]
            assert not any("pyarrow" in line or "pandas" in line for line in code), path
            continue
        for word in ("read_parquet", "to_parquet", "pyarrow.parquet", "write_table(", "read_table("):
            assert word not in text, f"{path.relative_to(PIPELINE.parent)} uses {word}"


def test_store_paths_are_inside_the_project(project):
    store = StudyStore(load_study(STUDY), STUDY)
    root = Path.cwd().resolve()
    layout = store.layout
    for path in (layout.design_path, layout.results_dir, layout.analysis_dir, layout.lock_path, layout.report_path):
        assert root in path.parents
    assert store_of(STUDY).layout.command("analyze") == "run `bha analyze --study configs/study-tiny.yaml`"


def test_a_store_reads_each_part_once_and_again_when_it_changes(tiny_copy, monkeypatch):
    """A store keeps the parts it verified (a sequential design scans the results more than
    once), by file identity: a part rewritten during the store's life, even with the same name
    and size, is read and verified again, so an edit is still caught."""
    import pipeline.store.verified as verified

    reads = []
    real, real_many = verified.read_table, verified.read_tables
    monkeypatch.setattr(verified, "read_table", lambda path, *a, **k: reads.append(Path(path).name) or real(path, *a, **k))
    monkeypatch.setattr(verified, "read_tables", lambda paths, *a, **k: reads.extend(Path(p).name for p in paths)
                        or real_many(paths, *a, **k))
    study = load_study(STUDY)
    store = StudyStore(study, STUDY)
    design, meta = store.design.read()
    first = store.results.read(design, meta["design_hash"])
    store.results.read(design, meta["design_hash"])
    parts = sorted(p.name for p in Path("data/tiny/results").glob("part-*.parquet"))
    assert sorted(n for n in reads if n.startswith("part-")) == parts  # twice asked, once read
    victim = Path("data/tiny/results") / parts[1]
    table = pd.read_parquet(victim)
    table.loc[0, "r_max"] = table.loc[0, "r_max"] * 1.5
    import pyarrow as pa
    import pyarrow.parquet as pq

    original = pq.read_schema(victim).metadata
    pq.write_table(pa.Table.from_pandas(table, preserve_index=False).replace_schema_metadata(original), victim)
    with pytest.raises(Exception, match="digest"):
        store.results.read(design, meta["design_hash"])
    assert len(first.frame) == len(design)


def _parts_read_alone(results_dir="data/tiny/results") -> pd.DataFrame:
    from pipeline.store.files import read_table

    frames = [read_table(path, "results")[0] for path in sorted(Path(results_dir).glob("part-*.parquet"))]
    return pd.concat(frames, ignore_index=True).sort_values("realization").reset_index(drop=True)


def test_parts_read_together_are_the_parts_read_alone(tiny_copy):
    """The store reads a study's parts as one set (read_tables: one frame, each
    file's digest checked on its own rows). The frame is the concatenation of the parts read
    one by one, dtype for dtype, with one contiguous Arrow buffer per string column (912 chunks
    made every row selection of the design review's analysis 3x slower). A part of another
    column order (a valid file of another schema) is read alone and joins the same frame."""
    from pipeline.store.files import read_table, read_tables

    reference = _parts_read_alone()
    store = store_of(STUDY)
    design, meta = store.design.read()
    frame = store.results.read(design, meta["design_hash"]).frame
    assert frame.equals(reference) and (frame.dtypes == reference.dtypes).all()
    for column in frame.columns:
        array = frame[column].array
        if hasattr(array, "_pa_array"):
            assert array._pa_array.num_chunks == 1, column
    paths = sorted(Path("data/tiny/results").glob("part-*.parquet"))
    tables, left_out = read_tables(paths, "results")
    assert left_out == [] and list(tables.paths) == paths
    for path in paths:
        alone, alone_meta = read_table(path, "results")
        assert tables.table(path).equals(alone) and tables.metadata[path] == alone_meta
    middle = paths[len(paths) // 2]
    alone, alone_meta = read_table(middle, "results")
    write_table(alone[alone.columns[::-1]], middle, {k: v for k, v in alone_meta.items() if k not in ("digest", "format")})
    tables, left_out = read_tables(paths, "results")
    assert left_out == [middle] and middle not in tables.spans
    frame = store_of(STUDY).results.read(design, meta["design_hash"]).frame
    assert frame.equals(reference), "a part of another column order is read alone, into the same frame"


@pytest.mark.parametrize("where", ["last", "middle"])
def test_a_part_that_breaks_the_schema_among_good_ones_is_the_one_named(tiny_copy, capsys, where):
    """The results schema is checked on all parts at once; when that check fails each part is
    judged alone, so the part named is the one that breaks it (not the first of the set)."""
    from pipeline.store.files import read_table

    paths = sorted(Path("data/tiny/results").glob("part-*.parquet"))
    victim = paths[-1] if where == "last" else paths[len(paths) // 2]
    frame, meta = read_table(victim, "results")
    frame.loc[1, "contact_time_fraction"] = 1.5
    write_table(frame, victim, {k: v for k, v in meta.items() if k not in ("digest", "format")})
    capsys.readouterr()
    assert main(["analyze", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert victim.name in err and "contact_time_fraction outside [0, 1]" in err, err
    assert all(p.name not in err for p in paths if p != victim)


def test_a_part_rewritten_after_its_set_was_checked_is_judged_alone(tiny_copy, monkeypatch):
    """The schema is checked on a set's rows; a part rewritten (valid digest, broken schema)
    between that check and its own judgment, in the same scan, must not pass on the set's
    verdict: the verdict is kept by file identity, not by path."""
    from pipeline.store.files import read_table

    store = store_of(STUDY)
    design, meta = store.design.read()
    victim = sorted(Path("data/tiny/results").glob("part-*.parquet"))[2]
    real = ResultParts._schema_kept

    def then_rewrite(self, *args):
        kept = real(self, *args)
        assert kept, "the set's rows keep the schema"
        frame, part_meta = read_table(victim, "results")
        frame.loc[0, "contact_time_fraction"] = 1.5
        time.sleep(0.01)  # another modification time
        write_table(frame, victim, {k: v for k, v in part_meta.items() if k not in ("digest", "format")})
        return kept

    monkeypatch.setattr(ResultParts, "_schema_kept", then_rewrite)
    scan = store.results.scan(design, meta["design_hash"])
    rejected = {path.name: reason for path, reason in scan.rejected}
    assert list(rejected) == [victim.name] and "contact_time_fraction outside [0, 1]" in rejected[victim.name]


def test_joined_frames_equal_pd_concat_with_every_column_in_one_buffer():
    """simulate's sequential rounds join the results so far with each round's parts
    (store.files.joined): the values and dtypes of pd.concat, each column one Arrow chunk (a
    row selection on 900 chunks per string column made the plan 4x slower), and a first frame
    with no rows and no dtype yet (nothing held) joins too."""
    from pipeline.store.files import joined

    parts = [pd.DataFrame({"realization": np.arange(k * 3, k * 3 + 3, dtype=np.int64),
                           "status": pd.Categorical(["ok", "penetration", "ok"], categories=["ok", "penetration"]),
                           "scenario": pd.array([f"s{k}", "b", None], dtype="string[pyarrow]"),
                           "r_max": [0.1 * k, np.nan, -0.0]}) for k in range(4)]
    together = joined(parts)
    expected = pd.concat(parts, ignore_index=True)
    pd.testing.assert_frame_equal(together, expected, check_exact=True)
    assert np.signbit(together["r_max"].iloc[2])  # -0.0 stays -0.0
    chunks = together["scenario"].array._pa_array.num_chunks
    assert chunks == 1 and expected["scenario"].array._pa_array.num_chunks == 4
    nothing_yet = pd.DataFrame(columns=["realization"])
    first_round = joined([nothing_yet, *parts])
    assert first_round["realization"].tolist() == list(range(12))
