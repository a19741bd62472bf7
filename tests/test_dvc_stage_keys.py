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
