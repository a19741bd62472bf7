"""Which realizations of a sequential design must run, and what the sequential rules decided.

A design's rows of a *sequence* (column ``sequence`` of the design, :mod:`pipeline.study.sampling`) are
drawn in full but simulated only as far as a rule asks:

- ``precision/<scenario>``: batches of replicates until every targeted event's Wilson
  half-width meets the scenario's target (:func:`pipeline.analysis.review.paired.precision_stop`), and
  every targeted onset rate its relative half-width
  (:func:`pipeline.analysis.rates.precision.rate_precision_stop`), or its maximum is reached;
- ``envelope/<candidate>/wob=<N>``: the severity curve over the whole rpm lattice, of the
  first-event rate per hour (a rate target) or of P(event) (a probability target)
  (:func:`pipeline.analysis.envelope.rate_curve.search_curve`); or, with ``method: bisection`` and a
  probability target, a bisection for the largest speed with P(event) <= target that checks at
  one look of every speed that P rises with rpm
  (:func:`pipeline.analysis.envelope.search.search_boundary`).

Both rules look only at prefixes of each scenario's replicates (replicate 0, 1, ...) on a fixed
schedule of looks, so :func:`plan_realizations`, replayed from scratch on whatever results are
held, always asks for the same realizations: the simulate stage calls it after every round until
nothing is missing, and the analyze and report stages call it again to check that the results
hold exactly what the rules needed. Rows outside any sequence are always needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ...study.schema import RateTarget
from ..envelope.search import BoundarySearch, search_boundary
from ..envelope.rate_curve import PROBABILITY, RATE, probability_row, search_curve
from ..rates.tables import first_event_rate
from .paired import PrecisionDecision, precision_stop
from ..rates.precision import rate_precision_stop
from ..probabilities import event_outcomes

#: The envelope's looks test at 1 - (1 - confidence) / looks each (a Bonferroni correction over
#: the looks at one point): a point whose P lies at the target is otherwise called wrongly in
#: 10-13 % of searches instead of 2.5 % (measured in tests/analysis/test_envelope_search.py).
ADJUST_ENVELOPE_LOOKS = True


@dataclass(frozen=True)
class SequenceDecision:
    """One sequence's state: which of its realizations are needed and what its rule decided."""

    sequence: str
    kind: str  # "precision" or "envelope"
    candidate: str
    done: bool
    decision: PrecisionDecision | BoundarySearch | None  # None: a precision sequence with a rate target only
    scenario: str = ""  # the scenario of a precision sequence
    weight_on_bit: float = float("nan")  # N, of an envelope sequence
    rate_decision: PrecisionDecision | None = None  # a precision sequence's rate target


@dataclass(frozen=True)
class Plan:
    """The realizations a design needs now (``needed``: one bool per design row) and the
    decisions of its sequences."""

    needed: np.ndarray
    sequences: tuple[SequenceDecision, ...]

    @property
    def done(self) -> bool:
        """True when no sequence asks for more realizations than ``needed`` holds already."""
        return all(s.done for s in self.sequences)


def _member_prefix(rows: pd.DataFrame, held: pd.DataFrame, is_held: np.ndarray) -> pd.DataFrame:
    """The held members of one scenario for replicates 0, 1, ... without a gap, in replicate order."""
    ordered = rows.sort_values("replicate")
    realizations = ordered["realization"].to_numpy(dtype=np.int64)
    present = is_held[realizations]
    length = int(np.argmin(present)) if not present.all() else len(present)
    return held.loc[realizations[:length]]


def _outcome_prefix(rows: pd.DataFrame, held: pd.DataFrame, is_held: np.ndarray, event: str) -> np.ndarray:
    """0/1/NaN outcomes of ``event`` for the replicates 0, 1, ... of one scenario that the
    results hold without a gap (NaN: a member the probability does not count); ``is_held``: one
    bool per design row."""
    ordered = rows.sort_values("replicate")
    realizations = ordered["realization"].to_numpy(dtype=np.int64)
    present = is_held[realizations]
    length = int(np.argmin(present)) if not present.all() else len(present)
    if length == 0:
        return np.empty(0)
    members = held.loc[realizations[:length]]
    counted, happened = event_outcomes(members, event)
    return np.where(counted, happened.astype(np.float64), np.nan)


def plan_realizations(study, design: pd.DataFrame, results: pd.DataFrame | None, parallel: bool = False) -> Plan:
    """The design rows needed now, given the results held so far.

    Parameters
    ----------
    study : the validated study (its sequential options: ``scenarios.precision``, a case's
        ``precision``, ``envelope``; ``analysis.confidence``).
    design : the study's design (columns of :data:`pipeline.study.sampling.DESIGN_COLUMNS`).
    results : the held result rows (any subset of the design, with ``realization`` and the
        quantity columns), or None.
    parallel : decide the sequences on every core (:func:`pipeline.execution.forking.fork_map`; they are
        independent, and each is decided by the same code either way). For a process that
        holds no threads of its own: the analyze and report stages, not simulate's rounds,
        which may run beside a dask cluster's threads.

    Returns
    -------
    :class:`Plan`; ``needed`` marks every row outside a sequence, and in each sequence the
    replicates its rule has looked at or asks for next.
    """
    from functools import partial

    from ...execution.forking import fork_map

    needed = design["sequence"].astype(str).to_numpy() == ""
    is_held = np.zeros(len(design), dtype=bool)
    if results is not None and len(results):
        held = results.set_index(results["realization"].to_numpy(dtype=np.int64))
        is_held[held.index.to_numpy()] = True
    else:
        held = pd.DataFrame(index=pd.Index([], dtype=np.int64))
    specs = {spec.name: spec for spec in study.expanded_scenarios() if spec.sequence}
    pieces = [partial(_decide_sequence, study, specs, str(sequence), rows, held, is_held)
              for sequence, rows in design[~needed].groupby("sequence", sort=True)]
    decided = fork_map(pieces) if parallel else [piece() for piece in pieces]
    for rows_needed, _ in decided:
        needed[rows_needed] = True
    return Plan(needed, tuple(decision for _, decision in decided))


