"""The operating envelope of a rate target: every lattice speed read where its hazard has
settled, the edges where the rate crosses the target, and members added where an edge is
uncertain until it is known to +-``edge_resolution``.

What this module is for: a drilling engineer needs "safe below 41.4 rpm [41.0, 41.8] at 10 kN",
the same (within its interval) whichever seed is drawn. The rule, replayed from scratch on the
members held (every decision reads a fixed prefix of a speed's members at a fixed horizon, so a
replay asks for the same members whatever else is held):

1. **First looks.** Every speed of the lattice at the first horizon, ``batch``, ``2 batch``, ...
   members (:func:`pipeline.analysis.envelope.search.look_schedule`) until its settled rate
   (:func:`pipeline.analysis.rates.settled.settled_rate`) has an interval, at the looks' Bonferroni
   level, below or above the target: *safe* or *unsafe* (every member touching before the
   burn-in is unsafe); still straddling at ``max_replicates``: *undecided*. A rate that reads
   "not settled" gets more members once, then a longer horizon, up to the longest
   (:func:`pipeline.analysis.rates.settled.next_step`); there it is *not settled*.
2. **Edges.** In rpm order, between a speed known safe and the next one known unsafe (or the other
   way round) the rate crosses the target: an edge, rising or falling. The speeds between them
   (undecided or not settled), those two and one more known speed on each side form its window;
   :func:`pipeline.analysis.envelope.edges.fit_edge` reads the edge and its interval from their
   onsets and member-hours (speeds whose every member touched before the burn-in, and speeds not
   settled by the longest horizon, hold no rate and are left out, by name). Where the interval
   reaches an end of the window, the window takes the next speed there.
3. **Refinement.** While an edge's interval is wider than +-``edge_resolution``, the two speeds
   beside its estimate get twice their members at their horizon, up to ``edge_max_replicates``;
   every speed of a window must read settled (step 1's path), or it is not used.

The safe ranges and unsafe bands follow from the edges (:func:`ranges`): a range ends at an edge,
never at one undecided or unsettled speed; such a speed inside a range is named in its note.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np

from ..rates.settled import LONGER_HORIZON, MORE_MEMBERS, SettledRate, longest_view, next_step
from .edges import FALLING, RISING, EdgeFit, fit_edge
from .search import look_schedule

SAFE, UNSAFE, UNDECIDED, NOT_SETTLED = "safe", "unsafe", "undecided", "not settled"
BASIS_INTERVAL = "interval"
BASIS_ESTIMATE = "estimate at the last look"
BASIS_ALL_BEFORE = "every member before the burn-in"
BASIS_NOT_SETTLED = "not settled by the longest horizon"

#: Edge outcomes: refined to the resolution; its budget spent first; bounded by a speed it could
#: not fit (the crossing lies beyond the fitted speeds, before a speed whose members all touched
#: before the burn-in, say: more members at the fitted ones cannot narrow it); open at the
#: lattice's end; fewer than two speeds to fit.
RESOLVED, BUDGET, BOUNDED, OPEN, NO_FIT = "resolved", "budget reached", "bounded", "open", "no fit"

#: Refinement iterations a replay makes at most (each doubles the members of two speeds or raises
#: a horizon, so a study reaches its budget long before).
MAX_ITERATIONS = 200

#: (rpm, horizon s, members) -> the settled reading of a speed's first ``members`` members at that
#: horizon, or None when the results do not hold them yet.
Reader = Callable[[float, float, int, float], "SettledRate | None"]


@dataclass(frozen=True)
class PointState:
    """Where a speed's sampling stands: its horizon level (an index of the horizons, which double),
    its members, and whether it has had its extra members at this level after reading "not
    settled"."""

    level: int
    members: int
    retried: bool = False


@dataclass(frozen=True)
class RatePoint:
    """One speed's reading at its final state."""

    rpm: float
    state: PointState
    horizon: float  # the horizon its rate was read at (at most its members': settled.longest_view)
    reading: SettledRate
    classification: str
    basis: str
    path: str  # how its horizon and members came about, in words ("" for a plain first look)

    @property
    def usable(self) -> bool:
        """Holds a settled rate with member-time at risk (it may enter an edge's fit)."""
        return self.reading.settled and self.reading.exposure_hours > 0


