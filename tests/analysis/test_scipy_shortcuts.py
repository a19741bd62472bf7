"""The analysis calls three scipy.special functions where it called scipy.stats distributions
(the distributions' argument checks took most of the crossings' bootstrap and of the
stationarity tests). The numbers must be the ones scipy.stats gives, bit for bit, or every
analysis table would move: checked here on the values the analysis meets and at the ends of
the support, so that a scipy whose distributions compute otherwise is caught."""

import numpy as np
import pytest
from scipy import special, stats

from pipeline.analysis.rates import hazard
from pipeline.analysis.reproduction import crossing

RNG = np.random.default_rng(20261221)
STATISTICS = np.concatenate([RNG.exponential(3.0, 4000), RNG.exponential(300.0, 1000),
                             [0.0, 1e-300, 1e-12, 1e300, np.inf]])


def _bits(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("dfn, dfd", [(1, 1), (1, 30), (3, 7), (5, 200), (1, 399), (11, 12)])
def test_the_f_survival_function_is_scipy_stats_f_sf(dfn, dfd):
    assert np.array_equal(_bits([special.fdtrc(dfn, dfd, x) for x in STATISTICS]),
                          _bits([stats.f.sf(x, dfn, dfd) for x in STATISTICS]))


def test_the_chi_square_survival_function_is_scipy_stats_chi2_sf():
    assert np.array_equal(_bits([special.chdtrc(1, x) for x in STATISTICS]),
                          _bits([stats.chi2.sf(x, 1) for x in STATISTICS]))


def test_the_logistic_cdf_is_scipy_stats_logistic_cdf():
    eta = np.concatenate([RNG.normal(0.0, 30.0, 100_000), [0.0, -0.0, 700.0, -750.0, np.inf, -np.inf]])
    assert np.array_equal(_bits(special.expit(eta)), _bits(stats.logistic.cdf(eta)))


def test_the_modules_use_them():
    """The shortcuts are where the analysis computes (a revert to scipy.stats is fine: this only
    keeps the test above about the code that runs)."""
    import inspect

    assert "special.expit" in inspect.getsource(crossing._logistic_nll)
    assert "special.fdtrc" in inspect.getsource(hazard._hotelling_zero_mean_p_value)
