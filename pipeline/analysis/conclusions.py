"""The conclusions of a study, in sentences written from its tables: what a design review reads
first. One row per sentence, with its kind (what it speaks about) and its level (``finding``;
``note`` for the line said first, what a run of this size can and cannot tell; or ``warning``
where a number is not to be trusted as it stands: a precision target missed, a Sobol estimate
outside [0, 1], failed members).

A run whose estimates mostly miss their precision target opens on one scope line (kind
``scope``): it shows every kind of result, with wide intervals at its size. The Sobol indices that
are not resolved are said in one sentence for the whole sensitivity design, not one per quantity;
a resolved quantity has its own sentence.

It is long because each kind of sentence (rates, bands, headline, sensitivity, the paper's claims,
envelope, audit, precision, failures) has a writer of its own over its own table; they share only
the vocabulary and the scope rule.

Contract: :func:`conclusions_table` takes the other analysis tables of the study (as
:func:`pipeline.analysis.study_tables.analyze_tables` makes them) and returns ``kind, level,
text``. It computes no new statistic: every number it writes is read from a table.
"""

from __future__ import annotations

import math

import pandas as pd

from ..reference.quantities import in_kN
from .envelope.rate_envelope import edge_words, range_words
from ..reference.vocabulary import (
    EVENTS,
    HEADLINE_EVENTS,
    QUANTITIES,
    format_probability,
    law_label,
    parameter,
    quantity,
)
from .sobol import outside_unit_interval
from .summary import scenario_labels

CONCLUSION_COLUMNS = ["kind", "level", "text"]

#: A Sobol total index above this is "dominant" for a quantity; below SOBOL_NEGLIGIBLE negligible.
SOBOL_DOMINANT = 0.5
SOBOL_NEGLIGIBLE = 0.05

#: The largest confidence half-width of a total index the conclusions call resolved.
SOBOL_RESOLVED = 0.2

#: How many scenarios the headline sentences name one by one before they summarize by medium.
MAX_NAMED_SCENARIOS = 6


def _probability(row) -> str:
    return format_probability(row["estimate"], row["ci_low"], row["ci_high"])


def _headline(tables: dict[str, pd.DataFrame], scenarios: list[str], labels: dict[str, str]) -> list[tuple[str, str, str]]:
    probabilities = tables.get("probabilities")
    if probabilities is None or not scenarios:
        return []
    out = []
    rows = probabilities[probabilities["scenario"].astype(str).isin(scenarios)]
    rare = _rare_estimates(tables)
    for event in HEADLINE_EVENTS:
        part = rows[rows["event"] == event]
        if part.empty:
            continue
        short = EVENTS[event].short
        if part["scenario"].nunique() <= MAX_NAMED_SCENARIOS:
            bits = [f"{labels.get(r.scenario, r.scenario)} "
                    + (_rare_probability(rare[(str(r.scenario), event)], r._asdict())
                       if (str(r.scenario), event) in rare else _probability(r._asdict()))
                    for r in part.itertuples()]
            out.append(("headline", "finding", f"{short}: " + "; ".join(bits) + "."))
            continue
        medium_of = tables["scenarios"].set_index("scenario")["medium"].astype(str) if "scenarios" in tables else None
        for medium, group in part.groupby(part["scenario"].map(medium_of) if medium_of is not None else "all"):
            out.append(("headline", "finding", _range_sentence(short, str(medium), group, labels)))
    return out


def _rare_estimates(tables: dict[str, pd.DataFrame]) -> dict[tuple[str, str], dict]:
    """The rare-event rows by (scenario, event)."""
    rare = tables.get("rare_events")
    if rare is None or rare.empty:
        return {}
    return {(str(row["scenario"]), str(row["event"])): row.to_dict() for _, row in rare.iterrows()}


