"""Rates per hour of drilling in the stationary part of each run: the tables ``rates``,
``stationary_shares``, ``rate_survival`` and (in a design review) ``rate_comparison``.

What this module is for: a window probability, "P(contact within the 40 s after a 20 s
start-up)", answers a question of the simulation's horizon, not of the operation; doubling T
changes it. A rate per hour does not depend on T once the run is stationary, so for every
scenario (each candidate x case and each envelope point) this module reports, after a burn-in:

- the onset rate per hour of wall contact and of sustained backward whirl: how often a collar
  that has not touched the wall (or whirled backward) since the start-up does so for the first
  time. Events are first occurrences after the burn-in among the members still free of the event
  there, over their member-hours at risk (censored at T or at a failure), with the exact Poisson
  interval; the mean time to the onset (1/rate) and P(event within the study's
  ``operation.exposure`` hours of drilling) = 1 - exp(-rate x exposure). A collar that touches
  keeps touching (at 44-45 rpm the impact rate of the population still grows after 250 s), so
  the onset, not a recurrence, is the event whose rate settles;
- the stationary impact rate per hour and the time shares on the wall and in sustained backward
  whirl, each with an interval across members (members are independent; their counts are not
  Poisson).

Stationarity is checked, not assumed (:mod:`pipeline.analysis.rates.hazard`): the first-event hazard by
likelihood-ratio tests over the sub-windows after the burn-in, the impact rate and the shares by
Wald tests with members as replicates. ``simulation.burn_in: auto`` takes the earliest
sub-window boundary after which the check passes (at least ``MIN_SUB_WINDOWS`` sub-windows left);
a number takes the first boundary at or after it and only checks. Where no boundary passes, the
row says "not stationary by t_end", names the horizon to extend to, and holds no rate.

This module is long because the onset rates, the impact rate, the time shares and the survival
curves share one burn-in search and one rule for members that retired at an onset, and must be
read (and changed) together.

Contract: :func:`rate_tables` takes the study, the per-realization results (with the kernel's
``swNN_*`` sub-window columns) and the base BHA parameters and returns the tables; pure
functions of tables.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
from scipy import stats

from ...model.solver import RunSettings, sub_window_column
from ...reference.vocabulary import ONSET_EVENTS
from ...study.schema import ENVELOPE_GROUP, MIN_SUB_WINDOWS
from . import hazard
from ..intervals import verdict
from .settled import SettledRate, longest_view, settled_rate
from ..probabilities import status_is

#: Significance level of every stationarity check: a run is called stationary after a boundary
#: when no check rejects a constant rate there at 5 %.
STATIONARITY_ALPHA = 0.05

#: The first events a rate is reported for, with the kernel's sub-window column of their first
#: state and the words of a table.
FIRST_EVENTS = {
    "contact": ("first_contact_time", ONSET_EVENTS["contact"]),
    "backward_whirl": ("first_backward_whirl_time", ONSET_EVENTS["backward_whirl"]),
}

#: The recurrent quantities: per-member values per second in each sub-window.
IMPACT_EVENT = "impact"

#: Time shares reported in ``stationary_shares``, from the kernel's sub-window columns.
SHARES = {"contact_time_share": "contact_share", "backward_whirl_time_share": "backward_whirl_share"}

RATE_COLUMNS = ["scenario", "candidate", "case", "rpm", "weight_on_bit", "medium", "event", "members", "events",
                "exposure_hours", "rate_per_hour", "ci_low", "ci_high", "mean_time_to_event_hours",
                "exposure", "p_exposure", "p_exposure_low", "p_exposure_high", "burn_in_s", "t_end_s",
                "sub_windows_tested", "p_stationary", "stationary", "note"]
SHARE_COLUMNS = ["scenario", "candidate", "case", "rpm", "weight_on_bit", "medium", "share", "members", "value",
                 "ci_low", "ci_high", "burn_in_s", "p_stationary", "stationary", "note"]
SURVIVAL_COLUMNS = ["scenario", "candidate", "case", "rpm", "weight_on_bit", "event", "t", "survival", "survival_low",
                    "survival_high",
                    "fitted", "burn_in_s"]
COMPARISON_COLUMNS = ["candidate", "baseline", "case", "event", "rate_candidate", "rate_baseline", "ratio",
                      "ci_low", "ci_high", "events_candidate", "events_baseline", "verdict", "note"]

#: What every column of ``rates`` holds, with its unit (docs/model.md section 11).
RATE_COLUMN_UNITS = {
    "scenario": "the scenario's name", "candidate": "the candidate design ('' without candidates)",
    "case": "the case (or 'envelope' for an envelope point)", "rpm": "rotation speed, rpm",
    "weight_on_bit": "weight on bit, N", "medium": "air or mud",
    "event": "contact, backward_whirl (first-event hazards) or impact (recurrent rate)",
    "members": "members still free of the event at the burn-in (all ok members for 'impact')",
    "events": "onsets after the burn-in (impacts for 'impact')",
    "exposure_hours": "member-hours observed after the burn-in (at risk, for a first event)",
    "rate_per_hour": "events / exposure_hours, 1/h (NaN: not stationary by t_end)",
    "ci_low": "lower bound of the rate, 1/h (exact Poisson for first events, t across members for impacts)",
    "ci_high": "upper bound of the rate, 1/h", "mean_time_to_event_hours": "1 / rate_per_hour, h",
    "exposure": "operation.exposure, h", "p_exposure": "1 - exp(-rate x exposure): P(event within the exposure)",
    "p_exposure_low": "the same at ci_low", "p_exposure_high": "the same at ci_high",
    "burn_in_s": "start of the stationary part, s (a sub-window boundary)", "t_end_s": "the horizon T, s",
    "sub_windows_tested": "sub-windows after the burn-in that the stationarity check compared",
    "p_stationary": "p-value of the stationarity check after the burn-in",
    "stationary": "no check rejected a constant rate after the burn-in at 5 %",
    "note": "why a rate is missing, and what to do",
}


def _scenario_point(rows: pd.DataFrame, base_params, key: str) -> float:
    """A scenario's value of a BHA key: its design column if the design varies it, else the base."""
    if key in rows.columns:
        values = pd.to_numeric(rows[key], errors="coerce").dropna().unique()
        if len(values) == 1:
            return float(values[0])
    return float(base_params.to_dict().get(key, math.nan))