@dataclass(frozen=True)
class Edge:
    """One crossing of the target, with its window and how far its refinement came."""

    side: str  # RISING (the rate rises through the target as rpm rises) or FALLING
    below: float  # rpm of the known speed on its low side
    above: float  # rpm of the known speed on its high side
    window: tuple[float, ...]  # the speeds fitted
    left_out: tuple[tuple[float, str], ...]  # (rpm, why) of window speeds that hold no rate
    fit: EdgeFit | None
    status: str  # RESOLVED, BUDGET, OPEN or NO_FIT
    note: str

    @property
    def edge_rpm(self) -> float:
        return self.fit.edge_rpm if self.fit is not None else math.nan

    @property
    def edge_low(self) -> float:
        return self.fit.edge_low if self.fit is not None else self.below

    @property
    def edge_high(self) -> float:
        return self.fit.edge_high if self.fit is not None else self.above


@dataclass(frozen=True)
class RateEnvelope:
    """The state of the rule after one replay: ``requests`` (rpm -> (horizon s, members) a speed
    must have next) until ``done``; the speeds' readings, the edges and the ranges."""

    done: bool
    requests: dict[float, tuple[float, int]]
    states: dict[float, PointState]
    points: tuple[RatePoint, ...]
    edges: tuple[Edge, ...]
    target: float
    horizons: tuple[float, ...]
    look_confidence: float
    edge_resolution: float
    edge_max_replicates: int

    def needed(self) -> dict[float, tuple[float, int]]:
        """rpm -> (horizon, members): what every speed's decisions read, and what is asked next."""
        out = {rpm: (self.horizons[s.level], s.members) for rpm, s in self.states.items()}
        for rpm, (horizon, members) in self.requests.items():
            held = out.get(rpm, (0.0, 0))
            out[rpm] = (max(held[0], horizon), max(held[1], members))
        return out

    @property
    def realizations(self) -> int:
        return sum(members for _, members in self.needed().values())


def horizon_levels(shortest: float, longest: float) -> tuple[float, ...]:
    """The horizons shortest, 2 shortest, 4 shortest, ... up to ``longest`` (s)."""
    shortest, longest = float(shortest), float(longest)
    if not (math.isfinite(shortest) and shortest > 0 and longest >= shortest):
        raise ValueError(f"horizons need 0 < shortest <= longest, got {shortest} and {longest}")
    levels = [shortest]
    while 2 * levels[-1] <= longest * (1 + 1e-12):
        levels.append(2 * levels[-1])
    return tuple(levels)


def _classify(reading: SettledRate, target: float) -> tuple[str, str]:
    if reading.all_before_burn_in:
        return UNSAFE, BASIS_ALL_BEFORE
    if not reading.settled:
        return NOT_SETTLED, BASIS_NOT_SETTLED
    if reading.ci_high <= target:
        return SAFE, BASIS_INTERVAL
    if reading.ci_low > target:
        return UNSAFE, BASIS_INTERVAL
    return UNDECIDED, BASIS_ESTIMATE


class _Pending(Exception):
    """A reading the results do not hold yet."""


