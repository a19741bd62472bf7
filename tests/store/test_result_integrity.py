"""One study's results never become another's, and no broken result is kept: whatever a worker
returns is checked on receipt against the results schema (the rows asked for, the columns and
dtypes, the ranges of valid members) and refused before anything is written; a part on disk that
breaks the schema, digest or not, is refused by analyze and recomputed by simulate; task keys
carry the design hash and the code fingerprint, so two studies on one dask scheduler keep their
own results."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.cli.commands import main
from pipeline.stages import simulate as simulate_stage
from pipeline.execution.worker import ChunkTask
from pipeline.stages.simulate import task_key
from pipeline.store import write_table
from pipeline.store.files import read_table
from tests.helpers import command, data_columns, one_line_error, read_results, run_stages, write_study

STUDY = "configs/study-tiny.yaml"


# ---- on receipt: a worker's output is checked before it is written ----------------------------
def _tamper(monkeypatch, edit):
    original = simulate_stage.compute_chunk

    def tampered(task):
        output = original(task)
        if task.first == 0:
            output.table = edit(output.table.copy())
        return output

    monkeypatch.setattr(simulate_stage, "compute_chunk", tampered)


def _set(column, value, where=0):
    def edit(table):
        table.loc[where, column] = value
        return table
    return edit


TAMPERED = {
    "another study's seeds": (_set("seed", np.uint64(12345)), "column seed differs from the design rows asked for"),
    "another parameter": (_set("operation.rpm", 51.0), "column operation.rpm differs"),
    "a missing column": (lambda t: t.drop(columns=["r_max"]), "lacks the column r_max"),
    "an extra column": (lambda t: t.assign(secret=1.0), "has columns no part has: secret"),
    "NaN in an ok member": (_set("r_max", np.nan), "non-finite r_max in a member whose status is ok"),
    "a fraction above 1": (_set("contact_time_fraction", 1.5), "contact_time_fraction outside [0, 1]"),
    "a negative count": (_set("impact_count", -3), "negative impact_count"),
    "a time past t_end": (_set("first_contact_time", 99.0), "first_contact_time outside [0, t_end = 3 s]"),
    "a float count": (lambda t: t.assign(impact_count=t["impact_count"].astype(float)), "impact_count is float64"),
    "a sub-window share above 1": (_set("sw03_contact_share", 2.0), "sw03_contact_share outside [0, 1]"),
    "retired before its contact": (_set("retired_time", 1e-6), "retired before its first contact after the burn-in"),
    "retired with an r_max": (lambda t: t.assign(retired_time=t["first_contact_time_after_burn_in"].fillna(1.0)).assign(
        first_contact_time_after_burn_in=t["first_contact_time_after_burn_in"].fillna(1.0)),
        "has a r_max for a member that retired at its onset"),
}


@pytest.mark.parametrize("label", list(TAMPERED))
def test_a_worker_output_that_breaks_the_schema_is_refused_before_it_is_written(project, monkeypatch, capsys, label):
    edit, rule = TAMPERED[label]
    run_stages(STUDY, "sample")
    _tamper(monkeypatch, edit)
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 2
    err = one_line_error(capsys)
    assert "realizations 0..15" in err and rule in err, err
    assert not list(Path("data/tiny/results").glob("part-0000000-*.parquet")), "nothing of it is written"


# ---- on read: a part rewritten with its digest is still refused --------------------------------
@pytest.mark.parametrize("label", ["another study's seeds", "a missing column", "NaN in an ok member",
                                   "a fraction above 1"])
def test_a_rewritten_part_is_refused_by_analyze_and_recomputed_by_simulate(tiny_copy, capsys, label):
    edit, rule = TAMPERED[label]
    reference = data_columns(read_results(STUDY))
    part = sorted(Path("data/tiny/results").glob("part-*.parquet"))[0]
    frame, meta = read_table(part, "results")
    write_table(edit(frame), part, {k: v for k, v in meta.items() if k not in ("digest", "format")})
    capsys.readouterr()
    assert main(["analyze", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert part.name in err and rule in err, err
    assert main(["simulate", "--study", STUDY, "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"removing data/tiny/results/{part.name}" in out and rule in out
    assert data_columns(read_results(STUDY)).equals(reference)


# ---- task keys ----------------------------------------------------------------------------------
def test_task_keys_name_the_design_the_code_and_the_kind_of_run():
    rows = pd.DataFrame({"realization": [0, 1]})
    fresh = ChunkTask(0, 1, rows, {}, {"t_end": 2.0})
    kept = ChunkTask(0, 1, rows, {}, {"t_end": 2.0}, keep_state=True)
    continued = ChunkTask(0, 1, rows, {}, {"t_end": 3.0}, resume={"simulation": {"t_end": 2.0}, "groups": []})
    keys = {task_key("aaaa-code", fresh), task_key("bbbb-code", fresh), task_key("aaaa-other", fresh),
            task_key("aaaa-code", kept), task_key("aaaa-code", continued)}
    assert len(keys) == 5
    assert task_key("aaaa-code", continued) == "chunk-aaaa-code-0-1-from2"


@pytest.mark.slow  # a dask scheduler and two workers, each a process of its own
def test_two_studies_on_one_scheduler_keep_their_own_results(tmp_path_factory):
    """Two tiny studies of the same shape and different seeds, simulated at the same time by two
    `bha simulate` processes against one dask scheduler: each holds its own design's seeds and
    the numbers a local run of it gives (before task keys named the design, the second got the
    first's results under the same keys)."""
    from tests.execution.test_cluster import Cluster

    def seeded(seed):
        def edit(tree):
            tree["seed"] = seed
            tree["execution"]["scheduler"] = None
        return edit

    projects = []
    for seed in (7, 8):
        root = tmp_path_factory.mktemp(f"seed{seed}")
        study = write_study(root, edit=seeded(seed))
        assert study == STUDY
        projects.append(root)
    cluster = Cluster(tmp_path_factory.mktemp("cluster"), projects[0])
    try:
        cluster.add_worker("worker-a")
        cluster.add_worker("worker-b")
        for root in projects:
            subprocess.run([*command("bha"), "sample", "--study", STUDY], cwd=root, check=True, capture_output=True)
        runs = [subprocess.Popen([*command("bha"), "simulate", "--study", STUDY, "--no-progress",
                                  "--scheduler", cluster.address, "--chunk-size", "8"], cwd=root,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for root in projects]
        outputs = [run.communicate(timeout=600)[0] for run in runs]
        assert [run.returncode for run in runs] == [0, 0], outputs
    finally:
        cluster.close()
    frames = []
    for root in projects:
        design = pd.read_parquet(root / "data" / "tiny" / "design.parquet")
        results = pd.concat([pd.read_parquet(p) for p in sorted((root / "data" / "tiny" / "results").glob("*.parquet"))])
        results = results.sort_values("realization").reset_index(drop=True)
        assert np.array_equal(results["seed"].to_numpy(), design["seed"].to_numpy()), "another study's results"
        frames.append(results)
    assert not np.array_equal(frames[0]["seed"].to_numpy(), frames[1]["seed"].to_numpy())
    assert not np.array_equal(frames[0]["r_max"].to_numpy(), frames[1]["r_max"].to_numpy())
    # and the numbers are each study's own: a synchronous local run of the second gives the same
    second = projects[1]
    shutil.rmtree(second / "data" / "tiny" / "results")
    subprocess.run([*command("bha"), "simulate", "--study", STUDY, "--no-progress", "--scheduler", "synchronous"],
                   cwd=second, check=True, capture_output=True)
    local = pd.concat([pd.read_parquet(p) for p in sorted((second / "data" / "tiny" / "results").glob("*.parquet"))])
    pd.testing.assert_frame_equal(local.sort_values("realization").reset_index(drop=True), frames[1])
