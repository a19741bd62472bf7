"""Paired comparison statistics (pipeline.analysis.review.paired): Newcombe's paired interval
against a published example, coverage of every interval by simulation, the gain of pairing over
independent samples, and bad inputs refused."""

import math

import numpy as np
import pytest

from pipeline.analysis.review.paired import (
    MIN_PAIRS_FOR_BOOTSTRAP,
    independent_difference_interval,
    paired_difference_interval,
    paired_median_difference,
)


def pairs_from_table(both, candidate_only, baseline_only, neither, seed=0):
    """0/1 outcome arrays (candidate, baseline) holding the given paired 2x2 table, shuffled."""
    candidate = np.array([1] * both + [1] * candidate_only + [0] * baseline_only + [0] * neither, dtype=float)
    baseline = np.array([1] * both + [0] * candidate_only + [1] * baseline_only + [0] * neither, dtype=float)
    order = np.random.default_rng(seed).permutation(candidate.size)
    return candidate[order], baseline[order]


def joint_cell_probabilities(p_candidate, p_baseline, correlation):
    """P(both), P(candidate only), P(baseline only), P(neither) of two Bernoulli variables with
    the given marginals and correlation coefficient."""
    spread = math.sqrt(p_candidate * (1 - p_candidate) * p_baseline * (1 - p_baseline))
    both = p_candidate * p_baseline + correlation * spread
    cells = np.array([both, p_candidate - both, p_baseline - both, 1 - p_candidate - p_baseline + both])
    assert (cells >= 0).all(), "these marginals cannot have this correlation"
    return cells


def paired_bernoulli(p_candidate, p_baseline, correlation, studies, pairs, seed):
    """``studies`` x ``pairs`` correlated 0/1 outcomes of both designs (common random numbers)."""
    rng = np.random.default_rng(seed)
    cell = rng.choice(4, size=(studies, pairs), p=joint_cell_probabilities(p_candidate, p_baseline, correlation))
    candidate = np.isin(cell, (0, 1)).astype(float)   # cells 0 (both) and 1 (candidate only)
    baseline = np.isin(cell, (0, 2)).astype(float)    # cells 0 (both) and 2 (baseline only)
    return candidate, baseline


# --------------------------------------------------------------------------------------------
# paired_difference_interval
# --------------------------------------------------------------------------------------------


def test_published_example_complete_response_before_and_after_consolidation():
    # Cavo et al. (2012) as analysed by Fagerland, Lydersen & Laake (2017), chapter 8: 59 both,
    # 6 before only, 16 after only, 80 neither; Newcombe square-and-add (method 10, with
    # Newcombe's continuity-corrected phi) estimate -0.0621, 95% CI -0.1186 to -0.0046 (as the
    # book's R package contingencytables prints it in its tests/testthat/test-ch8.R)
    candidate, baseline = pairs_from_table(59, 6, 16, 80)
    result = paired_difference_interval(candidate, baseline, 0.95, phi_continuity_correction=True)
    assert result.difference == pytest.approx(-0.0621, abs=5e-5)
    assert result.ci_low == pytest.approx(-0.1186, abs=5e-5)
    assert result.ci_high == pytest.approx(-0.0046, abs=5e-5)
    assert (result.n_pairs, result.discordant_candidate_only, result.discordant_baseline_only) == (161, 6, 16)
    assert result.p_candidate == pytest.approx(65 / 161)
    assert result.p_baseline == pytest.approx(75 / 161)


def test_cross_check_against_the_statsmodels_development_example():
    # the example of statsmodels' confint_proportions_paired(method="newcomb") (development
    # branch, no release yet; value as quoted by projects that check against it): table
    # [[10, 5], [2, 20]] -> [-0.0643926050711, 0.2211160178958]
    candidate, baseline = pairs_from_table(10, 5, 2, 20)
    result = paired_difference_interval(candidate, baseline, phi_continuity_correction=True)
    assert result.ci_low == pytest.approx(-0.0643926050711, abs=1e-9)
    assert result.ci_high == pytest.approx(0.2211160178958, abs=1e-9)


