"""Fixtures of the report tests: tiny studies run for real, each rendered once per session.

Every fixture here is a tiny study run through the four stages of the ``bha`` command (sample,
simulate, analyze, report) once per test session, whichever xdist worker asks first
(:func:`tests.conftest.finished_project`): the plain studies are the very projects of
``tiny_finished``, ``review_finished``, ``repro_finished`` and ``rare_finished``, shared with
the other test files. The building process counts the figures the report stage draws and the
figures left open after it (:func:`tests.conftest.run_counting_figures`); every worker then
reads the analysis back through the store exactly as the report stage does. The tests compare
the HTML against numbers taken from those tables.

The projects are read-only: a test that runs a stage in one takes a copy
(:func:`tests.helpers.copy_project`, the ``report_copy`` fixture below).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

from pipeline.analysis.review.sequential import results_plan
from pipeline.store import StudyStore
from pipeline.study.load import load_study
from tests.conftest import finished_info, finished_project
from tests.helpers import copy_project

#: A scenario case name that must reach the page as text, never as markup.
HOSTILE_NAME = "<script>alert(1)</script>"


@dataclass(frozen=True)
class Rendered:
    """One study run through every stage: its report and the tables it was made from."""

    name: str
    root: Path  # the finished project (configs/, data/, reports/): shared, read-only
    study_file: str  # the study file, relative to root (configs/<file>)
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


def report_fixture(key: str, base: str, edit: Callable[[dict], Any] | None = None, doc: str | None = None):
    """A session fixture: :func:`run_study` of ``tests/data/<base>`` (edited by ``edit``) as ``key``."""

    @pytest.fixture(scope="session")
    def fixture(tmp_path_factory) -> Rendered:
        return run_study(tmp_path_factory, key, base, edit)

    fixture.__doc__ = doc
    return fixture


def run_study(tmp_path_factory, key: str, base: str, edit: Callable[[dict], Any] | None = None) -> Rendered:
    """``tests/data/<base>`` (edited by ``edit`` and renamed ``key`` when an edit is given) through
    sample, simulate, analyze and report, once per session; its report and the report's inputs,
    read back (without writing) from the shared project."""
    root, study_file = finished_project(tmp_path_factory, key, base, edit)
    seen = finished_info(tmp_path_factory, key)
    config = yaml.safe_load((root / study_file).read_text())
    assert config["name"] == key, (base, key)
    with pytest.MonkeyPatch.context() as monkeypatch:
        monkeypatch.chdir(root)
        # the report's inputs, read back as pipeline/stages/report.py reads them
        study = load_study(study_file)
        store = StudyStore(study, study_file)
        design, meta = store.design.read()
        results = store.results.read(design, meta["design_hash"], results_plan(study, design))
        tables, _ = store.analysis.read(meta["design_hash"], results.digest)
        trajectories = store.results.read_trajectories(results.parts)
        info = study.model_dump(mode="json")
    text = (root / "reports" / f"{key}.html").read_text(encoding="utf-8")
    return Rendered(key, root, study_file, config, info, text, seen["drawn"], seen["open_figures"], tables,
                    results.frame, trajectories)


@pytest.fixture
def report_copy(tmp_path, monkeypatch) -> Callable[[Rendered], Path]:
    """``report_copy(rendered)``: a private copy of a rendered study's project, as the current
    directory, for a test that runs a stage or a replay in it."""

    def copy(rendered: Rendered) -> Path:
        root = copy_project(rendered.root, tmp_path / "copy")
        monkeypatch.chdir(root)
        return root

    return copy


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
# the plain studies: the keys and files of tiny_finished, review_finished, repro_finished and
# rare_finished (tests/conftest.py), so that each is built once for the whole suite
tiny_report = report_fixture("tiny", "study-tiny.yaml",
                             doc="tests/data/study-tiny.yaml as it is: two scenarios, a Sobol design, no failure.")
review_report = report_fixture("tiny-review", "study-tiny-review.yaml",
                               doc="tests/data/study-tiny-review.yaml as it is: candidates, precision sampling, an envelope.")
rare_report = report_fixture("tiny-rare", "study-tiny-rare.yaml",
                             doc="tests/data/study-tiny-rare.yaml as it is: a subset-simulation estimate beside a plain one.")
repro_report = report_fixture("tinyrepro", "study-tiny-repro.yaml",
                              doc="tests/data/study-tiny-repro.yaml as it is: sweeps, a regime grid and a time-step audit.")


# the variants, each built once per session
constant_report = report_fixture("tinyconstant", "study-tiny.yaml", _mud_design(["r_max", "contacted_after_burn_in"]),
                                 doc="A mud design where contacted_after_burn_in is constant next to a varying r_max.")
all_constant_report = report_fixture("tinyallconstant", "study-tiny.yaml", _mud_design(["contacted_after_burn_in"]),
                                     doc="The same mud design with contacted_after_burn_in as its only Sobol quantity.")
penetration_report = report_fixture("tinypenetration", "study-tiny.yaml", _penetrating)
no_sensitivity_report = report_fixture("tinynosensitivity", "study-tiny.yaml", _without_sensitivity)
escaped_report = report_fixture("tinyescaped", "study-tiny.yaml", _hostile_scenario)
long_name_report = report_fixture("tinylongname", "study-tiny.yaml", _long_scenario_name)
bare_repro_report = report_fixture("tinyreprobare", "study-tiny-repro.yaml", _bare_reproduction)
