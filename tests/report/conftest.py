"""Fixtures of the report tests: tiny studies run for real, each rendered once.

Every fixture here runs a tiny study through the four stages of the ``bha`` command (sample,
simulate, analyze, report) in a scratch project of its own, counting the figures the report
stage draws (every one goes through :func:`pipeline.report.cells.figure_to_data_uri`), and
then reads the analysis back through the store exactly as the report stage does. The tests
compare the HTML against numbers taken from those tables.

The fixtures are session-scoped: the two report test files share the plain tiny study, and
each variant is simulated and rendered once however many tests look at it.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pandas as pd
import pytest
import yaml

from pipeline.analysis.sequential import results_plan
from pipeline.cli import main
from pipeline.report import cells
from pipeline.store import StudyStore
from pipeline.study import load_study

REPO = Path(__file__).resolve().parents[2]
TINY = REPO / "tests" / "data" / "study-tiny.yaml"
TINY_REPRO = REPO / "tests" / "data" / "study-tiny-repro.yaml"
TINY_REVIEW = REPO / "tests" / "data" / "study-tiny-review.yaml"
TINY_RARE = REPO / "tests" / "data" / "study-tiny-rare.yaml"

#: A scenario case name that must reach the page as text, never as markup.
HOSTILE_NAME = "<script>alert(1)</script>"


@dataclass(frozen=True)
class Rendered:
    """One study run through every stage: its report and the tables it was made from."""

    name: str
    root: Path  # the scratch project (configs/, data/, reports/)
    config: dict  # the study file as written
    study: dict  # the validated study as the report stage passes it (model_dump)
    text: str  # reports/<name>.html
    drawn: int  # figures embedded while the report stage ran
    open_figures: list  # plt.get_fignums() right after the report stage
    tables: dict[str, pd.DataFrame]  # the analysis tables, read through the store
    results: pd.DataFrame  # one row per realization
    trajectories: pd.DataFrame  # the recorded members, long table

    @property
    def report_path(self) -> Path:
        return self.root / "reports" / f"{self.name}.html"


def run_study(tmp_path_factory, name: str, base: Path, edit: Callable[[dict], Any] | None = None) -> Rendered:
    """Run ``base`` (edited by ``edit`` and renamed ``name`` when an edit is given) through
    sample, simulate, analyze and report in a fresh scratch project."""
    root = tmp_path_factory.mktemp(name)
    (root / "configs").mkdir()
    shutil.copy(REPO / "configs" / "bha.yaml", root / "configs" / "bha.yaml")
    study_file = f"configs/{base.name}" if edit is None else f"configs/{name}.yaml"
    config = yaml.safe_load(base.read_text())
    if edit is None:
        assert config["name"] == name, (base, name)
        shutil.copy(base, root / study_file)
    else:
        config["name"] = name
        edit(config)
        (root / study_file).write_text(yaml.safe_dump(config, sort_keys=False))

    drawn: list = []
    original = cells._draw_queue

    def counting():  # the report queues its figures and draws them together (cells.drawing_in_parallel)
        drawn.extend(make for _, make, _, _ in cells._QUEUE)
        return original()

    with pytest.MonkeyPatch.context() as monkeypatch:
        monkeypatch.chdir(root)
        for stage in ("sample", "simulate", "analyze"):
            extra = ["--no-progress"] if stage == "simulate" else []
            assert main([stage, "--study", study_file] + extra) == 0, f"bha {stage} failed for {name}"
        monkeypatch.setattr(cells, "_draw_queue", counting)
        assert main(["report", "--study", study_file]) == 0, f"bha report failed for {name}"
        open_figures = plt.get_fignums()
        monkeypatch.setattr(cells, "_draw_queue", original)
        # the report's inputs, read back as pipeline/stages/report.py reads them
        study = load_study(study_file)
        store = StudyStore(study, study_file)
        design, meta = store.read_design()
        results = store.read_results(design, meta["design_hash"], results_plan(study, design))
        tables, _ = store.read_analysis(meta["design_hash"], results.digest)
        trajectories = store.read_trajectories(results.parts)
        info = study.model_dump(mode="json")
    text = (root / "reports" / f"{name}.html").read_text(encoding="utf-8")
    return Rendered(name, root, config, info, text, len(drawn), open_figures, tables, results.frame, trajectories)


# ------------------------------------------------------------------------------------------
# variants of the tiny study (edits of the parsed study file)
def _mud_design(quantities: list[str]) -> Callable[[dict], None]:
    """A sensitivity design in mud at low rpm with a short collar, where the collar never
    reaches the wall: ``contacted_after_burn_in`` is False for every member."""

    def edit(config: dict) -> None:
        config["sensitivity"] = {
            "medium": "mud", "n": 8, "replicates": 2,
            "parameters": {
                "operation.rpm": {"distribution": "uniform", "low": 35.0, "high": 38.0},
                "collar.length": {"distribution": "uniform", "low": 12.0, "high": 13.0},
                "excitation.collision_frequency": {"distribution": "loguniform", "low": 0.2, "high": 5.0},
            }}
        config["analysis"]["sobol_quantities"] = list(quantities)

    return edit


def _penetrating(config: dict) -> None:
    """Every wall contact goes deeper than the bound: those members fail with status
    penetration, and the analysis accepts any failed fraction."""
    config["simulation"]["max_penetration"] = 1.0e-9
    config["analysis"]["max_failed_fraction"] = 1.0


def _without_sensitivity(config: dict) -> None:
    config.pop("sensitivity")
    config["analysis"].pop("sobol_quantities", None)


def _hostile_scenario(config: dict) -> None:
    cases = config["scenarios"]["cases"]
    config["scenarios"]["cases"] = {HOSTILE_NAME: cases["air-50rpm"], "mud-45rpm": cases["mud-45rpm"]}


#: A scenario name far wider than any table column, in one word.
LONG_NAME = "air-50rpm-" + "withoutanyspace" * 10


def _long_scenario_name(config: dict) -> None:
    cases = config["scenarios"]["cases"]
    config["scenarios"]["cases"] = {LONG_NAME: cases["air-50rpm"], "mud-45rpm": cases["mud-45rpm"]}


def _bare_reproduction(config: dict) -> None:
    """tinyrepro without its regime grid and time-step audit. The rpm sweep also runs in mud
    (where the paper's 67.5 rpm lies outside the crossing's interval), a short length sweep
    whose P(contact after burn-in) stays below 0.5 adds a crossing of status 'never', and no
    trajectory is recorded (fewer figures to draw)."""
    config.pop("grids")
    config.pop("audit")
    config["sweeps"]["rpm_sweep"]["media"] = ["air", "mud"]
    config["sweeps"]["frequency"]["record"] = 0
    config["sweeps"]["length_sweep"] = {"role": "length_critical",
                                        "axis": {"parameter": "collar.length", "values": [12.0, 14.0]},
                                        "media": ["air"], "laws": ["bending", "paper"]}


# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def tiny_report(tmp_path_factory) -> Rendered:
    """tests/data/study-tiny.yaml as it is: two scenarios, a Sobol design, no failure."""
    return run_study(tmp_path_factory, "tiny", TINY)


@pytest.fixture(scope="session")
def constant_report(tmp_path_factory) -> Rendered:
    """A mud design where contacted_after_burn_in is constant next to a varying r_max."""
    return run_study(tmp_path_factory, "tinyconstant", TINY, _mud_design(["r_max", "contacted_after_burn_in"]))


@pytest.fixture(scope="session")
def all_constant_report(tmp_path_factory) -> Rendered:
    """The same mud design with contacted_after_burn_in as its only Sobol quantity."""
    return run_study(tmp_path_factory, "tinyallconstant", TINY, _mud_design(["contacted_after_burn_in"]))


@pytest.fixture(scope="session")
def penetration_report(tmp_path_factory) -> Rendered:
    return run_study(tmp_path_factory, "tinypenetration", TINY, _penetrating)


@pytest.fixture(scope="session")
def no_sensitivity_report(tmp_path_factory) -> Rendered:
    return run_study(tmp_path_factory, "tinynosensitivity", TINY, _without_sensitivity)


@pytest.fixture(scope="session")
def escaped_report(tmp_path_factory) -> Rendered:
    return run_study(tmp_path_factory, "tinyescaped", TINY, _hostile_scenario)


@pytest.fixture(scope="session")
def long_name_report(tmp_path_factory) -> Rendered:
    return run_study(tmp_path_factory, "tinylongname", TINY, _long_scenario_name)


@pytest.fixture(scope="session")
def review_report(tmp_path_factory) -> Rendered:
    """tests/data/study-tiny-review.yaml as it is: candidates, precision sampling, an envelope."""
    return run_study(tmp_path_factory, "tiny-review", TINY_REVIEW)


@pytest.fixture(scope="session")
def rare_report(tmp_path_factory) -> Rendered:
    """tests/data/study-tiny-rare.yaml as it is: a subset-simulation estimate beside a plain one."""
    return run_study(tmp_path_factory, "tiny-rare", TINY_RARE)


@pytest.fixture(scope="session")
def repro_report(tmp_path_factory) -> Rendered:
    """tests/data/study-tiny-repro.yaml as it is: sweeps, a regime grid and a time-step audit."""
    return run_study(tmp_path_factory, "tinyrepro", TINY_REPRO)


@pytest.fixture(scope="session")
def bare_repro_report(tmp_path_factory) -> Rendered:
    return run_study(tmp_path_factory, "tinyreprobare", TINY_REPRO, _bare_reproduction)
