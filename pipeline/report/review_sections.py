"""The design-review part of the report: candidates against the baseline (a forest plot of the
paired differences and one line per scenario), the operating envelope of each candidate (a chart
with the safe region shaded and the operating point marked, and its table) and where each
precision-sampled scenario stopped. Every number comes from the analysis tables ``comparison``,
``comparison_medians``, ``envelope``, ``envelope_points`` and ``precision``
(:mod:`pipeline.analysis.review.tables`).
"""

from __future__ import annotations

from typing import Any, Mapping

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..reference.quantities import in_kN
from ..analysis.review.tables import scenario_answers
from ..reference.vocabulary import DASH, EVENTS, column_display
from .decision_sections import VERDICT_COLOURS
from .cells import HtmlTable, embed_figure, is_missing, num, table
from .style import MAX_WIDTH, figure_style



def forest_plot(comparison: pd.DataFrame):
    """Paired differences candidate - baseline with their intervals, one row per candidate,
    scenario and event, coloured by verdict."""
    rows = comparison.reset_index(drop=True)
    height = 0.8 + 0.32 * len(rows)
    with figure_style():
        fig, ax = plt.subplots(figsize=(min(MAX_WIDTH, 9.5), height), layout="constrained")
        y = np.arange(len(rows))[::-1]
        for yi, row in zip(y, rows.itertuples()):
            colour = VERDICT_COLOURS.get(row.verdict, "#adb5bd")
            if np.isfinite(row.independent_ci_low):
                ax.plot([row.independent_ci_low, row.independent_ci_high], [yi, yi], color=colour, alpha=0.25,
                        linewidth=6, solid_capstyle="butt")
            ax.plot([row.ci_low, row.ci_high], [yi, yi], color=colour, linewidth=2)
            ax.plot([row.difference], [yi], "o", color=colour)
        ax.axvline(0.0, color="black", linewidth=0.8)
        labels = [f"{r.candidate} / {r.scenario}: {EVENTS[r.event].short}" for r in rows.itertuples()]
        ax.set_yticks(y, labels)
        ax.set_xlabel("P(candidate) - P(baseline): negative is safer")
        ax.set_title(f"Paired differences against {rows.baseline.iloc[0]}\n(thin line: paired interval; "
                     "pale bar: two independent samples)")
    return fig


def envelope_chart(envelope: pd.DataFrame, operating_point: Mapping[str, float] | None, window: tuple[float, float]):
    """Largest speed with P(event) <= target against weight on bit, one line per candidate with
    its interval as a band; the region below the most conservative line is shaded safe."""
    if envelope["weight_on_bit"].nunique() == 1:
        return _single_weight_envelope(envelope, operating_point, window)
    with figure_style():
        fig, ax = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
        conservative = None
        for candidate, rows in envelope.groupby("candidate", sort=False):
            rows = rows.sort_values("weight_on_bit")
            wob = in_kN(rows.weight_on_bit.to_numpy())
            line, = ax.plot(wob, rows.rpm_limit, "o-", label=candidate or "design")
            low = rows.rpm_low.to_numpy(dtype=float)
            high = rows.rpm_high.to_numpy(dtype=float)
            ax.fill_between(wob, np.where(np.isnan(low), window[0], low), np.where(np.isnan(high), window[1], high),
                            color=line.get_color(), alpha=0.15, linewidth=0)
            safe = np.where(np.isnan(low), window[0], low)
            conservative = safe if conservative is None else np.minimum(conservative, safe)
            shaded_wob = wob
        if conservative is not None:
            ax.fill_between(shaded_wob, window[0], conservative, color="#2a9d8f", alpha=0.12, hatch="//",
                            edgecolor="#2a9d8f", linewidth=0, label="safe for every candidate (confident)")
        if operating_point:
            ax.plot([in_kN(operating_point["weight_on_bit"])], [operating_point["rpm"]], "*", color="black",
                    markersize=14, label="operating point")
        ax.set_ylim(window[0], window[1])
        ax.set_xlabel("weight on bit (kN)")
        ax.set_ylabel("rotation speed (rpm)")
        target = envelope.target.iloc[0]
        ax.set_title(f"Largest speed with {EVENTS[envelope.event.iloc[0]].short} <= {target:g}: drill below the line")
        ax.legend(loc="best")
    return fig


