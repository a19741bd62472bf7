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

from ..vocabulary import DASH

#: Resolution of the report's figures (PNG); the trajectory panels use a smaller one.
FIGURE_DPI = 100
TRAJECTORY_DPI = 80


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


def figure_to_data_uri(fig: Figure, dpi: int = FIGURE_DPI) -> str:
    """The figure as a ``data:image/png;base64,...`` URI; the figure is closed afterwards."""
    try:
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
    finally:
        plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def embed_figure(make: Callable[[], Figure], caption: str, alt: str, dpi: int = FIGURE_DPI) -> dict[str, str]:
    return {"uri": figure_to_data_uri(make(), dpi=dpi), "caption": caption, "alt": alt}


def table(tables: Mapping[str, pd.DataFrame], name: str) -> pd.DataFrame | None:
    frame = tables.get(name)
    if frame is None or not isinstance(frame, pd.DataFrame) or frame.empty:
        return None
    return frame


