"""Figures of the paper-reproduction study: one function per figure, DataFrame in, Figure out.

The tables stay in SI (m, N, s) with rpm and Hz where the parameter's key names them
(``operation.rpm``, ``excitation.collision_frequency``); millimetres, rpm and kN appear only on the
axes, with the words and scales of :mod:`pipeline.reference.vocabulary`. Each function returns an open
Figure; whoever embeds it closes it (:func:`pipeline.report.cells.embed_figure` does, right after
saving it). Every figure is drawn inside :func:`.style.figure_style` (a local context: the global
rcParams stay as they are; fonts >= 9 pt) and is at most :data:`.style.MAX_WIDTH` wide; panels
that would not fit side by side wrap into rows.

The inputs (contract of the reproduction tables):

- the scenario view (:func:`pipeline.analysis.summary.scenario_view`): one row per scenario,
  ``scenario, group, role, medium, law, parameter, value, parameter2, value2, dt, ..., n,
  n_failed``, ``p_E, p_E_low, p_E_high`` for the events E and the quantiles ``x_max_q05 ...
  r_max_q95`` (m); a figure selects its rows by role (:class:`pipeline.reference.paper.Role`);
- ``crossings``: ``role, group, medium, law, parameter, estimate, low, high, status, paper_value``;
- ``envelope``: ``weight_on_bit, rpm_estimate, rpm_conservative, rpm_optimistic, target, note``;
- ``audit``: ``case, law, medium, dt, quantity, value, change, converged``;
- ``first_contact``: ``scenario, t, probability, ci_low, ci_high``.

Functions: :func:`sweep_panels` (Figs. 10-11), :func:`study_bars` (Figs. 4-9),
:func:`regime_heatmaps`, :func:`envelope_curve`, :func:`timestep_audit`, :func:`horizon`. The
module is long because each of these six figures lays out its own panels, legends and marks
(the crossings, the operating point, the envelope); split, they would share most helpers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..reference.paper import OPERATING_POINT, Role
from ..reference.vocabulary import EVENTS as EVENT_WORDS
from ..reference.vocabulary import HEADLINE_EVENTS, KN, MM, column_display, law_label, parameter
from .study_figures import _ordered
from .style import MAX_WIDTH, SMALL_PT, figure_style, label_width, log_ticks, subplots_wrapped, wrap_columns

LAWS: tuple[str, ...] = ("bending", "paper")
MEDIA: tuple[str, ...] = ("air", "mud")

_MEDIUM_COLOURS = dict(zip(MEDIA, sns.color_palette("colorblind", 2)))
_LAW_COLOURS = dict(zip(LAWS, (sns.color_palette("colorblind", 4)[2], sns.color_palette("colorblind", 4)[3])))

#: the side of a regime-map cell, inches: room for its value ("0.85") at 9 pt
REGIME_CELL = 0.55


def _short(event: str) -> str:
    return EVENT_WORDS[event].short if event in EVENT_WORDS else event


def _laws(frame: pd.DataFrame) -> list[str]:
    """The laws present, bending and paper first."""
    return [str(v) for v in _ordered([str(v) for v in frame["law"].dropna()], LAWS)]


def _media(frame: pd.DataFrame) -> list[str]:
    """The media present, air and mud first."""
    return [str(v) for v in _ordered([str(v) for v in frame["medium"].dropna()], MEDIA)]


def _medium_colour(medium: str, index: int = 0):
    return _MEDIUM_COLOURS.get(medium, sns.color_palette("colorblind", 8)[(index + 4) % 8])


def rows_of_role(view: pd.DataFrame | None, role: Role) -> pd.DataFrame | None:
    """The scenario view's rows that play ``role`` in the paper's claims; None when there are none."""
    if view is None or "role" not in view:
        return None
    rows = view[view["role"].astype(str) == str(role)]
    return rows if len(rows) else None


def _role_rows(view: pd.DataFrame, role: Role) -> pd.DataFrame:
    """:func:`rows_of_role` for a figure, which cannot be drawn without them: a copy whose law and
    medium are plain strings."""
    rows = rows_of_role(view, role)
    if rows is None:
        raise ValueError(f"no rows of role {str(role)!r} in the scenario view")
    rows = rows.copy()
    rows["law"] = rows["law"].astype(str)
    rows["medium"] = rows["medium"].astype(str)
    return rows


def _column(frame: pd.DataFrame, name: str) -> np.ndarray:
    if name not in frame:
        return np.full(len(frame), np.nan)
    return pd.to_numeric(frame[name], errors="coerce").to_numpy(float)


def _yerr(estimate: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return np.vstack([np.clip(np.nan_to_num(estimate - low), 0, None),
                      np.clip(np.nan_to_num(high - estimate), 0, None)])


# ------------------------------------------------------------------------------------------
def _crossings_of(crossings: pd.DataFrame | None, role: Role) -> pd.DataFrame | None:
    """The crossings of a sweep, by its role."""
    if crossings is None or len(crossings) == 0 or "role" not in crossings:
        return None
    rows = crossings[crossings["role"].astype(str) == str(role)]
    return rows if len(rows) else None


def sweep_panels(view: pd.DataFrame, role: Role, crossings: pd.DataFrame | None,
                 collar_clearance: float) -> Figure:
    """The paper's Figs. 10/11 for a sweep (role ``rpm_critical``, ``length_critical``) of the
    scenario view, one column per
    restoring law: (top) median and 5-95 % band of max|x|, (middle) of max|y|, in mm, air and mud
    in two colours, with the collar-wall clearance c_0 as a red line; (bottom) P(contact after
    burn-in) with its Wilson band, the 0.5 level, the crossing of 0.5 from ``crossings`` (a dot at
    0.5 with its interval) and the paper's critical value (a dotted vertical line). The legend of
    the bands, medians and c_0 (the same for both laws) sits once above the panels.
    """
    rows = _role_rows(view, role)
    laws = _laws(rows)
    media = _media(rows)
    key = parameter(str(rows["parameter"].dropna().iloc[0]) if rows["parameter"].notna().any() else None)
    scale = key.scale
    c0 = collar_clearance * MM
    cross = _crossings_of(crossings, role)
    panels = (("x_max", "max |x| (mm)"), ("y_max", "max |y| (mm)"))
    with figure_style("whitegrid"):
        fig, axes = plt.subplots(3, len(laws), figsize=(min(MAX_WIDTH, 5.2 * len(laws) + 0.6), 10.5),
                                 layout="constrained", squeeze=False, sharex=True,
                                 gridspec_kw={"height_ratios": (1.0, 1.0, 0.9)})
        for j, law in enumerate(laws):
            for i, (quantity, label) in enumerate(panels):
                ax = axes[i, j]
                for k, medium in enumerate(media):
                    part = rows[(rows["law"] == law) & (rows["medium"] == medium)].sort_values("value")
                    if part.empty:
                        continue
                    xs = _column(part, "value") * scale
                    colour = _medium_colour(medium, k)
                    ax.fill_between(xs, _column(part, f"{quantity}_q05") * MM, _column(part, f"{quantity}_q95") * MM,
                                    color=colour, alpha=0.22, lw=0, label=f"{medium}: 5-95 %")
                    ax.plot(xs, _column(part, f"{quantity}_q50") * MM, color=colour, marker="o", ms=3, lw=1.5,
                            label=f"{medium}: median")
                ax.axhline(c0, color="red", lw=1.3, label=f"c\u2080 = {c0:.1f} mm")
                ax.set_ylabel(label)
                ax.set_ylim(bottom=0)
                ax.set_title(f"{law_label(law)}: {label.split(' (')[0]}")
            ax = axes[2, j]
            for k, medium in enumerate(media):
                part = rows[(rows["law"] == law) & (rows["medium"] == medium)].sort_values("value")
                if part.empty:
                    continue
                colour = _medium_colour(medium, k)
                xs = _column(part, "value") * scale
                ax.fill_between(xs, _column(part, "p_contact_after_burn_in_low"),
                                _column(part, "p_contact_after_burn_in_high"), color=colour, alpha=0.22, lw=0)
                ax.plot(xs, _column(part, "p_contact_after_burn_in"), color=colour, marker="o", ms=3, lw=1.5,
                        label=f"{medium}")
                if cross is not None:
                    mine = cross[(cross["law"].astype(str) == law) & (cross["medium"].astype(str) == medium)]
                    for _, c in mine.iterrows():
                        est, low, high = (pd.to_numeric(pd.Series([c.get(n)]), errors="coerce").iloc[0]
                                          for n in ("estimate", "low", "high"))
                        if np.isfinite(est):
                            lo = est - low if np.isfinite(low) else 0.0
                            hi = high - est if np.isfinite(high) else 0.0
                            ax.errorbar([est * scale], [0.5], xerr=[[max(lo, 0) * scale], [max(hi, 0) * scale]],
                                        fmt="D", ms=6, color=colour, capsize=4, lw=1.6, zorder=5,
                                        label=f"{medium}: crossing {est * scale:.3g}")
                        elif np.isfinite(low) != np.isfinite(high):  # 'never' (above the range) or 'always'
                            bound, above = (low, True) if np.isfinite(low) else (high, False)
                            ax.plot([bound * scale], [0.5], marker=">" if above else "<", ms=9, color=colour,
                                    ls="none", zorder=5,
                                    label=f"{medium}: crossing {'>' if above else '<'} {bound * scale:.3g}")
                        paper = pd.to_numeric(pd.Series([c.get("paper_value")]), errors="coerce").iloc[0]
                        if np.isfinite(paper):
                            ax.axvline(paper * scale, color=colour, ls=":", lw=1.6,
                                       label=f"paper ({medium}): {paper * scale:.3g}")
            ax.axhline(0.5, color="grey", ls="--", lw=1.0)
            ax.set_ylim(-0.03, 1.03)
            ax.set_ylabel(_short("contact_after_burn_in"))
            ax.set_xlabel(key.axis_label())
            ax.legend(loc="best")
        # the bands, medians and c_0 are the same for every law: one legend above the panels
        handles, names = axes[0, 0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, names, loc="outside upper center", ncols=min(len(handles), 5), frameon=False)
        for j in range(len(laws)):  # the same y range for the two laws, so they compare by eye
            for i in range(2):
                top = max(axes[i, jj].get_ylim()[1] for jj in range(len(laws)))
                axes[i, j].set_ylim(0, top)
    return fig


def _series(rows: pd.DataFrame) -> list[tuple[str, str]]:
    laws, media = _laws(rows), _media(rows)
    return [(law, medium) for law in laws for medium in media
            if ((rows["law"] == law) & (rows["medium"] == medium)).any()]


def study_bars(view: pd.DataFrame, role: Role, collar_clearance: float) -> Figure:
    """The discrete studies of the scenario view (roles ``collision_frequency`` to
    ``collar_length``: the paper's Figs. 4-9): per parameter value, bars of P(contact after burn-in) and of P(backward
    whirl in contact) with their Wilson intervals, and the median r_max with 5-95 % whiskers
    against c_0; one bar per law and medium (both media where the study has them), one legend
    above the panels. The three panels sit in a row when their bars fit the figure width, else
    the two probability panels above and r_max across the width below."""
    rows = _role_rows(view, role)
    key = parameter(str(rows["parameter"].dropna().iloc[0]) if rows["parameter"].notna().any() else None)
    values = sorted({float(v) for v in pd.to_numeric(rows["value"], errors="coerce").dropna()})
    series = _series(rows)
    several_media = len(_media(rows)) > 1
    colours = {s: _LAW_COLOURS.get(s[0], "grey") for s in series}
    # the second medium (mud) hatched and lighter, hollow markers: same colour per law everywhere
    second = {s: several_media and s[1] != _media(rows)[0] for s in series}
    width = 0.8 / max(len(series), 1)
    offsets = (np.arange(len(series)) - (len(series) - 1) / 2) * width
    xs = np.arange(len(values))
    labels = [key.format(v) for v in values]
    panels = (("contact_after_burn_in", _short("contact_after_burn_in")),
              ("backward_whirl_in_contact", _short("backward_whirl_in_contact")))
    # each panel needs about 0.22 in per bar: three in a row when they fit, else the two
    # probability panels above and r_max across the width below
    panel_width = max(3.3, 0.22 * len(series) * len(values) + 0.9)
    one_row = 3 * panel_width <= MAX_WIDTH
    with figure_style("whitegrid"):
        mosaic = [["a", "b", "c"]] if one_row else [["a", "b"], ["c", "c"]]
        fig, named = plt.subplot_mosaic(mosaic, figsize=(min(MAX_WIDTH, 3 * panel_width), 4.6) if one_row
                                        else (MAX_WIDTH, 8.2), layout="constrained")
        axes = [named["a"], named["b"], named["c"]]
        for ax, (event, title) in zip(axes[:2], panels):
            for offset, s in zip(offsets, series):
                part = rows[(rows["law"] == s[0]) & (rows["medium"] == s[1])].copy()
                part["_v"] = pd.to_numeric(part["value"], errors="coerce")
                part = part.drop_duplicates("_v").set_index("_v").reindex(values)
                est = _column(part, f"p_{event}")
                err = _yerr(est, _column(part, f"p_{event}_low"), _column(part, f"p_{event}_high"))
                ax.bar(xs + offset, np.nan_to_num(est), width=width * 0.92, color=colours[s],
                       alpha=0.45 if second[s] else 0.85, hatch="///" if second[s] else None,
                       edgecolor=colours[s], yerr=err, capsize=3, error_kw={"lw": 1.0}, label=f"{s[0]}, {s[1]}")
            ax.set_ylim(0, 1.05)
            ax.set_ylabel("probability (95 % Wilson interval)")
            ax.set_title(title)
        ax = axes[2]
        for offset, s in zip(offsets, series):
            part = rows[(rows["law"] == s[0]) & (rows["medium"] == s[1])].copy()
            part["_v"] = pd.to_numeric(part["value"], errors="coerce")
            part = part.drop_duplicates("_v").set_index("_v").reindex(values)
            median = _column(part, "r_max_q50") * MM
            err = _yerr(median, _column(part, "r_max_q05") * MM, _column(part, "r_max_q95") * MM)
            ax.errorbar(xs + offset, median, yerr=err, fmt="o", ms=6, capsize=4, lw=1.4, color=colours[s],
                        mfc="white" if second[s] else colours[s], mew=1.5, label=f"{s[0]}, {s[1]}")
        c0 = collar_clearance * MM
        ax.axhline(c0, color="red", lw=1.3, label=f"c\u2080 = {c0:.1f} mm")
        ax.set_ylim(bottom=0)
        ax.set_ylabel("r_max (mm): median, 5-95 %")
        ax.set_title("maximum displacement r_max")
        for ax in axes:
            ax.set_xticks(xs, labels)
            ax.set_xlim(-0.6, len(values) - 0.4)
            ax.set_xlabel(key.axis_label())
        # one legend for the three panels: a colour per law, the second medium hatched (hollow dots)
        handles, names = axes[0].get_legend_handles_labels()
        for handle, name in zip(*axes[2].get_legend_handles_labels()):
            if name not in names:
                handles.append(handle)
                names.append(name)
        if handles:
            fig.legend(handles, names, loc="outside upper center", ncols=min(len(handles), 5), frameon=False)
    return fig


def _index_position(levels: np.ndarray, value: float) -> float:
    """Where ``value`` falls on a heatmap axis whose cell k (centre k + 0.5) holds ``levels[k]``
    (ascending or descending); NaN outside the levels' range."""
    levels = np.asarray(levels, float)
    if levels.size == 0 or not np.isfinite(value):
        return float("nan")
    if levels.size == 1:
        return 0.5 if math.isclose(levels[0], value) else float("nan")
    ascending = levels[0] < levels[-1]
    grid = levels if ascending else levels[::-1]
    if value < grid[0] or value > grid[-1]:
        return float("nan")
    position = float(np.interp(value, grid, np.arange(grid.size)))
    if not ascending:
        position = levels.size - 1 - position
    return position + 0.5