def search_rate_envelope(lattice: Sequence[float], read: Reader, target: float, batch: int, max_replicates: int,
                         horizons: Sequence[float], edge_resolution: float, edge_max_replicates: int,
                         confidence: float = 0.95, first_level: int = 0) -> RateEnvelope:
    """Replay the rule (module docstring) on the members ``read`` can give.

    Parameters
    ----------
    lattice : the speeds, rpm, increasing.
    read : (rpm, horizon, members, confidence) -> :class:`SettledRate` of those members, or None
        when they are not held at that horizon yet.
    target : the largest acceptable onset rate, per hour (> 0).
    batch, max_replicates : the first looks (:func:`look_schedule`).
    horizons : the horizon levels, s (:func:`horizon_levels`); every speed starts at
        ``first_level`` and is read at a shorter one where most of its members touch before the
        late half (:func:`pipeline.analysis.rates.settled.longest_view`).
    edge_resolution : the half-width an edge's interval is refined to, rpm (> 0).
    edge_max_replicates : the most members a speed takes (>= max_replicates).
    confidence : level of the edges' intervals; the first looks test at
        1 - (1 - confidence) / looks (Bonferroni over one speed's looks).
    """
    target = float(target)
    if not (math.isfinite(target) and target > 0):
        raise ValueError(f"target must be a positive rate per hour, got {target}")
    if not (math.isfinite(edge_resolution) and edge_resolution > 0):
        raise ValueError(f"edge_resolution must be a positive number of rpm, got {edge_resolution}")
    if edge_max_replicates < max_replicates:
        raise ValueError(f"edge_max_replicates = {edge_max_replicates} is smaller than the first looks' "
                         f"max_replicates = {max_replicates}")
    lattice = [float(r) for r in lattice]
    horizons = tuple(float(h) for h in horizons)
    looks = look_schedule(batch, max_replicates)
    look_confidence = 1.0 - (1.0 - confidence) / len(looks)
    requests: dict[float, tuple[float, int]] = {}

    def reading(rpm: float, state: PointState) -> tuple[SettledRate, int]:
        """The speed's reading at its state, and the level it was read at."""
        level, got = longest_view(lambda v: read(rpm, horizons[v], state.members, look_confidence), state.level,
                                  state.members)
        if got is None:
            raise _Pending((rpm, state))
        return got, level

    def settle(rpm: float, state: PointState, got: SettledRate, view: int) -> PointState | None:
        """The next state of a speed that reads not settled, or None at the longest horizon."""
        step = next_step(state.members, state.retried, edge_max_replicates, horizons[state.level], horizons[-1],
                         shorter=view < state.level)
        if step == MORE_MEMBERS:
            return replace(state, members=2 * state.members, retried=True)
        if step == LONGER_HORIZON:
            return PointState(state.level + 1, state.members, False)
        return None

    # 1. first looks, speed by speed
    states: dict[float, PointState] = {}
    paths: dict[float, list[str]] = {}
    for rpm in lattice:
        state, path = PointState(first_level, looks[0]), []
        try:
            while True:
                got, view = reading(rpm, state)
                if not got.settled:
                    following = settle(rpm, state, got, view)
                    if following is None:
                        break
                    path.append(_settle_words(got, following, horizons))
                    state = following
                    continue
                classification, _ = _classify(got, target)
                later = [n for n in looks if n > state.members]
                if classification != UNDECIDED or not later:
                    break
                state = replace(state, members=later[0])
        except _Pending:
            requests[rpm] = (horizons[state.level], state.members)
        states[rpm], paths[rpm] = state, path
    if requests:
        return RateEnvelope(False, requests, states, (), (), target, horizons, look_confidence, edge_resolution,
                            edge_max_replicates)

    # 2-3. edges and refinement
    for _ in range(MAX_ITERATIONS):
        points = {rpm: _point(rpm, states[rpm], *reading(rpm, states[rpm]), target, horizons, paths[rpm])
                  for rpm in lattice}
        edges = _edges(lattice, points, target, confidence, edge_resolution, edge_max_replicates)
        settling: dict[float, PointState] = {}  # window speeds that read not settled: their next state
        raised: dict[float, PointState] = {}  # window speeds behind the longest horizon of their edge
        refining: dict[float, PointState] = {}  # the speeds beside an unresolved edge: twice the members
        for edge in edges:
            speeds = edge.window + tuple(r for r, _ in edge.left_out)
            for rpm in speeds:
                point = points[rpm]
                if not point.reading.settled and rpm not in settling:
                    following = settle(rpm, point.state, point.reading, horizons.index(point.horizon))
                    if following is not None:
                        settling[rpm] = following
            # an edge's speeds are read at one horizon: where one needed a longer one to settle, the
            # others run to it too (rates of two horizons are not one curve while a hazard still moves)
            top = max(points[r].state.level for r in speeds)
            for rpm in speeds:
                if points[rpm].state.level < top and rpm not in settling:
                    raised[rpm] = PointState(top, points[rpm].state.members, False)
            if edge.status in (RESOLVED, BUDGET, BOUNDED) or edge.fit is None:
                continue
            for rpm in _beside(edge):
                state = points[rpm].state
                if state.members < edge_max_replicates:
                    refining[rpm] = replace(state, members=min(2 * state.members, edge_max_replicates))
        if not (settling or raised or refining):
            return RateEnvelope(True, {}, states, tuple(points[r] for r in lattice), tuple(edges), target, horizons,
                                look_confidence, edge_resolution, edge_max_replicates)
        for rpm, state in settling.items():
            paths[rpm] = paths[rpm] + [_settle_words(points[rpm].reading, state, horizons)]
            states[rpm] = state
        for rpm, state in raised.items():
            paths[rpm] = paths[rpm] + [f"run to {horizons[state.level]:g} s with the other speeds of its edge"]
            states[rpm] = state
        for rpm, state in refining.items():
            if rpm not in settling and rpm not in raised:  # a speed whose horizon moves waits for its reading
                states[rpm] = _larger(states[rpm], state)
        missing = {rpm: (horizons[states[rpm].level], states[rpm].members) for rpm in {**settling, **raised, **refining}
                   if read(rpm, horizons[states[rpm].level], states[rpm].members, look_confidence) is None}
        if missing:
            return RateEnvelope(False, missing, states, (), (), target, horizons, look_confidence, edge_resolution,
                                edge_max_replicates)
    raise AssertionError(f"the rate envelope did not finish in {MAX_ITERATIONS} iterations")