def _rare_probability(rare: dict, plain: dict) -> str:
    """A headline probability that subset simulation estimated: that estimate with the wider of
    its repeat and within-run intervals, unless the level check flagged it or it never reached
    the event (then the plain estimate, and why)."""
    plain_text = f"plain {int(plain['successes'])} of {int(plain['trials'])}"
    if bool(rare.get("flagged")):
        return (f"{_probability(plain)} (plain; the subset-simulation estimate is flagged by its level check "
                f"and is no answer)")
    if not bool(rare.get("reached")):
        return f"{_probability(plain)} (plain; subset simulation did not reach the event)"
    return (f"{rare['probability']:.2g} [{rare['ci_low']:.2g}, {rare['ci_high']:.2g}] (subset simulation, "
            f"{int(rare['repeats'])} repeats, c.o.v. {rare['cov']:.2f}; {plain_text})")


def _range_sentence(short: str, medium: str, group: pd.DataFrame, labels: dict[str, str]) -> str:
    n = int(group["trials"].sum())
    if int(group["successes"].sum()) == 0:
        return (f"{short} in {medium}: none in {n} realizations of {len(group)} scenarios (each upper bound at most "
                f"{group['ci_high'].max():.2g}).")
    low, high = group.loc[group["estimate"].idxmin()], group.loc[group["estimate"].idxmax()]
    return (f"{short} in {medium}: from {_probability(low)} ({labels.get(low['scenario'], low['scenario'])}) to "
            f"{_probability(high)} ({labels.get(high['scenario'], high['scenario'])}) over {len(group)} scenarios.")


def _sensitivity(tables: dict[str, pd.DataFrame]) -> list[tuple[str, str, str]]:
    """A sentence per resolved quantity (its ranking), one per constant or undefined quantity, and
    one sentence for every index of the design that is not resolved (:func:`_unresolved`)."""
    sobol = tables.get("sobol")
    if sobol is None or sobol.empty:
        return []
    out = []
    unresolved, wild_resolved, estimated, n_base = [], [], 0, None
    for key, rows in sobol.groupby("quantity", sort=False):
        name = quantity(str(key)).label if str(key) in QUANTITIES else str(key)
        status = set(rows["status"].astype(str))
        if "constant" in status:
            out.append(("sensitivity", "finding", f"{name} does not vary over the Sobol design: no parameter "
                        "explains any of it."))
            continue
        if any(s.startswith("undefined") for s in status):
            out.append(("sensitivity", "warning", f"{name}: the Sobol indices are undefined ({sorted(status)[0]})."))
            continue
        estimated += 1
        n_base = int(rows["n_base"].iloc[0])
        ranked = rows.sort_values("ST", ascending=False)
        top = ranked.iloc[0]
        top_words = f"{parameter(top['parameter']).label} (ST {top['ST']:.2f} \u00b1 {top['ST_conf']:.2f})"
        rest = [f"{parameter(r['parameter']).label} ({r['ST']:.2f})" for _, r in ranked.iloc[1:3].iterrows()
                if r["ST"] >= SOBOL_NEGLIGIBLE]
        wild = rows[rows["ST"].map(outside_unit_interval) | rows["S1"].map(outside_unit_interval)]
        if outside_unit_interval(top["ST"]) or top["ST_conf"] > SOBOL_RESOLVED:
            unresolved.append({"quantity": str(key), "name": name, "parameter": str(top["parameter"]),
                               "largest": top_words + (", then " + ", ".join(rest) if rest else ""),
                               "wild": _outside_count(wild)})
            continue
        verb = "dominates" if top["ST"] >= SOBOL_DOMINANT else "matters most"
        text = f"{name}: {top_words} {verb}" + (", then " + ", ".join(rest) if rest else "") + "."
        share = rows["aleatory_share"].dropna()
        if len(share):
            text += f" The collision sequence alone explains {share.iloc[0]:.0%} of its variance."
        out.append(("sensitivity", "finding", text))
        if len(wild):
            wild_resolved.append((name, wild))
    if unresolved or wild_resolved:
        out.append(_unresolved(tables, unresolved, wild_resolved, estimated, n_base))
    return out


