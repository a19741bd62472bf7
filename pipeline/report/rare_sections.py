"""The rare-event part of the report: each subset-simulation estimate beside the plain Monte Carlo
estimate of the same event, with the realizations each needed, and the levels' thresholds and
acceptance rates, and every level against the plain sample of the same scenario where that
sample resolves it (a flagged estimate says so first). Every number comes from the analysis
tables ``rare_events`` and ``rare_event_levels`` (:mod:`pipeline.analysis.rare_events`).
"""

from __future__ import annotations

from typing import Any, Mapping

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..vocabulary import DASH, EVENTS
from .cells import HtmlTable, embed_figure, is_missing, num, table
from .style import figure_style


def estimates_figure(rare: pd.DataFrame):
    """Subset simulation and plain Monte Carlo side by side per scenario, log scale."""
    with figure_style():
        fig, ax = plt.subplots(figsize=(7.5, 0.9 + 0.55 * len(rare)), layout="constrained")
        y = np.arange(len(rare))[::-1]
        for yi, row in zip(y, rare.itertuples()):
            ax.plot([row.ci_low, row.ci_high], [yi + 0.12] * 2, color="#1d3557", linewidth=2)
            ax.plot([row.probability], [yi + 0.12], "o", color="#1d3557",
                    label="subset simulation" if yi == y[0] else None)
            if row.plain_trials:
                low = max(row.plain_ci_low, 1e-7)  # an interval from 0 has no place on a log axis
                ax.plot([low, row.plain_ci_high], [yi - 0.12] * 2, color="#e76f51", linewidth=2)
                if row.plain_probability > 0:
                    ax.plot([row.plain_probability], [yi - 0.12], "s", color="#e76f51",
                            label="plain Monte Carlo" if yi == y[0] else None)
        ax.set_xscale("log")
        ax.set_ylim(-0.5, len(rare) - 0.5)
        ax.set_yticks(y, rare.scenario.tolist())
        ax.set_xlabel(f"{EVENTS[rare.event.iloc[0]].short} (log scale)")
        ax.legend(loc="best")
    return fig