def _single_weight_envelope(envelope: pd.DataFrame, operating_point: Mapping[str, float] | None,
                            window: tuple[float, float]):
    """One weight on bit: a line over weight on bit would be a point, so one bar per candidate, its
    limit, with the band from confidently safe to confidently unsafe."""
    rows = envelope.reset_index(drop=True)
    with figure_style():
        fig, ax = plt.subplots(figsize=(7.5, 1.2 + 0.45 * len(rows)), layout="constrained")
        y = np.arange(len(rows))
        ax.barh(y, rows["rpm_limit"] - window[0], left=window[0], color="C0", alpha=0.6, label="largest safe speed")
        low = rows["rpm_low"].fillna(window[0]).to_numpy(dtype=float)
        high = rows["rpm_high"].fillna(window[1]).to_numpy(dtype=float)
        ax.hlines(y, low, high, color="black", linewidth=2, label="confidently safe .. confidently unsafe")
        if operating_point:
            ax.axvline(operating_point["rpm"], color="black", linestyle=":", label="operating speed")
        ax.set_yticks(y, [c or "design" for c in rows["candidate"]])
        ax.set_xlim(window)
        ax.set_xlabel(f"rotation speed (rpm) at {in_kN(rows['weight_on_bit'].iloc[0]):g} kN")
        target = rows.target.iloc[0]
        ax.set_title(f"Largest speed with {EVENTS[rows.event.iloc[0]].short} <= {target:g}")
        ax.legend(loc="lower right", fontsize="small")
    return fig


def _comparison_table(comparison: pd.DataFrame) -> HtmlTable:
    # P of both designs over the pairs (replicates 0..n-1 of each): a baseline's P here can differ
    # from its P over all its replicates in the probabilities table, and the header says so
    out = HtmlTable(["candidate", "scenario", "event", "P candidate / baseline, over the pairs", "difference",
                     "paired 95 % interval", "independent interval", "pairs", "verdict"],
                    [False, False, False, True, True, True, True, True, False], flag=8)
    for row in comparison.itertuples():
        out.add([row.candidate, row.scenario, EVENTS[row.event].short,
                 f"{num(row.p_candidate, 3)} / {num(row.p_baseline, 3)}",
                 f"{row.difference:+.3f}", f"[{row.ci_low:+.3f}, {row.ci_high:+.3f}]",
                 f"[{row.independent_ci_low:+.3f}, {row.independent_ci_high:+.3f}]", num(row.n_pairs),
                 row.verdict], "miss" if row.verdict == "riskier" else "")
    return out


def _median_table(medians: pd.DataFrame) -> HtmlTable:
    out = HtmlTable(["candidate", "scenario", "quantity", "median candidate", "median baseline", "difference",
                     "95 % interval", "pairs", "verdict"], [False, False, False, True, True, True, True, True, False],
                    flag=8)
    for row in medians.itertuples():
        label, unit, scale = column_display(row.quantity)
        unit = f" ({unit})" if unit else ""
        interval = DASH if is_missing(row.ci_low) else f"[{row.ci_low * scale:+.4g}, {row.ci_high * scale:+.4g}]"
        out.add([row.candidate, row.scenario, label + unit, num(row.median_candidate * scale),
                 num(row.median_baseline * scale), f"{row.difference * scale:+.4g}", interval, num(row.n_pairs),
                 row.verdict], "miss" if row.verdict == "riskier" else "")
    return out


def _rpm_limit_table(envelope: pd.DataFrame) -> HtmlTable:
    out = HtmlTable(["candidate", "weight on bit (kN)", "rpm limit", "confidently safe up to", "confidently unsafe from",
                     "target", "realizations", "note"], [False, True, True, True, True, True, True, False])
    for row in envelope.itertuples():
        out.add([row.candidate, f"{in_kN(row.weight_on_bit):g}", num(row.rpm_limit), num(row.rpm_low),
                 num(row.rpm_high), num(row.target), num(row.realizations), row.note or DASH])
    return out


#: How a precision rule may stop without a miss.
_MET = ("half-width met", "relative half-width met", "")


