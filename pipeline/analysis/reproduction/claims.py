"""The paper's claims against the Monte Carlo numbers: one verdict per claim and law, computed
from the intervals, never typed by hand.

Contract: :func:`claims_table` takes the scenario view
(:func:`pipeline.analysis.summary.scenario_view`) and the crossings table
(:func:`pipeline.analysis.reproduction.crossing.crossings_table`) and evaluates every claim of
:data:`pipeline.reference.paper.CLAIMS` for every restoring law. A claim's test (a dataclass of
:mod:`pipeline.reference.paper`) finds its rows by role; its verdict is one of
:class:`pipeline.reference.vocabulary.Verdict`: ``agrees`` / ``disagrees`` when the intervals are
separated in one direction, ``inconclusive`` when they overlap, ``not testable`` when the study
lacks the rows. The ``measured`` text names the numbers in display units (mm, kN, rpm).

The paper's 13 rad/s claim is read twice (:data:`CLAIMS` adds the second reading after it): on the
mean whirl speed over the whole window of the members in contact (the view's
``backward_whirl_speed_q50``), and on the contact whirl speed of the members that enter sustained
backward whirl (:class:`SustainedBackwardWhirlSpeed`), whose per-scenario numbers
:func:`pipeline.analysis.reproduction.sustained_whirl.sustained_whirl_summary` computes from the
per-realization results; a view without them (no results given) makes that row 'not available'.

The module is long because it holds one evaluator per kind of claim test, and they share the
readers of the view and the verdict rules; split, each part would import the others' helpers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import singledispatch
from typing import Iterable, Mapping, Sequence

import numpy as np
import pandas as pd

from ...reference import paper
from ...model.kernel import SUSTAINED_BACKWARD_WHIRL
from ...reference.paper import CONTACT_LEVEL, CRITICAL_VALUES, ROLES, Role
from ...reference.vocabulary import EVENTS as EVENT_WORDS
from ...reference.vocabulary import Verdict, parameter, quantity
from .crossing import OUTSIDE_SWEEP
from .sustained_whirl import with_sustained_whirl
from ..summary import rows_of_role

CLAIMS_COLUMNS = ["claim_id", "section", "statement", "law", "measured", "verdict"]

#: Two medians differ only when their intervals are separated *and* they differ by more than this
#: fraction of the larger one: displacements saturate at the wall clearance, where micrometres of
#: Hertz penetration would otherwise decide a comparison.
MEDIAN_RESOLUTION = 0.01

AGREES, DISAGREES = Verdict.AGREES.value, Verdict.DISAGREES.value
INCONCLUSIVE, NOT_TESTABLE = Verdict.INCONCLUSIVE.value, Verdict.NOT_TESTABLE.value

Crossings = Mapping[tuple[str, str, str], Mapping] | pd.DataFrame

P_AFTER = EVENT_WORDS["contact_after_burn_in"].short  # the event every contact claim reads


def combine_verdicts(verdicts: Iterable[str]) -> str:
    """One verdict for a claim made of several parts.

    'disagrees' if any part disagrees; 'agrees' if every part agrees; 'not testable' if no part
    could be tested; 'inconclusive' otherwise (a part inconclusive or not testable).
    """
    verdicts = list(verdicts)
    if not verdicts or all(v == NOT_TESTABLE for v in verdicts):
        return NOT_TESTABLE
    if DISAGREES in verdicts:
        return DISAGREES
    if all(v == AGREES for v in verdicts):
        return AGREES
    return INCONCLUSIVE


def compare_intervals(a: tuple[float, float, float], b: tuple[float, float, float], resolution: float = 0.0) -> str:
    """Verdict of the claim "A is larger than B" from (estimate, low, high) triples.

    'agrees' when A's interval lies above B's (and the estimates differ by more than
    ``resolution`` times the larger magnitude), 'disagrees' when it lies below (same proviso),
    'inconclusive' when they overlap, 'not testable' when a number is missing.
    """
    if any(not math.isfinite(v) for v in (*a, *b)):
        return NOT_TESTABLE
    gap = abs(a[0] - b[0]) > resolution * max(abs(a[0]), abs(b[0]))
    if a[1] > b[2] and gap:
        return AGREES
    if a[2] < b[1] and gap:
        return DISAGREES
    return INCONCLUSIVE


def level_verdict(triple: tuple[float, float, float], above: bool, level: float = CONTACT_LEVEL) -> str:
    """Does the probability lie above (``above``) or below ``level``, by its interval?"""
    estimate, low, high = triple
    if not all(math.isfinite(v) for v in triple):
        return NOT_TESTABLE
    if (low > level) if above else (high < level):
        return AGREES
    if (high < level) if above else (low > level):
        return DISAGREES
    return INCONCLUSIVE


# ------------------------------------------------------------------------------------------
# reading the view
def _at(rows: pd.DataFrame, value: float) -> pd.Series | None:
    if rows.empty:
        return None
    match = rows[np.isclose(rows["value"].to_numpy(dtype=np.float64), value, rtol=1e-9, atol=1e-12)]
    if match.empty or not match["n"].iloc[0] > 0:
        return None
    return match.iloc[0]


def _triple(row: pd.Series, column: str) -> tuple[float, float, float]:
    """(estimate, low, high) of a probability ``p_<e>`` or a median ``<q>_q50`` column."""
    def get(name):
        value = row.get(name, math.nan)
        return math.nan if value is None or pd.isna(value) else float(value)
    return get(column), get(f"{column}_low"), get(f"{column}_high")


def _fmt(triple: tuple[float, float, float], scale: float = 1.0, digits: int = 2, unit: str = "") -> str:
    if not math.isfinite(triple[0]):
        return "n/a"
    estimate, low, high = (v * scale for v in triple)
    text = f"{estimate:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"
    return text + (f" {unit}" if unit else "")


def _point(role: Role, value: float) -> str:
    """How a sentence names a point of the role's study: ``f = 1 Hz``, ``306 mm`` -> ``D_s = 306 mm``."""
    return parameter(ROLES[Role(role)].parameters[0]).point(value)


