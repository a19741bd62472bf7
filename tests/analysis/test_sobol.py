"""Sobol indices of a stochastic simulator against known answers: the Ishigami function
(analytic indices), Ishigami plus noise of known variance (aleatory share), constant outputs."""

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from SALib.sample import sobol as sobol_sample
from SALib.test_functions import Ishigami

from pipeline.analysis import replicate_statistics, sobol_indices, sobol_table

A, B = 7.0, 0.1
NAMES = ["x1", "x2", "x3"]
PROBLEM = {"num_vars": 3, "names": NAMES, "bounds": [[-math.pi, math.pi]] * 3}


def ishigami_variances(a=A, b=B):
    """Analytic variance decomposition of Ishigami: V, V1, V2, V3 = 0, V13."""
    pi = math.pi
    total = a**2 / 8 + b * pi**4 / 5 + b**2 * pi**8 / 18 + 0.5
    v1 = 0.5 * (1 + b * pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * pi**8 * (1 / 18 - 1 / 50)
    return total, v1, v2, 0.0, v13


def analytic_indices():
    total, v1, v2, v3, v13 = ishigami_variances()
    first = np.array([v1, v2, v3]) / total
    total_effect = np.array([v1 + v13, v2, v13]) / total
    return first, total_effect


def test_analytic_reference_values():
    total, v1, v2, v3, v13 = ishigami_variances()
    assert total == pytest.approx(v1 + v2 + v3 + v13)  # the decomposition adds up
    assert total == pytest.approx(13.8445, abs=1e-4)
    first, total_effect = analytic_indices()
    np.testing.assert_allclose(first, [0.3139, 0.4424, 0.0], atol=1e-4)
    np.testing.assert_allclose(total_effect, [0.5576, 0.4424, 0.2437], atol=1e-4)


def design_frame(n_base, replicates, seed, noise_sd=0.0, noise_seed=0):
    """Results of SALib's first-order Sobol design on Ishigami, ``replicates`` members per row."""
    x = sobol_sample.sample(PROBLEM, n_base, calc_second_order=False, scramble=True, seed=seed)
    f = Ishigami.evaluate(x, A=A, B=B)
    n = len(f)
    frame = pd.DataFrame({
        "kind": "sensitivity",
        "scenario": "sensitivity",
        "sample_index": np.repeat(np.arange(n, dtype=np.int64), replicates),
        "replicate": np.tile(np.arange(replicates, dtype=np.int64), n),
        "status": "ok",
    })
    noise = np.random.default_rng(noise_seed).standard_normal(len(frame))
    frame["y"] = np.repeat(f, replicates) + noise_sd * noise
    return frame


@pytest.fixture(scope="module")
def ishigami_frame():
    return design_frame(2**12, 1, seed=7)


def test_ishigami_indices(ishigami_frame):
    table = sobol_indices(NAMES, ishigami_frame, "y", bootstrap=500)
    assert list(table.columns) == ["quantity", "parameter", "S1", "S1_conf", "ST", "ST_conf", "status",
                                   "aleatory_share", "n_base", "replicates", "n_failed"]
    first, total_effect = analytic_indices()
    assert table.parameter.tolist() == NAMES
    np.testing.assert_allclose(table.S1, first, atol=0.05)
    np.testing.assert_allclose(table.ST, total_effect, atol=0.05)
    assert (np.abs(table.S1 - first) <= 3 * table.S1_conf + 0.01).all()
    assert (table.status == "ok").all()
    assert (table.n_base == 2**12).all() and (table.replicates == 1).all() and (table.n_failed == 0).all()
    assert table.aleatory_share.isna().all()  # one replicate: E[Var(Y|X)] cannot be estimated


def test_row_order_does_not_matter_and_seed_zero_is_reproducible(ishigami_frame):
    reference = sobol_indices(NAMES, ishigami_frame, "y", bootstrap=200, seed=0)
    again = sobol_indices(NAMES, ishigami_frame, "y", bootstrap=200, seed=0)
    pd.testing.assert_frame_equal(reference, again)  # SALib alone would ignore seed 0
    shuffled = ishigami_frame.sample(frac=1.0, random_state=3)
    pd.testing.assert_frame_equal(sobol_indices(NAMES, shuffled, "y", bootstrap=200, seed=0), reference)


def test_failed_members_are_left_out_and_counted(ishigami_frame):
    failed = ishigami_frame.iloc[::5].copy()
    failed["replicate"] = 1
    failed["status"] = np.where(np.arange(len(failed)) % 2, "non_finite", "penetration")
    failed["y"] = 1e9
    with_failures = pd.concat([ishigami_frame, failed], ignore_index=True)
    clean = sobol_indices(NAMES, ishigami_frame, "y", bootstrap=200)
    table = sobol_indices(NAMES, with_failures, "y", bootstrap=200)
    pd.testing.assert_frame_equal(table[["S1", "S1_conf", "ST", "ST_conf"]], clean[["S1", "S1_conf", "ST", "ST_conf"]])
    assert (table.n_failed == len(failed)).all()
    assert (table.replicates == 2).all()


def test_aleatory_share_of_noisy_ishigami():
    sigma = 2.0
    frame = design_frame(2**10, 8, seed=11, noise_sd=sigma, noise_seed=5)
    table = sobol_indices(NAMES, frame, "y", bootstrap=200)
    total, *_ = ishigami_variances()
    expected = sigma**2 / (total + sigma**2)
    share = table.aleatory_share.iloc[0]
    assert share == pytest.approx(expected, rel=0.10)
    assert (table.aleatory_share == share).all()
    assert (table.replicates == 8).all() and (table.n_base == 2**10).all()
    # the indices are those of E[Y | X]: the noise averages out of the replicate means
    first, total_effect = analytic_indices()
    np.testing.assert_allclose(table.S1, first, atol=0.1)
    np.testing.assert_allclose(table.ST, total_effect, atol=0.1)


def test_replicate_statistics_by_hand():
    frame = pd.DataFrame({
        "sample_index": [1, 0, 2, 0, 1, 2],
        "replicate": [0, 1, 0, 0, 1, 1],
        "status": ["ok", "ok", "ok", "ok", "non_finite", "ok"],
        "y": [5.0, 3.0, True, 1.0, 1e9, False],
    })
    means, variances = replicate_statistics(frame, "y")
    np.testing.assert_allclose(means, [2.0, 5.0, 0.5])
    np.testing.assert_allclose(variances, [2.0, np.nan, 0.5])


def test_replicate_statistics_names_points_that_all_failed():
    frame = pd.DataFrame({"sample_index": [0, 1, 1, 2, 3], "replicate": [0, 0, 1, 0, 0],
                          "status": ["ok", "penetration", "non_finite", "ok", "non_finite"],
                          "y": [1.0, 2.0, 3.0, 4.0, 5.0]})
    with pytest.raises(ValueError, match=r"every replicate failed at sample indices \[1, 3\]"):
        replicate_statistics(frame, "y")


def test_replicate_statistics_rejects_gaps_and_nan():
    gap = pd.DataFrame({"sample_index": [0, 2], "replicate": 0, "status": "ok", "y": [1.0, 2.0]})
    with pytest.raises(ValueError, match=r"missing \[1\]"):
        replicate_statistics(gap, "y")
    nan = pd.DataFrame({"sample_index": [0, 1], "replicate": 0, "status": "ok", "y": [1.0, np.nan]})
    with pytest.raises(ValueError, match=r"sample indices \[1\]"):
        replicate_statistics(nan, "y")


def test_design_size_must_match_the_parameters(ishigami_frame):
    with pytest.raises(ValueError, match="multiple of D \\+ 2"):
        sobol_indices(NAMES + ["x4"], ishigami_frame, "y")


@pytest.mark.filterwarnings("error")
def test_constant_output_is_reported_not_nan():
    frame = design_frame(64, 2, seed=1)
    frame["zero"] = 0.0
    frame["contacted"] = False
    table = sobol_table(NAMES, frame, ["zero", "contacted"], bootstrap=100)
    assert len(table) == 6
    assert (table.status == "constant").all()
    for column in ["S1", "S1_conf", "ST", "ST_conf", "aleatory_share"]:
        assert table[column].notna().all()
        assert (table[column] == 0.0).all()


def test_constant_means_with_noise_give_aleatory_share_one():
    # Every design point's two replicates are +1 and -1: the mean is 0 everywhere, all of the
    # variance is aleatory.
    frame = design_frame(32, 2, seed=1)
    frame["y"] = np.where(frame.replicate == 0, 1.0, -1.0)
    table = sobol_indices(NAMES, frame, "y")
    assert (table.status == "constant").all()
    assert (table.ST == 0.0).all()
    n = len(frame)
    # within variance 2; total sample variance n / (n - 1): the share clips at 1
    assert table.aleatory_share.iloc[0] == pytest.approx(min(1.0, 2.0 / (n / (n - 1))))


def test_boolean_quantity_is_a_probability():
    frame = design_frame(2**10, 4, seed=3, noise_sd=3.0)
    frame["exceeds"] = frame.y > 5.0
    frame["exceeds_float"] = frame.exceeds.astype(float)
    table = sobol_table(NAMES, frame, ["exceeds", "exceeds_float"], bootstrap=100)
    as_bool, as_float = table[table.quantity == "exceeds"], table[table.quantity == "exceeds_float"]
    assert (as_bool.status == "ok").all()
    np.testing.assert_allclose(as_bool.S1, as_float.S1)
    np.testing.assert_allclose(as_bool.aleatory_share, as_float.aleatory_share)
    assert as_bool[["S1", "ST", "aleatory_share"]].notna().all().all()
    assert 0.0 < as_bool.aleatory_share.iloc[0] < 1.0
    # x2 drives the large values of Ishigami: it must matter for the exceedance too
    assert as_bool.set_index("parameter").ST["x2"] > 0.1


def test_warnings_free_on_ordinary_input(ishigami_frame):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sobol_indices(NAMES, ishigami_frame, "y", bootstrap=50)
