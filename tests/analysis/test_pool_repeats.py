"""Independent repeats of a rare-event estimator: the pooled estimate is their
mean, its c.o.v. and interval the wider of the repeats' spread and the within-run c.o.v.

Checked against what could be false: the formulas against a direct computation; the coverage of
the interval over many constructed studies whose repeats scatter five times more than each
repeat reports (the f = 0.2 Hz situation, where the within-run c.o.v. alone covers far less
often); and subset simulation on a linear limit state with a known answer, whose pooled interval
holds the exact probability."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from pipeline.analysis.rare_events.tables import pool_repeats
from pipeline.execution.subset import subset_simulation


def test_pooled_numbers_against_a_direct_computation():
    p = np.array([4.4e-5, 1.28e-4, 3.4e-5, 4.0e-5])
    delta = np.array([0.33, 0.30, 0.35, 0.37])
    out = pool_repeats(p, delta, 0.95)
    mean = p.mean()
    within = math.sqrt(np.sum((delta * p) ** 2)) / (4 * mean)
    between = p.std(ddof=1) / (2 * mean)
    assert out["probability"] == pytest.approx(mean, rel=1e-15)
    assert out["within_cov"] == pytest.approx(within, rel=1e-12)
    assert out["repeat_cov"] == pytest.approx(between, rel=1e-12)
    assert out["repeat_spread"] == pytest.approx(p.std(ddof=1) / mean, rel=1e-12)
    assert out["cov"] == max(out["within_cov"], out["repeat_cov"]) and out["cov_source"] == "repeats"
    # the spread's interval: lognormal with Student's t of 3 degrees of freedom, here the wider
    width = math.exp(stats.t.ppf(0.975, 3) * math.sqrt(math.log(1 + between ** 2)))
    assert out["ci_low"] == pytest.approx(mean / width, rel=1e-12)
    assert out["ci_high"] == pytest.approx(mean * width, rel=1e-12)
    assert (out["repeats"], out["repeat_min"], out["repeat_max"]) == (4, p.min(), p.max())


def test_identical_repeats_fall_back_on_the_within_run_cov():
    out = pool_repeats([1e-3, 1e-3, 1e-3], [0.2, 0.2, 0.2])
    assert out["repeat_cov"] == 0.0 and out["cov_source"] == "within-run"
    assert out["cov"] == pytest.approx(0.2 / math.sqrt(3), rel=1e-12)
    assert out["ci_low"] < 1e-3 < out["ci_high"]


def test_zero_estimates_have_no_cov():
    out = pool_repeats([0.0, 0.0], [math.nan, math.nan])
    assert out["probability"] == 0.0 and math.isnan(out["cov"]) and out["ci_high"] == 0.0


@pytest.mark.parametrize("probabilities, covs", [([1e-4], [0.3]), ([1e-4, 2e-4], [0.3]), ([[1e-4, 2e-4]], [[0.3, 0.3]])])
def test_fewer_than_two_repeats_or_mismatched_shapes_are_refused(probabilities, covs):
    with pytest.raises(ValueError, match="two or more repeats"):
        pool_repeats(probabilities, covs)


@pytest.mark.parametrize("true_cov, reported, nominal", [
    (0.4, 0.1, 0.93),  # the f = 0.2 Hz spread over 40 seeds (0.38), reported four times too small
    (1.0, 0.2, 0.88),  # a heavy tail: the mean of 8 skewed repeats covers a little less than 95 %
])
def test_the_interval_covers_when_the_within_run_cov_understates(true_cov, reported, nominal):
    """2,000 constructed studies of 8 repeats each, every repeat lognormal with mean P = 1e-4 and
    a true c.o.v. ``true_cov`` but reporting ``reported``: the within-run interval alone misses
    P more often than not (coverage 0.34-0.40 measured), the pooled one (the wider) covers it at
    0.95 (c.o.v. 0.4) and 0.90 (c.o.v. 1.0)."""
    rng = np.random.default_rng(24)
    truth, R, studies = 1e-4, 8, 2000
    sigma = math.sqrt(math.log(1 + true_cov ** 2))
    covered = within_covered = 0
    for _ in range(studies):
        p = truth * rng.lognormal(-sigma ** 2 / 2, sigma, R)  # mean truth: an unbiased estimator
        out = pool_repeats(p, np.full(R, reported))
        covered += out["ci_low"] <= truth <= out["ci_high"]
        spread = math.exp(stats.norm.ppf(0.975) * math.sqrt(math.log(1 + out["within_cov"] ** 2)))
        within_covered += out["probability"] / spread <= truth <= out["probability"] * spread
    assert covered / studies >= nominal
    assert within_covered / studies <= 0.5


def test_subset_simulation_repeats_hold_the_exact_probability():
    """Linear limit state g = beta - z_1 in 6 standard-normal dimensions, P = Phi(-beta) = 1e-5:
    the mean of 8 repeats lies within its interval of the truth, and every repeat is a repeat
    (distinct seeds, distinct estimates)."""
    beta = stats.norm.isf(1e-5)
    runs = [subset_simulation(lambda z: beta - z[:, 0], 6, samples_per_level=500, p0=0.1, seed=100 + k)
            for k in range(8)]
    out = pool_repeats([r.probability for r in runs], [r.cov for r in runs])
    assert len({r.probability for r in runs}) == 8
    assert out["ci_low"] <= 1e-5 <= out["ci_high"]
    assert abs(out["probability"] - 1e-5) <= 3 * out["cov"] * out["probability"]
