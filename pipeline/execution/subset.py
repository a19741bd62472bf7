"""Subset simulation: a small failure probability P(g(Z) <= 0), Z ~ N(0, I_d), from few runs.

:func:`subset_simulation` estimates the probability of a rare failure of an expensive, batched
limit state (Au and Beck 2001) and returns a :class:`SubsetResult` with the estimate, its
coefficient of variation, an interval, the levels it passed and the number of evaluations spent.

The limit state ``limit_state(Z) -> g`` takes an (n, d) float64 array of standard normal points
and returns their (n,) float64 margins; g <= 0 is a failure. It is called in large batches only:
level 0 once with all N samples, and each later level advances its N p0 Markov chains in lockstep,
one call of N p0 rows per chain step (never one call per sample). A NaN margin (a simulation that
failed to run) is refused with a ValueError: whether it is a failure, a safe run or must be rerun
is the caller's physics, so the caller maps NaN to a number before returning.

The algorithm, as decided here:

- **Levels.** Level 0 draws N points from N(0, I). A level whose samples contain at least
  N p0 failures (equivalently, whose p0-quantile of g is <= 0) is the last one:
  P = p0**j * (fraction of level j with g <= 0). Otherwise its threshold b_j is the midpoint of
  the (N p0)-th and (N p0 + 1)-th smallest g, so that exactly N p0 samples lie in
  {g <= b_j} for a continuous g, and P(g <= b_j | previous level) is estimated by p0.
- **Seeds.** The N p0 samples with the smallest g, ordered by a stable sort on (g, index in the
  level), start the chains of the next level; with ties in g the index decides, so the choice,
  and the level's indicator used for gamma, are deterministic.
- **Chains.** 1/p0 must be an integer (p0 in {0.5, 0.25, 0.2, 0.1, 0.05, ...}): each level has
  N p0 chains of length 1/p0, the seed being the chain's first state; N p0 (1/p0 - 1) new
  evaluations per level in 1/p0 - 1 calls of N p0 rows.
- **Kernel.** Conditional sampling in standard normal space (Papaioannou, Betz, Zwirglmaier and
  Straub 2015, the preconditioned Crank-Nicolson move): z' = rho z + sigma xi, xi ~ N(0, I),
  rho = sqrt(1 - sigma**2), which is reversible with respect to N(0, I); z' is accepted iff
  g(z') <= b_j, else the chain stays. The acceptance needs no random number, so each level's
  randomness is its proposals alone, drawn from child j of ``SeedSequence(seed).spawn(max_levels)``
  (child 0: the level-0 sample).
- **Adaptation of sigma** (the aCS rule of Papaioannou et al. with one adaptation per level):
  level 1 uses ``proposal_spread``; after level j >= 1 with acceptance rate a_j,
  log sigma_{j+1} = log sigma_j + (a_j - 0.44) / sqrt(j), clipped to [0.01, 1]. It depends only
  on the acceptance rates, hence on the seed.
- **C.o.v.** (Au and Beck 2001, eqs. 27-30): delta_0^2 = (1 - P_0) / (P_0 N),
  delta_j^2 = (1 - P_j) / (P_j N) (1 + gamma_j) with
  gamma_j = 2 sum_{k=1}^{N_s - 1} (1 - k / N_s) rho_j(k), rho_j(k) = R_j(k) / R_j(0), the
  autocorrelation of the indicator I(sample j is in the next domain) along the chains of length
  N_s = 1/p0, R_j(k) = sum_chains sum_{t} I_t I_{t+k} / (N - k N_c) - P_j^2, R_j(0) =
  P_j (1 - P_j); delta^2 = sum_j delta_j^2 (the levels taken as uncorrelated, which Au and Beck
  note makes it a slight underestimate).
- **Interval.** Lognormal: [P / exp(z s), P exp(z s)], s^2 = ln(1 + delta^2), z the normal
  quantile. P is a product of level estimates, so ln P is a sum of level terms and is closer to
  normal than P, and the interval stays positive where a normal one with delta ~ 0.3-0.5 would
  reach below zero.
- **Not reached.** If ``max_levels`` levels pass without reaching g <= 0, ``reached`` is False and
  ``probability`` is p0**max_levels, the estimate of P(g <= b_last), an upper-level estimate
  (P(F) <= P(g <= b_last) since b_last > 0); ``ci_low`` is then 0 and ``ci_high`` that estimate's
  upper limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Generator

import numpy as np
import pandas as pd
from scipy.stats import norm

#: The acceptance rate the proposal spread is steered toward: the aCS target of Papaioannou et
#: al. (2015), the optimum of a random-walk Metropolis in one dimension (Roberts and Rosenthal).
TARGET_ACCEPTANCE = 0.44
#: The bounds of the proposal spread sigma: 1 is an independent draw from N(0, I) (rho = 0);
#: below 0.01 a chain would barely move (rho > 0.99995), so the adaptation stops there.
MIN_SPREAD = 0.01
MAX_SPREAD = 1.0
#: Relative tolerance of the integer checks on N p0 and 1/p0 (they are floats: 0.1 * 1000 is
#: 100.00000000000001 in binary floating point).
INTEGER_TOLERANCE = 1e-9

LEVEL_COLUMNS = ["level", "threshold", "conditional_probability", "acceptance_rate", "n_samples", "gamma",
                 "proposal_spread", "delta", "probability"]


@dataclass(frozen=True)
class SubsetLevel:
    """One level of a subset simulation.

    Attributes
    ----------
    threshold : float
        b_j, the level's threshold on g (its samples in {g <= b_j} seed the next level); 0.0 for
        the last level of a run that reached the failure domain.
    acceptance_rate : float
        Fraction of the level's proposals accepted; NaN for level 0 (plain Monte Carlo).
    conditional_probability : float
        P_j, the estimate of P(g <= b_j | g <= b_{j-1}): p0 for an intermediate level, the
        fraction with g <= 0 for the last one.
    n_samples : int
        N, the samples of the level (seeds included).
    gamma : float
        The chain correlation factor gamma_j of Au and Beck (2001, eq. 29); 0 for level 0.
    proposal_spread : float
        sigma of the level's proposal z' = sqrt(1 - sigma^2) z + sigma xi; NaN for level 0.
    """

    threshold: float
    acceptance_rate: float
    conditional_probability: float
    n_samples: int
    gamma: float
    proposal_spread: float = float("nan")

    @property
    def delta(self) -> float:
        """The c.o.v. delta_j of the level's P_j: sqrt((1 - P_j) / (P_j N) (1 + gamma_j))."""
        p = self.conditional_probability
        return math.sqrt(max((1.0 - p) / (p * self.n_samples) * (1.0 + self.gamma), 0.0))