def _settings(study, rows: pd.DataFrame) -> RunSettings:
    sim = study.simulation
    dt = float(rows["dt"].iloc[0]) if "dt" in rows else float(sim.dt)
    stepping = str(rows["stepping"].iloc[0]) if "stepping" in rows else str(sim.stepping)
    return RunSettings(t_end=sim.t_end, dt=dt, burn_in=sim.window_start, stepping=stepping,
                       max_step=sim.max_step, sub_windows=sim.sub_windows)


def _matrix(rows: pd.DataFrame, name: str, K: int) -> np.ndarray:
    """(n, K) float64: the sub-window column ``name`` of every member."""
    return np.stack([rows[sub_window_column(k, name)].to_numpy(dtype=np.float64) for k in range(K)], axis=1)


def _first_boundary_at_or_after(bounds: np.ndarray, time: float) -> int:
    """Index of the first sub-window boundary at or after ``time`` (a fixed burn-in)."""
    return int(np.searchsorted(bounds[:-1], time - 1e-9 * max(time, 1.0), side="left"))


#: The least share of the horizon that the stationary part must cover: an automatic burn-in ends
#: by T / 3. Without it the search tries ever later boundaries until the test, with ever fewer
#: events, passes inside a transient: on a hazard rising from 1.4 to 4.6 per hour over 20-620 s
#: (the 44 rpm shape), 600 s runs of 2048 members passed in the last 200 s and missed the late
#: rate in 70 of 100 seeds; held to the last two thirds they read "not stationary" in 100 of 100,
#: while a constant hazard's false alarm stays at 2-5 of 100 (``python -m benchmarks.rate_power``;
#: tests/analysis/test_rate_power.py). A transient longer than T / 3 then asks for a longer run.
MIN_STATIONARY_SHARE = 2.0 / 3.0


def last_auto_burn_in(bounds: np.ndarray, first: int) -> int:
    """Index of the latest boundary an automatic burn-in may take: the last one at or before
    T (1 - MIN_STATIONARY_SHARE), at least ``first``, at most K - MIN_SUB_WINDOWS."""
    K = len(bounds) - 1
    latest = bounds[-1] * (1.0 - MIN_STATIONARY_SHARE)
    last = int(np.searchsorted(bounds[:-1], latest + 1e-9 * max(latest, 1.0), side="right")) - 1
    return max(min(last, K - MIN_SUB_WINDOWS), first)


