"""Which realizations of a sequential design must run, to which horizon, and what the sequential
rules decided.

A design's rows of a *sequence* (column ``sequence`` of the design, :mod:`pipeline.study.sampling`) are
drawn in full but simulated only as far as a rule asks:

- ``precision/<scenario>``: batches of full runs until every targeted event's Wilson half-width
  meets the scenario's target (:func:`pipeline.analysis.review.stopping_rule.precision_stop`), or its
  maximum is reached;
- ``rates/<scenario>``: a case's rate members (they stop at their first sustained backward
  whirl), in batches until each targeted onset rate is known to its relative half-width, at a
  horizon where both onset rates have settled (:func:`pipeline.analysis.rates.precision.settled_precision`);
- ``envelope/<candidate>/wob=<N>``: the envelope over the whole rpm lattice. A rate target reads
  every speed where its hazard has settled, finds the edges where the rate crosses the target and
  adds members beside each until it is known to ``edge_resolution``
  (:func:`pipeline.analysis.envelope.rate_envelope.search_rate_envelope`); a probability target
  runs the curve of P(event) (:func:`pipeline.analysis.envelope.rate_curve.search_curve`), or with
  ``method: bisection`` a bisection for the largest speed with P(event) <= target that checks at
  one look of every speed that P rises with rpm (:func:`pipeline.analysis.envelope.search.search_boundary`).

Every rule looks only at prefixes of each scenario's replicates (replicate 0, 1, ...), viewed at a
fixed horizon, on a fixed schedule, so :func:`plan_realizations`, replayed from scratch on whatever
results are held, always asks for the same realizations: the simulate stage calls it after every
round until nothing is missing (running new members, and continuing held rate members to a longer
horizon where it asks), and the analyze and report stages call it again to check that the results
hold exactly what the rules needed. Rows outside any sequence are always needed, at ``t_end``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ...reference.vocabulary import ONSET_EVENTS
from ..envelope.search import search_boundary
from ..envelope.rate_curve import PROBABILITY, probability_row, search_curve
from ..envelope.rate_envelope import RateEnvelope, search_rate_envelope
from ..rates.settled import SettledRate
from ..rates.tables import settled_reading
from .stopping_rule import precision_stop
from ..rates.precision import settled_precision
from ..probabilities import event_outcomes

#: Tolerance when comparing a held member's horizon with the one a rule asks for (s): horizons are
#: sums of a few doublings of round numbers, equal as floats, but a part may come from elsewhere.
HORIZON_TOLERANCE = 1e-9

#: The envelope's looks test at 1 - (1 - confidence) / looks each (a Bonferroni correction over
#: the looks at one point): a point whose P lies at the target is otherwise called wrongly in
#: 10-13 % of searches instead of 2.5 % (measured in tests/analysis/test_envelope_search.py).
ADJUST_ENVELOPE_LOOKS = True


@dataclass(frozen=True)
class SequenceDecision:
    """One sequence's state: which of its realizations are needed and what its rule decided."""

    sequence: str
    kind: str  # "precision", "rates" or "envelope"
    candidate: str
    done: bool
    # precision: its PrecisionDecision; rates: its RateDecision; envelope: a RateEnvelope per onset
    # event (a dict) for a rate target, else the probability curve or the bisection
    decision: object
    scenario: str = ""  # the scenario of a precision or rates sequence (the case's own name)
    weight_on_bit: float = float("nan")  # N, of an envelope sequence
    points: tuple[tuple[float, str], ...] = ()  # (rpm, scenario) of an envelope sequence's speeds
    members: str = ""  # the scenario of a rates sequence's members


@dataclass(frozen=True)
class Plan:
    """The realizations a design needs now (``needed``: one bool per design row), the horizon each
    needed row must be held at (``horizon``, s; NaN where not needed), and the decisions of its
    sequences."""

    needed: np.ndarray
    sequences: tuple[SequenceDecision, ...]
    horizon: np.ndarray | None = None

    @property
    def done(self) -> bool:
        """True when no sequence asks for more realizations than ``needed`` holds already."""
        return all(s.done for s in self.sequences)


