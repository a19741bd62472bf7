"""dvc.yaml names its studies once, in the top-level ``vars``: every stage runs each of them, each
by its own ``name:`` (its data go to data/<name>/, so a key that differs from the name makes DVC
look for outputs that never appear), and the analyze stage declares each study's metrics file (so
``dvc exp show`` and ``dvc metrics diff`` cover it)."""

import yaml

from pipeline.cli.dvc_deps import dvc_stages
from tests.helpers import REPO


def test_every_stage_runs_each_study_of_the_one_list_under_its_own_name():
    pipeline = yaml.safe_load((REPO / "dvc.yaml").read_text())
    (variables,) = pipeline["vars"]
    studies = variables["studies"]
    assert set(pipeline["stages"]) == {"sample", "simulate", "analyze", "report"}
    for name, stage in pipeline["stages"].items():
        assert stage["foreach"] == "${studies}", f"the {name} stage does not run the one study list"
    for key, item in studies.items():
        study = yaml.safe_load((REPO / item["study"]).read_text())
        assert study["name"] == key, f"{item['study']}: name {study['name']!r} is not its stage key {key!r}"
        assert (REPO / item["bha"]).exists(), item["bha"]
    resolved = dvc_stages(REPO / "dvc.yaml")
    assert set(resolved) == {f"{stage}@{key}" for stage in pipeline["stages"] for key in studies}
    for key in studies:
        metrics = [next(iter(m)) for m in resolved[f"analyze@{key}"]["metrics"]]
        assert metrics == [f"data/{key}/metrics.json"], metrics


def test_a_malformed_study_list_names_no_stage_and_never_crashes(tmp_path):
    # what bha reads of a dvc.yaml a user broke: DVC refuses the file itself, and bha's check of
    # the BHA deps must neither crash on it nor invent stages
    cases = {
        "undefined variable": "vars:\n  - other: {a: 1}\nstages:\n  s:\n    foreach: ${studies}\n    do: {cmd: x}\n",
        "vars not a list": "vars: 5\nstages:\n  s:\n    foreach: ${studies}\n    do: {cmd: x}\n",
        "a path below a leaf": "vars:\n  - studies: 3\nstages:\n  s:\n    foreach: ${studies.quick}\n    do: {cmd: x}\n",
        "top level a list": "- stages\n",
        "stages a list": "stages: [a, b]\n",
        "not UTF-8": b"stages:\n  s: {cmd: \xff}\n",
    }
    for what, text in cases.items():
        path = tmp_path / "dvc.yaml"
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        assert dvc_stages(path) == {}, what
    # and the same file with the variable defined names the stage of each study (the check can pass)
    path.write_text("vars:\n  - studies: {q: {study: q.yaml}}\nstages:\n  s:\n    foreach: ${studies}\n"
                    "    do:\n      cmd: bha s --study ${item.study}\n")
    assert dvc_stages(path) == {"s@q": {"cmd": "bha s --study q.yaml"}}
