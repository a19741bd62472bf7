"""The severity-against-rpm curve of an operating envelope: every lattice speed at a first depth,
then more replicates only where a point's severity is not yet known to lie on one side of the target.

What this module is for: bands of lateral critical speed are the normal case for a BHA, so risk
need not rise with rpm and one "largest safe speed" found by bisection can be wrong (a safe
speed above an unsafe band). Here no monotonicity is assumed. The severity of a speed is a
:class:`Measure`: the first-event rate per hour (:data:`RATE`,
:func:`pipeline.analysis.rates.tables.first_event_rate`, exact Poisson interval) or the probability of
an event in the run (:data:`PROBABILITY`, Wilson interval). At each speed of the lattice it is
looked at after ``batch``, ``2 batch``, ... replicates
(:func:`pipeline.analysis.envelope.search.look_schedule`):

- *safe* once the upper bound is at or below the target, *unsafe* once the lower bound is above
  it (each look at ``1 - (1 - confidence) / looks`` with ``adjust_for_looks``, Bonferroni over
  the looks of one point);
- *not stationary* (rates only) when the rate still changes by t_end: more replicates do not
  help there (a longer horizon would), so the point stops and counts as not safe;
- still undecided at ``max_replicates``: classified by its estimate, and never counted safe in
  the bands (its interval straddles the target).

The result, per candidate and weight on bit, is the safe rpm intervals and the unsafe bands
(possibly several, :func:`pipeline.analysis.rates.bands.unsafe_bands`), each with the lattice speeds
that bound it. Replay contract as in :mod:`.envelope_search`: the caller passes every held
member of every speed, in replicate order, and gets back the next requests or the answer; a
decision reads only a fixed prefix, so it never changes when more members arrive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import pandas as pd

from .search import BASIS_ESTIMATE, BASIS_INTERVAL, SAFE, UNSAFE, look_schedule
from ..rates.bands import safe_intervals, unsafe_bands
from ..probabilities import wilson_interval

NOT_STATIONARY = "not stationary"
UNCERTAIN = "uncertain"
BASIS_NOT_STATIONARY = "not stationary by t_end"
BASIS_ALL_BEFORE = "every member before the burn-in"



@dataclass(frozen=True)
class Measure:
    """What a curve's severity is: the column of its value in a severity row, the columns a
    point keeps of that row (in table order), and how a target of it is checked."""

    name: str
    value: str  # the column of the estimate
    columns: tuple[str, ...]  # the columns of the row a point keeps
    target_column: str  # how the design-review tables name the target

    def check_target(self, target) -> float:
        target = float(target)
        if self == PROBABILITY:  # by value: a Measure that crossed a process (pickled) is a copy
            if not 0.0 < target < 1.0:
                raise ValueError(f"target must be a probability in (0, 1), got {target}")
        elif not (math.isfinite(target) and target > 0):
            raise ValueError(f"target must be a positive rate per hour, got {target}")
        return target


#: The first-event rate per hour after the burn-in (rows of pipeline.analysis.rates.tables.first_event_rate).
RATE = Measure("rate", "rate_per_hour", ("events", "exposure_hours", "rate_per_hour", "ci_low", "ci_high",
                                         "burn_in_s", "stationary"), "target_per_hour")
#: The probability of an event in the run (rows of :func:`probability_row`); always "stationary".
PROBABILITY = Measure("probability", "p_hat", ("trials", "successes", "p_hat", "ci_low", "ci_high"),
                      "target_probability")

#: The rate curve's table columns (the probability curve's: :func:`curve_columns`).
CURVE_COLUMNS = ["rpm", "replicates", *RATE.columns, "classification", "basis"]


def curve_columns(measure: Measure) -> list[str]:
    """The columns of :meth:`RateCurve.table` for a curve of ``measure``."""
    return ["rpm", "replicates", *measure.columns, "classification", "basis"]


def probability_row(trials: int, successes: int, confidence: float) -> dict:
    """A severity row of :data:`PROBABILITY`: the estimate and Wilson interval of successes in
    trials. No trial gives the interval [0, 1], so the point stays undecided and is classified
    unsafe by its (NaN) estimate at the last look: a speed without a valid member is never safe."""
    trials, successes = int(trials), int(successes)
    if trials == 0:
        return {"trials": 0, "successes": 0, "p_hat": math.nan, "ci_low": 0.0, "ci_high": 1.0, "stationary": True}
    low, high = wilson_interval(successes, trials, confidence)
    return {"trials": trials, "successes": successes, "p_hat": successes / trials, "ci_low": low, "ci_high": high,
            "stationary": True}


@dataclass(frozen=True)
class CurvePoint:
    """One speed's severity at its final look (``row``: the measure's columns; interval at the
    look's level)."""

    rpm: float
    replicates: int
    row: dict
    classification: str  # safe, unsafe, not stationary, or (undecided at max) safe/unsafe by estimate
    basis: str
    measure_value: str = RATE.value  # the column of ``row`` that holds the estimate

    @property
    def value(self) -> float:
        return self.row[self.measure_value]

    @property
    def ci_low(self) -> float:
        return self.row["ci_low"]

    @property
    def ci_high(self) -> float:
        return self.row["ci_high"]

    @property
    def stationary(self) -> bool:
        return bool(self.row.get("stationary", True))


