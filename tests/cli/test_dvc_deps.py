"""DVC sees every file a study reads: the shipped studies' BHA files are deps of their stages; a
candidate's BHA file that no stage lists is refused by the stage commands in one line naming the
key, the file and the stage; once it is listed, an edit of it makes `dvc status` name the stage."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pipeline.cli.dvc_deps import dvc_stages, undeclared_inputs
from pipeline.study.load import load_study
from tests.helpers import REPO, STAGES, one_line_error, run_stage, write_study
from tests.test_dvc_pipeline import dvc_project, write_dvc_yaml

STUDY = "configs/study-tiny-review.yaml"


def test_the_shipped_studies_declare_every_file_they_read():
    for stage in STAGES:
        for study in ("configs/study.yaml", "configs/study-quick.yaml", "configs/reproduction.yaml",
                      "configs/design-review.yaml", "configs/rare-events.yaml"):
            assert undeclared_inputs(load_study(REPO / study), REPO / study, REPO, stage) == [], (stage, study)
    stages = dvc_stages(REPO / "dvc.yaml")
    assert "configs/bha.yaml" in stages["simulate@design-review"]["deps"]
    assert stages["report@quick"]["cmd"] == "bha report --study configs/study-quick.yaml"


def own_bha_file(root: Path) -> None:
    """The tiny review in ``root`` with its candidate stabilizer-310 given a BHA file of its own
    (configs/bha-310.yaml), and the project's dvc.yaml restricted to it, listing configs/bha.yaml
    only."""
    text = (REPO / "configs" / "bha.yaml").read_text().replace("diameter: 0.308 ", "diameter: 0.310 ")
    assert "diameter: 0.310" in text
    (root / "configs").mkdir(exist_ok=True)
    (root / "configs" / "bha-310.yaml").write_text(text)

    def edit(tree):
        tree["candidates"]["designs"]["stabilizer-310"] = {"bha": "configs/bha-310.yaml"}
        tree["envelope"] = None  # sample only: the envelope is not what this test is about

    assert write_study(root, "study-tiny-review.yaml", edit=edit) == STUDY
    write_dvc_yaml(STUDY, "tiny-review")


def test_a_candidate_bha_file_no_stage_lists_is_refused_by_every_stage(project, capsys):
    own_bha_file(project)
    # the project's dvc.yaml lists configs/bha.yaml only: every stage command refuses the study
    for stage in STAGES:
        assert run_stage(stage, STUDY) == 2, stage
        err = one_line_error(capsys)
        assert "candidates.designs.stabilizer-310.bha" in err and "configs/bha-310.yaml" in err, err
        assert f"{stage}@tiny-review" in err and "dvc.yaml" in err, err
    assert not Path("data/tiny-review/design.parquet").exists()


@pytest.mark.slow  # DVC runs
def test_a_candidate_bha_file_is_tracked_once_listed(project):
    """Listed in the stages' deps: `dvc repro` samples, and an edit of the file is a change DVC sees."""
    own_bha_file(project)
    run = dvc_project(STUDY, "tiny-review")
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


def test_the_command_line_starts_without_dvc_or_psutil():
    """``bha --help`` pays for neither library: DVC is imported when a stage command checks its
    study, psutil when a design is about to be built (start-up: docs/performance.md#start-up-of-a-command)."""
    probe = ("import sys; import pipeline.cli.commands; import pipeline.cli.entry; "
             "print(sorted({m.split('.')[0] for m in sys.modules} & {'dvc', 'psutil', 'dask', 'numba'}))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]", out


def test_the_start_up_probe_sees_a_library_the_command_line_imports():
    """The probe above is not blind: a module that imports dvc at its top is seen."""
    probe = "import sys; import pipeline.cli.commands; import dvc.repo; print('dvc' in {m.split('.')[0] for m in sys.modules})"
    assert subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip() == "True"
