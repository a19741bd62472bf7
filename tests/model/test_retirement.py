"""Members that retire at their first onset (``RunSettings.retire_at``, ``envelope.rates_only``).

What these protect: a retired member's onsets, its time at risk and its window's "contacted" are
those of the same member run to T, bit for bit, so every onset rate is the full run's; a member
that does not retire is the full run's in every column; what the retired member cannot give is
NaN, not a guess; a continuation of a retiring run equals the longer retiring run; and what
cannot retire (fixed stepping, an unknown onset, a continuation that changes it) is refused.
"""

import math

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis.rates.tables import first_occurrence, onset_rate
from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model.continuation import check_continuable, continue_ensemble
from pipeline.model.params import with_overrides
from pipeline.model.solver import INCOMPLETE_WHEN_RETIRED, sub_window_column
from pipeline.study.sampling import replicate_phases

T_END, MEMBERS, K = 160.0, 64, 8  # 20 s sub-windows
#: 46 rpm: about half the members touch within 160 s (the band's lower edge), so both kinds occur
RPM = 46.0


@pytest.fixture(scope="module")
def runs():
    base = with_overrides(load_params("configs/bha.yaml"), {"operation.rpm": RPM}, source="test")
    phases = replicate_phases(7, "retire", MEMBERS, T_END, base.excitation_collision_frequency)
    out = {}
    for retire in ("never", "contact", "backward_whirl"):
        settings = RunSettings(t_end=T_END, dt=1e-4, stepping="adaptive", max_step=5e-3, sub_windows=K,
                               burn_in=20.0, retire_at=retire)
        out[retire] = simulate_ensemble(base, phases, settings, threads=1)
    return base, phases, out


def _firsts(table: pd.DataFrame, name: str) -> np.ndarray:
    return first_occurrence(table[[sub_window_column(k, name) for k in range(K)]].to_numpy())


def test_both_kinds_of_member_occur(runs):
    _, _, out = runs
    retired = out["contact"].quantities["retired_time"].notna()
    assert 5 <= retired.sum() <= MEMBERS - 5, retired.sum()  # otherwise the comparisons below are empty
    assert out["never"].quantities["retired_time"].isna().all()


@pytest.mark.parametrize("retire", ["contact", "backward_whirl"])
def test_onsets_and_time_at_risk_are_the_full_runs_bit_for_bit(runs, retire):
    _, _, out = runs
    full, short = out["never"].quantities, out[retire].quantities
    for column in ("first_contact_time", "first_contact_time_after_burn_in", "contacted",
                   "contacted_after_burn_in", "status", "failure_time"):
        assert full[column].equals(short[column]), column
    assert np.array_equal(_firsts(full, "first_contact_time"), _firsts(short, "first_contact_time"), equal_nan=True)
    if retire == "backward_whirl":
        assert full["sustained_backward_whirl_time"].equals(short["sustained_backward_whirl_time"])
        assert np.array_equal(_firsts(full, "first_backward_whirl_time"),
                              _firsts(short, "first_backward_whirl_time"), equal_nan=True)
    # so the onset rate (events, exposure, burn-in, interval) is the full run's, bit for bit
    bounds = RunSettings(t_end=T_END, dt=1e-4, sub_windows=K).sub_window_bounds
    rows = [onset_rate(_firsts(t, "first_contact_time"), np.full(MEMBERS, T_END), bounds, 0.95, None, 20.0)[0]
            for t in (full, short)]
    assert rows[0].keys() == rows[1].keys()
    for key, value in rows[0].items():
        same = value == rows[1][key] or (isinstance(value, float) and math.isnan(value) and math.isnan(rows[1][key]))
        assert same, (key, value, rows[1][key])
    assert rows[0]["events"] > 0


def test_a_member_that_does_not_retire_is_the_full_run_in_every_column(runs):
    _, _, out = runs
    full, short = out["never"].quantities, out["contact"].quantities
    kept = short["retired_time"].isna().to_numpy()
    for column in full.columns:
        if column != "retired_time":
            assert full.loc[kept, column].equals(short.loc[kept, column]), column


def test_a_retired_member_stops_at_its_onset_and_gives_nothing_it_did_not_see(runs):
    _, _, out = runs
    short = out["contact"].quantities
    retired = short[short["retired_time"].notna()]
    # it retires at its first contact in the window: the onset the envelope asks for
    assert (retired["retired_time"] == retired["first_contact_time_after_burn_in"]).all()
    assert (retired["retired_time"] >= 20.0).all()
    for column in INCOMPLETE_WHEN_RETIRED:
        assert retired[column].isna().all(), column
    for k in range(K):  # shares of a sub-window it did not see to its end: missing
        end = (k + 1) * T_END / K
        unseen = retired["retired_time"] < end
        assert retired.loc[unseen, sub_window_column(k, "contact_share")].isna().all()
        assert retired.loc[~unseen, sub_window_column(k, "contact_share")].notna().all()
    # and it cost fewer steps than running to T
    assert out["contact"].steps["steps"].sum() < out["never"].steps["steps"].sum()


