"""Figures of a Monte Carlo study: one function per figure, DataFrame in, matplotlib Figure out.

The tables stay in SI (m, m/s, rad/s); millimetres and rpm appear only on the axes. Each function
returns an open Figure; whoever embeds it closes it (``pipeline.report.html`` does, right after
saving it as PNG). Seaborn styles are applied in local contexts only, so nothing here changes
matplotlib's global rcParams for the other figures (``figures.trajectory_panels``).
"""

from __future__ import annotations

import math
import warnings
from typing import Sequence

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from ..vocabulary import EVENTS, HEADLINE_EVENTS, QUANTITIES, RAD_S_TO_RPM, Status

#: the two events the probability figure shows: steady contact and the whirl that matters
FIGURE_EVENTS: tuple[str, ...] = HEADLINE_EVENTS

#: the per-realization quantities of the distribution figure (labels and scales: the vocabulary)
DISTRIBUTION_QUANTITIES: tuple[str, ...] = ("r_max", "v_max", "contact_time_fraction", "mean_whirl_speed")

_STRIP_POINTS = 1500  # at most this many points per scenario drawn over the boxes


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


# ------------------------------------------------------------------------------------------
def probability_intervals(probabilities: pd.DataFrame, events: Sequence[str] = FIGURE_EVENTS,
                          scenarios: Sequence[str] | None = None) -> Figure:
    """Estimate and 95 % Wilson interval of each event in ``events``, per scenario.

    Parameters
    ----------
    probabilities : columns scenario, event, estimate, ci_low, ci_high (the analysis table).
    events : which events to draw, side by side within each scenario.
    scenarios : order of the scenarios on the axis (default: order of appearance).
    """
    table = probabilities[probabilities["event"].isin(events)]
    order = _ordered(table["scenario"].tolist(), scenarios)
    events = [e for e in events if e in set(table["event"])]
    palette = sns.color_palette("colorblind", max(len(events), 1))
    width = max(6.0, 1.3 * len(order) + 3.0)
    with sns.axes_style("whitegrid"):
        fig, ax = plt.subplots(figsize=(width, 4.2), layout="constrained")
        offsets = np.linspace(-0.18, 0.18, len(events)) if len(events) > 1 else np.zeros(1)
        for colour, offset, event in zip(palette, offsets, events):
            rows = table[table["event"] == event].set_index("scenario").reindex(order)
            xs = np.arange(len(order)) + offset
            est = rows["estimate"].to_numpy(float)
            low = np.clip(est - rows["ci_low"].to_numpy(float), 0, None)
            high = np.clip(rows["ci_high"].to_numpy(float) - est, 0, None)
            ax.errorbar(xs, est, yerr=[low, high], fmt="o", ms=7, capsize=5, lw=1.6, color=colour,
                        label=EVENTS[event].short if event in EVENTS else event)
            for x, value in zip(xs, est):
                if np.isfinite(value):
                    ax.annotate(f"{value:.2g}", (x, value), xytext=(7, 0), textcoords="offset points",
                                va="center", fontsize=8, color=colour)
        ax.set_xticks(np.arange(len(order)), [str(s) for s in order])
        ax.set_xlim(-0.6, len(order) - 0.4)
        top = np.nanmax(table["ci_high"].to_numpy(float)) if len(table) else 1.0
        ax.set_ylim(-0.02, min(1.02, max(0.1, 1.15 * top + 0.02)) if np.isfinite(top) else 1.02)
        ax.set_xlabel("scenario")
        ax.set_ylabel("probability (95 % Wilson interval)")
        ax.legend(loc="upper left", fontsize=9, frameon=True)
    return fig


