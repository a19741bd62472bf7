"""The decision tables (pipeline.analysis.verdicts) and the nested form of BHA overrides that
``dvc exp run -S`` reaches (pipeline.study.schema.dotted_overrides)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from pipeline.analysis.verdicts import designs_table, verdict_table, worst_members
from pipeline.model.params import ConfigError, load_params
from pipeline.store import StudyStore
from pipeline.study.load import load_study
from tests.helpers import REPO



def test_the_designs_are_the_bha_file_with_each_candidates_overrides_and_each_medium():
    """Read against the files themselves: the baseline is configs/bha.yaml, a candidate differs only
    where its set: says, and mud is the paper's 1500 kg/m^3 with friction 0.1 (section 3.1.2)."""
    study = load_study(REPO / "configs" / "design-review.yaml")
    designs = designs_table(study, load_params(study.bha_path))
    raw = yaml.safe_load((REPO / "configs" / "bha.yaml").read_text())
    assert sorted(designs["medium"].unique()) == ["air", "mud"]
    assert len(designs) == 2 * len(study.candidates.designs)
    base = designs[(designs.candidate == "paper-bha") & (designs.medium == "air")].iloc[0]
    assert base["role"] == "baseline"
    for section, values in raw.items():
        for key, value in values.items():
            assert base[f"{section}.{key}"] == value, f"{section}.{key}"
    span = designs[(designs.candidate == "span-19") & (designs.medium == "air")].iloc[0]
    keys = [c for c in designs.columns if "." in c]
    assert [k for k in keys if span[k] != base[k]] == ["collar.length"] and span["collar.length"] == 19.0
    mud = designs[(designs.candidate == "paper-bha") & (designs.medium == "mud")].iloc[0]
    assert mud["fluid.density"] == 1500.0 and mud["contact.friction_coefficient"] == 0.1


def _rates(rows):
    columns = ["scenario", "candidate", "case", "rpm", "weight_on_bit", "medium", "event", "members", "events",
               "rate_per_hour", "ci_low", "ci_high", "exposure", "p_exposure", "p_exposure_low", "p_exposure_high",
               "note"]
    return pd.DataFrame([dict(zip(columns, r)) for r in rows])


def test_the_verdict_copies_rates_and_ratios_and_leaves_out_the_envelope():
    nan = float("nan")
    rates = _rates([
        ("b/op", "b", "op", 45.0, 2e4, "air", "contact", 100, 40, 8.0, 6.0, 10.0, 1.0, 0.99, 0.98, 1.0, ""),
        ("c/op", "c", "op", 45.0, 2e4, "air", "contact", 100, 4, 0.8, 0.3, 1.6, 1.0, 0.55, 0.3, 0.8, ""),
        ("d/op", "d", "op", 45.0, 2e4, "air", "contact", 100, 9, nan, nan, nan, 1.0, nan, nan, nan, "not stationary"),
        ("envelope/x", "b", "envelope", 40.0, 2e4, "air", "contact", 64, 0, 0.0, 0.0, 3.0, 1.0, 0.0, 0.0, 0.9, ""),
    ])
    comparison = pd.DataFrame([
        {"candidate": "c", "baseline": "b", "case": "op", "event": "contact", "ratio": 0.1, "ci_low": 0.04,
         "ci_high": 0.25, "verdict": "safer", "note": ""},
        {"candidate": "d", "baseline": "b", "case": "op", "event": "contact", "ratio": nan, "ci_low": nan,
         "ci_high": nan, "verdict": "unknown", "note": "a rate is not stationary by t_end"}])
    table = verdict_table(rates, comparison, "b")
    assert list(table["candidate"]) == ["b", "c", "d"]  # the envelope's lattice point is not a case
    assert list(table["verdict"]) == ["baseline", "safer", "unknown"]
    c = table[table.candidate == "c"].iloc[0]
    assert (c.rate_per_hour, c.rate_low, c.rate_high, c.ratio, c.ratio_low, c.ratio_high) == (0.8, 0.3, 1.6, 0.1, 0.04, 0.25)
    assert table[table.candidate == "d"].iloc[0].note == "a rate is not stationary by t_end"