def test_the_default_uncorrected_phi_gives_a_narrower_interval_inside_the_corrected_one():
    # AD - BC = 4624 > N/2 there, so the plain phi is larger than the corrected one
    candidate, baseline = pairs_from_table(59, 6, 16, 80)
    plain = paired_difference_interval(candidate, baseline)
    corrected = paired_difference_interval(candidate, baseline, phi_continuity_correction=True)
    assert corrected.ci_low < plain.ci_low <= plain.difference <= plain.ci_high < corrected.ci_high


def test_nan_drops_the_pair_and_counts_are_reported():
    candidate, baseline = pairs_from_table(12, 7, 3, 40, seed=1)
    reference = paired_difference_interval(candidate, baseline)
    with_gaps_c = np.concatenate([candidate, [np.nan, 1.0, np.nan]])
    with_gaps_b = np.concatenate([baseline, [0.0, np.nan, np.nan]])
    assert paired_difference_interval(with_gaps_c, with_gaps_b) == reference
    assert reference.n_pairs == 62
    assert reference.difference == pytest.approx((7 - 3) / 62)


def test_no_complete_pair_gives_nan():
    result = paired_difference_interval([np.nan, 1.0, np.nan], [0.0, np.nan, np.nan])
    assert result.n_pairs == 0
    assert all(math.isnan(v) for v in (result.p_candidate, result.difference, result.ci_low, result.ci_high))
    assert paired_difference_interval([], []).n_pairs == 0


@pytest.mark.parametrize("p_candidate, p_baseline, correlation", [
    (0.10, 0.10, 0.5),
    (0.05, 0.10, 0.6),
    (0.30, 0.20, 0.3),
    (0.50, 0.50, 0.0),
    (0.20, 0.22, 0.9),   # nearly the same design: what common random numbers are for
    (0.02, 0.03, 0.7),
])
def test_coverage_of_the_paired_interval(p_candidate, p_baseline, correlation):
    # 2000 simulated studies of 400 pairs; binomial standard error of the coverage ~0.005
    candidate, baseline = paired_bernoulli(p_candidate, p_baseline, correlation, studies=2000, pairs=400, seed=7)
    truth = p_candidate - p_baseline
    covered = [(r := paired_difference_interval(c, b)).ci_low <= truth <= r.ci_high
               for c, b in zip(candidate, baseline)]
    coverage = float(np.mean(covered))
    print(f"paired Newcombe coverage p=({p_candidate}, {p_baseline}) rho={correlation}: {coverage:.4f}")
    assert coverage >= 0.93


def test_pairing_narrows_the_interval_when_outcomes_are_positively_correlated():
    candidate, baseline = paired_bernoulli(0.15, 0.18, 0.7, studies=50, pairs=400, seed=11)
    for c, b in zip(candidate, baseline):
        paired = paired_difference_interval(c, b)
        independent = independent_difference_interval(c, b)
        assert paired.difference == pytest.approx(independent.difference)
        assert paired.ci_high - paired.ci_low < 0.75 * (independent.ci_high - independent.ci_low)


@pytest.mark.parametrize("table", [
    (25, 25, 25, 25),   # AD - BC = 0: uncorrelated
    (0, 0, 9, 31),      # candidate never sees the event: a zero marginal, phi set to 0
    (0, 40, 0, 0),      # candidate always, baseline never
])
def test_pairing_changes_nothing_when_phi_is_zero(table):
    candidate, baseline = pairs_from_table(*table)
    paired = paired_difference_interval(candidate, baseline)
    independent = independent_difference_interval(candidate, baseline)
    assert paired.ci_low == pytest.approx(independent.ci_low, abs=1e-14)
    assert paired.ci_high == pytest.approx(independent.ci_high, abs=1e-14)


def test_independent_samples_may_differ_in_length_and_drop_their_own_nan():
    result = independent_difference_interval([1, 0, 0, np.nan], [1, 1, 0, 0, 0, 1])
    assert (result.n_candidate, result.n_baseline) == (3, 6)
    assert result.difference == pytest.approx(1 / 3 - 1 / 2)
    assert result.ci_low < result.difference < result.ci_high
    assert math.isnan(independent_difference_interval([np.nan], [1, 0]).ci_low)


