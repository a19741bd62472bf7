"""The look of the report's figures: their largest width, their font sizes and how panels wrap.

A figure is embedded at its own size (``pipeline.report.cells.embed_figure``: 96 CSS px per
inch) in a page whose content is 1080 px wide, so a figure wider than 11.25 in would be shrunk,
and its text with it. Every figure of :mod:`pipeline.report.study_figures` and
:mod:`pipeline.report.reproduction_figures` is therefore at most :data:`MAX_WIDTH` wide, is
drawn inside :func:`figure_style` (fonts of at least :data:`SMALL_PT`), and lays its panels
out with :func:`panel_grid`, which wraps them into rows rather than shrinking them.

Nothing here changes matplotlib's global rcParams: :func:`figure_style` is a local context, and
:func:`matplotlib_defaults` is the one a figure is made and drawn in, so that what this process's
global rcParams hold (a user's matplotlibrc, a theme a caller set) does not reach a figure.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import matplotlib.pyplot as plt
import seaborn as sns
from matplotlib.figure import Figure

#: The widest a figure may be, in inches (the page's 1080 px content is 11.25 in at 96 px/in).
MAX_WIDTH = 11.0

#: Body text of a figure (axis labels, titles), points.
BODY_PT = 10.0

#: The smallest text of a figure (tick labels, legends, annotations), points.
SMALL_PT = 9.0

#: The width of one character of :data:`SMALL_PT` text, inches (DejaVu Sans, on average): for
#: sizing the room that a column of tick labels needs.
CHAR_IN = 0.075

_RC = {
    "font.size": BODY_PT,
    "axes.labelsize": BODY_PT,
    "axes.titlesize": BODY_PT,
    "figure.titlesize": BODY_PT,
    "figure.labelsize": BODY_PT,
    "xtick.labelsize": SMALL_PT,
    "ytick.labelsize": SMALL_PT,
    "legend.fontsize": SMALL_PT,
    "legend.title_fontsize": SMALL_PT,
    # names are text: a scenario called "$x$" or a title with "$" is drawn as written, not as
    # mathtext (which fails on an unbalanced "$")
    "text.parse_math": False,
}

#: The categorical colours of every figure: seaborn's "colorblind" palette (Okabe and Ito's
#: colours, told apart under the common colour-vision deficiencies), instead of matplotlib's
#: default cycle, whose green and red lines look alike to a red-green colour-blind reader.
CATEGORICAL = sns.color_palette("colorblind")


@contextlib.contextmanager
def matplotlib_defaults() -> Iterator[None]:
    """matplotlib's own defaults (its ``default`` style) for the block, whatever this process's
    global rcParams hold: a user's matplotlibrc, a theme set by a caller, or a style another
    thread left (matplotlib is not thread-safe: two threads' contexts can restore each other's
    values). A figure is made *and* drawn in it (the font family of a text, path simplification and the SVG
    and PNG writers' options are read when it is drawn), so each comes out the same in every
    process. The global rcParams are restored on exit."""
    with plt.style.context("default"):
        yield


@contextlib.contextmanager
def figure_style(style: str = "whitegrid") -> Iterator[None]:
    """Seaborn's ``style`` (``whitegrid``, ``white``, ...) and the report's font sizes, for the
    figures created inside the block only, on top of :func:`matplotlib_defaults`: the global
    rcParams are restored on exit."""
    with matplotlib_defaults(), sns.axes_style(style), plt.rc_context(_RC), \
            plt.rc_context({"axes.prop_cycle": plt.cycler(color=CATEGORICAL)}):
        yield


def label_width(labels, minimum: float = 0.0) -> float:
    """Inches that the longest of ``labels`` takes as a :data:`SMALL_PT` tick label."""
    longest = max((len(str(label)) for label in labels), default=0)
    return max(minimum, CHAR_IN * longest)


def wrap_columns(n: int, max_columns: int, panel_width: float, extra_width: float = 0.0,
                 max_width: float = MAX_WIDTH) -> int:
    """How many of ``n`` panels, each ``panel_width`` wide, fit side by side in a row of at most
    ``max_columns`` within ``max_width`` (less ``extra_width``, e.g. a legend or a colour bar);
    at least one."""
    fit = math.floor((max_width - extra_width) / panel_width + 1e-9) if panel_width > 0 else max_columns
    return max(1, min(n, max_columns, fit))


def panel_grid(n: int, max_columns: int, panel_width: float, panel_height: float,
               extra_width: float = 0.0, extra_height: float = 0.0,
               max_width: float = MAX_WIDTH) -> tuple[int, int, tuple[float, float]]:
    """Rows, columns and figure size of ``n`` panels wrapped into rows of at most ``max_columns``
    within ``max_width``: ``(rows, columns, (width, height))``. A panel narrower than asked is
    never needed: when even one panel is wider than ``max_width``, the figure is ``max_width``
    wide and the panel gets what is left."""
    columns = wrap_columns(n, max_columns, panel_width, extra_width, max_width)
    rows = max(1, math.ceil(n / columns))
    width = min(max_width, columns * panel_width + extra_width)
    return rows, columns, (width, rows * panel_height + extra_height)


def subplots_wrapped(n: int, max_columns: int, panel_width: float, panel_height: float,
                     extra_width: float = 0.0, extra_height: float = 0.0, figure: Figure | None = None,
                     **subplot_kw):
    """``n`` panels in rows of at most ``max_columns`` (:func:`panel_grid`), on a new constrained
    figure or on ``figure`` (a figure or subfigure, whose size is left as it is); the unused
    cells of the last row are removed. Returns ``(figure, list of the n axes, (rows, columns))``."""
    rows, columns, size = panel_grid(n, max_columns, panel_width, panel_height, extra_width, extra_height)
    if figure is None:
        figure = plt.figure(figsize=size, layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False, **subplot_kw)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.remove()
    return figure, flat[:n], (rows, columns)


def log_ticks(ax, axis: str = "both") -> None:
    """Label only the decades of a log axis: matplotlib also labels the minor ticks (2, 3, ...) of an
    axis spanning about a decade, and on a short axis those labels run into each other."""
    from matplotlib.ticker import NullFormatter

    for name in ("x", "y") if axis == "both" else (axis,):
        getattr(ax, f"{name}axis").set_minor_formatter(NullFormatter())
