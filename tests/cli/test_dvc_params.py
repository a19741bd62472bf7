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

from pipeline.cli.dvc_deps import dvc_stages, missing_params, undeclared_inputs
from pipeline.study.load import load_study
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


def _studies_in_params_yaml() -> dict:
    """The restricted dvc.yaml with its study list in params.yaml (DVC's default vars file, read
    whether or not dvc.yaml names it) instead of its own ``vars``; returns that list."""
    pipeline = yaml.safe_load(Path("dvc.yaml").read_text())
    pipeline.pop("vars", None)  # DVC refuses a variable defined twice
    for stage in pipeline["stages"].values():
        studies, stage["foreach"] = stage["foreach"], "${studies}"
    Path("dvc.yaml").write_text(yaml.safe_dump(pipeline, sort_keys=False))
    Path("params.yaml").write_text(yaml.safe_dump({"studies": studies}, sort_keys=False))
    return studies


def test_a_study_list_in_params_yaml_is_read_as_dvc_reads_it(project, capsys):
    # `foreach: ${studies}` with `studies` in params.yaml: DVC runs each study of it, so bha
    # checks each stage of it (a reading of dvc.yaml alone would find no stage and check nothing)
    write_study(project, edit=lambda tree: tree.pop("operation"))
    write_dvc_yaml(STUDY, "tiny")
    _studies_in_params_yaml()
    stages = dvc_stages(Path("dvc.yaml"))
    assert set(stages) == {f"{stage}@tiny" for stage in STAGES}
    assert stages["sample@tiny"]["cmd"] == f"bha sample --study {STUDY}"
    assert "configs/bha.yaml" in stages["sample@tiny"]["deps"]
    assert missing_params(STUDY, project) == [("operation", "analyze@tiny")]
    assert run_stage("sample", STUDY) == 2
    err = one_line_error(capsys)
    assert "operation" in err and "params of analyze@tiny" in err, err


def test_a_command_argument_from_params_yaml_is_read_as_dvc_reads_it(project, capsys):
    # a stage of its own (no foreach) whose command takes the study file from params.yaml
    write_study(project, edit=lambda tree: tree.pop("operation"))
    Path("params.yaml").write_text(f"tiny:\n  study: {STUDY}\n")
    Path("dvc.yaml").write_text("stages:\n  analyze-tiny:\n    cmd: bha analyze --study ${tiny.study}\n"
                                "    deps: [configs/bha.yaml]\n    params:\n      - ${tiny.study}: [operation]\n")
    assert dvc_stages(Path("dvc.yaml"))["analyze-tiny"] == {
        "cmd": f"bha analyze --study {STUDY}", "deps": ["configs/bha.yaml"], "params": [{STUDY: ["operation"]}]}
    assert run_stage("sample", STUDY) == 2
    err = one_line_error(capsys)
    assert "operation" in err and "params of analyze-tiny" in err, err


def test_reading_the_stages_writes_nothing_into_the_project(project):
    # a DVC project without .dvc/tmp (as a fresh clone has it): DVC's Repo would create
    # .dvc/tmp and change nothing that bha needs; bha's check leaves every file as it was
    write_study(project, edit=lambda tree: tree.pop("operation"))
    write_dvc_yaml(STUDY, "tiny")
    _studies_in_params_yaml()
    Path(".dvc").mkdir()
    Path(".dvc/config").write_text("[core]\n    autostage = false\n")
    Path(".dvc/.gitignore").write_text("/config.local\n/tmp\n/cache\n")

    def files():
        return {p.relative_to(project).as_posix(): (p.stat().st_mtime_ns, p.read_bytes())
                for p in sorted(project.rglob("*")) if p.is_file()}

    before = files()
    assert missing_params(STUDY, project) == [("operation", "analyze@tiny")]
    assert undeclared_inputs(load_study(STUDY), STUDY, project) == []
    assert files() == before
    assert sorted(p.name for p in Path(".dvc").iterdir()) == [".gitignore", "config"]


# ---- hostile projects: what DVC's own resolver is handed ------------------------------------------
def _tiny_dvc_project(project) -> None:
    write_study(project)
    write_dvc_yaml(STUDY, "tiny")
    _studies_in_params_yaml()


@pytest.mark.parametrize("what, make", [
    ("params.yaml not YAML", lambda: Path("params.yaml").write_text("studies: [\n")),
    ("params.yaml a link to /dev/zero", lambda: (Path("params.yaml").unlink(), Path("params.yaml").symlink_to("/dev/zero"))),
    ("params.yaml a folder", lambda: (Path("params.yaml").unlink(), Path("params.yaml").mkdir())),
    ("a .dvc/config DVC cannot parse", lambda: (Path(".dvc").mkdir(), Path(".dvc/config").write_text("[core\nx = \n"))),
    ("the study list without the study's key", lambda: Path("params.yaml").write_text("studies:\n  tiny: {bha: x}\n")),
], ids=lambda v: v if isinstance(v, str) else "")
def test_a_project_dvc_cannot_resolve_names_no_stage_and_never_hangs_or_crashes(project, capsys, what, make):
    """DVC refuses such a project on its own (``dvc repro`` stops with its error); bha's check finds
    no stage that runs the study, so there is nothing to check, and the stage command runs. A link
    to /dev/zero would make DVC read for ever: it is refused unread."""
    _tiny_dvc_project(project)
    assert set(dvc_stages(Path("dvc.yaml"))) == {f"{stage}@tiny" for stage in STAGES}  # resolvable as written
    make()
    assert dvc_stages(Path("dvc.yaml")) == {}, what
    capsys.readouterr()
    assert run_stage("sample", STUDY) == 0, capsys.readouterr().err


def test_ctrl_c_while_dvc_resolves_the_stages_is_one_line_and_writes_nothing(project, capsys, monkeypatch):
    import dvc.parsing

    _tiny_dvc_project(project)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(dvc.parsing.DataResolver, "__init__", interrupted)
    capsys.readouterr()
    assert run_stage("sample", STUDY) == 130
    assert capsys.readouterr().err.strip() == "bha: interrupted: finished files are kept; rerun the command to go on"
    assert not Path("data").exists()


def test_stage_commands_checking_one_project_at_once_read_the_same_stages_and_write_nothing(project):
    """Three processes resolve the same project at the same moment (as the stages of a
    ``dvc repro --jobs`` or two terminals would): the same stages for each, and the project's files
    (no .dvc/tmp appears) as they were."""
    import json
    import subprocess
    import sys

    _tiny_dvc_project(project)
    Path(".dvc").mkdir()
    Path(".dvc/config").write_text("")
    before = sorted(p.relative_to(project).as_posix() for p in project.rglob("*"))
    probe = ("import json; from pathlib import Path; from pipeline.cli.dvc_deps import dvc_stages; "
             "print(json.dumps(dvc_stages(Path('dvc.yaml')), sort_keys=True))")
    runs = [subprocess.Popen([sys.executable, "-c", probe], stdout=subprocess.PIPE, text=True) for _ in range(3)]
    outputs = [json.loads(run.communicate(timeout=120)[0]) for run in runs]
    assert all(run.returncode == 0 for run in runs)
    assert outputs[0] == outputs[1] == outputs[2] and set(outputs[0]) == {f"{stage}@tiny" for stage in STAGES}
    assert sorted(p.relative_to(project).as_posix() for p in project.rglob("*")) == before