def test_a_continued_retiring_run_is_the_longer_retiring_run(runs):
    base, _, out = runs
    phases = replicate_phases(7, "retire", MEMBERS, T_END, base.excitation_collision_frequency)
    shorter = RunSettings(t_end=T_END / 2, dt=1e-4, stepping="adaptive", max_step=5e-3, sub_windows=K // 2,
                          burn_in=20.0, retire_at="contact")
    half = simulate_ensemble(base, phases, shorter, threads=1, keep_state=True)
    longer = continue_ensemble(half.state, phases, t_end=T_END, sub_windows=K, threads=1)
    direct = out["contact"].quantities
    pd.testing.assert_frame_equal(longer.quantities, direct, check_exact=True)


def test_what_cannot_retire_is_refused():
    with pytest.raises(ValueError, match="needs adaptive stepping"):
        RunSettings(t_end=10.0, dt=1e-4, stepping="fixed", retire_at="contact")
    with pytest.raises(ValueError, match="retire_at must be one of"):
        RunSettings(t_end=10.0, dt=1e-4, stepping="adaptive", retire_at="impact")
    old = RunSettings(t_end=10.0, dt=1e-4, burn_in=2.0, stepping="adaptive", sub_windows=2, retire_at="contact")
    new = RunSettings(t_end=20.0, dt=1e-4, burn_in=2.0, stepping="adaptive", sub_windows=4, retire_at="never")
    with pytest.raises(ValueError, match="retire_at"):
        check_continuable(old, new)
    check_continuable(old, RunSettings(t_end=20.0, dt=1e-4, burn_in=2.0, stepping="adaptive", sub_windows=4,
                                       retire_at="contact"))


def _schema_problem(quantities: pd.DataFrame, t_end: float, sub_windows: int, group: str = "envelope"):
    """:func:`result_problem` of a kernel's table, as the simulate stage checks a worker's part."""
    from pipeline.store.result_schema import ResultShape, result_problem

    rows = pd.DataFrame({"group": [group] * len(quantities)})
    table = pd.concat([rows, quantities], axis=1)
    shape = ResultShape(t_end, (t_end,), frozenset({group}), t_end / sub_windows, sub_windows)
    return result_problem(table, rows, shape)


def test_a_whirl_that_began_before_the_window_retires_only_after_the_windows_first_contact():
    # 58 rpm, a 6 s burn-in: most members whirl backward on the wall before the window opens; the
    # first backward-whirl state of the window came before its first contact, and retiring there
    # lost the window's contact (34 of 64 members read contacted_after_burn_in False)
    base = with_overrides(load_params("configs/bha.yaml"), {"operation.rpm": 58.0}, source="test")
    phases = replicate_phases(7, "retire", MEMBERS, 40.0, base.excitation_collision_frequency)
    out = {}
    for retire in ("never", "backward_whirl"):
        settings = RunSettings(t_end=40.0, dt=1e-4, stepping="adaptive", max_step=5e-3, sub_windows=4, burn_in=6.0,
                               retire_at=retire)
        out[retire] = simulate_ensemble(base, phases, settings, threads=1).quantities
    full, short = out["never"], out["backward_whirl"]
    assert short["retired_time"].notna().sum() >= MEMBERS // 2
    for column in ("contacted_after_burn_in", "first_contact_time_after_burn_in", "sustained_backward_whirl_time",
                   "first_contact_time", "status"):
        assert full[column].equals(short[column]), column
    retired = short[short["retired_time"].notna()]
    assert (retired["retired_time"] >= retired["first_contact_time_after_burn_in"]).all()
    assert _schema_problem(short, 40.0, 4) is None  # the kernel's own rows pass the results schema


def test_a_member_that_fails_where_it_first_touches_fails_and_does_not_retire():
    base = with_overrides(load_params("configs/bha.yaml"), {"operation.rpm": RPM}, source="test")
    phases = replicate_phases(7, "retire", MEMBERS, T_END, base.excitation_collision_frequency)
    # 1 um: a member whose first contact comes after the window opens fails at that very state
    # (the kernel had marked 13 of these 64 both failed and retired, which the schema refuses)
    settings = RunSettings(t_end=T_END, dt=1e-4, stepping="adaptive", max_step=5e-3, sub_windows=2, burn_in=20.0,
                           max_penetration=1e-6, retire_at="contact")
    table = simulate_ensemble(base, phases, settings, threads=1).quantities
    failed = table["status"].astype(str) != "ok"
    assert failed.sum() >= 10 and table["retired_time"].notna().sum() >= 5  # both kinds occur
    assert table.loc[failed, "retired_time"].isna().all()  # failure wins
    assert _schema_problem(table, T_END, 2) is None
