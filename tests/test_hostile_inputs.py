"""The medium and low cases of issue 23, each refused at load time in one line naming the key and
the rule, or handled: a non-rotating collar, a friction coefficient above 1, a candidate name
with a trailing newline, --set with 1e6, NUMBA_NUM_THREADS=0, Ctrl-C during the imports, TeX in
names and titles, and a design too large for the machine's memory (refused before it is built)."""

from __future__ import annotations

import builtins
import os
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import pytest
import yaml

from pipeline import entry
from pipeline.cli import main
from pipeline.model.params import parse_override
from pipeline.report.style import figure_style
from pipeline.stages.sample import DESIGN_BYTES_PER_REALIZATION, check_design_memory, design_size
from pipeline.study import load_study
from tests.helpers import one_line_error

REPO = Path(__file__).resolve().parents[1]
STUDY = "configs/study-tiny.yaml"


def _edit(edit):
    tree = yaml.safe_load(Path(STUDY).read_text())
    edit(tree)
    Path(STUDY).write_text(yaml.safe_dump(tree, sort_keys=False))


@pytest.mark.parametrize("override, key, rule", [
    ("operation.rpm=0", "operation.rpm", "greater than 0"),
    ("contact.friction_coefficient=1.5", "contact.friction_coefficient", "less than or equal to 1"),
])
def test_a_parameter_outside_its_physics_is_refused_on_the_command_line(tmp_path, monkeypatch, capsys,
                                                                       override, key, rule):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    assert main(["trajectory", "--set", override, "--t-end", "1", "--dt", "1e-4", "--out", "data/t.parquet"]) == 2
    err = one_line_error(capsys)
    assert key in err and rule in err, err


@pytest.mark.parametrize("edit, key, rule", [
    (lambda t: t["scenarios"]["cases"]["air-50rpm"]["set"].update({"operation.rpm": 0.0}), "operation.rpm",
     "greater than 0"),
    (lambda t: t["scenarios"]["cases"]["mud-45rpm"].update(set={"contact.friction_coefficient": 2.0}),
     "contact.friction_coefficient", "less than or equal to 1"),
])
def test_a_parameter_outside_its_physics_is_refused_in_a_study(project, capsys, edit, key, rule):
    _edit(edit)
    assert main(["sample", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert key in err and rule in err, err
    assert not Path("data").exists()


def test_a_candidate_name_with_a_trailing_newline_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "bha.yaml").write_text((REPO / "configs" / "bha.yaml").read_text())
    tree = yaml.safe_load((REPO / "tests" / "data" / "study-tiny-review.yaml").read_text())
    designs = tree["candidates"]["designs"]
    designs["stabilizer-310\n"] = designs.pop("stabilizer-310")
    Path("configs/review.yaml").write_text(yaml.safe_dump(tree, sort_keys=False))
    assert main(["sample", "--study", "configs/review.yaml"]) == 2
    assert "a candidate name must be letters" in one_line_error(capsys)


def test_set_reads_1e6_as_a_number():
    assert parse_override("operation.weight_on_bit=2e4") == ("operation.weight_on_bit", 2e4)
    assert parse_override("collar.length=1e6") == ("collar.length", 1e6)
    assert parse_override("model.restoring_law=paper") == ("model.restoring_law", "paper")


def test_set_1e6_gets_the_physics_message_not_a_number_message(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    assert main(["trajectory", "--set", "operation.weight_on_bit=1e9", "--t-end", "1", "--dt", "1e-4",
                 "--out", "data/t.parquet"]) == 2
    err = one_line_error(capsys)
    assert "operation.weight_on_bit" in err and "not a valid number" not in err, err


@pytest.mark.parametrize("value", ["0", "-2", "many"])
def test_numba_num_threads_that_numba_refuses_is_one_line(tmp_path, value):
    done = subprocess.run([sys.executable, "-m", "pipeline", "sample", "--study", "configs/none.yaml"],
                          cwd=tmp_path, capture_output=True, text=True, env={**os.environ, "NUMBA_NUM_THREADS": value})
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"bha: error: NUMBA_NUM_THREADS: must be a positive integer (the kernel's thread count), got {value!r}"]


def test_ctrl_c_during_the_imports_is_one_line(monkeypatch, capsys):
    real_import = builtins.__import__

    def interrupted(name, globals=None, locals=None, fromlist=(), level=0):
        if name == "cli" and level == 1:
            raise KeyboardInterrupt
        return real_import(name, globals, locals, fromlist, level)

    monkeypatch.setattr(builtins, "__import__", interrupted)
    assert entry.run() == 130
    assert capsys.readouterr().err.strip() == "bha: interrupted while starting; nothing was run"


# each of these raises ValueError in matplotlib's mathtext when parsed as math
@pytest.mark.parametrize("label", [r"case $\x$ 50", "$x^$", r"$\frac{1}$", r"air-$\omega_$"])
def test_tex_in_a_name_is_drawn_as_text(tmp_path, label):
    with figure_style():
        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, 1], label=label)
        ax.set_title(label)
        ax.legend()
        fig.savefig(tmp_path / "figure.svg")  # mathtext would raise on an unbalanced "$"
        plt.close(fig)


def test_tex_in_a_trajectory_title_is_drawn_as_text(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for folder in ("data", "reports"):
        (tmp_path / folder).mkdir()
    assert main(["trajectory", "--t-end", "1", "--dt", "1e-4", "--out", "data/t.parquet"]) == 0
    assert main(["plot-trajectory", "data/t.parquet", "--out", "reports/t.svg", "--title", "rpm $\\x$ 45"]) == 0
    assert (tmp_path / "reports" / "t.svg").stat().st_size > 0


def test_a_design_too_large_for_the_memory_is_refused_before_it_is_built(project, capsys, monkeypatch):
    """2^21 Sobol base points of 3 parameters, 2 replicates: 20,971,520 realizations, about 59 GB
    to build at the measured 2.8 kB each; refused on a machine with 24 GiB, naming the numbers."""
    _edit(lambda t: t["sensitivity"].update(n=2 ** 21))
    study = load_study(STUDY)
    scenarios, sobol = design_size(study)
    assert (scenarios, sobol) == (24, 2 ** 21 * 5 * 2)
    with pytest.raises(Exception) as caught:
        check_design_memory(study, STUDY, available=24 * 2 ** 30)
    assert caught.value.key == "sensitivity.n" and "20,971,544 realizations" in str(caught.value)
    check_design_memory(study, STUDY, available=(scenarios + sobol) * DESIGN_BYTES_PER_REALIZATION + 2 ** 30)
    import pipeline.stages.sample as sample_stage

    monkeypatch.setattr(sample_stage, "available_memory", lambda: 24 * 2 ** 30)
    assert main(["sample", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert "sensitivity.n" in err and "GiB this machine has available" in err, err
    assert not Path("data/tiny/design.parquet").exists()


def test_an_rpm_too_fast_for_the_adaptive_step_is_refused_at_load(project, capsys):
    """Omega max_step / 2 must stay at most 0.5 (the kernel's rotation series): at 5 ms that is
    Omega <= 200 rad/s, 1910 rpm. A Sobol range up to 3000 rpm is refused at load, naming the
    key, instead of failing inside simulate."""
    _edit(lambda t: t["sensitivity"]["parameters"]["operation.rpm"].update(high=3000.0))
    assert main(["sample", "--study", STUDY]) == 2
    err = one_line_error(capsys)
    assert "simulation.max_step" in err and "3000 rpm" in err and "at most 0.00318 s" in err, err
    assert not Path("data").exists()
