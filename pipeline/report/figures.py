"""Figures: one function per figure, DataFrame in, matplotlib Figure out.

SI in the data, mm and rpm only on the axes' labels.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import matplotlib.pyplot as plt
import matplotlib.transforms as mtransforms
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..reference.quantities import MM

#: Size of the trajectory figure, inches: a landscape letter page (11 x 8.5 in).
FIGURE_SIZE = (11.0, 8.5)

#: Default zoom of the time-trace panels, s: the last 10 s show single revolutions and impacts
#: (at 30-70 rpm one revolution is 0.9-2 s); 120 s of traces saturate into a band.
DEFAULT_WINDOW = 10.0

#: Font sizes, points (none under 9 pt, so a page print reads).
FONT = {"tick": 9, "legend": 9, "label": 10, "title": 10, "suptitle": 12}

#: Percentiles of the smoothed whirl speed that set the speed axis, and the margin around them
#: (a fraction of their span): the bulk of the signal, not its spikes near r = 0.
SPEED_PERCENTILES = (1.0, 99.0)
SPEED_MARGIN = 0.15

# line styles of the markers, one per meaning, the same in every panel
_BURN_IN = {"color": "tab:green", "ls": "-.", "lw": 1.2}
_FIRST_CONTACT = {"color": "tab:purple", "ls": "--", "lw": 1.2}
_ROLLING = {"color": "tab:blue", "ls": ":", "lw": 1.5}
_OMEGA = {"color": "tab:orange", "ls": ":", "lw": 1.5}


# ------------------------------------------------------------------------------------------
# pure helpers (tested on their own)
def window_start(t: np.ndarray, window: float) -> int:
    """Index of the first sample of the last ``window`` seconds of the sorted times ``t``.

    The samples kept are those with ``t >= t[-1] - window`` (to a millionth of a sample step, so a
    time written as 110.00000000000001 is not lost to rounding); a window longer than the
    trajectory keeps all of it.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.size == 0:
        return 0
    if not (window > 0 and math.isfinite(window)):
        raise ValueError(f"window must be a positive finite number of seconds, got {window!r}")
    step = sample_step(t)
    tolerance = 1e-6 * step if step is not None else 0.0
    return int(np.searchsorted(t, t[-1] - window - tolerance, side="left"))


def sample_step(t: np.ndarray) -> float | None:
    """The recording step of the times ``t`` (the median spacing), None with fewer than 2 samples."""
    t = np.asarray(t, dtype=np.float64)
    if t.size < 2:
        return None
    step = float(np.median(np.diff(t)))
    return step if step > 0 and math.isfinite(step) else None


def revolution_samples(step: float, rpm: float) -> int:
    """Odd number of samples (2h + 1) that spans one revolution of the string, 60/rpm s, as near
    as the recording step allows; at least 1."""
    period = 60.0 / rpm
    half = round(period / (2.0 * step))
    return 2 * max(half, 0) + 1