def _precision_table(precision: pd.DataFrame) -> HtmlTable:
    rates = "rate_stopped" in precision and bool((precision["rate_stopped"].astype(str) != "").any())
    header = ["candidate", "scenario", "events", "target half-width", "replicates", "maximum", "stopped",
              "widest half-width"]
    numeric = [False, False, False, True, True, True, False, True]
    if rates:
        header += ["rates", "target (relative)", "rates stopped", "widest (relative)"]
        numeric += [False, True, False, True]
    out = HtmlTable(header, numeric, flag=6)
    for row in precision.itertuples():
        cells = [row.candidate or DASH, row.scenario, row.events or DASH, num(row.half_width_target),
                 num(row.replicates), num(row.max_replicates), row.stopped or DASH, num(row.achieved_half_width, 3)]
        met = row.stopped in _MET
        if rates:
            cells += [row.rate_events or DASH, num(row.relative_half_width_target), row.rate_stopped or DASH,
                      num(row.achieved_relative_half_width, 3)]
            met = met and (row.rate_stopped in _MET or row.rate_stopped.startswith("every member"))
        out.add(cells, "" if met else "miss")
    return out


def review_section(tables: Mapping[str, pd.DataFrame], study: Mapping[str, Any]) -> dict[str, Any]:
    """The template's design-review context; ``enabled`` only when one of its tables exists."""
    comparison, medians = table(tables, "comparison"), table(tables, "comparison_medians")
    envelope, precision = table(tables, "envelope"), table(tables, "precision")
    if envelope is not None and "rpm_limit" not in envelope:
        envelope = None  # the reproduction study's grid envelope (pipeline.report.reproduction_sections)
    if comparison is None and envelope is None and precision is None:
        return {"enabled": False}
    # a study without candidates or envelope that samples to a precision has no review to speak of
    heading = "Design review" if comparison is not None or envelope is not None else "Sampling to a precision"
    section: dict[str, Any] = {"enabled": True, "heading": heading, "answers": [], "forest": None, "comparison": None,
                               "medians": None, "envelope": None, "envelope_figure": None, "precision": None}
    if comparison is not None:
        section["answers"] = scenario_answers(comparison)
        section["forest"] = embed_figure(
            lambda: forest_plot(comparison),
            "Each candidate against the baseline on the same collision sequences: replicate k of a candidate saw "
            "the phase sequence replicate k of the baseline saw, so the difference is the design's, not the dice's. "
            "Dot: the difference of the two probabilities; thin line: Newcombe's paired 95 % interval; pale bar: "
            "the interval two independent samples of the same sizes would give. Blue: safer, vermilion: riskier, grey: "
            "indistinguishable at the study's confidence.",
            "forest plot of paired differences against the baseline: " + ", ".join(
                f"{count} {verdict}" for verdict, count in comparison["verdict"].value_counts().items()))
        section["comparison"] = _comparison_table(comparison)
    if medians is not None:
        section["medians"] = _median_table(medians)
    if envelope is not None:
        options = study.get("envelope") or {}
        rpm = options.get("rpm") or {}
        window = (float(rpm.get("low", np.nanmin(envelope.rpm_limit))), float(rpm.get("high", np.nanmax(envelope.rpm_limit))))
        section["envelope"] = _rpm_limit_table(envelope)
        section["envelope_figure"] = embed_figure(
            lambda: envelope_chart(envelope, options.get("operating_point"), window),
            "Operating envelope at the lattice's resolution: at each weight on bit the largest rotation speed whose "
            f"{EVENTS[envelope.event.iloc[0]].short} is at most the target (line), found by bisection on the rpm "
            "lattice; the band runs from the largest speed confidently safe to the smallest confidently unsafe "
            "(Wilson intervals, corrected for the repeated looks). The hatched region is confidently safe for "
            "every candidate; the star is the operating point. The bisection assumes that P rises with rpm; it checked "
            "that on one look at every lattice speed first and gives no limit where a speed is confidently unsafe "
            "below a confidently safe one (the note says which). A band narrower than the lattice spacing, or one "
            "that the first look cannot resolve, still escapes it: method: curve, the default, refines every "
            "lattice speed and assumes nothing.", "largest safe rotation speed against weight on bit")
    if precision is not None:
        section["precision"] = _precision_table(precision)
    return section
