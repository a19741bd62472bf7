"""The sections of the paper-reproduction report: claims, the paper's studies (Figs. 4-9), the
sweeps with their critical values (Figs. 10-11), the regime map with the operating envelope,
the time-step audit and the horizon check. They are rendered when the analysis made any of
their tables. Each function formats what the analysis computed and finds its rows by role
(:class:`pipeline.reference.paper.Role`); the paper's findings and headings come from
:data:`pipeline.reference.paper.ROLES`, the words and units from :mod:`pipeline.reference.vocabulary`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
import pandas as pd

from ..reference.quantities import in_kN, in_mm
from ..analysis.summary import scenario_view
from ..reference.paper import MONTE_CARLO_NOTE, ROLES, Role
from ..reference.vocabulary import DASH, EVENTS, QUANTITIES, VERDICTS, column_display, law_label, parameter
from . import reproduction_figures as rf
from . import study_figures as sf
from ..reference.vocabulary import format_probability
from .cells import HtmlTable, embed_figure, is_missing, num, table, yes_no
from .study_sections import settings_of

#: The tables whose presence turns the reproduction sections on.
REPRODUCTION_TABLES = ("points", "claims", "crossings", "envelope", "audit")
VERDICT_CLASSES = {"agrees": "v-agrees", "disagrees": "v-disagrees", "inconclusive": "v-inconclusive",
                   "not testable": "v-not-testable"}
MAX_HORIZON_SCENARIOS = 8

# the words of the events and quantities these sections name (pipeline.reference.vocabulary)
P_AFTER = EVENTS["contact_after_burn_in"].short
P_CONTACT = EVENTS["contact"].short
P_BACKWARD = EVENTS["backward_whirl"].short
P_BACKWARD_CONTACT = EVENTS["backward_whirl_in_contact"].short
R_MAX = QUANTITIES["r_max"]


def _laws_of(frame: pd.DataFrame) -> list[str]:
    return [str(v) for v in sf._ordered([str(v) for v in frame["law"].dropna()], rf.LAWS)]


def _key_of(rows: pd.DataFrame, column: str = "parameter"):
    """The display of the swept key of some rows."""
    values = rows[column].dropna() if column in rows else pd.Series(dtype=object)
    return parameter(str(values.iloc[0]) if len(values) else None)


def _sample_text(rows: pd.DataFrame) -> str:
    """``M = 400 realizations per point`` (or a range), from the points' ``n``."""
    n = pd.to_numeric(rows["n"], errors="coerce").dropna() if "n" in rows else pd.Series(dtype=float)
    if not len(n):
        return "the realizations of each point"
    low, high = int(n.min()), int(n.max())
    return f"M = {low} realizations per point" if low == high else f"M = {low} to {high} realizations per point"


def _probability_cell(row: Mapping[str, Any], event: str) -> str:
    return format_probability(row.get(f"p_{event}"), row.get(f"p_{event}_low"), row.get(f"p_{event}_high"))


def _quantile_cell(row: Mapping[str, Any], quantity: str, scale: float = 1e3) -> str:
    values = [row.get(f"{quantity}_q{q}") for q in ("50", "05", "95")]
    if is_missing(values[0]):
        return DASH
    shown = [DASH if is_missing(v) else f"{float(v) * scale:.3g}" for v in values]
    return f"{shown[0]} [{shown[1]}, {shown[2]}]"


def _points_table(rows: pd.DataFrame) -> HtmlTable:
    """The numbers behind a study figure: one row per scenario."""
    key = _key_of(rows)
    two = "value2" in rows and rows["value2"].notna().any()
    key2 = _key_of(rows, "parameter2") if two else None
    out = HtmlTable([key.axis_label()] + ([key2.axis_label()] if two else [])
                      + ["law", "medium", "n", "failed", P_AFTER, P_BACKWARD_CONTACT, P_BACKWARD,
                         f"{R_MAX.symbol} ({R_MAX.shown_unit}): median [5 %, 95 %]",
                         f"v_max ({QUANTITIES['v_max'].shown_unit}): median"],
                      [True] + ([True] if two else []) + [False, False, True, True, True, True, True, True, True])
    frame = rows.copy()
    frame["_law"] = frame["law"].astype(str).map(lambda v: rf.LAWS.index(v) if v in rf.LAWS else len(rf.LAWS))
    frame["_medium"] = frame["medium"].astype(str).map(lambda v: rf.MEDIA.index(v) if v in rf.MEDIA else len(rf.MEDIA))
    frame["_value"] = pd.to_numeric(frame["value"], errors="coerce")
    frame["_value2"] = pd.to_numeric(frame["value2"], errors="coerce") if two else 0.0
    for _, row in frame.sort_values(["_law", "_medium", "_value", "_value2"], kind="stable").iterrows():
        failed = row.get("n_failed")
        out.add([key.format(row["value"])]
                  + ([key2.format(row["value2"])] if two else [])
                  + [row["law"], row["medium"], num(row.get("n")), num(failed),
                     _probability_cell(row, "contact_after_burn_in"),
                     _probability_cell(row, "backward_whirl_in_contact"),
                     _probability_cell(row, "backward_whirl"), _quantile_cell(row, "r_max"),
                     num(row.get("v_max_q50"), 3)],
                  "miss" if not is_missing(failed) and float(failed) > 0 else "")
    out.flag = 4 + (1 if two else 0)  # the failed column
    return out