def _unresolved(tables: dict[str, pd.DataFrame], unresolved: list[dict], wild_resolved: list, estimated: int,
                n_base: int) -> tuple[str, str, str]:
    """One sentence for the whole Sobol design: which quantities' indices are not resolved at its N
    (by name unless it is all of them), how many estimates lie outside [0, 1], the base points the
    targets table gives for each one's largest total index, and where the estimates are shown. A
    warning where any estimate lies outside [0, 1], a finding otherwise."""
    parts = []
    if unresolved:
        names = [u["name"] for u in unresolved]
        if estimated == 1:
            who = f"The Sobol indices of {names[0]} are"
        elif len(unresolved) == estimated:
            who = f"The Sobol indices of all {estimated} quantities are"
        else:
            who = f"The Sobol indices of {_and(names)} ({len(unresolved)} of {estimated} quantities) are"
        n_wild = sum(u["wild"] for u in unresolved)
        lead = f"{who} not resolved at N = {n_base} base points"
        if n_wild:
            lead += f" ({n_wild} estimate{'s' if n_wild > 1 else ''} outside [0, 1])"
        parts.append(lead)
        if len(unresolved) == 1:
            parts.append(f"the largest estimate is {unresolved[0]['largest']}")
        needed = _needed_base_points(tables, [(u["quantity"], u["parameter"]) for u in unresolved], n_base)
        if needed:
            low, high = min(needed), max(needed)
            span = f"{low}" if low == high else f"{low} to {high}"
            whose = "its largest total index" if len(unresolved) == 1 else "their largest total indices"
            parts.append(f"the convergence table gives about {span} base points for {whose} to meet the precision "
                         f"target (half-width {_target(tables):g})")
        else:
            parts.append("more base points are needed before they mean anything")
    if wild_resolved:
        names = "; ".join(f"{parameter(r.parameter).label} for {name} (S1 {r.S1:.2f}, ST {r.ST:.2f})"
                          for name, wild in wild_resolved for r in wild.itertuples())
        if unresolved:
            parts.append(f"estimates outside [0, 1] are not resolved either: {names}")
        else:
            parts.append(f"At N = {n_base} base points, estimates outside [0, 1] are not resolved: {names}; more "
                         "base points are needed before they mean anything")
    wild = any(u["wild"] for u in unresolved) or bool(wild_resolved)
    return ("sensitivity", "warning" if wild else "finding",
            "; ".join(parts) + "; the estimates and their intervals are in the Sensitivity section.")


def _outside_count(rows: pd.DataFrame) -> int:
    """How many of these rows' S1 and ST estimates lie outside [0, 1]."""
    return int(rows["S1"].map(outside_unit_interval).sum() + rows["ST"].map(outside_unit_interval).sum())


def _and(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _needed_base_points(tables: dict[str, pd.DataFrame], pairs: list[tuple[str, str]], n_base: int) -> list[int]:
    """The base points the targets table gives for these (quantity, parameter) total indices, where
    it gives more than the design has."""
    targets = tables.get("targets")
    if targets is None or targets.empty or not {"kind", "quantity", "parameter", "needed_size"} <= set(targets):
        return []
    sobol = targets[targets["kind"].astype(str) == "sobol"]
    found = {(str(r.quantity), str(r.parameter)): r.needed_size for r in sobol.itertuples()}
    return [int(found[pair]) for pair in pairs
            if pair in found and not _missing(found[pair]) and int(found[pair]) > n_base]


def _target(tables: dict[str, pd.DataFrame]) -> float:
    targets = tables["targets"]
    return float(targets.loc[targets["kind"].astype(str) == "sobol", "target"].iloc[0])


def _estimate_name(row, labels: dict[str, str]) -> str:
    """A target's estimate in words: ``P(contact after burn-in) in air, 45 rpm``."""
    if row.get("kind") == "probability" and str(row.get("event")) in EVENTS:
        return f"{EVENTS[str(row['event'])].short} in {labels.get(row['scenario'], row['scenario'])}"
    if row.get("kind") == "sobol" and str(row.get("quantity")) in QUANTITIES and not _missing_text(row.get("parameter")):
        return f"ST of {parameter(str(row['parameter'])).label} for {quantity(str(row['quantity'])).label}"
    return str(row["estimate"])


def _missing_text(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value)) or str(value) == ""