@dataclass(frozen=True)
class SubsetResult:
    """The estimate of a subset simulation and how it was reached.

    Attributes
    ----------
    probability : float
        The estimate of P(g(Z) <= 0), prod_j P_j (p0**max_levels, an upper-level estimate, when
        ``reached`` is False).
    cov : float
        Its coefficient of variation, sqrt(sum_j delta_j^2) (Au and Beck 2001).
    ci_low, ci_high : float
        The lognormal interval [P / exp(z s), P exp(z s)], s^2 = ln(1 + cov^2), at
        ``confidence``; [0, P exp(z s)] when ``reached`` is False.
    levels : tuple of SubsetLevel
        The levels, level 0 first.
    evaluations : int
        Limit-state evaluations spent (rows passed to the limit state).
    bias_note : str
        The estimator's known bias at this number of levels.
    reached : bool
        False if ``max_levels`` levels passed before the failure domain was reached.
    confidence : float
        The level of the interval.
    """

    probability: float
    cov: float
    ci_low: float
    ci_high: float
    levels: tuple[SubsetLevel, ...]
    evaluations: int
    bias_note: str
    reached: bool
    confidence: float = 0.95

    def equivalent_monte_carlo_samples(self) -> float:
        """Plain Monte Carlo samples giving the same c.o.v.: (1 - P) / (P cov^2)."""
        return equivalent_monte_carlo_samples(self.probability, self.cov)

    def to_frame(self) -> pd.DataFrame:
        """One row per level: ``LEVEL_COLUMNS``, ``probability`` the running product of the P_j.

        Returns
        -------
        pandas.DataFrame
            Shape (len(levels), len(LEVEL_COLUMNS)).
        """
        running = np.cumprod([lv.conditional_probability for lv in self.levels])
        rows = [{"level": j, "threshold": lv.threshold, "conditional_probability": lv.conditional_probability,
                 "acceptance_rate": lv.acceptance_rate, "n_samples": lv.n_samples, "gamma": lv.gamma,
                 "proposal_spread": lv.proposal_spread, "delta": lv.delta, "probability": running[j]}
                for j, lv in enumerate(self.levels)]
        return pd.DataFrame(rows, columns=LEVEL_COLUMNS)


