"""Cells, tables and figures of the HTML report: how a number, a probability, a table and a
figure become HTML. No analysis happens here: every value comes formatted from a table.

- :func:`num`, :func:`yes_no`, :func:`seconds`, :func:`format_probability`: one cell's text;
- :class:`HtmlTable`: what the template's table macro draws;
- :func:`embed_figure`: a matplotlib figure as a ``data:`` URI, closed as soon as it is embedded,
  so memory does not grow with the number of figures;
- :func:`table`: a named analysis table, or None when it is missing or empty.
"""

from __future__ import annotations

import base64
import io
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..vocabulary import DASH, parameter

#: CSS pixels per inch: a figure is shown at its own size, ``width_in * CSS_DPI`` pixels wide (an
#: SVG's natural size is its size in points at 96 px per inch).
CSS_DPI = 96

#: Resolution of a PNG figure: twice the display's, so it is sharp on a high-density screen and
#: its natural width is exactly 2x the displayed one.
PNG_DPI = 2 * CSS_DPI

#: The report's content width (``main`` is 1120 px wide with 20 px padding each side): a figure
#: wider than this would be scaled down, and its fonts with it.
MAX_FIGURE_PX = 1080


def is_missing(value: Any) -> bool:
    if value is None:
        return True
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):
        return False


def num(value: Any, digits: int = 4) -> str:
    """A number for a table cell: whole numbers as integers, others to ``digits`` significant digits."""
    if is_missing(value):
        return DASH
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    try:
        number = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(number):
        return str(number)
    if number.is_integer() and abs(number) < 1e15:
        return str(int(number))
    return f"{number:.{digits}g}"


def yes_no(value: Any) -> str:
    if is_missing(value):
        return DASH
    if isinstance(value, str):
        return value
    return "yes" if bool(value) else "no"


def _probability_digits(low: float, high: float) -> int:
    """Decimals that resolve an interval of this width: 2 for 0.1-wide, 3 for 0.01-wide, ..."""
    width = high - low
    if not (math.isfinite(width) and width > 0):
        return 2
    return int(min(4, max(2, math.ceil(-math.log10(width)) + 1)))


def format_probability(estimate: float, ci_low: float, ci_high: float) -> str:
    """``0.14 [0.09, 0.21]``: the estimate and its 95 % interval, with as many decimals (2 to 4)
    as the interval's width needs."""
    if is_missing(estimate):
        return DASH
    if is_missing(ci_low) or is_missing(ci_high):
        return f"{float(estimate):.2f}"
    digits = _probability_digits(float(ci_low), float(ci_high))
    return f"{float(estimate):.{digits}f} [{float(ci_low):.{digits}f}, {float(ci_high):.{digits}f}]"


def seconds(value: Any) -> str:
    if is_missing(value):
        return DASH
    seconds = float(value)
    if seconds < 120:
        return f"{seconds:.1f} s"
    if seconds < 7200:
        return f"{seconds:.0f} s ({seconds / 60:.1f} min)"
    return f"{seconds:.0f} s ({seconds / 3600:.2f} h)"


def plain(value: Any) -> Any:
    """The study as YAML-safe builtins (numpy scalars, tuples, paths converted)."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if value is None or isinstance(value, (int, float, str)):
        return value
    return str(value)


@dataclass
class HtmlTable:
    """What the template's table macro draws: headers, which columns are numeric (right-aligned),
    rows of already formatted strings, an optional CSS class per row (``miss``: a target missed or
    a member failed) and the one column (``flag``) that the row class highlights."""

    columns: list[str]
    numeric: list[bool]
    rows: list[list[str]] = field(default_factory=list)
    row_classes: list[str] = field(default_factory=list)
    flag: int | None = None

    def cell_class(self, index: int) -> str:
        return " ".join(c for c in ("num" if self.numeric[index] else "", "flag" if index == self.flag else "") if c)

    def add(self, cells: Sequence[Any], css: str = "") -> None:
        self.rows.append([str(c) for c in cells])
        self.row_classes.append(css)


def figure_to_data_uri(fig: Figure, fmt: str = "svg") -> str:
    """The figure as a ``data:`` URI (SVG with its text kept as text, or a PNG at
    :data:`PNG_DPI`); the figure is closed afterwards."""
    try:
        buffer = io.BytesIO()
        if fmt == "svg":
            with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "bha"}):
                fig.savefig(buffer, format="svg", metadata={"Date": None, "Creator": None})
            mime = "image/svg+xml"
        else:
            fig.savefig(buffer, format="png", dpi=PNG_DPI, metadata={"Software": None})
            mime = "image/png"
    finally:
        plt.close(fig)
    return f"data:{mime};base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def embed_figure(make: Callable[[], Figure], caption: str, alt: str, fmt: str = "svg") -> dict[str, Any]:
    """A figure for the template: its data URI, caption, alt text and display width (px).

    A figure is shown at its own size (``width_in * CSS_DPI``); one wider than the page's content
    is first reduced to it (its fonts keep their size in points). ``fmt``: ``svg`` (lines, bars,
    text: vector, small) or ``png`` (many points: a raster at twice the display resolution).
    """
    fig = make()
    width_in, height_in = fig.get_size_inches()
    if width_in * CSS_DPI > MAX_FIGURE_PX:
        scale = MAX_FIGURE_PX / (width_in * CSS_DPI)
        fig.set_size_inches(width_in * scale, height_in * scale)
        width_in = MAX_FIGURE_PX / CSS_DPI
    width = int(round(width_in * CSS_DPI))
    return {"uri": figure_to_data_uri(fig, fmt), "caption": caption, "alt": alt, "width": width}


def table(tables: Mapping[str, pd.DataFrame], name: str) -> pd.DataFrame | None:
    frame = tables.get(name)
    if frame is None or not isinstance(frame, pd.DataFrame) or frame.empty:
        return None
    return frame




def scenario_labels(scenarios: pd.DataFrame | None) -> dict[str, str]:
    """Short, readable labels of the scenarios of an analysis ``scenarios`` table.

    A named case keeps its name; a generated scenario (a sweep point, a grid cell, an audit step)
    is named by its medium, its point (``f = 0.2 Hz``, ``D_s = 306 mm``, ``45 rpm``) and its law
    when the study has both: ``air, f = 0.2 Hz, paper``. The report shows the full name on hover.
    """
    if scenarios is None or "scenario" not in scenarios:
        return {}
    laws = set(scenarios["law"].astype(str)) if "law" in scenarios else set()
    labels = {}
    for row in scenarios.itertuples():
        name = str(row.scenario)
        if not str(getattr(row, "group", "")):
            labels[name] = name
            continue
        bits = [str(row.medium)]
        for key, value in ((getattr(row, "parameter", ""), getattr(row, "value", None)),
                           (getattr(row, "parameter2", ""), getattr(row, "value2", None))):
            if key and not is_missing(value):
                bits.append(parameter(key).point(value))
        if len(laws) > 1:
            bits.append(str(row.law))
        labels[name] = ", ".join(bits)
    return labels
