"""Convergence tables: the interval shrinks like 1/sqrt(n), subsets are the right members and
design rows, and the target check estimates the needed size."""

import math

import numpy as np
import pandas as pd
import pytest
from SALib.analyze import sobol as salib_sobol
from SALib.sample import sobol as sobol_sample
from SALib.test_functions import Ishigami
from scipy.stats import norm

from pipeline.analysis import (
    default_sizes,
    meets_target,
    probability_convergence,
    scenario_probabilities,
    sobol_convergence,
    sobol_indices,
)
from pipeline.analysis.sobol import salib_seed

Z95 = norm.ppf(0.975)
NAMES = ["x1", "x2", "x3"]


def bernoulli_frame(p=0.3, members=1024, seed=4, scenario="air"):
    contacted = np.random.default_rng(seed).random(members) < p
    return pd.DataFrame({"kind": "scenario", "scenario": scenario, "sample_index": -1,
                         "replicate": np.arange(members, dtype=np.int64), "status": "ok",
                         "contacted": contacted, "contacted_after_burn_in": contacted,
                         "backward_whirl": False, "rolling": False})


def test_default_sizes():
    assert default_sizes(100) == [8, 16, 32, 64, 100]
    assert default_sizes(64) == [8, 16, 32, 64]
    assert default_sizes(5) == [5]


def test_half_width_shrinks_like_one_over_sqrt_n():
    frame = bernoulli_frame()
    table = probability_convergence(frame, "contact")
    assert table.sample_size.tolist() == [8, 16, 32, 64, 128, 256, 512, 1024]
    assert (np.diff(table.half_width) < 0).all()
    large = table[table.sample_size >= 64]
    # for large n the Wilson half-width is close to the Wald one, z sqrt(p (1 - p) / n)
    wald = Z95 * np.sqrt(large.estimate * (1 - large.estimate) / large.sample_size)
    np.testing.assert_allclose(large.half_width, wald, rtol=0.05)
    slope = np.polyfit(np.log(large.sample_size), np.log(large.half_width), 1)[0]
    assert slope == pytest.approx(-0.5, abs=0.1)
    full = table.iloc[-1]
    reference = scenario_probabilities(frame)
    reference = reference[reference.event == "contact"].iloc[0]
    for column in ["estimate", "ci_low", "ci_high", "half_width"]:
        assert full[column] == pytest.approx(reference[column])
    assert full.estimate == pytest.approx(0.3, abs=0.05)


def test_subsets_are_the_first_replicates_and_count_failures():
    # The event happens only in replicates 8..15, and replicates 2 and 3 failed; rows shuffled.
    frame = pd.DataFrame({"kind": "scenario", "scenario": "mud", "sample_index": -1,
                          "replicate": np.arange(16), "status": ["ok"] * 16, "contacted": np.arange(16) >= 8})
    frame.loc[[2, 3], "status"] = "non_finite"
    frame.loc[[2, 3], "contacted"] = True
    frame = frame.sample(frac=1.0, random_state=1)
    table = probability_convergence(frame, "contact", sizes=[4, 8, 16, 99]).set_index("sample_size")
    assert table.index.tolist() == [4, 8, 16]  # 99 > M is skipped
    assert table.loc[4, "trials"] == 2 and table.loc[4, "n_failed"] == 2
    assert table.loc[8, "estimate"] == 0.0 and table.loc[8, "trials"] == 6
    assert table.loc[16, "estimate"] == pytest.approx(8 / 14)


def test_unknown_event():
    with pytest.raises(KeyError, match="unknown event"):
        probability_convergence(bernoulli_frame(), "touchdown")


def test_meets_target_for_probabilities():
    table = probability_convergence(bernoulli_frame(), "contact")
    loose = meets_target(table, 0.05)
    assert len(loose) == 1
    assert bool(loose.meets_target.iloc[0])
    assert loose.sample_size.iloc[0] == 1024
    assert loose.estimate.iloc[0] == "P(contact) in air"
    assert loose.value.iloc[0] == pytest.approx(table.estimate.iloc[-1])
    strict = meets_target(table, 0.01).iloc[0]
    assert not strict.meets_target
    p = table.estimate.iloc[-1]
    assert strict.needed_size == pytest.approx(Z95**2 * p * (1 - p) / 0.01**2, rel=0.15)
    assert strict.needed_size > 1024
    assert strict.statement.startswith("M = 1024 gives a 95 % half-width of")
    assert "> target 0.01" in strict.statement and f"about {int(strict.needed_size)} needed" in strict.statement
    # the scenario table itself (no sample_size column) works too
    direct = meets_target(scenario_probabilities(bernoulli_frame()), 0.01)
    contact = direct[direct.event == "contact"].iloc[0]
    assert contact.sample_size == 1024 and contact.needed_size == strict.needed_size


