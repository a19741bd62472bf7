"""The edge of a safe range (pipeline.analysis.envelope.edges): where a log-linear onset rate
crosses its target, with a profile-likelihood interval.

What these protect: on onsets drawn from a known log-linear rate the interval covers the true
crossing at about its level, and narrows with more member-hours; a falling edge is a rising one
mirrored; where a straight log-rate does not fit the points, the edge is read from the two beside
it; the narrowest reachable interval is the delta method's; bad inputs are refused by name.
"""

import math

import numpy as np
import pytest

from pipeline.analysis.envelope.edges import BASIS_LINE, BASIS_PAIR, FALLING, RISING, fit_edge
from pipeline.study.schema import STEEPEST_SLOPE, finest_half_width

RPM = np.array([40.0, 41.0, 42.0, 43.0])
EXPOSURE = np.array([60.0, 40.0, 25.0, 12.0])  # member-hours at risk: fewer where members touch sooner


def crossing_rates(crossing, slope=1.0):
    return np.exp(slope * (RPM - crossing))


@pytest.mark.parametrize("slope", [0.7, 1.2])
def test_the_interval_covers_the_true_crossing_at_its_level(slope):
    rng = np.random.default_rng(7)
    covers, widths = 0, []
    for _ in range(200):
        crossing = 41.0 + rng.random()
        fit = fit_edge(RPM, rng.poisson(EXPOSURE * crossing_rates(crossing, slope)), EXPOSURE, 1.0)
        covers += fit.edge_low <= crossing <= fit.edge_high
        widths.append(fit.half_width)
    # a 95 % interval: P(Binomial(200, 0.95) < 182) is under 1 %
    assert covers >= 182, covers
    assert np.median(widths) < 1.0


def test_an_edge_narrows_with_member_hours_and_recovers_a_noiseless_crossing():
    exact = fit_edge(RPM, np.round(1e4 * EXPOSURE * crossing_rates(41.37)), 1e4 * EXPOSURE, 1.0)
    assert exact.edge_rpm == pytest.approx(41.37, abs=0.01) and exact.basis == BASIS_LINE
    assert exact.slope_per_rpm == pytest.approx(1.0, abs=0.01)
    rough = fit_edge(RPM, np.round(EXPOSURE * crossing_rates(41.37)), EXPOSURE, 1.0)
    assert exact.half_width < rough.half_width / 10


def test_a_falling_edge_is_a_rising_one_mirrored():
    rng = np.random.default_rng(1)
    events = rng.poisson(EXPOSURE * crossing_rates(41.4))
    rising = fit_edge(RPM, events, EXPOSURE, 1.0, RISING)
    falling = fit_edge(100.0 - RPM[::-1], events[::-1], EXPOSURE[::-1], 1.0, FALLING)
    assert falling.edge_rpm == pytest.approx(100.0 - rising.edge_rpm, abs=1e-9)
    assert (falling.edge_low, falling.edge_high) == pytest.approx((100.0 - rising.edge_high, 100.0 - rising.edge_low))
    assert falling.slope_per_rpm == pytest.approx(-rising.slope_per_rpm)


def test_a_rate_that_bends_is_read_from_the_two_points_beside_the_crossing():
    # flat at 0.3 per hour up to 42 rpm, then a jump to 8 per hour: no straight line fits
    rates = np.array([0.3, 0.3, 0.3, 8.0])
    fit = fit_edge(RPM, np.round(50 * EXPOSURE * rates), 50 * EXPOSURE, 1.0)
    assert fit.basis == BASIS_PAIR and fit.rpm == (42.0, 43.0) and fit.lack_of_fit_p < 0.05
    # the log-rate interpolated between 42 and 43 crosses 1 per hour at 42 + ln(1/0.3) / ln(8/0.3)
    assert fit.edge_rpm == pytest.approx(42.0 + math.log(1 / 0.3) / math.log(8.0 / 0.3), abs=0.02)


def test_no_onset_at_all_puts_the_crossing_beyond_the_points():
    fit = fit_edge(RPM, np.zeros(4), EXPOSURE, 1.0)
    assert fit.open_high and fit.edge_high == RPM[-1]


def test_the_finest_half_width_is_the_delta_method_at_the_steepest_slope():
    # 256 members of 1600 s, the late half 800 s each at 1 per hour: 56.9 onsets at each of two speeds
    onsets = 256 * 800 / 3600
    assert finest_half_width(256, 1600.0, 1.0) == pytest.approx(1.959964 * math.sqrt(1 / (2 * onsets)) / STEEPEST_SLOPE,
                                                                rel=1e-6)
    assert finest_half_width(1024, 1600.0, 1.0) == pytest.approx(finest_half_width(256, 1600.0, 1.0) / 2)


@pytest.mark.parametrize("args, words", [
    (([40.0], [1], [1.0], 1.0), "at least two points"),
    (([41.0, 40.0], [1, 2], [1.0, 1.0], 1.0), "increasing"),
    (([40.0, 41.0], [1.5, 2], [1.0, 1.0], 1.0), "whole numbers"),
    (([40.0, 41.0], [-1, 2], [1.0, 1.0], 1.0), "whole numbers"),
    (([40.0, 41.0], [1, 2], [0.0, 1.0], 1.0), "time at risk"),
    (([40.0, 41.0], [1, 2], [1.0, 1.0], 0.0), "target"),
    (([40.0, 41.0], [1, 2], [1.0, np.inf], 1.0), "time at risk"),
])
def test_bad_inputs_are_refused(args, words):
    with pytest.raises(ValueError, match=words):
        fit_edge(*args)


def test_an_unknown_side_and_level_are_refused():
    with pytest.raises(ValueError, match="side"):
        fit_edge(RPM, [1, 2, 3, 4], EXPOSURE, 1.0, side="up")
    with pytest.raises(ValueError, match="confidence"):
        fit_edge(RPM, [1, 2, 3, 4], EXPOSURE, 1.0, confidence=1.0)