def _clipped_position(levels: np.ndarray, value: float) -> float:
    """As :func:`_index_position`, but a value beyond the levels sits on the map's edge."""
    position = _index_position(levels, value)
    if np.isfinite(position) or not np.isfinite(value) or len(levels) == 0:
        return position
    return float(len(levels)) if value > np.max(levels) else 0.0


def _envelope_for(envelope: pd.DataFrame | None, law: str, medium: str, default_law: str | None) -> pd.DataFrame | None:
    """The envelope rows that belong on the map of (law, medium): those naming the law (and
    medium) when the table has such columns, else the whole table on the default law's map."""
    if envelope is None or len(envelope) == 0:
        return None
    env = envelope
    if "law" in env:
        env = env[env["law"].astype(str) == law]
    elif law != default_law:
        return None
    if "medium" in env:
        env = env[env["medium"].astype(str) == medium]
    return env.sort_values("weight_on_bit") if len(env) else None


def regime_heatmaps(view: pd.DataFrame, envelope: pd.DataFrame | None = None,
                    operating_point: tuple[float, float] = OPERATING_POINT,
                    events: tuple[str, ...] = HEADLINE_EVENTS) -> Figure:
    """The regime map: the probabilities of ``events`` (default the headline events,
    P(contact after burn-in) and P(backward whirl in contact)) over rpm x weight on bit (role
    ``regime_map``: value = rpm, value2 = WOB in N), one row per law (and medium), annotated seaborn heatmaps with one colour bar; the paper's
    operating point (45 rpm, 20 kN) as a white star, and the envelope's largest rpm per WOB
    (``envelope``) as a line on the contact panels of the bending law (or of the law its ``law``
    column names).

    Each cell is about :data:`REGIME_CELL` inches, so that its 9 pt value fits; when the three
    panels of a law do not fit side by side within the figure width, they wrap onto more rows."""
    rows = _role_rows(view, Role.REGIME_MAP)
    rows["_rpm"] = pd.to_numeric(rows["value"], errors="coerce")
    rows["_wob"] = pd.to_numeric(rows["value2"], errors="coerce")
    rpms = np.array(sorted(rows["_rpm"].dropna().unique()), float)
    wobs = np.array(sorted(rows["_wob"].dropna().unique(), reverse=True), float)  # top row: largest WOB
    combos = _series(rows)
    events = [e for e in events if f"p_{e}" in rows]
    panel_width = max(2.7, REGIME_CELL * len(rpms) + 1.0)  # the cells, the WOB ticks and label
    panel_height = REGIME_CELL * len(wobs) + 1.3  # the cells, a two-line title, the rpm ticks and label
    colour_bar = 0.9
    per_row = wrap_columns(max(len(events), 1), 3, panel_width, colour_bar)
    rows_per_law = math.ceil(max(len(events), 1) / per_row)
    n_rows = max(len(combos), 1) * rows_per_law
    laws = [law for law, _ in combos]
    default_law = "bending" if "bending" in laws else (laws[0] if laws else None)
    with figure_style("white"):
        fig, grid = plt.subplots(n_rows, per_row, squeeze=False, layout="constrained",
                                 figsize=(min(MAX_WIDTH, per_row * panel_width + colour_bar),
                                          n_rows * panel_height + 0.5))
        used = []
        for i, (law, medium) in enumerate(combos):
            part = rows[(rows["law"] == law) & (rows["medium"] == medium)]
            for j, event in enumerate(events):
                ax = grid[i * rows_per_law + j // per_row, j % per_row]
                used.append(ax)
                values = part.pivot_table(index="_wob", columns="_rpm", values=f"p_{event}", aggfunc="first")
                values = values.reindex(index=wobs, columns=rpms)
                sns.heatmap(values.to_numpy(float), ax=ax, vmin=0.0, vmax=1.0, cmap="rocket_r", annot=True,
                            fmt=".2f", annot_kws={"fontsize": SMALL_PT}, cbar=False, linewidths=0.4,
                            linecolor="white", xticklabels=[f"{v:.4g}" for v in rpms],
                            yticklabels=[f"{v * KN:.4g}" for v in wobs])
                ax.tick_params(axis="y", rotation=0)
                ax.set_xlabel("rotation speed (rpm)")
                ax.set_ylabel("weight on bit (kN)")
                ax.set_title(f"{_short(event)}\n{law_label(law)}, {medium}")
                px = _index_position(rpms, operating_point[0])
                py = _index_position(wobs, operating_point[1])
                if np.isfinite(px) and np.isfinite(py):
                    ax.plot([px], [py], marker="*", ms=12, color="white", mec="black", mew=1.0, ls="none",
                            label=f"paper's operating point ({operating_point[0]:g} rpm, "
                                  f"{operating_point[1] * KN:g} kN)", zorder=6)
                    # the value of the cell under the star moves out of its way (up, or down when the
                    # star sits in the cell's upper half)
                    cx, cy = math.floor(px) + 0.5, math.floor(py) + 0.5
                    for text in ax.texts:
                        x, y = text.get_position()
                        if math.isclose(x, cx) and math.isclose(y, cy):
                            text.set_position((x, cy - 0.28 if py >= cy else cy + 0.28))
                if event == "contact_after_burn_in":
                    env = _envelope_for(envelope, law, medium, default_law)
                    if env is not None:
                        ex = [_clipped_position(rpms, v) for v in _column(env, "rpm_estimate")]
                        ey = [_index_position(wobs, v) for v in _column(env, "weight_on_bit")]
                        ax.plot(ex, ey, color="cyan", lw=2.2, marker="o", ms=4, mec="black", zorder=2.5,
                                label="envelope: largest rpm")  # under the values (zorder 3)
        for ax in grid.ravel():
            if not any(ax is u for u in used):
                ax.remove()
        if used and used[0].collections:
            height = n_rows * panel_height
            fig.colorbar(used[0].collections[0], ax=used, label="probability", shrink=min(1.0, 4.0 / height))
        handles: dict[str, object] = {}
        for ax in used:
            for handle, label in zip(*ax.get_legend_handles_labels()):
                handles.setdefault(label, handle)
        if handles:
            fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncols=len(handles),
                       frameon=False)
    return fig


