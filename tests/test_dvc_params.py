"""Every key the DVC stages list among their params is in the study file, or bha refuses the study
before anything runs.

What these protect: a study file that leaves out an optional section (``operation:``, which has
defaults) loads, samples and simulates, and then ``dvc repro`` stops at the analyze stage with
DVC's "Parameters are missing". bha reads the stages' params from dvc.yaml and refuses such a file
at its first command, naming the key and the stage; the shipped studies have every key their
stages list; with the section written (``operation: {}``) the study runs. The stages' commands
are read as the command line reads them, whatever form the user writes (``--study=FILE``,
``python -m pipeline``, an environment assignment, a chain), and a command that names the study
through another program is refused by name rather than passed unchecked.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from pipeline.cli.dvc_deps import missing_params
from tests.helpers import REPO, STAGES, one_line_error, run_stage, write_study
from tests.test_dvc_pipeline import write_dvc_yaml

STUDY = "configs/study-tiny.yaml"
SHIPPED = ("configs/study.yaml", "configs/study-quick.yaml", "configs/reproduction.yaml",
           "configs/design-review.yaml", "configs/rare-events.yaml")


def test_the_shipped_studies_have_every_key_their_stages_list():
    for study in SHIPPED:
        assert missing_params(REPO / study, REPO) == [], study


@pytest.mark.parametrize("section", ["operation", "analysis", "simulation"])
def test_a_study_without_a_listed_section_is_refused_by_every_stage_before_anything_runs(project, capsys, section):
    write_study(project, edit=lambda tree: tree.pop(section))
    write_dvc_yaml(STUDY, "tiny")
    for stage in STAGES:
        assert run_stage(stage, STUDY) == 2, stage
        err = one_line_error(capsys)
        assert section in err and "params of" in err and "dvc.yaml" in err and f"{section}: {{}}" in err, err
    assert not Path("data/tiny").exists()


def test_the_section_written_empty_runs(project, capsys):
    write_study(project, edit=lambda tree: tree.update(operation={}))
    write_dvc_yaml(STUDY, "tiny")
    assert missing_params(STUDY, project) == []
    assert run_stage("sample", STUDY) == 0


def test_outside_a_dvc_project_nothing_is_required(project):
    write_study(project, edit=lambda tree: tree.pop("operation"))
    assert not Path("dvc.yaml").exists()
    assert run_stage("sample", STUDY) == 0


FORMS = ["bha {stage} --study=${{item.study}}", "python -m pipeline {stage} --study ${{item.study}}",
         "python3 -m pipeline {stage} --study=${{item.study}}", "BHA_TRACEBACK=1 bha {stage} --study ${{item.study}}",
         "echo start && bha {stage} --stud ${{item.study}}", "./venv/bin/bha {stage} --study ./${{item.study}}"]


def _commands(form: str) -> None:
    """The restricted dvc.yaml with every stage's cmd written in ``form``."""
    pipeline = yaml.safe_load(Path("dvc.yaml").read_text())
    for name, stage in pipeline["stages"].items():
        stage["do"]["cmd"] = form.format(stage=name)
    Path("dvc.yaml").write_text(yaml.safe_dump(pipeline, sort_keys=False))


@pytest.mark.parametrize("form", FORMS)
def test_every_form_of_a_stage_command_is_read(project, capsys, form):
    write_study(project, edit=lambda tree: tree.pop("operation"))
    write_dvc_yaml(STUDY, "tiny")
    _commands(form)
    assert run_stage("sample", STUDY) == 2, form
    err = one_line_error(capsys)
    assert "operation" in err and "params of" in err, err


def test_a_command_through_another_program_is_refused_by_name(project, capsys):
    write_study(project)
    write_dvc_yaml(STUDY, "tiny")
    _commands("make {stage} STUDY=${{item.study}}")
    assert run_stage("sample", STUDY) == 2
    err = one_line_error(capsys)
    assert "stage sample@tiny runs 'make sample STUDY=configs/study-tiny.yaml'" in err, err
    assert "through another program than bha" in err