def quantity_distributions(results: pd.DataFrame, collar_clearance: float,
                           scenarios: Sequence[str] | None = None) -> Figure:
    """Box plots (with the members as points) of r_max, v_max, contact time fraction and mean
    whirl speed per scenario, over the members that finished with status ``ok``.

    r_max is drawn in mm with the collar-wall clearance c_0 as a red line; the whirl-speed panel
    carries a second axis in rpm and a line at zero (left of it: backward whirl).

    Parameters
    ----------
    results : one row per realization, columns scenario, status and the quantities (SI).
    collar_clearance : c_0, m.
    scenarios : order of the scenarios (default: order of appearance).
    """
    frame = results.copy()
    frame["scenario"] = _scenario_labels(frame)
    if "status" in frame:
        frame = frame[frame["status"].astype(str) == Status.OK.value]
    order = [str(s) for s in _ordered(frame["scenario"].tolist(), scenarios)] or ["(none)"]
    palette = dict(zip(order, sns.color_palette("colorblind", len(order))))
    # a bounded, reproducible subsample for the strip plot: the boxes use every member
    rng = np.random.default_rng(0)
    picked = [rng.choice(index, size=min(len(index), _STRIP_POINTS), replace=False)
              for index in frame.groupby("scenario", sort=False).indices.values()]
    strip = frame.iloc[np.sort(np.concatenate(picked))] if picked else frame

    height = max(5.0, 0.9 * len(order) * 2 + 2.0)
    with sns.axes_style("whitegrid"):
        fig, axes = plt.subplots(2, 2, figsize=(12, height), layout="constrained")
        for ax, column in zip(axes.ravel(), DISTRIBUTION_QUANTITIES):
            label, scale = QUANTITIES[column].axis_label(), QUANTITIES[column].scale
            if column not in frame or frame[column].notna().sum() == 0:
                ax.text(0.5, 0.5, f"no finite values of {column}", ha="center", va="center",
                        transform=ax.transAxes)
                ax.set_xlabel(label)
                continue
            data = pd.DataFrame({"scenario": frame["scenario"], "value": frame[column].astype(float) * scale})
            points = pd.DataFrame({"scenario": strip["scenario"], "value": strip[column].astype(float) * scale})
            with warnings.catch_warnings():
                # seaborn 0.13 passes ``vert`` to Axes.bxp, deprecated in matplotlib 3.11
                warnings.simplefilter("ignore", matplotlib.MatplotlibDeprecationWarning)
                sns.boxplot(data=data, x="value", y="scenario", hue="scenario", order=order, hue_order=order,
                            palette=palette, legend=False, showfliers=False, width=0.6, ax=ax,
                            boxprops={"alpha": 0.55})
            sns.stripplot(data=points, x="value", y="scenario", order=order, color="black", size=2.2,
                          alpha=0.45, jitter=0.22, ax=ax)
            ax.set_xlabel(label)
            ax.set_ylabel("")
            if column == "r_max":
                c0 = collar_clearance * QUANTITIES["r_max"].scale
                ax.axvline(c0, color="red", lw=1.4, label=f"c$_0$ = {c0:.1f} mm (wall contact)")
                ax.legend(loc="lower right", fontsize=8)
            if column == "mean_whirl_speed":
                ax.axvline(0.0, color="grey", lw=1.0, ls="--")
                secondary = ax.secondary_xaxis("top", functions=(lambda w: w * RAD_S_TO_RPM,
                                                                 lambda n: n / RAD_S_TO_RPM))
                secondary.set_xlabel("mean whirl speed (rpm); < 0: backward whirl")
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
    for quantity, rows in sobol.groupby("quantity", sort=False):
        status = {str(s) for s in rows.get("status", pd.Series(["ok"])).dropna()}
        if "constant" in status:
            constant.append(str(quantity))
        elif rows[["S1", "ST"]].notna().to_numpy().sum() == 0:
            undefined.append((str(quantity), ", ".join(sorted(status)) or "no estimate"))
        else:
            keep.append(rows)
    drawable = pd.concat(keep, ignore_index=True) if keep else sobol.iloc[0:0]
    return drawable, constant, undefined