@pytest.mark.parametrize("corrected", [False, True])
def test_every_small_table_gives_an_interval_around_the_difference_within_minus_one_to_one(corrected):
    for n in range(1, 9):
        for both in range(n + 1):
            for candidate_only in range(n + 1 - both):
                for baseline_only in range(n + 1 - both - candidate_only):
                    table = (both, candidate_only, baseline_only, n - both - candidate_only - baseline_only)
                    r = paired_difference_interval(*pairs_from_table(*table), phi_continuity_correction=corrected)
                    assert -1.0 <= r.ci_low <= r.difference <= r.ci_high <= 1.0, table
                    if corrected:   # the corrected phi is < 1 even when every pair agrees
                        assert r.ci_high > r.ci_low, table


def rare_discordance_coverage(cells, pairs, corrected, studies=2000, seed=7):
    """Coverage when the candidate changes the outcome of few replicates: ``cells`` are the
    probabilities of (both, candidate only, baseline only, neither)."""
    counts = np.random.default_rng(seed).multinomial(pairs, cells, size=studies)
    truth = cells[1] - cells[2]
    covered = [(r := paired_difference_interval(*pairs_from_table(*table), phi_continuity_correction=corrected))
               .ci_low <= truth <= r.ci_high for table in counts]
    return float(np.mean(covered))


# nearly identical designs, the regime common random numbers are for: 400 pairs, the candidate
# turns 0.4 % (about 1.6 pairs a study) from non-event to event, p near 0.5 where the two Wilson
# intervals are nearly symmetric
RARE_DISCORDANCE = np.array([0.5, 0.004, 0.0, 0.496])


def test_the_corrected_phi_covers_when_discordant_pairs_are_rare():
    coverage = rare_discordance_coverage(RARE_DISCORDANCE, 400, corrected=True)
    print(f"rare discordance, corrected phi: {coverage:.4f}")
    assert coverage >= 0.95


@pytest.mark.xfail(strict=True, reason="known limitation of the default (uncorrected) phi: with few discordant "
                                       "pairs phi is near 1 and the interval collapses (measured coverage ~0.80)")
def test_the_uncorrected_phi_covers_when_discordant_pairs_are_rare():
    coverage = rare_discordance_coverage(RARE_DISCORDANCE, 400, corrected=False)
    print(f"rare discordance, uncorrected phi: {coverage:.4f}")
    assert coverage >= 0.93


def test_the_uncorrected_phi_gives_zero_width_when_every_pair_agrees_at_one_half():
    # phi = 1 exactly and the two Wilson intervals are symmetric about 1/2: [0, 0]
    plain = paired_difference_interval(*pairs_from_table(20, 0, 0, 20))
    assert plain.ci_low == pytest.approx(0.0, abs=1e-15) and plain.ci_high == pytest.approx(0.0, abs=1e-15)
    corrected = paired_difference_interval(*pairs_from_table(20, 0, 0, 20), phi_continuity_correction=True)
    assert corrected.ci_low < -0.01 and corrected.ci_high > 0.01


@pytest.mark.parametrize("candidate, baseline, message", [
    ([0, 1, 1], [0, 1], "equal lengths"),
    ([0, 2, 1], [0, 1, 1], "only 0, 1 or NaN"),
    ([0, 0.5, 1], [0, 1, 1], "only 0, 1 or NaN"),
    ([0, 1, 1], [0, -1, 1], "only 0, 1 or NaN"),
    ([[0, 1]], [[0, 1]], "1-D"),
])
def test_paired_difference_refuses_bad_outcomes(candidate, baseline, message):
    with pytest.raises(ValueError, match=message):
        paired_difference_interval(candidate, baseline)


@pytest.mark.parametrize("confidence", [0.0, 1.0, 1.5, -0.1, float("nan")])
def test_difference_intervals_refuse_a_confidence_outside_zero_one(confidence):
    with pytest.raises(ValueError, match="confidence"):
        paired_difference_interval([0, 1], [1, 1], confidence)
    with pytest.raises(ValueError, match="confidence"):
        independent_difference_interval([0, 1], [1, 1], confidence)


def test_independent_difference_refuses_bad_outcomes():
    with pytest.raises(ValueError, match="only 0, 1 or NaN"):
        independent_difference_interval([0, 3], [1, 1])


# --------------------------------------------------------------------------------------------
# paired_median_difference
# --------------------------------------------------------------------------------------------