def _precision(tables: dict[str, pd.DataFrame], labels: dict[str, str]) -> list[tuple[str, str, str]]:
    targets = tables.get("targets")
    if targets is None or targets.empty:
        return []
    relative = (targets["kind"].astype(str) == "rare_event" if "kind" in targets
                else pd.Series(False, index=targets.index))
    out = _relative_precision(targets[relative], labels)
    rates = (targets["kind"].astype(str) == "rate" if "kind" in targets
             else pd.Series(False, index=targets.index))
    out += _rate_precision(targets[rates])
    targets = targets[~relative & ~rates]
    if targets.empty:
        return out
    missed = targets[~targets["meets_target"].astype(bool)]
    target = float(targets["target"].iloc[0])
    if missed.empty:
        return out + [("precision", "finding", f"All {len(targets)} estimates meet the precision target "
                       f"(half-width {target:g}).")]
    worst = missed.sort_values("half_width", ascending=False).iloc[0]
    return out + [("precision", "warning", f"{len(missed)} of {len(targets)} estimates do not meet the precision "
                   f"target (half-width {target:g}); the widest: {_estimate_name(worst, labels)}, half-width "
                   f"{worst['half_width']:.2g}"
                   + (f", about {int(worst['needed_size'])} needed" if not _missing(worst.get("needed_size")) else "")
                   + ".")]


def _rate_precision(targets: pd.DataFrame) -> list[tuple[str, str, str]]:
    """One sentence on the cases' rates, judged by their relative half-width; a rate without an
    onset is not a miss of it (no relative width describes it), its bound is."""
    if targets.empty:
        return []
    bounded = targets["statement"].astype(str).str.contains("no onset")
    judged = targets[~bounded]
    missed = judged[~judged["meets_target"].astype(bool)]
    target = float(targets["target"].iloc[0])
    head = (f"{len(judged) - len(missed)} of {len(judged)} case rates with onsets are known to +-{target:.0%} "
            f"(the verdicts' rates)" + (f"; {int(bounded.sum())} without an onset are bounded above" if bounded.any()
                                        else ""))
    if missed.empty:
        return [("precision", "finding", head + ".")]
    worst = missed.sort_values("half_width", ascending=False).iloc[0]
    return [("precision", "warning", f"{head}; the widest: {worst['estimate']}, +-{worst['half_width']:.0%} "
             f"({worst['statement'].split(' (', 1)[-1].rstrip(')')}).")]


def _relative_precision(targets: pd.DataFrame, labels: dict[str, str]) -> list[tuple[str, str, str]]:
    """One sentence on the small probabilities, judged by their c.o.v. (never a half-width)."""
    if targets.empty:
        return []
    bits = [f"{EVENTS[str(r.event)].short if str(r.event) in EVENTS else r.event} in "
            f"{labels.get(r.scenario, r.scenario)}: c.o.v. {r.half_width:.2f}" for r in targets.itertuples()]
    missed = targets[~targets["meets_target"].astype(bool)]
    if missed.empty:
        return [("precision", "finding", f"All {len(targets)} small probabilities meet their relative precision "
                 f"target (c.o.v. <= {_targets_text(targets)}, from the spread of independent repeats where it is "
                 f"the wider): " + "; ".join(bits) + ".")]
    return [("precision", "warning", f"{len(missed)} of {len(targets)} small probabilities miss their relative "
             f"precision target (c.o.v. <= {_targets_text(targets)}): " + "; ".join(
                 f"{labels.get(r.scenario, r.scenario)}: {r.statement}" for r in missed.itertuples()) + ".")]


def _targets_text(targets: pd.DataFrame) -> str:
    values = sorted({float(v) for v in targets["target"]})
    return ", ".join(f"{v:g}" for v in values)


def _missing(value) -> bool:
    try:
        return value is None or not math.isfinite(float(value))
    except (TypeError, ValueError):
        return True


def _failures(tables: dict[str, pd.DataFrame]) -> list[tuple[str, str, str]]:
    failures = tables.get("failures")
    if failures is None or failures.empty:
        return []
    n, ok = int(failures["n"].sum()), int(failures["ok"].sum())
    if n == ok:
        return [("failures", "finding", f"All {n} realizations finished with status ok.")]
    penetration = int(failures["penetration"].sum())
    return [("failures", "warning", f"{n - ok} of {n} realizations failed ({penetration} by penetrating the wall, "
             f"counted as contacts; {n - ok - penetration} non-finite); see Failed members.")]