def _name(what: str) -> str:
    """The name of an event probability or a median quantity in a sentence."""
    if what in EVENT_WORDS:
        return "P(contact)" if what == "contact" else EVENT_WORDS[what].short
    return f"median {quantity(what).symbol}"


def _measure(row: pd.Series, what: str) -> tuple[tuple[float, float, float], str, float]:
    """(triple, formatted numbers, resolution) of an event probability or a median quantity."""
    if what in EVENT_WORDS:
        return _triple(row, f"p_{what}"), _fmt(_triple(row, f"p_{what}")), 0.0
    q = quantity(what)
    triple = _triple(row, f"{what}_q50")
    return triple, _fmt(triple, q.scale, q.decimals, q.shown_unit), MEDIAN_RESOLUTION


def _nothing_happened(a: tuple, b: tuple, what: str) -> bool:
    return what in EVENT_WORDS and a[0] == 0.0 and b[0] == 0.0


def _crossing_map(crossings: Crossings | None) -> dict[tuple[str, str, str], dict]:
    if crossings is None:
        return {}
    if isinstance(crossings, pd.DataFrame):
        return {(str(r["role"]), str(r["medium"]), str(r["law"])): r.to_dict() for _, r in crossings.iterrows()}
    return {tuple(str(k) for k in key): dict(value) for key, value in crossings.items()}


def _unit(role: Role) -> str:
    return parameter(ROLES[Role(role)].parameters[0]).shown_unit


def _crossing_text(c: Mapping, role: Role, medium: str) -> str:
    unit = _unit(role)
    status = c.get("status")
    if status == "never":
        return f"{medium}: {P_AFTER} < {CONTACT_LEVEL:g} over the whole sweep (crossing above " \
               f"{c['low']:g} {unit})"
    if status == "always":
        return f"{medium}: {P_AFTER} > {CONTACT_LEVEL:g} over the whole sweep (crossing below " \
               f"{c['high']:g} {unit})"
    if status == "insufficient":
        return f"{medium}: fewer than two points with members"
    if status == OUTSIDE_SWEEP:
        note = _note(c)
        return f"{medium}: no crossing within the sweep ({note or 'the fitted curve crosses outside it'})"
    extra = ", slope not significant" if status == "non-monotone" else ""
    return f"{medium}: {P_AFTER} = {CONTACT_LEVEL:g} at {c['estimate']:.1f} [{_bound(c['low'])}, " \
           f"{_bound(c['high'])}] {unit}{extra}"


def _bound(value) -> str:
    """A crossing's bound in a sentence; NaN (a degenerate bootstrap bound, see its note): unbounded."""
    return f"{float(value):.1f}" if _finite(value) else "unbounded"