def envelope_curve(envelope: pd.DataFrame, operating_point: tuple[float, float] = OPERATING_POINT) -> Figure:
    """The operating envelope for a driller: the largest rotation speed (rpm) against weight on
    bit (kN) that keeps the target (``target``), the estimate as a line and the conservative-to-
    optimistic range as a band, the paper's operating point as a star."""
    env = envelope.copy()
    env["_wob"] = pd.to_numeric(env["weight_on_bit"], errors="coerce") * KN
    env = env.sort_values("_wob")
    laws = [str(v) for v in _ordered(env["law"].astype(str).tolist(), LAWS)] if "law" in env else [None]
    palette = sns.color_palette("colorblind", 4)
    with figure_style("whitegrid"):
        fig, ax = plt.subplots(figsize=(7.5, 4.6), layout="constrained")
        for k, law in enumerate(laws):
            part = env if law is None else env[env["law"].astype(str) == law]
            suffix = "" if law is None else f" ({law})"
            colour = palette[k]
            wob = part["_wob"].to_numpy(float)
            ax.fill_between(wob, _column(part, "rpm_conservative"), _column(part, "rpm_optimistic"),
                            color=colour, alpha=0.22, lw=0, label="conservative to optimistic" + suffix)
            ax.plot(wob, _column(part, "rpm_estimate"), color=colour, marker="o", lw=2.0,
                    label="largest rpm, estimate" + suffix)
            ax.plot(wob, _column(part, "rpm_conservative"), color=colour, ls="--", lw=1.0)
        ax.plot([operating_point[1] * KN], [operating_point[0]], marker="*", ms=15, color="gold", mec="black",
                ls="none", label=f"paper's operating point ({operating_point[0]:g} rpm, "
                                 f"{operating_point[1] * KN:g} kN)")
        targets = sorted({str(t) for t in env["target"].dropna()}) if "target" in env else []
        target = f" (target: P \u2264 {', '.join(targets)})" if targets else ""
        ax.set_title("operating envelope: stay below the line" + target)
        ax.set_xlabel("weight on bit (kN)")
        ax.set_ylabel("largest rotation speed (rpm)")
        ax.legend(loc="best")
    return fig


