"""Continuation of a kernel run: a run whose horizon is raised from its saved end state equals the
single long run, bit for bit, with fixed and with adaptive stepping: every quantity, every
sub-window, the step counts and the recorded trajectories. Members that fail, a horizon that is
no phase-switch time, phases that never switch, a chain of continuations and another thread
count are covered; continuations that cannot equal a long run are refused in one line."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.model.params import with_overrides
from pipeline.model.continuation import continue_ensemble
from pipeline.model.solver import RunSettings, simulate_ensemble
from pipeline.study.sampling import phases_from_seed

#: 33 members: one whole block of the fixed kernel and one padded one
MEMBERS = 33
RECORD = (0, 5, 32)


def _phases(params, t_end, members=MEMBERS, constant=False):
    f = params.excitation_collision_frequency
    if constant:  # one value each: the phase never switches
        return [phases_from_seed(2000 + i, 0.0, f)[:1] for i in range(members)]
    return [phases_from_seed(2000 + i, t_end, f) for i in range(members)]


def _settings(stepping, t_end, sub_windows, **options):
    return RunSettings(t_end=t_end, dt=1e-4, burn_in=1.0, stepping=stepping, sub_windows=sub_windows,
                       record_every=50, **options)


def _assert_same(continued, single):
    pd.testing.assert_frame_equal(continued.quantities, single.quantities, check_exact=True)
    pd.testing.assert_frame_equal(continued.steps, single.steps, check_exact=True)
    np.testing.assert_array_equal(continued.final_state, single.final_state)
    assert continued.trajectories.keys() == single.trajectories.keys()
    for i in single.trajectories:
        pd.testing.assert_frame_equal(continued.trajectories[i], single.trajectories[i], check_exact=True)


@pytest.mark.parametrize("stepping", ["fixed", "adaptive"])
@pytest.mark.parametrize("case", ["switching", "failing", "off-switch", "constant"])
def test_continued_run_equals_the_single_long_run(air, stepping, case):
    """2 s, continued to 3 s and then to 4 s (on two threads), against one run to 4 s.

    ``failing``: an 85 um penetration limit fails some members before the first horizon and some
    after it. ``off-switch``: f = 0.75 Hz puts the first horizon (2 s) and the
    second (3 s) inside a phase, so the adaptive kernel's last step before it is one the horizon
    shortened. ``constant``: one phase each, no switch at all."""
    params = with_overrides(air, {"operation.rpm": 55.0}, source="test")
    options = {}
    if case == "failing":
        # the start-up impacts at about 1.1 s penetrate 80-100 um: 85 um fails a few members there
        # and one later, so frozen members are continued from both sides of the first horizon
        options["max_penetration"] = 8.5e-5
    if case == "off-switch":
        params = with_overrides(params, {"excitation.collision_frequency": 0.75}, source="test")
    constant = case == "constant"
    first = simulate_ensemble(params, _phases(params, 2.0, constant=constant), _settings(stepping, 2.0, 2, **options),
                              record=RECORD, threads=1, keep_state=True)
    middle = continue_ensemble(first.state, _phases(params, 3.0, constant=constant), 3.0, threads=2, keep_state=True)
    continued = continue_ensemble(middle.state, _phases(params, 4.0, constant=constant), 4.0, threads=1)
    single = simulate_ensemble(params, _phases(params, 4.0, constant=constant), _settings(stepping, 4.0, 4, **options),
                               record=RECORD, threads=1)
    _assert_same(continued, single)
    table = single.quantities
    assert table["contacted"].sum() >= 5  # the case reaches the wall: contact accumulators matter
    if case == "failing":  # members fail in each part of the run, so frozen states are continued
        failure = table["failure_time"]
        assert (failure < 2.0).sum() >= 1 and (failure > 2.0).sum() >= 1, failure.describe()
    # the middle horizon's numbers are those of a single run to 3 s as well
    _assert_same(middle, simulate_ensemble(params, _phases(params, 3.0, constant=constant),
                                           _settings(stepping, 3.0, 3, **options), record=RECORD, threads=1))


def test_continuation_to_the_same_horizon_repeats_the_run(air):
    params = with_overrides(air, {"operation.rpm": 55.0}, source="test")
    first = simulate_ensemble(params, _phases(params, 2.0), _settings("fixed", 2.0, 2), record=RECORD, threads=1,
                              keep_state=True)
    _assert_same(continue_ensemble(first.state, _phases(params, 2.0), 2.0, threads=1), first)


@pytest.fixture(scope="module")
def kept(air):
    params = with_overrides(air, {"operation.rpm": 55.0}, source="test")
    result = simulate_ensemble(params, _phases(params, 2.0, members=4), _settings("fixed", 2.0, 2), threads=1,
                               keep_state=True)
    return params, result.state


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(t_end=1.0), "at least the earlier horizon 2 s"),
        (dict(t_end=float("nan")), "at least the earlier horizon"),
        (dict(t_end="3"), "at least the earlier horizon"),
        (dict(sub_windows=4), "keep the sub-window length (1 s)"),
        (dict(phases="other"), "member 0: its phases before 2 s differ"),
        (dict(phases="fewer"), "3 phase sequences for the 4 members"),
    ],
)
def test_a_continuation_that_cannot_equal_a_long_run_is_refused(kept, change, message):
    params, state = kept
    f = params.excitation_collision_frequency
    phases = [phases_from_seed(2000 + i, 3.0, f) for i in range(4)]
    if change.pop("phases", None) == "other":
        phases[0] = phases_from_seed(99, 3.0, f)
    elif "sub_windows" not in change and "t_end" not in change:
        phases = phases[:3]
    arguments = dict(t_end=3.0) | change
    with pytest.raises(ValueError) as error:
        continue_ensemble(state, phases, **arguments)
    assert message in str(error.value)
    assert "\n" not in str(error.value)