def _claims_section(claims: pd.DataFrame | None) -> dict[str, Any]:
    section: dict[str, Any] = {"available": claims is not None, "laws": [], "rows": [], "counts": None}
    if claims is None:
        return section
    frame = claims.copy()
    frame["law"] = frame["law"].astype(str)
    laws = _laws_of(frame)
    section["laws"] = [law_label(law) for law in laws]
    for claim_id in sf._ordered(frame["claim_id"].astype(str).tolist()):
        rows = frame[frame["claim_id"].astype(str) == claim_id]
        statements = [str(s) for s in rows["statement"].dropna()] if "statement" in rows else []
        sections = [str(s) for s in rows["section"].dropna()] if "section" in rows else []
        cells = []
        for law in laws:
            mine = rows[rows["law"] == law]
            if mine.empty:
                cells.append({"measured": DASH, "verdict": DASH, "css": "v-none"})
                continue
            row = mine.iloc[0]
            verdict = DASH if is_missing(row.get("verdict")) else str(row["verdict"]).strip()
            cells.append({"measured": DASH if is_missing(row.get("measured")) else str(row["measured"]),
                          "verdict": verdict, "css": VERDICT_CLASSES.get(verdict.lower(), "v-none")})
        section["rows"].append({"id": claim_id, "section": sections[0] if sections else DASH,
                                "statement": statements[0] if statements else DASH, "cells": cells})
    words = list(VERDICTS) + sorted({str(v).strip() for v in frame["verdict"].dropna()
                                     if str(v).strip().lower() not in VERDICTS})
    counts = HtmlTable(["law"] + words + ["claims"], [False] + [True] * (len(words) + 1))
    for law in laws:
        verdicts = frame.loc[frame["law"] == law, "verdict"].dropna().astype(str).str.strip()
        lowered = verdicts.str.lower()
        counts.add([law_label(law)] + [str(int((lowered == w.lower()).sum())) for w in words]
                   + [str(int((frame["law"] == law).sum()))])
    section["counts"] = counts
    section["words"] = words
    return section


def _discrete_sections(view: pd.DataFrame | None, clearance: float) -> list[dict[str, Any]]:
    sections = []
    for role, spec in ROLES.items():
        if spec.kind != "study":
            continue
        rows = rf.rows_of_role(view, role)
        section: dict[str, Any] = {"group": str(role), "anchor": f"repro-{role.value.replace('_', '-')}",
                                   "heading": spec.heading, "figure": None, "table": None, "paper": spec.finding}
        if rows is not None:
            name = _key_of(rows).label
            media = sf._ordered([str(m) for m in rows["medium"].dropna()], rf.MEDIA)
            section["figure"] = embed_figure(
                lambda rows=rows, role=role: rf.study_bars(rows, role, clearance),
                f"(a) {P_AFTER} and (b) {P_BACKWARD_CONTACT} per {name}, bars with their "
                f"95 % Wilson intervals; (c) median maximum displacement r_max with 5-95 % whiskers against the "
                f"collar-wall clearance c\u2080 = {in_mm(clearance):.1f} mm (red). One bar per restoring law "
                f"(bending and paper)" + (f" and medium ({', '.join(media)}; the second hatched or hollow)"
                                          if len(media) > 1 else f", {media[0] if media else 'one medium'}")
                + f", {_sample_text(rows)}. These are Monte Carlo probabilities over random collision "
                  f"sequences, not the paper's single trajectory per case. {spec.finding}",
                f"bar charts of contact and backward-whirl probabilities and of r_max per {name}, both laws")
            section["table"] = _points_table(rows)
        sections.append(section)
    return sections