def equivalent_monte_carlo_samples(probability: float, cov: float) -> float:
    """Plain Monte Carlo samples whose estimate of ``probability`` has the coefficient of
    variation ``cov``: the binomial c.o.v. sqrt((1 - p) / (n p)) solved for n (inf for cov = 0,
    NaN without a positive probability)."""
    if not probability > 0:
        return math.nan
    return (1.0 - probability) / (probability * cov ** 2) if cov > 0 else math.inf


def _as_integer(value: float, what: str) -> int:
    """``value`` as an int, or a ValueError saying that ``what`` is not an integer."""
    nearest = round(value)
    if abs(value - nearest) > INTEGER_TOLERANCE * max(1.0, abs(value)):
        raise ValueError(f"{what} must be an integer, got {value!r}")
    return int(nearest)


def _checked(margins, z: np.ndarray, level: int) -> np.ndarray:
    """The margins of the points ``z`` of ``level`` as float64, refused (ValueError) when their
    shape is not (n,) or one is NaN."""
    g = np.asarray(margins, dtype=np.float64)
    if g.shape != (z.shape[0],):
        raise ValueError(f"limit_state must return an array of shape ({z.shape[0]},) for {z.shape[0]} points "
                         f"(level {level}), got shape {g.shape}")
    bad = np.isnan(g)
    if bad.any():
        raise ValueError(f"limit_state returned NaN for {int(bad.sum())} of {g.size} points at level {level}; "
                         "map failed simulations to a margin (e.g. -inf for a failure) before returning")
    return g


def chain_correlation_factor(indicator: np.ndarray) -> float:
    """gamma of Au and Beck (2001, eqs. 27-29) from the indicator along the chains.

    Parameters
    ----------
    indicator : numpy.ndarray
        Shape (N_c, N_s): I(sample in the next domain) of chain c at step t, the seed at t = 0.

    Returns
    -------
    float
        gamma = 2 sum_{k=1}^{N_s-1} (1 - k / N_s) R(k) / R(0), with R(0) = P (1 - P) and
        R(k) = sum_c sum_{t=0}^{N_s-1-k} I_{c,t} I_{c,t+k} / (N - k N_c) - P^2; 0 when
        P (1 - P) = 0 or N_s = 1.
    """
    ind = np.asarray(indicator, dtype=np.float64)
    n_chains, length = ind.shape
    n = n_chains * length
    p = ind.mean()
    r0 = p * (1.0 - p)
    if r0 <= 0.0 or length < 2:
        return 0.0
    gamma = 0.0
    for k in range(1, length):
        rk = float(np.sum(ind[:, :length - k] * ind[:, k:])) / (n - k * n_chains) - p * p
        gamma += 2.0 * (1.0 - k / length) * rk / r0
    return float(gamma)


def _interval(probability: float, cov: float, confidence: float) -> tuple[float, float]:
    """The lognormal interval of ``probability`` with c.o.v. ``cov``: (low, high)."""
    z = norm.ppf(0.5 + confidence / 2.0)
    s = math.sqrt(math.log1p(cov ** 2))
    return probability * math.exp(-z * s), probability * math.exp(z * s)


