"""DVC sees every file a study reads (issue 23): a candidate's BHA file that no stage lists is
refused by the stage commands in one line naming the key, the file and the stage; once it is
listed, an edit of it makes `dvc status` name the stages, and `dvc repro` reruns them."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from pipeline.cli import main
from pipeline.study import load_study
from pipeline.dvc_deps import dvc_stages, undeclared_inputs
from tests.helpers import one_line_error
from tests.test_pipeline import dvc_project

REPO = Path(__file__).resolve().parents[1]
STUDY = "configs/study-tiny-review.yaml"


def test_the_shipped_studies_declare_every_file_they_read():
    for stage in ("sample", "simulate", "analyze", "report"):
        for study in ("configs/study.yaml", "configs/study-quick.yaml", "configs/reproduction.yaml",
                      "configs/design-review.yaml", "configs/rare-events.yaml"):
            assert undeclared_inputs(load_study(REPO / study), REPO / study, REPO) == []
    stages = dvc_stages(REPO / "dvc.yaml")
    assert "configs/bha.yaml" in stages["simulate@design-review"]["deps"]
    assert stages["report@quick"]["cmd"] == "bha report --study configs/study-quick.yaml"


@pytest.fixture
def review_project(tmp_path, monkeypatch):
    """A DVC project of the tiny review whose candidate stabilizer-310 has a BHA file of its own."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "configs").mkdir()
    shutil.copy(REPO / "configs" / "bha.yaml", "configs/bha.yaml")
    text = (REPO / "configs" / "bha.yaml").read_text().replace("diameter: 0.308 ", "diameter: 0.310 ")
    assert "diameter: 0.310" in text
    Path("configs/bha-310.yaml").write_text(text)
    tree = yaml.safe_load((REPO / "tests" / "data" / "study-tiny-review.yaml").read_text())
    tree["candidates"]["designs"]["stabilizer-310"] = {"bha": "configs/bha-310.yaml"}
    tree["envelope"] = None  # sample only: the envelope is not what this test is about
    Path(STUDY).write_text(yaml.safe_dump(tree, sort_keys=False))
    run = dvc_project(STUDY)
    pipeline = yaml.safe_load(Path("dvc.yaml").read_text())
    for stage in pipeline["stages"].values():  # the foreach key is the study's name
        stage["foreach"] = {"tiny-review": stage["foreach"]["tiny"]}
    Path("dvc.yaml").write_text(yaml.safe_dump(pipeline, sort_keys=False))
    return run


def test_a_candidate_bha_file_no_stage_lists_is_refused_then_tracked_once_listed(review_project, capsys):
    run = review_project
    # the project's dvc.yaml lists configs/bha.yaml only: every stage command refuses the study
    for stage in ("sample", "simulate", "analyze", "report"):
        assert main([stage, "--study", STUDY]) == 2, stage
        err = one_line_error(capsys)
        assert "candidates.designs.stabilizer-310.bha" in err and "configs/bha-310.yaml" in err, err
        assert f"{stage}@tiny-review" in err and "dvc.yaml" in err, err
    assert not Path("data/tiny-review/design.parquet").exists()

    # listed in the stages' deps: sample runs, and an edit of the file is a change DVC sees
    pipeline = yaml.safe_load(Path("dvc.yaml").read_text())
    for stage in pipeline["stages"].values():
        stage["do"]["deps"].append("configs/bha-310.yaml")
    Path("dvc.yaml").write_text(yaml.safe_dump(pipeline, sort_keys=False))
    run("dvc", "repro", "sample@tiny-review")
    assert Path("data/tiny-review/design.parquet").exists()
    assert "up to date" in run("dvc", "status", "sample@tiny-review").stdout.lower() or \
        run("dvc", "status", "sample@tiny-review").stdout.strip() == ""
    Path("configs/bha-310.yaml").write_text(Path("configs/bha-310.yaml").read_text().replace(
        "diameter: 0.310 ", "diameter: 0.311 "))
    status = run("dvc", "status", "sample@tiny-review").stdout
    assert "sample@tiny-review" in status and "configs/bha-310.yaml" in status, status