def _crossing_table(crossings: pd.DataFrame) -> HtmlTable:
    out = HtmlTable(["sweep", "medium", "law", f"{P_AFTER} = 0.5 at [95 % interval]",
                     "paper's critical value", "paper value inside the interval", "status"],
                    [False, False, False, True, True, False, False], flag=5)
    frame = crossings.copy()
    roles = [str(role) for role, spec in ROLES.items() if spec.kind == "sweep"]
    frame["_role"] = frame["role"].astype(str).map(lambda r: roles.index(r) if r in roles else len(roles))
    frame["_medium"] = frame["medium"].astype(str).map(lambda v: rf.MEDIA.index(v) if v in rf.MEDIA else 9)
    frame["_law"] = frame["law"].astype(str).map(lambda v: rf.LAWS.index(v) if v in rf.LAWS else 9)
    for _, row in frame.sort_values(["_role", "_medium", "_law"], kind="stable").iterrows():
        key = parameter(None if is_missing(row.get("parameter")) else str(row["parameter"]))
        unit, scale = key.shown_unit, key.scale
        estimate, low, high, paper = (row.get(c) for c in ("estimate", "low", "high", "paper_value"))
        suffix = f" {unit}" if unit else ""

        def shown(value: Any, scale: float = scale) -> str:
            return DASH if is_missing(value) else f"{float(value) * scale:.4g}"

        if not is_missing(estimate):
            text = shown(estimate)
            if not (is_missing(low) and is_missing(high)):
                text += f" [{shown(low)}, {shown(high)}]"
            text += suffix
        elif not is_missing(low) and is_missing(high):  # status 'never': the crossing lies above the range
            text = f"> {shown(low)}{suffix} (P stays below 0.5)"
        elif not is_missing(high) and is_missing(low):  # status 'always': below the range
            text = f"< {shown(high)}{suffix} (P stays above 0.5)"
        else:
            text = DASH
        inside = DASH
        if not is_missing(paper) and not (is_missing(low) and is_missing(high)):
            lower = -math.inf if is_missing(low) else float(low)
            upper = math.inf if is_missing(high) else float(high)
            inside = "yes" if lower <= float(paper) <= upper else "no"
        role = str(row.get("role"))
        out.add([ROLES[Role(role)].heading.split(" (")[0] if role in roles else role,
                 row.get("medium"), row.get("law"), text,
                 DASH if is_missing(paper) else (f"{float(paper) * scale:.4g} {unit}".strip()),
                 inside, DASH if is_missing(row.get("status")) else str(row["status"])],
                "miss" if inside == "no" else "")
    return out


def _sweeps_section(view: pd.DataFrame | None, crossings: pd.DataFrame | None, clearance: float) -> dict[str, Any]:
    figures = []
    for role, spec in ROLES.items():
        if spec.kind != "sweep":
            continue
        rows = rf.rows_of_role(view, role)
        if rows is None:
            continue
        media = " and ".join(sf._ordered([str(m) for m in rows["medium"].dropna()], rf.MEDIA)) or "each medium"
        figures.append(embed_figure(
            lambda rows=rows, role=role: rf.sweep_panels(rows, role, crossings, clearance),
            f"Sweep of the {spec.heading}, in the style of the paper's figure, one column per restoring law: "
            f"median (line) and 5-95 % band of max|x| and max|y| in {media} against the collar-wall clearance "
            f"c\u2080 = {in_mm(clearance):.1f} mm (red), and {P_AFTER} with its 95 % Wilson band, "
            f"the 0.5 level (dashed), the crossing of 0.5 with its interval (diamond) and the paper's critical "
            f"value (dotted); {_sample_text(rows)}. The curves are Monte Carlo quantiles and probabilities over "
            f"random collision sequences, not the paper's single trajectory per point. {spec.finding}",
            f"sweep of max|x|, max|y| and {P_AFTER} against the {spec.heading}, both laws"))
    return {"figures": figures, "crossings": _crossing_table(crossings) if crossings is not None else None}


def _largest_rpm_table(envelope: pd.DataFrame) -> HtmlTable:
    has_law = "law" in envelope
    out = HtmlTable((["law"] if has_law else []) + ["weight on bit (kN)", "largest rpm, estimate",
                                                      "conservative", "optimistic", "target", "note"],
                      ([False] if has_law else []) + [True, True, True, True, False, False])
    for _, row in envelope.sort_values("weight_on_bit", kind="stable").iterrows():
        wob = row.get("weight_on_bit")
        out.add(([row.get("law")] if has_law else [])
                  + [DASH if is_missing(wob) else f"{in_kN(float(wob)):.4g}",
                     num(row.get("rpm_estimate"), 3), num(row.get("rpm_conservative"), 3),
                     num(row.get("rpm_optimistic"), 3), num(row.get("target"), 3),
                     DASH if is_missing(row.get("note")) else str(row["note"])])
    return out


