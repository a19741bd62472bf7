"""The rate envelope's rule (pipeline.analysis.envelope.rate_envelope) on constructed members.

What these protect: the rule is a replay (run round by round on only what it asked for, it
reaches the answer it reaches with every member at hand); a band of critical speed gives a rising
and a falling edge and the ranges between them; an undecided speed inside a range does not break
it but is named; an edge next to a speed with no rate to fit is bounded by it and not refined in
vain; edges that rise with the weight on bit beyond their intervals are marked; bad settings are
refused.
"""

import math
from functools import lru_cache

import numpy as np
import pytest

from benchmarks.edge_coverage import HORIZONS, SUB_WINDOW, first_matrix, onset_times
from pipeline.analysis.envelope.rate_envelope import (
    BOUNDED,
    RESOLVED,
    SAFE,
    UNDECIDED,
    UNSAFE,
    ranges,
    search_rate_envelope,
)
from pipeline.analysis.rates.settled import settled_rate
from pipeline.analysis.review.tables import _consistency

FIRST = HORIZONS.index(1600.0)
STUDY = dict(target=1.0, batch=16, max_replicates=64, horizons=HORIZONS, edge_resolution=0.5,
             edge_max_replicates=256, first_level=FIRST)


def reader(rate_of, seed=0, held=None):
    """(rpm, horizon, n, confidence) -> the settled reading of constructed members whose onset
    hazard is ``rate_of(rpm)`` per hour (``math.inf``: every member touches at once); with
    ``held`` (rpm -> (horizon, members)), None beyond what it holds."""
    @lru_cache(maxsize=None)
    def members(rpm):
        rate = rate_of(rpm)
        rng = np.random.default_rng([seed, int(rpm * 100)])
        if math.isinf(rate):
            return np.full(256, 1.0)
        return onset_times(rng, 256, HORIZONS[-1], lambda t: np.full_like(t, rate))

    def read(rpm, horizon, n, confidence):
        if held is not None:
            have = held.get(rpm, (0.0, 0))
            if horizon > have[0] or n > have[1]:
                return None
        b = np.arange(0.0, horizon + SUB_WINDOW / 2, SUB_WINDOW)
        return settled_rate(first_matrix(members(rpm)[:n], b), np.full(n, horizon), b, confidence)

    return read


LATTICE = [float(r) for r in range(36, 49)]


def loglinear(rpm):
    return math.exp(1.0 * (rpm - 41.6))


def test_the_rule_replays_round_by_round_to_the_answer_it_reaches_with_everything_held():
    whole = search_rate_envelope(LATTICE, reader(loglinear), **STUDY)
    assert whole.done
    held: dict[float, tuple[float, int]] = {}
    for _ in range(100):
        found = search_rate_envelope(LATTICE, reader(loglinear, held=held), **STUDY)
        if found.done:
            break
        for rpm, (horizon, members) in found.requests.items():
            before = held.get(rpm, (0.0, 0))
            held[rpm] = (max(before[0], horizon), max(before[1], members))
    assert found.done
    assert found.states == whole.states
    assert [(e.edge_rpm, e.edge_low, e.edge_high) for e in found.edges] == \
        [(e.edge_rpm, e.edge_low, e.edge_high) for e in whole.edges]
    # and it asked for no member it did not read
    assert held == {rpm: (HORIZONS[s.level], s.members) for rpm, s in whole.states.items()}


def test_one_crossing_is_one_edge_refined_to_the_resolution():
    found = search_rate_envelope(LATTICE, reader(loglinear), **STUDY)
    (edge,) = found.edges
    assert edge.status == RESOLVED and edge.fit.half_width <= 0.5
    assert edge.edge_low <= 41.6 <= edge.edge_high
    rows = ranges(found, LATTICE[0], LATTICE[-1])
    assert [r["kind"] for r in rows] == [SAFE, UNSAFE]
    assert rows[0]["open_below"] and rows[1]["open_above"]
    assert rows[0]["rpm_to"] == edge.edge_rpm and rows[0]["to_high"] == edge.edge_high


def test_a_band_of_critical_speed_gives_a_rising_and_a_falling_edge():
    def band(rpm):  # above the target between about 40.4 and 44.6 rpm
        return math.exp(1.0 * (2.1 - abs(rpm - 42.5)))

    found = search_rate_envelope(LATTICE, reader(band, seed=4), **STUDY)
    assert [e.side for e in found.edges] == ["rising", "falling"]
    rising, falling = found.edges
    assert rising.edge_low <= 40.4 <= rising.edge_high and falling.edge_low <= 44.6 <= falling.edge_high
    assert [r["kind"] for r in ranges(found, LATTICE[0], LATTICE[-1])] == [SAFE, UNSAFE, SAFE]


def test_an_undecided_speed_inside_a_range_is_named_and_does_not_break_it():
    def with_bump(rpm):  # safe everywhere below the edge but 38 rpm, which sits at the target
        return 1.0 if rpm == 38.0 else loglinear(rpm)

    found = search_rate_envelope(LATTICE, reader(with_bump, seed=2), **STUDY)
    points = {p.rpm: p for p in found.points}
    assert points[38.0].classification != SAFE
    safe = [r for r in ranges(found, LATTICE[0], LATTICE[-1]) if r["kind"] == SAFE]
    if points[38.0].classification == UNDECIDED:  # no confident crossing: one range, the speed named
        assert safe[0]["rpm_from"] == LATTICE[0] and "38 rpm undecided" in safe[0]["note"]
        assert not safe[0]["certain"]


def test_an_edge_beside_a_speed_without_a_rate_is_bounded_by_it_and_not_refined_in_vain():
    def step(rpm):  # 0.3 per hour up to 42 rpm, then every member touches at once
        return 0.3 if rpm <= 42.0 else math.inf

    found = search_rate_envelope(LATTICE, reader(step, seed=3), **STUDY)
    (edge,) = found.edges
    assert edge.status == BOUNDED and edge.edge_high == 43.0
    assert "43, 44" in edge.note and "no rate to fit" in edge.note
    beside = {p.rpm: p.state.members for p in found.points}
    assert beside[42.0] < STUDY["edge_max_replicates"]  # its budget was not spent


def test_an_edge_that_rises_with_the_weight_on_bit_beyond_its_intervals_is_marked():
    rows = [dict(candidate="a", event="contact", side="rising", weight_on_bit=w, edge_rpm=e, edge_low=e - 0.3,
                 edge_high=e + 0.3, note="") for w, e in ((10e3, 41.4), (20e3, 41.2), (30e3, 42.4))]
    marked = _consistency(rows)
    assert [r["consistent"] for r in marked] == [True, True, False]
    assert "more weight on bit lowers the stiffness" in marked[2]["note"]
    within = _consistency([{**rows[0]}, {**rows[1], "edge_rpm": 41.6, "edge_low": 41.3, "edge_high": 41.9}])
    assert all(r["consistent"] for r in within)  # a rise within the intervals is not a finding


@pytest.mark.parametrize("change, words", [
    ({"edge_resolution": 0.0}, "edge_resolution"),
    ({"edge_resolution": -1.0}, "edge_resolution"),
    ({"edge_max_replicates": 32}, "smaller than the first looks"),
    ({"target": 0.0}, "target"),
])
def test_bad_settings_are_refused(change, words):
    with pytest.raises(ValueError, match=words):
        search_rate_envelope(LATTICE, reader(loglinear), **{**STUDY, **change})