def _finite(value) -> bool:
    try:
        return value is not None and math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def _note(c: Mapping) -> str:
    note = c.get("note")
    return "" if note is None or (isinstance(note, float) and math.isnan(note)) else str(note)


def _crossing_interval(c: Mapping) -> tuple[float, float, float] | None:
    """(estimate, low, high) of a crossing; a NaN bound of an estimate (a degenerate bootstrap
    bound, :func:`~pipeline.analysis.reproduction.crossing.crossing`) is unbounded on its side."""
    status = c.get("status")
    if status in ("ok", "non-monotone"):
        low, high = float(c["low"]), float(c["high"])
        return float(c["estimate"]), (low if math.isfinite(low) else -math.inf), \
            (high if math.isfinite(high) else math.inf)
    if status == "never":
        return math.inf, float(c["low"]), math.inf
    if status == "always":
        return -math.inf, -math.inf, float(c["high"])
    return None


# ------------------------------------------------------------------------------------------
# one evaluator per kind of test: (test, view, crossings, law) -> (measured, verdict)
@singledispatch
def evaluate(test, view: pd.DataFrame, crossings: Crossings | None, law: str) -> tuple[str, str]:
    raise TypeError(f"no evaluator for a claim test of type {type(test).__name__}")


@evaluate.register
def _(test: paper.MediaComparison, view, crossings, law):
    air, mud = rows_of_role(view, test.role, law, "air"), rows_of_role(view, test.role, law, "mud")
    parts, verdicts = [], []
    for value in (air["value"] if not air.empty else []):
        a_row, m_row = _at(air, value), _at(mud, value)
        if a_row is None or m_row is None:
            continue
        a, a_text, resolution = _measure(a_row, test.quantity)
        m, m_text, _ = _measure(m_row, test.quantity)
        verdicts.append(NOT_TESTABLE if _nothing_happened(a, m, test.quantity)
                        else compare_intervals(a, m, resolution))
        parts.append(f"{_name(test.quantity)} air {a_text} vs mud {m_text} at {_point(test.role, value)}")
    if not parts:
        return f"no point of role '{test.role}' run in both air and mud", NOT_TESTABLE
    return "; ".join(parts), combine_verdicts(verdicts)


@evaluate.register
def _(test: paper.ValueComparison, view, crossings, law):
    rows = rows_of_role(view, test.role, law, test.medium)
    a_row, b_row = _at(rows, test.larger), _at(rows, test.smaller)
    if a_row is None or b_row is None:
        missing = [_point(test.role, v) for v, r in ((test.larger, a_row), (test.smaller, b_row)) if r is None]
        return f"no {test.medium} run of role '{test.role}' at {', '.join(missing)}", NOT_TESTABLE
    a, a_text, resolution = _measure(a_row, test.quantity)
    b, b_text, _ = _measure(b_row, test.quantity)
    verdict = NOT_TESTABLE if _nothing_happened(a, b, test.quantity) else compare_intervals(a, b, resolution)
    text = (f"{_name(test.quantity)} {_point(test.role, test.larger)} {a_text} vs {_point(test.role, test.smaller)} "
            f"{b_text} ({test.medium})")
    return text, verdict


@evaluate.register
def _(test: paper.ContactPattern, view, crossings, law):
    rows = rows_of_role(view, test.role, law, test.medium)
    parts, verdicts = [], []
    for value, expect_contact in [*((v, True) for v in test.contact), *((v, False) for v in test.no_contact)]:
        row = _at(rows, value)
        if row is None:
            parts.append(f"{_point(test.role, value)}: not run")
            verdicts.append(NOT_TESTABLE)
            continue
        triple = _triple(row, "p_contact_after_burn_in")
        verdicts.append(level_verdict(triple, above=expect_contact))
        parts.append(f"{_point(test.role, value)}: {_fmt(triple)}")
    expected = "; ".join(f"{'contact' if c else 'none'} at {', '.join(_point(test.role, v) for v in values)}"
                         for c, values in ((True, test.contact), (False, test.no_contact)) if values)
    text = f"{P_AFTER} ({test.medium}; paper: {expected}; read as > / < {CONTACT_LEVEL:g}): " + \
        "; ".join(parts)
    return text, combine_verdicts(verdicts)