def _paper(tables: dict[str, pd.DataFrame]) -> list[tuple[str, str, str]]:
    out = []
    claims = tables.get("claims")
    if claims is not None and len(claims):
        for law, rows in claims.groupby("law", sort=False):
            counts = rows["verdict"].value_counts()
            words = ", ".join(f"{int(counts[v])} {v}" for v in ("agrees", "disagrees", "inconclusive", "not testable")
                              if v in counts)
            out.append(("paper", "finding", f"{law_label(law)}: of the paper's {len(rows)} claims, {words}."))
    crossings = tables.get("crossings")
    if crossings is not None and len(crossings):
        for row in crossings[crossings["law"].astype(str) == "bending"].itertuples():
            key = parameter(row.parameter)
            if row.status in ("ok", "non-monotone") and not _missing(row.estimate):
                shown = ["unbounded" if _missing(v) else f"{float(v) * key.scale:.4g}"
                         for v in (row.estimate, row.low, row.high)]
                where = f"{shown[0]} [{shown[1]}, {shown[2]}] {key.shown_unit}"
            elif row.status == "outside sweep":
                where = "no point within the sweep (the fit extrapolates beyond it)"
            elif row.status == "never":
                where = f"above {key.format(row.low)} (never within the sweep)"
            elif row.status == "always":
                where = f"below {key.format(row.high)} (always within the sweep)"
            else:
                continue
            paper = "" if _missing(row.paper_value) else f" (paper: {key.format(row.paper_value)})"
            out.append(("paper", "finding", f"{EVENTS['contact_after_burn_in'].short} crosses 0.5 at {where} in "
                        f"{row.medium}, bending law{paper}."))
    return out


def _envelope(tables: dict[str, pd.DataFrame]) -> list[tuple[str, str, str]]:
    envelope = tables.get("envelope")
    if envelope is None or envelope.empty:
        return []
    if "rpm_limit" in envelope:  # a design review's envelope at the lattice's resolution
        out = []
        for candidate, rows in envelope.groupby("candidate", sort=False):
            parts = [f"{row.rpm_limit:g} rpm at {in_kN(row.weight_on_bit):g} kN" if math.isfinite(row.rpm_limit)
                     else f"none at {in_kN(row.weight_on_bit):g} kN" for row in rows.itertuples()]
            name = f"{candidate}: " if candidate else ""
            out.append(("envelope", "finding", f"{name}largest speed with {EVENTS[rows.event.iloc[0]].short} <= "
                        f"{rows.target.iloc[0]:g}: " + ", ".join(parts) + " (intervals in the envelope table)."))
        return out
    limits = envelope["rpm_estimate"].dropna()
    wob = envelope["weight_on_bit"]
    target = float(envelope["target"].iloc[0])
    span = f"{in_kN(wob.min()):g} to {in_kN(wob.max()):g} kN"
    if limits.empty:
        return [("envelope", "warning", f"No rotation speed of the grid keeps {EVENTS['contact_after_burn_in'].short} "
                 f"<= {target:g} at any weight on bit from {span}.")]
    low, high = limits.min(), limits.max()
    where = f"up to {low:g} rpm at every weight on bit from {span}" if low == high else \
        f"up to {low:g} to {high:g} rpm, depending on the weight on bit ({span})"
    return [("envelope", "finding", f"{EVENTS['contact_after_burn_in'].short} <= {target:g} {where} (on the grid of "
             "the regime map; conservative limits in the envelope table).")]


