"""The edge rule's interval on constructed rate curves (``benchmarks/edge_coverage.py``: the design
review's lattice, first looks, horizons and refinement, on members drawn from a known log-linear
hazard, settled or still rising for 800 s after the start-up).

What these protect: the edge's 95 % interval covers the true crossing in at least 93 of 100 seeds
and is refined to +-0.5 rpm in at least 90 of 100, for slopes of 0.7-1.2 per rpm, with and without
the start-up ramp; and each seed finds the one crossing there is, no spurious edge beside it."""

import pytest

from benchmarks.edge_coverage import RAMPS, SLOPES, outcomes

SEEDS = 100


@pytest.mark.parametrize("ramp", list(RAMPS))
@pytest.mark.parametrize("slope", SLOPES)
def test_the_edge_interval_covers_the_crossing_and_is_refined_to_the_resolution(slope, ramp):
    counts = outcomes(slope, ramp, SEEDS)
    assert counts["covers"] >= 93, counts
    assert counts["within"] >= 90, counts
    assert counts["one_edge"] == SEEDS, counts