def test_the_worst_member_is_the_largest_ok_member_of_its_design():
    results = pd.DataFrame({
        "realization": [0, 1, 2, 3, 4, 5], "kind": ["scenario"] * 5 + ["envelope"],
        "scenario": ["a/x", "a/x", "a/y", "b/x", "b/x", "a/x"], "candidate": ["a", "a", "a", "b", "b", "a"],
        "replicate": [0, 1, 0, 0, 1, 0], "seed": np.array([2**64 - 1, 5, 6, 7, 8, 9], dtype=np.uint64),
        "status": ["ok", "failed", "ok", "ok", "ok", "ok"],
        "peak_contact_force_after_burn_in": [3.0, 99.0, 4.0, 0.0, 0.0, 500.0],
        "contact_time_fraction_after_burn_in": [0.2, 0.9, 0.1, 0.0, 0.0, 1.0]})
    worst = worst_members(results, "configs/x.yaml")
    # the failed member (1) and the envelope point (5) are not candidates; design b never touched
    assert list(zip(worst.candidate, worst.criterion, worst.realization)) == [
        ("a", "peak_contact_force_after_burn_in", 2), ("a", "contact_time_fraction_after_burn_in", 0)]
    assert worst.command.iloc[0] == "bha trajectory --study configs/x.yaml --realization 2"
    assert worst.seed.dtype == np.uint64


def _project_with(root: Path, edit, name: str = "study-tiny-review.yaml") -> Path:
    (root / "configs").mkdir(parents=True, exist_ok=True)
    shutil.copy(REPO / "configs" / "bha.yaml", root / "configs" / "bha.yaml")
    config = yaml.safe_load((REPO / "tests" / "data" / "study-tiny-review.yaml").read_text())
    edit(config)
    path = root / "configs" / name
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def test_nested_overrides_are_the_same_study_as_dotted_ones(tmp_path, monkeypatch):
    """``set: {stabilizer: {diameter: 0.31}}`` (what ``dvc exp run -S ...set.stabilizer.diameter=`` writes)
    is the study ``set: {stabilizer.diameter: 0.31}`` is: the same overrides and the same study hash,
    so no realization is recomputed when a file changes form."""
    monkeypatch.chdir(tmp_path)
    def dot(config):
        config["candidates"]["designs"]["stabilizer-310"] = {"set": {"stabilizer.diameter": 0.310}}
        config["scenarios"]["cases"]["fast"]["set"] = {"operation.rpm": 55.0}
    dotted_path = _project_with(tmp_path, dot)

    def nest(config):
        config["candidates"]["designs"]["stabilizer-310"] = {"set": {"stabilizer": {"diameter": 0.310}}}
        config["scenarios"]["cases"]["fast"]["set"] = {"operation": {"rpm": 55.0}}
    nested_path = _project_with(tmp_path, nest, "nested.yaml")
    assert "stabilizer.diameter" not in nested_path.read_text()
    dotted, nested = load_study(dotted_path), load_study(nested_path)
    assert nested.candidate_overrides() == dotted.candidate_overrides() == {
        "paper-bha": {}, "stabilizer-310": {"stabilizer.diameter": 0.310}}
    assert nested.scenarios.cases["fast"].set == {"operation.rpm": 55.0}
    assert StudyStore(nested, nested_path).design.study_hash() == StudyStore(dotted, dotted_path).design.study_hash()


@pytest.mark.parametrize("overrides, needle", [
    ({"stabilizer": {"diameter": 0.31}, "stabilizer.diameter": 0.31}, "given twice"),
    ({"stabilizer": {"diamter": 0.31}}, "stabilizer.diamter"),
    ({"stabilizer": {"diameter": "wide"}}, "stabilizer.diameter"),
])
def test_a_bad_nested_override_is_refused_by_its_dotted_name(tmp_path, monkeypatch, overrides, needle):
    monkeypatch.chdir(tmp_path)

    def edit(config):
        config["candidates"]["designs"]["stabilizer-310"] = {"set": overrides}
    path = _project_with(tmp_path, edit)
    with pytest.raises(ConfigError) as error:
        load_study(path)
    assert needle in str(error.value)


def test_a_study_with_two_precision_targets_is_refused(tmp_path, monkeypatch):
    """The precision rule's half-width is the one the targets judge by: a different
    analysis.target_half_width would put two targets in one report."""
    monkeypatch.chdir(tmp_path)

    def edit(config):
        config["analysis"]["target_half_width"] = 0.05
    with pytest.raises(ConfigError) as error:
        load_study(_project_with(tmp_path, edit))
    assert error.value.key == "analysis.target_half_width"
    assert "differs from scenarios.precision.half_width 0.1" in str(error.value)