def sobol_indices(sobol: pd.DataFrame) -> Figure:
    """First-order (S1) and total (ST) Sobol indices of E[Y | X] per parameter, one panel per
    quantity, with the bootstrap confidence (``S1_conf``, ``ST_conf``) as error bars and the
    aleatory share E[Var(Y | X)] / Var(Y) in each panel's title.

    Quantities with status ``constant`` (or with no estimate at all) are left out: the report
    says so in words. Raises ValueError when no quantity is left to draw.
    """
    drawable, _, _ = split_sobol(sobol)
    if drawable.empty:
        raise ValueError("no Sobol indices to draw: every quantity is constant or undefined")
    quantities = _ordered(drawable["quantity"].tolist())
    parameters = _ordered(drawable["parameter"].tolist())
    ncols = min(3, len(quantities))
    nrows = math.ceil(len(quantities) / ncols)
    width_per = max(4.0, 0.7 * len(parameters) + 1.5)
    colours = sns.color_palette("colorblind", 2)
    with sns.axes_style("whitegrid"):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width_per * ncols, 3.8 * nrows),
                                 layout="constrained", squeeze=False, sharey=True)
        for ax, quantity in zip(axes.ravel(), quantities):
            rows = drawable[drawable["quantity"] == quantity].set_index("parameter").reindex(parameters)
            xs = np.arange(len(parameters))
            for shift, (index, conf), colour in zip((-0.2, 0.2), (("S1", "S1_conf"), ("ST", "ST_conf")), colours):
                values = rows[index].to_numpy(float)
                errors = rows[conf].to_numpy(float) if conf in rows else np.zeros_like(values)
                ax.bar(xs + shift, np.nan_to_num(values), width=0.38, color=colour, label=index,
                       yerr=np.nan_to_num(errors), capsize=3, error_kw={"lw": 1.0})
            ax.axhline(0.0, color="black", lw=0.8)
            ax.set_xticks(xs, [str(p) for p in parameters], rotation=30, ha="right", fontsize=8)
            share = rows["aleatory_share"].dropna() if "aleatory_share" in rows else pd.Series(dtype=float)
            title = str(quantity)
            if len(share):
                title += f"\naleatory share {float(share.iloc[0]):.2f}"
            ax.set_title(title, fontsize=10)
            ax.legend(loc="upper right", fontsize=8)
        for ax in axes.ravel()[len(quantities):]:
            ax.set_visible(False)
        for ax in axes[:, 0]:
            ax.set_ylabel("Sobol index of E[Y | X]")
    return fig


def _target_lines(targets: pd.DataFrame | None, sobol: bool) -> list[float]:
    """Distinct positive half-width targets of the Sobol estimates (``sobol``: the targets
    table's ``kind`` is 'sobol') or of the probabilities."""
    if targets is None or len(targets) == 0 or "target" not in targets or "kind" not in targets:
        return []
    is_sobol = targets["kind"].astype(str) == "sobol"
    values = pd.to_numeric(targets.loc[is_sobol == sobol, "target"], errors="coerce").dropna()
    return sorted({float(v) for v in values if v > 0})


def _reference_slope(ax, sizes: np.ndarray, widths: np.ndarray) -> None:
    """A dotted n^-1/2 line through the geometric middle of the data, for the eye."""
    if sizes.size < 2:
        return
    grid = np.geomspace(sizes.min(), sizes.max(), 20)
    anchor_n = np.exp(np.mean(np.log(sizes)))
    anchor_w = np.exp(np.mean(np.log(widths)))
    ax.plot(grid, anchor_w * np.sqrt(anchor_n / grid), color="grey", ls=":", lw=1.2, label="$\\propto n^{-1/2}$")


