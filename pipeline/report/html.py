"""The HTML report of a study: one self-contained file a reviewer opens from disk.

Every figure is a PNG embedded as a ``data:`` URI, the CSS is inline, there is no JavaScript and
no link, font or image from the network: the page opens with no server and no network. The page is
a Jinja2 template (``template.html.j2`` next to this module) filled from the analysis tables; the
figures come from :mod:`pipeline.report.study_figures` and :func:`pipeline.report.figures.trajectory_panels`
and each is closed as soon as it is embedded, so memory does not grow with the number of figures.

Public functions: :func:`render_report` (write the file), :func:`build_context` (what the template
gets), :func:`figure_to_data_uri`, :func:`format_probability`.
"""

from __future__ import annotations

import base64
import io
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # files only: no display on servers, CI or DVC runs

import jinja2
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import yaml
from matplotlib.figure import Figure

from . import study_figures as sf
from .figures import trajectory_panels

TEMPLATE_NAME = "template.html.j2"
DEFAULT_COLLAR_CLEARANCE = 0.0413  # m, c_0 of Table 1 (MODEL.md section 2)
MAX_TRAJECTORIES = 6
MAX_FAILED_LISTED = 50
FIGURE_DPI = 100
TRAJECTORY_DPI = 80
DASH = "\u2013"  # shown for a missing value

#: display unit and scale of each per-realization quantity in the tables (data stay SI)
QUANTITY_UNITS: dict[str, tuple[str, float]] = {
    "r_max": ("mm", 1e3),
    "x_max": ("mm", 1e3),
    "y_max": ("mm", 1e3),
    "v_max": ("m/s", 1.0),
    "contact_time_fraction": ("-", 1.0),
    "mean_whirl_speed": ("rad/s", 1.0),
}


# ------------------------------------------------------------------------------------------
# formatting
def _is_missing(value: Any) -> bool:
    if value is None:
        return True
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):
        return False


def _num(value: Any, digits: int = 4) -> str:
    """A number for a table cell: whole numbers as integers, others to ``digits`` significant digits."""
    if _is_missing(value):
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


def _yes_no(value: Any) -> str:
    if _is_missing(value):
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
    if _is_missing(estimate):
        return DASH
    if _is_missing(ci_low) or _is_missing(ci_high):
        return f"{float(estimate):.2f}"
    digits = _probability_digits(float(ci_low), float(ci_high))
    return f"{float(estimate):.{digits}f} [{float(ci_low):.{digits}f}, {float(ci_high):.{digits}f}]"


def _seconds(value: Any) -> str:
    if _is_missing(value):
        return DASH
    seconds = float(value)
    if seconds < 120:
        return f"{seconds:.1f} s"
    if seconds < 7200:
        return f"{seconds:.0f} s ({seconds / 60:.1f} min)"
    return f"{seconds:.0f} s ({seconds / 3600:.2f} h)"


