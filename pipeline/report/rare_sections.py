"""The rare-event part of the report: each subset-simulation estimate beside the plain Monte Carlo
estimate of the same event, with the realizations each needed, and the levels' thresholds and
acceptance rates. Every number comes from the analysis tables ``rare_events`` and
``rare_event_levels`` (:mod:`pipeline.analysis.rare_events`).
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


def rare_section(tables: Mapping[str, pd.DataFrame]) -> dict[str, Any]:
    rare = table(tables, "rare_events")
    if rare is None:
        return {"enabled": False}
    out = HtmlTable(["scenario", "subset [95 %]", "c.o.v.", "levels", "realizations", "plain [95 %]", "plain n",
                     "plain n, same c.o.v.", "ratio", "ideal ratio"],
                    [False, True, True, True, True, True, True, True, True, True])
    notes = []
    for row in rare.itertuples():
        plain = (DASH if not row.plain_trials else
                 f"{row.plain_probability:.3g} [{row.plain_ci_low:.2g}, {row.plain_ci_high:.2g}]")
        out.add([row.scenario, f"{row.probability:.3g} [{row.ci_low:.2g}, {row.ci_high:.2g}]", num(row.cov, 2),
                 num(row.levels), num(row.evaluations), plain, num(row.plain_trials),
                 DASH if is_missing(row.plain_needed_for_same_cov) else f"{row.plain_needed_for_same_cov:.3g}",
                 DASH if is_missing(row.realizations_ratio) else f"{row.realizations_ratio:.1f}x",
                 DASH if is_missing(ideal := getattr(row, "ideal_realizations_ratio", None)) else f"{ideal:.1f}x"],
                "" if row.reached else "miss")
        notes.append(f"{row.scenario}: " + (row.bias_note if row.reached else
                                            "the failure domain was not reached within max_levels: the "
                                            "estimate is an upper bound"))
    if "ideal_realizations_ratio" in rare.columns and rare.ideal_realizations_ratio.notna().any():
        notes.append("ideal ratio: what subset simulation would save at the same probability and p0 if every "
                     "level's samples were independent draws from its conditional distribution; Markov chains "
                     "cannot do better, and the measured ratio falls short of it by their correlation (gamma)")
    levels = table(tables, "rare_event_levels")
    level_table = None
    if levels is not None:
        level_table = HtmlTable(["scenario", "level", "threshold (mm)", "P(level)", "acceptance", "gamma", "spread",
                                 "P so far"], [False, True, True, True, True, True, True, True])
        for row in levels.itertuples():
            level_table.add([row.scenario, num(row.level), f"{row.threshold * 1e3:.3f}",
                             num(row.conditional_probability, 3), num(row.acceptance_rate, 2), num(row.gamma, 2),
                             num(row.proposal_spread, 2), f"{row.probability:.3g}"])
    return {"enabled": True, "table": out, "levels": level_table, "notes": notes,
            "figure": embed_figure(lambda: estimates_figure(rare),
                                   "Each rare-event probability by subset simulation (circles, its interval from the "
                                   "estimator's coefficient of variation) and by plain Monte Carlo of the same "
                                   "scenario (squares, Wilson interval; a plain estimate of 0 shows its interval "
                                   "only). Subset simulation runs Markov chains on the standard-normal image of the "
                                   "collision sequence, level by level towards the wall.",
                                   "rare-event probabilities by subset simulation and plain Monte Carlo")}