def _plain_log_ticks(ax) -> None:
    """Log axes labelled 10, 20, 50 and 0.05, not 10^1 and 5x10^-2; minor ticks labelled at 2, 3, 5."""
    plain = matplotlib.ticker.FuncFormatter(lambda value, _: f"{value:g}")

    def minor(value: float, _) -> str:
        if value <= 0:
            return ""
        mantissa = round(value / 10 ** math.floor(math.log10(value)), 6)
        return f"{value:g}" if mantissa in (2.0, 3.0, 5.0) else ""

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(plain)
        axis.set_minor_formatter(matplotlib.ticker.FuncFormatter(minor))
    ax.grid(which="minor", lw=0.4, alpha=0.6)


def _legend_outside(ax) -> None:
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)


def convergence_half_widths(convergence_probability: pd.DataFrame, targets: pd.DataFrame | None = None,
                            convergence_sobol: pd.DataFrame | None = None) -> Figure:
    """Half-width of the 95 % intervals against sample size, log-log.

    (a) probabilities: one line per event (colour) and scenario (marker and dash), the precision
    targets of ``targets`` (those not naming a Sobol index) as red dashed lines; (b) when
    ``convergence_sobol`` is given, the confidence ``ST_conf`` of the total indices per parameter
    (colour) and quantity (marker), with the targets whose estimate names S1, ST or Sobol.
    A dotted n^-1/2 line shows the Monte Carlo rate.
    """
    has_sobol = convergence_sobol is not None and len(convergence_sobol) > 0
    with sns.axes_style("whitegrid"):
        fig, axes = plt.subplots(1, 2 if has_sobol else 1, figsize=(15 if has_sobol else 9, 4.8),
                                 layout="constrained", squeeze=False)
        ax = axes[0, 0]
        data = convergence_probability.copy()
        data = data[np.isfinite(data["half_width"].astype(float)) & (data["half_width"].astype(float) > 0)
                    & (data["sample_size"].astype(float) > 0)]
        data["event"] = data["event"].map(lambda e: EVENTS[e].short if e in EVENTS else e)
        data["scenario"] = data["scenario"].astype(str)
        if len(data):
            sns.lineplot(data=data, x="sample_size", y="half_width", hue="event", style="scenario",
                         markers=True, dashes=True, ax=ax, palette="colorblind", estimator=None,
                         sort=True, units=None)
            _reference_slope(ax, data["sample_size"].to_numpy(float), data["half_width"].to_numpy(float))
        for value in _target_lines(targets, sobol=False):
            ax.axhline(value, color="red", ls="--", lw=1.2, label=f"target half-width {value:g}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("sample size n (realizations per scenario)")
        ax.set_ylabel("half-width of the 95 % Wilson interval")
        ax.set_title("(a) probabilities")
        _plain_log_ticks(ax)
        _legend_outside(ax)
        if has_sobol:
            ax = axes[0, 1]
            data = convergence_sobol.copy()
            data = data[np.isfinite(data["ST_conf"].astype(float)) & (data["ST_conf"].astype(float) > 0)
                        & (data["sample_size"].astype(float) > 0)]
            if len(data):
                data["parameter"] = data["parameter"].astype(str)
                data["quantity"] = data["quantity"].astype(str)
                sns.lineplot(data=data, x="sample_size", y="ST_conf", hue="parameter", style="quantity",
                             markers=True, dashes=True, ax=ax, palette="colorblind", estimator=None, sort=True)
                _reference_slope(ax, data["sample_size"].to_numpy(float), data["ST_conf"].to_numpy(float))
                for value in _target_lines(targets, sobol=True):
                    ax.axhline(value, color="red", ls="--", lw=1.2, label=f"target {value:g}")
                ax.set_xscale("log")
                ax.set_yscale("log")
                _plain_log_ticks(ax)
                _legend_outside(ax)
            else:
                ax.text(0.5, 0.5, "no finite confidence widths", ha="center", va="center", transform=ax.transAxes)
            ax.set_xlabel("base sample size N")
            ax.set_ylabel("ST confidence (half-width)")
            ax.set_title("(b) total Sobol indices")
    return fig