@evaluate.register
def _(test: paper.Trend, view, crossings, law):
    """Agrees when the medians at the smallest and largest value differ in the claimed direction
    (intervals separated, :func:`compare_intervals`) and no pair of neighbouring values differs
    significantly the other way; disagrees when the ends differ the other way or a neighbouring
    pair does; inconclusive otherwise."""
    rows = rows_of_role(view, test.role, law, test.medium)
    rows = rows[rows["n"] > 0] if not rows.empty else rows
    if len(rows) < 2:
        return f"fewer than two {test.medium} runs of role '{test.role}'", NOT_TESTABLE
    triples = [_triple(r, f"{test.quantity}_q50") for _, r in rows.iterrows()]
    values = rows["value"].to_numpy(dtype=np.float64)
    oriented = (lambda hi, lo: compare_intervals(hi, lo, MEDIAN_RESOLUTION)) if test.increasing else \
        (lambda hi, lo: compare_intervals(lo, hi, MEDIAN_RESOLUTION))
    ends = oriented(triples[-1], triples[0])
    reversals = [oriented(triples[i + 1], triples[i]) == DISAGREES for i in range(len(triples) - 1)]
    verdict = DISAGREES if ends == DISAGREES or any(reversals) else ends
    q = quantity(test.quantity)
    parts = [f"{_point(test.role, v)}: {_fmt(t, q.scale, q.decimals, q.shown_unit)}" for v, t in zip(values, triples)]
    return f"{_name(test.quantity)} ({test.medium}) " + "; ".join(parts), verdict


@evaluate.register
def _(test: paper.CriticalValue, view, crossings, law):
    value = CRITICAL_VALUES[(test.role, test.medium)]
    unit = _unit(test.role)
    c = _crossing_map(crossings).get((str(test.role), test.medium, law))
    if c is None:
        return f"no {test.medium} crossing for role '{test.role}'", NOT_TESTABLE
    text = _crossing_text(c, test.role, test.medium) + f" vs paper {value:g} {unit}"
    status = c.get("status")
    if status in ("insufficient", OUTSIDE_SWEEP):  # no point estimate: an extrapolation tests nothing
        return text, NOT_TESTABLE
    if status == "never":  # the crossing lies above the sweep
        return text, INCONCLUSIVE if value > c["low"] else DISAGREES
    if status == "always":  # below the sweep
        return text, INCONCLUSIVE if value < c["high"] else DISAGREES
    if not (math.isfinite(c["low"]) and math.isfinite(c["high"])):
        return text, NOT_TESTABLE
    if status == "non-monotone":
        return text, INCONCLUSIVE
    return text, AGREES if c["low"] <= value <= c["high"] else DISAGREES


@evaluate.register
def _(test: paper.CrossingOrder, view, crossings, law):
    table = _crossing_map(crossings)
    air, mud = table.get((str(test.role), "air", law)), table.get((str(test.role), "mud", law))
    if air is None or mud is None:
        return f"crossings of role '{test.role}' missing for {'air' if air is None else 'mud'}", NOT_TESTABLE
    text = _crossing_text(air, test.role, "air") + "; " + _crossing_text(mud, test.role, "mud")
    a, m = _crossing_interval(air), _crossing_interval(mud)
    if a is None or m is None:  # insufficient or outside the sweep: nothing to order
        return text, NOT_TESTABLE
    if "non-monotone" in (air.get("status"), mud.get("status")):
        return text, INCONCLUSIVE
    if air.get("status") == mud.get("status") and air.get("status") in ("never", "always"):
        return text, INCONCLUSIVE
    if m[1] > a[2]:
        return text, AGREES
    if m[2] < a[1]:
        return text, DISAGREES
    return text, INCONCLUSIVE


@evaluate.register
def _(test: paper.BackwardWhirlSpeed, view, crossings, law):
    """Median backward whirl speed in contact within the tolerance of the paper's, every air point."""
    rows = rows_of_role(view, test.role, law, "air")
    if rows.empty:
        return f"no air run of role '{test.role}'", NOT_TESTABLE
    parts, verdicts = [], []
    for _, row in rows.iterrows():
        triple = _triple(row, "backward_whirl_speed_q50")
        if not math.isfinite(triple[0]):
            parts.append(f"{_point(test.role, row['value'])}: no member whirls backward in contact")
            verdicts.append(NOT_TESTABLE)
            continue
        verdicts.append(_speed_verdict(triple, test.speed, test.tolerance))
        parts.append(f"{_fmt(triple, unit='rad/s')} at {_point(test.role, row['value'])}")
    text = f"median backward whirl speed in contact (air, paper {test.speed:g} rad/s +- " \
           f"{test.tolerance:.0%}): " + "; ".join(parts)
    return text, combine_verdicts(verdicts)