def _larger(a: PointState | None, b: PointState) -> PointState:
    """The state that asks for at least what both ask (level and members never go down)."""
    if a is None:
        return b
    level = max(a.level, b.level)
    retried = (a.retried if a.level == level else False) or (b.retried if b.level == level else False)
    return PointState(level, max(a.members, b.members), retried)


def _settle_words(got: SettledRate, following: PointState, horizons: Sequence[float]) -> str:
    what = (f"{following.members} members" if following.retried and horizons[following.level] == got.t_end_s
            else f"{horizons[following.level]:g} s")
    return (f"not settled at {got.t_end_s:g} s (the hazard {got.trend_words()}, p = {got.p_settled:.2g}): "
            f"then {what}")


def _point(rpm: float, state: PointState, got: SettledRate, view: int, target: float, horizons,
           path: list[str]) -> RatePoint:
    classification, basis = _classify(got, target)
    return RatePoint(rpm, state, horizons[view], got, classification, basis, "; ".join(path))


def _edges(lattice: list[float], points: dict[float, RatePoint], target: float, confidence: float,
           resolution: float, budget: int) -> list[Edge]:
    """Every crossing between consecutive known speeds of opposite sides, fitted."""
    known = [r for r in lattice if points[r].classification in (SAFE, UNSAFE)]
    edges = []
    for below, above in zip(known, known[1:]):
        low_class, high_class = points[below].classification, points[above].classification
        if low_class == high_class:
            continue
        side = RISING if low_class == SAFE else FALLING
        edges.append(_fit_window(lattice, points, below, above, side, target, confidence, resolution, budget))
    return edges


def _fit_window(lattice: list[float], points: dict[float, RatePoint], below: float, above: float, side: str,
                target: float, confidence: float, resolution: float, budget: int) -> Edge:
    index = {r: i for i, r in enumerate(lattice)}
    first, last = index[below], index[above]
    # one more known speed of the same side beyond each end, when there is one
    if first > 0 and points[lattice[first - 1]].classification == points[below].classification:
        first -= 1
    if last < len(lattice) - 1 and points[lattice[last + 1]].classification == points[above].classification:
        last += 1
    while True:
        window = lattice[first:last + 1]
        used = [r for r in window if points[r].usable]
        left_out = tuple((r, "every member touched before the burn-in" if points[r].reading.all_before_burn_in
                          else "not settled by the longest horizon" if not points[r].reading.settled
                          else "no member-time at risk") for r in window if not points[r].usable)
        fit = None
        if len(used) >= 2:
            fit = fit_edge(used, [points[r].reading.events for r in used],
                           [points[r].reading.exposure_hours for r in used], target, side, confidence)
            # the interval reaches an end of the fitted speeds: take the next speed there, if any
            if fit.open_low and used[0] == window[0] and first > 0:
                first -= 1
                continue
            if fit.open_high and used[-1] == window[-1] and last < len(lattice) - 1:
                last += 1
                continue
            bounded = _bounded(fit, lattice, window, used, points, side)
            clamped = bounded != fit
            fit = bounded
        break
    return _edge(side, below, above, tuple(used), left_out, fit, points, resolution, budget,
                 clamped if len(used) >= 2 else False)


