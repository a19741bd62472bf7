"""Cells, tables and figures of the HTML report: how a number, a probability, a table and a
figure become HTML. No analysis happens here: every value comes formatted from a table.

- :func:`num`, :func:`yes_no`, :func:`seconds`: one cell's text (a probability's is
  :func:`pipeline.reference.vocabulary.format_probability`);
- :class:`HtmlTable`: what the template's table macro draws;
- :func:`embed_figure`: a matplotlib figure as a ``data:`` URI, closed as soon as it is embedded,
  so memory does not grow with the number of figures;
- :func:`table`: a named analysis table, or None when it is missing or empty.
"""

from __future__ import annotations

import base64
import io
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..reference.vocabulary import DASH
from .style import matplotlib_defaults

#: CSS pixels per inch: a figure is shown at its own size, ``width_in * CSS_DPI`` pixels wide (an
#: SVG's natural size is its size in points at 96 px per inch).
CSS_DPI = 96

#: Resolution of a PNG figure: 1.5 times the display's, so it is sharp on a high-density screen
#: (the lines of a trajectory figure stay crisp at 200 % zoom) at about half the bytes of 2x:
#: six trajectory figures at 2x alone took 3 MB of a report.
PNG_DPI = 1.5 * CSS_DPI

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
    collapse_above: int = 20  # a longer table is folded behind a "The table (N rows)" line

    def cell_class(self, index: int) -> str:
        return " ".join(c for c in ("num" if self.numeric[index] else "", "flag" if index == self.flag else "") if c)

    def add(self, cells: Sequence[Any], css: str = "") -> None:
        """Add a row; a cell is text, ``labelled(text, title)`` (shown with a hover title) or a list
        of those (one line each)."""
        def cell(c):
            if isinstance(c, dict):
                return c
            if isinstance(c, (list, tuple)):
                return [cell(line) for line in c]
            return str(c)

        self.rows.append([cell(c) for c in cells])
        self.row_classes.append(css)


def labelled(text: str, title: str) -> dict[str, str] | str:
    """A table cell shown as ``text`` with ``title`` on hover (plain text when they are equal)."""
    return str(text) if str(text) == str(title) else {"text": str(text), "title": str(title)}


#: The colours of a report PNG: a figure has a few line colours and their antialiased edges. A
#: palette of 256 holds them without a visible change, at a third of the bytes of a truecolour
#: PNG; 64 takes another 17 % off a trajectory figure with no visible change (32 greys out the
#: blue and orange traces: measured on the full study's trajectories).
PNG_PALETTE_COLOURS = 64


def _palette_png(png: bytes) -> io.BytesIO:
    """The PNG re-encoded with a palette of :data:`PNG_PALETTE_COLOURS` (median cut, no dither:
    deterministic) and optimized."""
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB")
    out = io.BytesIO()
    image.quantize(colors=PNG_PALETTE_COLOURS, method=Image.Quantize.MEDIANCUT,
                   dither=Image.Dither.NONE).save(out, format="PNG", optimize=True)
    return out


def figure_to_data_uri(fig: Figure, fmt: str = "svg", dpi: float = PNG_DPI) -> str:
    """The figure as a ``data:`` URI (SVG with its text kept as text, or a PNG at ``dpi``,
    default :data:`PNG_DPI`); the figure is closed afterwards."""
    try:
        buffer = io.BytesIO()
        if fmt == "svg":
            with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "bha"}):
                fig.savefig(buffer, format="svg", metadata={"Date": None, "Creator": None})
            mime = "image/svg+xml"
        else:
            fig.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
            buffer = _palette_png(buffer.getvalue())
            mime = "image/png"
    finally:
        plt.close(fig)
    return f"data:{mime};base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def embed_figure(make: Callable[[], Figure], caption: str, alt: str, fmt: str = "svg",
                 dpi: float = PNG_DPI) -> dict[str, Any]:
    """A figure for the template: its data URI, caption, alt text and display width (px).

    A figure is shown at its own size (``width_in * CSS_DPI``); one wider than the page's content
    is first reduced to it (its fonts keep their size in points). ``fmt``: ``svg`` (lines, bars,
    text: vector, small) or ``png`` (many points: a raster at ``dpi``, by default twice the
    display resolution).

    Inside :func:`drawing_in_parallel` nothing is made here: ``make`` is called later, with the
    other figures, on every core (``uri`` and ``width`` are filled in when the block ends), so it
    must read only what it is handed now (bind a loop's variables as default arguments).
    """
    entry = {"uri": None, "caption": caption, "alt": alt, "width": None}
    if _QUEUE is None:
        entry["uri"], entry["width"] = _make_and_draw(make, fmt, dpi)
        return entry
    _QUEUE.append((entry, make, fmt, dpi))
    return entry


def _make_and_draw(make: Callable[[], Figure], fmt: str, dpi: float) -> tuple[str, int]:
    """(data URI, display width in px) of the figure ``make`` returns, fitted to the page and
    closed; made and drawn under :func:`.style.matplotlib_defaults`, whatever the global rcParams
    of this process hold."""
    with matplotlib_defaults():
        fig = make()
        try:
            width_in, height_in = fig.get_size_inches()
            if width_in * CSS_DPI > MAX_FIGURE_PX:
                scale = MAX_FIGURE_PX / (width_in * CSS_DPI)
                fig.set_size_inches(width_in * scale, height_in * scale)
                width_in = MAX_FIGURE_PX / CSS_DPI
        except BaseException:
            plt.close(fig)
            raise
        return figure_to_data_uri(fig, fmt, dpi), int(round(width_in * CSS_DPI))


#: Figures queued and not yet made, inside :func:`drawing_in_parallel` (None outside it): the
#: entry to fill, the function that makes the figure, its format and resolution.
_QUEUE: list | None = None


def _draw_queue() -> None:
    """Make and draw every queued figure, on every core (:func:`pipeline.execution.forking.fork_map`).

    A forked process holds the frames each ``make`` reads, so nothing is pickled but the URI
    coming back; each figure is made and drawn there by the same code under the same rcParams,
    so each URI is the one a draw in this process gives (tests/report/test_html.py compares).
    The rasters go first: a trajectory figure (PNG) takes 1-1.4 s, most others 0.1-0.8 s, so the
    short ones fill the cores at the end."""
    from functools import partial

    from ..execution.forking import fork_map

    queue = sorted(_QUEUE, key=lambda item: item[2] != "png")  # stable: otherwise in page order
    _QUEUE.clear()
    drawn = fork_map([partial(_make_and_draw, make, fmt, dpi) for _, make, fmt, dpi in queue])
    for (entry, *_), (uri, width) in zip(queue, drawn):
        entry["uri"], entry["width"] = uri, width


@contextmanager
def drawing_in_parallel() -> Iterator[None]:
    """Inside this block :func:`embed_figure` queues each figure; at the end of the block they
    are made and drawn together on every core. A figure that fails to make or draw raises, at
    the end of the block, as it would alone, and no figure stays open."""
    global _QUEUE
    outer, _QUEUE = _QUEUE, []
    try:
        yield
        _draw_queue()
    finally:
        _QUEUE = outer


def table(tables: Mapping[str, pd.DataFrame], name: str) -> pd.DataFrame | None:
    frame = tables.get(name)
    if frame is None or not isinstance(frame, pd.DataFrame) or frame.empty:
        return None
    return frame