def _speed_verdict(triple: tuple[float, float, float], speed: float, tolerance: float) -> str:
    """A median speed (estimate, low, high) against ``speed`` +- ``tolerance`` (a fraction): agrees
    when its interval lies inside the band, disagrees when outside it, inconclusive otherwise; a
    missing bound stands at the estimate."""
    lo = speed * (1 + tolerance)  # -14.3 rad/s for -13 and 10 %
    hi = speed * (1 - tolerance)  # -11.7 rad/s
    estimate, low, high = triple
    if not (math.isfinite(low) and math.isfinite(high)):
        low = high = estimate
    if lo <= low and high <= hi:
        return AGREES
    if high < lo or low > hi:
        return DISAGREES
    return INCONCLUSIVE


def _mud_rows(view: pd.DataFrame, role: Role, law: str) -> pd.DataFrame:
    """The mud rows of a role that have members."""
    rows = rows_of_role(view, role, law, "mud")
    return rows[rows["n"] > 0] if not rows.empty else rows


@evaluate.register
def _(test: paper.LevelInMud, view, crossings, law):
    rows = _mud_rows(view, test.role, law)
    if rows.empty:
        return f"no mud run of role '{test.role}'", NOT_TESTABLE
    parts, verdicts = [], []
    for _, row in rows.iterrows():
        triple = _triple(row, f"p_{test.event}")
        verdicts.append(level_verdict(triple, above=test.above))
        part = f"{_fmt(triple)} at {_point(test.role, row['value'])}"
        if test.event == "contact_after_burn_in":
            part += f" (over the whole run {_fmt(_triple(row, 'p_contact'))})"
        parts.append(part)
    what = f"paper: {test.paper_says}, read as {'>' if test.above else '<'} {CONTACT_LEVEL:g}"
    return f"{_name(test.event)} in mud ({what}): " + "; ".join(parts), combine_verdicts(verdicts)


@evaluate.register
def _(test: paper.SpeedBound, view, crossings, law):
    """v_max in mud: agrees when its q95 < the bound, disagrees when its median > the bound."""
    rows = _mud_rows(view, test.role, law)
    if rows.empty:
        return f"no mud run of role '{test.role}'", NOT_TESTABLE
    parts, verdicts = [], []
    for _, row in rows.iterrows():
        q50, q95, top = (float(row[c]) for c in ("v_max_q50", "v_max_q95", "v_max_max"))
        if not math.isfinite(q95):
            verdicts.append(NOT_TESTABLE)
        elif q95 < test.bound:
            verdicts.append(AGREES)
        elif q50 > test.bound:
            verdicts.append(DISAGREES)
        else:
            verdicts.append(INCONCLUSIVE)
        parts.append(f"q95 {q95:.3f} m/s (median {q50:.3f}, max {top:.3f}) at {_point(test.role, row['value'])}")
    return f"v_max in mud vs paper {test.bound:g} m/s: " + "; ".join(parts), combine_verdicts(verdicts)


# ------------------------------------------------------------------------------------------
# the second reading of "backward whirl maintained around 13 rad/s": the members that whirl
# backward for good, and their whirl rate while on the wall
@dataclass(frozen=True)
class SustainedBackwardWhirlSpeed:
    """The median contact whirl speed of the members that enter sustained backward whirl lies
    within the tolerance of the paper's, at every air point (the test of the second reading)."""

    role: Role = Role.COLLISION_FREQUENCY
    speed: float = paper.BACKWARD_WHIRL_SPEED
    tolerance: float = paper.BACKWARD_WHIRL_TOLERANCE


def _seconds(value: float) -> str:
    return f"{value:.1f} s" if math.isfinite(value) else "beyond T"