def timestep_audit(audit: pd.DataFrame, quantities: Sequence[str] | None = None, max_panels: int = 4) -> Figure:
    """The time-step audit: each quantity (P(contact) first, then the median r_max, ...) against
    dt on a log axis, one line per law (colour) and case (marker, dash); with common random
    numbers every change between steps is discretization, not sampling. Unconverged points
    (``converged`` false) are drawn hollow. At most two panels per row, one legend below."""
    frame = audit.copy()
    frame["law"] = frame["law"].astype(str)
    frame["case"] = frame["case"].astype(str)
    frame["quantity"] = frame["quantity"].astype(str)
    present = _ordered(frame["quantity"].tolist())
    if quantities is None:
        probabilities = [q for q in present if column_display(q)[1] == "" and "contact" in q]
        rest = [q for q in present if q not in probabilities]
        rest.sort(key=lambda q: (0 if q.startswith("r_max") else 1))
        quantities = (probabilities + rest)[:max_panels]
    quantities = [q for q in quantities if q in present]
    if not quantities:
        raise ValueError("no audit quantity to draw")
    laws = _laws(frame)
    cases = _ordered(frame["case"].tolist())
    markers = ("o", "s", "^", "v", "D", "P")
    dashes = ("-", "--", "-.", ":")
    with figure_style("whitegrid"):
        fig, axes, _ = subplots_wrapped(len(quantities), 2, 5.0, 3.4, extra_height=0.9)
        for ax, quantity in zip(axes, quantities):
            label, unit, scale = column_display(quantity)
            for law in laws:
                for c, case in enumerate(cases):
                    part = frame[(frame["law"] == law) & (frame["case"] == case) & (frame["quantity"] == quantity)]
                    if part.empty:
                        continue
                    colour = _LAW_COLOURS.get(law, "grey")
                    marker = markers[c % len(markers)]
                    stepping = part["stepping"].astype(str) if "stepping" in part else pd.Series("fixed", index=part.index)
                    adaptive = part[stepping != "fixed"]
                    if len(adaptive):  # adaptive stepping: a star at its fine step, beside the fixed line
                        ax.plot(_column(adaptive, "dt"), _column(adaptive, "value") * scale, ls="none", marker="*",
                                ms=12, mfc=colour, mec="black", mew=0.8, alpha=0.85, label="adaptive stepping")
                    part = part[stepping == "fixed"].sort_values("dt")
                    if part.empty:
                        continue
                    dt = _column(part, "dt")
                    value = _column(part, "value") * scale
                    medium = str(part["medium"].iloc[0]) if "medium" in part else ""
                    ax.plot(dt, value, color=colour, ls=dashes[c % len(dashes)], lw=1.5,
                            label=f"{law}: {case}" + (f" ({medium})" if medium and medium not in case else ""))
                    converged = part["converged"] if "converged" in part else pd.Series(True, index=part.index)
                    ok = converged.fillna(True).astype(bool).to_numpy()
                    ax.plot(dt[ok], value[ok], ls="none", marker=marker, color=colour, ms=6)
                    ax.plot(dt[~ok], value[~ok], ls="none", marker=marker, mfc="white", mec=colour, mew=1.5, ms=7)
            ax.set_xscale("log")
            log_ticks(ax, "x")
            steps = np.sort(pd.to_numeric(frame["dt"], errors="coerce").dropna().unique())
            ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
            ax.set_xticks(steps, [f"{dt:g}" for dt in steps])
            ax.set_xlabel("time step dt (s)")
            ax.set_ylabel(f"{label} ({unit})" if unit else label)
            if not unit and "contact" in quantity:
                ax.set_ylim(-0.03, 1.03)
            ax.set_title(label)
        handles: dict[str, object] = {}
        for ax in axes:
            for handle, name in zip(*ax.get_legend_handles_labels()):
                handles.setdefault(name, handle)
        if "converged" in frame and not frame["converged"].fillna(True).astype(bool).all():
            handles["hollow: not within the tolerance of the finest dt"] = Line2D(
                [], [], ls="none", marker="o", mfc="white", mec="black", mew=1.5, ms=7)
        fig.legend(list(handles.values()), list(handles), loc="outside lower center",
                   ncols=min(3, len(handles)), frameon=False)
    return fig


