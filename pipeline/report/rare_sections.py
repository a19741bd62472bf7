"""The rare-event part of the report: each subset-simulation estimate, pooled over its independent
repeats with the wider of their spread and the within-run c.o.v., beside the plain Monte Carlo
estimate of the same event, with the realizations each needed; every repeat; the levels'
thresholds and acceptance rates, and every level against the plain sample of the same scenario
where that sample resolves it (a flagged estimate says so first). Every number comes from the
analysis tables ``rare_events``, ``rare_event_repeats`` and ``rare_event_levels``
(:mod:`pipeline.analysis.rare_events.tables`).
"""

from __future__ import annotations

from typing import Any, Mapping

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..reference.quantities import in_mm
from ..reference.vocabulary import DASH, EVENTS
from .cells import HtmlTable, embed_figure, is_missing, num, table
from .style import figure_style, log_ticks

SUBSET, PLAIN, REPEAT = "#1d3557", "#e76f51", "#8da9c4"


def estimates_figure(rare: pd.DataFrame, repeats: pd.DataFrame | None = None):
    """Per scenario, log scale: the pooled subset estimate with its interval, each repeat's
    estimate (small dots: their spread is the uncertainty), and plain Monte Carlo (Wilson)."""
    with figure_style():
        fig, ax = plt.subplots(figsize=(7.5, 0.9 + 0.6 * len(rare)), layout="constrained")
        y = np.arange(len(rare))[::-1]
        for yi, row in zip(y, rare.itertuples()):
            if repeats is not None and len(repeats):
                mine = repeats[repeats["scenario"] == row.scenario]["probability"].to_numpy(dtype=float)
                mine = mine[mine > 0]
                ax.plot(mine, np.full(mine.size, yi + 0.28), ".", color=REPEAT, markersize=6,
                        label="one repeat" if yi == y[0] else None)
            ax.plot([row.ci_low, row.ci_high], [yi + 0.08] * 2, color=SUBSET, linewidth=2)
            ax.plot([row.probability], [yi + 0.08], "o", color=SUBSET,
                    label="subset simulation, mean of the repeats" if yi == y[0] else None)
            if row.plain_trials:
                low = max(row.plain_ci_low, 1e-7)  # an interval from 0 has no place on a log axis
                ax.plot([low, row.plain_ci_high], [yi - 0.2] * 2, color=PLAIN, linewidth=2)
                if row.plain_probability > 0:
                    ax.plot([row.plain_probability], [yi - 0.2], "s", color=PLAIN,
                            label="plain Monte Carlo" if yi == y[0] else None)
        ax.set_xscale("log")
        log_ticks(ax, "x")
        ax.set_ylim(-0.5, len(rare) - 0.5)
        ax.set_yticks(y, rare.scenario.tolist())
        ax.set_xlabel(f"{EVENTS[rare.event.iloc[0]].short} (log scale)")
        ax.legend(loc="best", fontsize="small")
    return fig


