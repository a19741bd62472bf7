"""Subset simulation: unbiased on linear and nonlinear limit states with known P, a reported
c.o.v. and interval that match the spread over seeds, the batching contract with the limit state,
determinism, the plain-Monte-Carlo and never-fails edge cases, bad inputs, and the efficiency
against plain Monte Carlo at P = 1e-3."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import chi2, norm

from pipeline.execution.subset import (
    LEVEL_COLUMNS,
    SubsetResult,
    chain_correlation_factor,
    subset_search,
    subset_simulation,
)
from pipeline.analysis.rare_events.tables import ideal_realizations_ratio

SEEDS = 200  # runs per accuracy check: the coverage is then known to +- 0.02 (binomial s.e.)
N = 1000  # samples per level in the accuracy checks
P0 = 0.1


def linear(dimension, beta):
    """g(z) = beta - a.z with a = (1, ..., 1) / sqrt(d), |a| = 1: P(g <= 0) = Phi(-beta)."""
    a = np.full(dimension, 1.0 / math.sqrt(dimension))
    return lambda z: beta - z @ a


def runs(limit_state, dimension, seeds=SEEDS, **options):
    return [subset_simulation(limit_state, dimension, samples_per_level=N, p0=P0, seed=s, **options)
            for s in range(seeds)]


def spread(results, exact):
    """(mean estimate, its standard error over the seeds, empirical c.o.v., mean reported c.o.v.,
    coverage of the reported interval)."""
    est = np.array([r.probability for r in results])
    covered = np.mean([r.ci_low <= exact <= r.ci_high for r in results])
    return (est.mean(), est.std(ddof=1) / math.sqrt(len(est)), est.std(ddof=1) / est.mean(),
            np.mean([r.cov for r in results]), covered)


@pytest.mark.parametrize("dimension, seeds", [(50, SEEDS), (100, SEEDS // 2)])
def test_linear_limit_state_unbiased_with_honest_cov_and_interval(dimension, seeds):
    p = 1e-4
    beta = -norm.ppf(p)  # 3.719...
    results = runs(linear(dimension, beta), dimension, seeds=seeds)
    mean, se, empirical_cov, reported_cov, coverage = spread(results, p)
    print(f"\nd = {dimension}, {seeds} seeds, N = {N}: mean / exact = {mean / p:.4f} "
          f"(z = {(mean - p) / se:+.2f}), empirical c.o.v. {empirical_cov:.3f}, mean reported "
          f"{reported_cov:.3f} (ratio {empirical_cov / reported_cov:.2f}), coverage {coverage:.3f}")
    assert all(r.reached for r in results)
    assert abs(mean - p) <= 3 * se
    assert 1 / 1.5 <= empirical_cov / reported_cov <= 1.5
    assert coverage >= 0.85


@pytest.mark.parametrize("case", ["sphere", "series"])
def test_nonlinear_limit_states_with_known_answer(case):
    p = 1e-4
    if case == "sphere":  # g = r - |z|: P = P(|Z|^2 >= r^2) = chi2.sf(r^2, d)
        dimension = 10
        r = math.sqrt(chi2.isf(p, dimension))
        def limit_state(z):
            return r - np.linalg.norm(z, axis=1)
    else:  # a series system of two orthogonal linear modes: P = 1 - (1 - Phi(-beta))^2
        dimension = 20
        beta = -norm.ppf(1.0 - math.sqrt(1.0 - p))
        def limit_state(z):
            return beta - np.maximum(z[:, 0], z[:, 1])
    results = runs(limit_state, dimension, seeds=SEEDS // 2)
    mean, se, empirical_cov, reported_cov, coverage = spread(results, p)
    print(f"\n{case}: mean / exact = {mean / p:.4f} (z = {(mean - p) / se:+.2f}), c.o.v. empirical "
          f"{empirical_cov:.3f} vs reported {reported_cov:.3f}, coverage {coverage:.3f}")
    assert abs(mean - p) <= 3 * se
    assert 1 / 1.5 <= empirical_cov / reported_cov <= 1.5


class Recorder:
    """A linear limit state that records every batch it is called with."""

    def __init__(self, dimension, beta):
        self.g = linear(dimension, beta)
        self.batches = []

    def __call__(self, z):
        self.batches.append(z.copy())
        return self.g(z)


@pytest.mark.parametrize("n, p0", [(1000, 0.1), (400, 0.25)])
def test_limit_state_called_in_batches_only(n, p0):
    recorder = Recorder(30, -norm.ppf(1e-4))
    result = subset_simulation(recorder, 30, samples_per_level=n, p0=p0, seed=3)
    shapes = [b.shape for b in recorder.batches]
    n_chains, steps = round(n * p0), round(1 / p0) - 1
    mcmc_levels = len(result.levels) - 1
    assert mcmc_levels >= 2  # the check is about chains, so there must be some
    assert all(b.ndim == 2 and b.dtype == np.float64 for b in recorder.batches)
    assert shapes[0] == (n, 30)
    assert shapes[1:] == [(n_chains, 30)] * (mcmc_levels * steps)
    assert len(shapes) == 1 + mcmc_levels * steps
    assert result.evaluations == sum(s[0] for s in shapes) == n + mcmc_levels * n_chains * steps


def test_same_seed_same_bits_other_seed_other_estimate():
    g = linear(20, -norm.ppf(1e-4))
    first, again, other = (subset_simulation(g, 20, samples_per_level=500, seed=s) for s in (7, 7, 8))
    for name in ("probability", "cov", "ci_low", "ci_high", "evaluations", "bias_note", "reached"):
        assert getattr(first, name) == getattr(again, name)
    pd.testing.assert_frame_equal(first.to_frame(), again.to_frame(), check_exact=True)
    assert other.probability != first.probability


def test_failure_domain_reached_at_level_0_is_plain_monte_carlo():
    recorder = Recorder(5, norm.ppf(0.7))  # P = 0.3 > p0
    result = subset_simulation(recorder, 5, samples_per_level=N, p0=P0, seed=11)
    (z,) = recorder.batches  # one call
    fraction = float(np.mean(recorder.g(z) <= 0))
    assert result.reached and len(result.levels) == 1 and result.evaluations == N
    assert result.probability == fraction
    assert result.cov == pytest.approx(math.sqrt((1 - fraction) / (fraction * N)), rel=1e-12)
    assert result.ci_low < fraction < result.ci_high
    assert result.levels[0].threshold == 0.0 and result.levels[0].gamma == 0.0


def test_never_failing_limit_state_stops_at_max_levels_flagged():
    result = subset_simulation(lambda z: 1.0 + 0.0 * z[:, 0], 4, samples_per_level=200, p0=P0, seed=0, max_levels=3)
    assert not result.reached
    assert len(result.levels) == 3
    assert result.probability <= P0 ** 3 * (1 + 1e-12)
    assert result.ci_low == 0.0 and result.ci_high >= result.probability
    assert "not reached" in result.bias_note
    assert [lv.acceptance_rate for lv in result.levels[1:]] == [1.0, 1.0]  # every move stays in g <= 1
    assert result.evaluations == 200 + 2 * 180


def test_unreached_estimate_is_an_upper_bound():
    p = 1e-6  # needs 6 levels at p0 = 0.1; 3 give the estimate of P(g <= b_2) >> p
    result = subset_simulation(linear(10, -norm.ppf(p)), 10, samples_per_level=500, seed=1, max_levels=3)
    assert not result.reached and result.probability == pytest.approx(P0 ** 3)
    assert result.ci_high > p


def test_frame_has_one_row_per_level():
    result = subset_simulation(linear(10, -norm.ppf(1e-3)), 10, samples_per_level=500, seed=2)
    frame = result.to_frame()
    assert list(frame.columns) == LEVEL_COLUMNS and len(frame) == len(result.levels) >= 3
    assert frame["probability"].iloc[-1] == pytest.approx(result.probability, rel=1e-12)
    assert (frame["threshold"].iloc[:-1].diff().dropna() < 0).all()  # thresholds fall toward 0
    assert frame["threshold"].iloc[-1] == 0.0
    assert math.isnan(frame["acceptance_rate"].iloc[0]) and (frame["acceptance_rate"].iloc[1:] > 0).all()
    assert math.sqrt((frame["delta"] ** 2).sum()) == pytest.approx(result.cov)


def test_gamma_of_independent_and_frozen_chains():
    rng = np.random.default_rng(5)
    independent = rng.random((2000, 10)) < 0.1
    assert abs(chain_correlation_factor(independent)) < 0.1
    frozen = np.repeat(rng.random((2000, 1)) < 0.1, 10, axis=1)  # each chain never moves
    assert chain_correlation_factor(frozen) == pytest.approx(9.0)  # 1 + gamma = N_s
    assert chain_correlation_factor(np.ones((10, 10), dtype=bool)) == 0.0


def test_gamma_gives_the_variance_of_correlated_chains():
    # chains of a two-state Markov chain: keep the state with probability s, else draw it afresh
    # from Bernoulli(P); lag-k correlation s**k, so gamma = 2 sum_k (1 - k/N_s) s**k exactly
    p, s, n_chains, length, replications = 0.1, 0.6, 100, 10, 2000
    rng = np.random.default_rng(9)
    state = rng.random((replications, n_chains)) < p
    chains = [state]
    for _ in range(length - 1):
        keep = rng.random(state.shape) < s
        state = np.where(keep, state, rng.random(state.shape) < p)
        chains.append(state)
    indicator = np.stack(chains, axis=-1)  # (replications, N_c, N_s)
    exact = 2 * sum((1 - k / length) * s ** k for k in range(1, length))
    estimated = np.array([chain_correlation_factor(rep) for rep in indicator])
    assert estimated.mean() == pytest.approx(exact, rel=0.05)
    variance = indicator.mean(axis=(1, 2)).var(ddof=1)
    formula = p * (1 - p) / (n_chains * length) * (1 + exact)  # (delta P)^2 of Au and Beck eq. 27
    assert variance == pytest.approx(formula, rel=0.1)


@pytest.mark.parametrize("options, message", [
    ({"p0": 0.0}, "p0 must lie in"),
    ({"p0": 1.0}, "p0 must lie in"),
    ({"p0": 0.3}, "1/p0"),
    ({"samples_per_level": 1005}, "N p0"),
    ({"samples_per_level": 5, "p0": 0.1}, "N p0"),
    ({"samples_per_level": 1}, "samples_per_level"),
    ({"dimension": 0}, "dimension"),
    ({"max_levels": 0}, "max_levels"),
    ({"proposal_spread": 1.5}, "proposal_spread"),
])
def test_bad_options_are_refused(options, message):
    arguments = {"limit_state": linear(3, 2.0), "dimension": 3, "samples_per_level": 100} | options
    with pytest.raises(ValueError, match=message):
        subset_simulation(**arguments)


@pytest.mark.parametrize("limit_state, message", [
    (lambda z: z[:, :2].sum(axis=1, keepdims=True), "shape"),
    (lambda z: z[:-1, 0], "shape"),
    (lambda z: np.where(z[:, 0] > 1.5, np.nan, 3.0 - z[:, 0]), "NaN"),
])
def test_bad_limit_states_are_refused(limit_state, message):
    with pytest.raises(ValueError, match=message):
        subset_simulation(limit_state, 3, samples_per_level=100)


@pytest.mark.parametrize("options, message", [
    ({"samples_per_level": 1005}, "N p0"),
    ({"p0": 1.0}, "p0"),
    ({"dimension": 0}, "dimension"),
    ({"proposal_spread": 0.0}, "proposal_spread"),
    ({"confidence": 1.0}, "confidence"),
])
def test_the_generator_refuses_bad_options_when_made_not_when_first_advanced(options, message):
    arguments = {"dimension": 3, "samples_per_level": 100} | options
    with pytest.raises(ValueError, match=message):
        subset_search(**arguments)


def test_searches_in_lockstep_give_each_search_alone_bit_for_bit():
    """pipeline/execution/rare_events.py advances many repeats together, evaluating all their points in one call:
    each repeat's result must be the one it gives alone (its levels, estimate and evaluations),
    whichever searches stop first; a bad margin sent to one is refused naming its level."""
    dimension, beta = 8, -norm.ppf(2e-3)
    limit_state = linear(dimension, beta)
    seeds = [3, 4, 5, 6]
    alone = [subset_simulation(limit_state, dimension, samples_per_level=200, seed=s) for s in seeds]
    searches = {s: subset_search(dimension, samples_per_level=200, seed=s) for s in seeds}
    asked = {s: next(search) for s, search in searches.items()}
    together, calls = {}, 0
    while asked:
        points = np.concatenate([z for z, _ in asked.values()])
        margins = limit_state(points)
        calls += 1
        offset, still = 0, {}
        for s, (z, _) in asked.items():
            try:
                still[s] = searches[s].send(margins[offset:offset + len(z)])
            except StopIteration as done:
                together[s] = done.value
            offset += len(z)
        asked = still
    assert len({len(r.levels) for r in alone}) > 1  # seed 5 takes a level more: it runs on alone
    for s, result in zip(seeds, alone):
        assert together[s].to_frame().equals(result.to_frame())
        assert (together[s].probability, together[s].cov, together[s].evaluations) == \
               (result.probability, result.cov, result.evaluations)
    # one call per step of the longest search, not one per step of each
    assert calls == max(1 + (len(r.levels) - 1) * 9 for r in alone)
    search = subset_search(3, samples_per_level=100, seed=0)
    z, level = next(search)
    with pytest.raises(ValueError, match="level 0"):
        search.send(np.full(len(z), np.nan))


def test_efficiency_against_plain_monte_carlo_at_1e_3():
    p, dimension, seeds = 1e-3, 60, SEEDS // 2
    results = runs(linear(dimension, -norm.ppf(p)), dimension, seeds=seeds)
    mean, se, empirical_cov, reported_cov, coverage = spread(results, p)
    evaluations = np.mean([r.evaluations for r in results])
    n_mc_empirical = (1 - p) / (p * empirical_cov ** 2)
    n_mc_reported = np.mean([r.equivalent_monte_carlo_samples() for r in results])
    print(f"\nP = 1e-3, d = {dimension}, N = {N}, {seeds} seeds: {evaluations:.0f} evaluations, c.o.v. "
          f"empirical {empirical_cov:.3f} (reported {reported_cov:.3f}); plain Monte Carlo needs "
          f"{n_mc_empirical:.0f} samples for the empirical c.o.v. (ratio {n_mc_empirical / evaluations:.1f}) "
          f"and {n_mc_reported:.0f} for the reported one (ratio {n_mc_reported / evaluations:.1f})")
    assert abs(mean - p) <= 3 * se
    assert n_mc_empirical > 2 * evaluations  # subset simulation pays off already at 1e-3
    assert isinstance(results[0], SubsetResult)


def _ideal_subset_runs(p: float, p0: float, n: int, runs: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Subset simulation on Z > beta (P = p) with every level's samples drawn independently from
    the exact conditional distribution (the normal tail above beta - threshold) and the thresholds the sample
    p0-quantiles, as subset_simulation takes them: the estimates and the evaluations of each run."""
    rng = np.random.default_rng(seed)
    beta = -norm.ppf(p)
    seeds_per_level = int(round(n * p0))
    estimates, costs = np.empty(runs), np.empty(runs)
    for run in range(runs):
        z, product, cost = rng.standard_normal(n), 1.0, n
        while True:
            g = np.sort(beta - z)
            failures = int((g <= 0).sum())
            if failures >= seeds_per_level:
                estimates[run], costs[run] = product * failures / n, cost
                break
            threshold = 0.5 * (g[seeds_per_level - 1] + g[seeds_per_level])
            product *= p0
            # the next level: its seeds and n - seeds new independent draws with beta - z <= threshold
            z = np.concatenate([beta - g[:seeds_per_level],
                                # Z > a by inversion: isf(u sf(a)), u uniform
                                norm.isf(rng.random(n - seeds_per_level) * norm.sf(beta - threshold))])
            cost += n - seeds_per_level
    return estimates, costs