def moving_average(values: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over ``width`` samples (odd; an even width is made one larger).

    Non-finite samples are left out of each mean; near the ends the window shrinks to the
    samples there are (a sample with no finite neighbour gives NaN). Computed from cumulative
    sums, O(n).
    """
    values = np.asarray(values, dtype=np.float64)
    width = max(int(width), 1)
    half = width // 2
    n = values.size
    if n == 0:
        return values.copy()
    finite = np.isfinite(values)
    sums = np.concatenate([[0.0], np.cumsum(np.where(finite, values, 0.0))])
    counts = np.concatenate([[0], np.cumsum(finite)])
    index = np.arange(n)
    low = np.clip(index - half, 0, n)
    high = np.clip(index + half + 1, 0, n)
    count = counts[high] - counts[low]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (sums[high] - sums[low]) / count
    mean[count == 0] = np.nan
    return mean


def speed_limits(signal: np.ndarray, references: tuple[float | None, ...] = ()) -> tuple[float, float] | None:
    """Limits of the whirl-speed axis: the 1st-99th percentile of ``signal`` (its finite values)
    widened to the reference speeds given, with a margin of ``SPEED_MARGIN`` of the span. A spike
    moves a percentile by at most its share of the samples, so it cannot set the scale."""
    finite = np.asarray(signal, dtype=np.float64)
    finite = finite[np.isfinite(finite)]
    points = [float(v) for v in references if v is not None and math.isfinite(v)]
    if finite.size:
        points += [float(v) for v in np.percentile(finite, SPEED_PERCENTILES)]
    if not points:
        return None
    low, high = min(points), max(points)
    span = high - low
    margin = SPEED_MARGIN * span if span > 0 else max(1.0, 0.1 * abs(high))
    return low - margin, high + margin


def _finite(value: Any) -> float | None:
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def trajectory_annotations(meta: Mapping[str, Any]) -> dict[str, float | None]:
    """The markers of :func:`trajectory_panels` from a ``bha trajectory`` file's metadata:
    ``burn_in`` (the file's ``settings.burn_in``, or when it is None the run's default,
    min(20 s, t_end / 2): :func:`pipeline.model.solver.resolved_burn_in`), ``first_contact``
    (``summary.first_contact_time``, None when the member never touched), ``rpm``
    (``params["operation.rpm"]``), ``rolling_speed`` and ``omega`` (``derived``). A value the
    metadata lacks is None (that element is not drawn)."""
    from ..model.solver import resolved_burn_in

    settings = meta.get("settings") or {}
    summary = meta.get("summary") or {}
    params = meta.get("params") or {}
    derived = meta.get("derived") or {}
    burn_in = _finite(settings.get("burn_in"))
    t_end = _finite(settings.get("t_end"))
    if burn_in is None and t_end is not None:
        burn_in = resolved_burn_in(t_end, None)
    rpm = _finite(params.get("operation.rpm"))
    return {
        "burn_in": burn_in,
        "first_contact": _finite(summary.get("first_contact_time")),
        "rpm": rpm if rpm is not None and rpm > 0 else None,
        "rolling_speed": _finite(derived.get("rolling_whirl_speed")),
        "omega": _finite(derived.get("omega")),
    }


# ------------------------------------------------------------------------------------------
def _style(ax, title: str, xlabel: str, ylabel: str) -> None:
    ax.set_title(title, fontsize=FONT["title"], loc="left")
    ax.set_xlabel(xlabel, fontsize=FONT["label"])
    ax.set_ylabel(ylabel, fontsize=FONT["label"])
    ax.tick_params(labelsize=FONT["tick"])


def _time_markers(ax, t0: float, t1: float, burn_in: float | None, first_contact: float | None,
                  label: bool = False) -> None:
    """Vertical lines at the burn-in time and the first contact, where they fall in [t0, t1]."""
    for value, style, text in ((burn_in, _BURN_IN, "burn-in"), (first_contact, _FIRST_CONTACT, "first contact")):
        if value is not None and t0 <= value <= t1:
            ax.axvline(value, **style, label=f"{text} {value:.4g} s" if label else None, zorder=3)


def trajectory_panels(trajectory: pd.DataFrame, collar_clearance: float, title: str = "", *,
                      window: float = DEFAULT_WINDOW, burn_in: float | None = None,
                      first_contact: float | None = None, rpm: float | None = None,
                      rolling_speed: float | None = None, omega: float | None = None) -> Figure:
    """The paper's Fig. 4 panels for one realization, with the whole run above a zoom.

    Top: r(t) over the whole run with the clearance c_0 dashed, the zoom window shaded and
    vertical lines at the burn-in and the first contact. Then, over the last ``window`` seconds
    (the whole run if shorter; in the orbit and phase portraits the whole run is grey under it):
    (a) orbit of the collar centre with the collar-wall clearance circle c_0 in red; (b) x(t) and
    y(t) with the clearance as dashed lines; (c) whirl angle (black) and whirl speed (red, faint;
    bold: its centred mean over one revolution of the string, 60/rpm s) with dotted lines at the
    rolling backward whirl speed -Omega R_o / c_0 and at +Omega; (d), (e) phase portraits x-vx
    and y-vy; (f) the stabilizer phase angle phi(t).

    Parameters
    ----------
    trajectory : columns t, x, y, vx, vy, theta, whirl_speed, phi (SI), as written by
        ``bha trajectory``, sorted by t.
    collar_clearance : c_0, m.
    window : seconds of the zoom, > 0.
    burn_in, first_contact : times of the markers, s (None: not drawn).
    rpm : string speed, rev/min: the smoothing period (None: the raw whirl speed only).
    rolling_speed, omega : the reference whirl speeds, rad/s (None: not drawn).
    """
    t = trajectory["t"].to_numpy(dtype=np.float64)
    x, y = trajectory["x"].to_numpy() * MM, trajectory["y"].to_numpy() * MM
    vx, vy = trajectory["vx"].to_numpy(), trajectory["vy"].to_numpy()
    r = np.hypot(x, y)
    theta = trajectory["theta"].to_numpy()
    speed = trajectory["whirl_speed"].to_numpy(dtype=np.float64)
    c0 = collar_clearance * MM
    burn_in, first_contact = _finite(burn_in), _finite(first_contact)
    rolling_speed, omega = _finite(rolling_speed), _finite(omega)
    step = sample_step(t)
    rpm = _finite(rpm)
    smoothed = None
    if rpm is not None and rpm > 0 and step is not None:
        width = revolution_samples(step, rpm)
        smoothed = moving_average(speed, width)
    start = window_start(t, window)
    zoom = slice(start, None)
    tz = t[zoom]
    t0, t1 = (float(tz[0]), float(tz[-1])) if tz.size else (0.0, 1.0)
    span = f"{t1 - t0:.3g} s" if tz.size else "window"
    whole = start == 0

    fig = plt.figure(figsize=FIGURE_SIZE, layout="constrained")
    grid = fig.add_gridspec(3, 3, height_ratios=[0.62, 1, 1])
    ax_all = fig.add_subplot(grid[0, :])
    ax_orbit, ax_xy, ax_whirl = (fig.add_subplot(grid[1, k]) for k in range(3))
    ax_px, ax_py, ax_phi = (fig.add_subplot(grid[2, k]) for k in range(3))
    shown = "whole run" if whole else f"last {span}"

    # overview: the whole run, the zoom shaded
    ax_all.plot(t, r, color="black", lw=0.4, label="r(t)")
    ax_all.axhline(c0, color="red", ls="--", lw=0.9, label=f"c\u2080 = {c0:.1f} mm")
    if tz.size and not whole:
        ax_all.axvspan(t0, t1, color="gold", alpha=0.3, lw=0, label=f"zoom: {shown}")
    if t.size:
        _time_markers(ax_all, float(t[0]), float(t[-1]), burn_in, first_contact, label=True)
        ax_all.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    rmax = float(np.nanmax(r)) if r.size else 0.0
    lim = 1.15 * max(c0, rmax)
    ax_all.set_ylim(0, lim)
    _style(ax_all, "whole run: radial displacement r(t)", "t (s)", "r (mm)")
    # above the axes, right of the title: the trace fills the panel
    ax_all.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=FONT["legend"], ncol=5, frameon=False,
                  borderaxespad=0.2, handlelength=1.8, columnspacing=1.2)

    # (a) orbit
    ring = np.linspace(0, 2 * np.pi, 361)
    if not whole:
        ax_orbit.plot(x, y, color="0.75", lw=0.3)
    ax_orbit.plot(x[zoom], y[zoom], color="black", lw=0.5)
    ax_orbit.plot(c0 * np.sin(ring), c0 * np.cos(ring), color="red", lw=1.2, label=f"c\u2080 = {c0:.1f} mm")
    ax_orbit.set_aspect("equal")
    ax_orbit.set_xlim(-lim, lim)
    ax_orbit.set_ylim(-lim, lim)
    _style(ax_orbit, "(a) orbit of the collar centre", "x (mm)", "y (mm)")
    ax_orbit.legend(loc="upper right", fontsize=FONT["legend"], framealpha=0.9)

    # (b) displacements in the zoom
    ax_xy.plot(tz, x[zoom], lw=0.7, label="x")
    ax_xy.plot(tz, y[zoom], lw=0.7, label="y", alpha=0.85)
    for sign in (1, -1):
        ax_xy.axhline(sign * c0, color="red", ls="--", lw=0.9, label="\u00b1c\u2080" if sign > 0 else None)
    _time_markers(ax_xy, t0, t1, burn_in, first_contact)
    ax_xy.set_ylim(-1.3 * lim, 1.3 * lim)  # room for the legend above the traces
    ax_xy.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)
    _style(ax_xy, f"(b) displacements, {shown}", "t (s)", "displacement (mm)")
    ax_xy.legend(loc="upper right", fontsize=FONT["legend"], ncol=3, framealpha=0.9, handlelength=1.5,
                 columnspacing=1.0, borderaxespad=0.3)

    # (c) whirl angle and whirl speed in the zoom
    ax_whirl.plot(tz, theta[zoom], color="black", lw=1.2)
    _style(ax_whirl, f"(c) whirl angle and speed, {shown}", "t (s)", "whirl angle \u03b8 (rad)")
    ax_whirl.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)
    _time_markers(ax_whirl, t0, t1, burn_in, first_contact)
    ax_speed = ax_whirl.twinx()
    if smoothed is not None:
        ax_speed.plot(tz, speed[zoom], color="red", lw=0.4, alpha=0.3)
        ax_speed.plot(tz, smoothed[zoom], color="red", lw=2.0)
        speed_label = f"whirl speed (rad/s)\nbold: mean over 1 rev ({60 / rpm:.3g} s)"
        bulk = smoothed[zoom]
    else:
        ax_speed.plot(tz, speed[zoom], color="red", lw=0.5, alpha=0.8)
        speed_label = "whirl speed (rad/s)"
        bulk = speed[zoom]
    limits = speed_limits(bulk, (rolling_speed, omega))
    if limits is not None:
        ax_speed.set_ylim(*limits)
    label_at = mtransforms.blended_transform_factory(ax_speed.transAxes, ax_speed.transData)
    finite_bulk = bulk[np.isfinite(bulk)]
    middle = float(np.median(finite_bulk)) if finite_bulk.size else 0.0
    for value, style, text in ((rolling_speed, _ROLLING, "rolling \u2212\u03a9R\u2092/c\u2080"),
                               (omega, _OMEGA, "+\u03a9")):
        if value is not None:
            ax_speed.axhline(value, **style)
            above = value >= middle  # the label on the side of its line away from the signal
            ax_speed.annotate(f"{text} = {value:.3g} rad/s", (0.99, value), xycoords=label_at,
                              xytext=(0, 2 if above else -2), textcoords="offset points", ha="right",
                              va="bottom" if above else "top",
                              fontsize=FONT["legend"], color=style["color"],
                              bbox={"facecolor": "white", "alpha": 0.75, "lw": 0, "pad": 0.5})
    ax_speed.set_ylabel(speed_label, color="red", fontsize=FONT["label"])
    ax_speed.tick_params(axis="y", colors="red", labelsize=FONT["tick"])

    # (d), (e) phase portraits: the whole run grey, the zoom black
    for ax, q, v, name, letter in ((ax_px, x, vx, "x", "d"), (ax_py, y, vy, "y", "e")):
        if not whole:
            ax.plot(q, v, color="0.75", lw=0.3)
        ax.plot(q[zoom], v[zoom], color="black", lw=0.5)
        for sign in (1, -1):
            ax.axvline(sign * c0, color="red", ls="--", lw=0.9)
        ax.set_xlim(-lim, lim)
        _style(ax, f"({letter}) phase portrait, {name.upper()}", f"{name} (mm)", f"v{name} (m/s)")

    # (f) stabilizer contact phase angle in the zoom
    ax_phi.step(tz, trajectory["phi"].to_numpy()[zoom], where="post", color="tab:blue", lw=1.0)
    _time_markers(ax_phi, t0, t1, burn_in, first_contact)
    ax_phi.set_ylim(-0.1, np.pi + 0.1)
    ax_phi.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)
    _style(ax_phi, f"(f) stabilizer contact phase angle, {shown}", "t (s)", "phase angle \u03c6 (rad)")

    if title:
        fig.suptitle(title, fontsize=FONT["suptitle"], parse_math=False)  # "$" in a title is text
    return fig