def plan_realizations(study, design: pd.DataFrame, results: pd.DataFrame | None, parallel: bool = False) -> Plan:
    """The design rows needed now, and their horizons, given the results held so far.

    Parameters
    ----------
    study : the validated study (its sequential options: ``scenarios.precision``, a case's
        ``precision``, ``envelope``; ``analysis.confidence``; the rate horizons).
    design : the study's design (columns of :data:`pipeline.study.sampling.DESIGN_COLUMNS`).
    results : the held result rows (any subset of the design, with ``realization``, ``horizon``
        and the quantity columns), or None.
    parallel : decide the sequences on every core (:func:`pipeline.execution.forking.fork_map`; they are
        independent, and each is decided by the same code either way). For a process that
        holds no threads of its own: the analyze and report stages, not simulate's rounds,
        which may run beside a dask cluster's threads.

    Returns
    -------
    :class:`Plan`; ``needed`` marks every row outside a sequence, and in each sequence the
    replicates its rule has looked at or asks for next; ``horizon`` the horizon each must have.
    """
    from functools import partial

    from ...execution.forking import fork_map

    needed = design["sequence"].astype(str).to_numpy() == ""
    horizon = np.where(needed, float(study.simulation.t_end), np.nan)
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
    for (rows_needed, horizons), _ in decided:
        needed[rows_needed] = True
        horizon[rows_needed] = horizons
    return Plan(needed, tuple(decision for _, decision in decided), horizon)


def _ordered(rows: pd.DataFrame) -> np.ndarray:
    """A scenario's realizations in replicate order."""
    return rows.sort_values("replicate")["realization"].to_numpy(dtype=np.int64)


def _member_prefix(rows: pd.DataFrame, held: pd.DataFrame, is_held: np.ndarray) -> pd.DataFrame:
    """The held members of one scenario for replicates 0, 1, ... without a gap, in replicate order."""
    realizations = _ordered(rows)
    present = is_held[realizations]
    length = int(np.argmin(present)) if not present.all() else len(present)
    return held.loc[realizations[:length]]


def _outcome_prefix(rows: pd.DataFrame, held: pd.DataFrame, is_held: np.ndarray, event: str) -> np.ndarray:
    """0/1/NaN outcomes of ``event`` for the replicates 0, 1, ... of one scenario that the
    results hold without a gap (NaN: a member the probability does not count); ``is_held``: one
    bool per design row."""
    members = _member_prefix(rows, held, is_held)
    if not len(members):
        return np.empty(0)
    counted, happened = event_outcomes(members, event)
    return np.where(counted, happened.astype(np.float64), np.nan)


class _Reader:
    """The settled readings of one scenario's members: replicates 0 .. n-1 viewed at a horizon,
    or None unless the results hold every one of them at that horizon or a longer one. Readings
    are kept per (event, horizon, n, confidence): a replay asks for the same ones many times."""

    def __init__(self, rows: pd.DataFrame, held: pd.DataFrame, is_held: np.ndarray, sub_window_length: float):
        self.realizations = _ordered(rows)
        self.held, self.is_held, self.length = held, is_held, sub_window_length
        self.kept: dict[tuple, SettledRate | None] = {}

    def __call__(self, event: str, horizon: float, n: int, confidence: float) -> SettledRate | None:
        key = (event, float(horizon), int(n), float(confidence))
        if key not in self.kept:
            self.kept[key] = self._read(*key)
        return self.kept[key]

    def _read(self, event: str, horizon: float, n: int, confidence: float) -> SettledRate | None:
        if n > len(self.realizations):
            raise ValueError(f"a rule asked for {n} members of a scenario of {len(self.realizations)}")
        wanted = self.realizations[:n]
        if not self.is_held[wanted].all():
            return None
        members = self.held.loc[wanted]
        if not (members["horizon"].to_numpy(dtype=np.float64) >= horizon * (1 - HORIZON_TOLERANCE)).all():
            return None
        return settled_reading(members, event, horizon, self.length, confidence)