def levels_figure(levels: pd.DataFrame):
    """Per scenario, P(margin <= b) against the threshold b (mm): the subset levels (circles, the
    lognormal interval of their cumulative c.o.v.) and the plain sample's share below the same b
    (squares, Wilson), which is the independent check wherever it has members there."""
    scenarios = list(dict.fromkeys(levels["scenario"]))
    columns = min(2, len(scenarios))
    rows = -(-len(scenarios) // columns)
    with figure_style():
        fig, axes = plt.subplots(rows, columns, figsize=(7.5, 2.6 * rows + 0.4), layout="constrained", squeeze=False)
        for ax, scenario in zip(axes.flat, scenarios):
            mine = levels[levels["scenario"] == scenario]
            b = mine["threshold"].to_numpy(dtype=float) * 1e3
            p = mine["probability"].to_numpy(dtype=float)
            ax.errorbar(b, p, yerr=[p - mine["level_ci_low"].to_numpy(float), mine["level_ci_high"].to_numpy(float) - p],
                        fmt="o-", color="#1d3557", markersize=4, linewidth=1, label="subset levels")
            plain = mine[mine["plain_below"] > 0]
            if len(plain):
                q = plain["plain_probability"].to_numpy(dtype=float)
                ax.errorbar(plain["threshold"].to_numpy(float) * 1e3, q,
                            yerr=[q - plain["plain_ci_low"].to_numpy(float), plain["plain_ci_high"].to_numpy(float) - q],
                            fmt="s", color="#e76f51", markersize=4, linewidth=1, label="plain sample")
            bad = mine[mine["agrees"] == False]  # noqa: E712 (None: not checkable)
            if len(bad):
                ax.plot(bad["threshold"].to_numpy(float) * 1e3, bad["probability"].to_numpy(float), "x",
                        color="#d62828", markersize=10, label="disagrees")
            ax.set_yscale("log")
            ax.set_title(scenario)
            ax.set_xlabel("margin threshold b (mm)")
            ax.set_ylabel("P(margin <= b)")
        for ax in list(axes.flat)[len(scenarios):]:
            ax.set_visible(False)
        axes.flat[0].legend(loc="best", fontsize="small")
    return fig


def rare_section(tables: Mapping[str, pd.DataFrame]) -> dict[str, Any]:
    rare = table(tables, "rare_events")
    if rare is None:
        return {"enabled": False}
    out = HtmlTable(["scenario", "subset [95 %]", "c.o.v.", "levels", "realizations", "plain [95 %]", "plain n",
                     "plain n, same c.o.v.", "ratio", "ideal ratio"],
                    [False, True, True, True, True, True, True, True, True, True])
    notes = []
    checked = "flagged" in rare.columns
    for row in rare[rare["flagged"]].itertuples() if checked else ():
        notes.append(f"{row.scenario}: flagged, not an answer: {row.check_note}")
    for row in rare.itertuples():
        plain = (DASH if not row.plain_trials else
                 f"{row.plain_probability:.3g} [{row.plain_ci_low:.2g}, {row.plain_ci_high:.2g}]")
        out.add([row.scenario, f"{row.probability:.3g} [{row.ci_low:.2g}, {row.ci_high:.2g}]", num(row.cov, 2),
                 num(row.levels), num(row.evaluations), plain, num(row.plain_trials),
                 DASH if is_missing(row.plain_needed_for_same_cov) else f"{row.plain_needed_for_same_cov:.3g}",
                 DASH if is_missing(row.realizations_ratio) else f"{row.realizations_ratio:.1f}x",
                 DASH if is_missing(ideal := getattr(row, "ideal_realizations_ratio", None)) else f"{ideal:.1f}x"],
                "" if row.reached and not (checked and row.flagged) else "miss")
        notes.append(f"{row.scenario}: " + (row.bias_note if row.reached else
                                            "the failure domain was not reached within max_levels: the "
                                            "estimate is an upper bound")
                     + (f"; {row.check_note}" if checked and not row.flagged else ""))
    if "ideal_realizations_ratio" in rare.columns and rare.ideal_realizations_ratio.notna().any():
        notes.append("ideal ratio: what subset simulation would save at the same probability and p0 if every "
                     "level's samples were independent draws from its conditional distribution; Markov chains "
                     "cannot do better, and the measured ratio falls short of it by their correlation (gamma)")
    levels = table(tables, "rare_event_levels")
    level_table = level_figure = None
    if levels is not None:
        check = "agrees" in levels.columns
        header = ["scenario", "level", "threshold (mm)", "P(level)", "acceptance", "gamma", "spread", "P so far"]
        numeric = [False, True, True, True, True, True, True, True]
        if check:
            header += ["P so far [95 %]", "plain below", "plain [95 %]", "check"]
            numeric += [True, True, True, False]
        level_table = HtmlTable(header, numeric)
        for row in levels.itertuples():
            cells = [row.scenario, num(row.level), f"{row.threshold * 1e3:.3f}",
                     num(row.conditional_probability, 3), num(row.acceptance_rate, 2), num(row.gamma, 2),
                     num(row.proposal_spread, 2), f"{row.probability:.3g}"]
            flag = ""
            if check:
                verdict = ("not checkable (fewer than 10 plain members below)" if not row.checkable else
                           "agrees" if row.agrees else "disagrees")
                cells += [f"[{row.level_ci_low:.2g}, {row.level_ci_high:.2g}]", num(row.plain_below),
                          f"{row.plain_probability:.3g} [{row.plain_ci_low:.2g}, {row.plain_ci_high:.2g}]", verdict]
                flag = "miss" if verdict == "disagrees" else ""
            level_table.add(cells, flag)
        if check:
            level_figure = embed_figure(
                lambda: levels_figure(levels),
                "Every subset-simulation level against the plain sample of the same scenario: circles, the level's "
                "estimate of P(margin <= b) with the interval of its cumulative c.o.v.; squares, the share of the plain "
                "members below the same threshold (Wilson). Where the plain sample has at least 10 members below b the "
                "two are compared, and a cross marks a level whose intervals do not overlap: its estimate is flagged "
                "and is no answer.", "subset levels against the plain sample")
    return {"enabled": True, "table": out, "levels": level_table, "levels_figure": level_figure, "notes": notes,
            "figure": embed_figure(lambda: estimates_figure(rare),
                                   "Each rare-event probability by subset simulation (circles, its interval from the "
                                   "estimator's coefficient of variation) and by plain Monte Carlo of the same "
                                   "scenario (squares, Wilson interval; a plain estimate of 0 shows its interval "
                                   "only). Subset simulation runs Markov chains on the standard-normal image of the "
                                   "collision sequence, level by level towards the wall.",
                                   "rare-event probabilities by subset simulation and plain Monte Carlo")}