def _regime_section(view: pd.DataFrame | None, envelope: pd.DataFrame | None) -> dict[str, Any]:
    rows = rf.rows_of_role(view, Role.REGIME_MAP)
    section: dict[str, Any] = {"heatmap": None, "envelope_figure": None, "envelope": None,
                               "has_regime": rows is not None}
    if rows is not None:
        section["heatmap"] = embed_figure(
            lambda: rf.regime_heatmaps(rows, envelope),
            "Regime map over rotation speed (rpm) and weight on bit (kN), one row per restoring law: "
            f"{P_AFTER} and {P_BACKWARD_CONTACT}, each cell annotated with its estimate ({_sample_text(rows)}; "
            f"{P_BACKWARD} over all members is in the analysis table points.parquet). The white star is the paper's operating "
            "point (45 rpm, 20 kN); the cyan line, where drawn, is the envelope's largest rpm per weight on bit. "
            "Each cell is a Monte Carlo probability over random collision sequences, not the outcome of one "
            "trajectory as in the paper.",
            "heatmaps of contact and backward-whirl probabilities over rpm and weight on bit")
    if envelope is not None:
        section["envelope"] = _largest_rpm_table(envelope)
        section["envelope_figure"] = embed_figure(
            lambda: rf.envelope_curve(envelope),
            "Operating envelope: the largest rotation speed (rpm) at each weight on bit (kN) for which the "
            "target in the table below holds, as an estimate (line) with the conservative-to-optimistic range "
            "(band; dashed: the conservative limit). Operate below the line. The limit comes from Monte Carlo "
            "probabilities over random collision sequences, so it carries their sampling uncertainty.",
            "largest rotation speed against weight on bit with its conservative and optimistic band")
    return section


def _audit_value(value: Any, scale: float, probability: bool) -> str:
    if is_missing(value):
        return DASH
    return f"{float(value):.3f}" if probability else f"{float(value) * scale:.4g}"