def _plain(value: Any) -> Any:
    """The study as YAML-safe builtins (numpy scalars, tuples, paths converted)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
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


# ------------------------------------------------------------------------------------------
# figures
def figure_to_data_uri(fig: Figure, dpi: int = FIGURE_DPI) -> str:
    """The figure as a ``data:image/png;base64,...`` URI; the figure is closed afterwards."""
    try:
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
    finally:
        plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def _figure(make: Callable[[], Figure], caption: str, alt: str, dpi: int = FIGURE_DPI) -> dict[str, str]:
    return {"uri": figure_to_data_uri(make(), dpi=dpi), "caption": caption, "alt": alt}


# ------------------------------------------------------------------------------------------
# helpers on the inputs
def _table(tables: Mapping[str, pd.DataFrame], name: str) -> pd.DataFrame | None:
    frame = tables.get(name)
    if frame is None or not isinstance(frame, pd.DataFrame) or frame.empty:
        return None
    return frame


def _scenario_members(results: pd.DataFrame) -> pd.DataFrame:
    """The members of the scenarios (``kind == 'scenario'``), not of the sensitivity design; all
    rows when the table has no ``kind`` column or no scenario member."""
    if "kind" not in results or results.empty:
        return results
    members = results[results["kind"].astype(str) == "scenario"]
    return members if len(members) else results


def _scenario_order(tables: Mapping[str, pd.DataFrame], results: pd.DataFrame) -> list[str]:
    order: list[str] = []
    for name in ("probabilities", "quantiles"):
        frame = tables.get(name)
        if isinstance(frame, pd.DataFrame) and "scenario" in frame:
            order += [str(s) for s in frame["scenario"].dropna()]
    if "scenario" in results:
        order += [str(s) for s in _scenario_members(results)["scenario"].dropna()]
    return list(dict.fromkeys(order))


def _event_rank(event: str) -> int:
    keys = list(sf.EVENT_LABELS)
    return keys.index(event) if event in keys else len(keys)


def _failures_table(tables: Mapping[str, pd.DataFrame], results: pd.DataFrame) -> pd.DataFrame:
    """``tables['failures']``, or the same counts from the results when it is missing."""
    frame = _table(tables, "failures")
    if frame is not None:
        return frame
    if results.empty or "status" not in results:
        return pd.DataFrame(columns=["scenario", "n", "ok", "non_finite", "penetration", "failed_fraction"])
    scenario = sf._scenario_labels(results)
    status = results["status"].astype(str)
    grouped = pd.DataFrame({"scenario": scenario, "status": status}).groupby("scenario", sort=False)["status"]
    counts = pd.DataFrame({
        "n": grouped.size(),
        "ok": grouped.apply(lambda s: int((s == "ok").sum())),
        "non_finite": grouped.apply(lambda s: int((s == "non_finite").sum())),
        "penetration": grouped.apply(lambda s: int((s == "penetration").sum())),
    }).reset_index()
    counts["failed_fraction"] = 1.0 - counts["ok"] / counts["n"]
    return counts


def _burn_in_text(simulation: Mapping[str, Any]) -> tuple[str, str]:
    """(value for the summary, phrase for the prose) of the burn-in."""
    burn_in = simulation.get("burn_in")
    t_end = simulation.get("t_end")
    if _is_missing(burn_in):
        if not _is_missing(t_end):
            value = min(20.0, float(t_end) / 2)
            return f"default min(20 s, T/2) = {_num(value)} s", f"{_num(value)} s"
        return "default min(20 s, T/2)", "t_burn = min(20 s, T/2)"
    return f"{_num(burn_in)} s", f"{_num(burn_in)} s"


# ------------------------------------------------------------------------------------------
# sections
def _kinds_text(results: pd.DataFrame) -> str:
    """``; 60 scenario members, 80 sensitivity-design members`` when there is more than one kind."""
    if "kind" not in results or results.empty:
        return ""
    counts = results["kind"].astype(str).value_counts(sort=False)
    if len(counts) < 2:
        return ""
    words = {"scenario": "scenario members", "sensitivity": "sensitivity-design members"}
    return "; " + ", ".join(f"{n} {words.get(kind, kind + ' members')}" for kind, n in counts.items())


def _summary(study: Mapping[str, Any], tables, results: pd.DataFrame, scenarios: list[str]) -> dict[str, Any]:
    simulation = study.get("simulation") or {}
    t_end, dt = simulation.get("t_end"), simulation.get("dt")
    burn_value, burn_phrase = _burn_in_text(simulation)
    n_total = int(len(results))
    n_ok = int((results["status"] == "ok").sum()) if "status" in results else n_total
    facts: list[tuple[str, str]] = [
        ("study", str(study.get("name", "unnamed study"))),
        ("seed", _num(study.get("seed"))),
        ("simulated time T", f"{_num(t_end)} s" if not _is_missing(t_end) else DASH),
        ("time step dt", f"{_num(dt)} s" if not _is_missing(dt) else DASH),
        ("burn-in t_burn", burn_value),
        ("realizations", f"{n_total} ({n_ok} ok, {n_total - n_ok} failed)" + _kinds_text(results)),
        ("scenarios", ", ".join(scenarios) if scenarios else DASH),
    ]
    run = _table(tables, "run")
    if run is not None:
        row = run.iloc[0]
        text = _seconds(row.get("wall_seconds")) + " wall"
        if not _is_missing(row.get("kernel_seconds")):
            text += f", {_seconds(row.get('kernel_seconds'))} in the kernel"
        parts = []
        if not _is_missing(row.get("realizations")):
            parts.append(f"{_num(row.get('realizations'))} realizations")
        if not _is_missing(row.get("chunks")):
            parts.append(f"{_num(row.get('chunks'))} chunks")
        if not _is_missing(row.get("workers")):
            parts.append(f"{_num(row.get('workers'))} workers")
        if parts:
            text += " (" + ", ".join(parts) + ")"
        facts.append(("run time", text))

    headline: list[str] = []
    probabilities = _table(tables, "probabilities")
    if probabilities is not None:
        for scenario in scenarios:
            rows = probabilities[probabilities["scenario"].astype(str) == scenario].set_index("event")
            bits = []
            for event in sf.FIGURE_EVENTS:
                if event in rows.index:
                    r = rows.loc[event]
                    if isinstance(r, pd.DataFrame):
                        r = r.iloc[0]
                    bits.append(f"{sf.SHORT_EVENT_LABELS[event]} = {format_probability(r['estimate'], r['ci_low'], r['ci_high'])}")
            if bits:
                headline.append(f"{scenario}: " + "; ".join(bits))

    n_scenario = int(len(_scenario_members(results)))
    t_text = f"{_num(t_end)} s" if not _is_missing(t_end) else "T"
    dt_text = f"{_num(dt)} s" if not _is_missing(dt) else "a fixed step"
    paragraph = (
        f"This report covers the Monte Carlo study \u201c{study.get('name', 'unnamed study')}\u201d: "
        f"{n_total} realizations of the lateral vibration of a drill collar between two stabilizers "
        f"in a vertical well, with the stabilizer-wall contact phase angle redrawn at random at every "
        f"collision: {n_scenario} members of {len(scenarios)} scenario{'s' if len(scenarios) != 1 else ''} "
        f"({', '.join(scenarios) if scenarios else 'none'})"
        + (f" and {n_total - n_scenario} members of the sensitivity design" if n_total - n_scenario else "")
        + f". Each realization was integrated with fixed-step "
        f"RK4 over {t_text} at dt = {dt_text}. Wall contact is reported in two variants: over the whole run "
        f"[0, T], which includes the start-up transient (started from rest, the first beat can reach nearly "
        f"twice the steady orbit), and after a burn-in of {burn_phrase}, over [t_burn, T]. Claims about steady "
        f"behaviour use the after-burn-in variant, P(contact after burn-in); the backward whirl that matters "
        f"for drilling is the one in wall contact, P(backward whirl in contact). Probabilities carry 95 % "
        f"Wilson intervals."
    )
    if n_total - n_ok:
        paragraph += (f" {n_total - n_ok} realization{'s' if n_total - n_ok != 1 else ''} did not finish with "
                      f"status ok; see Failed members.")
    return {"facts": facts, "paragraph": paragraph, "headline": headline}


def _probabilities_section(tables, scenarios: list[str]) -> dict[str, Any]:
    probabilities = _table(tables, "probabilities")
    section: dict[str, Any] = {"available": probabilities is not None, "table": None, "figure": None}
    if probabilities is None:
        return section
    frame = probabilities.copy()
    frame["_scenario_rank"] = frame["scenario"].astype(str).map({s: i for i, s in enumerate(scenarios)})
    frame["_event_rank"] = frame["event"].astype(str).map(_event_rank)
    frame = frame.sort_values(["_scenario_rank", "_event_rank"], kind="stable")
    table = HtmlTable(["scenario", "event", "estimate [95 % Wilson interval]", "successes", "n", "failed",
                       "half-width", "meets target"],
                      [False, False, True, True, True, True, True, False], flag=7)
    for _, row in frame.iterrows():
        event = str(row["event"])
        meets = row.get("meets_target")
        table.add([row["scenario"], sf.EVENT_LABELS.get(event, event),
                   format_probability(row["estimate"], row["ci_low"], row["ci_high"]),
                   _num(row.get("successes")), _num(row.get("trials")), _num(row.get("n_failed")),
                   _num(row.get("half_width"), 2), _yes_no(meets)],
                  "" if _is_missing(meets) or bool(meets) else "miss")
    section["table"] = table
    if probabilities["event"].isin(sf.FIGURE_EVENTS).any():
        section["figure"] = _figure(
            lambda: sf.probability_intervals(probabilities, scenarios=scenarios),
            "P(contact after burn-in) and P(backward whirl in contact) per scenario: the dots are the "
            "estimates, the bars their 95 % Wilson intervals.",
            "probabilities of contact after burn-in and of backward whirl in contact per scenario")
    return section


def _distributions_section(tables, results: pd.DataFrame, clearance: float, scenarios: list[str]) -> dict[str, Any]:
    section: dict[str, Any] = {"figure": None, "table": None, "n_excluded": 0}
    members = _scenario_members(results)
    if not members.empty:
        if "status" in members:
            section["n_excluded"] = int((members["status"] != "ok").sum())
        section["figure"] = _figure(
            lambda: sf.quantity_distributions(members, clearance, scenarios=scenarios),
            f"Distributions per scenario over the scenario members with status ok (the sensitivity design, "
            f"which spans the parameter ranges, is not shown here): boxes span the quartiles with the "
            f"median, whiskers 1.5 interquartile ranges, dots are members (at most {sf._STRIP_POINTS} per "
            f"scenario). Maximum displacement r_max in mm with the collar-wall clearance "
            f"c\u2080 = {clearance * 1e3:.1f} mm in red (right of it: wall contact); maximum lateral speed; "
            f"share of the run spent on the wall; mean whirl speed over the analysis window in rad/s and rpm "
            f"(negative: backward whirl).",
            "box plots of r_max, v_max, contact time fraction and mean whirl speed per scenario")
    quantiles = _table(tables, "quantiles")
    if quantiles is not None:
        table = HtmlTable(["scenario", "quantity", "unit", "n", "mean", "5 %", "25 %", "median", "75 %", "95 %"],
                          [False, False, False] + [True] * 7)
        for _, row in quantiles.iterrows():
            unit, scale = QUANTITY_UNITS.get(str(row["quantity"]), ("SI", 1.0))
            values = [row.get(c) for c in ("mean", "q05", "q25", "q50", "q75", "q95")]
            table.add([row["scenario"], row["quantity"], unit, _num(row.get("n"))]
                      + [_num(None if _is_missing(v) else float(v) * scale) for v in values])
        section["table"] = table
    return section


def _sensitivity_section(tables) -> dict[str, Any]:
    sobol = _table(tables, "sobol")
    section: dict[str, Any] = {"available": sobol is not None, "figure": None, "constant": [], "undefined": [],
                               "shares": None, "numbers": None, "design": ""}
    if sobol is None:
        return section
    drawable, constant, undefined = sf.split_sobol(sobol)
    section["constant"] = constant
    section["undefined"] = undefined
    n_base = sobol["n_base"].dropna() if "n_base" in sobol else pd.Series(dtype=float)
    replicates = sobol["replicates"].dropna() if "replicates" in sobol else pd.Series(dtype=float)
    if len(n_base) or len(replicates):
        section["design"] = (f"base sample N = {_num(n_base.iloc[0]) if len(n_base) else DASH}, "
                             f"R = {_num(replicates.iloc[0]) if len(replicates) else DASH} replicates "
                             f"(collision sequences) per parameter point")
    if not drawable.empty:
        section["figure"] = _figure(
            lambda: sf.sobol_indices(sobol),
            "First-order (S1) and total (ST) Sobol indices of the replicate mean E[Y | X] per parameter, "
            "one panel per quantity, with their confidence half-widths as error bars. The aleatory share "
            "E[Var(Y | X)] / Var(Y) in each title is the part of the variance that comes from the random "
            "collision sequence rather than from the parameters.",
            "bar charts of first-order and total Sobol indices per quantity")
        shares = HtmlTable(["quantity", "aleatory share E[Var(Y|X)]/Var(Y)", "largest ST", "status"],
                           [False, True, False, False])
        numbers = HtmlTable(["quantity", "parameter", "S1", "S1 conf", "ST", "ST conf"],
                            [False, False, True, True, True, True])
        for quantity, rows in drawable.groupby("quantity", sort=False):
            share = rows["aleatory_share"].dropna() if "aleatory_share" in rows else pd.Series(dtype=float)
            top = rows.loc[rows["ST"].astype(float).idxmax()] if rows["ST"].notna().any() else None
            status = ", ".join(sorted({str(s) for s in rows["status"].dropna()})) if "status" in rows else DASH
            shares.add([quantity, _num(share.iloc[0], 3) if len(share) else DASH,
                        f"{top['parameter']} ({_num(top['ST'], 3)})" if top is not None else DASH, status])
            for _, row in rows.iterrows():
                numbers.add([quantity, row["parameter"], _num(row.get("S1"), 3), _num(row.get("S1_conf"), 2),
                             _num(row.get("ST"), 3), _num(row.get("ST_conf"), 2)])
        section["shares"] = shares
        section["numbers"] = numbers
    return section


def _convergence_section(tables) -> dict[str, Any]:
    convergence = _table(tables, "convergence_probability")
    convergence_sobol = _table(tables, "convergence_sobol")
    targets = _table(tables, "targets")
    section: dict[str, Any] = {"figure": None, "table": None, "verdict": "", "all_met": True}
    if convergence is not None:
        section["figure"] = _figure(
            lambda: sf.convergence_half_widths(convergence, targets, convergence_sobol),
            "Half-width of the 95 % intervals against the number of realizations, log-log"
            + (" (a: probabilities, b: total Sobol indices)" if convergence_sobol is not None else "")
            + ". Red dashed: the precision target; dotted: the Monte Carlo rate n^-1/2. An estimate is "
              "resolved to its target when its line ends below the red one.",
            "half-width of the confidence intervals against sample size on log-log axes")
    if targets is not None:
        needed = "needed_size" in targets  # optional: the size that would meet the target
        table = HtmlTable(["estimate", "value", "half-width", "target", "met"] + (["needed size"] if needed else [])
                          + ["statement"],
                          [False, True, True, True, False] + ([True] if needed else []) + [False], flag=4)
        missed = 0
        for _, row in targets.iterrows():
            meets = row.get("meets_target")
            if not _is_missing(meets) and not bool(meets):
                missed += 1
            table.add([row.get("estimate"), _num(row.get("value"), 3), _num(row.get("half_width"), 2),
                       _num(row.get("target"), 2), _yes_no(meets)]
                      + ([_num(row.get("needed_size"))] if needed else []) + [row.get("statement", "")],
                      "" if _is_missing(meets) or bool(meets) else "miss")
        section["table"] = table
        total = len(targets)
        section["all_met"] = missed == 0
        section["verdict"] = (f"All {total} estimates meet their precision targets." if missed == 0 else
                              f"{missed} of {total} estimates {'does' if missed == 1 else 'do'} not meet "
                              f"{'its' if missed == 1 else 'their'} precision target yet (marked in red): more realizations are needed before they support a claim.")
    return section


def _failures_section(tables, results: pd.DataFrame) -> dict[str, Any]:
    failures = _failures_table(tables, results)
    n_total = int(pd.to_numeric(failures["n"], errors="coerce").fillna(0).sum()) if len(failures) else len(results)
    n_ok = int(pd.to_numeric(failures["ok"], errors="coerce").fillna(0).sum()) if len(failures) else n_total
    n_failed = n_total - n_ok
    section: dict[str, Any] = {"n_failed": n_failed, "n_total": n_total, "table": None, "members": None,
                               "members_truncated": 0}
    if n_failed == 0:
        section["sentence"] = (
            f"All {n_total} realizations finished with status ok: no member diverged to a non-finite state or "
            f"went deeper than the physical bound into the wall, so every estimate above is over the complete "
            f"sample.")
        return section
    section["sentence"] = (
        f"{n_failed} of {n_total} realizations did not finish with status ok (non_finite: the state diverged; "
        f"penetration: the collar went deeper than the physical bound into the wall). They are counted in the "
        f"column failed of the probabilities table and left out of the distribution plots.")
    table = HtmlTable(["scenario", "n", "ok", "non-finite", "penetration", "failed fraction"],
                      [False, True, True, True, True, True], flag=5)
    for _, row in failures.iterrows():
        failed = not _is_missing(row.get("failed_fraction")) and float(row.get("failed_fraction")) > 0
        table.add([row["scenario"], _num(row.get("n")), _num(row.get("ok")), _num(row.get("non_finite")),
                   _num(row.get("penetration")), _num(row.get("failed_fraction"), 3)], "miss" if failed else "")
    section["table"] = table
    if "status" in results:
        bad = results[results["status"] != "ok"]
        numeric = ("sample_index", "replicate", "failure_time")
        columns = [c for c in ("scenario", "kind", "sample_index", "replicate", "status", "failure_time") if c in bad]
        members = HtmlTable([c.replace("_", " ") + (" (s)" if c == "failure_time" else "") for c in columns],
                            [c in numeric for c in columns])
        for _, row in bad.head(MAX_FAILED_LISTED).iterrows():
            members.add([DASH if c == "sample_index" and not _is_missing(row[c]) and row[c] < 0 else
                         _num(row[c], 6) if c in numeric else
                         (DASH if _is_missing(row[c]) else row[c]) for c in columns])
        section["members"] = members
        section["members_truncated"] = max(0, len(bad) - MAX_FAILED_LISTED)
    return section


def select_trajectories(trajectories: pd.DataFrame, limit: int = MAX_TRAJECTORIES) -> list:
    """Realization ids to draw: one per scenario first (in order of appearance), then the others,
    at most ``limit``."""
    if trajectories is None or trajectories.empty:
        return []
    firsts = trajectories.drop_duplicates("realization")[["realization", "scenario"]]
    chosen = list(firsts.drop_duplicates("scenario")["realization"])
    chosen += [r for r in firsts["realization"] if r not in chosen]
    return chosen[:limit]


def _trajectories_section(trajectories: pd.DataFrame, clearance: float) -> dict[str, Any]:
    chosen = select_trajectories(trajectories)
    total = int(trajectories["realization"].nunique()) if trajectories is not None and not trajectories.empty else 0
    figures = []
    for realization in chosen:
        frame = trajectories[trajectories["realization"] == realization].sort_values("t")
        scenario = frame["scenario"].iloc[0]
        replicate = frame["replicate"].iloc[0] if "replicate" in frame else None
        title = f"{scenario}, replicate {_num(replicate)} (realization {realization})"
        figures.append(_figure(
            lambda frame=frame, title=title: trajectory_panels(frame, clearance, title),
            f"Realization {realization} ({scenario}, replicate {_num(replicate)}), in the style of the paper's "
            f"Fig. 4: (a) orbit of the collar centre with the clearance circle c\u2080 in red; (b) x(t), y(t) "
            f"with \u00b1c\u2080 dashed; (c) whirl angle and whirl speed; (d, e) phase portraits; (f) the "
            f"stabilizer contact phase angle.",
            f"trajectory panels of realization {realization}", dpi=TRAJECTORY_DPI))
    return {"figures": figures, "total": total, "shown": len(chosen)}


# ------------------------------------------------------------------------------------------
def build_context(study: Mapping[str, Any], tables: Mapping[str, pd.DataFrame], results: pd.DataFrame,
                  trajectories: pd.DataFrame) -> dict[str, Any]:
    """Everything the template needs, figures already embedded (and closed)."""
    tables = dict(tables or {})
    results = results if results is not None else pd.DataFrame()
    trajectories = trajectories if trajectories is not None else pd.DataFrame()
    clearance = study.get("derived_collar_clearance")
    clearance = DEFAULT_COLLAR_CLEARANCE if _is_missing(clearance) else float(clearance)
    scenarios = _scenario_order(tables, results)
    config_yaml = yaml.safe_dump(_plain(study), sort_keys=False, default_flow_style=False, allow_unicode=True)
    return {
        "title": f"BHA vibration-collision study: {study.get('name', 'unnamed study')}",
        "summary": _summary(study, tables, results, scenarios),
        "config_yaml": config_yaml,
        "clearance_mm": clearance * 1e3,
        "probabilities": _probabilities_section(tables, scenarios),
        "distributions": _distributions_section(tables, results, clearance, scenarios),
        "sensitivity": _sensitivity_section(tables),
        "convergence": _convergence_section(tables),
        "failures": _failures_section(tables, results),
        "trajectories": _trajectories_section(trajectories, clearance),
    }


def _environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(Path(__file__).parent)),
                              autoescape=True, undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True)


def render_report(study: dict, tables: dict[str, pd.DataFrame], results: pd.DataFrame,
                  trajectories: pd.DataFrame, out_path: str | os.PathLike) -> Path:
    """Write the self-contained HTML report of a study to ``out_path`` and return its path.

    The file is written under a temporary name in the same folder and renamed into place
    (``os.replace``), so a reader never sees half a report.

    Parameters
    ----------
    study : the study configuration as a plain dict; used: ``name``, ``seed``,
        ``simulation.t_end``, ``simulation.dt``, ``simulation.burn_in`` and
        ``derived_collar_clearance`` (m, default 0.0413); all of it is shown as YAML.
    tables : the analysis tables by name: ``probabilities``, ``quantiles``, ``sobol`` (optional),
        ``convergence_probability``, ``convergence_sobol`` (optional), ``targets``, ``failures``
        (derived from ``results`` when missing) and ``run`` (optional, one row). A missing or
        empty table leaves its section with a sentence saying so.
    results : one row per realization (scenario, kind, replicate, status, quantities in SI).
    trajectories : long table of recorded realizations (realization, scenario, replicate, t, x,
        y, vx, vy, r, theta, whirl_speed, phi); at most six are drawn, one per scenario first.
    out_path : the HTML file to write; its folder is created if needed.
    """
    out_path = Path(out_path)
    html = _environment().get_template(TEMPLATE_NAME).render(**build_context(study, tables, results, trajectories))
    out_path.parent.mkdir(parents=True, exist_ok=True)
    handle = tempfile.NamedTemporaryFile("w", encoding="utf-8", dir=out_path.parent, prefix=f".{out_path.name}.",
                                         suffix=".tmp", delete=False)
    try:
        with handle:
            handle.write(html)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(handle.name, 0o644)  # NamedTemporaryFile creates 0600; a report is for reading
        os.replace(handle.name, out_path)
    finally:
        if os.path.exists(handle.name):
            os.unlink(handle.name)
    return out_path