@pytest.mark.slow  # about 10 s of repeated ideal subset simulations
def test_ideal_ratio_formula_against_ideal_subset_simulation():
    """ideal_realizations_ratio against an independent simulation of ideal subset simulation
    (exact conditional sampling, by inversion of the normal tail), 2000 runs of N = 1000 (the squared c.o.v. known to about 3 %):
    away from a level boundary (P = 3e-4 at p0 = 0.1, last level 0.3; P = 1.5e-3 at p0 = 0.5,
    last level 0.77) the ratio of plain samples for the empirical c.o.v. to the mean evaluations
    agrees with the formula within 10 %. At P = 1e-3 = 0.1^3, on a boundary, the number of levels
    itself is random and the simulated ratio came out 4-12 % below the formula over seeds 17-19
    (asserted: not above it by more than 5 %)."""
    n, runs_ = 1000, 2000
    for p, p0 in ((3e-4, 0.1), (1.5e-3, 0.5), (1e-3, 0.1), (1e-3, 0.5)):
        estimates, costs = _ideal_subset_runs(p, p0, n, runs_, seed=17)
        empirical_cov = estimates.std(ddof=1) / estimates.mean()
        assert abs(estimates.mean() - p) <= 3 * estimates.std(ddof=1) / math.sqrt(runs_) + 0.01 * p
        empirical_ratio = (1 - p) / (p * empirical_cov ** 2) / costs.mean()
        print(f"P = {p:g}, p0 = {p0}: simulated {empirical_ratio:.1f}x, formula {ideal_realizations_ratio(p, p0):.1f}x")
        if p == 1e-3:
            assert empirical_ratio < 1.05 * ideal_realizations_ratio(p, p0)
        else:
            assert empirical_ratio == pytest.approx(ideal_realizations_ratio(p, p0), rel=0.10), (p, p0)