def _bounded(fit: EdgeFit, lattice: list[float], window: list[float], used: list[float],
             points: dict[float, RatePoint], side: str) -> EdgeFit:
    """An interval that reaches an end of the fitted speeds ends at the next speed beyond them
    known on the far side of the target (one whose members all touched before the burn-in, say:
    certain, but with no rate to fit), which bounds the crossing; it stays open only at the
    lattice's end."""
    def beyond(low_end: bool) -> float | None:
        edge_of = used[0] if low_end else used[-1]
        wanted = (SAFE if side == RISING else UNSAFE) if low_end else (UNSAFE if side == RISING else SAFE)
        ahead = [r for r in lattice if (r < edge_of if low_end else r > edge_of)]
        for r in (reversed(ahead) if low_end else ahead):
            if points[r].classification == wanted:
                return r
        return None

    low, high, open_low, open_high = fit.edge_low, fit.edge_high, fit.open_low, fit.open_high
    if open_low and (bound := beyond(True)) is not None:
        low, open_low = bound, False
    if open_high and (bound := beyond(False)) is not None:
        high, open_high = bound, False
    return replace(fit, edge_low=low, edge_high=high, open_low=open_low, open_high=open_high)


def _beside(edge: Edge) -> tuple[float, ...]:
    """The two fitted speeds beside the edge's estimate (the end pair when it lies at an end)."""
    used = np.asarray(edge.window)
    upper = int(np.clip(np.searchsorted(used, edge.fit.edge_rpm, side="right"), 1, len(used) - 1))
    return float(used[upper - 1]), float(used[upper])


def _edge(side, below, above, used, left_out, fit, points, resolution, budget, clamped=False) -> Edge:
    words = {RISING: "rises", FALLING: "falls"}[side]
    reasons: dict[str, list[str]] = {}
    for r, why in left_out:
        reasons.setdefault(why, []).append(f"{r:g}")
    missing = "".join(f"; {', '.join(speeds)} rpm left out ({why})" for why, speeds in reasons.items())
    if fit is None:
        return Edge(side, below, above, used, left_out, None, NO_FIT,
                    f"the rate {words} through the target between {below:g} and {above:g} rpm; fewer than two "
                    f"speeds there hold a settled rate{missing}")
    edge = Edge(side, below, above, used, left_out, fit, OPEN, "")
    beside = _beside(edge)
    members = {r: points[r].state.members for r in beside}
    if fit.open_low or fit.open_high:
        status, what = OPEN, (f"the interval reaches {fit.edge_low if fit.open_low else fit.edge_high:g} rpm, the "
                              "end of the lattice")
    elif clamped and fit.half_width > resolution and fit.edge_rpm in (fit.rpm[0], fit.rpm[-1]):
        status, what = BOUNDED, (f"it lies beyond the fitted speeds, before {fit.edge_high if fit.edge_rpm == fit.rpm[-1] else fit.edge_low:g} "
                                 "rpm, which has no rate to fit: more members cannot narrow it")
    elif fit.half_width <= resolution:
        status, what = RESOLVED, f"+-{fit.half_width:.2f} rpm (asked: +-{resolution:g})"
    elif all(n >= budget for n in members.values()):
        status, what = BUDGET, (f"+-{fit.half_width:.2f} rpm: the budget of {budget} members is reached at "
                                f"{' and '.join(f'{r:g}' for r in beside)} rpm (asked: +-{resolution:g})")
    else:
        status, what = OPEN, f"+-{fit.half_width:.2f} rpm so far"
    basis = (f"a straight log-rate over {', '.join(f'{r:g}' for r in fit.rpm)} rpm" if fit.basis == "log-linear"
             else f"{fit.rpm[0]:g} and {fit.rpm[-1]:g} rpm alone (a straight log-rate over {len(used)} speeds did not "
                  f"fit, p = {fit.lack_of_fit_p:.2g})")
    note = f"{what}; from {basis}{missing}"
    return Edge(side, below, above, used, left_out, fit, status, note)