def _rows_for(rows: pd.DataFrame, members: int, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """(the design rows of replicates 0 .. members-1, their horizon)."""
    chosen = rows.index[rows["replicate"].to_numpy() < members].to_numpy()
    return chosen, np.full(len(chosen), float(horizon))


def _decide_sequence(study, specs: dict, sequence: str, rows: pd.DataFrame, held: pd.DataFrame,
                     is_held: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], SequenceDecision]:
    """One sequence's rule replayed on the held results: ((the design rows it needs, their
    horizons), its decision)."""
    confidence = study.analysis.confidence
    simulation = study.simulation
    t_end = float(simulation.t_end)
    names = rows["scenario"].astype(str).unique()
    first = specs[names[0]]
    if sequence.startswith("precision/"):
        precision = first.precision
        outcomes = {event: _outcome_prefix(rows, held, is_held, event) for event in precision.events}
        decision = precision_stop(outcomes, precision.half_width, precision.batch, precision.max_replicates,
                                  confidence)
        wanted = rows["replicate"].to_numpy() < decision.replicates_needed
        chosen = rows.index[wanted].to_numpy()
        return ((chosen, np.full(len(chosen), t_end)),
                SequenceDecision(sequence, "precision", first.candidate, decision.decided, decision,
                                 scenario=first.name))
    if sequence.startswith("rates/"):
        precision = first.precision
        reader = _Reader(rows, held, is_held, simulation.sub_window_length)
        decision = settled_precision(lambda event, horizon, n: reader(event, horizon, n, confidence),
                                     tuple(ONSET_EVENTS), precision.rate_events, precision.relative_half_width,
                                     precision.batch, precision.max_replicates, simulation.rate_horizons(),
                                     simulation.first_rate_level())
        case = first.name.split("/", 1)[1]  # rates/<candidate>/<case> -> the case's own scenario name
        return (_rows_for(rows, decision.members, decision.horizon),
                SequenceDecision(sequence, "rates", first.candidate, decision.done, decision, scenario=case,
                                 members=first.name))
    envelope = study.envelope
    by_speed = {float(specs[name].value): rows[rows["scenario"] == name] for name in names}
    if envelope.method == "curve" and envelope.is_rate:
        readers = {rpm: _Reader(point, held, is_held, simulation.sub_window_length) for rpm, point in by_speed.items()}
        found: dict[str, RateEnvelope] = {}
        for event in envelope.onsets():
            found[event] = search_rate_envelope(
                sorted(by_speed), lambda rpm, horizon, n, level, e=event: readers[rpm](e, horizon, n, level),
                envelope.target.rate_per_hour, envelope.batch, envelope.max_replicates, simulation.rate_horizons(),
                envelope.edge_resolution, envelope.edge_budget, confidence, simulation.first_rate_level())
        wanted: dict[float, tuple[float, int]] = {}
        for result in found.values():  # the onsets' needs merged: the most members, the longest horizon
            for rpm, (horizon, members) in result.needed().items():
                before = wanted.get(rpm, (0.0, 0))
                wanted[rpm] = (max(before[0], horizon), max(before[1], members))
        pieces = [_rows_for(by_speed[rpm], members, horizon) for rpm, (horizon, members) in wanted.items()]
        chosen = np.concatenate([p[0] for p in pieces]) if pieces else np.empty(0, dtype=np.int64)
        horizons = np.concatenate([p[1] for p in pieces]) if pieces else np.empty(0)
        points = tuple(sorted((float(specs[name].value), str(name)) for name in names))
        return ((chosen, horizons),
                SequenceDecision(sequence, "envelope", first.candidate, all(r.done for r in found.values()), found,
                                 weight_on_bit=float(first.value2), points=points))
    if envelope.method == "curve":
        members = {rpm: _member_prefix(point, held, is_held) for rpm, point in by_speed.items()}
        event, target = envelope.event, envelope.target

        def severity(prefix, level):
            counted, happened = event_outcomes(prefix, event)
            return probability_row(int(counted.sum()), int((counted & happened).sum()), level)

        curve = search_curve(sorted(by_speed), members, severity, target, envelope.batch,
                             envelope.max_replicates, confidence, adjust_for_looks=ADJUST_ENVELOPE_LOOKS,
                             measure=PROBABILITY)
        counts = {point.rpm: point.replicates for point in curve.points}
        counts.update(curve.requests)
        chosen = _first_replicates(by_speed, counts)
        return ((chosen, np.full(len(chosen), t_end)),
                SequenceDecision(sequence, "envelope", first.candidate, curve.done, curve,
                                 weight_on_bit=float(first.value2)))
    outcomes = {rpm: _outcome_prefix(point, held, is_held, envelope.event) for rpm, point in by_speed.items()}
    search = search_boundary(sorted(by_speed), outcomes, envelope.target, envelope.batch,
                             envelope.max_replicates, confidence, adjust_for_looks=ADJUST_ENVELOPE_LOOKS,
                             check_first_depth=True)
    counts = {point.rpm: point.replicates for point in search.evaluated}
    for rpm, count in search.requests.items():
        counts[rpm] = max(counts.get(rpm, 0), count)
    chosen = _first_replicates(by_speed, counts)
    return ((chosen, np.full(len(chosen), t_end)),
            SequenceDecision(sequence, "envelope", first.candidate, search.done, search,
                             weight_on_bit=float(first.value2)))