def test_ideal_ratio_bounds_the_gain_at_1e_3_below_20x():
    """The bound behind the small-probability cost target: at P = 1e-3 no p0 lets ideal subset simulation save
    20x. As p0 -> 1 the ratio tends to (1 - P) / (P (-ln P)(1 - ln P)) = 18.3 (N (-ln P) for the
    variance, N (1 - ln P) evaluations), and p0 = 1/2, the largest with an integer chain length
    1/p0, gives 18.2. At 1e-4 the bound is 75x for p0 = 0.1."""
    p = 1e-3
    assert ideal_realizations_ratio(p, 0.1) == pytest.approx(0.999 / (1e-3 * 27 * 2.8))  # 13.2: 3 levels
    ratios = {1 / m: ideal_realizations_ratio(p, 1 / m) for m in range(2, 51)}
    assert max(ratios.values()) < 20 and max(ratios, key=ratios.get) == 0.5
    limit = (1 - p) / (p * -math.log(p) * (1 - math.log(p)))
    assert ideal_realizations_ratio(p, 0.9999) == pytest.approx(limit, rel=0.01) and limit < 20
    assert ideal_realizations_ratio(1e-4, 0.1) > 20
    for probability, p0 in ((0.0, 0.1), (1e-3, 1.0), (math.nan, 0.1), (1e-3, math.nan), (1.0, 0.1), (-1e-3, 0.1)):
        assert math.isnan(ideal_realizations_ratio(probability, p0))
