"""The rules the interval functions share (pipeline.analysis.intervals): the verdict of a
difference (against 0, either risk direction) and of a ratio (against 1), the confidence check
and the 0/1/NaN check, each refusing what it must with a message naming the argument."""

import itertools
import math

import numpy as np
import pytest

from pipeline.analysis.intervals import as_binary, check_confidence, verdict

# --------------------------------------------------------------------------------------------
# verdict
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("low, high, direction, expected", [
    (-0.05, -0.01, +1, "safer"),
    (0.01, 0.05, +1, "riskier"),
    (-0.01, 0.02, +1, "indistinguishable"),
    (0.0, 0.02, +1, "indistinguishable"),    # a bound on 0 does not exclude 0
    (-0.02, 0.0, +1, "indistinguishable"),
    (-0.05, -0.01, -1, "riskier"),           # a margin that shrinks
    (0.01, 0.05, -1, "safer"),
    (-0.01, 0.02, -1, "indistinguishable"),
    (float("nan"), 0.02, +1, "unknown"),
    (-0.02, float("nan"), -1, "unknown"),
])
def test_verdict(low, high, direction, expected):
    assert verdict(low, high, direction) == expected


@pytest.mark.parametrize("low, high, expected", [
    (0.2, 0.9, "safer"),
    (1.1, 3.0, "riskier"),
    (0.5, 1.0, "indistinguishable"),         # a bound on 1 does not exclude 1
    (1.0, 2.0, "indistinguishable"),
    (0.0, math.inf, "indistinguishable"),    # no event at all: (0, inf)
    (2.0, math.inf, "riskier"),              # no baseline event
    (0.0, 0.5, "safer"),                     # no candidate event
    (math.nan, 2.0, "unknown"),
])
def test_verdict_of_a_ratio_is_against_one(low, high, expected):
    assert verdict(low, high, null=1.0) == expected


def test_verdict_refuses_bad_arguments():
    with pytest.raises(ValueError, match="risk_increases_with"):
        verdict(-1.0, 1.0, 0)
    with pytest.raises(ValueError, match="exceed"):
        verdict(0.2, 0.1)
    with pytest.raises(ValueError, match="exceed"):
        verdict(3.0, 2.0, null=1.0)


def _difference_rule(ci_low, ci_high, risk_increases_with):
    """The verdict of a paired difference as it was written before the rule was shared."""
    if math.isnan(ci_low) or math.isnan(ci_high):
        return "unknown"
    risk_low, risk_high = sorted((risk_increases_with * ci_low, risk_increases_with * ci_high))
    return "safer" if risk_high < 0.0 else "riskier" if risk_low > 0.0 else "indistinguishable"


def _ratio_rule(low, high):
    """The verdict of a rate ratio as it was written before the rule was shared."""
    if math.isnan(low) or math.isnan(high):
        return "unknown"
    return "safer" if high < 1.0 else "riskier" if low > 1.0 else "indistinguishable"


def test_the_shared_rule_gives_what_both_former_rules_gave():
    values = [-math.inf, -2.0, -1.0, -1e-300, -0.0, 0.0, 1e-300, 0.5, 1.0 - 2**-53, 1.0, 1.0 + 2**-52, 2.0,
              math.inf, math.nan]
    pairs = [(a, b) for a, b in itertools.product(values, repeat=2) if not a > b]
    for low, high in pairs:
        for direction in (+1, -1):
            assert verdict(low, high, direction) == _difference_rule(low, high, direction), (low, high, direction)
        assert verdict(low, high, null=1.0) == _ratio_rule(low, high), (low, high)


# --------------------------------------------------------------------------------------------
# check_confidence and as_binary
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("confidence", [0.95, 0.5, np.float64(0.9), np.array(0.99), 1e-9])
def test_a_confidence_in_zero_one_comes_back_as_a_float(confidence):
    value = check_confidence(confidence)
    assert type(value) is float and value == float(confidence)


@pytest.mark.parametrize("confidence, message", [
    (0.0, "must lie in"), (1.0, "must lie in"), (1.5, "must lie in"), (-0.1, "must lie in"),
    (math.nan, "must lie in"), (True, "must be a number"), ("0.95", "must be a number"),
    (None, "must be a number"),
])
def test_a_confidence_outside_zero_one_is_refused(confidence, message):
    with pytest.raises(ValueError, match=f"confidence {message}"):
        check_confidence(confidence)


def test_binary_outcomes_are_zero_one_or_nan():
    np.testing.assert_array_equal(as_binary([0, 1, np.nan], "x"), [0.0, 1.0, np.nan])
    with pytest.raises(ValueError, match=r"x must hold only 0, 1 or NaN .* found \[0.5, 2.0\]"):
        as_binary([0.0, 2.0, 0.5, 1.0], "x")
    with pytest.raises(ValueError, match="x must be 1-D"):
        as_binary([[0.0, 1.0]], "x")
