"""The rpm curve on a probability target: a constructed P(rpm) with two unsafe bands of critical
speed gives both back with the safe intervals between them, each point's Wilson interval is
scipy's, a speed without a valid member is never safe, and bad targets are refused."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from tests.helpers import rpm_lattice
from pipeline.analysis.envelope.rate_curve import PROBABILITY, curve_columns, probability_row, search_curve

TARGET = 0.1


def true_p(rpm: float) -> float:
    """0.02 off the bands, 0.5 at 39-41 and 54-56 rpm: two critical-speed bands, far enough from
    the target on both sides that 128 members decide every speed."""
    return 0.5 if (39.0 <= rpm <= 41.0 or 54.0 <= rpm <= 56.0) else 0.02


def members_of(lattice, n, seed):
    """Per speed, n members with a 0/1 column ``hit`` drawn from its own seeded generator."""
    return {float(r): pd.DataFrame({"hit": np.random.default_rng([seed, i]).random(n) < true_p(r)})
            for i, r in enumerate(lattice)}


def severity(prefix: pd.DataFrame, level: float) -> dict:
    hits = prefix["hit"].to_numpy(dtype=bool)
    return probability_row(hits.size, int(hits.sum()), level)


def test_two_bands_of_a_constructed_probability_curve_come_back():
    lattice = rpm_lattice(30.0, 60.0, 1.0)
    curve = search_curve(lattice, members_of(lattice, 512, seed=5), severity, TARGET, batch=128,
                         max_replicates=512, measure=PROBABILITY)
    assert curve.done and curve.measure is PROBABILITY
    assert [(b["low"], b["high"]) for b in curve.bands] == [(39.0, 41.0), (54.0, 56.0)]
    assert [(s["low"], s["high"]) for s in curve.safe] == [(30.0, 38.0), (42.0, 53.0), (57.0, 60.0)]
    table = curve.table()
    assert list(table.columns) == curve_columns(PROBABILITY)
    assert (table["p_hat"] == table["successes"] / table["trials"]).all()
    # Wilson's interval against scipy's (binomtest(...).proportion_ci, method "wilson"), at the
    # Bonferroni level of the looks
    for row in table.itertuples():
        ci = binomtest(row.successes, row.trials).proportion_ci(curve.look_confidence, method="wilson")
        assert (row.ci_low, row.ci_high) == pytest.approx((ci.low, ci.high), abs=1e-12)
    # every speed is decided by its interval, on the side of the target its true P lies on
    assert (table["basis"] == "interval").all()
    assert ((table["classification"] == "unsafe") == (table["rpm"].map(true_p) > TARGET)).all()


def test_a_speed_without_a_valid_member_is_never_safe():
    row = probability_row(0, 0, 0.95)
    assert math.isnan(row["p_hat"]) and (row["ci_low"], row["ci_high"]) == (0.0, 1.0)

    def counting_valid(prefix, level):  # members whose column "valid" is False are no trials
        valid = prefix["valid"].to_numpy(dtype=bool)
        return probability_row(int(valid.sum()), int((prefix["hit"].to_numpy(dtype=bool) & valid).sum()), level)

    lattice = [30.0, 35.0, 45.0]  # P = 0.02 at 30 and 45 (safe), no valid member at 35
    members = {rpm: frame.assign(valid=rpm != 35.0) for rpm, frame in members_of(lattice, 256, seed=6).items()}
    curve = search_curve(lattice, members, counting_valid, TARGET, batch=128, max_replicates=256,
                         measure=PROBABILITY)
    point = {p.rpm: p for p in curve.points}[35.0]
    assert point.classification == "unsafe" and point.replicates == 256 and point.row["trials"] == 0
    assert [(b["low"], b["high"]) for b in curve.bands] == [(35.0, 35.0)]


@pytest.mark.parametrize("target", [0.0, 1.0, 1.5, -0.1, math.nan])
def test_a_probability_target_outside_the_unit_interval_is_refused(target):
    with pytest.raises(ValueError, match="probability in"):
        search_curve([30.0, 40.0], {}, severity, target, batch=8, max_replicates=8, measure=PROBABILITY)