def horizon(first_contact: pd.DataFrame, scenarios: Sequence[str], labels: Mapping[str, str] | None = None,
            t_burn: float | None = None, t_end: float | None = None) -> Figure:
    """The horizon check: P(first contact <= t) against t with its pointwise interval (a step
    function, censored at T) for ``scenarios``; a curve still rising at T says T was too short
    for the contact probability to settle. ``labels`` names the scenarios on the legend; the
    burn-in and T are drawn as vertical lines when given."""
    labels = dict(labels or {})
    names = [labels.get(str(s), str(s)) for s in scenarios]

    def law_of(name: str) -> str | None:
        return next((law for law in LAWS if name.startswith(law + ",") or name.startswith(law + " ")), None)

    # one colour per case (the label without its law), solid for the bending law, dashed for the paper law
    keys = [name.split(", ", 1)[1] if law_of(name) and ", " in name else name for name in names]
    palette = dict(zip(_ordered(keys), sns.color_palette("colorblind", max(len(set(keys)), 1))))
    width = min(MAX_WIDTH, 7.0 + label_width(names + ["burn-in 00 s"]) + 0.6)
    with figure_style("whitegrid"):
        fig, ax = plt.subplots(figsize=(width, 4.4), layout="constrained")
        for scenario, name, key in zip(scenarios, names, keys):
            part = first_contact[first_contact["scenario"].astype(str) == str(scenario)].sort_values("t")
            if part.empty:
                continue
            t = _column(part, "t")
            colour = palette[key]
            style = "--" if law_of(name) == "paper" else "-"
            ax.fill_between(t, _column(part, "ci_low"), _column(part, "ci_high"), step="post", color=colour,
                            alpha=0.12, lw=0)
            ax.step(t, _column(part, "probability"), where="post", color=colour, ls=style, lw=1.6, label=name)
        if t_burn is not None and np.isfinite(t_burn):
            ax.axvline(t_burn, color="grey", ls=":", lw=1.2, label=f"burn-in {t_burn:g} s")
        if t_end is not None and np.isfinite(t_end):
            ax.axvline(t_end, color="black", ls="-", lw=0.8, label=f"T = {t_end:g} s")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlim(left=0)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("P(first contact \u2264 t)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return fig