@pytest.fixture(scope="module")
def ishigami_design():
    problem = {"num_vars": 3, "names": NAMES, "bounds": [[-math.pi, math.pi]] * 3}
    x = sobol_sample.sample(problem, 256, calc_second_order=False, scramble=True, seed=2)
    y = Ishigami.evaluate(x)
    n, replicates = len(y), 2
    rng = np.random.default_rng(0)
    frame = pd.DataFrame({"kind": "sensitivity", "scenario": "sensitivity",
                          "sample_index": np.repeat(np.arange(n, dtype=np.int64), replicates),
                          "replicate": np.tile(np.arange(replicates, dtype=np.int64), n), "status": "ok"})
    frame["y"] = np.repeat(y, replicates) + 0.5 * rng.standard_normal(len(frame))
    return frame


def test_sobol_convergence_full_size_reproduces_sobol_indices(ishigami_design):
    table = sobol_convergence(NAMES, ishigami_design, "y", bootstrap=200, seed=3)
    assert list(table.columns[:7]) == ["quantity", "parameter", "sample_size", "ST", "ST_conf", "S1", "S1_conf"]
    assert sorted(set(table.sample_size)) == [8, 16, 32, 64, 128, 256]
    full = table[table.sample_size == 256].reset_index(drop=True)
    reference = sobol_indices(NAMES, ishigami_design, "y", bootstrap=200, seed=3)
    columns = ["quantity", "parameter", "ST", "ST_conf", "S1", "S1_conf", "status", "aleatory_share"]
    pd.testing.assert_frame_equal(full[columns], reference[columns])
    small = table[table.sample_size == 8].set_index("parameter")
    assert (small.ST_conf > full.set_index("parameter").ST_conf).all()


def test_sobol_convergence_uses_the_first_base_points(ishigami_design):
    # Half the design = the first 128 base points = the first 128 (D + 2) sample indices:
    # compare with SALib run by hand on exactly those rows' replicate means.
    table = sobol_convergence(NAMES, ishigami_design, "y", sizes=[128], bootstrap=200, seed=3)
    rows = ishigami_design[ishigami_design.sample_index < 128 * 5]
    means = rows.groupby("sample_index").y.mean().to_numpy()
    assert means.size == 640
    problem = {"num_vars": 3, "names": NAMES, "bounds": [[0, 1]] * 3}
    by_hand = salib_sobol.analyze(problem, means, calc_second_order=False, num_resamples=200, conf_level=0.95,
                                  seed=salib_seed(3))
    np.testing.assert_allclose(table.ST, by_hand["ST"], rtol=1e-12)
    np.testing.assert_allclose(table.S1, by_hand["S1"], rtol=1e-12)
    np.testing.assert_allclose(table.ST_conf, by_hand["ST_conf"], rtol=1e-12)


def test_meets_target_for_sobol(ishigami_design):
    table = sobol_convergence(NAMES, ishigami_design, "y", bootstrap=200)
    verdict = meets_target(table, 0.02).set_index("parameter")
    assert verdict.index.tolist() == NAMES
    assert (verdict.sample_size == 256).all()
    full = table[table.sample_size == 256].set_index("parameter")
    np.testing.assert_allclose(verdict.half_width, full.ST_conf)
    np.testing.assert_allclose(verdict.value, full.ST)
    assert verdict.estimate.tolist() == [f"ST of {p} for y" for p in NAMES]
    assert (verdict.meets_target == (full.ST_conf <= 0.02)).all()
    for _, row in verdict.iterrows():
        assert row.statement.startswith("N = 256 base points gives a 95 % bootstrap half-width of ST")
        if not row.meets_target:
            assert row.needed_size == math.ceil(256 * (row.half_width / 0.02) ** 2)
    assert meets_target(table, 10.0).meets_target.all()