def _rates(tables: dict[str, pd.DataFrame]) -> list[tuple[str, str, str]]:
    """First: the first-contact rate per hour of every case (not the envelope's points), with
    P(contact within the exposure), or why it has none. A case sampled on rate members to a
    relative precision (the targets table's ``rate`` rows) leads, with its point, the precision
    reached against its target, its members and the horizon it was read at."""
    rates = tables.get("rates")
    if rates is None or rates.empty:
        return []
    judged = {row.scenario: row for row in _contact_rate_targets(tables).itertuples()}
    rows = rates[(rates["case"] != "envelope") & (rates["event"] == "contact")]
    first = rows["scenario"].isin(judged) if "scenario" in rows else pd.Series(False, index=rows.index)
    rows = pd.concat([rows[first], rows[~first]])
    out = []
    for row in rows.head(12).itertuples():
        who = f"{row.candidate} / {row.case}" if row.candidate else row.case
        hours = f"{row.exposure:g} h"
        if not (row.stationary and math.isfinite(row.rate_per_hour)):
            out.append(("rates", "warning", f"{who}: no contact rate: {row.note}."))
            continue
        target = judged.get(getattr(row, "scenario", None))
        where = ""
        if target is not None:
            who += f" ({row.rpm:g} rpm, {in_kN(row.weight_on_bit):g} kN, {row.medium})"
            precision = (f"known to +-{target.half_width:.0%} (target +-{target.target:.0%})"
                         if math.isfinite(target.half_width) else "no onset, an upper bound")
            where = (f" {precision}, from {int(row.events)} onsets of {int(target.sample_size)} rate members read over "
                     f"[{row.burn_in_s:g}, {row.t_end_s:g}] s, where the hazard has settled;")
        out.append(("rates", "finding" if target is None or target.meets_target else "warning",
                    f"{who}: {row.rate_per_hour:.3g} first wall contacts per hour of drilling "
                    f"[{row.ci_low:.3g}, {row.ci_high:.3g}],{where} P(contact within {hours}) = {row.p_exposure:.2f} "
                    f"[{row.p_exposure_low:.2f}, {row.p_exposure_high:.2f}]."))
    return out


def _bands(tables: dict[str, pd.DataFrame]) -> list[tuple[str, str, str]]:
    """The envelope's safe rpm intervals and unsafe bands per candidate and weight on bit."""
    bands = tables.get("envelope_bands")
    if bands is None or bands.empty:
        return []
    out = []
    edged = "to_low" in bands  # a rate target's ranges end at edges with intervals
    for (candidate, wob), rows in bands.groupby(["candidate", "weight_on_bit"], sort=False):
        def spans(kind, rows=rows):
            parts = []
            for row in rows[rows["kind"] == kind].sort_values("rpm_from").itertuples():
                if edged:
                    parts.append(range_words(row) + (f" ({row.note})" if row.note else ""))
                    continue
                span = f"{row.rpm_from:g}" if row.rpm_from == row.rpm_to else f"{row.rpm_from:g}-{row.rpm_to:g}"
                parts.append(span + (" (open)" if row.open_below or row.open_above else ""))
            return ", ".join(parts) or "none"
        name = f"{candidate} at " if candidate else "at "
        event = rows["event"].iloc[0]
        if "target_per_hour" in rows:
            criterion = f"{event} rate <= {rows['target_per_hour'].iloc[0]:g}/h"
        else:
            criterion = f"{EVENTS[event].short if event in EVENTS else event} <= {rows['target_probability'].iloc[0]:g}"
        out.append(("envelope", "finding", f"{name}{in_kN(wob):g} kN: safe ({criterion}) "
                    f"at {spans('safe')} rpm; not safe at {spans('unsafe')} rpm."))
    edges = tables.get("envelope_edges")
    if edges is not None and not edges.empty:
        for row in edges[~edges["consistent"].astype(bool)].itertuples():
            out.append(("envelope", "warning", f"{row.candidate or 'the design'}'s {row.side} edge at "
                        f"{in_kN(row.weight_on_bit):g} kN, {edge_words(row.edge_rpm, row.edge_low, row.edge_high)} rpm: "
                        f"{row.note.rsplit('; ', 1)[-1]}."))
        for row in edges[edges["status"] != "resolved"].itertuples():
            out.append(("envelope", "note", f"{row.candidate or 'the design'} at {in_kN(row.weight_on_bit):g} kN: edge "
                        f"{edge_words(row.edge_rpm, row.edge_low, row.edge_high)} rpm, {row.status}: {row.note}."))
    return out