def settled_views(plan: Plan) -> dict[str, tuple[float, int, str, str]]:
    """{scenario of rate members: (horizon s, members, the scenario whose rates they give, path)}
    from the finished rules of ``plan``: what :func:`pipeline.analysis.rates.tables.rate_tables`
    reads by the settled rule (a case's rate members give the case's onset rates; an envelope
    speed's its own, at the most members and the longest horizon any of its onsets' rules read)."""
    views = {}
    for decision in plan.sequences:
        if decision.kind == "rates":
            rule = decision.decision
            views[decision.members] = (rule.horizon, rule.members, decision.scenario, rule.path)
        elif decision.kind == "envelope" and isinstance(decision.decision, dict):
            scenario_of = dict(decision.points)
            for envelope in decision.decision.values():
                for rpm, (horizon, members) in envelope.needed().items():
                    name = scenario_of[rpm]
                    path = next((p.path for p in envelope.points if p.rpm == rpm), "")
                    before = views.get(name)
                    if before is not None:
                        horizon, members = max(horizon, before[0]), max(members, before[1])
                        path = before[3] or path
                    views[name] = (horizon, members, name, path)
    return views


def _first_replicates(by_speed: dict[float, pd.DataFrame], counts: dict[float, int]) -> np.ndarray:
    """The design rows of replicates 0 .. count - 1 at every speed of ``counts``."""
    chosen = [by_speed[float(rpm)].index[by_speed[float(rpm)]["replicate"].to_numpy() < count].to_numpy()
              for rpm, count in counts.items()]
    return np.concatenate(chosen) if chosen else np.empty(0, dtype=np.int64)


class ResultsPlan:
    """What :meth:`pipeline.store.results.ResultParts.read` needs to read a sequential design's
    results: called with the held results, it returns ``(needed, horizon, done)``, and it keeps the
    :class:`Plan` it reached, which :meth:`decided_for` hands to the analysis instead of
    replaying the rules a second time (2-3 s a replay in the design review)."""

    def __init__(self, study, design: pd.DataFrame):
        self.study, self.design = study, design
        self._last: tuple[np.ndarray, Plan] | None = None

    def __call__(self, held: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, bool]:
        decided = plan_realizations(self.study, self.design, held, parallel=True)
        realizations = held["realization"].to_numpy(dtype=np.int64) if len(held) else np.empty(0, np.int64)
        self._last = (realizations, decided)
        return decided.needed, decided.horizon, decided.done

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
