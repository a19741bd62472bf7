"""Figures of a Monte Carlo study: one function per figure, DataFrame in, matplotlib Figure out.

The tables stay in SI (m, m/s, rad/s); millimetres and rpm appear only on the axes. Each function
returns an open Figure; whoever embeds it closes it (:func:`pipeline.report.cells.embed_figure`
does, right after saving it). Every figure is drawn inside :func:`.style.figure_style` (a local
context: nothing here changes matplotlib's global rcParams for the other figures) and is at most
:data:`.style.MAX_WIDTH` wide, so the page shows it at its own size with its fonts (>= 9 pt) as
drawn; panels that would not fit side by side wrap into rows. The functions that put scenario
names on an axis or a legend take ``labels`` (scenario -> short label,
:func:`pipeline.analysis.summary.scenario_labels`) and fall back to the names.

The module is long because it holds every figure of the base study's report, and they share the
label, panel-grid and colour helpers at its top: splitting them would scatter one page's style.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import matplotlib.colors
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..analysis.sobol import outside_unit_interval
from ..reference.vocabulary import (
    EVENTS,
    HEADLINE_EVENTS,
    QUANTITIES,
    RAD_S_TO_RPM,
    Status,
    parameter,
    quantity,
)
from ..reference.vocabulary import format_probability
from .style import MAX_WIDTH, SMALL_PT, figure_style, label_width, subplots_wrapped

#: the two events the probability figure shows: steady contact and the whirl that matters
FIGURE_EVENTS: tuple[str, ...] = HEADLINE_EVENTS

#: the per-realization quantities of the distribution figure (labels and scales: the vocabulary)
DISTRIBUTION_QUANTITIES: tuple[str, ...] = ("r_max", "v_max", "contact_time_fraction", "mean_whirl_speed",
                                            "peak_contact_force_after_burn_in", "impact_count_after_burn_in")

#: the axis range of the Sobol bars: an estimate outside it (SALib's ST = 2.1 on a small design)
#: is drawn to the edge and flagged, so that one wild value does not squeeze the others
SOBOL_RANGE: tuple[float, float] = (-0.1, 1.1)

#: the legend entry of a Sobol estimate outside [0, 1]
OUTSIDE_UNIT = "outside [0, 1]: not resolved at this N"

#: at most this many lines (scenarios, parameters) in one panel of the convergence figure
MAX_LINES = 8

_STRIP_POINTS = 1500  # at most this many points per scenario drawn over the boxes
#: Half the spread of a strip's dots across its row (seaborn's stripplot with ``jitter=0.22``).
STRIP_JITTER = 0.22
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def _ordered(values: Sequence, preferred: Sequence | None = None) -> list:
    """Unique values in ``preferred`` order first, then in order of appearance."""
    seen: list = []
    for value in list(preferred or []) + list(values):
        if value in seen or (isinstance(value, float) and math.isnan(value)):
            continue
        if preferred is not None and value not in set(values):
            continue
        seen.append(value)
    return seen


def _scenario_labels(results: pd.DataFrame) -> pd.Series:
    """The scenario of each row; rows without one (a sensitivity design) are named by their kind."""
    scenario = results["scenario"].astype("object")
    if "kind" in results:
        scenario = scenario.where(scenario.notna(), results["kind"].astype("object"))
    return scenario.fillna("(none)").astype(str)


#: The longest scenario label an axis shows, in characters: a longer one is cut in the middle
#: (the tables next to the figure give the full name), so that it cannot squeeze the plot away.
MAX_LABEL_CHARS = 40


def shorten(text: str, limit: int = MAX_LABEL_CHARS) -> str:
    """``text`` cut in the middle with an ellipsis when it is longer than ``limit`` characters."""
    if len(text) <= limit:
        return text
    head = (limit - 1) // 2
    return text[:head] + "\u2026" + text[len(text) - (limit - 1 - head):]


def _names(scenarios: Sequence, labels: Mapping[str, str] | None) -> list[str]:
    """The labels of ``scenarios`` (the names where ``labels`` has none), at most
    :data:`MAX_LABEL_CHARS` long; the names themselves when two labels would coincide."""
    labels = dict(labels or {})
    for candidates in ([str(labels.get(str(s), s)) for s in scenarios], [str(s) for s in scenarios]):
        names = [shorten(name) for name in candidates]
        if len(set(names)) == len(names):
            return names
    return [str(s) for s in scenarios]


def _event_label(event: str) -> str:
    return EVENTS[event].short if event in EVENTS else str(event)


def _quantity_label(name: str) -> str:
    try:
        return quantity(str(name)).label
    except KeyError:
        return str(name)


# ------------------------------------------------------------------------------------------
def probability_intervals(probabilities: pd.DataFrame, events: Sequence[str] = FIGURE_EVENTS,
                          scenarios: Sequence[str] | None = None,
                          labels: Mapping[str, str] | None = None) -> Figure:
    """Estimate and 95 % Wilson interval of each event in ``events``, per scenario: one row per
    scenario (top to bottom in ``scenarios`` order), a dot and a horizontal bar per event, the
    estimate and its interval written in a column right of the axes.

    Parameters
    ----------
    probabilities : columns scenario, event, estimate, ci_low, ci_high (the analysis table).
    events : which events to draw, one above the other within each scenario's row.
    scenarios : order of the scenarios (default: order of appearance).
    labels : scenario -> short label on the axis (default: the names).
    """
    table = probabilities[probabilities["event"].isin(events)]
    order = _ordered(table["scenario"].tolist(), scenarios)
    names = _names(order, labels)
    events = [e for e in events if e in set(table["event"])]
    palette = sns.color_palette("colorblind", max(len(events), 1))
    row = 0.3 + 0.2 * max(len(events), 1)
    width = min(MAX_WIDTH, max(7.0, label_width(names) + 6.8))
    with figure_style("whitegrid"):
        fig, ax = plt.subplots(figsize=(width, max(2.8, 1.5 + row * len(order))), layout="constrained")
        offsets = np.linspace(-0.2, 0.2, len(events)) if len(events) > 1 else np.zeros(1)
        for colour, offset, event in zip(palette, offsets, events):
            rows = table[table["event"] == event].set_index("scenario").reindex(order)
            ys = np.arange(len(order)) + offset
            est = rows["estimate"].to_numpy(float)
            ci_low, ci_high = rows["ci_low"].to_numpy(float), rows["ci_high"].to_numpy(float)
            low = np.clip(est - ci_low, 0, None)
            high = np.clip(ci_high - est, 0, None)
            ax.errorbar(est, ys, xerr=[low, high], fmt="o", ms=7, capsize=4, lw=1.6, color=colour,
                        label=_event_label(event))
            for y, value, a, b in zip(ys, est, ci_low, ci_high):  # the numbers, as a column right of the axes
                if np.isfinite(value):
                    ax.annotate(format_probability(value, a, b), (1.0, y), xycoords=("axes fraction", "data"),
                                xytext=(6, 0), textcoords="offset points", va="center", fontsize=SMALL_PT,
                                color=colour, annotation_clip=False)
        ax.set_yticks(np.arange(len(order)), names)
        ax.set_ylim(len(order) - 0.5, -0.5)  # the first scenario on top
        ax.grid(axis="y", visible=False)
        for k in range(1, len(order)):
            ax.axhline(k - 0.5, color="0.85", lw=0.8)
        top = np.nanmax(table["ci_high"].to_numpy(float)) if len(table) else 1.0
        ax.set_xlim(-0.02, min(1.02, max(0.1, 1.15 * top + 0.02)) if np.isfinite(top) else 1.02)
        ax.set_xlabel("probability (dot: estimate, bar: 95 % Wilson interval)")
        if events:
            fig.legend(loc="outside upper center", ncols=len(events), frameon=False)
    return fig


def quantity_distributions(results: pd.DataFrame, collar_clearance: float,
                           scenarios: Sequence[str] | None = None,
                           labels: Mapping[str, str] | None = None) -> Figure:
    """Box plots (with the members as points) per scenario of r_max, v_max, contact time
    fraction, mean whirl speed, peak contact force after burn-in and impacts after burn-in, over
    the members that finished with status ``ok`` (a member without a value of a quantity, NaN,
    is left out of that panel only; a member that never touched the wall has a peak force of 0
    and stays).

    r_max is drawn in mm with the collar-wall clearance c_0 as a red line; the whirl-speed panel
    carries a second axis in rpm and a line at zero (left of it: backward whirl); the impacts are
    counts, on an integer axis. Six panels, in rows of three (two when the scenario labels are
    long); the scenario labels are written on the left column only.

    Parameters
    ----------
    results : one row per realization, columns scenario, status and the quantities (SI).
    collar_clearance : c_0, m.
    scenarios : order of the scenarios (default: order of appearance).
    labels : scenario -> short label on the axis (default: the names).
    """
    frame = results.copy()
    frame["scenario"] = _scenario_labels(frame)
    if "status" in frame:
        frame = frame[frame["status"].astype(str) == Status.OK.value]
    order = [str(s) for s in _ordered(frame["scenario"].tolist(), scenarios)] or ["(none)"]
    names = _names(order, labels)
    frame["scenario"] = frame["scenario"].map(dict(zip(order, names)))
    palette = dict(zip(names, sns.color_palette("colorblind", len(names))))
    # a bounded, reproducible subsample for the strip plot: the boxes use every member
    rng = np.random.default_rng(0)
    picked = [rng.choice(index, size=min(len(index), _STRIP_POINTS), replace=False)
              for index in frame.groupby("scenario", sort=False).indices.values()]
    strip = frame.iloc[np.sort(np.concatenate(picked))] if picked else frame

    margin = label_width(names, 0.4) + 0.3
    columns = 3 if margin + 3 * 2.8 <= MAX_WIDTH else 2
    panel_height = max(2.3, 1.3 + 0.32 * len(names))
    with figure_style("whitegrid"):
        fig, axes, (_, ncols) = subplots_wrapped(len(DISTRIBUTION_QUANTITIES), columns, (MAX_WIDTH - margin) / columns,
                                                 panel_height, extra_width=margin, extra_height=0.4)
        for k, (ax, column) in enumerate(zip(axes, DISTRIBUTION_QUANTITIES)):
            label, scale = QUANTITIES[column].axis_label(), QUANTITIES[column].scale
            values = pd.to_numeric(frame[column], errors="coerce") if column in frame else pd.Series(dtype=float)
            if not np.isfinite(values.to_numpy(float)).any():
                ax.text(0.5, 0.5, f"no finite values of {column}", ha="center", va="center",
                        transform=ax.transAxes, fontsize=SMALL_PT)
                ax.set_xlabel(label)
                ax.set_yticks([])
                continue
            data = pd.DataFrame({"scenario": frame["scenario"], "value": values * scale}).dropna()
            shown = pd.to_numeric(strip[column], errors="coerce") * scale
            points = pd.DataFrame({"scenario": strip["scenario"], "value": shown}).dropna()
            with warnings.catch_warnings():
                # seaborn 0.13 passes ``vert`` to Axes.bxp, deprecated in matplotlib 3.11
                warnings.simplefilter("ignore", matplotlib.MatplotlibDeprecationWarning)
                sns.boxplot(data=data, x="value", y="scenario", hue="scenario", order=names, hue_order=names,
                            palette=palette, legend=False, showfliers=False, width=0.6, ax=ax,
                            boxprops={"alpha": 0.55})
            # the strip seaborn's stripplot draws (a category k at y = k, jittered by +-0.22 of
            # its row, 2.2 pt dots), with the jitter from a seeded generator: stripplot draws it
            # from the global np.random, which made every report's figure differ from the last
            position = points["scenario"].map({name: k for k, name in enumerate(names)}).to_numpy(dtype=np.float64)
            jitter = np.random.default_rng(k).uniform(-STRIP_JITTER, STRIP_JITTER, len(points))
            ax.scatter(points["value"].to_numpy(dtype=np.float64), position + jitter, s=2.2 ** 2, color="black",
                       alpha=0.45, linewidths=0, zorder=3)
            ax.set_xlabel(label)
            ax.set_ylabel("")
            if k % ncols:  # the scenario labels once per row, on the left
                ax.tick_params(axis="y", labelleft=False)
            top = float(data["value"].max())
            if QUANTITIES[column].unit == "count":  # whole numbers: an integer axis from 0
                ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
                ax.set_xlim(-0.5, max(1.0, top) + 0.5)
            else:  # at most five ticks, in short numbers (a share of 0.0002 is not 0.00020000)
                ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(nbins=5))
                ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda value, _: f"{value:.3g}"))
                if float(data["value"].min()) == 0.0 == top:  # all zero (nobody touched): not -0.04 to 0.04
                    ax.set_xlim(-0.05, 1.0)
            if column == "r_max":
                c0 = collar_clearance * QUANTITIES["r_max"].scale
                ax.axvline(c0, color="red", lw=1.4, label=f"c\u2080 = {c0:.1f} mm (wall contact)")
                ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), borderaxespad=0.2, frameon=False)
            if column == "mean_whirl_speed":
                ax.axvline(0.0, color="grey", lw=1.0, ls="--")
                secondary = ax.secondary_xaxis("top", functions=(lambda w: w * RAD_S_TO_RPM,
                                                                 lambda n: n / RAD_S_TO_RPM))
                secondary.set_xlabel("rpm (< 0: backward whirl)")
    return fig


def split_sobol(sobol: pd.DataFrame | None) -> tuple[pd.DataFrame, list[str], list[tuple[str, str]]]:
    """Split a Sobol table into the rows that can be drawn, the quantities that did not vary over
    the design (status ``constant``), and the quantities whose indices are undefined for another
    reason (``(quantity, status)``, every S1 and ST missing)."""
    if sobol is None or len(sobol) == 0:
        return pd.DataFrame(columns=["quantity", "parameter", "S1", "S1_conf", "ST", "ST_conf"]), [], []
    constant: list[str] = []
    undefined: list[tuple[str, str]] = []
    keep = []
    for quantity_name, rows in sobol.groupby("quantity", sort=False):
        status = {str(s) for s in rows.get("status", pd.Series(["ok"])).dropna()}
        if "constant" in status:
            constant.append(str(quantity_name))
        elif rows[["S1", "ST"]].notna().to_numpy().sum() == 0:
            undefined.append((str(quantity_name), ", ".join(sorted(status)) or "no estimate"))
        else:
            keep.append(rows)
    drawable = pd.concat(keep, ignore_index=True) if keep else sobol.iloc[0:0]
    return drawable, constant, undefined


def _sobol_bars(ax, ys: np.ndarray, values: np.ndarray, errors: np.ndarray, colour, height: float,
                bounds: tuple[float, float]) -> bool:
    """Horizontal bars of one index with its confidence half-widths; an estimate outside [0, 1]
    (:func:`pipeline.analysis.sobol.outside_unit_interval`: beyond sampling noise around 0 or 1)
    hatched, one beyond ``bounds`` drawn to the edge with a marker there and its value written.
    Returns whether any estimate was outside [0, 1]."""
    lo, hi = bounds
    finite = np.isfinite(values)
    outside = np.array([outside_unit_interval(v) for v in values], dtype=bool)
    shown = np.clip(np.where(finite, values, 0.0), lo, hi)
    bars = ax.barh(ys, shown, height=height, color=colour, edgecolor=colour, lw=0.8)
    for bar, flagged in zip(bars, outside):
        if flagged:
            bar.set_hatch("///")
            bar.set_facecolor((*matplotlib.colors.to_rgb(colour), 0.35))
            bar.set_edgecolor("black")
    ok = finite & np.isfinite(errors)
    if ok.any():
        ax.errorbar(values[ok], ys[ok], xerr=np.abs(errors[ok]), fmt="none", ecolor="black", elinewidth=1.0,
                    capsize=3)
    for y, value in zip(ys[finite], values[finite]):
        if lo <= value <= hi:
            continue
        edge, above = (hi, True) if value > hi else (lo, False)
        ax.plot([edge], [y], marker=">" if above else "<", ms=8, color="black", ls="none", clip_on=False, zorder=6)
        ax.annotate(f"{value:.2f}", (edge, y), xytext=(-8 if above else 8, 0), textcoords="offset points",
                    ha="right" if above else "left", va="center", fontsize=SMALL_PT, zorder=7,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85})
    return bool(outside.any())


def sobol_indices(sobol: pd.DataFrame, bounds: tuple[float, float] = SOBOL_RANGE) -> Figure:
    """First-order (S1) and total (ST) Sobol indices of E[Y | X] per parameter, one panel per
    quantity (at most two panels per row), as horizontal bars labelled with the parameters'
    names, the bootstrap confidence (``S1_conf``, ``ST_conf``) as error bars and the aleatory
    share E[Var(Y | X)] / Var(Y) in each panel's title.

    The axis spans ``bounds`` (about [-0.1, 1.1]); an estimate outside [0, 1] (SALib's on a small
    design) is hatched and has a legend entry saying it is not resolved at this N, and one beyond
    the axis is drawn to the edge with a marker there and its value written next to it.

    Quantities with status ``constant`` (or with no estimate at all) are left out: the report
    says so in words. Raises ValueError when no quantity is left to draw.
    """
    drawable, _, _ = split_sobol(sobol)
    if drawable.empty:
        raise ValueError("no Sobol indices to draw: every quantity is constant or undefined")
    quantities = _ordered(drawable["quantity"].tolist())
    parameters = _ordered(drawable["parameter"].tolist())
    names = [parameter(p).label for p in parameters]
    margin = label_width(names, 0.6) + 0.3
    colours = sns.color_palette("colorblind", 2)
    ys = np.arange(len(parameters), dtype=float)
    flagged = False
    with figure_style("whitegrid"):
        fig, axes, (_, ncols) = subplots_wrapped(len(quantities), 2, 4.4, 1.3 + 0.5 * len(parameters),
                                                 extra_width=margin, extra_height=0.5, sharey=True)
        for k, (ax, name) in enumerate(zip(axes, quantities)):
            part = drawable[drawable["quantity"] == name].set_index("parameter").reindex(parameters)
            for shift, (index, conf), colour in zip((-0.2, 0.2), (("S1", "S1_conf"), ("ST", "ST_conf")), colours):
                values = part[index].to_numpy(float)
                errors = part[conf].to_numpy(float) if conf in part else np.full_like(values, np.nan)
                flagged |= _sobol_bars(ax, ys + shift, values, errors, colour, 0.38, bounds)
            ax.axvline(0.0, color="black", lw=0.8)
            ax.axvline(1.0, color="grey", lw=0.8, ls="--")
            ax.set_xlim(*bounds)
            ax.set_yticks(ys, names)
            ax.set_ylim(len(parameters) - 0.5, -0.5)  # the first parameter on top
            ax.grid(axis="y", visible=False)  # lines between the parameters, not through their bars
            for y in ys[1:]:
                ax.axhline(y - 0.5, color="0.85", lw=0.8)
            if k % ncols:
                ax.tick_params(axis="y", labelleft=False)
            share = part["aleatory_share"].dropna() if "aleatory_share" in part else pd.Series(dtype=float)
            title = _quantity_label(name)
            if len(share):
                title += f"\naleatory share {float(share.iloc[0]):.2f}"
            ax.set_title(title)
            if k + ncols >= len(quantities):  # the bottom panel of its column
                ax.set_xlabel("Sobol index of E[Y | X]")
        handles = [Patch(color=colours[0], label="S1 (first order)"), Patch(color=colours[1], label="ST (total)"),
                   Line2D([], [], color="black", lw=1.0, marker="|", ms=8, label="confidence half-width")]
        if flagged:
            handles.append(Patch(facecolor="white", edgecolor="black", hatch="///", label=OUTSIDE_UNIT))
        fig.legend(handles=handles, loc="outside upper center", ncols=len(handles), frameon=False)
    return fig


# ------------------------------------------------------------------------------------------
def _target_lines(targets: pd.DataFrame | None, sobol: bool, **match: str) -> list[float]:
    """Distinct positive half-width targets of the Sobol estimates (``sobol``: the targets
    table's ``kind`` is 'sobol') or of the probabilities; ``match`` keeps the rows whose column
    (``event``, ``quantity``) has that value, where the table has the column."""
    if targets is None or len(targets) == 0 or "target" not in targets or "kind" not in targets:
        return []
    keep = (targets["kind"].astype(str) == "sobol") == sobol
    for column, value in match.items():
        if column in targets:
            keep &= targets[column].astype(str) == str(value)
    values = pd.to_numeric(targets.loc[keep, "target"], errors="coerce").dropna()
    return sorted({float(v) for v in values if v > 0})


def _reference_slope(ax, sizes: np.ndarray, widths: np.ndarray) -> None:
    """A dotted n^-1/2 line through the geometric middle of the data, for the eye."""
    if sizes.size < 2 or np.unique(sizes).size < 2:
        return
    grid = np.geomspace(sizes.min(), sizes.max(), 20)
    anchor_n = np.exp(np.mean(np.log(sizes)))
    anchor_w = np.exp(np.mean(np.log(widths)))
    ax.plot(grid, anchor_w * np.sqrt(anchor_n / grid), color="grey", ls=":", lw=1.2, label="$\\propto n^{-1/2}$")


def _plain_log_ticks(ax) -> None:
    """Log axes labelled 10, 20, 50 and 0.05, not 10^1 and 5x10^-2; minor ticks labelled at 2 and 5
    on an axis of at most a decade and a half (3 sits 0.18 decade above 2: on a short panel their
    labels overlapped). Call after the data are drawn: the limits decide."""
    plain = matplotlib.ticker.FuncFormatter(lambda value, _: f"{value:g}")

    def minor(value: float, _) -> str:
        if value <= 0:
            return ""
        mantissa = round(value / 10 ** math.floor(math.log10(value)), 6)
        return f"{value:g}" if mantissa in (2.0, 5.0) else ""

    for axis, limits in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        axis.set_major_formatter(plain)
        low, high = sorted(abs(v) for v in limits)
        # over more than about a decade and a half the decades are labels enough, and 2 and 5 of
        # wide numbers (10000, 20000, 50000) run into each other on a small panel
        few = low > 0 and math.log10(high / low) <= 1.6
        axis.set_minor_formatter(matplotlib.ticker.FuncFormatter(minor) if few else matplotlib.ticker.NullFormatter())
    ax.grid(which="minor", lw=0.4, alpha=0.6)


def _positive(frame: pd.DataFrame, column: str) -> pd.DataFrame:
    width = pd.to_numeric(frame[column], errors="coerce")
    size = pd.to_numeric(frame["sample_size"], errors="coerce")
    return frame[np.isfinite(width) & (width > 0) & (size > 0)]


def _line_panels(sub, panels: list[tuple[str, pd.DataFrame, list[float]]], series: list[str],
                 names: Mapping[str, str], key: str, y: str, xlabel: str, ylabel: str) -> None:
    """Small multiples on the subfigure ``sub``: one log-log panel per ``(title, rows, targets)``,
    one line per value of column ``key`` in ``series`` (the same colour and marker in every
    panel), the targets as red dashed lines and the n^-1/2 rate dotted; one legend at the right."""
    palette = dict(zip(series, sns.color_palette("colorblind", max(len(series), 1))))
    markers = {s: _MARKERS[i % len(_MARKERS)] for i, s in enumerate(series)}
    _, axes, (_, ncols) = subplots_wrapped(len(panels), 2, 1.0, 1.0, figure=sub, sharex=True, sharey=True)
    handles: dict[str, object] = {}
    for k, (ax, (title, rows, targets)) in enumerate(zip(axes, panels)):
        for value in series:
            line = rows[rows[key] == value].sort_values("sample_size")
            if line.empty:
                continue
            ax.plot(line["sample_size"].to_numpy(float), line[y].to_numpy(float), color=palette[value],
                    marker=markers[value], ms=5, lw=1.5, label=names.get(value, value))
        if len(rows):
            _reference_slope(ax, rows["sample_size"].to_numpy(float), rows[y].to_numpy(float))
        else:
            ax.text(0.5, 0.5, "no finite half-widths", ha="center", va="center", transform=ax.transAxes,
                    fontsize=SMALL_PT)
        for target in targets:
            ax.axhline(target, color="red", ls="--", lw=1.2, label=f"target half-width {target:g}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log_ticks(ax)
        ax.set_title(title)
        if k % ncols == 0:
            ax.set_ylabel(ylabel)
        if k + ncols >= len(panels):
            ax.set_xlabel(xlabel)
            ax.tick_params(axis="x", which="both", labelbottom=True)
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    if handles:
        sub.legend(list(handles.values()), list(handles), loc="outside right upper", frameon=False)


def convergence_half_widths(convergence_probability: pd.DataFrame, targets: pd.DataFrame | None = None,
                            convergence_sobol: pd.DataFrame | None = None,
                            labels: Mapping[str, str] | None = None, max_lines: int = MAX_LINES) -> Figure:
    """Half-width of the 95 % intervals against sample size, log-log, as small multiples.

    (a) probabilities: one panel per event, one line per scenario (named by ``labels``, default
    the names); more than ``max_lines`` scenarios are split over several rows of panels. The
    precision targets of ``targets`` (those not naming a Sobol index) are red dashed lines.
    (b) when ``convergence_sobol`` is given: one panel per quantity, the confidence ``ST_conf`` of
    the total index of each parameter as a line, with the Sobol targets of that quantity.
    A dotted n^-1/2 line shows the Monte Carlo rate.
    """
    probability = _positive(convergence_probability, "half_width").copy()
    probability["scenario"] = probability["scenario"].astype(str)
    probability["event"] = probability["event"].astype(str)
    events = _ordered(probability["event"].tolist(), [e for e in EVENTS if e in set(probability["event"])])
    scenarios = _ordered(probability["scenario"].tolist())
    scenario_names = dict(zip(scenarios, _names(scenarios, labels)))
    size = math.ceil(len(scenarios) / math.ceil(len(scenarios) / max(1, max_lines))) if scenarios else 1
    chunks = [scenarios[i:i + size] for i in range(0, len(scenarios), size)] or [[]]  # 12: 6 + 6, not 8 + 4
    sobol = None
    if convergence_sobol is not None and len(convergence_sobol) and "ST_conf" in convergence_sobol:
        sobol = convergence_sobol.copy()
        sobol["quantity"] = sobol["quantity"].astype(str)
        sobol["parameter"] = sobol["parameter"].astype(str)
    quantities = _ordered(sobol["quantity"].tolist()) if sobol is not None else []
    parameters = _ordered(sobol["parameter"].tolist()) if sobol is not None else []

    panel_height = 3.0
    blocks: list[int] = [math.ceil(max(len(events), 1) / 2)] * len(chunks)  # panel rows per block
    if sobol is not None:
        blocks.append(math.ceil(len(quantities) / 2))
    several = sobol is not None or len(events) > 1
    width = MAX_WIDTH if several else 8.0
    with figure_style("whitegrid"):
        fig = plt.figure(figsize=(width, sum(blocks) * panel_height + 0.5 * len(blocks)), layout="constrained")
        subs = fig.subfigures(len(blocks), 1, height_ratios=[b * panel_height + 0.5 for b in blocks], squeeze=False)
        subs = list(subs.ravel())
        for c, chunk in enumerate(chunks):
            rows = probability[probability["scenario"].isin(chunk)]
            part = f", scenarios {c * size + 1}-{c * size + len(chunk)} of {len(scenarios)}" \
                if len(chunks) > 1 else ""
            panels = [(_event_label(e) + part, rows[rows["event"] == e], _target_lines(targets, False, event=e))
                      for e in events] or [("probabilities", rows, _target_lines(targets, False))]
            _line_panels(subs[c], panels, chunk, scenario_names, "scenario", "half_width",
                         "sample size n (realizations per scenario)", "95 % half-width")
            if c == 0:
                subs[c].suptitle("(a) probabilities: half-width of the 95 % Wilson interval")
        if sobol is not None:
            rows = _positive(sobol, "ST_conf")
            panels = [(f"ST of {_quantity_label(q)}", rows[rows["quantity"] == q],
                       _target_lines(targets, True, quantity=q)) for q in quantities]
            _line_panels(subs[-1], panels, parameters, {p: parameter(p).label for p in parameters}, "parameter",
                         "ST_conf", "base sample size N", "ST confidence half-width")
            subs[-1].suptitle("(b) total Sobol indices: confidence half-width, one panel per quantity")
    return fig