def _audit(tables: dict[str, pd.DataFrame]) -> list[tuple[str, str, str]]:
    audit = tables.get("audit")
    if audit is None or audit.empty:
        return []
    out = []
    for law, rows in audit.groupby("law", sort=False):
        done = rows.groupby(["case", "medium", "quantity"])["converged"].all()
        level = "finding" if done.all() else "warning"
        out.append(("audit", level, f"Time-step audit, {law_label(law)}: {int(done.sum())} of {len(done)} quantities "
                    "unchanged at the smaller steps within their tolerance."))
    return out


def _scope(tables: dict[str, pd.DataFrame]) -> list[tuple[str, str, str]]:
    """The line said when most window probabilities and Sobol indices of the targets table miss
    their precision target: a small run, its sizes, what it shows and what resolves it (said first,
    or after the rates where rate members answer a case to its precision). None for a run whose
    estimates mostly meet their targets."""
    targets = tables.get("targets")
    if targets is None or targets.empty or "meets_target" not in targets:
        return []
    if "kind" in targets:  # the window probabilities and Sobol indices of a small run, not a review's rates
        targets = targets[targets["kind"].astype(str).isin(["probability", "sobol"])]
    missed = int((~targets["meets_target"].astype(bool)).sum())
    if targets.empty or 2 * missed <= len(targets):
        return []
    sizes = []
    kinds = targets["kind"].astype(str) if "kind" in targets else pd.Series("", index=targets.index)
    members = targets.loc[kinds == "probability", "sample_size"].dropna() if "sample_size" in targets else []
    if len(members):
        low, high = int(members.min()), int(members.max())
        sizes.append(f"{low if low == high else f'{low} to {high}'} realizations per scenario")
    sobol = tables.get("sobol")
    if sobol is not None and "n_base" in sobol and sobol["n_base"].notna().any():
        sizes.append(f"N = {int(sobol['n_base'].dropna().iloc[0])} Sobol base points")
    if _answered(tables):
        return [("scope", "note", "The other numbers come from a small run" + (f" ({', '.join(sizes)})" if sizes
                                                                                else "")
                 + ": its rates without a precision target, window probabilities and Sobol indices show every kind of "
                 "result end to end, with intervals wide at this size, most wider than their precision target; the "
                 "sizes the convergence table gives resolve them.")]
    return [("scope", "note", "A small run" + (f" ({', '.join(sizes)})" if sizes else "") + ": it shows every kind "
             "of result end to end, but its intervals are wide at this size, most wider than their precision target; "
             "the same study at the sizes the convergence table gives resolves them.")]


def _contact_rate_targets(tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The targets table's rows of the cases' contact rates sampled on rate members (kind ``rate``)."""
    targets = tables.get("targets")
    if targets is None or targets.empty or "kind" not in targets:
        return pd.DataFrame(columns=["scenario", "meets_target"])
    return targets[(targets["kind"].astype(str) == "rate") & (targets["event"].astype(str) == "contact")]


def _answered(tables: dict[str, pd.DataFrame]) -> bool:
    """Whether a case's contact rate was sampled on rate members to its relative precision and met it."""
    return bool(_contact_rate_targets(tables)["meets_target"].astype(bool).any())


def conclusions_table(tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The study's conclusions: one row per sentence, ``kind, level, text``; the scope line of a
    small run (:func:`_scope`) first, unless a case's rate met its precision on rate members: then
    the rates lead and the scope line follows them."""
    scenarios = []
    if "scenarios" in tables and "shown" in tables["scenarios"]:
        frame = tables["scenarios"]
        scenarios = frame.loc[frame["shown"].astype(bool), "scenario"].astype(str).tolist()
    labels = scenario_labels(tables.get("scenarios"))
    opening = _rates(tables) + _scope(tables) if _answered(tables) else _scope(tables) + _rates(tables)
    rows = (opening + _bands(tables) + _headline(tables, scenarios, labels)
            + _sensitivity(tables) + _paper(tables) + _envelope(tables)
            + _audit(tables) + _precision(tables, labels) + _failures(tables))
    return pd.DataFrame(rows, columns=CONCLUSION_COLUMNS)