def _audit_section(audit: pd.DataFrame | None, view: pd.DataFrame | None) -> dict[str, Any]:
    section: dict[str, Any] = {"available": audit is not None, "laws": [], "figure": None, "points": None}
    if audit is not None:
        frame = audit.copy()
        for column in ("law", "case", "quantity"):
            frame[column] = frame[column].astype(str)
        frame["medium"] = frame["medium"].astype(str) if "medium" in frame else ""
        frame["_dt"] = pd.to_numeric(frame["dt"], errors="coerce")
        frame["stepping"] = frame["stepping"].astype(str) if "stepping" in frame else "fixed"
        for law in _laws_of(frame):
            rows = frame[frame["law"] == law]
            # one column per stepping scheme and dt: fixed steps first (the reference), coarse to fine
            columns = sorted({(s, dt) for s, dt in zip(rows["stepping"], rows["_dt"]) if dt == dt},
                             key=lambda c: (c[0] != "fixed", c[0], -c[1]))
            headers = [f"dt = {dt:g} s" if scheme == "fixed" else f"{scheme}, dt = {dt:g} s" for scheme, dt in columns]
            out = HtmlTable(["case", "medium", "quantity", "unit"] + headers + ["converged"],
                              [False, False, False, False] + [True] * len(columns) + [False], flag=4 + len(columns))
            total = unconverged = 0
            for (case, medium, quantity), part in rows.groupby(["case", "medium", "quantity"], sort=False):
                label, unit, scale = column_display(quantity)
                probability = unit == ""
                by_column = part.drop_duplicates(["stepping", "_dt"]).set_index(["stepping", "_dt"])
                finest = (("fixed", part.loc[part["stepping"] == "fixed", "_dt"].min())
                          if (part["stepping"] == "fixed").any() else None)
                cells = []
                for column in columns:
                    if column not in by_column.index:
                        cells.append(DASH)
                        continue
                    r = by_column.loc[column]
                    text = _audit_value(r.get("value"), scale, probability)
                    change = r.get("change")
                    if column != finest and not is_missing(change):
                        text += (f" ({float(change):+.3f})" if probability else f" ({float(change) * scale:+.3g})")
                    if not is_missing(r.get("converged")) and not bool(r.get("converged")):
                        text += " ✗"  # this step's value is not within the tolerance of the finest
                    cells.append(text)
                # a quantity has converged when every step agrees with the finest within the tolerance
                flags = [bool(v) for v in part["converged"] if not is_missing(v)] if "converged" in part else []
                verdict = None if not flags else all(flags)
                total += 1
                if verdict is False:
                    unconverged += 1
                out.add([case, medium, label, unit or "-"] + cells + [yes_no(verdict)],
                          "miss" if verdict is False else "")
            converged = total - unconverged
            sentence = (f"{law_label(law)}: {converged} of {total} quantities converged (every step, fixed or "
                        f"adaptive, within the tolerance of the finest fixed step)"
                        + (f"; {unconverged} move by more than the tolerance as dt shrinks, so their values are set "
                           f"by the step, not by the model." if unconverged else "."))
            section["laws"].append({"name": law_label(law), "table": out, "sentence": sentence,
                                    "good": unconverged == 0})
        paper = [entry for entry in section["laws"] if entry["name"] == law_label("paper")]
        if paper:
            section["prediction"] = (
                "docs/model.md, section 4, predicts that the paper law does not converge as dt \u2192 0 (its restoring "
                "force K_b r/(r - s\u2080) is singular at r = s\u2080 and each RK4 step over it gives a kick that "
                "depends on where the step lands); " + (
                    "the audit confirms it: the paper law's rows in red do not settle." if not paper[0]["good"] else
                    "in this audit every quantity of the paper law settled, contrary to that prediction."))
        else:
            section["prediction"] = ""
        section["figure"] = embed_figure(
            lambda frame=frame: rf.timestep_audit(frame),  # frame is rebound below: bind it now
            "Time-step audit with common random numbers (the same collision sequences at every dt, so every "
            "change between steps is discretization, not sampling): each quantity against dt on a log axis, one "
            "colour per restoring law, one dash per case; hollow markers: not within the tolerance of the value "
            "at the finest step. A converged quantity is "
            "flat as dt shrinks. The probabilities are Monte Carlo estimates over random collision sequences, "
            "not the paper's single trajectory.",
            "contact probability and median r_max against the time step for both laws")
    rows = rf.rows_of_role(view, Role.TIME_STEP_AUDIT)
    if rows is not None:
        out = HtmlTable(["scenario", "law", "medium", "stepping", "dt (s)", "n", P_AFTER, P_CONTACT,
                         f"{R_MAX.symbol} ({R_MAX.shown_unit}): median [5 %, 95 %]"],
                        [False, False, False, False, True, True, True, True, True])
        frame = rows.assign(_dt=pd.to_numeric(rows["dt"], errors="coerce")).sort_values(
            ["law", "medium", "_dt"], ascending=[True, True, False], kind="stable")
        for _, row in frame.iterrows():
            out.add([row["scenario"], row["law"], row["medium"], str(row.get("stepping", "fixed")),
                     num(row.get("dt")), num(row.get("n")),
                       _probability_cell(row, "contact_after_burn_in"), _probability_cell(row, "contact"),
                       _quantile_cell(row, "r_max")])
        section["points"] = out
    return section


def _horizon_scenarios(first_contact: pd.DataFrame, view: pd.DataFrame | None) -> tuple[list[str], dict[str, str]]:
    """The scenarios of the horizon figure and their legend labels: the collision-frequency
    scenarios in air, both laws, when the view has them; else the first scenarios of the curves."""
    available = set(first_contact["scenario"].astype(str))
    labels: dict[str, str] = {}
    if view is not None and "scenario" in view:
        frame = view[view["scenario"].astype(str).isin(available)].copy()
        frequency = frame["role"].astype(str) == Role.COLLISION_FREQUENCY.value
        candidates = frame[frequency & (frame["medium"].astype(str) == "air")]
        if candidates.empty:
            candidates = frame[frequency]
        if candidates.empty:
            candidates = frame[frame["role"].astype(str) != Role.TIME_STEP_AUDIT.value]
        candidates = candidates.assign(
            _law=candidates["law"].astype(str).map(lambda v: rf.LAWS.index(v) if v in rf.LAWS else 9),
            _value=pd.to_numeric(candidates["value"], errors="coerce")).sort_values(["_law", "_value"], kind="stable")
        for _, row in candidates.head(MAX_HORIZON_SCENARIOS).iterrows():
            key = parameter(None if is_missing(row.get("parameter")) else str(row["parameter"]))
            labels[str(row["scenario"])] = f"{row['law']}, {row['medium']}, {key.point(row['value'])}"
        if labels:
            return list(labels), labels
    order = sf._ordered(first_contact["scenario"].astype(str).tolist())[:MAX_HORIZON_SCENARIOS]
    return order, {s: s for s in order}