def ranges(envelope: RateEnvelope, low: float, high: float) -> list[dict]:
    """The safe ranges and unsafe bands between the edges, in rpm order: each a dict with ``kind``
    (safe, unsafe or unknown), ``rpm_from``/``rpm_to`` (an edge's estimate, or the lattice's end),
    the interval of each end (``from_low``, ``from_high``, ``to_low``, ``to_high``: NaN at a
    lattice end), ``open_below``/``open_above`` (it reaches the lattice's end, and may extend
    beyond it), ``certain`` (every speed in it is known on its side by its interval) and ``note``
    (the speeds in it that are undecided or not settled, by name)."""
    edges = sorted(envelope.edges, key=lambda e: (e.below, e.above))
    points = {p.rpm: p for p in envelope.points}
    out = []
    start = None  # the edge a range starts at
    for edge in edges + [None]:
        lower_rpm = low if start is None else start.edge_rpm if start.fit is not None else start.below
        upper_rpm = high if edge is None else edge.edge_rpm if edge.fit is not None else edge.above
        if edge is not None:
            kind = SAFE if edge.side == RISING else UNSAFE
        elif start is not None:
            kind = UNSAFE if start.side == RISING else SAFE
        else:  # no edge at all: the known speeds say which
            known = {p.classification for p in envelope.points if p.classification in (SAFE, UNSAFE)}
            kind = known.pop() if len(known) == 1 else "unknown"
        inside = [p for p in envelope.points if lower_rpm <= p.rpm <= upper_rpm]
        doubtful = [p for p in inside if p.classification in (UNDECIDED, NOT_SETTLED)
                    and not (start is not None and start.below <= p.rpm <= start.above)
                    and not (edge is not None and edge.below <= p.rpm <= edge.above)]
        certain = all(p.classification == kind for p in inside
                      if not (start is not None and start.below <= p.rpm <= start.above)
                      and not (edge is not None and edge.below <= p.rpm <= edge.above))
        note = "; ".join(f"{p.rpm:g} rpm {p.classification} ({_rate_words(p)})" for p in doubtful)
        out.append({"kind": kind, "rpm_from": float(lower_rpm), "rpm_to": float(upper_rpm),
                    "from_low": math.nan if start is None else float(start.edge_low),
                    "from_high": math.nan if start is None else float(start.edge_high),
                    "to_low": math.nan if edge is None else float(edge.edge_low),
                    "to_high": math.nan if edge is None else float(edge.edge_high),
                    "open_below": start is None, "open_above": edge is None, "certain": bool(certain),
                    "note": note})
        start = edge
    del points
    return out


def _rate_words(point: RatePoint) -> str:
    r = point.reading
    if not math.isfinite(r.rate_per_hour):
        return "no rate"
    return (f"{r.rate_per_hour:.3g} [{r.ci_low:.3g}, {r.ci_high:.3g}] per hour at {point.horizon:g} s"
            + ("" if r.settled else ", still moving"))


def edge_words(estimate: float, low: float, high: float) -> str:
    """An edge in words: its estimate and interval to a tenth of an rpm ("41.4 [41.0, 41.8]")."""
    return f"{estimate:.1f} [{low:.1f}, {high:.1f}]"


def range_words(row) -> str:
    """A safe range or unsafe band of ``envelope_bands`` (a row with the :func:`ranges` fields) in
    words: "30 - 41.4 [41.0, 41.8]", each end an edge with its interval or the lattice's end."""
    start = f"{row.rpm_from:g}" if row.open_below else edge_words(row.rpm_from, row.from_low, row.from_high)
    end = f"{row.rpm_to:g}" if row.open_above else edge_words(row.rpm_to, row.to_low, row.to_high)
    return f"{start} - {end}"
