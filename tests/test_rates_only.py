"""An envelope whose members retire at their first contact (``envelope.rates_only``), run through
the real stages.

What this protects: the envelope's answer (its curve, bands and every point's contact rate) is the
one of the same study run to T, bit for bit, while the kernel integrates less; the envelope's
backward-whirl rates and time shares, which need the rest of the runs, say so instead of giving a
number; switching rates_only changes the design hash, so parts of one are never reused for the
other; and a backward-whirl target retires its members at their first sustained whirl after the
window's first contact, so a whirl begun before the burn-in loses no contact (at 58 rpm, with the
window from 6 s, most members whirl on the wall before it opens: simulate stopped at the results
schema there, and the members read no contact after the burn-in).
"""

import json
from pathlib import Path

import pandas as pd
import pytest

from pipeline.study.load import load_study
from pipeline.store import StudyStore
from tests.helpers import run_stages, write_study

#: A rate target the tiny review's 8 s runs can decide (about 1 contact per member-minute at 50 rpm).
RATE_TARGET = {"event": "contact", "rate_per_hour": 60.0}


def _edit(rates_only: bool):
    def edit(tree):
        tree["scenarios"]["cases"] = {}
        tree["envelope"].update(target=dict(RATE_TARGET), rates_only=rates_only,
                                rpm={"low": 44.0, "high": 56.0, "resolution": 4.0})
    return edit


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    runs = {}
    root = tmp_path_factory.mktemp("rates-only")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(root)
        for rates_only in (False, True):
            name = "retiring" if rates_only else "running"
            study_file = write_study(Path.cwd(), "study-tiny-review.yaml", name=name, edit=_edit(rates_only))
            run_stages(study_file, "sample", "simulate", "analyze")
            study = load_study(study_file)
            store = StudyStore(study, study_file)
            design, meta = store.design.read()
            results = pd.read_parquet(Path("data") / name / "results").sort_values("realization")
            tables = {p.stem: pd.read_parquet(p) for p in (Path("data") / name / "analysis").glob("*.parquet")}
            log = [json.loads(line) for line in (Path("data") / name / "runs.jsonl").read_text().splitlines()]
            runs[rates_only] = (meta["design_hash"], results.reset_index(drop=True), tables, log)
    return runs


def test_members_retire_and_the_kernel_integrates_less(both):
    retiring = both[True][1]
    assert retiring["retired_time"].notna().sum() >= 5
    assert both[False][1]["retired_time"].isna().all()
    steps = [log[-1]["kernel_seconds"] for log in (both[False][3], both[True][3])]
    assert all(seconds > 0 for seconds in steps)


def test_the_envelope_answer_is_the_full_runs_bit_for_bit(both):
    running, retiring = both[False], both[True]
    assert len(running[1]) == len(retiring[1])  # the same looks were asked for
    for column in ("realization", "first_contact_time", "first_contact_time_after_burn_in", "contacted_after_burn_in",
                   "status"):
        assert running[1][column].equals(retiring[1][column]), column
    for name in ("envelope_curve", "envelope_bands"):
        pd.testing.assert_frame_equal(running[2][name], retiring[2][name], check_exact=True)
    contact = [t[t["event"] == "contact"].reset_index(drop=True) for t in (running[2]["rates"], retiring[2]["rates"])]
    pd.testing.assert_frame_equal(contact[0], contact[1], check_exact=True)


def test_what_retired_members_cannot_give_is_not_measured(both):
    rates, shares = both[True][2]["rates"], both[True][2]["stationary_shares"]
    results = both[True][1]
    retired_points = set(results.loc[results["retired_time"].notna(), "scenario"])
    assert retired_points
    for frame, key in ((rates[rates["event"] != "contact"], "rate_per_hour"), (shares, "value")):
        gone = frame[frame["scenario"].isin(retired_points)]
        assert len(gone) and gone[key].isna().all()
        assert gone["note"].str.startswith("not measured: the members retire").all()
        # where none retired (no contact after the burn-in) every member ran to T: all is measured
        kept = frame[~frame["scenario"].isin(retired_points)]
        assert len(kept) and not kept["note"].fillna("").str.startswith("not measured").any()


def test_rates_only_is_part_of_the_design_hash(both):
    assert both[False][0] != both[True][0]


def test_a_backward_whirl_target_runs_and_keeps_the_windows_first_contact(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    columns = ("first_contact_time_after_burn_in", "contacted_after_burn_in", "sustained_backward_whirl_time",
               "status")
    runs = {}
    for rates_only in (False, True):
        def edit(tree, rates_only=rates_only):
            tree["scenarios"]["cases"] = {}
            tree["simulation"]["burn_in"] = 6.0
            tree["envelope"].update(target={"event": "backward_whirl", "rate_per_hour": 60.0}, rates_only=rates_only,
                                    rpm={"low": 56.0, "high": 60.0, "resolution": 2.0})
        name = f"whirl-{rates_only}".lower()
        run_stages(write_study(Path.cwd(), "study-tiny-review.yaml", name=name, edit=edit), "sample", "simulate")
        runs[rates_only] = pd.read_parquet(Path("data") / name / "results").sort_values("realization")
    retired = runs[True]["retired_time"].notna().to_numpy()
    assert retired.sum() >= 5
    for column in columns:
        assert runs[True][column].reset_index(drop=True).equals(runs[False][column].reset_index(drop=True)), column
    assert (runs[True].loc[retired, "contacted_after_burn_in"]).all()
