"""The severity-against-rpm curve of an operating envelope: every lattice speed at a first depth,
then more replicates only where a point's rate is not yet known to lie on one side of the target.

What this module is for: bands of lateral critical speed are the normal case for a BHA, so risk
need not rise with rpm and one "largest safe speed" found by bisection can be wrong (a safe
speed above an unsafe band). Here no monotonicity is assumed. At each speed of the lattice the
first-event rate per hour (:func:`pipeline.analysis.rates.first_event_rate`) is looked at after
``batch``, ``2 batch``, ... replicates (:func:`pipeline.analysis.envelope_search.look_schedule`):

- *safe* once the rate's upper bound is at or below the target, *unsafe* once its lower bound is
  above it (each look at ``1 - (1 - confidence) / looks`` with ``adjust_for_looks``, Bonferroni
  over the looks of one point, as the bisection does);
- *not stationary* when the rate still changes by t_end: more replicates do not help there (a
  longer horizon would), so the point stops and counts as not safe;
- still undecided at ``max_replicates``: classified by its estimate, and never counted safe in
  the bands (its interval straddles the target).

The result, per candidate and weight on bit, is the safe rpm intervals and the unsafe bands
(possibly several, :func:`pipeline.analysis.hazard.unsafe_bands`), each with the lattice speeds
that bound it. Replay contract as in :mod:`.envelope_search`: the caller passes every held
member of every speed, in replicate order, and gets back the next requests or the answer; a
decision reads only a fixed prefix, so it never changes when more members arrive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import pandas as pd

from .envelope_search import BASIS_ESTIMATE, BASIS_INTERVAL, SAFE, UNSAFE, look_schedule
from .hazard import safe_intervals, unsafe_bands

NOT_STATIONARY = "not stationary"
UNCERTAIN = "uncertain"
BASIS_NOT_STATIONARY = "not stationary by t_end"
BASIS_ALL_BEFORE = "every member before the burn-in"

CURVE_COLUMNS = ["rpm", "replicates", "events", "exposure_hours", "rate_per_hour", "ci_low", "ci_high",
                 "burn_in_s", "stationary", "classification", "basis"]


@dataclass(frozen=True)
class CurvePoint:
    """One speed's rate at its final look (rate per hour, interval at the look's level)."""

    rpm: float
    replicates: int
    events: int
    exposure_hours: float
    rate_per_hour: float
    ci_low: float
    ci_high: float
    burn_in_s: float
    stationary: bool
    classification: str  # safe, unsafe, not stationary, or (undecided at max) safe/unsafe by estimate
    basis: str


@dataclass(frozen=True)
class RateCurve:
    """The curve after one replay: ``requests`` (speed -> replicates it must have next) until
    ``done``; then the points, the unsafe ``bands`` and the ``safe`` intervals (dicts of
    :func:`pipeline.analysis.hazard.unsafe_bands`), and the realizations the decisions used."""

    done: bool
    requests: dict[float, int]
    points: tuple[CurvePoint, ...]
    bands: tuple[dict, ...]
    safe: tuple[dict, ...]
    realizations: int
    target: float
    looks: tuple[int, ...] = field(default=())
    look_confidence: float = math.nan

    def table(self) -> pd.DataFrame:
        return pd.DataFrame([[getattr(p, c) for c in CURVE_COLUMNS] for p in self.points], columns=CURVE_COLUMNS)


def _classify(rpm: float, rows: pd.DataFrame, looks: tuple[int, ...], rate_of, target: float,
              confidence: float) -> tuple[CurvePoint | None, int, int]:
    """Replay one speed's looks: (the point or None while pending, the look to request, used)."""
    used = 0
    for look in looks:
        if len(rows) < look:
            return None, look, used
        row = rate_of(rows.iloc[:look], confidence)
        used = look
        rate, low, high = row["rate_per_hour"], row["ci_low"], row["ci_high"]
        if row.get("all_before_burn_in"):  # every member touched before the burn-in
            classification, basis = UNSAFE, BASIS_ALL_BEFORE
        elif not row["stationary"]:
            classification, basis = NOT_STATIONARY, BASIS_NOT_STATIONARY
        elif high <= target:
            classification, basis = SAFE, BASIS_INTERVAL
        elif low > target:
            classification, basis = UNSAFE, BASIS_INTERVAL
        elif look < looks[-1]:
            continue
        else:
            classification, basis = (SAFE if rate <= target else UNSAFE), BASIS_ESTIMATE
        return CurvePoint(float(rpm), look, int(row["events"]), float(row["exposure_hours"]), rate, low, high,
                          float(row["burn_in_s"]), bool(row["stationary"]), classification, basis), 0, used
    raise AssertionError("unreachable: the last look always classifies")


def search_curve(lattice: Sequence[float], members: Mapping[float, pd.DataFrame],
                 rate_of: Callable[[pd.DataFrame, float], dict], target: float, batch: int, max_replicates: int,
                 confidence: float = 0.95, adjust_for_looks: bool = True) -> RateCurve:
    """Replay the lattice curve.

    Parameters
    ----------
    lattice : the speeds (rpm), strictly increasing.
    members : speed -> its held members in replicate order, without a gap from replicate 0
        (missing speeds have none).
    rate_of : (members, confidence) -> a rate row of :func:`pipeline.analysis.rates.first_event_rate`.
    target : the largest acceptable rate per hour, > 0.
    batch, max_replicates : the looks (:func:`look_schedule`).
    confidence : two-sided level of the whole look sequence at one point (see ``adjust_for_looks``).
    """
    target = float(target)
    if not (math.isfinite(target) and target > 0):
        raise ValueError(f"target must be a positive rate per hour, got {target}")
    looks = look_schedule(batch, max_replicates)
    look_confidence = 1.0 - (1.0 - confidence) / len(looks) if adjust_for_looks else confidence
    empty = pd.DataFrame()
    points, requests, spent = [], {}, 0
    for rpm in lattice:
        point, request, used = _classify(float(rpm), members.get(float(rpm), empty), looks, rate_of, target,
                                         look_confidence)
        spent += used
        if point is None:
            requests[float(rpm)] = request
        else:
            points.append(point)
    if requests:
        return RateCurve(False, requests, tuple(points), (), (), spent, target, looks, look_confidence)
    rpm = [p.rpm for p in points]
    # a point is safe in the bands only when its interval says so (an estimate at max is not)
    high = [p.ci_high if p.basis == BASIS_INTERVAL else math.inf for p in points]
    low = [math.inf if p.basis == BASIS_ALL_BEFORE else
           (p.ci_low if p.stationary and p.basis == BASIS_INTERVAL else -math.inf) for p in points]
    low = [min(lo, hi) for lo, hi in zip(low, high)]
    return RateCurve(True, {}, tuple(points), tuple(unsafe_bands(rpm, low, high, target)),
                     tuple(safe_intervals(rpm, low, high, target)), spent, target, looks, look_confidence)