def _bias_note(deltas: list[float], n: int, reached: bool) -> str:
    """The sentence on the bias for levels of c.o.v. ``deltas`` and N = ``n`` samples each."""
    pairs = (sum(deltas) ** 2 - sum(d * d for d in deltas)) / 2.0  # sum_{i<j} delta_i delta_j
    text = (f"{len(deltas)} level(s) of N = {n}: the estimator is asymptotically unbiased with a bias "
            f"O(1/N) from the correlation of the level estimates and the random thresholds (Au and Beck "
            f"2001); |bias| / P <= sum_(i<j) delta_i delta_j = {pairs:.3g} to first order in 1/N"
            + (", 0 for a single level." if len(deltas) == 1 else "."))
    if not reached:
        text += " The failure domain was not reached: P is the estimate of P(g <= b_last), an upper bound."
    return text


def subset_simulation(
    limit_state: Callable[[np.ndarray], np.ndarray],
    dimension: int,
    samples_per_level: int = 2000,
    p0: float = 0.1,
    seed: int = 0,
    max_levels: int = 10,
    proposal_spread: float = 0.6,  # the aCS starting value (lambda = 0.6, Papaioannou et al. 2015)
    confidence: float = 0.95,
) -> SubsetResult:
    """Estimate P(g(Z) <= 0), Z ~ N(0, I_d), by subset simulation (Au and Beck 2001).

    Parameters
    ----------
    limit_state : callable
        ``limit_state(Z) -> g``: Z of shape (n, d) float64, g of shape (n,) float64, g <= 0 a
        failure; no NaN (a ValueError). Called once with N rows, then with N p0 rows per chain step.
    dimension : int
        d >= 1.
    samples_per_level : int
        N >= 2, the samples of every level.
    p0 : float
        The conditional probability of the intermediate levels, in (0, 1) with 1/p0 and N p0
        integers (N p0 >= 1).
    seed : int
        Seed of the ``SeedSequence`` whose ``max_levels`` children draw the levels.
    max_levels : int
        Most levels simulated, level 0 included (>= 1).
    proposal_spread : float
        sigma in (0, 1] of the first MCMC level's proposal, adapted afterwards (module docstring).
    confidence : float
        The level of the interval, in (0, 1).

    Returns
    -------
    SubsetResult
        A pure function of (limit_state, seed, options).
    """
    search = subset_search(dimension, samples_per_level, p0, seed, max_levels, proposal_spread, confidence)
    z, level = next(search)
    while True:
        try:
            z, level = search.send(limit_state(z))  # z is the search's copy; it checks the margins
        except StopIteration as done:
            return done.value


