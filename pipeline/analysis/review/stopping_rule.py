"""Sampling to a precision: the fixed looks, the rule that stops at the first look where every
event's Wilson interval is narrow enough, and the simulated coverage of the interval it reports.

What this module is for: a scenario with ``precision: {half_width, max_replicates, batch}``
(and a case's rate members, :mod:`pipeline.analysis.rates.precision`) is simulated in batches,
and after each batch the run asks whether it has enough replicates:

- :func:`precision_looks`: the fixed replicate counts ``batch, 2 batch, ..., max_replicates`` at
  which the rule may stop.
- :func:`precision_stop`: the stopping look, judged at each look on that prefix of replicates
  alone, so replaying the rule on more results never changes an earlier decision
  (:class:`PrecisionDecision`).
- :func:`stopping_rule_coverage`: the simulated coverage of the Wilson interval reported at the
  stop, since a stopping count that depends on the data need not keep the nominal coverage.

Pure functions of numpy arrays: nothing is read or written, and randomness enters only through
``numpy.random.default_rng(seed)`` with an explicit seed. Every Wilson interval comes from
:func:`pipeline.analysis.probabilities.wilson_interval`
(``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..intervals import as_binary, check_confidence
from ..probabilities import wilson_interval


def _wilson_half_width(successes: int, trials: int, confidence: float) -> float:
    """Half the width of the Wilson interval; NaN when there is no trial."""
    if trials == 0:
        return math.nan
    low, high = wilson_interval(successes, trials, confidence)
    return (high - low) / 2.0


def _check_schedule(batch: int, max_replicates: int) -> None:
    if int(batch) != batch or batch < 1:
        raise ValueError(f"batch must be an integer >= 1, got {batch}")
    if int(max_replicates) != max_replicates or max_replicates < batch:
        raise ValueError(f"max_replicates must be an integer >= batch ({batch}), got {max_replicates}")


def precision_looks(batch: int, max_replicates: int) -> tuple[int, ...]:
    """The fixed replicate counts at which :func:`precision_stop` may stop.

    Parameters
    ----------
    batch : int
        Replicates simulated between two looks, >= 1.
    max_replicates : int
        The most replicates ever simulated, >= ``batch``.

    Returns
    -------
    tuple of int
        ``batch, 2 batch, ...`` up to ``max_replicates``, which is always the last look (added
        when it is not a multiple of ``batch``).
    """
    _check_schedule(batch, max_replicates)
    looks = list(range(int(batch), int(max_replicates) + 1, int(batch)))
    if looks[-1] != max_replicates:
        looks.append(int(max_replicates))
    return tuple(looks)


@dataclass(frozen=True)
class PrecisionDecision:
    """Whether a sequential run has enough replicates, and how many it needs.

    Attributes
    ----------
    replicates_needed : int
        When ``decided``: the stopping replicate count (use the first that many replicates).
        Otherwise: the next look's count, i.e. how many replicates must exist before asking
        again.
    decided : bool
        False when the replicates available stop short of the next look.
    reason : str
        ``"half-width met"``, ``"maximum reached (missed: a, b)"`` or, when undecided,
        ``"waiting for replicates: ..."``.
    half_widths : dict of str to float
        Each event's Wilson half-width (probability units) at the last look evaluated (the
        stopping look when decided); empty when no look could be evaluated. NaN for an event
        with no trial in that prefix.
    look : int
        1-based position in :func:`precision_looks` of the stopping look, or of the look
        being waited for.
    missed : tuple of str
        Events whose half-width exceeds the target at the stopping look (empty unless the
        maximum was reached without meeting it).
    """

    replicates_needed: int
    decided: bool
    reason: str
    half_widths: dict
    look: int
    missed: tuple = field(default=())


def _prefix_half_widths(outcomes: Mapping[str, np.ndarray], n: int, confidence: float) -> dict[str, float]:
    """Wilson half-width of each event over its first ``n`` entries (NaN entries dropped)."""
    widths = {}
    for event, values in outcomes.items():
        prefix = values[:n]
        known = prefix[~np.isnan(prefix)]
        widths[event] = _wilson_half_width(int(known.sum()), int(known.size), confidence)
    return widths


def precision_stop(outcomes: Mapping[str, np.ndarray], half_width: float, batch: int, max_replicates: int,
                   confidence: float = 0.95) -> PrecisionDecision:
    """Stop sampling at the first look where every event's Wilson interval is narrow enough.

    The looks are :func:`precision_looks` ``(batch, max_replicates)``. At look ``n`` each event
    is judged on its first ``n`` entries only (NaN dropped): the Wilson interval from
    ``scipy.stats.binomtest`` and half its width. The run stops at the first look where every
    half-width is ``<= half_width``, or at ``max_replicates``. A look is judged on a prefix
    alone, so the decision never depends on replicates beyond it: the caller may replay this
    function from scratch after each batch and gets the same answer as if it had stopped there.

    Parameters
    ----------
    outcomes : mapping of str to array_like of float, each of shape (n_available,)
        Event name -> its 0/1/NaN outcome in replicate ``k`` at index ``k``, for the replicates
        simulated so far (all events the same length; entries beyond ``max_replicates`` are
        ignored).
    half_width : float
        Target half-width of every event's interval, probability units, in (0, 0.5).
    batch : int
        Replicates between looks, >= 1.
    max_replicates : int
        Last look, >= ``batch``.
    confidence : float, optional
        Two-sided confidence level of the Wilson intervals, in (0, 1).

    Returns
    -------
    PrecisionDecision

    Raises
    ------
    ValueError
        No event, events of different lengths, a value other than 0/1/NaN, ``half_width``
        outside (0, 0.5), a bad schedule or ``confidence`` outside (0, 1).
    """
    looks = precision_looks(batch, max_replicates)
    confidence = check_confidence(confidence)
    if not 0.0 < half_width < 0.5:
        raise ValueError(f"half_width must lie in (0, 0.5), got {half_width}")
    if not outcomes:
        raise ValueError("outcomes must name at least one event")
    arrays = {event: as_binary(values, f"outcomes[{event!r}]") for event, values in outcomes.items()}
    lengths = {values.size for values in arrays.values()}
    if len(lengths) != 1:
        raise ValueError(f"every event must hold the same replicates, got lengths "
                         f"{ {event: values.size for event, values in arrays.items()} }")
    available = lengths.pop()
    widths: dict[str, float] = {}
    for position, n in enumerate(looks, start=1):
        if n > available:
            return PrecisionDecision(
                replicates_needed=n, decided=False, half_widths=widths, look=position,
                reason=f"waiting for replicates: look {position} needs {n}, {available} available")
        widths = _prefix_half_widths(arrays, n, confidence)
        # "not <=" rather than ">": an event with no trial yet (NaN) has not met the target
        missed = tuple(event for event, width in widths.items() if not width <= half_width)
        if not missed:
            return PrecisionDecision(replicates_needed=n, decided=True, reason="half-width met",
                                     half_widths=widths, look=position)
    return PrecisionDecision(replicates_needed=looks[-1], decided=True, half_widths=widths, look=len(looks),
                             reason=f"maximum reached (missed: {', '.join(missed)})", missed=missed)


def _first_look_meeting(successes_at_looks: np.ndarray, looks: tuple[int, ...], half_width: float,
                        confidence: float) -> np.ndarray:
    """Index of the stopping look of each simulated one-event study (no NaN outcomes).

    Parameters
    ----------
    successes_at_looks : ndarray of int, shape (studies, len(looks))
        Successes among the first ``looks[j]`` replicates of each study.

    Returns
    -------
    ndarray of int, shape (studies,)
        The first ``j`` whose Wilson half-width is ``<= half_width``, else the last look:
        the rule of :func:`precision_stop` for one event.
    """
    studies = successes_at_looks.shape[0]
    stop = np.full(studies, len(looks) - 1)
    undecided = np.ones(studies, dtype=bool)
    for j, n in enumerate(looks[:-1]):
        rows = np.flatnonzero(undecided)
        if rows.size == 0:
            break
        # few distinct success counts per look: ask scipy once for each of them
        counts, which = np.unique(successes_at_looks[rows, j], return_inverse=True)
        widths = np.array([_wilson_half_width(int(k), n, confidence) for k in counts])
        met = rows[widths[which] <= half_width]
        stop[met] = j
        undecided[met] = False
    return stop


def stopping_rule_coverage(p: float, half_width: float, batch: int, max_replicates: int, studies: int,
                           seed: int, confidence: float = 0.95) -> tuple[float, float]:
    """Simulated coverage of the Wilson interval reported when :func:`precision_stop` stops.

    Stopping when the interval is narrow enough makes the stopping count depend on the data,
    so the interval at the stop need not keep its nominal coverage. This simulates
    ``studies`` sequential studies of a single event of true probability ``p``: each look's new
    replicates contribute ``rng.binomial(new replicates, p)`` successes (the same in law as
    drawing them one by one, and enough, since the rule only looks at the counts at the looks),
    each study stops by the rule of :func:`precision_stop`, and the coverage is the fraction
    whose Wilson interval at the stopping count contains ``p``.

    Parameters
    ----------
    p : float
        True event probability, in [0, 1].
    half_width, batch, max_replicates, confidence
        As in :func:`precision_stop`.
    studies : int
        Simulated studies, >= 1.
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    coverage : float
        Fraction of studies whose final interval contains ``p``.
    mean_stopping_n : float
        Mean stopping replicate count.
    """
    looks = precision_looks(batch, max_replicates)
    confidence = check_confidence(confidence)
    if not 0.0 < half_width < 0.5:
        raise ValueError(f"half_width must lie in (0, 0.5), got {half_width}")
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"p must lie in [0, 1], got {p}")
    if int(studies) != studies or studies < 1:
        raise ValueError(f"studies must be a positive integer, got {studies}")
    rng = np.random.default_rng(seed)
    new_per_look = np.diff(looks, prepend=0)
    successes_at_looks = np.cumsum(rng.binomial(new_per_look, p, size=(int(studies), len(looks))), axis=1)
    stop = _first_look_meeting(successes_at_looks, looks, half_width, confidence)
    stopping_n = np.asarray(looks)[stop]
    stopping_successes = successes_at_looks[np.arange(int(studies)), stop]
    covered = [low <= p <= high for low, high in
               (wilson_interval(int(k), int(n), confidence) for k, n in zip(stopping_successes, stopping_n))]
    return float(np.mean(covered)), float(np.mean(stopping_n))
