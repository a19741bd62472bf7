"""dvc.yaml's stage lists name every study by its own ``name:`` (its data go to data/<name>/, so a
key that differs from the name makes DVC look for outputs that never appear), the four stage lists
are the same, and every study's metrics file is declared (so ``dvc exp show`` and ``dvc metrics
diff`` cover it)."""

import yaml

from tests.helpers import REPO


def test_every_stage_key_is_its_studys_name_and_every_study_is_declared():
    pipeline = yaml.safe_load((REPO / "dvc.yaml").read_text())
    lists = {name: stage["foreach"] for name, stage in pipeline["stages"].items()}
    assert set(lists) == {"sample", "simulate", "analyze", "report"}
    first = lists["sample"]
    for name, items in lists.items():
        assert items == first, f"the {name} stage's foreach differs from sample's"
    for key, item in first.items():
        study = yaml.safe_load((REPO / item["study"]).read_text())
        assert study["name"] == key, f"{item['study']}: name {study['name']!r} is not its stage key {key!r}"
        assert (REPO / item["bha"]).exists(), item["bha"]
        assert f"data/{key}/metrics.json" in pipeline["metrics"], f"data/{key}/metrics.json is not under metrics:"
