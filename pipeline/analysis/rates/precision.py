"""Sampling a case's onset rates until they are known to a relative precision, at a horizon where
they have settled.

``scenarios.precision: {relative_half_width: 0.25, rate_events: [contact], ...}`` runs the case's
*rate members* (they stop at their first sustained backward whirl, which comes after a contact, so
both onsets are whole) in batches, on the fixed schedule of looks of
:func:`pipeline.analysis.review.stopping_rule.precision_looks`, until each listed onset rate's exact
interval has a half-width of at most 25 % of the rate. Every look reads the settled rule
(:func:`pipeline.analysis.rates.settled.settled_rate`) of both onsets, contact and sustained
backward whirl (the verdict table reads both):

- a rate that reads "not settled" gets more members first (twice as many: the check's power grows
  with the onsets, and a false alarm goes away with them), then a longer horizon (the same members
  continued), up to ``simulation.max_rate_horizon``; only there may it stay "not settled", and the
  decision says which path it took (:func:`pipeline.analysis.rates.settled.next_step`);
- every member having its onset before the burn-in ends it (certain within any exposure);
- a rate with no onset at all never meets a relative target: it runs to ``max_replicates`` and
  says so.

Like the other sequential rules, each look reads a fixed prefix of the members at a fixed
horizon, so a replay from scratch asks for the same members whatever else is held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

from ..review.stopping_rule import precision_looks
from .settled import GIVE_UP, MORE_MEMBERS, SettledRate, longest_view, next_step


def relative_half_width(rate: float, low: float, high: float) -> float:
    """Half the interval's width over the rate (inf when the rate is 0 or unknown)."""
    if not (math.isfinite(rate) and rate > 0 and math.isfinite(low) and math.isfinite(high)):
        return math.inf
    return (high - low) / (2.0 * rate)


#: (event, horizon s, members) -> the settled reading of the first ``members`` rate members at
#: that horizon, or None when the results do not hold them yet.
RateReader = Callable[[str, float, int], "SettledRate | None"]


@dataclass(frozen=True)
class RateDecision:
    """Where a case's rate members stand.

    Attributes
    ----------
    done : the rule has finished (``horizon`` and ``members`` are then what the rates read).
    horizon : the horizon the members must have (s).
    members : how many of them.
    readings : onset event -> its settled reading at (horizon, members) (empty while pending).
    half_widths : the relative half-width of each of the listed events at the last look read.
    reason : why it stopped (or what it waits for).
    path : how the horizon and the members came about, in words ("" for the plain looks).
    look : 1-based position of the last look read in the schedule.
    missed : the events that did not meet the target (or did not settle).
    """

    done: bool
    horizon: float
    members: int
    readings: dict[str, SettledRate] = field(default_factory=dict)
    half_widths: dict[str, float] = field(default_factory=dict)
    reason: str = ""
    path: str = ""
    look: int = 0
    missed: tuple[str, ...] = ()


def settled_precision(read: RateReader, events: Sequence[str], rate_events: Sequence[str], target: float,
                      batch: int, max_replicates: int, horizons: Sequence[float], first_level: int = 0
                      ) -> RateDecision:
    """Replay the rule (module docstring).

    Parameters
    ----------
    read : (event, horizon, members) -> :class:`SettledRate`, or None when not held yet.
    events : every onset read (contact, backward_whirl): each must settle.
    rate_events : those whose relative half-width must meet ``target``.
    target : relative half-width, in (0, 1).
    batch, max_replicates : the schedule of looks.
    horizons : the horizon levels, s (``Simulation.rate_horizons``): the members start at
        ``first_level``; an onset is read at a shorter one where most of them have it before the
        late half (:func:`pipeline.analysis.rates.settled.longest_view`).
    """
    if not 0.0 < target < 1.0:
        raise ValueError(f"relative_half_width must lie in (0, 1), got {target}")
    looks = precision_looks(batch, max_replicates)
    level, members, retried = first_level, looks[0], False
    path: list[str] = []
    widths: dict[str, float] = {}
    while True:
        horizon = horizons[level]
        views = {event: longest_view(lambda v, e=event, m=members: read(e, horizons[v], m), level, members)
                 for event in events}
        readings = {event: got for event, (_, got) in views.items()}
        look = sum(1 for n in looks if n <= members)
        if any(r is None for r in readings.values()):
            return RateDecision(False, horizon, members, {}, dict(widths),
                                f"waiting for {members} members at {horizon:g} s", "; ".join(path), look)
        shorter = any(views[event][0] < level for event in events if not readings[event].settled)
        widths = {event: relative_half_width(readings[event].rate_per_hour, readings[event].ci_low,
                                             readings[event].ci_high) for event in rate_events}
        moving = [event for event, r in readings.items() if not r.settled]
        if moving:
            step = next_step(members, retried, max_replicates, horizon, horizons[-1], shorter=shorter)
            worst = min(moving, key=lambda e: readings[e].p_settled)
            words = (f"{', '.join(moving)} not settled at {readings[worst].t_end_s:g} s (the hazard "
                     f"{readings[worst].trend_words()}, p = {readings[worst].p_settled:.2g})")
            if step == GIVE_UP:
                return RateDecision(True, horizon, members, readings, widths,
                                    f"not settled by the longest horizon, {horizons[-1]:g} s ({', '.join(moving)})",
                                    "; ".join(path + [words]), look, tuple(moving))
            if step == MORE_MEMBERS:
                members, retried = 2 * members, True
                path.append(f"{words}: then {members} members")
            else:
                level, retried = level + 1, False
                path.append(f"{words}: then {horizons[level]:g} s")
            continue
        early = [event for event in rate_events if readings[event].all_before_burn_in]
        if early and len(early) == len(rate_events):
            return RateDecision(True, horizon, members, readings, widths,
                                "every member's onset comes before the burn-in: P = 1 within any exposure",
                                "; ".join(path), look)
        missed = tuple(event for event, width in widths.items() if not width <= target and event not in early)
        if not missed:
            return RateDecision(True, horizon, members, readings, widths, "relative half-width met",
                                "; ".join(path), look)
        later = [n for n in looks if n > members]
        if not later:
            return RateDecision(True, horizon, members, readings, widths,
                                f"maximum reached (missed: {', '.join(missed)})", "; ".join(path), look, missed)
        members = later[0]