@dataclass(frozen=True)
class RateCurve:
    """The curve (of rates or, by ``measure``, probabilities) after one replay: ``requests``
    (speed -> replicates it must have next) until ``done``; then the points, the unsafe ``bands`` and the ``safe`` intervals (dicts of
    :func:`pipeline.analysis.rates.bands.unsafe_bands`), and the realizations the decisions used."""

    done: bool
    requests: dict[float, int]
    points: tuple[CurvePoint, ...]
    bands: tuple[dict, ...]
    safe: tuple[dict, ...]
    realizations: int
    target: float
    looks: tuple[int, ...] = field(default=())
    look_confidence: float = math.nan
    measure: Measure = RATE

    def table(self) -> pd.DataFrame:
        columns = curve_columns(self.measure)
        rows = [[p.rpm, p.replicates, *(p.row[c] for c in self.measure.columns), p.classification, p.basis]
                for p in self.points]
        return pd.DataFrame(rows, columns=columns)


def _classify(rpm: float, rows: pd.DataFrame, looks: tuple[int, ...], rate_of, target: float,
              confidence: float, measure: Measure) -> tuple[CurvePoint | None, int, int]:
    """Replay one speed's looks: (the point or None while pending, the look to request, used)."""
    used = 0
    for look in looks:
        if len(rows) < look:
            return None, look, used
        row = rate_of(rows.iloc[:look], confidence)
        used = look
        rate, low, high = row[measure.value], row["ci_low"], row["ci_high"]
        if row.get("all_before_burn_in"):  # every member touched before the burn-in
            classification, basis = UNSAFE, BASIS_ALL_BEFORE
        elif not row.get("stationary", True):
            classification, basis = NOT_STATIONARY, BASIS_NOT_STATIONARY
        elif high <= target:
            classification, basis = SAFE, BASIS_INTERVAL
        elif low > target:
            classification, basis = UNSAFE, BASIS_INTERVAL
        elif look < looks[-1]:
            continue
        else:
            classification, basis = (SAFE if rate <= target else UNSAFE), BASIS_ESTIMATE
        kept = {column: row[column] for column in measure.columns}
        return CurvePoint(float(rpm), look, kept, classification, basis, measure.value), 0, used
    raise AssertionError("unreachable: the last look always classifies")


def search_curve(lattice: Sequence[float], members: Mapping[float, pd.DataFrame],
                 rate_of: Callable[[pd.DataFrame, float], dict], target: float, batch: int, max_replicates: int,
                 confidence: float = 0.95, adjust_for_looks: bool = True, measure: Measure = RATE) -> RateCurve:
    """Replay the lattice curve.

    Parameters
    ----------
    lattice : the speeds (rpm), strictly increasing.
    members : speed -> its held members in replicate order, without a gap from replicate 0
        (missing speeds have none).
    rate_of : (members, confidence) -> a severity row with the columns of ``measure``: a rate
        row of :func:`pipeline.analysis.rates.tables.first_event_rate`, or :func:`probability_row`.
    target : the largest acceptable severity: a rate per hour > 0, or a probability in (0, 1).
    batch, max_replicates : the looks (:func:`look_schedule`).
    confidence : two-sided level of the whole look sequence at one point (see ``adjust_for_looks``).
    measure : :data:`RATE` or :data:`PROBABILITY`.
    """
    target = measure.check_target(target)
    looks = look_schedule(batch, max_replicates)
    look_confidence = 1.0 - (1.0 - confidence) / len(looks) if adjust_for_looks else confidence
    empty = pd.DataFrame()
    points, requests, spent = [], {}, 0
    for rpm in lattice:
        point, request, used = _classify(float(rpm), members.get(float(rpm), empty), looks, rate_of, target,
                                         look_confidence, measure)
        spent += used
        if point is None:
            requests[float(rpm)] = request
        else:
            points.append(point)
    if requests:
        return RateCurve(False, requests, tuple(points), (), (), spent, target, looks, look_confidence, measure)
    rpm = [p.rpm for p in points]
    # a point is safe in the bands only when its interval says so (an estimate at max is not)
    high = [p.ci_high if p.basis == BASIS_INTERVAL else math.inf for p in points]
    low = [math.inf if p.basis == BASIS_ALL_BEFORE else
           (p.ci_low if p.stationary and p.basis == BASIS_INTERVAL else -math.inf) for p in points]
    low = [min(lo, hi) for lo, hi in zip(low, high)]
    return RateCurve(True, {}, tuple(points), tuple(unsafe_bands(rpm, low, high, target)),
                     tuple(safe_intervals(rpm, low, high, target)), spent, target, looks, look_confidence, measure)