def test_coverage_of_the_median_difference_on_shifted_lognormals():
    # baseline exp(0.5 Z1), candidate 0.3 + exp(0.5 Z2) with corr(Z1, Z2) = 0.8: both medians
    # are known (exp(0) = 1 and 1.3), so the true difference is exactly the shift 0.3
    shift, log_sd, correlation = 0.3, 0.5, 0.8
    rng = np.random.default_rng(3)
    covered = []
    for study in range(300):
        z_baseline, noise = rng.standard_normal((2, 200))
        z_candidate = correlation * z_baseline + math.sqrt(1 - correlation**2) * noise
        result = paired_median_difference(shift + np.exp(log_sd * z_candidate), np.exp(log_sd * z_baseline),
                                          seed=study)
        covered.append(result.ci_low <= shift <= result.ci_high)
    coverage = float(np.mean(covered))
    print(f"median-difference percentile bootstrap coverage: {coverage:.4f}")
    assert coverage >= 0.90


def test_median_difference_estimate_drops_nan_pairs_and_is_reproducible():
    rng = np.random.default_rng(5)
    candidate, baseline = rng.normal(2.0, 1.0, 60), rng.normal(1.0, 1.0, 60)
    candidate[3], baseline[10] = np.nan, np.nan
    result = paired_median_difference(candidate, baseline, seed=4)
    keep = ~(np.isnan(candidate) | np.isnan(baseline))
    assert result.n_pairs == 58
    assert result.median_candidate == pytest.approx(np.median(candidate[keep]))
    assert result.difference == pytest.approx(np.median(candidate[keep]) - np.median(baseline[keep]))
    assert result.ci_low < result.ci_high
    assert paired_median_difference(candidate, baseline, seed=4) == result
    assert paired_median_difference(candidate, baseline, seed=5) != result


def test_median_difference_has_no_interval_below_the_minimum_pairs():
    values = np.arange(MIN_PAIRS_FOR_BOOTSTRAP - 1, dtype=float)
    result = paired_median_difference(values + 1.0, values)
    assert result.difference == pytest.approx(1.0)
    assert math.isnan(result.ci_low) and math.isnan(result.ci_high)
    noisy = np.random.default_rng(8).normal(size=(2, MIN_PAIRS_FOR_BOOTSTRAP))
    assert not math.isnan(paired_median_difference(noisy[0] + 1.0, noisy[1]).ci_low)


def test_median_difference_has_no_interval_when_the_bootstrap_is_degenerate():
    constant = paired_median_difference(np.full(30, 2.0), np.full(30, 1.0))
    assert constant.difference == 1.0 and math.isnan(constant.ci_low)
    # one odd value among 21: no resample can move either median off the tied value
    candidate, baseline = np.full(21, 1.0), np.full(21, 2.0)
    candidate[0], baseline[5] = 9.0, -4.0
    tied = paired_median_difference(candidate, baseline)
    assert tied.difference == -1.0 and math.isnan(tied.ci_low) and math.isnan(tied.ci_high)
    # every pair differs by exactly the same amount: each resample gives that difference
    values = np.random.default_rng(9).normal(size=40)
    shifted = paired_median_difference(values + 0.5, values)
    assert shifted.difference == pytest.approx(0.5) and math.isnan(shifted.ci_low)


def test_median_difference_with_no_complete_pair():
    result = paired_median_difference([np.nan, 1.0], [2.0, np.nan])
    assert result.n_pairs == 0 and math.isnan(result.difference)


@pytest.mark.parametrize("kwargs, message", [
    (dict(candidate=[1.0, 2.0], baseline=[1.0]), "equal lengths"),
    (dict(candidate=[1.0, np.inf], baseline=[1.0, 2.0]), "finite"),
    (dict(candidate=[1.0, 2.0], baseline=[1.0, 2.0], confidence=1.0), "confidence"),
    (dict(candidate=[1.0, 2.0], baseline=[1.0, 2.0], n_resamples=0), "n_resamples"),
    (dict(candidate=[[1.0, 2.0]], baseline=[[1.0, 2.0]]), "1-D"),
])
def test_median_difference_refuses_bad_inputs(kwargs, message):
    with pytest.raises(ValueError, match=message):
        paired_median_difference(**kwargs)