def _step_value(t: np.ndarray, p: np.ndarray, at: float) -> float:
    """A right-continuous step function's value at ``at``."""
    index = np.searchsorted(t, at, side="right") - 1
    return float(p[index]) if index >= 0 else float("nan")


def _horizon_section(tables, view: pd.DataFrame | None) -> dict[str, Any]:
    first_contact = table(tables, "first_contact")
    section: dict[str, Any] = {"figure": None, "table": None}
    if first_contact is None or "scenario" not in first_contact:
        return section
    scenarios, labels = _horizon_scenarios(first_contact, view)
    if not scenarios:
        return section
    settings = settings_of(tables)
    t_end = None if is_missing(settings.get("t_end")) else float(settings["t_end"])
    burn = None if is_missing(settings.get("burn_in")) else float(settings["burn_in"])
    out = HtmlTable(["scenario", "curve", "P(first contact \u2264 T/2)", "P(first contact \u2264 T)",
                     "rise over the last quarter of T", "last first contact (s)"],
                    [False, False, True, True, True, True], flag=4)
    rising = 0
    for scenario in scenarios:
        part = first_contact[first_contact["scenario"].astype(str) == scenario].sort_values("t")
        t = pd.to_numeric(part["t"], errors="coerce").to_numpy(float)
        p = pd.to_numeric(part["probability"], errors="coerce").to_numpy(float)
        horizon_t = t_end if t_end is not None else (float(np.nanmax(t)) if len(t) else float("nan"))
        final, half, late = (_step_value(t, p, horizon_t * k) for k in (1.0, 0.5, 0.75))
        rise = final - late
        steps = t[1:][np.diff(p) > 0] if len(p) > 1 else np.array([])
        last = float(steps.max()) if steps.size else float("nan")
        if np.isfinite(rise) and rise > 0:
            rising += 1
        out.add([scenario, labels.get(scenario, scenario), num(half, 3), num(final, 3), num(rise, 2),
                 num(last, 4)], "miss" if np.isfinite(rise) and rise > 0 else "")
    section["table"] = out
    section["verdict"] = (
        f"In {rising} of the {len(scenarios)} scenarios drawn the probability of a first contact still rises over "
        f"the last quarter of T (marked in red): there T may be too short to reach every contact that would happen."
        if rising else
        f"In none of the {len(scenarios)} scenarios drawn does the probability of a first contact rise over the last "
        f"quarter of T: a longer horizon would not have found new contacts at this sample size.")
    section["good"] = rising == 0
    section["figure"] = embed_figure(
        lambda: rf.horizon(first_contact, scenarios, labels, burn, t_end),
        "Horizon check: the empirical probability that a realization has touched the wall by time t, "
        "P(first contact \u2264 t), with its pointwise 95 % interval, censored at T (solid: bending law, dashed: "
        "paper law). A curve that is flat well before T says T was long enough for the contact probability to "
        "settle. The curves are Monte Carlo estimates over random collision sequences, not one trajectory.",
        "probability of a first wall contact by time t for representative scenarios")
    return section


def reproduction_section(tables: Mapping[str, pd.DataFrame]) -> dict[str, Any]:
    """The paper-reproduction part of the report; ``enabled`` only when one of its tables exists."""
    present = {name: table(tables, name) for name in REPRODUCTION_TABLES}
    if present["envelope"] is not None and "rpm_limit" in present["envelope"]:
        present["envelope"] = None  # a design review's envelope (pipeline.report.review_sections)
    if all(frame is None for frame in present.values()):
        return {"enabled": False}
    points, probabilities = present["points"], table(tables, "probabilities")
    view = scenario_view(points, probabilities) if points is not None and probabilities is not None else None
    clearance = float(settings_of(tables)["collar_clearance"])
    return {
        "enabled": True,
        "note": MONTE_CARLO_NOTE,
        "claims": _claims_section(present["claims"]),
        "studies": _discrete_sections(view, clearance),
        "sweeps": _sweeps_section(view, present["crossings"], clearance),
        "regime": _regime_section(view, present["envelope"]),
        "audit": _audit_section(present["audit"], view),
        "horizon": _horizon_section(tables, view),
    }