def levels_figure(levels: pd.DataFrame):
    """Per scenario, P(margin <= b) against the threshold b (mm): each repeat's level curve (thin
    lines, circles) and the plain sample's share below the same thresholds (squares, Wilson),
    which is the independent check wherever it has members there."""
    scenarios = list(dict.fromkeys(levels["scenario"]))
    columns = min(2, len(scenarios))
    rows = -(-len(scenarios) // columns)
    with figure_style():
        fig, axes = plt.subplots(rows, columns, figsize=(7.5, 2.6 * rows + 0.4), layout="constrained", squeeze=False)
        for ax, scenario in zip(axes.flat, scenarios):
            mine = levels[levels["scenario"] == scenario]
            repeat_ids = list(dict.fromkeys(mine["repeat"])) if "repeat" in mine else [None]
            for k in repeat_ids:
                one = mine if k is None else mine[mine["repeat"] == k]
                ax.plot(in_mm(one["threshold"].to_numpy(dtype=float)), one["probability"].to_numpy(dtype=float),
                        "o-", color=SUBSET, markersize=3, linewidth=0.8, alpha=0.6,
                        label="subset levels, one line per repeat" if k == repeat_ids[0] else None)
            plain = mine[mine["plain_below"] > 0]
            if len(plain):
                q = plain["plain_probability"].to_numpy(dtype=float)
                ax.errorbar(in_mm(plain["threshold"].to_numpy(float)), q,
                            yerr=[q - plain["plain_ci_low"].to_numpy(float), plain["plain_ci_high"].to_numpy(float) - q],
                            fmt="s", color=PLAIN, markersize=3, linewidth=0.8, label="plain sample below b")
            bad = mine[mine["agrees"].eq(False)]  # not None: a level not checkable is not a disagreement
            if len(bad):
                ax.plot(in_mm(bad["threshold"].to_numpy(float)), bad["probability"].to_numpy(float), "x",
                        color="#d62828", markersize=10, label="disagrees")
            ax.set_yscale("log")
            log_ticks(ax, "y")
            ax.set_title(scenario)
            ax.set_xlabel("margin threshold b (mm)")
            ax.set_ylabel("P(margin <= b)")
        for ax in list(axes.flat)[len(scenarios):]:
            ax.set_visible(False)
        axes.flat[0].legend(loc="best", fontsize="small")
    return fig


def _interval(p, low, high) -> str:
    return f"{p:.3g} [{low:.2g}, {high:.2g}]"


def _target_cell(row) -> str:
    target = getattr(row, "target_cov", None)
    if is_missing(target):
        return DASH
    return f"{'met' if bool(row.meets_target) else 'missed'} (<= {target:g})"


def rare_section(tables: Mapping[str, pd.DataFrame]) -> dict[str, Any]:
    rare = table(tables, "rare_events")
    if rare is None:
        return {"enabled": False}
    pooled = "repeats" in rare.columns
    # 12 columns at most: the table fits the page at 1280 px (three pairs share a cell)
    header = ["scenario", "estimate [95 %]", "c.o.v. (from)" if pooled else "c.o.v."]
    if pooled:
        header += ["within-run c.o.v.", "one repeat's c.o.v.", "repeats", "target c.o.v."]
    header += ["levels", "realizations", "plain [95 %] (n)", "plain n, same c.o.v.", "saving, real / ideal"]
    out = HtmlTable(header, [h not in ("scenario", "target c.o.v.") for h in header])
    notes = []
    checked = "flagged" in rare.columns
    for row in rare[rare["flagged"]].itertuples() if checked else ():
        notes.append(f"{row.scenario}: flagged, not an answer: {row.check_note}")
    for row in rare.itertuples():
        plain = DASH if not row.plain_trials else _interval(row.plain_probability, row.plain_ci_low, row.plain_ci_high)
        cov = num(row.cov, 2) + (f" ({row.cov_source})" if pooled else "")
        cells = [row.scenario, _interval(row.probability, row.ci_low, row.ci_high), cov]
        if pooled:
            cells += [num(row.within_cov, 2), num(row.repeat_spread, 2), num(row.repeats), _target_cell(row)]
        ideal = getattr(row, "ideal_realizations_ratio", None)
        saving = (DASH if is_missing(row.realizations_ratio) else f"{row.realizations_ratio:.1f}x") + " / " + \
            (DASH if is_missing(ideal) else f"{ideal:.1f}x")
        cells += [num(row.levels), num(row.evaluations), f"{plain} ({num(row.plain_trials)})",
                  DASH if is_missing(row.plain_needed_for_same_cov) else f"{row.plain_needed_for_same_cov:.3g}",
                  saving]
        out.add(cells, "" if row.reached and not (checked and row.flagged) else "miss")
        notes.append(f"{row.scenario}: " + (row.bias_note if row.reached else
                                            "the failure domain was not reached within max_levels: the "
                                            "estimate is an upper bound")
                     + (f"; {row.check_note}" if checked and not row.flagged else ""))
    if "ideal_realizations_ratio" in rare.columns and rare.ideal_realizations_ratio.notna().any():
        notes.append("ideal ratio: what subset simulation would save at the same probability and p0 if every "
                     "level's samples were independent draws from its conditional distribution; Markov chains "
                     "cannot do better, and the measured ratio falls short of it by their correlation (gamma)")
    repeats = table(tables, "rare_event_repeats")
    repeat_table = None
    if repeats is not None:
        repeat_table = HtmlTable(["scenario", "repeat", "estimate [95 %], within-run", "c.o.v.", "levels",
                                  "realizations", "levels checked", "disagreeing"],
                                 [False, True, True, True, True, True, True, True])
        for row in repeats.itertuples():
            repeat_table.add([row.scenario, num(row.repeat), _interval(row.probability, row.ci_low, row.ci_high),
                              num(row.cov, 2), num(row.levels), num(row.evaluations), num(row.levels_checked),
                              num(row.levels_disagreeing)],
                             "miss" if row.levels_disagreeing or not row.reached else "")
    levels = table(tables, "rare_event_levels")
    level_table = level_figure = None
    if levels is not None:
        check = "agrees" in levels.columns
        by_repeat = "repeat" in levels.columns
        header = ["scenario"] + (["repeat"] if by_repeat else []) + ["level", "threshold (mm)", "P(level)",
                                                                     "acceptance", "gamma", "spread", "P so far"]
        numeric = [h != "scenario" for h in header]
        if check:
            header += ["P so far [95 %]", "plain [95 %] (members below)", "check"]
            numeric += [True, True, False]
        level_table = HtmlTable(header, numeric)
        level_table.collapse_above = 0  # folded: the figure above says it at a glance
        for row in levels.itertuples():
            cells = [row.scenario] + ([num(row.repeat)] if by_repeat else []) + [
                num(row.level), f"{in_mm(row.threshold):.3f}", num(row.conditional_probability, 3),
                num(row.acceptance_rate, 2), num(row.gamma, 2), num(row.proposal_spread, 2), f"{row.probability:.3g}"]
            flag = ""
            if check:
                verdict = ("not checkable (fewer than 10 plain members below)" if not row.checkable else
                           "agrees" if row.agrees else "disagrees")
                cells += [f"[{row.level_ci_low:.2g}, {row.level_ci_high:.2g}]",
                          f"{_interval(row.plain_probability, row.plain_ci_low, row.plain_ci_high)} "
                          f"({num(row.plain_below)})", verdict]
                flag = "miss" if verdict == "disagrees" else ""
            level_table.add(cells, flag)
        if check:
            level_figure = embed_figure(
                lambda: levels_figure(levels),
                "Every subset-simulation level of every repeat against the plain sample of the same scenario: "
                "lines, each repeat's estimates of P(margin <= b) level by level; squares, the share of the plain "
                "members below the same thresholds (Wilson). Where the plain sample has at least 10 members below b "
                "the two are compared, and a cross marks a level whose intervals do not overlap: its estimate is "
                "flagged and is no answer.", "subset levels against the plain sample")
    return {"enabled": True, "table": out, "repeats": repeat_table, "levels": level_table,
            "levels_figure": level_figure, "notes": notes,
            "figure": embed_figure(lambda: estimates_figure(rare, repeats),
                                   "Each rare-event probability by subset simulation (circles: the mean of the "
                                   "independent repeats, with the wider of the repeats' and the within-run interval; "
                                   "dots: each repeat) and by plain Monte Carlo of the same scenario (squares, Wilson "
                                   "interval; a plain estimate of 0 shows its interval only). Subset simulation runs "
                                   "Markov chains on the standard-normal image of the collision sequence, level by "
                                   "level towards the wall.",
                                   "rare-event probabilities by subset simulation: " + "; ".join(
                                       f"{r.scenario} {r.probability:.3g}" for r in rare.itertuples()))}
