"""The rpm bands of a severity curve (pipeline.analysis.rates.bands): two resonances give two
bands with their ends, a band at the lattice's edge is open, bands and safe intervals partition the
lattice, and bad inputs are refused."""

import numpy as np
import pytest

from pipeline.analysis.rates.bands import safe_intervals, unsafe_bands


def tight(rate):
    """A +-5 % interval about each rate."""
    return 0.95 * rate, 1.05 * rate


def test_two_critical_bands_come_back_with_their_ends():
    rpm = np.arange(30.0, 61.0)
    rate = np.full(rpm.size, 0.1)
    rate[(rpm >= 38) & (rpm <= 42)] = 10.0        # a resonance around 40 rpm
    rate[(rpm >= 54) & (rpm <= 56)] = 10.0        # and one around 55 rpm
    low, high = tight(rate)
    low[rpm == 43], high[rpm == 43] = 0.9, 1.2    # straddles the target: uncertain, not safe
    bands = unsafe_bands(rpm, low, high, target=1.0)
    assert len(bands) == 2
    first, second = bands
    assert (first["low"], first["high"], first["low_bound"], first["high_bound"]) == (38.0, 43.0, 37.0, 44.0)
    assert not first["certain"] and not first["open_low"] and not first["open_high"]
    assert (second["low"], second["high"], second["low_bound"], second["high_bound"]) == (54.0, 56.0, 53.0, 57.0)
    assert second["certain"]
    safe = safe_intervals(rpm, low, high, target=1.0)
    assert [(s["low"], s["high"]) for s in safe] == [(30.0, 37.0), (44.0, 53.0), (57.0, 60.0)]
    assert safe[0]["open_low"] and safe[0]["low_bound"] is None and safe[0]["high_bound"] == 38.0
    assert safe[-1]["open_high"] and safe[-1]["high_bound"] is None


def test_a_band_at_the_lattice_edge_is_open_and_a_monotone_curve_gives_one_band():
    rpm = np.arange(30.0, 61.0)
    rate = np.where(rpm <= 32, 5.0, 0.1)
    (band,) = unsafe_bands(rpm, *tight(rate), target=1.0)
    assert band["open_low"] and band["low_bound"] is None and band["low"] == 30.0
    assert band["high"] == 32.0 and band["high_bound"] == 33.0 and not band["open_high"]
    rising = 0.1 * np.exp((rpm - 30.0) / 5.0)      # crosses 1.0 per hour between 41 and 42 rpm
    (band,) = unsafe_bands(rpm, *tight(rising), target=1.0)
    low, high = tight(rising)
    first_not_safe = rpm[high > 1.0][0]
    assert band["low"] == first_not_safe and band["low_bound"] == first_not_safe - 1.0
    assert band["high"] == 60.0 and band["open_high"] and band["high_bound"] is None
    # a rate exactly at the target is safe; every point safe: no band at all
    assert unsafe_bands(rpm, np.zeros(rpm.size), np.ones(rpm.size), target=1.0) == []


def test_bands_and_safe_intervals_partition_the_lattice():
    rng = np.random.default_rng(61)
    rpm = np.sort(rng.uniform(20.0, 80.0, size=50))
    centre = rng.lognormal(0.0, 1.0, size=50)
    low, high = centre * 0.7, centre * 1.4
    high[rng.uniform(size=50) < 0.1] = np.nan       # an unknown bound: not safe
    runs = unsafe_bands(rpm, low, high, 1.0) + safe_intervals(rpm, low, high, 1.0)
    covered = sorted(x for run in runs for x in rpm[(rpm >= run["low"]) & (rpm <= run["high"])])
    np.testing.assert_array_equal(covered, rpm)


@pytest.mark.parametrize("rpm, low, high, target, name", [
    ([1.0, 0.5], [0.0, 0.0], [1.0, 1.0], 1.0, "rpm"),
    ([1.0, 2.0], [0.0, 2.0], [1.0, 1.0], 1.0, "ci_low"),
    ([1.0, 2.0], [0.0, 0.0], [1.0, 1.0], -1.0, "target"),
])
def test_bad_inputs_are_refused_naming_the_argument(rpm, low, high, target, name):
    with pytest.raises(ValueError, match=name):
        unsafe_bands(rpm, low, high, target)