def _choose_burn_in(p_value_at, bounds: np.ndarray, fixed: float | None,
                    earliest: float = 0.0) -> tuple[int | None, float, int]:
    """(start index or None, its p-value, the index a table shows): the auto burn-in, or the
    check at a fixed one.

    ``auto`` tries the boundaries from the first one at or after ``earliest`` (the start-up
    window, min(20 s, T/2)) to :func:`last_auto_burn_in`: from rest the first beats of the free
    vibration reach nearly twice the steady orbit (docs/model.md section 7), and with few events
    a test cannot tell them from a stationary part, so no rate starts inside them (at 45 rpm a
    120 s study with 400 members passed at 10 s and read 5.3 per hour against 7.3 from 600 s
    runs). Where fewer than MIN_SUB_WINDOWS sub-windows follow that boundary, the last
    MIN_SUB_WINDOWS are tried. Without a pass the table shows the last boundary tried."""
    K = len(bounds) - 1
    if fixed is None:
        first = max(min(_first_boundary_at_or_after(bounds, earliest), K - MIN_SUB_WINDOWS), 0)
        last = last_auto_burn_in(bounds, first)
        found = hazard.auto_burn_in(lambda k: p_value_at(k + first), last - first + MIN_SUB_WINDOWS,
                                    MIN_SUB_WINDOWS, STATIONARITY_ALPHA)
        if found is None:
            return None, p_value_at(last), last
        return found + first, p_value_at(found + first), found + first
    start = _first_boundary_at_or_after(bounds, fixed)
    if K - start < 2:  # fewer than two sub-windows left: nothing to compare
        return None, math.nan, min(start, K - 1)
    p = p_value_at(start)
    return (start if p >= STATIONARITY_ALPHA else None), p, start


def _count_p_value(per_member: np.ndarray) -> float:
    """:func:`hazard.count_trend_p_value`, NaN with fewer than two members (no spread to test on)."""
    return hazard.count_trend_p_value(per_member) if len(per_member) >= 2 else math.nan


def _missing_note(p: float, t_end: float, what: str, members: int) -> str:
    if members < 2:
        return "fewer than two members ok: no spread across members to check stationarity on"
    if not math.isfinite(p):
        return "too few sub-windows after the fixed burn-in to check stationarity"
    return _not_stationary_note(t_end, what)


#: How a rate's note begins when the rate still changes at the end of the run (a longer
#: simulation.t_end helps; ``bha extend`` raises it until no note begins so).
NOT_STATIONARY_NOTE = "not stationary by t_end"


def _not_stationary_note(t_end: float, what: str) -> str:
    return (f"{NOT_STATIONARY_NOTE}: the {what} still changes over the last two thirds of the run; "
            f"extend simulation.t_end to at least {2 * t_end:g} s")


def _member_interval(values: np.ndarray, confidence: float) -> tuple[float, float, float]:
    """Mean of independent members' values with a Student t interval (NaN for fewer than 2)."""
    values = values[np.isfinite(values)]
    if len(values) < 2:
        return (float(values.mean()) if len(values) else math.nan), math.nan, math.nan
    mean = float(values.mean())
    half = float(stats.t.ppf(0.5 + confidence / 2, len(values) - 1) * values.std(ddof=1) / math.sqrt(len(values)))
    return mean, mean - half, mean + half


def _end_times(rows: pd.DataFrame, t_end: float) -> np.ndarray:
    """Each member's observed end, s: T, or its failure time (where it is censored)."""
    ok = status_is(rows["status"], "ok")
    failure = rows["failure_time"].to_numpy(dtype=np.float64)
    return np.where(ok, t_end, np.where(np.isfinite(failure), failure, 0.0))


def first_event_rate(study, rows: pd.DataFrame, event: str, confidence: float,
                     settings: RunSettings | None = None) -> tuple[dict, np.ndarray, int]:
    """The onset rate of ``event`` (a key of :data:`FIRST_EVENTS`) over one scenario's members
    ``rows``: :func:`onset_rate` of their first occurrences, at the study's horizon, sub-windows
    and burn-in. Returns (the rate row, (the first occurrences and end times of the members at
    risk after the burn-in), the burn-in's sub-window index).

    The row holds ``members, events, exposure_hours, rate_per_hour, ci_low, ci_high, burn_in_s,
    t_end_s, sub_windows_tested, p_stationary, stationary, exposure, note``; without a
    stationary part the rate and its interval are NaN and the note says why."""
    settings = settings or _settings(study, rows)
    bounds = settings.sub_window_bounds
    t_end = float(study.simulation.t_end)
    column, words = FIRST_EVENTS[event]
    first = first_occurrence(_matrix(rows, column, len(bounds) - 1))
    row, at_risk, shown = onset_rate(first, _end_times(rows, t_end), bounds, confidence,
                                     study.simulation.window_start, settings.burn_in_time,
                                     words.split(" (")[0], t_end)
    head = {"event": event, **{key: row.pop(key) for key in ROW_HEAD}, "t_end_s": t_end,
            "sub_windows_tested": row.pop("sub_windows_tested"), "p_stationary": row.pop("p_stationary"),
            "stationary": row.pop("stationary"), "exposure": float(study.operation.exposure)}
    return {**head, **row}, at_risk, shown


