"""Sampling until a rate per hour is known to a relative precision.

``scenarios.precision: {relative_half_width: 0.2, rate_events: [contact], ...}`` runs batches of
replicates until each listed onset rate's exact Poisson interval (pipeline/analysis/rates/tables.py) has
a half-width of at most 20 % of the rate, on the fixed schedule of looks of
:func:`pipeline.analysis.review.paired.precision_looks`. Two things end it early, because more members
cannot help there: a rate that is *not stationary by t_end* (the remedy is a longer horizon,
which ``execution.keep_end_states`` continues instead of restarting), and every member having its
onset before the burn-in. A rate with no onset at all never meets a relative target; it runs to
``max_replicates`` and says so.

Like :func:`~pipeline.analysis.review.paired.precision_stop`, each look is judged on a prefix of the
replicates alone, so a replay from scratch after every batch asks for the same realizations.
"""

from __future__ import annotations

import math
from typing import Callable, Mapping, Sequence

import pandas as pd

from ..review.paired import PrecisionDecision, precision_looks


def relative_half_width(rate: float, low: float, high: float) -> float:
    """Half the interval's width over the rate (inf when the rate is 0 or unknown)."""
    if not (math.isfinite(rate) and rate > 0 and math.isfinite(low) and math.isfinite(high)):
        return math.inf
    return (high - low) / (2.0 * rate)


def rate_precision_stop(members: pd.DataFrame, rate_of: Callable[[pd.DataFrame, str], dict],
                        events: Sequence[str], target: float, batch: int, max_replicates: int) -> PrecisionDecision:
    """Stop at the first look where every event's onset rate is known to +-``target`` (relative).

    Parameters
    ----------
    members : one scenario's held members for replicates 0, 1, ... without a gap, in order.
    rate_of : ``(members, event) -> rate row`` with ``rate_per_hour, ci_low, ci_high, stationary``
        and ``all_before_burn_in`` (pipeline.analysis.rates.tables.first_event_rate).
    events : the onset events, e.g. ``("contact",)``.
    target : relative half-width, in (0, 1).
    batch, max_replicates : the schedule of looks.
    """
    if not 0.0 < target < 1.0:
        raise ValueError(f"relative_half_width must lie in (0, 1), got {target}")
    widths: Mapping[str, float] = {}
    looks = precision_looks(batch, max_replicates)
    for position, n in enumerate(looks, start=1):
        if n > len(members):
            return PrecisionDecision(replicates_needed=n, decided=False, half_widths=dict(widths), look=position,
                                     reason=f"waiting for replicates: look {position} needs {n}, "
                                            f"{len(members)} available")
        rows = {event: rate_of(members.iloc[:n], event) for event in events}
        widths = {event: relative_half_width(row["rate_per_hour"], row["ci_low"], row["ci_high"])
                  for event, row in rows.items()}
        unsteady = [event for event, row in rows.items() if not row["stationary"]]
        if unsteady:
            return PrecisionDecision(replicates_needed=n, decided=True, half_widths=dict(widths), look=position,
                                     reason=f"not stationary by t_end ({', '.join(unsteady)}): more members do not "
                                            "help, a longer t_end does", missed=tuple(unsteady))
        early = [event for event, row in rows.items() if row.get("all_before_burn_in")]
        if early and len(early) == len(events):
            return PrecisionDecision(replicates_needed=n, decided=True, half_widths=dict(widths), look=position,
                                     reason="every member's onset comes before the burn-in: P = 1 within any "
                                            "exposure", missed=())
        missed = tuple(event for event, width in widths.items() if not width <= target and event not in early)
        if not missed:
            return PrecisionDecision(replicates_needed=n, decided=True, half_widths=dict(widths), look=position,
                                     reason="relative half-width met")
    missed = tuple(event for event, width in widths.items() if not width <= target)
    return PrecisionDecision(replicates_needed=looks[-1], decided=True, half_widths=dict(widths), look=len(looks),
                             reason=f"maximum reached (missed: {', '.join(missed)})" if missed else
                             "relative half-width met", missed=missed)
