"""Sequential search for the largest safe rotation speed: a deterministic, replayable noisy
bisection on an rpm lattice that asks for Monte Carlo batches only where the decision needs them.

Purpose: at one weight on bit, find the largest rotation speed (rev/min) on a lattice whose
probability of an event (e.g. contact after burn-in) is at most a target risk, with an interval
for the speed where that probability crosses the target, spending far fewer realizations than a
full grid.

Contract (replay): the caller keeps every outcome simulated so far, per lattice speed, in
replicate order, and calls :func:`search_boundary` *from scratch* with all of them. The search
replays its decisions from prefixes of those arrays and either returns ``done=False`` with the
total number of replicates one speed must have before the next call (``requests``), or
``done=True`` with the answer. Because each decision reads only a fixed prefix (a look of the
schedule :func:`look_schedule`), the replay is deterministic, independent of dict order, and a
decision already taken never changes when more outcomes arrive later.

Assumption: P(event) is non-decreasing in rpm over the window; ``check_first_depth`` checks it
on one look at every speed before bisecting, and the pipeline always does (bands of critical
speed break it: :mod:`pipeline.analysis.envelope.rate_curve` is the envelope that assumes nothing, and the
pipeline's default). The resolution of the answer is the lattice spacing (the study's
:meth:`pipeline.study.schema.RpmRange.points`). Pure functions; no randomness here (the caller's
simulator draws the outcomes).

Caveat (repeated looks): a point is tested at every look until one is decisive, so with the
plain per-look ``confidence`` the chance of a wrong confident classification grows with the
number of looks. Measured with batch 256 and max 4096 (16 looks), a point whose P equals the
target is called confidently unsafe in about 12 % of runs and safe in about 10 % (nominal 2.5 %
each); at P = 0.09 or 0.11 the wrong call falls to about 1 %. Points well away from the target
(as in a steep rpm curve) are hardly affected. ``adjust_for_looks=True`` runs each look at
``1 - (1 - confidence) / len(looks)`` (Bonferroni over the looks of one point), which bounds the
wrong-call chance per point and side by ``(1 - confidence) / 2`` up to Wilson's approximation,
at the price of more replicates. On the logistic of the tests (scale 0.8 rev/min) shifted so
that the lattice point 44 rev/min has P = 0.099, [rpm_low, rpm_high] covered the crossing in
93 % of 300 runs plain and 99.7 % adjusted (mean 5360 against 5880 realizations).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from ..intervals import check_confidence
from ..probabilities import wilson_interval

#: After the bisection, how many lattice speeds the search walks below the limit (and above the
#: first unsafe speed) to find one classified by its interval: bounds the extra cost where P stays
#: near the target over several speeds, where no number of replicates decides a point anyway.
BRACKET_STEPS = 4


SAFE = "safe"
UNSAFE = "unsafe"

#: How a classification was reached: by the interval (confident), by the estimate at the last
#: look (undecided at max_replicates), or without any valid trial (counted unsafe).
BASIS_INTERVAL = "interval"
BASIS_ESTIMATE = "estimate at max"
BASIS_NO_TRIALS = "no valid trial"
#: A speed only the first-depth check looked at, classified by its first look's estimate.
BASIS_FIRST_DEPTH = "first depth"

EVALUATED_COLUMNS = ["rpm", "replicates", "trials", "successes", "p_hat", "low", "high",
                     "classification", "basis"]


#: The Wilson bounds of a look (kept once per distinct counts by wilson_interval: the replay
#: recomputes the same looks on every call).
_wilson = wilson_interval


def look_schedule(batch: int, max_replicates: int) -> tuple[int, ...]:
    """The replicate counts at which every point is looked at: ``batch, 2 batch, ...`` up to
    ``max_replicates``, which is always the last look (even when not a multiple of ``batch``).

    Parameters
    ----------
    batch : replicates per look, an integer >= 1.
    max_replicates : the most replicates a point may take, an integer >= ``batch``.

    Returns
    -------
    The looks, increasing; ``requests`` of :func:`search_boundary` are always among them.
    """
    batch = _integer(batch, "batch")
    max_replicates = _integer(max_replicates, "max_replicates")
    if batch < 1:
        raise ValueError(f"batch must be >= 1 replicate, got {batch}")
    if max_replicates < batch:
        raise ValueError(f"max_replicates must be >= batch, got max_replicates={max_replicates}, batch={batch}")
    looks = list(range(batch, max_replicates + 1, batch))
    if looks[-1] != max_replicates:
        looks.append(max_replicates)
    return tuple(looks)


@dataclass(frozen=True)
class EvaluatedPoint:
    """One classified lattice speed.

    Attributes
    ----------
    rpm : the speed, rev/min.
    replicates : the prefix length the classification used (its final look), NaN outcomes
        included.
    trials : the non-NaN outcomes in that prefix.
    successes : outcomes equal to 1 in that prefix.
    p_hat : successes / trials (probability; NaN without trials).
    low, high : the Wilson interval at the final look (probability).
    classification : ``'safe'`` or ``'unsafe'``.
    basis : :data:`BASIS_INTERVAL` (confident: ``high <= target`` or ``low > target``),
        :data:`BASIS_ESTIMATE` (undecided at max_replicates, classified by ``p_hat <= target``)
        or :data:`BASIS_NO_TRIALS` (no valid trial at max_replicates, counted unsafe).
    """

    rpm: float
    replicates: int
    trials: int
    successes: int
    p_hat: float
    low: float
    high: float
    classification: str
    basis: str


@dataclass(frozen=True)
class BoundarySearch:
    """The state of the search after one replay.

    Attributes
    ----------
    done : True when the answer is final.
    requests : speed (rev/min) -> the total number of replicates (outcomes, NaN included) that
        speed must have before the next call; one speed at a time, a look of
        :func:`look_schedule`; empty when done.
    rpm_limit : when done, the largest lattice speed classified safe below the first one
        classified unsafe (rev/min); the window's top when every probed speed is safe (see
        ``note``); NaN when the lowest speed is unsafe or the search is not done. It may rest on
        an estimate (``basis`` of its point).
    rpm_low, rpm_high : when done, the interval (rev/min) for the crossing speed
        r* = sup{r : P(r) <= target}. ``rpm_low`` is the largest evaluated speed confidently safe
        (Wilson upper bound <= target at its final look; NaN if none), ``rpm_high`` the smallest
        confidently unsafe (Wilson lower bound > target; NaN if none, i.e. no upper bound inside
        the window). If P is non-decreasing in rpm and both claims hold, r* lies in
        [rpm_low, rpm_high]. Each claim is a one-sided Wilson statement at level
        (1 + look_confidence)/2 at one look; repeated looks and the two points make the joint
        level approximate (see the module's caveat), and Wilson itself is an approximate
        interval.
    evaluated : the classified points, in the order they were decided.
    note : why a limit is NaN, that the limit is the window's top, points undecided at
        max_replicates or without valid trials; empty when nothing to say.
    realizations : replicates consumed by the decisions so far (sum of the final looks of the
        evaluated points, plus the last complete look of a pending point); outcomes beyond
        them are ignored.
    target, confidence : the arguments the search ran with.
    looks : the look schedule (replicate counts) it ran with.
    look_confidence : the two-sided level each look's Wilson interval used (``confidence``, or
        its Bonferroni adjustment with ``adjust_for_looks``).
    """

    done: bool
    requests: dict[float, int]
    rpm_limit: float
    rpm_low: float
    rpm_high: float
    evaluated: tuple[EvaluatedPoint, ...]
    note: str
    realizations: int
    target: float
    confidence: float
    looks: tuple[int, ...] = field(default=())
    look_confidence: float = math.nan

    def table(self) -> pd.DataFrame:
        """The evaluated points as a DataFrame with :data:`EVALUATED_COLUMNS`, in decision order."""
        return pd.DataFrame([[getattr(p, c) for c in EVALUATED_COLUMNS] for p in self.evaluated],
                            columns=EVALUATED_COLUMNS)


def _integer(value, name: str) -> int:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    try:
        return operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer, got {value!r}") from None


def _check_lattice(lattice: Sequence[float]) -> np.ndarray:
    speeds = np.asarray(lattice, dtype=np.float64)
    if speeds.ndim != 1 or speeds.size < 2:
        raise ValueError(f"lattice must be a 1-D sequence of at least 2 speeds, got shape {speeds.shape}")
    if not np.all(np.isfinite(speeds)):
        raise ValueError("lattice speeds must be finite")
    if not np.all(np.diff(speeds) > 0.0):
        raise ValueError("lattice speeds must be strictly increasing")
    return speeds


def _check_outcomes(outcomes: Mapping[float, Sequence[float]], speeds: np.ndarray) -> dict[int, np.ndarray]:
    """Lattice index -> validated float64 outcome array."""
    index_of = {float(s): i for i, s in enumerate(speeds)}
    by_index: dict[int, np.ndarray] = {}
    for key, values in outcomes.items():
        if isinstance(key, (str, bytes, bool)):
            raise ValueError(f"outcome key {key!r} is not a speed in rev/min")
        try:
            speed = float(key)
        except (TypeError, ValueError):
            raise ValueError(f"outcome key {key!r} is not a speed in rev/min") from None
        if speed not in index_of:
            raise ValueError(f"outcome speed {key!r} rev/min is not on the lattice "
                             f"({speeds[0]}..{speeds[-1]}, {speeds.size} points); use the lattice's exact values")
        i = index_of[speed]  # numeric keys equal as floats are one dict key, so i is new
        try:
            array = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"outcomes at {speed} rev/min are not numbers") from None
        if array.ndim != 1:
            raise ValueError(f"outcomes at {speed} rev/min must be 1-D, got shape {array.shape}")
        valid = array[~np.isnan(array)]
        if not np.all((valid == 0.0) | (valid == 1.0)):
            bad = valid[(valid != 0.0) & (valid != 1.0)][0]
            raise ValueError(f"outcomes at {speed} rev/min must be 0, 1 or NaN (not a trial), got {bad}")
        by_index[i] = array
    return by_index


def _classify(speed: float, array: np.ndarray, looks: tuple[int, ...], target: float,
              confidence: float) -> tuple[EvaluatedPoint | None, int, int]:
    """Replay the looks at one point. Returns (the point or None if pending, the look to request
    when pending, replicates consumed by complete looks)."""
    used = 0
    for look in looks:
        if array.size < look:
            return None, look, used
        prefix = array[:look]
        trial = ~np.isnan(prefix)
        trials = int(trial.sum())
        successes = int(prefix[trial].sum())
        low, high = _wilson(successes, trials, confidence)
        p_hat = successes / trials if trials else math.nan
        used = look
        if trials and high <= target:
            classification, basis = SAFE, BASIS_INTERVAL
        elif trials and low > target:
            classification, basis = UNSAFE, BASIS_INTERVAL
        elif look < looks[-1]:
            continue
        elif trials:
            classification, basis = (SAFE if p_hat <= target else UNSAFE), BASIS_ESTIMATE
        else:
            classification, basis = UNSAFE, BASIS_NO_TRIALS
        point = EvaluatedPoint(speed, look, trials, successes, p_hat, low, high, classification, basis)
        return point, 0, used
    raise AssertionError("unreachable: the last look always classifies")


def search_boundary(
    lattice: Sequence[float],
    outcomes: Mapping[float, Sequence[float]],
    target: float = 0.1,
    batch: int = 256,
    max_replicates: int = 4096,
    confidence: float = 0.95,
    adjust_for_looks: bool = False,
    check_first_depth: bool = False,
) -> BoundarySearch:
    """Replay the noisy bisection for the largest speed with P(event) <= ``target``.

    With ``check_first_depth`` the search first looks at *every* lattice speed once (the first
    look, ``batch`` replicates) and checks its assumption there: if a speed is confidently unsafe
    below a speed confidently safe (Wilson bounds at the look's level), P is not monotone in rpm,
    the bisection's answer would be wrong, and the search stops with a NaN limit and a note
    naming the two speeds (the pipeline's ``envelope.method: bisection`` always checks; the rpm
    curve of :mod:`pipeline.analysis.envelope.rate_curve` assumes nothing). First-depth points the
    bisection never probes are in ``evaluated`` with basis :data:`BASIS_FIRST_DEPTH` (or
    ``interval`` when their first look decides them).

    Each point is classified from the first n of its outcomes at the looks n of
    :func:`look_schedule` (the same for every point): ``'safe'`` once the Wilson upper bound is
    <= ``target``, ``'unsafe'`` once the Wilson lower bound is > ``target``; a point still
    undecided at ``max_replicates`` is classified by its estimate (``p_hat <= target`` -> safe)
    and named in ``note``. NaN outcomes are not trials: they occupy a replicate slot (so a look
    counts replicates, not trials) and are dropped from k and n. The lowest lattice speed is
    classified first (unsafe -> no safe speed in the window), then the highest (safe -> the limit
    is the window's top), then the midpoint index (floor) between the largest known-safe and the
    smallest known-unsafe index, until those two are adjacent. Assumes P non-decreasing in rpm;
    the answer's resolution is the lattice spacing.

    Parameters
    ----------
    lattice : the candidate speeds (rev/min), strictly increasing, at least two (the study's
        :meth:`pipeline.study.schema.RpmRange.points`).
    outcomes : speed (rev/min, exactly a lattice value) -> 1-D array of 0/1/NaN outcomes in
        replicate order, all simulated so far at that speed; missing speeds have none. Outcomes
        beyond what the decisions read, and speeds never probed, are ignored.
    target : the acceptable probability, in (0, 1).
    batch : replicates per look, integer >= 1.
    max_replicates : the most replicates per point, integer >= ``batch``.
    confidence : two-sided level of each Wilson interval, in (0, 1).
    adjust_for_looks : if True, each look uses ``1 - (1 - confidence) / len(looks)`` instead
        (Bonferroni over the looks; see the module's caveat on repeated looks).
    check_first_depth : look at every speed first and refuse to bisect a curve that is not
        monotone there (above).

    Returns
    -------
    :class:`BoundarySearch`; when not ``done``, simulate up to ``requests`` and call again with
    all outcomes.

    Raises
    ------
    ValueError
        On a speed not on the lattice, a target or confidence outside (0, 1), ``batch < 1``,
        ``max_replicates < batch``, or outcome values other than 0, 1 and NaN.
    """
    speeds = _check_lattice(lattice)
    target, confidence = float(target), float(confidence)
    if not 0.0 < target < 1.0:
        raise ValueError(f"target must lie in (0, 1) (a probability), got {target}")
    confidence = check_confidence(confidence)
    looks = look_schedule(batch, max_replicates)
    look_confidence = 1.0 - (1.0 - confidence) / len(looks) if adjust_for_looks else confidence
    data = _check_outcomes(outcomes, speeds)
    empty = np.empty(0, dtype=np.float64)
    evaluated: list[EvaluatedPoint] = []
    spent = 0

    def probe(i: int):
        nonlocal spent
        point, request, used = _classify(float(speeds[i]), data.get(i, empty), looks, target, look_confidence)
        spent += used
        if point is not None:
            evaluated.append(point)
        return point, request

    depth: list[EvaluatedPoint] = []  # the first-depth points, in lattice order

    def with_depth() -> tuple[EvaluatedPoint, ...]:
        """The evaluated points, then the first-depth points the bisection did not probe."""
        probed = {p.rpm for p in evaluated}
        return tuple(evaluated) + tuple(p for p in depth if p.rpm not in probed)

    def depth_spent() -> int:
        probed = {p.rpm for p in evaluated}
        return sum(p.replicates for p in depth if p.rpm not in probed)

    def pending(i: int, request: int) -> BoundarySearch:
        return BoundarySearch(False, {float(speeds[i]): request}, math.nan, math.nan, math.nan,
                              with_depth(), "", spent + depth_spent(), target, confidence, looks, look_confidence)

    notes: list[str] = []
    last = speeds.size - 1
    if check_first_depth:
        first = looks[0]
        short = {float(speeds[i]): first for i in range(speeds.size) if data.get(i, empty).size < first}
        if short:
            return BoundarySearch(False, short, math.nan, math.nan, math.nan, (), "", 0, target, confidence, looks,
                                  look_confidence)
        for i in range(speeds.size):
            point, _, _ = _classify(float(speeds[i]), data[i], (first,), target, look_confidence)
            if point.basis != BASIS_INTERVAL:
                point = EvaluatedPoint(point.rpm, point.replicates, point.trials, point.successes, point.p_hat,
                                       point.low, point.high, point.classification, BASIS_FIRST_DEPTH)
            depth.append(point)
        confident = [p for p in depth if p.basis == BASIS_INTERVAL]
        unsafe_below = next(((u, s) for u in confident if u.classification == UNSAFE
                             for s in confident if s.classification == SAFE and s.rpm > u.rpm), None)
        if unsafe_below is not None:
            u, s = unsafe_below
            note = (f"not monotone at first depth: {u.rpm:g} rev/min is confidently unsafe (P >= {u.low:.3g}) below "
                    f"{s.rpm:g} rev/min, confidently safe (P <= {s.high:.3g}); a bisection would be wrong here, so "
                    "there is no limit: use envelope.method: curve for the safe intervals and unsafe bands")
            return BoundarySearch(True, {}, math.nan, math.nan, math.nan, tuple(depth), note,
                                  sum(p.replicates for p in depth), target, confidence, looks, look_confidence)
    point, request = probe(0)
    if point is None:
        return pending(0, request)
    if point.classification == UNSAFE:
        notes.append(f"no safe speed in the window: the lowest, {speeds[0]:g} rev/min, is unsafe")
        limit = math.nan
    else:
        point, request = probe(last)
        if point is None:
            return pending(last, request)
        if point.classification == SAFE:
            notes.append(f"the window's top, {speeds[last]:g} rev/min, is safe: the true limit may lie above")
            limit = float(speeds[last])
        else:
            lo, hi = 0, last
            while hi - lo > 1:
                mid = (lo + hi) // 2
                point, request = probe(mid)
                if point is None:
                    return pending(mid, request)
                if point.classification == SAFE:
                    lo = mid
                else:
                    hi = mid
            limit = float(speeds[lo])
            # the bracket: below the limit and above it, walk to the nearest confidently
            # classified speeds (at most BRACKET_STEPS each way), so that [rpm_low, rpm_high]
            # is narrow even where the bisection's own points were decided by their estimate
            for start, step, wanted in ((lo, -1, SAFE), (hi, +1, UNSAFE)):
                i = start
                for _ in range(BRACKET_STEPS + 1):
                    if not 0 <= i <= last:
                        break
                    point = next((p for p in evaluated if p.rpm == float(speeds[i])), None)
                    if point is None:
                        point, request = probe(i)
                        if point is None:
                            return pending(i, request)
                    if point.basis == BASIS_INTERVAL:
                        if point.classification != wanted:
                            notes.append(f"{point.rpm:g} rev/min is confidently {point.classification} on the "
                                         f"{'safe' if wanted == SAFE else 'unsafe'} side of the limit: P is not "
                                         "monotone in rpm here, or a call was wrong")
                        break
                    i += step
    at_max = [p for p in evaluated if p.basis == BASIS_ESTIMATE]
    if at_max:
        notes.append(f"undecided at max_replicates={looks[-1]}, classified by the estimate: "
                     + ", ".join(f"{p.rpm:g} rev/min ({p.classification}, p_hat={p.p_hat:.4g})" for p in at_max))
    no_trials = [p for p in evaluated if p.basis == BASIS_NO_TRIALS]
    if no_trials:
        notes.append("no valid trial in max_replicates, counted unsafe: "
                     + ", ".join(f"{p.rpm:g} rev/min" for p in no_trials))
    confident_safe = [p.rpm for p in with_depth() if p.basis == BASIS_INTERVAL and p.classification == SAFE]
    confident_unsafe = [p.rpm for p in with_depth() if p.basis == BASIS_INTERVAL and p.classification == UNSAFE]
    rpm_low = max(confident_safe) if confident_safe else math.nan
    rpm_high = min(confident_unsafe) if confident_unsafe else math.nan
    if math.isnan(rpm_low):
        notes.append("no speed is confidently safe: rpm_low is NaN")
    if math.isnan(rpm_high):
        notes.append("no speed is confidently unsafe: rpm_high is NaN (no upper bound in the window)")
    if depth:
        notes.append(f"checked at first depth: no speed of the {speeds.size} is confidently unsafe below a "
                     "confidently safe one")
    return BoundarySearch(True, {}, limit, rpm_low, rpm_high, with_depth(), "; ".join(notes),
                          spent + depth_spent(), target, confidence, looks, look_confidence)