@evaluate.register
def _(test: SustainedBackwardWhirlSpeed, view, crossings, law):
    """Median contact whirl speed of the members in sustained backward whirl, every air point."""
    rows = rows_of_role(view, test.role, law, "air")
    if rows.empty:
        return f"no air run of role '{test.role}'", NOT_TESTABLE
    if "sustained_contact_whirl_speed_q50" not in rows.columns:
        return ("not available: no per-realization results were given to read the members in sustained "
                "backward whirl from (claims_table's results)"), NOT_TESTABLE
    parts, verdicts = [], []
    for _, row in rows.iterrows():
        point = _point(test.role, row["value"])
        n, k = (int(row.get(c)) if _finite(row.get(c)) else 0
                for c in ("n_sustained_members", "n_sustained_backward_whirl"))
        entered = _fmt(_triple(row, "p_sustained_backward_whirl"))
        triple = _triple(row, "sustained_contact_whirl_speed_q50")
        if not math.isfinite(triple[0]):
            parts.append(f"{point}: no member in sustained backward whirl on the wall ({k} of {n} entered)")
            verdicts.append(NOT_TESTABLE)
            continue
        verdicts.append(_speed_verdict(triple, test.speed, test.tolerance))
        median, low, high = _triple(row, "sustained_entry_time_q50")
        entry = (f"median entry {_seconds(median)} [{_seconds(low)}, {_seconds(high)}]" if math.isfinite(median)
                 else "median entry beyond T")
        parts.append(f"{_fmt(triple, unit='rad/s')} at {point} ({k} of {n} entered, {entered} by T; {entry})")
    text = (f"median contact whirl speed of the members in sustained backward whirl (>= "
            f"{SUSTAINED_BACKWARD_WHIRL:g} s whirling backward, touching the wall; air, paper {test.speed:g} rad/s +- "
            f"{test.tolerance:.0%}): " + "; ".join(parts))
    return text, combine_verdicts(verdicts)


def _with_second_readings(claims: Sequence[paper.Claim]) -> tuple[paper.Claim, ...]:
    """The paper's claims, the 13 rad/s claim followed by its reading on sustained backward whirl."""
    out = []
    for claim in claims:
        out.append(claim)
        if isinstance(claim.test, paper.BackwardWhirlSpeed):
            out.append(paper.Claim(
                f"{claim.claim_id}_sustained", claim.section,
                claim.statement + "; second reading: the whirl rate while on the wall (contact_whirl_speed) of the "
                f"members entering sustained backward whirl (>= {SUSTAINED_BACKWARD_WHIRL:g} s of backward whirl that "
                "touched the wall)",
                SustainedBackwardWhirlSpeed(claim.test.role, claim.test.speed, claim.test.tolerance)))
    return tuple(out)


#: The claims the table evaluates: :data:`pipeline.reference.paper.CLAIMS` and the second reading of the
#: 13 rad/s claim (``backward_whirl_speed_sustained``) right after the first.
CLAIMS: tuple[paper.Claim, ...] = _with_second_readings(paper.CLAIMS)


def claims_table(
    view: pd.DataFrame,
    crossings: Crossings | None,
    laws: Sequence[str] = ("bending", "paper"),
    claims: Sequence[paper.Claim] = CLAIMS,
    results: pd.DataFrame | None = None,
    t_end: float | None = None,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """Every claim evaluated for every restoring law.

    Parameters
    ----------
    view : the scenario view of the reproduction study.
    crossings : :func:`~pipeline.analysis.reproduction.crossing.crossings_table` frame, or a dict (role,
        medium, law) -> crossing result; None when no sweep was run (the critical-value claims
        are then 'not testable').
    laws : restoring laws to evaluate ('bending', 'paper').
    claims : the claims; default :data:`CLAIMS` (the paper's and the second reading of 13 rad/s).
    results : per-realization results; the second reading of the 13 rad/s claim needs their
        ``contact_whirl_speed`` and ``sustained_backward_whirl_time``
        (:func:`~pipeline.analysis.reproduction.sustained_whirl.with_sustained_whirl`). None: the
        view's own sustained-whirl columns, and without them that row reads 'not available', 'not
        testable'.
    t_end : the horizon T, s (the censoring time of the entry into sustained backward whirl).
    confidence : level of the intervals computed from ``results``.

    Returns
    -------
    DataFrame with columns ``claim_id, section, statement, law, measured, verdict``: one row per
    claim and law, claim-major; ``verdict`` one of :class:`pipeline.reference.vocabulary.Verdict`.
    """
    view = with_sustained_whirl(view, results, t_end, confidence)
    rows = []
    for claim in claims:
        for law in laws:
            measured, verdict = evaluate(claim.test, view, crossings, str(law))
            if verdict not in {v.value for v in Verdict}:
                raise ValueError(f"claim {claim.claim_id!r} returned an unknown verdict {verdict!r}")
            rows.append({"claim_id": claim.claim_id, "section": claim.section, "statement": claim.statement,
                         "law": str(law), "measured": measured, "verdict": verdict})
    return pd.DataFrame(rows, columns=CLAIMS_COLUMNS)
