"""The report's first answer: rates per hour of drilling in the stationary part of each run.

A table of the first-event hazards (contact, sustained backward whirl) and the impact rate with
their intervals, P(event within the study's exposure), the burn-in each rate starts at and why a
rate is missing; the candidates' rate ratios; the log-survival of first-event times per case (a
straight line for a constant hazard, the fitted rate drawn over it); and the severity-against-rpm
curve of the envelope's points with the bands above the rate target shaded. Every number comes
from the analysis tables ``rates``, ``rate_comparison``, ``rate_survival`` and
``stationary_shares`` (:mod:`pipeline.analysis.rates.tables`).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..reference.quantities import in_kN
from ..analysis.envelope.rate_envelope import edge_words, range_words
from ..reference.vocabulary import DASH, EVENTS
from .cells import HtmlTable, embed_figure, is_missing, labelled, num, table
from .style import MAX_WIDTH, figure_style, log_ticks

EVENT_WORDS = {"contact": "wall contact", "backward_whirl": "sustained backward whirl", "impact": "impacts"}

#: Panels of the log-survival figure: one per case; a study with more cases shows the first ones
#: (four in two columns: six panels' SVG took 90 kB, most of it tick labels, and pushed the
#: reproduction report past 3 MB).
MAX_SURVIVAL_PANELS = 4

#: Lines of the section's lead and rows of its tables: a study of hundreds of scenarios (the
#: reproduction study) keeps the rest in analysis/rates.parquet, and the report under 3 MB.
MAX_RATE_LINES = 12
MAX_RATE_ROWS = 60


def exposure_words(hours: float) -> str:
    """``1 hour``, ``30 minutes``, ``8 hours`` of drilling."""
    if hours < 1.0:
        return f"{hours * 60:g} minutes"
    return f"{hours:g} hour" + ("" if hours == 1.0 else "s")


def _rate(value, low, high) -> str:
    if is_missing(value):
        return DASH
    return f"{num(value, 3)} [{num(low, 3)}, {num(high, 3)}]"


def _rates_table(rates: pd.DataFrame) -> HtmlTable:
    # a study without candidates has no candidate column, and events share a cell with members:
    # the table fits the page at 1280 px even with the reproduction study's long case names
    candidates = bool((rates["candidate"].astype(str) != "").any())
    header = (["candidate"] if candidates else []) + ["case", "point", "event", "rate per hour [95 %]",
                                                      "mean time to event (h)", "P(within exposure)", "burn-in (s)",
                                                      "events / members", "note"]
    out = HtmlTable(header, [h in ("rate per hour [95 %]", "mean time to event (h)", "P(within exposure)",
                                   "burn-in (s)", "events / members") for h in header], flag=len(header) - 1)
    for row in rates.itertuples():
        p = DASH if is_missing(row.p_exposure) else f"{row.p_exposure:.3f} [{row.p_exposure_low:.3f}, {row.p_exposure_high:.3f}]"
        # the note's first clause, the whole of it on hover
        note = labelled(row.note.split(":")[0], row.note) if row.note else DASH
        out.add(([row.candidate] if candidates else []) + [
                 row.case, f"{num(row.rpm)} rpm, {in_kN(row.weight_on_bit):g} kN, {row.medium}",
                 EVENT_WORDS.get(row.event, row.event), _rate(row.rate_per_hour, row.ci_low, row.ci_high),
                 num(row.mean_time_to_event_hours, 3), p, num(row.burn_in_s, 3),
                 f"{num(row.events)} / {num(row.members)}", note], "" if row.stationary else "miss")
    return out


def _ratio_table(comparison: pd.DataFrame) -> HtmlTable:
    out = HtmlTable(["candidate", "case", "event", "candidate (1/h)", "baseline (1/h)", "ratio [95 %]",
                     "events", "verdict", "note"],
                    [False, False, False, True, True, True, True, False, False], flag=7)
    for row in comparison.itertuples():
        ratio = DASH if is_missing(row.ratio) else f"{num(row.ratio, 3)} [{num(row.ci_low, 3)}, {num(row.ci_high, 3)}]"
        out.add([row.candidate, row.case, EVENT_WORDS.get(row.event, row.event), num(row.rate_candidate, 3),
                 num(row.rate_baseline, 3), ratio, f"{row.events_candidate}, {row.events_baseline}", row.verdict,
                 row.note or DASH], "miss" if row.verdict == "riskier" else "")
    return out


def _shares_table(shares: pd.DataFrame) -> HtmlTable:
    out = HtmlTable(["candidate", "case", "share of time", "value [95 %]", "burn-in (s)", "note"],
                    [False, False, False, True, True, False])
    for row in shares.itertuples():
        value = DASH if is_missing(row.value) else f"{row.value:.3f} [{row.ci_low:.3f}, {row.ci_high:.3f}]"
        out.add([row.candidate or DASH, row.case, row.share.replace("_", " ").replace(" time share", ""), value,
                 num(row.burn_in_s, 3), row.note or DASH], "" if row.stationary else "miss")
    return out


#: A survival curve is drawn at most at this many times: a panel is about 330 px wide, so a step
#: function of thousands of onsets looks the same at 2 px per point, and its SVG stays small (six
#: panels of 2000 points took 120 kB, and the reproduction report must fit in 3 MB).
MAX_SURVIVAL_POINTS = 150


def _thinned(curve: pd.DataFrame) -> pd.DataFrame:
    """The step curve at most :data:`MAX_SURVIVAL_POINTS` evenly spaced times (the value in
    force at each, the first and last kept)."""
    if len(curve) <= MAX_SURVIVAL_POINTS:
        return curve
    t = curve["t"].to_numpy()
    grid = np.linspace(t[0], t[-1], MAX_SURVIVAL_POINTS)
    index = np.searchsorted(t, grid, side="right") - 1
    thinned = curve.iloc[np.unique(np.clip(index, 0, len(t) - 1))].copy()
    return pd.concat([thinned, curve.iloc[[-1]]]).drop_duplicates(subset="t", keep="last")


def survival_figure(survival: pd.DataFrame, event: str = "contact", panel: str = "case",
                    max_panels: int = MAX_SURVIVAL_PANELS):
    """Log-survival of the first ``event`` after the burn-in against time, one panel per value of
    ``panel`` (a case, or a point's title) and one line per candidate, with its pointwise
    Kaplan-Meier band shaded and the constant-hazard fit exp(-rate (t - b)) dashed."""
    rows = survival[survival["event"] == event]
    cases = list(dict.fromkeys(rows[panel]))[:max_panels]
    columns = min(2, len(cases))
    lines = -(-len(cases) // columns)
    with figure_style():
        fig, axes = plt.subplots(lines, columns, figsize=(min(MAX_WIDTH, 3.3 * columns + 0.6), 2.9 * lines + 0.5),
                                 layout="constrained", squeeze=False)
        # one colour per candidate in every panel, so that a panel of another candidate reads right
        colours = {name: f"C{k % 10}" for k, name in enumerate(dict.fromkeys(rows["candidate"]))}
        for ax, case in zip(axes.flat, cases):
            for candidate, curve in rows[rows[panel] == case].groupby("candidate", sort=False):
                curve = _thinned(curve.sort_values("t"))
                line, = ax.step(curve["t"], curve["survival"], where="post", label=candidate or case,
                                color=colours[candidate])
                if "survival_low" in curve and curve["survival_low"].notna().any():
                    ax.fill_between(curve["t"], curve["survival_low"], curve["survival_high"], step="post",
                                    color=line.get_color(), alpha=0.15, linewidth=0)
                if curve["fitted"].notna().any():
                    ax.plot(curve["t"], curve["fitted"], "--", color=line.get_color(), linewidth=1)
                ax.axvline(curve["burn_in_s"].iloc[0], color=line.get_color(), linewidth=0.6, alpha=0.5)
            ax.set_yscale("log")
            log_ticks(ax, "y")
            ax.set_title(case)
            ax.set_xlabel("time t (s)")
            ax.set_ylabel(f"P(no {EVENT_WORDS[event]} since the burn-in)")
        for ax in list(axes.flat)[len(cases):]:
            ax.set_visible(False)
        for ax in list(axes.flat)[:len(cases)] if panel != "case" else axes.flat[:1]:
            ax.legend(loc="lower left", fontsize="small")  # a point's panel names its own candidates
    return fig


#: Most panels of the figure of survival at the envelope's band edges (six rows of two).
MAX_BAND_PANELS = 12


def _near_band_survival(survival: pd.DataFrame | None, bands: pd.DataFrame | None,
                        operating_wob: float | None = None) -> pd.DataFrame | None:
    """The envelope points' survival rows at the edges of the unsafe bands: each band's first and
    last lattice speed and the speed beside each (where the rate settles decides the band), at
    the operating weight on bit when a band lies there, titled "<rpm> rpm, <wob> kN"; None when
    there are none. At most MAX_BAND_PANELS speeds, lowest weight on bit and speed first."""
    if survival is None or bands is None or bands.empty or "rpm" not in survival:
        return None
    points = survival[(survival["case"] == "envelope") & (survival["event"] == "contact")]
    unsafe = bands[bands["kind"] != "safe"]
    if operating_wob is not None and (unsafe["weight_on_bit"] == operating_wob).any():
        unsafe = unsafe[unsafe["weight_on_bit"] == operating_wob]
    if points.empty or unsafe.empty:
        return None
    speeds = np.sort(points["rpm"].unique())
    step = float(np.min(np.diff(speeds))) if len(speeds) > 1 else 0.0
    keep = np.zeros(len(points), dtype=bool)
    rpm, wob, candidate = (points[c].to_numpy() for c in ("rpm", "weight_on_bit", "candidate"))
    for band in unsafe.itertuples():
        if hasattr(band, "to_low"):  # a rate target's band ends at edges: the speeds on both sides of each
            ends = [x for x, is_open in ((band.rpm_from, band.open_below), (band.rpm_to, band.open_above))
                    if not is_open]
            near = np.any([np.abs(rpm - x) < step * (1 + 1e-9) for x in ends], axis=0) if ends else \
                np.zeros(len(rpm), dtype=bool)
        else:
            edges = (band.rpm_from - step, band.rpm_from, band.rpm_to, band.rpm_to + step)
            near = np.any([np.isclose(rpm, edge, rtol=0, atol=1e-9 + 1e-3 * step) for edge in edges], axis=0)
        keep |= (candidate == band.candidate) & (wob == band.weight_on_bit) & near
    near = points[keep].sort_values(["weight_on_bit", "rpm"], kind="stable").copy()
    if near.empty:
        return None
    near["point"] = [f"{r:g} rpm, {in_kN(w):g} kN" for r, w in zip(near["rpm"], near["weight_on_bit"])]
    return near[near["point"].isin(list(dict.fromkeys(near["point"]))[:MAX_BAND_PANELS])]


def curve_measure(curve: pd.DataFrame) -> tuple[str, str]:
    """The value and target columns of an ``envelope_curve`` table: a rate curve's
    (rate_per_hour, target_per_hour) or a probability curve's (p_hat, target_probability)."""
    return ("rate_per_hour", "target_per_hour") if "rate_per_hour" in curve else ("p_hat", "target_probability")


def _severity_label(curve: pd.DataFrame) -> str:
    event = str(curve["event"].iloc[0])
    if "rate_per_hour" in curve:
        return f"{EVENT_WORDS.get(event, event)} rate per hour"
    return EVENTS[event].short if event in EVENTS else f"P({event})"


def rpm_curve_figure(curve: pd.DataFrame, bands: pd.DataFrame | None, operating_point: Mapping[str, float] | None):
    """Severity (log scale) against rpm of an envelope's lattice (``envelope_curve``: a rate per
    hour or a probability), one panel per weight on bit and one line per candidate, intervals as
    bars; the unsafe bands of ``envelope_bands`` shaded, labelled open where they reach the
    lattice's edge. A zero sits on the axis' floor; a cross at the top marks a point not
    stationary by t_end (or without a valid member)."""
    wobs = sorted(curve["weight_on_bit"].unique())
    value, target_column = curve_measure(curve)
    target = float(curve[target_column].iloc[0])
    with figure_style():
        fig, axes = plt.subplots(1, len(wobs), figsize=(min(MAX_WIDTH, 3.6 * len(wobs) + 0.8), 3.8),
                                 layout="constrained", squeeze=False, sharey=True)
        finite = curve["ci_high"].replace([np.inf, -np.inf], np.nan)
        top = float(np.nanmax([finite.max(), target * 10.0])) * 2.0
        if value == "p_hat":
            top = 1.5  # a probability's axis ends just above 1
        # the floor: a decade and a half below the target, or below the smallest positive value
        positive = curve[value].where(curve[value] > 0)
        bottom = float(np.nanmin([target / 30.0, positive.min() / 3.0]))
        step = float(np.min(np.diff(np.sort(curve["rpm"].unique())))) if curve["rpm"].nunique() > 1 else 1.0
        for ax, wob in zip(axes.flat, wobs):
            here = curve[curve["weight_on_bit"] == wob]
            colours = {}
            for candidate, rows in here.groupby("candidate", sort=False):
                rows = rows.sort_values("rpm")
                rpm = rows["rpm"].to_numpy(dtype=float)
                rate = rows[value].to_numpy(dtype=float)
                low, high = rows["ci_low"].to_numpy(dtype=float), rows["ci_high"].to_numpy(dtype=float)
                # a zero on the floor; no point where no rate could be read (a cross at the top marks it)
                shown = np.where(np.isnan(rate), np.nan, np.where(rate > 0, rate, bottom))
                line, = ax.plot(rpm, shown, "o-", markersize=3, label=candidate or "design")
                colours[candidate] = line.get_color()
                known = np.isfinite(high) & (rate > 0)  # a bar for a rate, its upper bound alone for a zero
                ax.vlines(rpm[known], np.maximum(np.nan_to_num(low[known], nan=bottom), bottom),
                          np.minimum(high[known], top), color=line.get_color(), alpha=0.45)
                zero = np.isfinite(high) & (rate == 0)
                ax.plot(rpm[zero], np.minimum(high[zero], top), "v", markersize=3, color=line.get_color(), alpha=0.6)
                missing = ~np.isfinite(rate)
                ax.plot(rpm[missing], np.full(missing.sum(), top / 1.5), "x", color=line.get_color())
            if bands is not None:
                unsafe = bands[(bands["weight_on_bit"] == wob) & (bands["kind"] == "unsafe")]
                edged = "to_low" in bands
                for band in unsafe.itertuples():
                    # a rate target's band runs between edges (their intervals hatched), in its
                    # candidate's colour; a probability target's covers its lattice speeds
                    colour = colours.get(band.candidate, "#d62828") if edged else "#d62828"
                    pad = 0.0 if edged else step / 2
                    ax.axvspan(band.rpm_from - pad, band.rpm_to + pad, color=colour, alpha=0.06, linewidth=0)
                    if edged:
                        for is_open, low, high in ((band.open_below, band.from_low, band.from_high),
                                                   (band.open_above, band.to_low, band.to_high)):
                            if not is_open:
                                ax.axvspan(low, high, facecolor="none", edgecolor=colour, hatch="////",
                                           alpha=0.5, linewidth=0)
                    for flag, x in ((band.open_below, band.rpm_from), (band.open_above, band.rpm_to)):
                        if flag:
                            ax.annotate("open", (x, top / 3), fontsize="x-small", ha="center", color=colour)
            ax.axhline(target, color="black", linewidth=0.8, linestyle=":")
            if operating_point and float(operating_point.get("weight_on_bit", math.nan)) == float(wob):
                ax.axvline(float(operating_point["rpm"]), color="black", linewidth=1.2, label="operating point")
            ax.set_yscale("log")
            log_ticks(ax, "y")
            ax.set_ylim(bottom, top)
            ax.set_title(f"WOB {in_kN(wob):g} kN")
            ax.set_xlabel("rotation speed (rpm)")
        axes.flat[0].set_ylabel(_severity_label(curve))
        axes.flat[0].legend(loc="lower right", fontsize="small")
    return fig


def _bands_table(bands: pd.DataFrame) -> HtmlTable:
    if "to_low" in bands:  # a rate target's: ranges between edges, each with its interval
        out = HtmlTable(["candidate", "WOB (kN)", "kind", "rpm (each edge with its 95 % interval)", "certain", "note"],
                        [False, True, False, False, False, False])
        for row in bands.itertuples():
            out.add([row.candidate or DASH, f"{in_kN(row.weight_on_bit):g}", row.kind, range_words(row),
                     num(bool(row.certain)), row.note or DASH], "miss" if row.kind == "unsafe" else "")
        return out
    out = HtmlTable(["candidate", "WOB (kN)", "kind", "rpm", "bounded by", "certain"],
                    [False, True, False, False, False, False])
    for row in bands.itertuples():
        below = "open" if row.open_below else num(row.bound_below)
        above = "open" if row.open_above else num(row.bound_above)
        span = f"{num(row.rpm_from)}-{num(row.rpm_to)}"
        out.add([row.candidate or DASH, f"{in_kN(row.weight_on_bit):g}", row.kind, span, f"{below} / {above}",
                 num(bool(row.certain))], "miss" if row.kind == "unsafe" else "")
    return out


def rate_section(tables: Mapping[str, pd.DataFrame], study: Mapping[str, Any]) -> dict[str, Any]:
    """The template's rates context; ``enabled`` only when the analysis wrote ``rates``."""
    rates = table(tables, "rates")
    if rates is None:
        return {"enabled": False}
    operation = study.get("operation") or {}
    hours = float(operation.get("exposure", rates["exposure"].iloc[0]))
    cases = rates[rates["case"] != "envelope"]
    section: dict[str, Any] = {"enabled": True, "exposure_words": exposure_words(hours), "lines": [],
                               "table": None, "ratios": None, "shares": None, "survival": None, "band_survival": None,
                               "curve": None, "edges": None,
                               "bands": None, "bands_words": "", "more": ""}
    contact = cases[cases["event"] == "contact"]
    if len(cases) > MAX_RATE_ROWS:  # many scenarios: contact rows of the first ones only
        kept = contact.head(MAX_RATE_ROWS)
        section["more"] = (f"The tables show the contact rates of the first {len(kept)} of {len(contact)} scenarios; "
                           "every rate and share is in analysis/rates.parquet and stationary_shares.parquet.")
        cases = kept
    for row in contact.head(MAX_RATE_LINES).itertuples():
        who = f"{row.candidate} / {row.case}" if row.candidate else row.case
        if row.stationary and not is_missing(row.rate_per_hour):
            section["lines"].append(
                f"{who}: {num(row.rate_per_hour, 3)} first contacts per hour [{num(row.ci_low, 3)}, {num(row.ci_high, 3)}], "
                f"P(contact within {exposure_words(hours)}) = {row.p_exposure:.2f} "
                f"[{row.p_exposure_low:.2f}, {row.p_exposure_high:.2f}] (after a burn-in of {row.burn_in_s:.3g} s)")
        else:
            section["lines"].append(f"{who}: {row.note}")
    if len(cases):
        section["table"] = _rates_table(cases)
    comparison = table(tables, "rate_comparison")
    if comparison is not None:
        section["ratios"] = _ratio_table(comparison)
    shares = table(tables, "stationary_shares")
    if shares is not None:
        shares = shares[shares["scenario"].isin(cases["scenario"])]
        if len(shares):
            section["shares"] = _shares_table(shares)
    survival = table(tables, "rate_survival")
    evidence = ("Kaplan-Meier, censored at T and at failures, with its pointwise 95 % band shaded, on a log scale: "
                "a constant hazard is a straight line, and the dashed line is exp(-rate (t - b)) with the rate in the "
                "table. A curve that bends away from its line is a rate that still changes.")
    at_cases = survival[survival["case"] != "envelope"] if survival is not None and "case" in survival else None
    if at_cases is not None and (at_cases["event"] == "contact").any():
        section["survival"] = embed_figure(
            lambda: survival_figure(at_cases),
            "Survival of the first wall contact after the burn-in for every candidate and case: " + evidence,
            "log-survival of first-contact times against time")
    operating = (study.get("envelope") or {}).get("operating_point") or {}
    near = _near_band_survival(survival, table(tables, "envelope_bands"), operating.get("weight_on_bit"))
    if near is not None:
        section["band_survival"] = embed_figure(
            lambda: survival_figure(near, panel="point", max_panels=MAX_BAND_PANELS),
            "Survival of the first wall contact after the burn-in at the edges of the unsafe bands (each band's "
            "first and last speed and the speed beside each, at the operating weight on bit; one line per "
            "candidate whose band it is): " + evidence,
            "log-survival of first-contact times at the edges of the unsafe bands")
    envelope = study.get("envelope") or {}
    curve, bands = table(tables, "envelope_curve"), table(tables, "envelope_bands")
    if curve is not None:
        value, target_column = curve_measure(curve)
        target = float(curve[target_column].iloc[0])
        event = str(curve["event"].iloc[0])
        if value == "rate_per_hour":
            what = (f"The {EVENT_WORDS[event]} rate per hour against rotation speed at every lattice speed of the "
                    "envelope, read where its hazard has settled (over the late half of the horizon in the "
                    "envelope's curve table), with its exact Poisson interval at the Bonferroni level of the first "
                    "looks (bars). A zero rate sits on the axis' floor with its upper bound marked (a triangle), and "
                    "a cross marks a speed whose rate did not settle by the longest horizon or whose members all "
                    "touched before the late half. ")
            limit = (f"rate lies above the target of {target:g} per hour, between the edges where it crosses it "
                     "(hatched: each edge's 95 % interval)")
        else:
            what = (f"{_severity_label(curve)} against rotation speed at every lattice speed of the envelope, with "
                    "its Wilson interval at the look where it was decided (bars; Bonferroni over the looks): a "
                    f"probability of the run's window of {float(study.get('simulation', {}).get('t_end', math.nan)):g} s, "
                    "not of an hour of drilling (a rate target gives that). A zero sits on the axis' floor. ")
            limit = f"probability is not known to stay at or below the target of {target:g}"
        section["curve"] = embed_figure(
            lambda: rpm_curve_figure(curve, bands, envelope.get("operating_point")),
            what + f"Shaded: the rpm bands where a candidate's {limit} (dotted line: the target); nothing assumes "
            "that risk rises with rpm, and 'open' marks a band that reaches the lattice's edge.",
            _curve_alt(curve, bands))
    if bands is not None:
        section["bands"] = _bands_table(bands)
        section["bands_words"] = (
            "Safe ranges and unsafe bands per candidate and weight on bit, between the edges above (each end an "
            "edge's estimate with its 95 % interval) or the lattice's ends; a range never ends at one undecided or "
            "unsettled speed, which its note names. \"certain\": every speed in it is known on its side by its "
            "interval." if "to_low" in bands else
            "Safe rpm intervals and unsafe bands per candidate and weight on bit: a band's true edge lies between its "
            "last lattice speed and the speed that bounds it; \"open\" means it reaches the end of the lattice and "
            "may go on beyond it. \"certain\": every speed in it is confidently above the target, not merely "
            "undecided.")
    edges = table(tables, "envelope_edges")
    if edges is not None and not edges.empty:
        section["edges"] = _edges_table(edges)
    return section


def _edges_table(edges: pd.DataFrame) -> HtmlTable:
    out = HtmlTable(["candidate", "WOB (kN)", "edge (rpm) [95 %]", "side", "speeds fitted", "members", "onsets",
                     "read at (s)", "refinement", "consistent with the weight on bit"],
                    [False, True, False, False, False, True, True, True, False, False])
    for row in edges.itertuples():
        out.add([row.candidate or DASH, f"{in_kN(row.weight_on_bit):g}",
                 edge_words(row.edge_rpm, row.edge_low, row.edge_high) if math.isfinite(row.edge_rpm) else DASH,
                 row.side, row.window, f"{row.members}", f"{row.events}", f"{row.horizon_s:g}",
                 labelled(row.status, row.note), "yes" if row.consistent else labelled("no", row.note)],
                "" if row.consistent else "miss")
    return out


def _curve_alt(curve: pd.DataFrame, bands: pd.DataFrame | None) -> str:
    """The severity figure's result in words: each candidate's safe speeds at each weight on bit."""
    if bands is None or bands.empty:
        return "severity against rotation speed"
    parts = []
    for (candidate, wob), rows in bands.groupby(["candidate", "weight_on_bit"], sort=False):
        safe = rows[rows["kind"] == "safe"].sort_values("rpm_from")
        spans = ", ".join(range_words(r) if hasattr(r, "to_low") else
                          f"{r.rpm_from:g}" if r.rpm_from == r.rpm_to else f"{r.rpm_from:g}-{r.rpm_to:g}"
                          for r in safe.itertuples()) or "none"
        parts.append(f"{candidate or 'design'} at {in_kN(wob):g} kN safe at {spans} rpm")
    return "severity against rotation speed: " + "; ".join(parts)