def onsets_at(rows: pd.DataFrame, event: str, horizon: float, sub_window_length: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Members viewed at ``horizon`` (s, at most their own): (their first occurrences of ``event``
    in the sub-windows of [0, horizon], (n, K); their observed ends, (n,): the horizon, or the time a
    member failed before it; the sub-window bounds, (K + 1,)). A member integrated further than
    ``horizon`` reads exactly as it would have at ``horizon``: its sub-windows before it are those
    of that run (continuation is exact, pipeline/model/continuation.py), and a failure after it is
    not one yet."""
    K = int(round(float(horizon) / float(sub_window_length)))
    bounds = np.arange(K + 1, dtype=np.float64) * (float(horizon) / K)  # as RunSettings.sub_window_bounds
    first = first_occurrence(_matrix(rows, FIRST_EVENTS[event][0], K))
    failure = rows["failure_time"].to_numpy(dtype=np.float64)
    failed_before = ~status_is(rows["status"], "ok") & (failure <= horizon)
    end = np.where(failed_before, failure, float(horizon))
    return first, end, bounds


def settled_reading(rows: pd.DataFrame, event: str, horizon: float, sub_window_length: float,
                    confidence: float) -> "SettledRate":
    """:func:`pipeline.analysis.rates.settled.settled_rate` of ``rows`` viewed at ``horizon``."""
    return settled_rate(*onsets_at(rows, event, horizon, sub_window_length), confidence)


#: The first columns of a rate row, in the order the rates table has them.
ROW_HEAD = ("members", "events", "exposure_hours", "burn_in_s")


def onset_rate(first: np.ndarray, end_time: np.ndarray, bounds: np.ndarray, confidence: float,
               fixed: float | None = None, earliest: float = 0.0, words: str = "event",
               t_end: float | None = None) -> tuple[dict, tuple[np.ndarray, np.ndarray], int]:
    """The onset rate per hour of an event from its first occurrences: the hazard of the first
    occurrence since t = 0 after the burn-in, among the members still free of it there (left
    truncation), with its exact interval, or no rate where no stationary part is found.

    Parameters
    ----------
    first : (n, K) array, each member's first occurrence time (s) in its sub-window, NaN elsewhere
        (:func:`first_occurrence`).
    end_time : (n,) array, s: each member's observed end (T, or its failure time: censored there).
    bounds : (K + 1,) array, s: the sub-window boundaries, 0 to T.
    confidence : level of the interval.
    fixed : a fixed burn-in, s (``simulation.window_start``); None: the automatic one, from the
        first boundary at or after ``earliest`` (s) on.
    words : the event in words, for the note.
    t_end : the horizon T, s, for the note (default ``bounds[-1]``).

    Returns (the row ``members, events, exposure_hours, rate_per_hour, ci_low, ci_high, burn_in_s,
    sub_windows_tested, p_stationary, stationary, note``; (the first occurrences and end times of
    the members at risk after the burn-in); the burn-in's sub-window index).
    """
    K = len(bounds) - 1

    def at_risk(k: int) -> tuple[np.ndarray, np.ndarray]:
        """The members still free of the event at bounds[k] (left truncation): their first
        occurrences and end times."""
        free = ~(hazard.first_event_after(first, 0) < bounds[k])  # NaN (never) stays free
        return first[free], end_time[free]

    def p_value_at(k: int) -> float:
        first_k, end_k = at_risk(k)
        table = hazard.segment_hazard(first_k, bounds, end_k, k)
        return hazard.hazard_trend_p_value(table.events, table.exposure)

    start, p, shown = _choose_burn_in(p_value_at, bounds, fixed, earliest)
    first_free, end_free = at_risk(shown)
    table = hazard.segment_hazard(first_free, bounds, end_free, shown)
    hours = table.total_exposure / hazard.SECONDS_PER_HOUR
    row = {"members": table.members, "events": table.total_events, "exposure_hours": hours,
           "burn_in_s": float(bounds[shown]), "sub_windows_tested": K - shown,
           "p_stationary": p, "stationary": start is not None}
    t_end = float(bounds[-1]) if t_end is None else float(t_end)
    if start is None:
        row.update(rate_per_hour=math.nan, ci_low=math.nan, ci_high=math.nan, note=(
            _not_stationary_note(t_end, f"hazard of {words}") if math.isfinite(p)
            else "too few sub-windows after the fixed burn-in to check stationarity"))
    elif not hours > 0:
        already = bool(np.isfinite(hazard.first_event_after(first, 0)).any())
        row.update(rate_per_hour=math.nan, ci_low=math.nan, ci_high=math.nan, note=(
            f"every member had its first {words} before the burn-in at {bounds[shown]:g} s: the onset "
            "is faster than the sub-windows resolve" if already else "no member-time at risk after the burn-in"))
        row["all_before_burn_in"] = already
    else:
        rate, low, high = table.rate_per_hour(confidence)
        row.update(rate_per_hour=rate, ci_low=low, ci_high=high, note="")
    return row, (first_free, end_free), shown


def first_occurrence(segment_first: np.ndarray) -> np.ndarray:
    """(n, K): each member's first event time since t = 0 in its sub-window, NaN elsewhere: the
    onset of the event, whatever the member did after it."""
    out = np.full_like(segment_first, np.nan)
    seen = np.isfinite(segment_first)
    has = seen.any(axis=1)
    column = np.argmax(seen, axis=1)
    rows = np.flatnonzero(has)
    out[rows, column[has]] = segment_first[rows, column[has]]
    return out


def retirement(study, rows: pd.DataFrame) -> str:
    """The onset a scenario's members retired at (``Study.retire_at`` of its design group), or
    ``"never"`` when none did (then every member ran to T, whatever the study asked)."""
    if "retired_time" not in rows or not rows["retired_time"].notna().any():
        return "never"
    groups = rows["group"].astype(str).unique() if "group" in rows else ()
    retiring = study.retire_at()
    found = {retiring.get(group, "never") for group in groups} or {"never"}
    if len(found) > 1:
        raise ValueError(f"a scenario's members retire at different onsets: {sorted(found)}")
    return found.pop()


def measured_when_retired(event: str, retire_at: str) -> bool:
    """Whether the onset of ``event`` is complete for members that retire at ``retire_at``:
    always when they run to T; the contact onset also when they retire at sustained backward
    whirl, which needs a contact first."""
    return retire_at == "never" or event == retire_at or (event == "contact" and retire_at == "backward_whirl")


def _retired_note(retire_at: str) -> str:
    words = FIRST_EVENTS[retire_at][1].split(" (")[0]
    return (f"not measured: the members retire at their first {words} after the burn-in (envelope.rates_only), "
            "so the rest of their runs was not integrated")


def scenario_rates(study, rows: pd.DataFrame, confidence: float) -> tuple[list[dict], list[dict], list[dict]]:
    """The rate rows, share rows and survival rows of one scenario's members."""
    settings = _settings(study, rows)
    bounds = settings.sub_window_bounds
    K = len(bounds) - 1
    t_end = float(study.simulation.t_end)
    exposure_hours = float(study.operation.exposure)
    fixed = study.simulation.window_start
    ok = status_is(rows["status"], "ok")
    rate_rows, share_rows, survival_rows = [], [], []
    retire_at = retirement(study, rows)

    for event in FIRST_EVENTS:
        row, (first, end_free), shown = first_event_rate(study, rows, event, confidence, settings)
        if not measured_when_retired(event, retire_at):
            row.update(rate_per_hour=math.nan, ci_low=math.nan, ci_high=math.nan, stationary=False,
                       note=_retired_note(retire_at))
            rate_rows.append(row)
            continue
        rate_rows.append(row)
        survival_rows.extend(_survival_rows(event, first, bounds, end_free, shown, row["rate_per_hour"], confidence))

    # impacts: a recurrent count, per member and second of each sub-window (ok members only)
    impacts = _matrix(rows[ok], "impacts", K) / np.diff(bounds)
    retired = retire_at != "never"  # then the counts after the onsets are missing: nothing to test
    start, p, shown = ((None, math.nan, 0) if retired else
                       _choose_burn_in(lambda k: _count_p_value(impacts[:, k:]), bounds, fixed, settings.burn_in_time))
    lengths = np.diff(bounds)[shown:]
    per_member = (impacts[:, shown:] * lengths).sum(axis=1) / lengths.sum() * hazard.SECONDS_PER_HOUR
    mean, low, high = _member_interval(per_member, confidence) if not retired else (math.nan,) * 3
    row = {"event": IMPACT_EVENT, "members": int(ok.sum()), "events": int((impacts[:, shown:] * lengths).sum().round()),
           "exposure_hours": float(ok.sum() * lengths.sum() / hazard.SECONDS_PER_HOUR), "burn_in_s": float(bounds[shown]),
           "t_end_s": t_end, "sub_windows_tested": K - shown, "p_stationary": p, "stationary": start is not None,
           "exposure": exposure_hours}
    if retired:
        row.update(rate_per_hour=math.nan, ci_low=math.nan, ci_high=math.nan, note=_retired_note(retire_at))
    elif start is None:
        row.update(rate_per_hour=math.nan, ci_low=math.nan, ci_high=math.nan,
                   note=_missing_note(p, t_end, "impact rate", int(ok.sum())))
    else:
        row.update(rate_per_hour=mean, ci_low=max(low, 0.0) if math.isfinite(low) else low, ci_high=high, note="")
    rate_rows.append(row)

    for share, column in SHARES.items():
        values = _matrix(rows[ok], column, K)
        start, p, shown = ((None, math.nan, 0) if retired else
                           _choose_burn_in(lambda k, v=values: _count_p_value(v[:, k:]), bounds, fixed,
                                           settings.burn_in_time))
        lengths = np.diff(bounds)[shown:]
        per_member = (values[:, shown:] * lengths).sum(axis=1) / lengths.sum()
        mean, low, high = _member_interval(per_member, confidence) if not retired else (math.nan,) * 3
        stationary = start is not None
        share_rows.append({"share": share, "members": int(ok.sum()), "value": mean if stationary else math.nan,
                           "ci_low": max(low, 0.0) if stationary else math.nan,
                           "ci_high": min(high, 1.0) if stationary else math.nan,
                           "burn_in_s": float(bounds[shown]), "p_stationary": p, "stationary": stationary,
                           "note": "" if stationary else _retired_note(retire_at) if retired
                           else _missing_note(p, t_end, share.replace("_", " "), int(ok.sum()))})

    for row in rate_rows:
        if row.pop("all_before_burn_in", False):  # every member had it: certain within any exposure
            row.update(p_exposure=1.0, p_exposure_low=1.0, p_exposure_high=1.0, mean_time_to_event_hours=math.nan)
            continue
        rate = row["rate_per_hour"]
        stationary = row["stationary"] and row["event"] != IMPACT_EVENT and math.isfinite(rate)
        for name, value in (("p_exposure", rate), ("p_exposure_low", row["ci_low"]),
                            ("p_exposure_high", row["ci_high"])):
            row[name] = float(hazard.exposure_probability(value, exposure_hours)) if stationary else math.nan
        row["mean_time_to_event_hours"] = 1.0 / rate if math.isfinite(rate) and rate > 0 else math.nan
    return rate_rows, share_rows, survival_rows


def _survival_rows(event: str, first: np.ndarray, bounds: np.ndarray, end_time: np.ndarray, start: int,
                   rate_per_hour: float, confidence: float = 0.95) -> list[dict]:
    """Kaplan-Meier survival of the onset after ``bounds[start]`` of the members still free of it
    there (``first`` and ``end_time`` are theirs; scipy.stats.ecdf with right-censored data), at
    its steps, with its pointwise ``confidence`` band (Greenwood's variance on the log-log scale,
    which keeps the band inside [0, 1]) and the constant-hazard curve exp(-rate (t - b))."""
    b = float(bounds[start])
    t1 = hazard.first_event_after(first, start)
    observed = end_time > b
    if not observed.any():
        return []
    times = np.where(np.isfinite(t1) & (t1 <= end_time), t1, end_time)[observed] - b
    happened = (np.isfinite(t1) & (t1 <= end_time))[observed]
    rows = [{"event": event, "t": b, "survival": 1.0, "survival_low": 1.0, "survival_high": 1.0, "burn_in_s": b}]
    if happened.any():
        data = stats.CensoredData(uncensored=times[happened], right=times[~happened])
        curve = stats.ecdf(data).sf
        with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
            # the log-log band is undefined where S is 1 or 0 (scipy says so and gives NaN): there
            # the band is the point itself
            warnings.simplefilter("ignore", RuntimeWarning)
            band = curve.confidence_interval(confidence, method="log-log")
        lows = np.where(np.isnan(band.low.probabilities), curve.probabilities, band.low.probabilities)
        highs = np.where(np.isnan(band.high.probabilities), curve.probabilities, band.high.probabilities)
        for q, s, low, high in zip(curve.quantiles, curve.probabilities, lows, highs):
            rows.append({"event": event, "t": b + float(q), "survival": float(s), "survival_low": float(low),
                         "survival_high": float(high), "burn_in_s": b})
    last = rows[-1]
    rows.append({**last, "t": float(bounds[-1])})
    for row in rows:
        row["fitted"] = (math.exp(-rate_per_hour * (row["t"] - b) / hazard.SECONDS_PER_HOUR)
                         if math.isfinite(rate_per_hour) else math.nan)
    return rows


def _identity(study, name: str, rows: pd.DataFrame, base_params) -> dict:
    candidate = str(rows["candidate"].iloc[0]) if "candidate" in rows else ""
    group = str(rows["group"].iloc[0]) if "group" in rows else ""
    case = ENVELOPE_GROUP if group == ENVELOPE_GROUP else (name.split("/", 1)[1] if candidate else name)
    return {"scenario": name, "candidate": candidate, "case": case,
            "rpm": _scenario_point(rows, base_params, "operation.rpm"),
            "weight_on_bit": _scenario_point(rows, base_params, "operation.weight_on_bit"),
            "medium": str(rows["medium"].iloc[0])}


def settled_rows(study, rows: pd.DataFrame, horizon: float, path: str, events, confidence: float
                 ) -> tuple[list[dict], list[dict]]:
    """The rate rows and survival rows of rate members ``rows`` (the first members of a scenario,
    in replicate order) read by the settled rule at ``horizon``: each onset of ``events`` over the
    late half [T/2, T], checked against [T/4, T/2] (:mod:`pipeline.analysis.rates.settled`);
    ``path`` says how the horizon and the members came about (the row's note)."""
    length = study.simulation.sub_window_length
    exposure_hours = float(study.operation.exposure)
    levels = [h for h in study.simulation.rate_horizons() if h <= horizon * (1 + 1e-12)]
    rate_rows, survival_rows = [], []
    for event in events:
        # read where its rule read it: the longest horizon whose late half keeps a quarter at risk
        level, _ = longest_view(lambda v, e=event: settled_reading(rows, e, levels[v], length, confidence),
                                len(levels) - 1, len(rows))
        first, end, bounds = onsets_at(rows, event, levels[level], length)
        got = settled_rate(first, end, bounds, confidence)
        K = len(bounds) - 1
        row = {"event": event, "members": got.members, "events": got.events, "exposure_hours": got.exposure_hours,
               "burn_in_s": got.burn_in_s, "t_end_s": got.t_end_s, "sub_windows_tested": K - K // 4,
               "p_stationary": got.p_settled, "stationary": got.settled, "exposure": exposure_hours}
        words = FIRST_EVENTS[event][1].split(" (")[0]
        if got.all_before_burn_in:
            note = (f"every member had its first {words} before the burn-in at {got.burn_in_s:g} s: the onset is "
                    "faster than the horizon resolves")
            row.update(rate_per_hour=math.nan, ci_low=math.nan, ci_high=math.nan, p_exposure=1.0, p_exposure_low=1.0,
                       p_exposure_high=1.0, mean_time_to_event_hours=math.nan)
        elif not got.settled:
            note = (f"not settled by the longest horizon it could be read at, {got.t_end_s:g} s: the hazard "
                    f"{got.trend_words()} (p = {got.p_settled:.2g})")
            row.update(rate_per_hour=math.nan, ci_low=math.nan, ci_high=math.nan, p_exposure=math.nan,
                       p_exposure_low=math.nan, p_exposure_high=math.nan, mean_time_to_event_hours=math.nan)
        elif not got.exposure_hours > 0:
            note = "no member-time at risk after the burn-in"
            row.update(rate_per_hour=math.nan, ci_low=math.nan, ci_high=math.nan, p_exposure=math.nan,
                       p_exposure_low=math.nan, p_exposure_high=math.nan, mean_time_to_event_hours=math.nan)
        else:
            note = ""
            row.update(rate_per_hour=got.rate_per_hour, ci_low=got.ci_low, ci_high=got.ci_high,
                       mean_time_to_event_hours=1.0 / got.rate_per_hour if got.rate_per_hour > 0 else math.nan,
                       **{name: float(hazard.exposure_probability(value, exposure_hours)) for name, value in
                          (("p_exposure", got.rate_per_hour), ("p_exposure_low", got.ci_low),
                           ("p_exposure_high", got.ci_high))})
        row["note"] = "; ".join(text for text in (note, f"settled at {horizon:g} s after: {path}" if path else "")
                                if text)
        rate_rows.append(row)
        start = K // 2
        free = ~(hazard.first_event_after(first, 0) < bounds[start]) if len(first) else np.zeros(0, dtype=bool)
        if got.settled:
            survival_rows.extend(_survival_rows(event, first[free], bounds, end[free], start, row["rate_per_hour"],
                                                confidence))
    return rate_rows, survival_rows


def rate_tables(study, results: pd.DataFrame, base_params, settled: dict | None = None) -> dict[str, pd.DataFrame]:
    """``rates``, ``stationary_shares`` and ``rate_survival`` of every scenario, and in a design
    review ``rate_comparison`` (every candidate against the baseline, case by case).

    ``settled``: {scenario of rate members: (horizon s, members, the scenario whose rows they
    give, path)} (:func:`pipeline.analysis.review.sequential.settled_views`): those scenarios' onset
    rates are read by the settled rule from their first ``members`` members at that horizon, and a
    case's replace the onset rows its full runs would give (its impact rate and time shares stay
    the full runs')."""
    confidence = study.analysis.confidence
    settled = settled or {}
    members = results[results["kind"].astype(str).isin(["scenario", ENVELOPE_GROUP, "rate"])]
    if not len(members) or sub_window_column(0, "impacts") not in members.columns:
        return {}
    rates, shares, survival = [], [], []
    read: dict[str, tuple[list[dict], list[dict]]] = {}  # the scenario a rate reading is for -> its rows
    for name, rows in members.groupby("scenario", sort=False, observed=True):
        if str(name) not in settled:
            continue
        horizon, count, shown, path = settled[str(name)]
        ordered = rows.sort_values("replicate").iloc[:count]
        events = [e for e in FIRST_EVENTS if measured_when_retired(e, retirement(study, ordered))]
        read[shown] = settled_rows(study, ordered, horizon, path, events, confidence)
    for name, rows in members.groupby("scenario", sort=False, observed=True):
        if str(name) in settled and settled[str(name)][2] != str(name):
            continue  # a case's rate members: read with the case below
        identity = _identity(study, str(name), rows, base_params)
        rate_rows, share_rows, survival_rows = scenario_rates(study, rows, confidence)
        if str(name) in read:  # rate members (its own, or a case's): their settled onset rates
            onset_rows, survival_rows = read[str(name)]
            measured = {row["event"] for row in onset_rows}
            rate_rows = onset_rows + [row for row in rate_rows if row["event"] not in measured]
        rates += [{**identity, **row} for row in rate_rows]
        shares += [{**identity, **row} for row in share_rows]
        # every point's curve: the report shows the cases' and those of the speeds in or near a band
        survival += [{**{k: identity[k] for k in ("scenario", "candidate", "case", "rpm", "weight_on_bit")}, **row}
                     for row in survival_rows]
    tables = {"rates": pd.DataFrame(rates, columns=RATE_COLUMNS),
              "stationary_shares": pd.DataFrame(shares, columns=SHARE_COLUMNS),
              "rate_survival": pd.DataFrame(survival, columns=SURVIVAL_COLUMNS)}
    if study.candidates is not None:
        tables["rate_comparison"] = rate_comparison(study, tables["rates"])
    return tables


def rate_comparison(study, rates: pd.DataFrame) -> pd.DataFrame:
    """Every candidate's first-event rates over the baseline's, case by case: the ratio with the
    exact conditional (binomial) interval and a verdict. Both rates must be stationary; the
    exposure of each starts at its own burn-in."""
    confidence = study.analysis.confidence
    baseline = study.candidates.baseline
    cases = rates[rates["case"] != ENVELOPE_GROUP]
    rows = []
    for (case, event), group in cases[cases["event"].isin(list(FIRST_EVENTS))].groupby(["case", "event"], sort=False):
        base = group[group["candidate"] == baseline]
        if base.empty:
            continue
        b = base.iloc[0]
        for _, c in group[group["candidate"] != baseline].iterrows():
            row = {"candidate": c["candidate"], "baseline": baseline, "case": case, "event": event,
                   "rate_candidate": c["rate_per_hour"], "rate_baseline": b["rate_per_hour"],
                   "events_candidate": int(c["events"]), "events_baseline": int(b["events"])}
            if not (c["stationary"] and b["stationary"]):
                row.update(ratio=math.nan, ci_low=math.nan, ci_high=math.nan, verdict="unknown",
                           note="a rate is not stationary by t_end")
            elif not (c["exposure_hours"] > 0 and b["exposure_hours"] > 0):
                row.update(ratio=math.nan, ci_low=math.nan, ci_high=math.nan, verdict="unknown",
                           note="no member-time at risk after the burn-in in one of the two")
            else:
                ratio, low, high = hazard.rate_ratio_interval(int(c["events"]), float(c["exposure_hours"]),
                                                              int(b["events"]), float(b["exposure_hours"]),
                                                              confidence)
                row.update(ratio=ratio, ci_low=low, ci_high=high, verdict=verdict(low, high, null=1.0),
                           note="" if int(c["events"]) + int(b["events"]) else "no event in either")
            rows.append(row)
    return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)