def subset_search(
    dimension: int,
    samples_per_level: int = 2000,
    p0: float = 0.1,
    seed: int = 0,
    max_levels: int = 10,
    proposal_spread: float = 0.6,
    confidence: float = 0.95,
) -> Generator[tuple[np.ndarray, int], np.ndarray, SubsetResult]:
    """:func:`subset_simulation` for a caller that evaluates the points of many searches together
    (pipeline/execution/rare_events.py runs a scenario's repeats in lockstep, one batch of kernel runs per step).

    The generator yields ``(Z, level)``, the next points to evaluate ((n, d) float64, a copy) and
    their level, and is sent their margins g ((n,) float64, checked as :func:`subset_simulation`
    checks them); it returns the :class:`SubsetResult` (``StopIteration.value``). The options are
    :func:`subset_simulation`'s, checked at once; the same margins give the same result, bit for
    bit, however the points were batched.
    """
    if int(dimension) != dimension or dimension < 1:
        raise ValueError(f"dimension must be an integer >= 1, got {dimension!r}")
    if int(samples_per_level) != samples_per_level or samples_per_level < 2:
        raise ValueError(f"samples_per_level must be an integer >= 2, got {samples_per_level!r}")
    if not 0.0 < p0 < 1.0:
        raise ValueError(f"p0 must lie in (0, 1), got {p0!r}")
    if int(max_levels) != max_levels or max_levels < 1:
        raise ValueError(f"max_levels must be an integer >= 1, got {max_levels!r}")
    if not 0.0 < proposal_spread <= MAX_SPREAD:
        raise ValueError(f"proposal_spread must lie in (0, 1], got {proposal_spread!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    d, n = int(dimension), int(samples_per_level)
    length = _as_integer(1.0 / p0, f"1/p0 (the chain length; p0 = {p0!r})")
    n_chains = _as_integer(n * p0, f"N p0 (the number of chains; N = {n}, p0 = {p0!r})")
    if n_chains < 1:
        raise ValueError(f"N p0 must be >= 1, got N = {n}, p0 = {p0!r}")
    p0 = 1.0 / length  # exactly the p0 the layout realizes

    return _search(d, n, length, n_chains, p0, seed, max_levels, proposal_spread, confidence)


def _search(d: int, n: int, length: int, n_chains: int, p0: float, seed: int, max_levels: int,
            proposal_spread: float, confidence: float) -> Generator[tuple[np.ndarray, int], np.ndarray, SubsetResult]:
    """The levels of :func:`subset_search`, its options checked: N = ``n`` samples per level in
    ``n_chains`` chains of ``length`` (p0 = 1 / length)."""
    children = np.random.SeedSequence(seed).spawn(int(max_levels))
    z = np.random.default_rng(children[0]).standard_normal((n, d))
    g = _checked((yield z.copy(), 0), z, 0)
    evaluations = n
    from_chains = False  # whether the current level's samples are N_c chains of length N_s (not level 0)
    acceptance, spread = float("nan"), float("nan")
    next_spread = float(proposal_spread)
    levels: list[SubsetLevel] = []
    reached = False
    for j in range(int(max_levels)):
        order = np.argsort(g, kind="stable")  # by g, ties by index in the level
        failed = g <= 0.0
        if failed.sum() >= n_chains:  # the p0-quantile is <= 0: the last level
            p_j = float(failed.mean())
            in_next = failed
            threshold = 0.0
            reached = True
        else:
            threshold = 0.5 * (g[order[n_chains - 1]] + g[order[n_chains]])
            p_j = p0
            in_next = np.zeros(n, dtype=bool)
            in_next[order[:n_chains]] = True
        gamma = chain_correlation_factor(in_next.reshape(n_chains, length)) if from_chains else 0.0
        levels.append(SubsetLevel(threshold=float(threshold), acceptance_rate=acceptance,
                                  conditional_probability=p_j, n_samples=n, gamma=gamma, proposal_spread=spread))
        if reached or j == max_levels - 1:
            break
        # the next level: N p0 chains of length 1/p0 from the seeds, advanced in lockstep
        seeds = order[:n_chains]
        spread = next_spread
        rho = math.sqrt(1.0 - spread ** 2)
        rng = np.random.default_rng(children[j + 1])
        states = np.empty((n_chains, length, d))
        margins = np.empty((n_chains, length))
        states[:, 0], margins[:, 0] = z[seeds], g[seeds]
        accepted = 0
        for t in range(1, length):
            current = states[:, t - 1]
            proposal = rho * current + spread * rng.standard_normal((n_chains, d))
            g_new = _checked((yield proposal.copy(), j + 1), proposal, j + 1)
            evaluations += n_chains
            take = g_new <= threshold
            accepted += int(take.sum())
            states[:, t] = np.where(take[:, None], proposal, current)
            margins[:, t] = np.where(take, g_new, margins[:, t - 1])
        acceptance = accepted / (n_chains * (length - 1))
        # aCS with one adaptation per level (j + 1 = the number of MCMC levels run so far)
        next_spread = float(np.clip(spread * math.exp((acceptance - TARGET_ACCEPTANCE) / math.sqrt(j + 1)),
                                    MIN_SPREAD, MAX_SPREAD))
        z, g = states.reshape(n, d), margins.reshape(n)  # chain-major: index = chain * (1/p0) + step
        from_chains = True

    probability = float(np.prod([lv.conditional_probability for lv in levels]))
    deltas = [lv.delta for lv in levels]
    cov = math.sqrt(sum(dl * dl for dl in deltas))
    low, high = _interval(probability, cov, confidence)
    if not reached:
        low = 0.0
    return SubsetResult(probability=probability, cov=cov, ci_low=low, ci_high=high, levels=tuple(levels),
                        evaluations=evaluations, bias_note=_bias_note(deltas, n, reached), reached=reached,
                        confidence=confidence)
