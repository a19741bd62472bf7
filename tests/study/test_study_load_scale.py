"""Loading a study is linear in its scenario count, and a study is expanded once.

What these protect: a 200 x 200 grid (40,000 scenarios, 80,000 realizations, far inside the
memory check) loads and expands in seconds; before, the duplicate-name check counted every name
in the whole list for each name, and ran again on every expansion (38 s to load, 34 s more for
each expansion on this machine). The bound below is ten times the linear code's time, so it
fails only for a return of the quadratic check. A duplicate name is still refused.
"""

from __future__ import annotations

import time

import pytest

from pipeline.model.config_input import ConfigError
from pipeline.study import schema
from pipeline.study.load import load_study
from tests.helpers import edit_study

STUDY = "configs/study-tiny.yaml"

#: Seconds the 200 x 200 grid may take to load and expand three times: about 5 s measured.
BOUND_SECONDS = 50.0


def _grid(tree, count=200):
    tree["sensitivity"] = None
    tree["scenarios"]["cases"] = {}
    tree["grids"] = {"big": {"x": {"parameter": "operation.rpm", "linspace": [30.0, 70.0, count]},
                             "y": {"parameter": "collar.length", "linspace": [15.0, 25.0, count]},
                             "replicates": 2}}


def test_a_200_by_200_grid_loads_and_expands_once(project, monkeypatch):
    edit_study(STUDY, _grid)
    calls = []
    original = schema.Study._expand
    monkeypatch.setattr(schema.Study, "_expand", lambda self: calls.append(1) or original(self))
    start = time.perf_counter()
    study = load_study(STUDY)
    sizes = [len(study.expanded_scenarios()) for _ in range(3)]
    elapsed = time.perf_counter() - start
    assert sizes == [40000] * 3
    assert len(calls) == 1, "expanded once per study"
    assert elapsed < BOUND_SECONDS, elapsed


def test_a_duplicate_scenario_name_is_still_refused(project):
    # two distinct speeds that print alike (6 significant digits) would name one scenario twice
    edit_study(STUDY, lambda tree: tree.update(sweeps={"close": {"axis": {"parameter": "operation.rpm",
                                                                          "values": [40.0, 40.0000001]}}}))
    with pytest.raises(ConfigError, match=r"duplicate scenario names \['close/air/bending/rpm=40'\]"):
        load_study(STUDY).expanded_scenarios()