def _decide_sequence(study, specs: dict, sequence: str, rows: pd.DataFrame, held: pd.DataFrame,
                     is_held: np.ndarray) -> tuple[np.ndarray, SequenceDecision]:
    """One sequence's rule replayed on the held results: (the design rows it needs, its
    decision)."""
    confidence = study.analysis.confidence
    names = rows["scenario"].astype(str).unique()
    first = specs[names[0]]
    if sequence.startswith("precision/"):
        precision = first.precision
        decision = rate_decision = None
        count, done = 0, True
        if precision.half_width is not None:
            outcomes = {event: _outcome_prefix(rows, held, is_held, event) for event in precision.events}
            decision = precision_stop(outcomes, precision.half_width, precision.batch, precision.max_replicates,
                                      confidence)
            count, done = decision.replicates_needed, decision.decided
        if precision.relative_half_width is not None:
            members = _member_prefix(rows, held, is_held)
            rate_decision = rate_precision_stop(
                members, lambda prefix, event: first_event_rate(study, prefix, event, confidence)[0],
                precision.rate_events, precision.relative_half_width, precision.batch, precision.max_replicates)
            count, done = max(count, rate_decision.replicates_needed), done and rate_decision.decided
        wanted = rows["replicate"].to_numpy() < count
        return (rows.index[wanted].to_numpy(),
                SequenceDecision(sequence, "precision", first.candidate, done, decision, scenario=first.name,
                                 rate_decision=rate_decision))
    envelope = study.envelope
    by_speed = {float(specs[name].value): rows[rows["scenario"] == name] for name in names}
    if envelope.method == "curve":
        members = {rpm: _member_prefix(point, held, is_held) for rpm, point in by_speed.items()}
        if isinstance(envelope.target, RateTarget):
            event, target, measure = envelope.target.event, envelope.target.rate_per_hour, RATE

            def severity(prefix, level):
                return first_event_rate(study, prefix, event, level)[0]
        else:
            event, target, measure = envelope.event, envelope.target, PROBABILITY

            def severity(prefix, level):
                counted, happened = event_outcomes(prefix, event)
                return probability_row(int(counted.sum()), int((counted & happened).sum()), level)
        curve = search_curve(sorted(by_speed), members, severity, target, envelope.batch,
                             envelope.max_replicates, confidence, adjust_for_looks=ADJUST_ENVELOPE_LOOKS,
                             measure=measure)
        counts = {point.rpm: point.replicates for point in curve.points}
        counts.update(curve.requests)
        return (_first_replicates(by_speed, counts),
                SequenceDecision(sequence, "envelope", first.candidate, curve.done, curve,
                                 weight_on_bit=float(first.value2)))
    outcomes = {rpm: _outcome_prefix(point, held, is_held, envelope.event) for rpm, point in by_speed.items()}
    search = search_boundary(sorted(by_speed), outcomes, envelope.target, envelope.batch,
                             envelope.max_replicates, confidence, adjust_for_looks=ADJUST_ENVELOPE_LOOKS,
                             check_first_depth=True)
    counts = {point.rpm: point.replicates for point in search.evaluated}
    for rpm, count in search.requests.items():
        counts[rpm] = max(counts.get(rpm, 0), count)
    return (_first_replicates(by_speed, counts),
            SequenceDecision(sequence, "envelope", first.candidate, search.done, search,
                             weight_on_bit=float(first.value2)))


def _first_replicates(by_speed: dict[float, pd.DataFrame], counts: dict[float, int]) -> np.ndarray:
    """The design rows of replicates 0 .. count - 1 at every speed of ``counts``."""
    chosen = [by_speed[float(rpm)].index[by_speed[float(rpm)]["replicate"].to_numpy() < count].to_numpy()
              for rpm, count in counts.items()]
    return np.concatenate(chosen) if chosen else np.empty(0, dtype=np.int64)


class ResultsPlan:
    """What :meth:`pipeline.store.StudyStore.read_results` needs to read a sequential design's
    results: called with the held results, it returns ``(needed, done)``, and it keeps the
    :class:`Plan` it reached, which :meth:`decided_for` hands to the analysis instead of
    replaying the rules a second time (2-3 s a replay in the design review)."""

    def __init__(self, study, design: pd.DataFrame):
        self.study, self.design = study, design
        self._last: tuple[np.ndarray, Plan] | None = None

    def __call__(self, held: pd.DataFrame) -> tuple[np.ndarray, bool]:
        decided = plan_realizations(self.study, self.design, held, parallel=True)
        realizations = held["realization"].to_numpy(dtype=np.int64) if len(held) else np.empty(0, np.int64)
        self._last = (realizations, decided)
        return decided.needed, decided.done

    def decided_for(self, results: pd.DataFrame) -> Plan | None:
        """The plan reached on exactly these results' realizations, or None (it was reached on
        other rows, e.g. held members the rules did not need: replay it on ``results``)."""
        if self._last is None or "realization" not in results:
            return None
        realizations, decided = self._last
        same = np.array_equal(np.sort(results["realization"].to_numpy(dtype=np.int64)), np.sort(realizations))
        return decided if same else None


def results_plan(study, design: pd.DataFrame) -> ResultsPlan | None:
    """The :class:`ResultsPlan` of a sequential design, or None for a design whose every row
    runs."""
    if not (design["sequence"].astype(str) != "").any():
        return None
    return ResultsPlan(study, design)
